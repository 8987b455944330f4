"""Connectivity: the repair phase joins start and goal wherever water the vessel fits joins them.

Maps are made in code: the workspace polygon *is* the water (two basins and a channel), so
the water's shape, and the narrowest passage on the way, is known exactly.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from mapdocs import collection, feature, ring

from mpcgraph_lib import connectivity, graph, maps, passages, policy
from mpcgraph_lib.errors import PlanningError
from mpcgraph_lib.scenarios import get_scenario
from mpcgraph_lib.vessels import load_vessel


def water_map(water, delta: float, max_side: float, name: str = "water"):
    """A map whose workspace is the given water polygon (no obstacles)."""
    coords = json.loads(json.dumps(shapely.geometry.mapping(shapely.geometry.polygon.orient(water, 1.0))))
    doc = collection(
        feature("workspace", coords["coordinates"]), name=name, graph_defaults={"delta": delta, "max_side": max_side}
    )
    return maps.map_from_geojson(doc)


def basins_and_channel(a, b, radius: float, width: float):
    """Two square basins of half-side ``radius`` around a and b, joined by a straight channel ``width`` wide."""
    ba = shapely.box(a[0] - radius, a[1] - radius, a[0] + radius, a[1] + radius)
    bb = shapely.box(b[0] - radius, b[1] - radius, b[0] + radius, b[1] + radius)
    channel = shapely.LineString([a, b]).buffer(width / 2, cap_style="flat")
    return shapely.union_all([ba, bb, channel])


def route_is_sound(m, g, pol) -> None:
    """Every route node lies in the water and consecutive route rectangles overlap with positive area."""
    rects = pol.rects[pol.route]
    boxes = shapely.box(rects[:, 0], rects[:, 1], rects[:, 2], rects[:, 3])
    assert np.all(shapely.covered_by(boxes, m.workspace))
    assert not np.any(shapely.intersects(boxes, m.obstacles))
    for a, b in zip(boxes[:-1], boxes[1:]):
        assert a.intersection(b).area > 0


# a 45-degree channel 3 m wide on a 2 m grid: its cells touch only at corners
DIAGONAL = basins_and_channel((7.0, 7.0), (33.0, 33.0), 5.0, 3.0)
START, GOAL = (7.0, 7.0), (33.0, 33.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_diagonal_channel_fails_without_the_repair_and_passes_with_it(seed):
    m = water_map(DIAGONAL, delta=2.0, max_side=8.0, name="diagonal-channel")
    paper = graph.build_graph(m, graph.config_for_map(m, repair=False, vessel_width=1.0), seed, points=(START, GOAL))
    assert paper.repair is None
    with pytest.raises(PlanningError, match=r"without the repair phase .*water at least 1 m wide"):
        policy.plan(paper, START, GOAL, m)
    g = graph.build_graph(m, graph.config_for_map(m, vessel_width=1.0), seed, points=(START, GOAL))
    assert g.repair.nodes > 0 and g.repair.level > 1  # only a finer grid passes the narrows
    assert g.repair.components_after == 1 and g.repair.unresolved == 0
    np.testing.assert_array_equal(g.rects[: g.n_sampled], paper.rects)  # the paper's phase is untouched
    route_is_sound(m, g, policy.plan(g, START, GOAL, m))
    assert 2.0 < g.repair.narrowest_passage_m <= 3.0 + 1e-9


def test_too_narrow_water_names_the_gap():
    """The vessel needs 4 m and the channel is 3 m wide: the error says so and points into the channel."""
    m = water_map(DIAGONAL, delta=2.0, max_side=8.0, name="diagonal-channel")
    g = graph.build_graph(m, graph.config_for_map(m, vessel_width=4.0), 0, points=(START, GOAL))
    with pytest.raises(PlanningError, match=r"no water passage at least 4 m wide joins start and goal") as err:
        policy.plan(g, START, GOAL, m)
    msg = str(err.value)
    w, x, y = (float(v) for v in re.search(r"is ([\d.]+) m at \(([\d.-]+), ([\d.-]+)\)", msg).groups())
    assert abs(w - 3.0) < 0.3
    assert shapely.LineString([(12, 12), (28, 28)]).distance(shapely.Point(x, y)) < 1.6


def test_narrowest_gap_measures_the_channel():
    m = water_map(DIAGONAL, delta=2.0, max_side=8.0)
    gap = passages.narrowest_gap(m, START, GOAL, 0.1)
    assert abs(gap.width_m - 3.0) < 0.2
    strip = water_map(shapely.box(0, 0, 15, 5), 1.0, 4.0)  # a 5 m wide strip: its width, wherever on the mid-line
    assert abs(passages.narrowest_gap(strip, (2.5, 2.5), (12.5, 2.5), 0.1).width_m - 5.0) < 0.3


@pytest.mark.parametrize("seed", range(20))
def test_pearl_harbor_every_seed_connects_the_differential_scenario(seed, builtin_map):
    sc = get_scenario("differential")
    m, v = builtin_map("pearl-harbor"), load_vessel(sc.vessel)
    cfg = graph.config_for_map(m, vessel=v, vessel_width=max(v.beam, 2 * sc.mpc.margin[0]), **sc.graph.as_dict())
    g = graph.build_graph(m, cfg, seed, points=(sc.start[:2], sc.goal))
    route_is_sound(m, g, policy.plan(g, sc.start[:2], sc.goal, m))


@st.composite
def channel_maps(draw, fits: bool):
    """Two basins joined by a straight channel at any angle; wide enough for the vessel or not."""
    delta = 0.5
    need = draw(st.sampled_from([0.6, 1.0]))
    ang = draw(st.floats(0, 2 * math.pi))
    length = draw(st.floats(6, 12))
    a = np.array([10.0, 10.0]) - length / 2 * np.array([math.cos(ang), math.sin(ang)])
    b = a + length * np.array([math.cos(ang), math.sin(ang)])
    width = draw(st.floats(1.05 * need, 2.5)) if fits else draw(st.floats(0.2 * delta, 0.9 * delta))
    radius = draw(st.floats(1.5, 3.0))
    water = basins_and_channel(tuple(a.round(3)), tuple(b.round(3)), radius, width)
    return water_map(water, delta, 4.0), tuple(a.round(3)), tuple(b.round(3)), need, width


@settings(max_examples=12)
@given(channel_maps(fits=True), st.integers(0, 2**16))
def test_water_the_vessel_fits_always_gives_a_route(case, seed):
    m, a, b, need, _ = case
    g = graph.build_graph(m, graph.config_for_map(m, vessel_width=need), seed, points=(a, b))
    route_is_sound(m, g, policy.plan(g, a, b, m))


@settings(max_examples=8)
@given(channel_maps(fits=False), st.integers(0, 2**16))
def test_water_too_narrow_names_the_gap(case, seed):
    m, a, b, need, width = case
    g = graph.build_graph(m, graph.config_for_map(m, vessel_width=need), seed, points=(a, b))
    with pytest.raises(PlanningError, match=rf"no water passage at least {need:g} m wide joins start and goal"):
        policy.plan(g, a, b, m)


def test_settings_derived_from_map_and_vessel_unless_the_map_has_them(vessel):
    v = vessel("fully-actuated")
    coords = json.loads(json.dumps(shapely.geometry.mapping(shapely.geometry.polygon.orient(DIAGONAL, 1.0))))
    bare = maps.map_from_geojson(collection(feature("workspace", coords["coordinates"]), name="bare"))
    d = graph.derived_settings(bare, v)
    assert abs(d.narrowest_passage_m - 3.0) < 0.3  # the channel between the two basins
    assert v.beam / 2 <= d.delta <= min(d.narrowest_passage_m / 3, 0.01 * 38.0) + 1e-12
    assert d.max_side >= 4 * v.length
    cfg = graph.config_for_map(bare, vessel=v)
    assert (cfg.delta, cfg.max_side, cfg.vessel_width) == (d.delta, d.max_side, v.beam)
    assert graph.config_for_map(bare, vessel=v, delta=0.5).delta == 0.5  # an override wins
    withdefaults = water_map(DIAGONAL, delta=2.0, max_side=8.0)
    assert (graph.config_for_map(withdefaults, vessel=v).delta, graph.config_for_map(withdefaults).delta) == (2.0, 2.0)


# ---------------------------------------------------------------------------------------
# the error names the narrowest gap where it is (issue 23: it named the workspace's corner)


def wall_map(axis: int, at: float, gap_centre: float, gap_width: float, side: float = 40.0, delta: float = 0.4):
    """A map document: a square workspace cut by a wall 1 m thick (along x for ``axis`` 0, along y
    for 1) at ``at``, with one gap ``gap_width`` wide centred at ``gap_centre``; and the gap as a box."""
    lo, hi = gap_centre - gap_width / 2, gap_centre + gap_width / 2
    if axis == 0:
        walls = [(0, at - 0.5, lo, at + 0.5), (hi, at - 0.5, side, at + 0.5)]
        gap = shapely.box(lo, at - 0.5, hi, at + 0.5)
    else:
        walls = [(at - 0.5, 0, at + 0.5, lo), (at - 0.5, hi, at + 0.5, side)]
        gap = shapely.box(at - 0.5, lo, at + 0.5, hi)
    doc = collection(
        feature("workspace", [ring(0, 0, side, side)]),
        *(feature("obstacle", [ring(*w)]) for w in walls),
        name="wall",
        graph_defaults={"delta": delta, "max_side": 4.0},
    )
    return doc, gap


def named_point(msg: str) -> tuple[float, float, float]:
    w, x, y = (
        float(v)
        for v in re.search(r"narrowest gap on the best path is ([\d.]+) m at \(([\d.-]+), ([\d.-]+)\)", msg).groups()
    )
    return w, x, y


@pytest.mark.parametrize(
    ("axis", "at", "gap_centre", "start", "goal"),
    [
        (0, 30.0, 20.0, (5.0, 5.0), (5.0, 38.0)),  # the case of the issue: reported at (0.1, 0.1)
        (0, 30.0, 3.0, (35.0, 5.0), (35.0, 38.0)),
        (0, 12.0, 36.5, (2.0, 2.0), (2.0, 20.0)),
        (1, 25.0, 8.0, (5.0, 35.0), (35.0, 35.0)),
    ],
)
def test_a_wall_with_one_gap_too_narrow_names_the_gap(axis, at, gap_centre, start, goal, tmp_path, capsys):
    """Through ``mpcgraph route``: one line, the gap's width and a point inside it (within one cell)."""
    from cli_checks import assert_user_error, run

    doc, gap = wall_map(axis, at, gap_centre, 0.3)
    path = tmp_path / "wall.geojson"
    path.write_text(json.dumps(doc))
    out = tmp_path / "route.json"
    argv = ["route", "--map", str(path), "--start", ",".join(map(str, start)), "--goal", ",".join(map(str, goal))]
    line = assert_user_error(capsys, run([*argv, "--out", str(out)]), "no water passage at least 0.4 m wide")
    w, x, y = named_point(line)
    assert 0.1 < w <= 0.3 and gap.distance(shapely.Point(x, y)) <= 0.4  # one grid cell (delta)
    assert not out.exists()


