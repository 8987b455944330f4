"""Bad input through the command line that test_cli.py / test_montecarlo.py do not already cover.

Each case: exit code 2, one stderr line ``mpcgraph <cmd>: error: ...`` naming the value, and
nothing written.  No test here simulates a mission: every case fails before the simulation
(the start/goal cases before the NMPC is even built, which a monkeypatch checks).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest
from cli_checks import assert_user_error, run
from mapdocs import collection, feature, ring, write_json

from mpcgraph_lib import maps, simulate, vessels

FOUR = ["--map", "four-obstacles", "--vessel", "fully-actuated"]
OBSTACLE_POINT = "13,11"  # inside the first obstacle of four-obstacles (its representative point)


def tree(root: Path) -> list[tuple[str, int]]:
    """Every path below ``root`` with its size (folders as -1): a snapshot to compare."""
    return sorted((str(p.relative_to(root)), -1 if p.is_dir() else p.stat().st_size) for p in root.rglob("*"))


@pytest.fixture
def no_nmpc(monkeypatch):
    """Fail the test if a command builds the NMPC (the slow part) before refusing its input."""

    def refuse(*args, **kwargs):
        raise AssertionError("the NMPC was built before the bad input was refused")

    monkeypatch.setattr(simulate, "NodeMPC", refuse)


# ---------------------------------------------------------------------------------------
# maps


def test_map_of_several_hundred_mb_is_refused_by_size(tmp_path, capsys):
    big = tmp_path / "huge.geojson"
    with open(big, "wb") as f:
        f.truncate(300 * 2**20)  # sparse: 300 MB of size, no disk used, never read
    before = tree(tmp_path)
    out = tmp_path / "graph.json"
    code = run(["graph", "--map", str(big), "--out", str(out)])
    assert_user_error(capsys, code, "huge.geojson", str(300 * 2**20), f"limit of {maps.MAX_MAP_BYTES} bytes")
    assert tree(tmp_path) == before


def test_vessel_file_of_gigabytes_is_refused_by_size(tmp_path, capsys):
    big = tmp_path / "huge.toml"
    with open(big, "wb") as f:
        f.truncate(3 * 2**30)  # sparse: 3 GB of size, never read whole
    code = run(["vessel", "show", str(big)])
    assert_user_error(capsys, code, "huge.toml", f"limit of {vessels.MAX_VESSEL_BYTES} bytes")


def test_map_of_too_many_vertices_is_refused_naming_the_limit(tmp_path, capsys):
    n = maps.MAX_MAP_VERTICES + 10
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    circle = np.column_stack([50 + 40 * np.cos(t), 50 + 40 * np.sin(t)]).round(3).tolist()
    path = write_json(tmp_path / "dense.geojson", collection(feature("workspace", [[*circle, circle[0]]])))
    code = run(["graph", "--map", str(path)])
    assert_user_error(capsys, code, "dense.geojson", f"more than {maps.MAX_MAP_VERTICES} vertices", "simplify")


def test_grid_beyond_the_memory_limit_is_refused_before_rasterising(tmp_path, capsys):
    from mpcgraph_lib import cellgrid

    doc = collection(feature("workspace", [ring(0, 0, 1000, 1000)]), name="fine", graph_defaults={"delta": 0.01})
    path = write_json(tmp_path / "fine.geojson", doc)
    code = run(["graph", "--map", str(path)])
    assert_user_error(capsys, code, "100000 x 100000 cells", f"limit of {cellgrid.MAX_GRID_BYTES // 2**20} MiB")


def test_forward_only_vessel_has_no_terminal_ingredients_with_the_reason(tmp_path, capsys):
    """F_min = 0 (and a speed bound of ~0) put the rest point on a bound: no terminal region,
    said in one line (exit 0: it is an answer), instead of a division by zero."""
    from mpcgraph_lib.resources import data_dir

    text = (data_dir("vessels") / "fully-actuated.toml").read_text()
    for bound, new in (("F_min", "0.0"), ("u_max", "1e-12")):
        path = tmp_path / f"{bound}.toml"
        path.write_text(re.sub(rf"^{bound} = {{ value = [-0-9.e]+", f"{bound} = {{ value = {new}", text, flags=re.M))
        assert run(["terminal", "--vessel", str(path)]) == 0
        out, err = capsys.readouterr()
        assert err == "" and out.count("\n") == 1, (out, err)
        assert f"the rest point lies on the bound {bound} = {float(new):g}" in out, out


# ---------------------------------------------------------------------------------------
# commands


def test_run_unknown_scenario(tmp_path, capsys, no_nmpc):
    out = tmp_path / "out"
    assert_user_error(
        capsys, run(["run", "--scenario", "titanic", "--out", str(out)]), "unknown scenario 'titanic'", "fully-actuated"
    )
    assert not out.exists()


def test_montecarlo_unknown_scenario(tmp_path, capsys):
    out = tmp_path / "study"
    assert_user_error(
        capsys,
        run(["montecarlo", "--scenario", "titanic", "--runs", "2", "--out", str(out), "--quiet"]),
        "unknown scenario 'titanic'",
    )
    assert not out.exists()


def test_run_unknown_solver(tmp_path, capsys, no_nmpc):
    out = tmp_path / "out"
    assert_user_error(
        capsys,
        run(["run", "--scenario", "fully-actuated", "--solver", "osqp", "--out", str(out)]),
        "unknown solver 'osqp'",
        "rti",
        "ipopt",
    )
    assert not out.exists()


def test_montecarlo_unknown_solver(tmp_path, capsys):
    out = tmp_path / "study"
    assert_user_error(
        capsys,
        run(["montecarlo", "--scenario", "differential", "--solver", "", "--runs", "2", "--out", str(out), "--quiet"]),
        "unknown solver ''",
    )
    assert not out.exists()


def test_montecarlo_runs_minus_three(tmp_path, capsys):
    out = tmp_path / "study"
    code = run(["montecarlo", "--scenario", "fully-actuated", "--runs", "-3", "--out", str(out), "--quiet"])
    assert_user_error(capsys, code, "--runs", "expected a positive integer", "'-3'")
    assert not out.exists()


@pytest.mark.parametrize("snr, shown", [("-1", "-1.0"), ("nan", "'nan'")])
def test_montecarlo_snr_not_positive_or_nan(snr, shown, tmp_path, capsys):
    out = tmp_path / "study"
    code = run(
        ["montecarlo", "--scenario", "fully-actuated", "--runs", "2", "--snr", snr, "--out", str(out), "--quiet"]
    )
    assert_user_error(capsys, code, "--snr", shown)
    assert not out.exists()


@pytest.mark.parametrize("snr, shown", [("0", "0.0"), ("-1", "-1.0"), ("nan", "'nan'")])
def test_run_snr_not_positive_or_nan(snr, shown, tmp_path, capsys, no_nmpc):
    out = tmp_path / "out"
    code = run(["run", "--scenario", "fully-actuated", f"--snr={snr}", "--out", str(out)])
    assert_user_error(capsys, code, "--snr", shown)
    assert not out.exists()


def test_run_out_is_a_file(tmp_path, capsys, no_nmpc):
    out = tmp_path / "results"
    out.write_text("keep me")
    assert_user_error(capsys, run(["run", "--scenario", "fully-actuated", "--out", str(out)]), str(out), "is a file")
    assert out.read_text() == "keep me" and tree(tmp_path) == [("results", 7)]


def test_run_out_under_a_regular_file_cannot_be_created(tmp_path, capsys, no_nmpc):
    blocker = tmp_path / "plain-file"
    blocker.write_text("x")
    out = blocker / "sub"
    assert_user_error(
        capsys, run(["run", "--scenario", "fully-actuated", "--out", str(out)]), str(out), "cannot be created"
    )
    assert tree(tmp_path) == [("plain-file", 1)]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores folder permissions")
def test_run_out_in_a_read_only_folder(tmp_path, capsys, no_nmpc):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        out = locked / "sub"
        assert_user_error(
            capsys, run(["run", "--scenario", "fully-actuated", "--out", str(out)]), str(out), "not writable"
        )
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


def test_run_out_already_holds_results(tmp_path, capsys, no_nmpc):
    out = tmp_path / "done"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    before = tree(tmp_path)
    assert_user_error(
        capsys,
        run(["run", "--scenario", "fully-actuated", "--out", str(out)]),
        str(out),
        "already holds results",
        "--force",
    )
    assert tree(tmp_path) == before and (out / "summary.json").read_text() == "{}"


POINTS = {
    "start in an obstacle": (
        ["--start", f"{OBSTACLE_POINT},0", "--goal", "37,37"],
        ["start (13, 11)", "inside an obstacle"],
    ),
    "goal in an obstacle": (["--start", "3,3,0", "--goal", OBSTACLE_POINT], ["goal (13, 11)", "inside an obstacle"]),
    "start outside the workspace": (
        ["--start", "-5,3,0", "--goal", "37,37"],
        ["start (-5, 3)", "outside the workspace"],
    ),
    "goal outside the workspace": (["--start", "3,3,0", "--goal", "50,41"], ["goal (50, 41)", "outside the workspace"]),
}


@pytest.mark.parametrize("case", sorted(POINTS))
def test_run_start_or_goal_not_in_free_water_fails_before_the_nmpc(case, tmp_path, capsys, no_nmpc):
    extra, needles = POINTS[case]
    out = tmp_path / "out"
    code = run(["run", *FOUR, *extra, "--out", str(out)])
    assert_user_error(capsys, code, *needles)
    assert not out.exists()


@pytest.mark.parametrize(
    "key, value",
    [
        ("gamma", "a"),
        ("clearance", None),
        ("delta", 5e-324),
        ("gamma", 1e308),
        ("pc", 1.0),
        ("min_side_cells", True),
        ("max_side", [4]),
        ("max_side_frac", float("inf")),
    ],
)
def test_graph_defaults_of_wrong_type_or_absurd_size_name_the_key(key, value, tmp_path, capsys):
    doc = collection(feature("workspace", [ring(0, 0, 20, 10)]), name="bad-defaults", graph_defaults={key: value})
    path = write_json(tmp_path / "bad.geojson", doc)
    assert_user_error(capsys, run(["graph", "--map", str(path)]), "graph_defaults", key, repr(value)[:6])


@pytest.mark.parametrize("cmd", ["graph", "route"])
@pytest.mark.parametrize("kind", ["character device", "fifo"])
def test_force_never_replaces_a_device_or_a_fifo(cmd, kind, tmp_path, capsys):
    if kind == "fifo":
        target = tmp_path / "pipe"
        os.mkfifo(target)
    else:
        target = Path("/dev/null")
    argv = [cmd, "--map", "four-obstacles", "--out", str(target), "--force"]
    if cmd == "route":
        argv += ["--start", "3,3", "--goal", "37,37"]
    # /dev is refused as a whole (a pseudo file system); a FIFO elsewhere as not a regular file
    needle = "is not a regular file" if kind == "fifo" else "kernel pseudo file system"
    assert_user_error(capsys, run(argv), str(target), needle)
    mode = target.stat().st_mode
    assert stat.S_ISFIFO(mode) if kind == "fifo" else stat.S_ISCHR(mode)


@pytest.mark.parametrize(
    "argv",
    [
        ["graph", "--map", "four-obstacles", "--out", "/proc/mpcgraph-graph.json"],
        ["graph", "--map", "four-obstacles", "--out", "/sys/kernel/mpcgraph.json", "--force"],
        ["run", "--scenario", "fully-actuated", "--out", "/proc/mpcgraph-run"],
        ["montecarlo", "--scenario", "fully-actuated", "--runs", "2", "--out", "/sys/mpcgraph-study", "--quiet"],
    ],
)
def test_out_under_proc_or_sys_is_one_line(argv, capsys, no_nmpc):
    assert_user_error(capsys, run(argv), "--out", "kernel pseudo file system")


def test_view_port_out_of_range(tmp_path, capsys):
    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"")
    assert_user_error(capsys, run(["view", str(rrd), "--web", "--port", "99999"]), "--port", "'99999'")


def test_unreachable_scheduler_leaves_nothing_behind(tmp_path, capsys):
    out = tmp_path / "study"
    out.mkdir()
    code = run(
        ["montecarlo", "--scenario", "fully-actuated", "--runs", "2", "--scheduler", "tcp://127.0.0.1:1",
         "--out", str(out), "--quiet"]
    )  # fmt: skip
    assert_user_error(capsys, code, "--scheduler", "cannot reach the Dask scheduler")
    assert list(out.iterdir()) == []


def test_library_errors_name_arguments_and_the_cli_names_flags(tmp_path, capsys):
    from mpcgraph_lib.errors import ConfigError
    from mpcgraph_lib.files import prepare_out_dir

    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(ConfigError) as info:
        prepare_out_dir(tmp_path, "summary.json")
    assert "--" not in str(info.value) and "set force to overwrite" in str(info.value)
    code = run(["run", "--scenario", "fully-actuated", "--out", str(tmp_path)])
    assert_user_error(capsys, code, f"--out {str(tmp_path)!r}", "use --force to overwrite")


# ---------------------------------------------------------------------------------------
# faults and safety not covered elsewhere


def test_outputs_are_written_to_a_temporary_name_and_renamed(tmp_path, monkeypatch):
    from mpcgraph_lib import files

    dest = tmp_path / "graph.json"
    dest.write_text("old")
    renames = []
    real_replace = os.replace

    def spy(src, dst):
        renames.append((Path(src), Path(dst), Path(src).read_text()))
        real_replace(src, dst)

    monkeypatch.setattr(files.os, "replace", spy)
    files.write_json_atomic(dest, {"a": 1})
    [(src, dst, text)] = renames
    assert dst == dest and src.parent == dest.parent and src.name.startswith(".graph.json.") and src.suffix == ".tmp"
    assert text == dest.read_text() == '{\n "a": 1\n}\n'

    def broken(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(files.os, "replace", broken)
    with pytest.raises(OSError):
        files.write_json_atomic(dest, {"a": 2})
    assert dest.read_text() == '{\n "a": 1\n}\n'  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["graph.json"]  # no temporary left


def test_library_never_unpickles_or_executes_input():
    """Static check of every module: no pickle-like or YAML loader, no eval/exec, files parsed as JSON/TOML only."""
    import ast

    import mpcgraph_lib

    banned_modules = {"pickle", "cPickle", "marshal", "shelve", "dill", "cloudpickle", "joblib", "yaml"}
    banned_calls = {"eval", "exec", "compile", "__import__", "execfile"}
    for src in sorted(Path(mpcgraph_lib.__file__).parent.glob("*.py")):
        tree_ = ast.parse(src.read_text(encoding="utf-8"))
        for node in ast.walk(tree_):
            if isinstance(node, ast.Import):
                assert not {a.name.split(".")[0] for a in node.names} & banned_modules, (src.name, node.lineno)
            elif isinstance(node, ast.ImportFrom):
                assert (node.module or "").split(".")[0] not in banned_modules, (src.name, node.lineno)
            elif isinstance(node, ast.Call):
                if isinstance(node.func, ast.Name):
                    assert node.func.id not in banned_calls, (src.name, node.lineno)
                for kw in node.keywords:
                    assert not (kw.arg == "allow_pickle" and getattr(kw.value, "value", False)), (src.name, node.lineno)
    for mod in ("maps", "vessels"):
        text = (Path(mpcgraph_lib.__file__).parent / f"{mod}.py").read_text(encoding="utf-8")
        # the file's bytes (read with a size bound) are parsed as JSON or TOML and nothing else
        assert ("json.loads(data)" if mod == "maps" else "tomllib.loads(data.decode(") in text


# ---------------------------------------------------------------------------------------
# memory of graph building and repair (issue 23)


def test_graph_building_beyond_the_address_space_limit_is_refused_in_one_line(tmp_path):
    """A 220 m square at delta = 0.05 m (19.4 M cells) under ``ulimit -v`` of 2 GiB: refused before
    anything is allocated, naming delta; before, the process ran into the limit (glibc abort /
    MemoryError traceback after minutes)."""
    import resource
    import subprocess
    import sys
    import time

    doc = collection(feature("workspace", [ring(0, 0, 220, 220)]), name="sea", graph_defaults={"delta": 0.05})
    path = write_json(tmp_path / "sea.geojson", doc)
    out = tmp_path / "graph.json"

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 * 2**30, 2 * 2**30))

    cmd = [sys.executable, "-m", "mpcgraph_lib.cli", "graph", "--map", str(path), "--out", str(out)]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, preexec_fn=cap, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("mpcgraph graph: error: delta = 0.05 m gives 4400 x 4400 cells: building the graph")
    assert proc.stderr.count("\n") == 1 and "MiB this process can still allocate" in proc.stderr
    assert "choose a coarser expansion step" in proc.stderr
    assert time.monotonic() - t0 < 30 and not out.exists()


def test_a_refined_repair_grid_beyond_the_memory_left_is_refused_naming_the_repair(monkeypatch):
    """The repair refines the grid of a diagonal channel; with little memory left that level is
    refused in one line (it is checked before each refined grid is allocated)."""
    import shapely

    from mpcgraph_lib import connectivity, graph, resources
    from mpcgraph_lib.errors import ConfigError

    a, b = (7.0, 7.0), (33.0, 33.0)
    water = shapely.union_all(
        [
            shapely.box(2, 2, 12, 12),
            shapely.box(28, 28, 38, 38),
            shapely.LineString([a, b]).buffer(1.5, cap_style="flat"),
        ]
    )
    coords = shapely.geometry.mapping(shapely.geometry.polygon.orient(water, 1.0))["coordinates"]
    doc = collection(
        feature("workspace", [[list(p) for p in r] for r in coords]), graph_defaults={"delta": 2.0, "max_side": 8.0}
    )
    m = maps.map_from_geojson(doc)
    cfg = graph.config_for_map(m, vessel_width=1.0)
    assert graph.build_graph(m, cfg, 0, points=(a, b)).repair.level > 1  # it does refine
    # room for the sampling grid and the repair's first grid, not for the refined one
    n = int(round(36 / 2)) ** 2
    room = n * (graph.BYTES_PER_CELL + connectivity.REPAIR_BYTES_PER_CELL) + 1
    monkeypatch.setattr(connectivity, "memory_available", lambda: room)
    monkeypatch.setattr(resources, "memory_available", lambda: room)
    with pytest.raises(ConfigError, match=r"the repair phase needs the grid refined x2 \(1296 cells.*--no-repair"):
        graph.build_graph(m, cfg, 0, points=(a, b))


@pytest.mark.parametrize("command", ["graph", "map import"])
def test_a_max_side_the_repair_cannot_start_with_is_refused_before_allocating(command, tmp_path, capsys):
    """max_side = 1e-6 m on a 2.2 m grid: the repair's first grid was refined x2^22 and allocated
    regardless (77 GiB, a traceback); now one line, from graph and from map import alike."""
    if command == "graph":
        doc = collection(
            feature("workspace", [ring(0, 0, 220, 220)]), name="sea", graph_defaults={"delta": 2.2, "max_side": 1e-6}
        )
        path = write_json(tmp_path / "sea.geojson", doc)
        argv = ["graph", "--map", str(path), "--out", str(tmp_path / "g.json")]
    else:
        pytest.importorskip("pyproj")
        argv = ["map", "import", "--bbox", "-140.1,10.0,-140.0,10.1", "--max-side", "1e-6"]
        argv += ["--out", str(tmp_path / "g.json")]
    line = assert_user_error(capsys, run(argv), "max_side = 1e-06 m is less than two grid cells", "MAX_REPAIR_CELLS")
    assert "choose max_side >= 4." in line and not (tmp_path / "g.json").exists()
