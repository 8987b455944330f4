"""Monte Carlo studies: the same results whatever the workers, resumable files, summary and interval.

Full missions take seconds each, so every study here runs the paper's fully actuated scenario
cut to 2 s (20 steps, every run ends by timeout).  The results table then barely tells runs
apart, so the runs are also compared by their recorded paths (``trajectories/seed_*.npy``),
which depend on every noise draw.  The local worker-count comparison keeps the scenario's LQR
terminal ingredients (computed again in every worker process, a few seconds each); the Dask and
resume tests use the ``scaled-q`` terminal, which skips that computation and starts a worker in
about a second.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from cases import repr_before_added_fields
from hypothesis import given
from hypothesis import strategies as st
from processes import proc_stats
from rrd_read import assert_same_run, entity_paths
from scipy.stats import norm

from mpcgraph_lib import executors, montecarlo, scenarios, studyfolder
from mpcgraph_lib.cli import main
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.montecarlo import COLUMNS, StudyConfig, read_results, run_many, summarize, wilson_interval
from mpcgraph_lib.mpc import SOLVERS

_BASE = scenarios.get_scenario("fully-actuated")
#: The brief's short scenario: the real one, 2 s long.
SHORT = dataclasses.replace(_BASE, t_max=2.0)
#: The same without the (slow, per worker) LQR terminal ingredients, for the file-handling tests.
FAST = dataclasses.replace(SHORT, mpc=dataclasses.replace(SHORT.mpc, terminal="scaled-q"))
RUNS = 6
TIMING = "solve_ms_median"


def table(out: Path) -> list[dict[str, str]]:
    """``results.csv`` as a list of dicts of strings (header checked)."""
    with open(out / "results.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and tuple(rows[0]) == COLUMNS
    return rows


def without_timing(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != TIMING} for r in rows]


def paths(out: Path) -> dict[str, np.ndarray]:
    return {p.name: np.load(p) for p in sorted((out / "trajectories").glob("seed_*.npy"))}


def assert_same_study(a: Path, b: Path) -> None:
    """Same rows (apart from timing) in the same order, and bit-identical recorded paths."""
    ra, rb = table(a), table(b)
    assert [r["seed"] for r in ra] == [r["seed"] for r in rb]
    assert without_timing(ra) == without_timing(rb)
    pa, pb = paths(a), paths(b)
    assert sorted(pa) == sorted(pb) == [f"seed_{int(r['seed']):06d}.npy" for r in ra]
    for name in pa:
        assert np.array_equal(pa[name], pb[name]), name


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    """The reference: 6 runs of the short LQR scenario on one local worker."""
    out = tmp_path_factory.mktemp("mc") / "short-1w"
    summary = run_many(StudyConfig(SHORT, snr=1.0), RUNS, out, workers=1, progress=False)
    return out, summary


@pytest.fixture(scope="module")
def fast_study(tmp_path_factory):
    """6 runs of the fast variant on one local worker (the resume tests' reference)."""
    out = tmp_path_factory.mktemp("mc") / "fast-1w"
    summary = run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=1, progress=False)
    return out, summary


# ---------------------------------------------------------------------------------------
# same results whatever runs them


def test_reference_study_is_complete_and_seeded(short_study):
    out, summary = short_study
    rows = table(out)
    assert [int(r["seed"]) for r in rows] == list(range(RUNS))
    assert all(r["reason"] in ("goal", "collision", "left_workspace", "timeout", "solver") for r in rows)
    # every run saturates at most at 25 N; the noise makes each seed's path its own
    assert all(float(r["max_abs_applied_N"]) <= SHORT.saturation for r in rows)
    p = list(paths(out).values())
    assert len(p) == RUNS
    assert all(not np.array_equal(p[0], q) for q in p[1:])
    # nothing half-written is left behind
    assert not list(out.glob(".*.tmp")) and not list((out / "trajectories").glob(".*"))


def test_two_local_workers_give_the_same_study(short_study, tmp_path):
    out = tmp_path / "short-2w"
    s = run_many(StudyConfig(SHORT, snr=1.0), RUNS, out, workers=2, progress=False)
    assert s["workers"] == 2
    assert_same_study(short_study[0], out)