@st.composite
def walls_with_one_gap(draw):
    """A wall across a 20 m square at a random place and orientation, with one gap of known place and width."""
    axis = draw(st.sampled_from([0, 1]))
    at = draw(st.floats(5.0, 15.0))
    width = draw(st.floats(0.1, 0.35))  # the vessel needs 0.4 m: never fits
    centre = draw(st.floats(1.0, 19.0))
    return axis, round(at, 2), round(centre, 2), round(width, 3)


@settings(max_examples=15, deadline=None)
@given(walls_with_one_gap(), st.integers(0, 2**16))
def test_property_the_error_names_a_point_within_one_cell_of_the_gap(case, seed):
    axis, at, centre, width = case
    doc, gap = wall_map(axis, at, centre, width, side=20.0, delta=0.4)
    m = maps.map_from_geojson(doc)
    a, b = ((10.0, at - 4.0), (10.0, at + 4.0)) if axis == 0 else ((at - 4.0, 10.0), (at + 4.0, 10.0))
    g = graph.build_graph(m, graph.config_for_map(m, vessel_width=0.4), seed, points=(a, b))
    with pytest.raises(PlanningError, match="not reachable") as err:
        policy.plan(g, a, b, m)
    msg = str(err.value)
    # (a gap of 0.31 m can cover 4 raster cells of 0.1 m and be measured 0.4 m: then the error says
    # the repair phase did not join them, still naming the gap)
    if "narrower than" in msg:  # a gap finer than the raster: no place named, nothing to check
        return
    _, x, y = named_point(msg)
    assert gap.distance(shapely.Point(x, y)) <= g.params.delta_resolved, (msg, gap.bounds)


