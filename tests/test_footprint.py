"""The hull kept in the water (issue 23): the footprint of custom scenarios, and the paper's
setting (the centre) of the built-in ones, unchanged."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from cases import repr_before_added_fields
from cli_checks import assert_user_error, run
from hypothesis import given, settings
from hypothesis import strategies as st
from mapdocs import collection, feature, ring, write_json

from mpcgraph_lib import footprint, graph, maps, montecarlo, policy, scenarios, simulate
from mpcgraph_lib.errors import ConfigError, MapError
from mpcgraph_lib.mpc import MPCResult
from mpcgraph_lib.recording import hull_outline

VESSELS = Path(scenarios.__file__).parent.parent / "data" / "vessels"


def boat(tmp_path: Path, length: float, beam: float, name: str = "boat.toml") -> Path:
    """The fully actuated vessel's file with another hull length and beam (m)."""
    text = (VESSELS / "fully-actuated.toml").read_text()
    old_l = 'length = { value = 1.255, unit = "m"'
    old_b = 'beam   = { value = 0.29,  unit = "m"'
    assert old_l in text and old_b in text
    text = text.replace(old_l, f'length = {{ value = {length!r}, unit = "m"').replace(
        old_b, f'beam   = {{ value = {beam!r}, unit = "m"'
    )
    path = tmp_path / name
    path.write_text(text)
    return path


def wall_with_gap(tmp_path: Path, gap_lo: float, gap_hi: float) -> Path:
    """A 30 m square cut at y = 15 by a wall 1 m thick, with its only passage x in [gap_lo, gap_hi]."""
    doc = collection(
        feature("workspace", [ring(0, 0, 30, 30)]),
        feature("obstacle", [ring(0, 14.5, gap_lo, 15.5)]),
        feature("obstacle", [ring(gap_hi, 14.5, 30, 15.5)]),
        name="one-passage",
        graph_defaults={"delta": 0.5, "max_side": 6.0},
    )
    return write_json(tmp_path / "passage.geojson", doc)


def test_the_footprint_radius_is_the_disc_about_the_origin_that_holds_the_drawn_hull():
    for length, beam in ((1.255, 0.29), (7.0, 2.5), (3.0, 3.0)):
        r = footprint.footprint_radius(length, beam)
        outline = hull_outline(length, beam)  # what the recordings draw and the outcome tests
        assert r == pytest.approx(float(np.hypot(length / 2, beam / 2)))
        assert np.all(np.hypot(*outline.T) <= r + 1e-12) and r > length / 2
        hull = footprint.hull_polygon(length, beam, 4.0, -2.0, 0.7)
        xy = np.asarray(hull.exterior.coords)
        assert hull.is_valid and np.max(np.hypot(xy[:, 0] - 4.0, xy[:, 1] + 2.0)) <= r + 1e-12
        assert np.allclose(xy[0], [4.0 + length / 2 * np.cos(0.7), -2.0 + length / 2 * np.sin(0.7)])  # the bow


def test_the_footprint_is_a_checked_scenario_setting():
    assert all(sc.footprint == "centre" for sc in scenarios.SCENARIOS.values())  # the paper's setting
    assert scenarios.custom_scenario("four-obstacles", "fully-actuated", (3, 3, 0), (37, 37)).footprint == "hull"
    sc = scenarios.custom_scenario("four-obstacles", "fully-actuated", (3, 3, 0), (37, 37), footprint="centre")
    assert sc.footprint == "centre"
    with pytest.raises(ConfigError, match=r"^footprint must be one of centre, hull, got 'keel'$"):
        scenarios.custom_scenario("four-obstacles", "fully-actuated", (3, 3, 0), (37, 37), footprint="keel")


def test_a_vessel_too_long_for_the_only_passage_is_refused_naming_the_passage(tmp_path, capsys):
    """A 3.2 m gap; a 4.4 m x 1.1 m hull (footprint radius 2.27 m, so 4.6 m of water needed): ``run``
    refuses in one line naming the gap where it is, writes nothing; with the paper's centre the
    same vessel (beam 1.1 m) is routed through it."""
    passage = wall_with_gap(tmp_path, 11.4, 14.6)
    long_boat = boat(tmp_path, 4.4, 1.1)
    out = tmp_path / "run"
    argv = ["run", "--map", str(passage), "--vessel", str(long_boat), "--start", "6,6,0", "--goal", "6,24"]
    line = assert_user_error(capsys, run([*argv, "--out", str(out)]), "no water passage at least 4.58 m wide")
    w, x, y = (
        float(v) for v in line.split("narrowest gap on the best path is ")[1].replace(" m at (", ",")[:-1].split(",")
    )
    assert 3.0 <= w <= 3.3 and shapely.box(11.4, 14.5, 14.6, 15.5).distance(shapely.Point(x, y)) <= 0.5
    assert not out.exists()
    centre = scenarios.custom_scenario(str(passage), str(long_boat), (6, 6, 0), (6, 24), footprint="centre")
    m, _, g = scenarios.scenario_graph(centre)
    assert len(policy.plan(g, (6, 6), (6, 24), m).route) > 2  # the centre alone fits


