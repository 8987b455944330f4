"""Reliability of a study: dead workers, interrupts, failing solvers, lost Dask workers.

Every study here runs the fully actuated scenario cut to 6 s with the ``scaled-q`` terminal
(a worker is ready in about a second, a run takes ~0.1 s), and is compared with one
uninterrupted study of the same seeds: the rows (apart from timing) and the recorded paths
must be the same, with every seed exactly once, however the study was disturbed on the way.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from processes import proc_stats
from rrd_read import entity_paths

from mpcgraph_lib import executors, interrupts, montecarlo, scenarios, simulate, studyfolder, vessels
from mpcgraph_lib.montecarlo import COLUMNS, StudyConfig, read_results, run_many
from mpcgraph_lib.mpc import MPCResult

_BASE = scenarios.get_scenario("fully-actuated")
FAST_NAME = "fully-actuated-short"
T_MAX = 6.0
FAST = dataclasses.replace(_BASE, name=FAST_NAME, t_max=T_MAX, mpc=dataclasses.replace(_BASE.mpc, terminal="scaled-q"))
#: Enough runs (of 60 steps) that a fault injected after the first result finds many still to do.
RUNS = 16
TIMING = "solve_ms_median"


def rows_of(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return rows


def data_lines(path: Path) -> int:
    """Complete data lines written so far (0 while the file does not exist)."""
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except FileNotFoundError:
        return 0


def assert_same_study(ref: Path, out: Path) -> None:
    a, b = rows_of(ref), rows_of(out)
    strip = lambda rows: [{k: v for k, v in r.items() if k != TIMING} for r in rows]  # noqa: E731
    assert strip(a) == strip(b)
    assert [int(r["seed"]) for r in b] == list(range(len(b)))
    pa = sorted(p.name for p in (ref / "trajectories").glob("seed_*.npy"))
    pb = sorted(p.name for p in (out / "trajectories").glob("seed_*.npy"))
    assert pa == pb
    for name in pa:
        assert np.array_equal(np.load(ref / "trajectories" / name), np.load(out / "trajectories" / name)), name


def wait_for(cond, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "reference"
    run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=1, progress=False)
    return out


@pytest.fixture
def append_log(monkeypatch):
    """The text of ``results.csv`` just before each rewrite: the last one is everything the study
    appended as runs finished (before the final sorted rewrite could hide a duplicate)."""
    seen: list[str] = []
    real = studyfolder.rewrite_results

    def spy(path, rows):
        seen.append(Path(path).read_text() if Path(path).exists() else "")
        return real(path, rows)

    monkeypatch.setattr(studyfolder, "rewrite_results", spy)
    return seen


def seeds_appended(text: str) -> Counter:
    return Counter(int(rec[0]) for rec in csv.reader(text.splitlines()[1:]) if rec)


class StudyThread(threading.Thread):
    """``run_many`` in a background thread (the test kills workers meanwhile)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(daemon=True)
        self.args, self.kwargs = args, kwargs
        self.summary = self.error = None

    def run(self) -> None:
        try:
            self.summary = run_many(*self.args, **self.kwargs)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            self.error = exc


# ---------------------------------------------------------------------------------------
# a local worker process dies


def pool_workers(parent: int) -> set[int]:
    """Pids of the multiprocessing workers (``spawn_main``, not the resource tracker) of ``parent``."""
    found = set()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[1]) == parent and fields[0] != "Z" and b"spawn_main" in cmd:
            found.add(int(d.name))
    return found


def ignores_sigint(pid: int) -> bool:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
    return False


def test_killed_local_worker_is_replaced_and_every_seed_done_once(reference, tmp_path, append_log):
    out = tmp_path / "killed"
    before = pool_workers(os.getpid())
    th = StudyThread(StudyConfig(FAST, snr=1.0), RUNS, out, workers=2, progress=False)
    th.start()
    wait_for(lambda: data_lines(out / "results.csv") >= 1 or not th.is_alive(), 60, "the first result")
    victims = pool_workers(os.getpid()) - before
    done_at_kill = data_lines(out / "results.csv")
    assert victims and done_at_kill < RUNS, (victims, done_at_kill)
    # the workers ignore SIGINT (Ctrl-C is for the main process, which stops them itself)
    wait_for(lambda: all(ignores_sigint(pid) for pid in victims), 30, "the workers' SIGINT disposition")
    os.kill(min(victims), signal.SIGKILL)
    th.join(120)
    assert not th.is_alive() and th.error is None, th.error
    assert any("restarting the pool" in n for n in th.summary["notes"]), th.summary["notes"]
    assert seeds_appended(append_log[-1]) == Counter(range(RUNS))
    assert_same_study(reference, out)
    assert th.summary["runs"] == RUNS


