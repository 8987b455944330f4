"""Monte Carlo studies: many seeded noisy runs on one graph, on a local pool or a Dask cluster.

One graph and one policy serve every run ("the same map with the same nodes"): each worker
builds the scenario's mission once (deterministically, from the scenario's graph seed) and
then runs seed after seed; run ``i`` uses noise seed ``seed_base + i``.  A run depends only on
its seed, so the results are the same whatever the number or kind of workers (apart from the
timing column ``solve_ms_median``).

Results are written as runs finish: one complete line per run is appended to
``results.csv`` (a single write, flushed and synced).  A stopped study started again with the
same arguments reads the file, drops any incomplete line, and runs only the missing seeds; when
the study completes, ``results.csv`` is rewritten sorted by seed and ``summary.json`` (success
rate with its 95 % Wilson interval, failure reasons, wall time, workers) is written, both
atomically.  The decimated path of every run is kept in ``trajectories/seed_NNNNNN.npy``
(positions in m) for the trajectory figures.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Generator, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .files import prepare_out_dir, write_json_atomic, write_npy_atomic, write_text_atomic
from .scenarios import Scenario

__all__ = ["COLUMNS", "StudyConfig", "run_many", "summarize", "wilson_interval", "read_results", "run_one_seed"]

#: Columns of ``results.csv`` (the design's contract first, then extra diagnostics).
COLUMNS = (
    "seed",
    "success",
    "reason",
    "sim_time_s",
    "steps",
    "recoveries",
    "solve_ms_median",
    "outside_steps",
    "mpc_failures",
    "slack_steps",
    "max_abs_applied_N",
)

#: Keep every k-th position of a run's path in ``trajectories/``.
TRAJECTORY_STRIDE = 5


@dataclass(frozen=True)
class StudyConfig:
    """What defines a study (checked again when a study is resumed).

    Attributes
    ----------
    scenario : Scenario
    snr : float
        Thrust-noise SNR (linear power ratio, or dB with ``snr_db``).
    snr_db : bool
        Read ``snr`` in dB.
    seed_base : int
        Run ``i`` uses noise seed ``seed_base + i``.
    """

    scenario: Scenario
    snr: float
    snr_db: bool = False
    seed_base: int = 0

    def identity(self) -> dict[str, Any]:
        """The settings that must match for a resume (JSON-able)."""
        return {
            "scenario": self.scenario.name,
            "scenario_repr": repr(self.scenario),
            "snr": self.snr,
            "snr_db": self.snr_db,
            "seed_base": self.seed_base,
        }


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes : int
        Number of successes.
    n : int
        Number of trials (> 0).
    z : float, optional
        Normal quantile (default: 95 %).

    Returns
    -------
    (float, float)
        Lower and upper bound of the interval (always containing ``successes / n``).

    Raises
    ------
    ConfigError
        ``n <= 0`` or ``successes`` outside ``0 .. n``.
    """
    if n <= 0:
        raise ConfigError(f"need at least one run for an interval, got n = {n!r}")
    if not 0 <= successes <= n:
        raise ConfigError(f"successes must be between 0 and n = {n}, got {successes!r}")
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # exactly 0 at 0/n and 1 at n/n (rounding would leave 1e-17 there and exclude the rate)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


# ---------------------------------------------------------------------------------------
# the work of one seed (runs in a worker process)

_MISSIONS: dict[str, Any] = {}