def test_a_vessel_wider_than_the_water_is_refused_not_routed(tmp_path, capsys):
    """A 250 km beam on the 40 m arena: refused in one line naming the footprint, nothing written."""
    huge = boat(tmp_path, 9.0, 2.5e5)
    out = tmp_path / "huge"
    argv = ["run", "--map", "four-obstacles", "--vessel", str(huge), "--start", "3,3,0.8", "--goal", "37,37"]
    assert_user_error(capsys, run([*argv, "--out", str(out)]), "footprint radius 1.25e+05 m", "fits in no cell")
    assert not out.exists()


def test_a_start_where_the_hull_does_not_fit_is_refused(tmp_path, capsys):
    """The centre 1.2 m from the wall, the hull's footprint radius 1.67 m: refused naming the start."""
    passage = wall_with_gap(tmp_path, 10.0, 20.0)
    wide = boat(tmp_path, 2.5, 2.2)
    out = tmp_path / "run"
    argv = ["run", "--map", str(passage), "--vessel", str(wide), "--start", "6,13.3,0", "--goal", "6,24"]
    assert_user_error(
        capsys, run([*argv, "--out", str(out)]), "start (6, 13.3) is 1.2 m from land", "footprint radius 1.67 m"
    )
    assert not out.exists()


class FullAhead:
    """A controller that only pushes the vessel ahead (surge thrusters at 6 N): it ends on the rocks."""

    def __init__(self, mission: simulate.Mission) -> None:
        self.mission = mission

    def control(self, x: np.ndarray, node: int) -> MPCResult:
        N, m = self.mission.scenario.mpc.horizon, self.mission.vessel.n_thrusters
        F = np.zeros(m)
        F[:2] = 6.0
        return MPCResult(F=F, X=np.repeat(x[None], N + 1, axis=0), U=np.zeros((N, m)), success=True, status="", solve_s=0.0, slack_max=0.0)  # fmt: skip

    def fallback(self, x: np.ndarray) -> np.ndarray:
        raise AssertionError("never called: every plan succeeds")


def test_a_run_whose_hull_not_its_centre_meets_an_obstacle_ends_in_collision(tmp_path):
    """Driven straight at a block, the run ends in ``collision`` at the first sample where the hull
    meets it, with the centre still in free water more than 0.3 m off; with the paper's centre the
    same run goes on until the centre is in the block."""
    doc = collection(
        feature("workspace", [ring(0, 0, 24, 12)]),
        feature("obstacle", [ring(13, 4, 15, 8)]),
        name="block",
        graph_defaults={"delta": 0.5, "max_side": 5.0},
    )
    path = write_json(tmp_path / "block.geojson", doc)
    sc = scenarios.custom_scenario(str(path), "fully-actuated", (3.0, 6.0, 0.0), (21.0, 6.0), t_max=40.0)
    sc = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, terminal="scaled-q"))
    ends = {}
    for mode in ("hull", "centre"):
        mission = simulate.prepare(dataclasses.replace(sc, footprint=mode))
        r = simulate.run_mission(mission, controller=FullAhead(mission), record_predictions=False)
        ends[mode] = r
        assert r.reason == "collision", (mode, r.reason)
    x, y, psi = ends["hull"].X[-1, :3]
    m = maps.load_map(str(path))
    assert m.is_free(x, y) and shapely.distance(m.obstacles, shapely.Point(x, y)) > 0.3
    assert shapely.intersects(m.obstacles, footprint.hull_polygon(1.255, 0.29, x, y, psi))
    prev = ends["hull"].X[-2]
    assert not shapely.intersects(m.obstacles, footprint.hull_polygon(1.255, 0.29, *prev[:3]))  # the first such sample
    assert m.in_obstacle(*ends["centre"].X[-1, :2]) and ends["centre"].steps > ends["hull"].steps


@st.composite
def islands(draw):
    """A 16 m square with 1-4 box islands of random size and place, and a footprint radius."""
    boxes = []
    for _ in range(draw(st.integers(1, 4))):
        x, y = draw(st.floats(0.5, 13.0)), draw(st.floats(0.5, 13.0))
        boxes.append((round(x, 2), round(y, 2), round(x + draw(st.floats(0.3, 3.0)), 2), round(y + draw(st.floats(0.3, 3.0)), 2)))  # fmt: skip
    return boxes, round(draw(st.floats(0.05, 1.6)), 3)


