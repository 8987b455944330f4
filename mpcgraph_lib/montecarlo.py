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
import fcntl
import hashlib
import io
import itertools
import json
import math
import os
import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Generator, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .files import prepare_out_dir, write_all, write_json_atomic, write_npy_atomic, write_text_atomic
from .scenarios import Scenario

__all__ = [
    "COLUMNS",
    "MAX_RUNS",
    "MAX_SEED",
    "StudyConfig",
    "StudyInterrupted",
    "run_many",
    "summarize",
    "wilson_interval",
    "read_results",
    "run_one_seed",
]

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
    "effort_N2s",
)

#: Keep every k-th position of a run's path in ``trajectories/``.
TRAJECTORY_STRIDE = 5

#: Most runs in one study: the finished rows are held in memory (about 1 kB each) and every
#: run leaves a trajectory file (about 2 kB), so 10^5 runs need about 0.1 GB and 0.2 GB.
MAX_RUNS = 100_000

#: Largest noise seed (a 64-bit signed integer: it is part of a file name and of the CSV).
MAX_SEED = 2**63 - 1

#: Runs submitted ahead per worker: enough to keep every worker busy, bounded in memory.
IN_FLIGHT_PER_WORKER = 4

#: What ``scheduler`` may look like: ``[protocol://]host:port``.
_SCHEDULER = re.compile(r"(?:[a-z][a-z0-9+.-]*://)?[\w.\-\[\]:]+:\d{1,5}")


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
    method : str
        ``"mpc-graph"`` or ``"trajectory"`` (the baseline of :mod:`~mpcgraph_lib.tracking`).
    """

    scenario: Scenario
    snr: float
    snr_db: bool = False
    seed_base: int = 0
    method: str = "mpc-graph"

    def identity(self) -> dict[str, Any]:
        """The settings that must match for a resume (JSON-able)."""
        return {
            "scenario": self.scenario.name,
            "scenario_repr": repr(self.scenario),
            "snr": self.snr,
            "snr_db": self.snr_db,
            "seed_base": self.seed_base,
            "method": self.method,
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
_BASELINES: dict[str, Any] = {}


def run_one_seed(
    scenario: Scenario, seed: int, snr: float, snr_db: bool = False, method: str = "mpc-graph"
) -> dict[str, Any]:
    """Simulate one noisy run; the mission (and the baseline's plan) is built once per process and reused.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Noise seed.
    snr : float
        Thrust-noise SNR.
    snr_db : bool, optional
        Read ``snr`` in dB.
    method : str, optional
        ``"mpc-graph"`` or ``"trajectory"``; for the baseline, ``recoveries`` counts re-plans.

    Returns
    -------
    dict
        The ``results.csv`` row (keys :data:`COLUMNS`) and ``"path"``: the decimated positions
        (k, 2) in m as a float32 array.
    """
    from .noise import ActuatorNoise
    from .simulate import prepare
    from .tracking import check_method, prepare_baseline, run_method

    key = repr(scenario)
    mission = _MISSIONS.get(key)
    if mission is None:
        mission = _MISSIONS[key] = prepare(scenario)
    baseline = None
    if check_method(method) == "trajectory":
        baseline = _BASELINES.get(key)
        if baseline is None:
            baseline = _BASELINES[key] = prepare_baseline(mission)
    noise = ActuatorNoise.for_scenario(scenario, snr, snr_db)
    run, _ = run_method(mission, method, baseline, seed=seed, noise=noise, record_predictions=False)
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
        "effort_N2s": round(float(scenario.mpc.dt * np.sum(run.F_cmd**2)), 6),
        "path": path,
    }


# ---------------------------------------------------------------------------------------
# results file


def _format_row(row: dict[str, Any]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in COLUMNS])
    return buf.getvalue()


#: Converters of the ``results.csv`` columns, in :data:`COLUMNS` order.
_TYPES: tuple[Callable[[str], Any], ...] = (int, int, str, float, int, int, float, int, int, int, float, float)


def _parse_line(line: str) -> dict[str, Any] | None:
    """The row of one ``results.csv`` line, or ``None`` when the line is not a complete row."""
    try:
        [rec] = list(csv.reader([line], strict=True))
    except (csv.Error, ValueError):
        return None
    if len(rec) != len(COLUMNS):
        return None
    try:
        row = {c: conv(v) for c, conv, v in zip(COLUMNS, _TYPES, rec, strict=True)}
    except ValueError:
        return None
    if row["seed"] < 0 or row["success"] not in (0, 1) or not row["reason"].isidentifier():
        return None
    return row


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Read the complete, well-formed rows of a ``results.csv``, line by line.

    Each line is parsed on its own, so a malformed line (a torn write, a stray quote) costs
    only itself; a line without its newline at the end of the file is a torn write and is
    dropped.  When a seed occurs more than once, its first complete row is kept (later ones
    cannot replace a genuine result).  Linear in the file's size.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    list of dict
        One dict per run with the :data:`COLUMNS` as keys (numbers converted), by seed.
    """
    path = Path(path)
    if not path.exists():
        return []
    rows: dict[int, dict[str, Any]] = {}
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        for line in fh:
            if not line.endswith("\n"):
                break  # torn last line
            row = _parse_line(line[:-1].removesuffix("\r"))
            if row is not None and row["seed"] not in rows:
                rows[row["seed"]] = row
    return [rows[s] for s in sorted(rows)]


def _rewrite(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    write_text_atomic(
        path, ",".join(COLUMNS) + "\n" + "".join(_format_row(r) for r in sorted(rows, key=lambda r: r["seed"]))
    )


class _Appender:
    """Appends complete lines to results.csv: every byte written (or an error), then synced."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)

    def add(self, row: dict[str, Any]) -> None:
        write_all(self.fd, _format_row(row).encode("utf-8"), self.path)
        os.fsync(self.fd)

    def close(self) -> None:
        os.close(self.fd)


def _trajectory_file(traj_dir: Path, seed: int) -> Path:
    return traj_dir / f"seed_{seed:06d}.npy"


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
# the study folder: lock, settings, resume


class StudyInterrupted(KeyboardInterrupt):
    """The study was stopped by a signal (SIGINT, SIGTERM or SIGHUP); finished runs are kept.

    Parameters
    ----------
    signum : int
        The signal's number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def _signals_stop_the_study() -> Generator[None, None, None]:
    """SIGTERM and SIGHUP stop the study as Ctrl-C does (only in the main thread, where they arrive)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum: int, frame: Any) -> None:
        raise StudyInterrupted(signum)

    old = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


class _StudyLock:
    """An exclusive ``flock`` on ``out/.study.lock``, naming the holder's pid, held for the study's life.

    The lock file is removed on release (while still locked); a process that opened it just
    before checks, once it holds the lock, that the file is still the one in the folder.
    """

    NAME = ".study.lock"

    def __init__(self, out: Path) -> None:
        self.path = out / self.NAME
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise ConfigError(
                    f"out {str(out)!r} is in use by a running study (pid {holder}); wait for it to end "
                    "or choose another folder",
                    arguments=("out",),
                ) from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file after we opened it: take the new one
        self.fd = fd
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)

    def release(self) -> None:
        self.path.unlink(missing_ok=True)
        os.close(self.fd)


@dataclass
class _Folder:
    """The study's files, and which of them this invocation created (removed if it fails early)."""

    out: Path
    created_out: bool
    created: list[Path] = field(default_factory=list)

    @property
    def study(self) -> Path:
        return self.out / "study.json"

    @property
    def results(self) -> Path:
        return self.out / "results.csv"

    @property
    def summary(self) -> Path:
        return self.out / "summary.json"

    @property
    def trajectories(self) -> Path:
        return self.out / "trajectories"

    def remove_created(self) -> None:
        """Remove what this invocation created (nothing finished, so nothing of value is lost)."""
        for p in reversed(self.created):
            if p.is_dir():
                for q in p.glob(".*.tmp"):
                    q.unlink(missing_ok=True)
                try:
                    p.rmdir()
                except OSError:
                    pass  # not empty: it holds something we did not create
            else:
                p.unlink(missing_ok=True)
        if self.created_out:
            try:
                self.out.rmdir()
            except OSError:
                pass


def _check_study_settings(folder: _Folder, cfg: StudyConfig, force: bool) -> None:
    """Refuse (or, with ``force``, discard) a study of other settings in the folder; write ``study.json``."""
    ident = cfg.identity()
    if folder.study.exists():
        try:
            old = json.loads(folder.study.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            old = None
        if old != ident:
            if not force:
                raise ConfigError(
                    f"out {str(folder.out)!r} holds a study with other settings; set force to discard it",
                    arguments=("out", "force"),
                )
            for p in (folder.results, folder.summary, *folder.trajectories.glob("seed_*.npy")):
                p.unlink(missing_ok=True)
    else:
        folder.created.append(folder.study)
    write_json_atomic(folder.study, ident)
    if not folder.trajectories.exists():
        folder.trajectories.mkdir()
        folder.created.append(folder.trajectories)


def _resume(folder: _Folder, seeds: range, force: bool) -> dict[int, dict[str, Any]]:
    """The finished rows of the study's seeds; ``results.csv`` rewritten without torn or foreign lines."""
    if not folder.results.exists():
        folder.created.append(folder.results)
    previous = read_results(folder.results)
    beyond = sum(1 for r in previous if r["seed"] not in seeds)
    if beyond and not force:
        raise ConfigError(
            f"out {str(folder.out)!r} holds {beyond} finished runs outside seeds "
            f"{seeds[0]}..{seeds[-1]} (runs = {len(seeds)} is smaller than the study?); set force to drop them",
            arguments=("out", "force"),
        )
    done = {r["seed"]: r for r in previous if r["seed"] in seeds}
    _rewrite(folder.results, done.values())  # drop torn lines before appending
    return done


def _check_settings(cfg: StudyConfig, runs: int, workers: int | None) -> range:
    """The study's seeds; one-line errors for bad counts, noise, map or vessel (before anything is written)."""
    if isinstance(runs, bool) or not isinstance(runs, int) or not 0 < runs <= MAX_RUNS:
        raise ConfigError(f"runs must be an integer in [1, {MAX_RUNS}], got {runs!r}", arguments=("runs",))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers <= 0):
        raise ConfigError(f"workers must be a positive integer, got {workers!r}", arguments=("workers",))
    base = cfg.seed_base
    if isinstance(base, bool) or not isinstance(base, int) or not 0 <= base <= MAX_SEED - runs + 1:
        raise ConfigError(
            f"seed_base must be an integer in [0, {MAX_SEED - runs + 1}] for {runs} runs, got {base!r}",
            arguments=("seed_base",),
        )
    from .maps import load_map
    from .noise import ActuatorNoise
    from .vessels import load_vessel

    ActuatorNoise.for_scenario(cfg.scenario, cfg.snr, cfg.snr_db)
    load_map(cfg.scenario.map)  # a bad map or vessel file fails here, not in every worker
    load_vessel(cfg.scenario.vessel)
    return range(base, base + runs)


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
    todo: Iterator[int], cfg: StudyConfig, workers: int, on_restart: Callable[[str], None]
) -> Generator[dict[str, Any], None, None]:
    """Yield result rows from a local process pool; a pool broken by a dead worker is restarted.

    At most :data:`IN_FLIGHT_PER_WORKER` runs per worker are submitted at a time, so memory
    does not grow with the number of runs.  When the caller stops early (an interrupt, an
    error, the generator closed), the queued runs are cancelled and the workers ended,
    instead of waiting for the runs in progress.
    """
    import multiprocessing as mp

    retry: deque[int] = deque()  # runs lost with a broken pool, submitted again first
    restarts = 0
    limit = IN_FLIGHT_PER_WORKER * workers
    ctx = mp.get_context("spawn")

    def next_seed() -> int | None:
        return retry.popleft() if retry else next(todo, None)

    while True:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        futs: dict[Any, int] = {}
        try:
            while True:
                while len(futs) < limit and (s := next_seed()) is not None:
                    futs[pool.submit(run_one_seed, cfg.scenario, s, cfg.snr, cfg.snr_db, cfg.method)] = s
                if not futs:
                    return
                done, _ = wait(futs, return_when=FIRST_COMPLETED)
                for f in done:
                    row = f.result()
                    del futs[f]
                    yield row
        except BrokenProcessPool:
            restarts += 1
            if restarts > 10:
                raise RuntimeError("the process pool broke more than 10 times; giving up") from None
            retry.extend(sorted(futs.values()))
            on_restart(f"a worker process died; restarting the pool ({len(retry)} runs were in progress)")
        except BaseException:
            _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=False, cancel_futures=True)