def test_failure_in_the_main_process_stops_the_workers(tmp_path, monkeypatch):
    """A disk that fills up while results are saved: the error reaches the caller, the pool's
    workers are ended at once (not left running until the exception is garbage-collected), and
    nothing the study created is left behind (no run had finished)."""
    out = tmp_path / "full"

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(montecarlo, "write_npy_atomic", disk_full)
    before = pool_workers(os.getpid())
    with pytest.raises(OSError, match="No space left"):
        run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=2, progress=False)
    wait_for(lambda: not (pool_workers(os.getpid()) - before), 5, "the pool workers to end")
    assert not out.exists()


# ---------------------------------------------------------------------------------------
# one worker: the runs are made in this process


def test_one_worker_starts_no_process_and_gives_the_same_study(reference, tmp_path, monkeypatch):
    """With ``workers=1`` no pool is started (a study of a few runs would otherwise spend seconds
    starting and importing a worker), and the study is the one a pool of two gives (the
    reference is also made with one worker; the tests of dead workers compare two workers'
    studies with it)."""

    def no_pool(*args, **kwargs):
        raise AssertionError("a process pool was started for one worker")

    monkeypatch.setattr(executors, "ProcessPoolExecutor", no_pool)
    out = tmp_path / "one"
    s = run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=1, progress=False)
    assert s["workers"] == 1 and s["runs"] == RUNS
    assert_same_study(reference, out)


@pytest.mark.parametrize("inside", ["goes on", "raises another error"])
def test_a_run_whose_interrupt_a_library_caught_is_not_kept(inside, reference, tmp_path, monkeypatch):
    """With one worker a signal lands inside a run.  Where a library catches the interrupt and
    reports a failed call instead, the run either goes on and returns a row that is not its
    true result, or ends with another error: either way the study drops the run, stops as
    interrupted (not as that error), and the same call later completes the study exactly as an
    undisturbed one."""
    real_one = montecarlo.run_one_seed
    hit = 3

    def caught_inside(sc, seed, *args):
        if seed == hit:
            try:
                os.kill(os.getpid(), signal.SIGTERM)  # raises StudyInterrupted here, in the handler
                time.sleep(1)
            except KeyboardInterrupt:
                if inside == "raises another error":
                    raise RuntimeError("the solver failed") from None
        return real_one(sc, seed, *args)

    monkeypatch.setattr(montecarlo, "run_one_seed", caught_inside)
    out = tmp_path / "caught"
    cfg = StudyConfig(FAST, snr=1.0)
    handlers = {s: signal.getsignal(s) for s in interrupts.STOP_SIGNALS}
    with pytest.raises(montecarlo.StudyInterrupted, match="SIGTERM"):
        run_many(cfg, RUNS, out, workers=1, progress=False)
    assert {s: signal.getsignal(s) for s in interrupts.STOP_SIGNALS} == handlers  # given back
    assert [r["seed"] for r in read_results(out / "results.csv")] == list(range(hit))
    assert not (out / "summary.json").exists()
    monkeypatch.setattr(montecarlo, "run_one_seed", real_one)
    assert run_many(cfg, RUNS, out, workers=1, progress=False)["runs"] == RUNS
    assert_same_study(reference, out)


def test_watched_signal_handlers_run_and_are_given_back():
    """``raised_by_signals`` wraps the stop signals' Python handlers for its block only: the
    handler still raises, the exception is kept, and the handlers are back after the block,
    also when it ends by an error."""

    def stop(signum, frame):
        raise montecarlo.StudyInterrupted(signum)

    old = signal.signal(signal.SIGTERM, stop)
    try:
        handlers = {s: signal.getsignal(s) for s in interrupts.STOP_SIGNALS}
        with pytest.raises(ValueError, match="inside the block"):
            with interrupts.raised_by_signals() as raised:
                assert signal.getsignal(signal.SIGTERM) is not stop  # wrapped
                with pytest.raises(montecarlo.StudyInterrupted):
                    signal.raise_signal(signal.SIGTERM)
                assert len(raised) == 1 and raised[0].signum == signal.SIGTERM
                raise ValueError("an error inside the block")
        assert {s: signal.getsignal(s) for s in interrupts.STOP_SIGNALS} == handlers
    finally:
        signal.signal(signal.SIGTERM, old)