@pytest.mark.parametrize("solver", [s for s in SOLVERS if s != SHORT.mpc.solver])
def test_every_other_solver_path_gives_the_same_study_with_1_and_2_workers(solver, tmp_path):
    """The other NMPC solver paths (the default is the test above) give the same rows and
    bit-identical paths with one and two local workers; the summary names the path."""
    sc = dataclasses.replace(FAST, mpc=dataclasses.replace(FAST.mpc, solver=solver))
    one = run_many(StudyConfig(sc, snr=1.0), 3, tmp_path / "1w", workers=1, progress=False)
    two = run_many(StudyConfig(sc, snr=1.0), 3, tmp_path / "2w", workers=2, progress=False)
    assert one["mpc"]["solver"] == two["mpc"]["solver"] == solver
    assert_same_study(tmp_path / "1w", tmp_path / "2w")


def own_listening_sockets() -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of the TCP sockets listening in this process tree."""
    procs = {pid: int(f[1]) for pid, f in proc_stats().items()}
    tree, grew = {os.getpid()}, True
    while grew:
        new = {pid for pid, ppid in procs.items() if ppid in tree} - tree
        tree |= new
        grew = bool(new)
    inodes = set()
    for pid in tree:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            continue
    found = []
    for table_file in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table_file).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A: LISTEN
                found.append(f[1].split(":")[0])
    return found


LOOPBACK = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1


# the scheduler's HTTP endpoint binds 127.0.0.1:8787 even without a dashboard; two clusters at
# once (pytest -n 2) make the second one move to another port, with this warning
@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
def test_dask_local_cluster_gives_the_same_study(fast_study, tmp_path):
    """Through a real Dask cluster (the fast variant: what is tested is the Dask path, not the MPC)."""
    distributed = pytest.importorskip("dask.distributed", reason="dask[distributed] is an optional extra")
    out = tmp_path / "fast-dask"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        listening = own_listening_sockets()
        s = run_many(StudyConfig(FAST, snr=1.0), RUNS, out, scheduler=address, progress=False)
    # nothing of the cluster listens beyond the loopback interface
    assert listening and set(listening) <= LOOPBACK, listening
    assert s["scheduler"] == address
    assert s["workers"] == 2  # the cluster's worker threads, not 1
    assert_same_study(fast_study[0], out)
    # the workers sent their runs' recordings back (every short run times out: all are recorded)
    local = sorted(p.name for p in (fast_study[0] / "runs").iterdir())
    assert local == sorted(p.name for p in (out / "runs").iterdir()) == [f"{s}.rrd" for s in range(RUNS)]
    for name in local:
        assert_same_run(fast_study[0] / "runs" / name, out / "runs" / name)
    assert entity_paths(fast_study[0] / "study.rrd") == entity_paths(out / "study.rrd")


def test_dask_task_keys_tell_studies_apart(monkeypatch):
    """Two studies on one cluster must never share a task key for the same seed (the scheduler
    would hand one study the other's result); a fake client records the keys."""
    import dask.distributed as dd

    submitted: list[str] = []

    class Done:
        def __init__(self, value):
            self.value = value

        def result(self):
            return self.value

    class FakeClient:
        def __init__(self, address, timeout=None):
            pass

        def nthreads(self):
            return {"tcp://127.0.0.1:1": 1, "tcp://127.0.0.1:2": 2}

        def submit(self, fn, run, seed, key=None, pure=True, retries=0):
            assert fn is executors._call and run[0] is montecarlo.run_one_seed and not pure and retries >= 1
            submitted.append(key)
            return Done({"seed": seed})

        def close(self):
            pass

    class Completed:
        """as_completed: hands out the futures in order, taking more as they are added."""

        def __init__(self, futures):
            self.futures = list(futures)

        def add(self, future):
            self.futures.append(future)

        def __iter__(self):
            while self.futures:
                # bounded memory: never more tasks in flight than a few per worker thread
                assert len(self.futures) <= executors.IN_FLIGHT_PER_WORKER * 3
                yield self.futures.pop(0)

    monkeypatch.setattr(dd, "as_completed", Completed)
    studies = [
        StudyConfig(FAST, 1.0),
        StudyConfig(FAST, 1.0, snr_db=True),
        StudyConfig(FAST, 4.0),
        StudyConfig(dataclasses.replace(FAST, t_max=3.0), 1.0),
        StudyConfig(SHORT, 1.0),
    ]
    keys = []
    for cfg in studies:
        info: dict = {}
        submitted.clear()
        client = FakeClient("tcp://127.0.0.1:1")
        rows = list(montecarlo._results(cfg, "none", iter(range(20)), 3, client, print, info))
        assert [r["seed"] for r in rows] == list(range(20)) and info["workers"] == 3
        assert len(set(submitted)) == 20
        keys.append(list(submitted))
    for seed in range(3):
        assert len({k[seed] for k in keys}) == len(studies), [k[seed] for k in keys]


# ---------------------------------------------------------------------------------------
# resuming


def test_extending_a_study_runs_only_the_new_seeds(fast_study, tmp_path):
    out = tmp_path / "grow"
    cfg = StudyConfig(FAST, snr=1.0)
    first = run_many(cfg, 3, out, workers=1, progress=False)
    assert first["runs"] == 3
    head = (out / "results.csv").read_text().splitlines()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "trajectories").glob("seed_*.npy")}
    assert len(stamps) == 3
    second = run_many(cfg, RUNS, out, workers=1, progress=False)
    assert second["runs"] == RUNS
    assert_same_study(fast_study[0], out)
    # the first three rows (timing included) and their paths are the ones from the first call
    assert (out / "results.csv").read_text().splitlines()[:4] == head
    assert {n: (out / "trajectories" / n).stat().st_mtime_ns for n in stamps} == stamps