def _dask_client(address: str) -> Any:
    """A client of an existing Dask scheduler, or a one-line error (before anything is written)."""
    from dask.distributed import Client

    if not _SCHEDULER.fullmatch(address):
        raise ConfigError(
            f"scheduler must be an address such as tcp://host:8786, got {address!r}", arguments=("scheduler",)
        )
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ConfigError(
            f"scheduler {address!r}: cannot reach the Dask scheduler ({exc})", arguments=("scheduler",)
        ) from None


def _dask_results(
    todo: Iterator[int], cfg: StudyConfig, client: Any, info: dict[str, Any] | None = None
) -> Generator[dict[str, Any], None, None]:
    """Yield result rows computed on an existing Dask cluster (lost workers' tasks are retried).

    The task keys carry a digest of the study's settings, so two studies sharing a cluster
    (same scenario name, other noise or scenario fields) never share a result; ``info`` receives
    ``"workers"``, the number of Dask worker threads when the study was submitted.  At most
    :data:`IN_FLIGHT_PER_WORKER` tasks per worker thread are submitted at a time.
    """
    from dask.distributed import as_completed

    try:
        threads = max(1, sum(client.nthreads().values()))
        if info is not None:
            info["workers"] = threads
        digest = hashlib.sha1(json.dumps(cfg.identity(), sort_keys=True).encode()).hexdigest()[:12]

        def submit(s: int) -> Any:
            return client.submit(
                run_one_seed,
                cfg.scenario,
                s,
                cfg.snr,
                cfg.snr_db,
                cfg.method,
                key=f"mpcgraph-{cfg.scenario.name}-{digest}-{s}",
                pure=False,
                retries=3,
            )

        queue = as_completed([submit(s) for s in itertools.islice(todo, IN_FLIGHT_PER_WORKER * threads)])
        for fut in queue:
            yield fut.result()
            s = next(todo, None)
            if s is not None:
                queue.add(submit(s))
    finally:
        client.close()


