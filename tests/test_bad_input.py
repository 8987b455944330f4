"""Bad input through the command line that test_cli.py / test_montecarlo.py do not already cover.

Each case: exit code 2, one stderr line ``mpcgraph <cmd>: error: ...`` naming the value, and
nothing written.  No test here simulates a mission: every case fails before the simulation
(the start/goal cases before the NMPC is even built, which a monkeypatch checks).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from cli_checks import assert_user_error, run
from mapdocs import collection, feature, ring, write_json

from mpcgraph_lib import maps, simulate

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
        assert ("json.loads(path.read_bytes())" if mod == "maps" else "tomllib.loads(path.read_text(") in text