def test_a_write_cut_short_leaves_no_temporary_file(fast_study, tmp_path):
    """A signal inside an atomic write (between ``mkstemp`` and the rename) leaves its temporary
    file; the study that resumes removes it (the folder's lock makes the study its only writer)
    and ends with the reference result and no ``.tmp`` file in the folder."""
    out = tmp_path / "cut"
    cfg = StudyConfig(FAST, snr=1.0)
    run_many(cfg, 3, out, workers=1, progress=False)
    left = [out / "trajectories" / ".seed_000004.npy.x1y2z3.tmp", out / ".results.csv.q9w8e7.tmp"]
    for p in left:
        p.write_bytes(b"\x93NUMPY half a write")
    run_many(cfg, RUNS, out, workers=1, progress=False)
    assert_same_study(fast_study[0], out)
    assert not list(out.rglob("*.tmp"))


def test_resume_drops_torn_and_garbage_lines_and_keeps_finished_runs(fast_study, tmp_path):
    ref, _ = fast_study
    out = tmp_path / "torn"
    shutil.copytree(ref, out)
    lines = (ref / "results.csv").read_text().splitlines(keepends=True)
    header, done, torn_src = lines[0], lines[1:3], lines[3]
    # seed 2's line cut inside its last field: it would parse (with a wrong value) if the
    # missing newline were not taken as the sign of a torn write
    torn = torn_src.rstrip("\n")[:-3]
    assert len(next(csv.reader([torn]))) == len(COLUMNS)
    garbage = ["\0\0\0\0\0\0\n", "3,0,timeout,not-a-number,20,0,1.0,0,0,0,25.0\n", "4,0,timeout\n"]
    (out / "results.csv").write_text(header + "".join(done) + "".join(garbage) + torn)
    assert [r["seed"] for r in read_results(out / "results.csv")] == [0, 1]
    (out / "summary.json").unlink()
    kept = {f"seed_{s:06d}.npy": (out / "trajectories" / f"seed_{s:06d}.npy").stat().st_mtime_ns for s in (0, 1)}
    for s in range(2, RUNS):
        (out / "trajectories" / f"seed_{s:06d}.npy").unlink()

    s = run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=1, progress=False)

    text = (out / "results.csv").read_text()
    assert "\0" not in text and "not-a-number" not in text and text.endswith("\n")
    assert text.count("\n") == RUNS + 1
    assert_same_study(ref, out)
    # finished seeds were not run again: same lines (timing included) and untouched path files
    assert text.splitlines(keepends=True)[1:3] == done
    assert {n: (out / "trajectories" / n).stat().st_mtime_ns for n in kept} == kept
    assert s["runs"] == RUNS and (out / "summary.json").is_file()