def run_one_seed(scenario: Scenario, seed: int, snr: float, snr_db: bool = False) -> dict[str, Any]:
    """Simulate one noisy run; the mission is built once per process and reused.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Noise seed.
    snr : float
        Thrust-noise SNR.
    snr_db : bool, optional
        Read ``snr`` in dB.

    Returns
    -------
    dict
        The ``results.csv`` row (keys :data:`COLUMNS`) and ``"path"``: the decimated positions
        (k, 2) in m as a float32 array.
    """
    from .simulate import ActuatorNoise, prepare, run_mission

    key = repr(scenario)
    mission = _MISSIONS.get(key)
    if mission is None:
        mission = _MISSIONS[key] = prepare(scenario)
    noise = ActuatorNoise.for_scenario(scenario, snr, snr_db)
    run = run_mission(mission, seed=seed, noise=noise, record_predictions=False)
    path = np.vstack([run.X[::TRAJECTORY_STRIDE, :2], run.X[-1:, :2]]).astype(np.float32)
    return {
        "seed": int(seed),
        "success": int(run.success),
        "reason": run.reason,
        "sim_time_s": round(run.sim_time, 6),
        "steps": run.steps,
        "recoveries": run.recoveries,
        "solve_ms_median": round(float(np.median(run.solve_ms)) if run.steps else float("nan"), 4),
        "outside_steps": run.outside_steps,
        "mpc_failures": int(np.sum(~run.mpc_ok)),
        "slack_steps": int(np.sum(run.slack > 1e-6)),
        "max_abs_applied_N": round(float(np.max(np.abs(run.F_applied))) if run.steps else 0.0, 6),
        "path": path,
    }


# ---------------------------------------------------------------------------------------
# results file