@settings(max_examples=12, deadline=None)
@given(islands(), st.integers(0, 2**16))
def test_property_every_rectangle_keeps_the_footprint_clear_of_land(case, seed):
    """Every point of every rectangle of a vessel-aware graph (the repair's nodes included) lies at
    least the footprint radius from every obstacle and from the workspace's edge."""
    boxes, radius = case
    doc = collection(
        feature("workspace", [ring(0, 0, 16, 16)]),
        *(feature("obstacle", [ring(*b)]) for b in boxes),
        graph_defaults={"delta": 0.4, "max_side": 4.0},
    )
    m = maps.map_from_geojson(doc)
    cfg = graph.config_for_map(m, vessel_width=0.04, footprint_radius=radius)
    try:
        g = graph.build_graph(m, cfg, seed, points=((1.9, 1.9), (14.1, 14.1)))
    except MapError:  # no water that far from land: refused, nothing to check
        return
    rects = shapely.box(*g.rects.T)
    assert np.all(shapely.covers(m.workspace, rects))
    assert np.all(shapely.distance(m.workspace.boundary, rects) >= radius - 1e-9)
    assert np.all(shapely.distance(m.obstacles, rects) >= radius - 1e-9), radius


#: SHA-256 of the graph rectangles of the built-in scenarios, from the code before the footprint
#: (commit 5592ba1): the paper's setting must build the same graphs, bit for bit.
BUILTIN_RECTS_SHA256 = {"fully-actuated": "e39d190350fd7208", "differential": "48c6caf4395ee697"}


@pytest.mark.parametrize("name", sorted(BUILTIN_RECTS_SHA256))
def test_the_built_in_scenarios_build_the_graphs_of_before_bit_for_bit(name):
    m, cfg, g = scenarios.scenario_graph(scenarios.get_scenario(name))
    assert cfg.footprint_radius == 0.0
    assert hashlib.sha256(np.ascontiguousarray(g.rects).tobytes()).hexdigest()[:16] == BUILTIN_RECTS_SHA256[name]


def test_summaries_name_the_footprint(tmp_path):
    """``summary.json`` of a run and of a study: the mode and the radius the water was shrunk by."""
    from mpcgraph_lib.outputs import run_summary

    custom = scenarios.custom_scenario("four-obstacles", "fully-actuated", (3.0, 3.0, 0.78), (37.0, 37.0), t_max=0.3)
    custom = dataclasses.replace(custom, mpc=dataclasses.replace(custom.mpc, terminal="scaled-q"))
    r_hull = footprint.footprint_radius(1.255, 0.29)
    for sc, want in ((custom, {"mode": "hull", "radius_m": r_hull}),):
        mission = simulate.prepare(sc)
        doc = run_summary(simulate.run_mission(mission), mission)
        assert json.loads(json.dumps(doc))["footprint"] == want
        assert mission.graph.params.config.footprint_radius == r_hull
    row = {"success": True, "reason": "goal", "recoveries": 0, "slack_steps": 0, "solve_ms_median": 0.5}
    for sc, mode in ((scenarios.get_scenario("fully-actuated"), "centre"), (custom, "hull")):
        s = montecarlo.summarize([row], montecarlo.StudyConfig(sc, snr=1.0), 1.0, 1, None)
        assert s["footprint"]["mode"] == mode


def test_a_study_of_the_centre_keeps_its_identity_and_the_hull_is_another_study():
    """Studies written before the footprint existed (all of the centre) still resume; the hull is
    a study with other settings."""
    sc = scenarios.get_scenario("fully-actuated")
    ident = montecarlo.StudyConfig(sc, snr=1.0).identity()
    assert "footprint" not in ident["scenario_settings"]
    hull = montecarlo.StudyConfig(dataclasses.replace(sc, footprint="hull"), snr=1.0).identity()
    assert hull["scenario_settings"]["footprint"] == "'hull'" and hull != ident
    old_repr = repr_before_added_fields(sc)  # none of the later fields existed then
    first = {"scenario": sc.name, "scenario_repr": old_repr, "snr": 1.0, "snr_db": False, "seed_base": 0}
    assert montecarlo.StudyConfig(sc, snr=1.0).matches_first_form({**first, "method": "mpc-graph"})


def test_the_footprint_option_is_checked_and_selectable(tmp_path, capsys):
    out = tmp_path / "run"
    code = run(["run", "--scenario", "fully-actuated", "--footprint", "keel", "--out", str(out)])
    assert_user_error(capsys, code, "--footprint", "'keel'")
    assert not out.exists()
    from mpcgraph_lib.cli import _controlled_scenario, build_parser

    args = build_parser().parse_args(["run", "--scenario", "fully-actuated", "--footprint", "hull"])
    assert _controlled_scenario(args, "mpc-graph").footprint == "hull"
    args = build_parser().parse_args(["run", "--map", "m", "--vessel", "v", "--start", "1,2", "--goal", "3,4"])
    assert _controlled_scenario(args, "mpc-graph").footprint == "hull"


def test_a_goal_square_narrower_than_the_margin_is_refused_and_earlier_results_stay(tmp_path, capsys):
    """The differential scenario with the hull: its goal, 0.98 m from land, leaves a goal square of
    0.62 m, narrower than twice the 0.4 m margin (the run timed out at its edge after 600 s).
    Refused in one line naming the goal; an earlier result in ``--out`` (with ``--force``) untouched."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"success": true}')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code = run(["run", "--scenario", "differential", "--footprint", "hull", "--out", str(out), "--force"])
    assert_user_error(capsys, code, "goal (170, 100): its goal square is 0.618 m wide", "margin (0.4 m)")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