def test_two_threads_with_one_worker_each_give_the_same_studies(reference, tmp_path):
    """Two studies of the same scenario in two threads of one process, one worker each: every
    run is made in its study's thread, and a mission's compiled solver keeps its workspace
    between calls, so each thread must get its own mission.  Both studies are the reference."""
    threads = [
        StudyThread(StudyConfig(FAST, snr=1.0), RUNS, tmp_path / f"t{i}", workers=1, progress=False) for i in (0, 1)
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join(300)
    for i, th in enumerate(threads):
        assert not th.is_alive() and th.error is None, th.error
        assert_same_study(reference, tmp_path / f"t{i}")


def test_a_thread_keeps_its_most_recent_missions():
    """One worker runs study after study in one thread: the missions it built are kept for the
    next studies of the same scenario, at most ``KEEP_MISSIONS`` per thread, whatever the other
    threads (a Dask worker's, one per core) keep."""
    built: list[tuple] = []
    cache: dict = {}

    def get(thread: int, name: str) -> str:
        return montecarlo._kept(cache, (thread, name), lambda: built.append((thread, name)) or name.upper())

    names = [f"s{i}" for i in range(montecarlo.KEEP_MISSIONS)]
    assert [get(1, n) for n in names] == [n.upper() for n in names] and len(built) == len(names)
    for n in names:  # another thread's own missions evict none of thread 1's
        get(2, n)
    assert len(cache) == 2 * montecarlo.KEEP_MISSIONS
    assert get(1, "s0") == "S0" and len(built) == 2 * len(names)  # kept, now thread 1's most recent
    get(1, "new")  # one more in thread 1: its least recently used (s1) goes, thread 2's stay
    assert (1, "s1") not in cache and (1, "s0") in cache and all((2, n) in cache for n in names)
    get(1, "s1")
    assert built.count((1, "s1")) == 2


def test_an_edited_vessel_file_is_another_mission(tmp_path):
    """The missions are kept by content, as studies are told apart: after the vessel file is
    edited, the next study of the same scenario builds its mission from the new file."""
    vessel = tmp_path / "vessel.toml"
    vessel.write_text(vessels._resolve(FAST.vessel).read_text())
    sc = dataclasses.replace(FAST, vessel=str(vessel))
    before = montecarlo._mission_key(sc)
    vessel.write_text(vessel.read_text() + "\n# edited\n")
    after = montecarlo._mission_key(sc)
    assert before[:2] == after[:2] and before != after


# ---------------------------------------------------------------------------------------
# the study is interrupted (Ctrl-C) and started again

SCRIPT = textwrap.dedent(f"""
    # the ``mpcgraph`` command with one extra built-in scenario (the short one of the tests)
    import dataclasses, signal, sys
    from mpcgraph_lib import cli, scenarios
    # as started from a terminal: Ctrl-C raises KeyboardInterrupt even when the test run itself was
    # started in the background, where a shell starts its jobs with SIGINT ignored (inherited)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    base = scenarios.get_scenario("fully-actuated")
    scenarios.SCENARIOS[{FAST_NAME!r}] = dataclasses.replace(
        base, name={FAST_NAME!r}, t_max={T_MAX!r}, mpc=dataclasses.replace(base.mpc, terminal="scaled-q"))
    if __name__ == "__main__":
        sys.exit(cli.main(sys.argv[1:]))
""")


def group_alive(pgid: int) -> list[int]:
    """Live (non-zombie) processes of a process group."""
    return [pid for pid, f in proc_stats().items() if int(f[2]) == pgid and f[0] != "Z"]


@pytest.mark.parametrize("workers", ["2", "1"])  # a pool, and the runs in the command's own process
def test_interrupted_cli_study_is_consistent_and_resumes(workers, reference, tmp_path):
    script = tmp_path / "mpcgraph_test_cli.py"
    script.write_text(SCRIPT)
    out = tmp_path / "study"
    cmd = [
        sys.executable,
        str(script),
        "montecarlo",
        "--scenario",
        FAST_NAME,
        "--runs",
        str(RUNS),
        "--workers",
        workers,
        "--snr",
        "1",
        "--out",
        str(out),
        "--quiet",
    ]
    # its own session: the SIGINT goes to the whole group (main process and workers), as Ctrl-C
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        wait_for(lambda: data_lines(out / "results.csv") >= 2 or proc.poll() is not None, 90, "two results")
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        stdout, stderr = proc.communicate(timeout=60)
        stop_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    # exit 130 (the shell's code for SIGINT), one line, no traceback, promptly
    assert proc.returncode == 130, (proc.returncode, stderr)
    assert stderr == "mpcgraph montecarlo: interrupted (SIGINT)\n", stderr
    assert "Traceback" not in stdout
    assert stop_s < 15, f"took {stop_s:.1f} s to stop"
    # no worker is left running after the command returned
    wait_for(lambda: not group_alive(proc.pid), 10, "the workers to end")
    # every line is a complete row, no seed twice, the study is unfinished
    text = (out / "results.csv").read_text()
    lines = text.splitlines()
    assert text.endswith("\n") and lines[0] == ",".join(COLUMNS)
    assert all(len(rec) == len(COLUMNS) for rec in csv.reader(lines[1:]))
    got = read_results(out / "results.csv")
    assert len(got) == len(lines) - 1
    assert 2 <= len(got) < RUNS
    assert len({r["seed"] for r in got}) == len(got)
    assert not (out / "summary.json").exists()
    finished = set(lines[1:])
    # every finished run has its recording (all these short runs time out: all are recorded), whole
    recorded = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.rrd")}
    assert {f"{r['seed']}.rrd" for r in got} <= set(recorded)
    assert not list((out / "runs").glob(".*"))

    # the same command finishes it: the same file as an uninterrupted study
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert_same_study(reference, out)
    assert finished <= set((out / "results.csv").read_text().splitlines()), "finished runs were run again"
    assert (out / "summary.json").is_file()
    # each seed recorded once: the finished runs' recordings untouched, the study's names each run once
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(f"{s}.rrd" for s in range(RUNS))
    for r in got:
        assert (out / "runs" / f"{r['seed']}.rrd").stat().st_mtime_ns == recorded[f"{r['seed']}.rrd"]
    runs = sorted(p for p in entity_paths(out / "study.rrd") if p.startswith("/world/runs/") and p.count("/") == 3)
    assert runs == sorted(f"/world/runs/{s}" for s in range(RUNS))


# ---------------------------------------------------------------------------------------
# the solver fails


@pytest.fixture(scope="module")
def mission():
    return simulate.prepare(FAST)


#: How a solve can go wrong: it reports failure with NaN inputs; it reports success but its
#: input is NaN; it raises.
MODES = ("failed", "nan", "raises")


def bad_solve(mpc, mode: str):
    """One solve that went wrong, the way ``mode`` says."""
    if mode == "raises":
        raise RuntimeError("test: the solver crashed")
    N, m = mpc.config.horizon, mpc.vessel.n_thrusters
    return MPCResult(
        F=np.full(m, np.nan),
        X=np.zeros((N + 1, 6)),
        U=np.full((N, m), np.nan),
        success=mode == "nan",
        status=f"test: {mode}",
        solve_s=0.0,
        slack_max=0.0,
    )


def scripted_solver(mpc, fail_from: int, fail_to: float, mode: str):
    """Wrap the real solve: steps ``fail_from <= k < fail_to`` go wrong; the real results are kept."""
    real = mpc.solve
    calls: list[MPCResult | None] = []

    def solve(*args, **kwargs):
        k = len(calls)
        if fail_from <= k < fail_to:
            calls.append(None)
            return bad_solve(mpc, mode)
        res = real(*args, **kwargs)
        calls.append(res)
        return res

    return solve, calls


@pytest.mark.parametrize("mode", MODES)
def test_one_bad_solve_applies_the_previous_plan(mission, monkeypatch, mode):
    K = 5
    solve, calls = scripted_solver(mission.mpc, K, K + 1, mode)
    monkeypatch.setattr(mission.mpc, "solve", solve)
    noise = simulate.ActuatorNoise(1.0, FAST.saturation)
    run = simulate.run_mission(mission, seed=3, noise=noise, record_predictions=False, t_max=2.0)
    assert run.reason == "timeout" and run.steps == 20  # the run went on to its end
    assert not run.mpc_ok[K] and run.mpc_ok[np.arange(run.steps) != K].all()
    # the fallback: the second input of the last good plan, not the NaN of the bad one
    np.testing.assert_array_equal(run.F_cmd[K], calls[K - 1].U[1])
    assert np.all(np.isfinite(run.F_cmd)) and np.all(np.isfinite(run.F_applied)) and np.all(np.isfinite(run.X))
    assert np.all(np.abs(run.F_applied) <= FAST.saturation)


@pytest.mark.parametrize("mode", MODES)
def test_solver_bad_for_a_whole_horizon_ends_the_run(mission, monkeypatch, mode):
    K, N = 3, mission.scenario.mpc.horizon
    solve, calls = scripted_solver(mission.mpc, K, float("inf"), mode)
    monkeypatch.setattr(mission.mpc, "solve", solve)
    run = simulate.run_mission(mission, seed=3, noise=simulate.ActuatorNoise(1.0), record_predictions=False, t_max=5.0)
    assert run.reason == "solver" and not run.success
    assert run.steps == K + N  # N fallback steps, then it gives up
    assert run.mpc_ok[:K].all() and not run.mpc_ok[K:].any()
    # the fallback walks along the last good plan (its last input held at the end)
    plan = calls[K - 1].U
    expect = np.array([plan[min(j + 1, N - 1)] for j in range(N)])
    np.testing.assert_array_equal(run.F_cmd[K:], expect)
    assert np.all(np.isfinite(run.X)) and np.all(np.abs(run.F_applied) <= 25.0)


@pytest.mark.parametrize("mode", ["failed", "raises"])
def test_study_goes_on_past_a_run_whose_solver_fails(tmp_path, monkeypatch, mode):
    """run_many with one worker (the runs in this process, so the test can patch the solver):
    the broken seed is recorded as a solver failure, the others as usual."""
    scenario = dataclasses.replace(FAST, t_max=2.5)  # a whole failed horizon, then the timeout
    bad, n = 2, 4
    monkeypatch.setattr(montecarlo, "_MISSIONS", {})
    real_one = montecarlo.run_one_seed

    def one(sc, seed, snr, snr_db=False, method="mpc-graph", record="none"):
        key = montecarlo._mission_key(sc)
        if key not in montecarlo._MISSIONS:
            montecarlo._MISSIONS[key] = simulate.prepare(sc)
        m = montecarlo._MISSIONS[key]
        if seed == bad:
            m.mpc.solve = lambda *a, **k: bad_solve(m.mpc, mode)
        try:
            return real_one(sc, seed, snr, snr_db, method, record)
        finally:
            m.mpc.__dict__.pop("solve", None)

    monkeypatch.setattr(montecarlo, "run_one_seed", one)
    s = run_many(StudyConfig(scenario, snr=1.0), n, tmp_path / "study", workers=1, progress=False)
    rows = {r["seed"]: r for r in read_results(tmp_path / "study" / "results.csv")}
    assert sorted(rows) == list(range(n))
    assert rows[bad]["reason"] == "solver" and rows[bad]["success"] == 0
    assert rows[bad]["mpc_failures"] == rows[bad]["steps"] == scenario.mpc.horizon
    assert all(rows[i]["reason"] == "timeout" and rows[i]["mpc_failures"] == 0 for i in rows if i != bad)
    # every run missed the goal, so each has its recording, the solver failure's too
    assert sorted(p.name for p in (tmp_path / "study" / "runs").iterdir()) == sorted(f"{i}.rrd" for i in range(n))
    assert s["reasons"] == {"timeout": n - 1, "solver": 1} and s["runs"] == n


# ---------------------------------------------------------------------------------------
# a Dask worker is lost


@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")  # two clusters at once (-n 2)
def test_a_dask_worker_with_two_threads_gives_the_reference_study(reference, tmp_path):
    """A Dask worker runs its tasks in threads of one process: with two threads, two runs of the
    study go on at once there, each on its thread's own mission (they shared one before)."""
    distributed = pytest.importorskip("dask.distributed", reason="dask[distributed] is an optional extra")
    out = tmp_path / "threads"
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        s = run_many(StudyConfig(FAST, snr=1.0), RUNS, out, scheduler=cluster.scheduler_address, progress=False)
    assert s["workers"] == 2 and s["runs"] == RUNS
    assert_same_study(reference, out)


@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")  # two clusters at once (-n 2)
def test_lost_dask_worker_every_seed_done_once(reference, tmp_path, append_log):
    distributed = pytest.importorskip("dask.distributed", reason="dask[distributed] is an optional extra")
    out = tmp_path / "dask"
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        assert len(pids) == 2
        th = StudyThread(StudyConfig(FAST, snr=1.0), RUNS, out, scheduler=cluster.scheduler_address, progress=False)
        th.start()
        wait_for(lambda: data_lines(out / "results.csv") >= 1 or not th.is_alive(), 90, "the first result")
        done_at_kill = data_lines(out / "results.csv")
        assert done_at_kill < RUNS
        os.kill(sorted(pids.values())[0], signal.SIGKILL)
        th.join(180)
    assert not th.is_alive() and th.error is None, th.error
    assert seeds_appended(append_log[-1]) == Counter(range(RUNS))
    assert_same_study(reference, out)
    assert th.summary["workers"] >= 1


# ---------------------------------------------------------------------------------------
# two studies in one folder; SIGTERM and SIGHUP


def study_cmd(script: Path, out: Path, snr: str = "1", runs: int = RUNS) -> list[str]:
    return [
        sys.executable,
        str(script),
        "montecarlo",
        "--scenario",
        FAST_NAME,
        "--runs",
        str(runs),
        "--workers",
        "2",
        "--snr",
        snr,
        "--out",
        str(out),
        "--quiet",
    ]


def test_second_study_in_the_folder_is_refused_and_sigterm_stops_the_first(tmp_path):
    """The lock: a second study into a running study's folder (other settings, so it would
    discard the first's results) gets one line naming the running pid and changes nothing.
    SIGTERM to the first's main process only: it ends its workers and the resource tracker,
    keeps every finished row, and exits 143, as Ctrl-C does."""
    script = tmp_path / "mpcgraph_test_cli.py"
    script.write_text(SCRIPT)
    out = tmp_path / "study"
    long = 100 * RUNS  # still running while the second study starts (about 0.1 s a run)
    first = subprocess.Popen(
        study_cmd(script, out, runs=long), cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        wait_for(lambda: data_lines(out / "results.csv") >= 1 or first.poll() is not None, 90, "a first result")
        assert first.poll() is None, first.communicate()
        second = subprocess.run(
            study_cmd(script, out, snr="2") + ["--force"], cwd=tmp_path, capture_output=True, text=True, timeout=120
        )
        assert second.returncode == 2, second.stderr
        assert second.stderr.count("\n") == 1 and "Traceback" not in second.stderr, second.stderr
        assert f"is in use by a running study (pid {first.pid})" in second.stderr, second.stderr
        assert json.loads((out / "study.json").read_text())["snr"] == 1.0  # the first's settings stand
        rows_before_term = data_lines(out / "results.csv")
        os.kill(first.pid, signal.SIGTERM)
        stdout, stderr = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 128 + signal.SIGTERM, (first.returncode, stderr)
    assert stderr == "mpcgraph montecarlo: interrupted (SIGTERM)\n", stderr
    wait_for(lambda: not group_alive(first.pid), 10, "the workers and the resource tracker to end")
    got = read_results(out / "results.csv")
    assert rows_before_term <= len(got) < long  # every finished row kept
    assert not (out / studyfolder.StudyLock.NAME).exists()
    assert not list(out.rglob("*.tmp"))


def test_sighup_stops_a_study_in_the_main_thread(reference, tmp_path):
    """SIGHUP (a closed terminal) stops ``run_many`` as Ctrl-C does: StudyInterrupted, the
    workers ended, the finished rows kept; the study then resumes to the reference result."""
    out = tmp_path / "hup"
    before = pool_workers(os.getpid())
    timer = threading.Thread(
        target=lambda: (
            wait_for(lambda: data_lines(out / "results.csv") >= 1, 90, "a first result"),
            os.kill(os.getpid(), signal.SIGHUP),
        ),
        daemon=True,
    )
    inherited = signal.signal(signal.SIGHUP, signal.SIG_DFL)  # a terminal's (the test run may be under nohup)
    try:
        timer.start()
        with pytest.raises(montecarlo.StudyInterrupted) as info:
            run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=2, progress=False)
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_DFL  # the handler was put back
    finally:
        signal.signal(signal.SIGHUP, inherited)
    assert info.value.signum == signal.SIGHUP
    wait_for(lambda: not (pool_workers(os.getpid()) - before), 5, "the pool workers to end")
    assert 1 <= len(read_results(out / "results.csv")) < RUNS
    run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=2, progress=False)
    assert_same_study(reference, out)