def test_a_complete_study_run_again_changes_nothing(fast_study, tmp_path):
    out = tmp_path / "again"
    shutil.copytree(fast_study[0], out)
    before = (out / "results.csv").read_bytes()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "trajectories").glob("*.npy")}
    s = run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=1, progress=False)
    assert (out / "results.csv").read_bytes() == before
    assert {p.name: p.stat().st_mtime_ns for p in (out / "trajectories").glob("*.npy")} == stamps
    assert s["successes"] == fast_study[1]["successes"] and s["reasons"] == fast_study[1]["reasons"]


@pytest.mark.parametrize(
    "change", [{"snr": 4.0}, {"snr_db": True}, {"seed_base": 10}, {"scenario": dataclasses.replace(FAST, t_max=3.0)}]
)
def test_other_settings_in_out_are_refused(fast_study, tmp_path, change):
    out = tmp_path / "other"
    shutil.copytree(fast_study[0], out)
    snapshot = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    cfg = dataclasses.replace(StudyConfig(FAST, snr=1.0), **change)
    with pytest.raises(ConfigError, match="other settings.*set force"):
        run_many(cfg, 2, out, workers=1, progress=False)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == snapshot


def test_force_discards_the_other_study(fast_study, tmp_path):
    out = tmp_path / "forced"
    shutil.copytree(fast_study[0], out)
    cfg = StudyConfig(FAST, snr=4.0)
    s = run_many(cfg, 2, out, workers=1, progress=False, force=True)
    assert s["snr"] == 4.0 and s["runs"] == 2
    assert [r["seed"] for r in table(out)] == ["0", "1"]
    assert json.loads((out / "study.json").read_text()) == json.loads(json.dumps(cfg.identity()))
    # no path of the discarded study is left to be mistaken for this one's
    assert sorted(paths(out)) == ["seed_000000.npy", "seed_000001.npy"]
    assert not np.array_equal(paths(out)["seed_000000.npy"], paths(fast_study[0])["seed_000000.npy"])


# ---------------------------------------------------------------------------------------
# summary and interval

Z95 = float(norm.ppf(0.975))


