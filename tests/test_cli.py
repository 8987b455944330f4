"""The ``mpcgraph`` command line, run in-process (plus one run of the installed console script)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from cases import BUILTIN_MAPS, BUILTIN_VESSELS
from cli_checks import assert_user_error, run
from mapdocs import collection, feature, ring, two_basins, write_json

from mpcgraph_lib import graph, maps, vessels

CONSOLE_SCRIPT = Path(sys.executable).parent / "mpcgraph"
ROUTE = ["route", "--map", "four-obstacles", "--seed", "1"]
START_GOAL = ["--start", "3,3", "--goal", "37,37"]


def strip_timing(doc: dict) -> dict:
    doc = dict(doc)
    for section in ("stopping", "repair"):
        if section in doc:
            doc[section] = {k: v for k, v in doc[section].items() if k != "wall_s"}
    return doc


# ---------------------------------------------------------------------------------------
# working commands


def test_maps_lists_the_builtin_maps(capsys):
    assert run(["maps"]) == 0
    out = capsys.readouterr().out
    listed = [line.split()[0] for line in out.splitlines()]
    assert listed == maps.builtin_maps()
    assert set(BUILTIN_MAPS) <= set(listed)


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_vessel_show_json(name, capsys):
    assert run(["vessel", "show", name, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in (
        "name",
        "n_thrusters",
        "M",
        "D_linear",
        "D_quadratic",
        "mass",
        "x_g",
        "added_mass",
        "T",
        "bounds",
        "coriolis",
    ):
        assert key in doc, key
    assert doc["name"] == name
    assert doc == json.loads(json.dumps(vessels.load_vessel(name).to_dict()))


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_vessel_show_text(name, capsys):
    assert run(["vessel", "show", name]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{name}:")
    assert "bounds" in out


def test_graph_writes_graph_json(tmp_path, capsys):
    out = tmp_path / "graph.json"
    assert run(["graph", "--map", "four-obstacles", "--seed", "1", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert {"nodes", "edges", "params", "stopping"} <= set(doc)
    assert {"id", "xmin", "ymin", "xmax", "ymax"} <= set(doc["nodes"][0])
    assert {"u", "v", "cost", "overlap", "ref"} <= set(doc["edges"][0])
    assert {"pc", "alpha", "gamma", "seed"} <= set(doc["params"]) and doc["params"]["seed"] == 1
    assert {"m_required", "samples", "failures_in_a_row", "wall_s"} <= set(doc["stopping"])
    # the file is the library's graph for that map and seed
    m = maps.load_map("four-obstacles")
    g = graph.build_graph(m, graph.config_for_map(m), 1)
    assert strip_timing(doc) == strip_timing(json.loads(json.dumps(g.to_dict())))
    assert not [p for p in tmp_path.iterdir() if p.name != "graph.json"]  # no temporary left behind


def test_graph_same_seed_same_file(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out in (a, b):
        assert run(["graph", "--map", "four-obstacles", "--seed", "1", "--out", str(out)]) == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert strip_timing(da) == strip_timing(db)
    c = tmp_path / "c.json"
    assert run(["graph", "--map", "four-obstacles", "--seed", "2", "--out", str(c)]) == 0
    assert json.loads(c.read_text())["nodes"] != da["nodes"]


def test_graph_options_reach_the_stopping_rule(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert run(["graph", "--map", "four-obstacles", "--pc", "0.9", "--alpha", "0.9", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["params"]["pc"] == 0.9 and doc["params"]["alpha"] == 0.9
    assert doc["stopping"]["m_required"] == graph.required_failures(0.9, 0.9)


def test_route_writes_route_json(tmp_path, capsys):
    out = tmp_path / "route.json"
    assert run(ROUTE + START_GOAL + ["--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    for key in ("start", "goal", "goal_node", "route", "refs", "headings", "cost_to_go"):
        assert key in doc, key
    assert doc["start"] == [3.0, 3.0] and doc["goal"] == [37.0, 37.0]
    assert {"id", "xmin", "ymin", "xmax", "ymax"} <= set(doc["goal_node"])
    assert doc["route"][-1] == doc["goal_node"]["id"]
    assert len(doc["refs"]) == len(doc["headings"]) == len(doc["route"])
    assert str(doc["route"][0]) in doc["cost_to_go"] and doc["cost_to_go"][str(doc["goal_node"]["id"])] == 0.0


def test_force_overwrites(tmp_path, capsys):
    out = tmp_path / "graph.json"
    out.write_text("old")
    assert run(["graph", "--map", "four-obstacles", "--out", str(out), "--force"]) == 0
    assert "nodes" in json.loads(out.read_text())


def test_terminal_differential_json(capsys):
    assert run(["terminal", "--vessel", "differential", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["exists"] is False
    assert "not stabilizable" in doc["reason"]


def test_terminal_differential_text(capsys):
    assert run(["terminal", "--vessel", "differential"]) == 0
    assert "no terminal ingredients" in capsys.readouterr().out


def test_run_with_the_ipopt_solver_says_so_in_its_summary(tmp_path, capsys):
    """``--solver`` selects the baseline NMPC solver; the choice is recorded with the run."""
    out = tmp_path / "run"
    assert run(["run", "--scenario", "fully-actuated", "--solver", "ipopt", "--no-rrd", "--out", str(out)]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["mpc"]["solver"] == "ipopt" and doc["success"] and doc["mpc"]["failures"] == 0
    assert "NMPC ipopt" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------
# user mistakes: exit 2, one line on stderr, nothing written


@pytest.fixture
def files(tmp_path, builtin_map):
    """Bad (and good) map files in tmp_path, and the four-obstacles map for obstacle coordinates."""
    m = builtin_map("four-obstacles")
    p = m.obstacles.geoms[0].representative_point()
    malformed = tmp_path / "malformed.geojson"
    malformed.write_text('{"type": "FeatureCollection", "features": [', encoding="utf-8")
    return {
        "malformed": malformed,
        "invalid": write_json(
            tmp_path / "invalid.geojson",
            collection(feature("workspace", [[[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]])),
        ),
        "unclosed": write_json(
            tmp_path / "unclosed.geojson", collection(feature("workspace", [ring(0, 0, 10, 10)[:-1] + [[0, 1]]]))
        ),
        "no-free": write_json(
            tmp_path / "no-free.geojson",
            collection(feature("workspace", [ring(0, 0, 10, 10)]), feature("obstacle", [ring(-1, -1, 11, 11)])),
        ),
        "two-basins": write_json(tmp_path / "two-basins.geojson", two_basins()),
        "obstacle": f"{p.x:.6f},{p.y:.6f}",
    }


BAD = {
    # name: (argv with {placeholders}, needles that the error line must contain)
    "unknown map": (["graph", "--map", "atlantis"], ["'atlantis'"]),
    "unknown map (route)": (["route", "--map", "atlantis", *START_GOAL], ["'atlantis'"]),
    "missing map file": (["graph", "--map", "{tmp}/nowhere.geojson"], ["nowhere.geojson", "not found"]),
    "unknown vessel": (["vessel", "show", "titanic"], ["'titanic'"]),
    "unknown vessel (terminal)": (["terminal", "--vessel", "titanic", "--json"], ["'titanic'"]),
    "malformed map file": (["graph", "--map", "{malformed}"], ["malformed.geojson", "not valid JSON"]),
    "invalid polygon": (["graph", "--map", "{invalid}"], ["invalid.geojson", "Self-intersection"]),
    "unclosed ring": (["graph", "--map", "{unclosed}"], ["unclosed.geojson", "not closed"]),
    "no free space": (["graph", "--map", "{no-free}"], ["no-free.geojson", "no free water"]),
    "start inside an obstacle": (
        ["route", "--map", "four-obstacles", "--start", "{obstacle}", "--goal", "37,37"],
        ["start", "inside an obstacle"],
    ),
    "goal inside an obstacle": (
        ["route", "--map", "four-obstacles", "--start", "3,3", "--goal", "{obstacle}"],
        ["goal", "inside an obstacle"],
    ),
    "start outside the workspace": (
        ["route", "--map", "four-obstacles", "--start=-5,3", "--goal", "37,37"],
        ["start (-5, 3)", "outside the workspace"],
    ),
    "goal outside the workspace": (
        ["route", "--map", "four-obstacles", "--start", "3,3", "--goal", "50,50"],
        ["goal (50, 50)", "outside the workspace"],
    ),
    "goal unreachable": (
        ["route", "--map", "{two-basins}", "--start", "3,5", "--goal", "17,5"],
        ["not reachable", "(17, 5)"],
    ),
    "start with a semicolon": (
        ["route", "--map", "four-obstacles", "--start", "3;3", "--goal", "37,37"],
        ["--start", "'3;3'"],
    ),
    "start not numbers": (
        ["route", "--map", "four-obstacles", "--start", "a,b", "--goal", "37,37"],
        ["--start", "'a,b'"],
    ),
    "start nan": (["route", "--map", "four-obstacles", "--start", "nan,1", "--goal", "37,37"], ["--start", "'nan,1'"]),
    "goal infinite": (["route", "--map", "four-obstacles", "--start", "3,3", "--goal", "inf,1"], ["--goal", "'inf,1'"]),
    "goal with three numbers": (
        ["route", "--map", "four-obstacles", "--start", "3,3", "--goal", "1,2,3"],
        ["--goal", "'1,2,3'"],
    ),
    "negative seed": (["graph", "--map", "four-obstacles", "--seed", "-1"], ["--seed", "'-1'"]),
    "seed not an integer": (["graph", "--map", "four-obstacles", "--seed", "1.5"], ["--seed", "'1.5'"]),
    "pc of one": (["graph", "--map", "four-obstacles", "--pc", "1"], ["--pc", "'1'"]),
    "alpha of zero": (["graph", "--map", "four-obstacles", "--alpha", "0"], ["--alpha", "'0'"]),
    "unknown command": (["sail"], ["'sail'"]),
}


def fill(argv: list[str], files: dict, tmp_path: Path) -> list[str]:
    table = {k: str(v) for k, v in files.items()} | {"tmp": str(tmp_path)}
    return [a.format(**table) for a in argv]


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(case, files, tmp_path, capsys):
    argv, needles = BAD[case]
    argv = fill(argv, files, tmp_path)
    out = tmp_path / "out.json"
    if argv[0] in ("graph", "route"):
        argv = argv + ["--out", str(out)]
    before = sorted(p.name for p in tmp_path.iterdir())
    code = run(argv)
    assert_user_error(capsys, code, *needles)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("cmd", ["graph", "route"])
def test_out_exists_without_force(cmd, tmp_path, capsys):
    out = tmp_path / "taken.json"
    out.write_text("keep me")
    argv = (["graph", "--map", "four-obstacles"] if cmd == "graph" else ROUTE + START_GOAL) + ["--out", str(out)]
    assert_user_error(capsys, run(argv), str(out), "already exists", "--force")
    assert out.read_text() == "keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["taken.json"]


@pytest.mark.parametrize("cmd", ["graph", "route"])
def test_out_is_a_directory(cmd, tmp_path, capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    argv = (["graph", "--map", "four-obstacles"] if cmd == "graph" else ROUTE + START_GOAL) + ["--out", str(folder)]
    assert_user_error(capsys, run(argv), str(folder), "folder")
    assert list(folder.iterdir()) == []


def test_out_in_a_missing_folder(tmp_path, capsys):
    out = tmp_path / "missing" / "graph.json"
    assert_user_error(capsys, run(["graph", "--map", "four-obstacles", "--out", str(out)]), "does not exist")
    assert not out.parent.exists()


def test_negative_coordinate_as_separate_argument(capsys):
    code = run(["route", "--map", "four-obstacles", "--start", "-5,3", "--goal", "37,37"])
    assert_user_error(capsys, code, "start (-5, 3)", "outside the workspace")


def test_console_script_reports_a_user_error_without_traceback(tmp_path):
    out = tmp_path / "route.json"
    proc = subprocess.run(
        [str(CONSOLE_SCRIPT), "route", "--map", "atlantis", *START_GOAL, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mpcgraph route: error:") and "'atlantis'" in lines[0]
    assert proc.stdout == ""
    assert not out.exists()


def test_no_repair_builds_the_papers_graph_and_route_says_why_it_fails(tmp_path, capsys):
    """A diagonal narrows (cells touch only at corners): --no-repair cannot route, the default can."""
    import shapely

    water = shapely.union_all(
        [shapely.box(2, 2, 12, 12), shapely.box(28, 28, 38, 38), shapely.LineString([(7, 7), (33, 33)]).buffer(1.5)]
    )
    ring_xy = [list(c) for c in shapely.geometry.polygon.orient(water, 1.0).exterior.coords]
    path = write_json(
        tmp_path / "narrows.geojson",
        collection(feature("workspace", [ring_xy]), name="narrows", graph_defaults={"delta": 2.0, "max_side": 8.0}),
    )
    out = tmp_path / "graph.json"
    assert run(["graph", "--map", str(path), "--no-repair", "--out", str(out)]) == 0
    assert "repair" not in json.loads(out.read_text())
    assert run(["graph", "--map", str(path), "--out", str(out), "--force"]) == 0
    rep = json.loads(out.read_text())["repair"]
    assert rep["nodes"] > 0 and rep["components_after"] == 1 and "repair phase" in capsys.readouterr().out
    route = ["route", "--map", str(path), "--start", "7,7", "--goal", "33,33"]
    assert run(route) == 0
    capsys.readouterr()
    assert_user_error(capsys, run(route + ["--no-repair"]), "without the repair phase")