def test_the_repair_joins_only_the_water_the_mission_is_in_and_works_in_a_window_around_it(monkeypatch):
    """Two copies of the diagonal-channel water, 160 m apart, joined by a 0.4 m gully the vessel
    (1 m wide) cannot use: a mission in the lower one gets its channel bridged, the upper water is
    left as sampled, and the refined grids span a window around the lower water (a quarter of
    the map); a graph without start and goal repairs both."""
    far = shapely.affinity.translate(DIAGONAL, 0.0, 160.0)
    gully = shapely.box(9.8, 11.0, 10.2, 163.0)
    m = water_map(shapely.union_all([DIAGONAL, far, gully]), delta=2.0, max_side=8.0, name="two-waters")
    cfg = graph.config_for_map(m, vessel_width=1.0)
    worked: list[int] = []
    real = connectivity.check_repair_memory
    monkeypatch.setattr(connectivity, "check_repair_memory", lambda n, k: worked.append(n) or real(n, k))

    g = graph.build_graph(m, cfg, 0, points=(START, GOAL))
    new = g.rects[g.n_sampled :]
    assert len(new) > 0 and g.repair.level > 1 and g.repair.unresolved == 0
    assert np.all(new[:, 3] <= 40.0 + 1e-9), "a node was added in water the mission cannot reach"
    route_is_sound(m, g, policy.plan(g, START, GOAL, m))
    grid_cells = (40 / 2) * (200 / 2)
    assert worked and max(worked) <= grid_cells / 3, (worked, grid_cells)

    worked.clear()
    whole = graph.build_graph(m, cfg, 0)
    added = whole.rects[whole.n_sampled :]
    assert np.any(added[:, 1] >= 160.0) and np.any(added[:, 3] <= 40.0)  # both channels bridged
    assert whole.repair.unresolved == 0 and max(worked) >= 0.8 * grid_cells  # the extent of both waters