def wilson_reference(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson interval as the roots of (k/n - p)^2 = z^2 p (1 - p) / n (the score test inverted)."""
    a, b, c = n + z * z, -(2 * k + z * z), k * k / n
    disc = max(b * b - 4 * a * c, 0.0)
    return (-b - math.sqrt(disc)) / (2 * a), (-b + math.sqrt(disc)) / (2 * a)


def test_summary_json_fields(short_study):
    out, returned = short_study
    s = json.loads((out / "summary.json").read_text())
    rows = table(out)
    assert s["runs"] == len(rows) == RUNS
    assert s["successes"] == sum(int(r["success"]) for r in rows)
    assert s["rate"] == pytest.approx(s["successes"] / s["runs"])
    lo, hi = s["wilson95"]
    assert (lo, hi) == pytest.approx(wilson_reference(s["successes"], s["runs"]), abs=1e-12)
    assert lo <= s["rate"] <= hi
    counted: dict[str, int] = {}
    for r in rows:
        counted[r["reason"]] = counted.get(r["reason"], 0) + 1
    assert s["reasons"] == counted and sum(s["reasons"].values()) == RUNS
    assert 0 < s["wall_s"] < 600
    assert s["workers"] == 1
    assert s["snr"] == 1.0 and s["saturation_N"] == SHORT.saturation and s["scenario"] == SHORT.name
    assert s["runs"] == returned["runs"] and s["wilson95"] == pytest.approx(list(returned["wilson95"]))


def test_summarize_counts_mixed_outcomes():
    reasons = ["goal"] * 7 + ["collision"] * 2 + ["timeout"]
    rows = [
        {
            "seed": i,
            "success": int(r == "goal"),
            "reason": r,
            "recoveries": i % 3,
            "slack_steps": i % 2,
            "solve_ms_median": 1.0 + i,
        }
        for i, r in enumerate(reasons)
    ]
    s = summarize(rows, StudyConfig(FAST, snr=1.0), wall_s=1.5, workers=3, scheduler=None)
    assert (s["runs"], s["successes"], s["rate"]) == (10, 7, 0.7)
    assert s["reasons"] == {"goal": 7, "collision": 2, "timeout": 1}
    assert s["wilson95"] == pytest.approx(list(wilson_reference(7, 10)), abs=1e-12)
    assert s["recoveries_total"] == sum(i % 3 for i in range(10))
    assert s["runs_with_recovery"] == sum(i % 3 > 0 for i in range(10))
    assert s["runs_with_slack"] == 5
    assert s["solve_ms_median"] == pytest.approx(5.5)
    assert (s["wall_s"], s["workers"]) == (1.5, 3)


@given(n=st.integers(1, 5000), frac=st.floats(0, 1))
def test_wilson_interval_matches_the_score_test(n, frac):
    k = round(frac * n)
    lo, hi = wilson_interval(k, n)
    rlo, rhi = wilson_reference(k, n)
    assert lo == pytest.approx(rlo, abs=1e-9) and hi == pytest.approx(rhi, abs=1e-9)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


@pytest.mark.parametrize("n", [1, 2, 10, 1000])
def test_wilson_interval_edges(n):
    z2 = Z95**2
    lo, hi = wilson_interval(0, n)
    assert lo == 0.0 and hi == pytest.approx(z2 / (n + z2))  # exactly 0: the rate is inside
    lo, hi = wilson_interval(n, n)
    assert lo == pytest.approx(n / (n + z2)) and hi == 1.0


@pytest.mark.parametrize("k, n", [(0, 0), (0, -1), (-1, 5), (6, 5)])
def test_wilson_interval_rejects_impossible_counts(k, n):
    with pytest.raises(ConfigError):
        wilson_interval(k, n)


# ---------------------------------------------------------------------------------------
# results file and arguments


def test_read_results_keeps_only_complete_rows(tmp_path):
    f = tmp_path / "results.csv"
    good = [
        studyfolder.format_row(
            {
                "seed": s,
                "success": s % 2,
                "reason": "goal" if s % 2 else "timeout",
                "sim_time_s": 1.5,
                "steps": 15,
                "recoveries": 0,
                "solve_ms_median": 2.25,
                "outside_steps": 0,
                "mpc_failures": 0,
                "slack_steps": 0,
                "max_abs_applied_N": 25.0,
                "effort_N2s": 120.5,
            }
        )
        for s in (4, 1, 3)
    ]
    header = ",".join(COLUMNS) + "\n"
    f.write_text(header + good[0] + "garbage\n" + good[1] + "\n" + good[2][:-4])
    assert [r["seed"] for r in read_results(f)] == [1, 4]  # sorted; torn seed 3 dropped
    r = read_results(f)[0]
    assert r == {
        "seed": 1,
        "success": 1,
        "reason": "goal",
        "sim_time_s": 1.5,
        "steps": 15,
        "recoveries": 0,
        "solve_ms_median": 2.25,
        "outside_steps": 0,
        "mpc_failures": 0,
        "slack_steps": 0,
        "max_abs_applied_N": 25.0,
        "effort_N2s": 120.5,
    }
    f.write_text("".join(good))  # no header: still read
    assert [r["seed"] for r in read_results(f)] == [1, 3, 4]
    assert read_results(tmp_path / "missing.csv") == []


@pytest.mark.parametrize(
    "kwargs",
    [{"runs": 0}, {"runs": -3}, {"runs": 2.0}, {"runs": True}, {"runs": 2, "workers": 0}, {"runs": 2, "workers": 1.5}],
)
def test_run_many_rejects_bad_counts_before_touching_out(tmp_path, kwargs):
    out = tmp_path / "never"
    kwargs = dict(kwargs)
    runs = kwargs.pop("runs")
    with pytest.raises(ConfigError):
        run_many(StudyConfig(FAST, snr=1.0), runs, out, progress=False, **kwargs)
    assert not out.exists()


def cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--runs", "0"], "'0'"),
        (["--runs", "-2"], "'-2'"),
        (["--runs", "3", "--workers", "0"], "'0'"),
        (["--runs", "3", "--snr", "0"], "--snr must be a positive number (linear power ratio), got 0.0"),
        (["--runs", "3", "--snr", "4000", "--snr-db"], "got 4000.0"),
        (["--runs", "3", "--scheduler", "not a url"], "--scheduler must be an address"),
        (["--runs", "3", "--seed", "1e300"], "'1e300'"),
        (["--runs", "3", "--seed", str(2**63 - 2)], "--seed must be an integer in [0, 9223372036854775805]"),
        (["--runs", "1000000000"], "--runs must be an integer in [1, 100000]"),
        (["--runs", "3", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    ],
)
def test_cli_montecarlo_bad_arguments_exit_2(capsys, tmp_path, extra, needle):
    out = tmp_path / "cli"
    code = cli(["montecarlo", "--scenario", "fully-actuated", "--out", str(out), "--quiet", *extra])
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mpcgraph") and "error:" in lines[0], captured.err
    assert needle in lines[0]
    assert "Traceback" not in captured.err
    assert not out.exists()


# ---------------------------------------------------------------------------------------
# a study on the user's own map, vessel, start and goal


def test_montecarlo_on_a_custom_map_start_and_goal_is_the_same_with_1_and_2_workers(tmp_path, capsys):
    """``montecarlo --map FILE --vessel NAME --start X,Y --goal X,Y``: a 16 m x 8 m arena with one
    obstacle, two noisy runs; one and two workers give the same rows and paths, and the
    summary names the map file, vessel, start and goal."""
    from mapdocs import collection, feature, ring, write_json

    doc = collection(
        feature("workspace", [ring(0, 0, 16, 8)]),
        feature("obstacle", [ring(7, 2.5, 9, 5.5)]),
        name="small-arena",
        graph_defaults={"delta": 0.5, "max_side": 4.0},
    )
    arena = write_json(tmp_path / "arena.geojson", doc)
    common = ["--map", str(arena), "--vessel", "fully-actuated", "--start", "2,4", "--goal", "14,4", "--runs", "2"]
    for w in (1, 2):
        argv = ["montecarlo", *common, "--workers", str(w), "--out", str(tmp_path / f"w{w}"), "--quiet"]
        assert main(argv) == 0, capsys.readouterr().err
    assert_same_study(tmp_path / "w1", tmp_path / "w2")
    s = json.loads((tmp_path / "w2" / "summary.json").read_text())
    assert (s["map"], s["vessel"], s["start"], s["goal"]) == (
        str(arena),
        "fully-actuated",
        [2.0, 4.0, 0.0],
        [14.0, 4.0],
    )
    assert s["runs"] == 2 and s["workers"] == 2
    assert s["footprint"] == {
        "mode": "hull",
        "radius_m": pytest.approx(0.6440, abs=1e-4),
    }  # a custom scenario's default


# ---------------------------------------------------------------------------------------
# a study knows what it was run on (issue 23): the content of its map and vessel files


def _own_files(tmp_path: Path) -> tuple[Path, Path]:
    """A small arena (one obstacle) and a copy of the fully actuated vessel, in the test's folder."""
    from mapdocs import collection, feature, ring, write_json

    doc = collection(
        feature("workspace", [ring(0, 0, 16, 8)]),
        feature("obstacle", [ring(7, 2.5, 9, 5.5)]),
        name="my-arena",
        graph_defaults={"delta": 0.5, "max_side": 4.0},
    )
    arena = write_json(tmp_path / "my.geojson", doc)
    boat = tmp_path / "myboat.toml"
    shutil.copyfile(Path(scenarios.__file__).parent.parent / "data" / "vessels" / "fully-actuated.toml", boat)
    return arena, boat


def _own_scenario(arena: Path, boat: Path, **change) -> scenarios.Scenario:
    sc = scenarios.custom_scenario(str(arena), str(boat), (2.0, 4.0, 0.0), (14.0, 4.0), t_max=2.0)
    return dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, terminal="scaled-q"), **change)


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def _first_form(cfg: StudyConfig) -> dict:
    """``study.json`` as the code before issue 23 wrote it."""
    return {
        "scenario": cfg.scenario.name,
        "scenario_repr": repr_before_added_fields(cfg.scenario),  # the fields that came later left out
        "snr": cfg.snr,
        "snr_db": cfg.snr_db,
        "seed_base": cfg.seed_base,
        "method": cfg.method,
    }