# ---------------------------------------------------------------------------------------
# the study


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

    The study holds an exclusive lock on ``out`` for its whole life: a second study into the
    same folder is refused, naming the running one's pid.  SIGTERM and SIGHUP stop it as
    Ctrl-C does (:class:`StudyInterrupted`): the workers are ended and the finished runs kept
    for a resume.  A failure before any run finished leaves nothing behind that this call
    created.

    Parameters
    ----------
    cfg : StudyConfig
        Scenario, noise and seed base.
    runs : int
        Number of runs, at most :data:`MAX_RUNS` (seeds ``seed_base .. seed_base + runs - 1``).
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
        Bad ``runs``, ``workers``, seed base or ``scheduler``, an unusable ``out``, ``out`` in
        use by another study, or holding a study with other settings (without ``force``).
    OSError
        A result file could not be written in full (full disk, file-size limit); the study
        stops and that run is not counted.
    StudyInterrupted
        SIGINT, SIGTERM or SIGHUP.
    """
    seeds = _check_settings(cfg, runs, workers)
    client = _dask_client(scheduler) if scheduler else None
    created_out = not Path(out).exists()
    try:
        out = prepare_out_dir(out, "summary.json", resume=True)
        lock = _StudyLock(out)
    except BaseException:
        if client is not None:
            client.close()
        raise
    folder = _Folder(out, created_out)
    finished = False
    try:
        with _signals_stop_the_study():
            _check_study_settings(folder, cfg, force)
            done = _resume(folder, seeds, force)
            n_before = len(done)
            wall, n_workers, notes = _run_missing(folder, cfg, seeds, done, workers, client, progress)
            client = None  # closed by the executor
            summary = _finish(folder, cfg, seeds, done, wall, n_workers, scheduler, notes, ran=len(done) > n_before)
            finished = True
            return summary
    finally:
        if client is not None:
            client.close()
        if not finished and not _has_results(folder):
            folder.remove_created()
        lock.release()
        if not finished and folder.created_out and not any(folder.out.iterdir()):
            folder.out.rmdir()


def _has_results(folder: _Folder) -> bool:
    return folder.results.exists() and folder.results.stat().st_size > len(",".join(COLUMNS)) + 1


def _run_missing(
    folder: _Folder,
    cfg: StudyConfig,
    seeds: range,
    done: dict[int, dict[str, Any]],
    workers: int | None,
    client: Any,
    progress: bool,
) -> tuple[float, int, list[str]]:
    """Run the seeds not in ``done`` (streamed), saving each path and row as it finishes.

    Returns the wall time in s, the number of workers and the notes (pool restarts).
    """
    n_workers = 1 if client is not None else (workers or os.cpu_count() or 1)
    bar = _Progress(len(seeds), len(done), progress)
    notes: list[str] = []
    info: dict[str, Any] = {}

    def note(msg: str) -> None:
        notes.append(msg)
        if progress:
            sys.stderr.write(f"\n{msg}\n")

    todo = (s for s in seeds if s not in done)
    t0 = time.perf_counter()
    if len(done) == len(seeds):
        if client is not None:
            client.close()
        return 0.0, n_workers, notes
    source = (
        _dask_results(todo, cfg, client, info) if client is not None else _local_results(todo, cfg, n_workers, note)
    )
    app = _Appender(folder.results)
    try:
        for row in source:
            if row["seed"] in done:
                continue
            write_npy_atomic(_trajectory_file(folder.trajectories, row["seed"]), row.pop("path"))
            app.add(row)
            done[row["seed"]] = row
            bar.update(bool(row["success"]))
    finally:
        source.close()  # stop the workers now, even when the error came from here
        app.close()
    return time.perf_counter() - t0, info.get("workers", n_workers), notes


def _finish(
    folder: _Folder,
    cfg: StudyConfig,
    seeds: range,
    done: dict[int, dict[str, Any]],
    wall: float,
    n_workers: int,
    scheduler: str | None,
    notes: list[str],
    ran: bool,
) -> dict[str, Any]:
    """Rewrite ``results.csv`` sorted and write ``summary.json`` (adding up resumed invocations)."""
    rows = [done[s] for s in seeds]
    _rewrite(folder.results, rows)
    # a resumed study adds up the wall time of its invocations; one that had nothing left to
    # run keeps the worker count of the invocation that did the work
    prev: dict[str, Any] = {}
    if folder.summary.exists():
        try:
            prev = json.loads(folder.summary.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            prev = {}
        if not isinstance(prev, dict):
            prev = {}
    if not ran and prev.get("workers"):
        n_workers, scheduler = prev["workers"], prev.get("scheduler", scheduler)
    summary = summarize(
        rows, cfg, wall_s=wall + float(prev.get("wall_s", 0.0) or 0.0), workers=n_workers, scheduler=scheduler
    )
    summary["wall_s_last_invocation"] = wall
    summary["notes"] = list(prev.get("notes", [])) + notes
    write_json_atomic(folder.summary, summary)
    return summary


def summarize(
    rows: list[dict[str, Any]], cfg: StudyConfig, wall_s: float, workers: int, scheduler: str | None
) -> dict[str, Any]:
    """The ``summary.json`` document of a study: its scenario (map name or file, vessel name or
    file, start pose and goal), noise, success rate with its 95 % Wilson interval, failure
    reasons, timing and workers.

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
    sc = cfg.scenario
    return {
        "method": cfg.method,
        "scenario": sc.name,
        "map": sc.map,
        "vessel": sc.vessel,
        "start": list(sc.start),
        "goal": list(sc.goal),
        "graph_seed": sc.graph_seed,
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