def test_study_under_nohup_outlives_a_hangup(reference, tmp_path):
    """Started with SIGHUP ignored (``nohup mpcgraph montecarlo ...``), a study is not stopped
    by a hangup: it runs to the end, to the reference result, and SIGHUP stays ignored."""
    out = tmp_path / "nohup"
    hangups = []

    def hang_up() -> None:
        wait_for(lambda: data_lines(out / "results.csv") >= 1, 90, "a first result")
        os.kill(os.getpid(), signal.SIGHUP)
        hangups.append(data_lines(out / "results.csv"))  # runs finished when it arrived

    inherited = signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        timer = threading.Thread(target=hang_up, daemon=True)
        timer.start()
        run_many(StudyConfig(FAST, snr=1.0), RUNS, out, workers=2, progress=False)
        timer.join(5)
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGHUP, inherited)
    assert len(hangups) == 1 and hangups[0] < RUNS  # the hangup arrived while the study ran
    assert_same_study(reference, out)


# ---------------------------------------------------------------------------------------
# result files written completely or not at all


def test_write_under_a_file_size_limit_fails_and_leaves_nothing(tmp_path):
    """A file-size limit (RLIMIT_FSIZE) cuts the write short: an error naming the file, no
    truncated .npy, no temporary file (numpy's own np.save would leave a file it cannot read)."""
    code = textwrap.dedent(f"""
        import resource, numpy as np
        from mpcgraph_lib.files import write_npy_atomic
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
        try:
            write_npy_atomic({str(tmp_path / "big.npy")!r}, np.zeros((1000, 2), np.float32))
        except OSError as exc:
            print("OSError", exc.errno, exc.strerror)
        else:
            print("written")
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("OSError 27 cannot write"), done.stdout  # EFBIG
    assert "big.npy" in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_failed_trajectory_write_stops_the_study_without_counting_the_run(reference, tmp_path, monkeypatch, capsys):
    """The third trajectory cannot be written (a full disk): the command stops with one line and
    exit code 1; the two finished runs are on disk with readable paths, the third is not counted,
    and the same command later completes the study exactly as an undisturbed one."""
    from cli_checks import run as cli

    monkeypatch.setitem(scenarios.SCENARIOS, FAST_NAME, FAST)
    out = tmp_path / "full"
    real = montecarlo.write_npy_atomic
    calls = []

    def fill_up(path, array):
        calls.append(path)
        if len(calls) == 3:
            raise OSError(28, f"cannot write {str(path)!r}: No space left on device")
        return real(path, array)

    monkeypatch.setattr(montecarlo, "write_npy_atomic", fill_up)
    argv = ["montecarlo", "--scenario", FAST_NAME, "--runs", str(RUNS), "--workers", "1", "--out", str(out), "--quiet"]
    assert cli(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err and "Traceback" not in err, err
    got = read_results(out / "results.csv")
    assert [r["seed"] for r in got] == [int(Path(p).stem.split("_")[1]) for p in calls[:2]]
    for r in got:
        np.load(out / "trajectories" / f"seed_{r['seed']:06d}.npy")
    assert not (out / "summary.json").exists()
    monkeypatch.setattr(montecarlo, "write_npy_atomic", real)
    assert cli(argv) == 0
    assert_same_study(reference, out)


# ---------------------------------------------------------------------------------------
# resuming from a damaged results.csv


def test_resume_keeps_every_valid_row_and_the_first_of_a_seed(reference, tmp_path):
    """A stray quote costs only its own line (csv would swallow every later row), and a later
    parsable row for a seed already present does not replace the genuine one."""
    lines = (reference / "results.csv").read_text().splitlines(keepends=True)
    head, rows = lines[0], lines[1:]
    forged = rows[0].replace(",goal,", ",collision,").replace(",timeout,", ",collision,")
    assert forged != rows[0]
    damaged = [head, *rows[:3], '3,"1,goal,6.0\n', *rows[3:], forged]
    (tmp_path / "results.csv").write_text("".join(damaged))
    got = read_results(tmp_path / "results.csv")
    assert got == read_results(reference / "results.csv")  # all 16 genuine rows, seed 0 the first one