@pytest.mark.parametrize("edited", ["vessel", "map"])
def test_an_edited_map_or_vessel_file_is_a_study_with_other_settings(edited, tmp_path, capsys, monkeypatch):
    """``montecarlo --map my.geojson --vessel myboat.toml``, the file edited, the same command with more
    ``--runs``: refused in one line, the first study untouched (it used to resume and mix two boats)."""
    arena, boat = _own_files(tmp_path)
    real = montecarlo.run_many

    def short(cfg, *args, **kwargs):  # the CLI's scenario with 2 s runs
        sc = dataclasses.replace(
            cfg.scenario, t_max=2.0, mpc=dataclasses.replace(cfg.scenario.mpc, terminal="scaled-q")
        )
        return real(dataclasses.replace(cfg, scenario=sc), *args, **kwargs)

    monkeypatch.setattr(montecarlo, "run_many", short)
    out = tmp_path / "study"
    argv = ["montecarlo", "--map", str(arena), "--vessel", str(boat), "--start", "2,4", "--goal", "14,4"]
    argv += ["--out", str(out), "--quiet", "--workers", "1"]
    assert cli([*argv, "--runs", "1"]) == 0, capsys.readouterr().err
    capsys.readouterr()
    snapshot = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    if edited == "vessel":
        _edit(boat, "m   = { value = 23.8,", "m   = { value = 30.5,")
    else:
        _edit(arena, "[9, 5.5]", "[9, 6.5]")
    code = cli([*argv, "--runs", "2"])
    out_text, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err + out_text
    assert err.startswith(f"mpcgraph montecarlo: error: --out {str(out)!r} holds a study with other settings")
    assert "use --force" in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == snapshot