def _format_row(row: dict[str, Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in COLUMNS])
    return buf.getvalue()


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Read the complete, well-formed rows of a ``results.csv`` (a torn last line is dropped).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    list of dict
        One dict per run with the :data:`COLUMNS` as keys (numbers converted).
    """
    path = Path(path)
    if not path.exists():
        return []
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = text.split("\n")
    if lines and lines[-1] != "":
        lines = lines[:-1]  # no newline at the end: torn write
    rows: dict[int, dict[str, Any]] = {}
    for rec in csv.reader(lines[1:] if lines and lines[0].startswith("seed") else lines):
        if len(rec) != len(COLUMNS):
            continue
        try:
            row = {
                "seed": int(rec[0]),
                "success": int(rec[1]),
                "reason": rec[2],
                "sim_time_s": float(rec[3]),
                "steps": int(rec[4]),
                "recoveries": int(rec[5]),
                "solve_ms_median": float(rec[6]),
                "outside_steps": int(rec[7]),
                "mpc_failures": int(rec[8]),
                "slack_steps": int(rec[9]),
                "max_abs_applied_N": float(rec[10]),
            }
        except ValueError:
            continue
        rows[row["seed"]] = row
    return [rows[s] for s in sorted(rows)]


def _rewrite(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    write_text_atomic(
        path, ",".join(COLUMNS) + "\n" + "".join(_format_row(r) for r in sorted(rows, key=lambda r: r["seed"]))
    )


class _Appender:
    """Appends complete lines to results.csv: one write per line, flushed and synced."""

    def __init__(self, path: Path) -> None:
        self.fh = open(path, "a", encoding="utf-8")

    def add(self, row: dict[str, Any]) -> None:
        self.fh.write(_format_row(row))
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _save_path(traj_dir: Path, seed: int, path: np.ndarray) -> None:
    write_npy_atomic(traj_dir / f"seed_{seed:06d}.npy", path)


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.total, self.done, self.ok, self.enabled = total, done, 0, enabled
        self.t0 = time.perf_counter()
        self.started = done

    def update(self, success: bool) -> None:
        self.done += 1
        self.ok += int(success)
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        rate = (self.done - self.started) / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        w = 30
        fill = int(w * self.done / max(1, self.total))
        sys.stderr.write(
            f"\r[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} runs, {rate:.2f} runs/s, ETA {eta:5.0f} s "
        )
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


# ---------------------------------------------------------------------------------------
# executors


def _worker_init() -> None:
    """Pool workers ignore SIGINT: Ctrl-C reaches the whole process group, and only the main
    process should act on it (a worker interrupted inside IPOPT would go on with failed solves)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(pool: Any) -> None:
    """Cancel the queued runs and end the pool's worker processes (their results are not wanted)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(5)


def _local_results(
    todo: list[int], cfg: StudyConfig, workers: int, on_restart: Callable[[str], None]
) -> Generator[dict[str, Any], None, None]:
    """Yield result rows from a local process pool; a pool broken by a dead worker is restarted.

    When the caller stops early (an interrupt, an error, the generator closed), the queued runs
    are cancelled and the workers ended, instead of waiting for the runs in progress.
    """
    import multiprocessing as mp

    pending = list(todo)
    restarts = 0
    ctx = mp.get_context("spawn")
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        futs = {pool.submit(run_one_seed, cfg.scenario, s, cfg.snr, cfg.snr_db): s for s in pending}
        try:
            remaining = set(futs)
            while remaining:
                done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for f in done:
                    row = f.result()
                    pending.remove(futs[f])
                    yield row
        except BrokenProcessPool:
            restarts += 1
            if restarts > 10:
                raise RuntimeError("the process pool broke more than 10 times; giving up") from None
            on_restart(f"a worker process died; restarting the pool for {len(pending)} remaining runs")
        except BaseException:
            _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=False, cancel_futures=True)


def _dask_results(
    todo: list[int], cfg: StudyConfig, address: str, info: dict[str, Any] | None = None
) -> Generator[dict[str, Any], None, None]:
    """Yield result rows computed on an existing Dask cluster (lost workers' tasks are retried).

    The task keys carry a digest of the study's settings, so two studies sharing a cluster
    (same scenario name, other noise or scenario fields) never share a result; ``info`` receives
    ``"workers"``, the number of Dask worker threads when the study was submitted.
    """
    from dask.distributed import Client, as_completed

    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {address!r} ({exc})") from None
    try:
        if info is not None:
            info["workers"] = max(1, sum(client.nthreads().values()))
        digest = hashlib.sha1(json.dumps(cfg.identity(), sort_keys=True).encode()).hexdigest()[:12]
        futs = [
            client.submit(
                run_one_seed,
                cfg.scenario,
                s,
                cfg.snr,
                cfg.snr_db,
                key=f"mpcgraph-{cfg.scenario.name}-{digest}-{s}",
                pure=False,
                retries=3,
            )
            for s in todo
        ]
        for fut in as_completed(futs):
            yield fut.result()
    finally:
        client.close()


def run_many(
    cfg: StudyConfig,
    runs: int,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    force: bool = False,
) -> dict[str, Any]:
    """Run (or resume) a Monte Carlo study and write ``results.csv`` and ``summary.json``.

    Parameters
    ----------
    cfg : StudyConfig
        Scenario, noise and seed base.
    runs : int
        Number of runs (seeds ``seed_base .. seed_base + runs - 1``).
    out : str or pathlib.Path
        Output folder; an existing study with the same settings is resumed.
    workers : int, optional
        Local worker processes (default: all cores); ignored with ``scheduler`` (the summary
        then counts the cluster's worker threads).
    scheduler : str, optional
        Address of an existing Dask distributed scheduler (e.g. ``tcp://10.0.0.5:8786``).
    progress : bool, optional
        Draw a progress bar on stderr.
    force : bool, optional
        Discard an existing study in ``out`` with different settings (its results, summary and
        trajectories).

    Returns
    -------
    dict
        The summary (also written to ``summary.json``).

    Raises
    ------
    ConfigError
        Bad ``runs`` or ``workers``, an unusable ``out``, or ``out`` holding a study with other
        settings (without ``force``).
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs <= 0:
        raise ConfigError(f"runs must be a positive integer, got {runs!r}", arguments=("runs",))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers <= 0):
        raise ConfigError(f"workers must be a positive integer, got {workers!r}", arguments=("workers",))
    out = prepare_out_dir(out, "summary.json", resume=True)
    study_file, results_file = out / "study.json", out / "results.csv"
    ident = cfg.identity()
    if study_file.exists():
        try:
            old = json.loads(study_file.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            old = None
        if old != ident:
            if not force:
                raise ConfigError(
                    f"out {str(out)!r} holds a study with other settings; set force to discard it",
                    arguments=("out", "force"),
                )
            for p in (results_file, out / "summary.json", *(out / "trajectories").glob("seed_*.npy")):
                p.unlink(missing_ok=True)
    write_json_atomic(study_file, ident)
    traj_dir = out / "trajectories"
    traj_dir.mkdir(exist_ok=True)
    seeds = list(range(cfg.seed_base, cfg.seed_base + runs))
    previous = read_results(results_file)
    beyond = [r["seed"] for r in previous if r["seed"] not in set(seeds)]
    if beyond and not force:
        raise ConfigError(
            f"out {str(out)!r} holds {len(beyond)} finished runs outside seeds "
            f"{seeds[0]}..{seeds[-1]} (runs = {runs} is smaller than the study?); set force to drop them",
            arguments=("out", "force"),
        )
    done_rows = {r["seed"]: r for r in previous if r["seed"] in set(seeds)}
    _rewrite(results_file, done_rows.values())  # drop torn lines before appending
    todo = [s for s in seeds if s not in done_rows]
    n_workers = 1 if scheduler else (workers or os.cpu_count() or 1)
    bar = _Progress(len(seeds), len(done_rows), progress)
    t0 = time.perf_counter()
    app = _Appender(results_file)
    notes: list[str] = []
    info: dict[str, Any] = {}

    def note(msg: str) -> None:
        notes.append(msg)
        if progress:
            sys.stderr.write(f"\n{msg}\n")

    source = None
    try:
        if todo:
            source = (
                _dask_results(todo, cfg, scheduler, info) if scheduler else _local_results(todo, cfg, n_workers, note)
            )
            for row in source:
                if row["seed"] in done_rows:
                    continue
                _save_path(traj_dir, row["seed"], row.pop("path"))
                app.add(row)
                done_rows[row["seed"]] = row
                bar.update(bool(row["success"]))
    finally:
        if source is not None:
            source.close()  # stop the workers now, even when the error came from here
        app.close()
    wall = time.perf_counter() - t0
    n_workers = info.get("workers", n_workers)
    rows = [done_rows[s] for s in seeds]
    _rewrite(results_file, rows)
    # a resumed study adds up the wall time of its invocations; one that had nothing left to
    # run keeps the worker count of the invocation that did the work
    prev: dict[str, Any] = {}
    if (out / "summary.json").exists():
        try:
            prev = json.loads((out / "summary.json").read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            prev = {}
    if not todo and prev.get("workers"):
        n_workers, scheduler = prev["workers"], prev.get("scheduler", scheduler)
    summary = summarize(
        rows, cfg, wall_s=wall + float(prev.get("wall_s", 0.0) or 0.0), workers=n_workers, scheduler=scheduler
    )
    summary["wall_s_last_invocation"] = wall
    summary["notes"] = list(prev.get("notes", [])) + notes
    write_json_atomic(out / "summary.json", summary)
    return summary


def summarize(
    rows: list[dict[str, Any]], cfg: StudyConfig, wall_s: float, workers: int, scheduler: str | None
) -> dict[str, Any]:
    """The ``summary.json`` document of a study.

    Parameters
    ----------
    rows : list of dict
        ``results.csv`` rows.
    cfg : StudyConfig
    wall_s : float
        Wall time of the study in s (all invocations of a resumed study).
    workers : int
    scheduler : str or None

    Returns
    -------
    dict
    """
    n = len(rows)
    k = sum(int(r["success"]) for r in rows)
    lo, hi = wilson_interval(k, n)
    reasons: dict[str, int] = {}
    for r in rows:
        reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
    return {
        "scenario": cfg.scenario.name,
        "snr": cfg.snr,
        "snr_db": cfg.snr_db,
        "saturation_N": cfg.scenario.saturation,
        "seed_base": cfg.seed_base,
        "runs": n,
        "successes": k,
        "rate": k / n,
        "wilson95": [lo, hi],
        "reasons": reasons,
        "recoveries_total": int(sum(r["recoveries"] for r in rows)),
        "runs_with_recovery": int(sum(r["recoveries"] > 0 for r in rows)),
        "runs_with_slack": int(sum(r["slack_steps"] > 0 for r in rows)),
        "solve_ms_median": float(np.median([r["solve_ms_median"] for r in rows])),
        "wall_s": wall_s,
        "workers": workers,
        "scheduler": scheduler,
        "mpc": {"solver": cfg.scenario.mpc.solver, "horizon": cfg.scenario.mpc.horizon, "dt": cfg.scenario.mpc.dt},
    }