def test_the_identity_records_content_not_names_and_not_the_description(tmp_path):
    arena, boat = _own_files(tmp_path)
    cfg = StudyConfig(_own_scenario(arena, boat), snr=1.0)
    ident = cfg.identity()
    assert ident["identity_form"] == montecarlo.IDENTITY_FORM
    assert ident["vessel_sha256"] == __import__("hashlib").sha256(boat.read_bytes()).hexdigest()
    # a new description, or the same files under other names: the same study
    moved = tmp_path / "moved"
    moved.mkdir()
    arena2, boat2 = shutil.copy(arena, moved / "a.geojson"), shutil.copy(boat, moved / "b.toml")
    assert (
        StudyConfig(_own_scenario(Path(arena2), Path(boat2), description="another text"), snr=1.0).identity() == ident
    )
    # every setting a run depends on counts
    assert StudyConfig(_own_scenario(arena, boat, t_max=3.0), snr=1.0).identity() != ident
    assert StudyConfig(_own_scenario(arena, boat, goal=(14.0, 4.5)), snr=1.0).identity() != ident


def test_a_study_of_the_first_identity_form_resumes_once_and_is_rewritten(tmp_path):
    arena, boat = _own_files(tmp_path)
    cfg = StudyConfig(_own_scenario(arena, boat, description="the first words"), snr=1.0)
    out = tmp_path / "old"
    run_many(cfg, 1, out, workers=1, progress=False)
    (out / "study.json").write_text(json.dumps(_first_form(cfg)))  # as the code before issue 23 left it
    (out / "summary.json").unlink()
    first_row = table(out)
    # the description changed since (prose, not a setting): still the same study
    now = StudyConfig(dataclasses.replace(cfg.scenario, description="other words"), snr=1.0)
    run_many(now, 2, out, workers=1, progress=False)
    rows = table(out)
    assert rows[:1] == first_row and [r["seed"] for r in rows] == ["0", "1"]
    assert json.loads((out / "study.json").read_text()) == json.loads(json.dumps(now.identity()))


@pytest.mark.parametrize(
    "change", [{"snr": 4.0}, {"seed_base": 5}, {"scenario_t_max": 3.0}, {"scenario_repr": "Scenario(name='x')"}]
)
def test_a_study_of_the_first_identity_form_with_other_settings_is_refused(change, tmp_path):
    arena, boat = _own_files(tmp_path)
    cfg = StudyConfig(_own_scenario(arena, boat), snr=1.0)
    out = tmp_path / "old"
    out.mkdir()
    old = _first_form(cfg)
    if "scenario_t_max" in change:
        old["scenario_repr"] = repr(dataclasses.replace(cfg.scenario, t_max=3.0))
    else:
        old.update(change)
    (out / "study.json").write_text(json.dumps(old))
    before = (out / "study.json").read_bytes()
    with pytest.raises(ConfigError, match="other settings.*set force"):
        run_many(cfg, 2, out, workers=1, progress=False)
    assert (out / "study.json").read_bytes() == before and sorted(p.name for p in out.iterdir()) == ["study.json"]
