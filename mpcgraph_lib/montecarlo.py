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
(positions in m) for the trajectory figures.  The folder's files, the lock and the resume
are :mod:`~mpcgraph_lib.studyfolder`'s.

Recordings (``record``, ``mpcgraph montecarlo --record``): ``study.rrd`` holds every run of the
study (map, graph and route once; each run's path at 2 Hz of ``sim_time``, coloured by
outcome, with its recoveries and where it failed; the study's plots), rebuilt from the folder
whenever the study ends or is stopped; ``runs/<seed>.rrd`` is the full recording of a run (what
``mpcgraph run`` writes for that scenario, SNR and seed), made by the worker that ran it and
written by this process.  A resumed study records the finished runs that lack their recording.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import executors
from .errors import ConfigError
from .estimate import estimate_summary
from .files import prepare_out_dir, write_json_atomic, write_npy_atomic
from .interrupts import Interrupted, signals_interrupt
from .rates import rate_text, wilson_interval
from .scenarios import Scenario, footprint_summary
from .sea import sea_summary
from .studyfolder import (
    COLUMNS,
    RECORD_MODES,
    TRAJECTORY_STRIDE,
    ResultsAppender,
    StudyFolder,
    StudyLock,
    path_times,
    read_results,
)
from .studyrecording import check_record, check_same_run, save_run_recordings, write_study_recording

__all__ = [
    "COLUMNS",
    "MAX_RUNS",
    "MAX_SEED",
    "StudyConfig",
    "StudyInterrupted",
    "run_many",
    "PROGRESS_LINE",
    "summarize",
    "wilson_interval",
    "rate_text",
    "read_results",
    "run_one_seed",
    "write_study_recording",
    "RECORD_MODES",
    "path_times",
]


#: Most runs in one study: the finished rows are held in memory (about 1 kB each) and every
#: run leaves a trajectory file (about 2 kB), so 10^5 runs need about 0.1 GB and 0.2 GB.
MAX_RUNS = 100_000

#: Largest noise seed (a 64-bit signed integer: it is part of a file name and of the CSV).
MAX_SEED = 2**63 - 1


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
        """The settings that must match for a resume (JSON-able): ``study.json``.

        Form :data:`IDENTITY_FORM`: every field of the scenario a run depends on (its
        ``repr``; not the ``description``, which is prose, nor the map's and vessel's names or
        paths), the SHA-256 of the map file's and the vessel file's content (an edited file
        is a study with other settings; a moved one is not), the noise, seeds and method.

        Returns
        -------
        dict
        """
        from .maps import map_file_sha256
        from .vessels import vessel_file_sha256

        sc = self.scenario
        settings = {f.name: repr(getattr(sc, f.name)) for f in fields(sc) if f.name not in _NOT_SETTINGS}
        for name in _without_effect(sc):  # as every study had it before the field existed, or idle
            del settings[name]
        return {
            "identity_form": IDENTITY_FORM,
            "scenario": sc.name,
            "scenario_settings": settings,
            "map_sha256": map_file_sha256(sc.map),
            "vessel_sha256": vessel_file_sha256(sc.vessel),
            "snr": self.snr,
            "snr_db": self.snr_db,
            "seed_base": self.seed_base,
            "method": self.method,
        }

    def digest(self) -> str:
        """A short digest of :meth:`identity` (12 hex digits of its SHA-1): tells studies apart in
        Dask task keys and recording ids.

        Returns
        -------
        str
        """
        return hashlib.sha1(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:12]

    def matches_first_form(self, old: Any) -> bool:
        """Whether a ``study.json`` of the form before :data:`IDENTITY_FORM` has these settings.

        That form (issue 23 replaced it) held ``repr(scenario)`` and the map's and vessel's
        names or paths, not their content; it is accepted once, when everything but the
        scenario's ``description`` matches, and then rewritten in the new form.  What the
        files held then cannot be checked.

        Parameters
        ----------
        old : Any
            The parsed ``study.json``.

        Returns
        -------
        bool
        """
        if not isinstance(old, dict) or set(old) != {
            "scenario",
            "scenario_repr",
            "snr",
            "snr_db",
            "seed_base",
            "method",
        }:
            return False
        plain = {"scenario": self.scenario.name, "snr": self.snr, "snr_db": self.snr_db}
        plain.update(seed_base=self.seed_base, method=self.method)
        if any(old[k] != v for k, v in plain.items()):
            return False
        # repr(scenario) ends with its last field, ", description='...')": compare all before it
        now = _repr_before_added_fields(self.scenario)
        tail = f", description={self.scenario.description!r})"
        head = now[: -len(tail)] + ", description="
        rest = old["scenario_repr"][len(head) :] if isinstance(old["scenario_repr"], str) else ""
        return now.endswith(tail) and old["scenario_repr"].startswith(head) and _is_str_repr_then_paren(rest)


#: Form of :meth:`StudyConfig.identity` (``identity_form`` in ``study.json``); the form before
#: it (no such key) is accepted once by :meth:`StudyConfig.matches_first_form`.
IDENTITY_FORM = 2
#: Scenario fields that are not settings of a run: prose, and the files' names (their content
#: is recorded instead).
_NOT_SETTINGS = ("description", "map", "vessel")
#: Scenario fields added after identity form 2, with the value every study had before: at that
#: value they are left out of the identity, so that the studies written before still resume.
_ADDED_LATER: dict[str, Any] = {
    "footprint": "centre",
    "sea": None,
    "tracking": None,
    "estimate": "none",
    "observer_tau": 1.0,
}


def _without_effect(sc: Scenario) -> list[str]:
    """The scenario's fields left out of its identity: those of :data:`_ADDED_LATER` at the value
    every study had before they existed, and the observer's time constant without the observer."""
    names = [name for name, before in _ADDED_LATER.items() if getattr(sc, name) == before]
    if sc.estimate == "none" and "observer_tau" not in names:
        names.append("observer_tau")
    return names


def _repr_before_added_fields(sc: Scenario) -> str:
    """``repr(sc)`` as it read before the fields of :data:`_ADDED_LATER` (at their old value) existed."""
    from .ocp import repr_leaving_out

    return repr_leaving_out(sc, _without_effect(sc))


def _is_str_repr_then_paren(text: str) -> bool:
    """``text`` is the ``repr`` of a string followed by ``)`` and nothing else."""
    import ast

    if not text.endswith(")"):
        return False
    try:
        return isinstance(ast.literal_eval(text[:-1]), str)
    except (ValueError, SyntaxError):
        return False


# ---------------------------------------------------------------------------------------
# the work of one seed (runs in a worker process, or in this one with one worker)

_MISSIONS: dict[Any, Any] = {}
_BASELINES: dict[Any, Any] = {}
_CACHE_LOCK = threading.Lock()
#: Missions (and baseline plans) kept per thread, the most recently used: a worker runs one
#: study's scenario, but with one worker the studies run in this process one after another.
KEEP_MISSIONS = 4


def _mission_key(scenario: Scenario) -> tuple[int, str, str, str]:
    """The cache key of a scenario's mission: the thread (a mission's compiled solver keeps its
    workspace between calls, so studies in two threads must not share one), the scenario, and
    the content of its map and vessel files (an edited file is another mission, as it is
    another study: :meth:`StudyConfig.identity`)."""
    from .maps import map_file_sha256
    from .vessels import vessel_file_sha256

    return threading.get_ident(), repr(scenario), map_file_sha256(scenario.map), vessel_file_sha256(scenario.vessel)


def _kept(cache: dict[Any, Any], key: Any, build: Callable[[], Any]) -> Any:
    """``cache[key]``, built on first use; beyond :data:`KEEP_MISSIONS` entries of the same
    thread (a key's first item) the least recently used of them are dropped."""
    with _CACHE_LOCK:
        value = cache.pop(key, None)
    if value is None:
        value = build()
    with _CACHE_LOCK:
        cache[key] = value  # now the most recent
        mine = [k for k in cache if k[0] == key[0]]
        for old in mine[: max(0, len(mine) - KEEP_MISSIONS)]:
            del cache[old]
    return value


def run_one_seed(
    scenario: Scenario, seed: int, snr: float, snr_db: bool = False, method: str = "mpc-graph", record: str = "none"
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
    record : str, optional
        One of :data:`RECORD_MODES`: whether this run's full recording is made (``"failures"``:
        when it misses the goal).

    Returns
    -------
    dict
        The ``results.csv`` row (keys :data:`COLUMNS`); ``"path"``: the positions (k, 2) in m as
        a float32 array, every :data:`TRAJECTORY_STRIDE`-th sample (every one with
        ``record="full"``) and the last; ``"recovery_xy"``: (n, 3) float32 rows ``[t, x, y]`` (s,
        m) where the run continued from another node (the baseline: re-planned); and, for a
        recorded run, ``"rrd"``: the bytes of its ``.rrd`` (:func:`~mpcgraph_lib.recording.run_rrd_bytes`).
    """
    from .noise import ActuatorNoise
    from .simulate import prepare
    from .tracking import check_method, prepare_baseline, run_method

    key = _mission_key(scenario)
    mission = _kept(_MISSIONS, key, lambda: prepare(scenario))
    baseline = None
    if check_method(method) == "trajectory":
        baseline = _kept(_BASELINES, key, lambda: prepare_baseline(mission))
    noise = ActuatorNoise.for_scenario(scenario, snr, snr_db)
    record = check_record(record)
    run, ctl = run_method(mission, method, baseline, seed=seed, noise=noise, record_predictions=record != "none")
    stride = 1 if record == "full" else TRAJECTORY_STRIDE
    path = np.vstack([run.X[::stride, :2], run.X[-1:, :2]]).astype(np.float32)
    dt = scenario.mpc.dt
    if ctl is None:
        at = run.recovery_steps
    else:
        at = np.array([min(int(round(t / dt)), run.steps) for t, _ in ctl.plans[1:]], dtype=np.int64)
    recovery_xy = np.column_stack([at * dt, run.X[at, :2]]).astype(np.float32).reshape(-1, 3)
    extra: dict[str, Any] = {"path": path, "recovery_xy": recovery_xy}
    if record in ("all", "full") or (record == "failures" and not run.success):
        from .recording import run_rrd_bytes

        extra["rrd"] = run_rrd_bytes(run, mission, plans=None if ctl is None else ctl.plans)
    return extra | {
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
    }


# ---------------------------------------------------------------------------------------
# progress


#: A progress line of a study, as :class:`_Progress` writes it to stderr (``\\r[###...] 12/1000
#: runs, ...``); ``mpcgraph reproduce`` shows these on the terminal and keeps them out of the
#: executed notebooks.
PROGRESS_LINE = re.compile(r"\r\[[#.]*\] [^\r\n]*\n?")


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
        end = "\n" if self.done == self.total else ""
        sys.stderr.write(
            f"\r[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} runs, {rate:.2f} runs/s, ETA {eta:5.0f} s {end}"
        )
        sys.stderr.flush()


# ---------------------------------------------------------------------------------------
# stopping a study


class StudyInterrupted(Interrupted):
    """The study was stopped by a signal (SIGINT, SIGTERM or SIGHUP); finished runs are kept.

    Parameters
    ----------
    signum : int
        The signal's number.
    """


def _signals_stop_the_study() -> Any:
    """SIGTERM and SIGHUP stop the study as Ctrl-C does (:func:`~mpcgraph_lib.interrupts.signals_interrupt`:
    a signal ignored at the start, as under ``nohup``, stays ignored)."""
    return signals_interrupt(StudyInterrupted)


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
# the study


def run_many(
    cfg: StudyConfig,
    runs: int,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    force: bool = False,
    record: str = "failures",
) -> dict[str, Any]:
    """Run (or resume) a Monte Carlo study and write ``results.csv``, ``summary.json`` and its recordings.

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
        Local worker processes (default: all cores); with 1 (also the default on a one-core
        machine), the runs are made in this process, one after another, with no pool to start (a
        crash of a run then ends the study; with more, a dead worker is replaced); ignored with
        ``scheduler`` (the summary then counts the cluster's worker threads).
    scheduler : str, optional
        Address of an existing Dask distributed scheduler (e.g. ``tcp://10.0.0.5:8786``).
    progress : bool, optional
        Draw a progress bar on stderr.
    force : bool, optional
        Discard an existing study in ``out`` with different settings (its results, summary,
        trajectories and recordings).
    record : str, optional
        One of :data:`RECORD_MODES` (default ``"failures"``): ``runs/<seed>.rrd`` is written for
        each recorded run as it finishes (a stopped study loses none), and for finished runs of
        an earlier invocation that lack it (they are run again, with the same result);
        ``study.rrd`` is rebuilt from the folder when the study completes (not with ``"none"``).

    Returns
    -------
    dict
        The summary (also written to ``summary.json``).

    Raises
    ------
    ConfigError
        Bad ``runs``, ``workers``, seed base, ``scheduler`` or ``record``, an unusable ``out``,
        ``out`` in use by another study, or holding a study with other settings (without ``force``).
    OSError
        A result file could not be written in full (full disk, file-size limit); the study
        stops and that run is not counted.
    StudyInterrupted
        SIGINT, SIGTERM or SIGHUP.
    """
    seeds = _check_settings(cfg, runs, workers)
    record = check_record(record)
    client = executors.dask_client(scheduler) if scheduler else None
    created_out = not Path(out).exists()
    try:
        out = prepare_out_dir(out, "summary.json", resume=True)
        lock = StudyLock(out)
    except BaseException:
        if client is not None:
            client.close()
        raise
    folder = StudyFolder(out, created_out)
    finished = False
    try:
        with _signals_stop_the_study():
            folder.check_settings(cfg.identity(), force, first_form=cfg.matches_first_form)
            done = folder.resume(seeds, force)
            n_before = len(done)
            wall, n_workers, notes = _run_missing(folder, cfg, seeds, done, workers, client, progress, record)
            client = None  # closed by the executor
            summary = _finish(folder, cfg, seeds, done, wall, n_workers, scheduler, notes, ran=len(done) > n_before)
            if record != "none":
                write_study_recording(folder, cfg, done)
            finished = True
            return summary
    finally:
        if client is not None:
            client.close()
        if not finished and not folder.has_results():
            folder.remove_created()
        lock.release()
        if not finished and folder.created_out and not any(folder.out.iterdir()):
            folder.out.rmdir()


def _run_missing(
    folder: StudyFolder,
    cfg: StudyConfig,
    seeds: range,
    done: dict[int, dict[str, Any]],
    workers: int | None,
    client: Any,
    progress: bool,
    record: str = "none",
) -> tuple[float, int, list[str]]:
    """Run the seeds not in ``done`` (streamed), saving each path, recording and row as it finishes;
    then the finished seeds that ``record`` wants recorded and lack their recording.

    Returns the wall time in s, the number of workers and the notes (pool restarts, re-runs).
    """
    n_workers = 1 if client is not None else (workers or os.cpu_count() or 1)
    bar = _Progress(len(seeds), len(done), progress)
    notes: list[str] = []
    info: dict[str, Any] = {}

    def note(msg: str) -> None:
        notes.append(msg)
        if progress:
            sys.stderr.write(f"\n{msg}\n")

    unrecorded = [
        s
        for s in seeds
        if s in done
        and (record in ("all", "full") or (record == "failures" and not done[s]["success"]))
        and not folder.run_recording(s).exists()
    ]
    if unrecorded:
        note(f"{len(unrecorded)} finished runs lack their recording: running them again to record them")
    todo = itertools.chain((s for s in seeds if s not in done), iter(unrecorded))
    t0 = time.perf_counter()
    if len(done) == len(seeds) and not unrecorded:
        if client is not None:
            client.close()
        return 0.0, n_workers, notes
    source = _results(cfg, record, todo, n_workers, client, note, info)
    app = ResultsAppender(folder.results)
    try:
        for row in source:
            seed = row["seed"]
            if seed in done:  # run again for its recording
                if "rrd" in row and not folder.run_recording(seed).exists():
                    check_same_run(done[seed], row, note)
                    save_run_recordings(folder, row)
                continue
            write_npy_atomic(folder.trajectory_file(seed), row.pop("path"))
            save_run_recordings(folder, row)
            app.add(row)
            done[seed] = row
            bar.update(bool(row["success"]))
    finally:
        source.close()  # stop the workers now, even when the error came from here
        app.close()
        folder.remove_temporaries()  # a write a signal cut short (its rename never came)
    return time.perf_counter() - t0, info.get("workers", n_workers), notes


def _results(
    cfg: StudyConfig,
    record: str,
    todo: Iterator[int],
    n_workers: int,
    client: Any,
    note: Callable[[str], None],
    info: dict[str, Any],
) -> Iterator[dict[str, Any]]:
    """The rows of the study's runs from its executor: the Dask cluster of ``client`` (task keys
    carry a digest of the settings, so studies sharing a cluster never share a result), this
    process with one worker, else a local pool (:mod:`~mpcgraph_lib.executors`)."""
    run = (run_one_seed, cfg.scenario, cfg.snr, cfg.snr_db, cfg.method, record)
    if client is not None:
        key = f"mpcgraph-{cfg.scenario.name}-{cfg.digest()}-{record}"
        return executors.dask_results(run, todo, client, key, info)
    if n_workers == 1:
        return executors.inline_results(run, todo)
    return executors.local_results(run, todo, n_workers, note)


def _finish(
    folder: StudyFolder,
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
    folder.write_results(rows)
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
    """The ``summary.json`` document of a study: its method (with the trajectory baseline's
    settings), scenario (map name or file, vessel name or file, start pose and goal), the plant's
    sea (:func:`~mpcgraph_lib.sea.sea_summary`: ``None`` in calm water), the NMPC's estimate
    (:func:`~mpcgraph_lib.estimate.estimate_summary`), noise,
    success rate with its 95 % Wilson interval, failure reasons, timing and workers.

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
        "footprint": footprint_summary(sc),
        "sea": sea_summary(sc.sea),
        "estimate": estimate_summary(sc.estimate, tau=sc.observer_tau),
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
        # the baseline's path, timing and recovery settings (box_margin None: the NMPC's rectangle margin)
        "trajectory": asdict(sc.trajectory) if cfg.method == "trajectory" else None,
        # the baseline's own tracking NMPC settings (tuned ones), when it has them
        "tracking": asdict(sc.tracking) if cfg.method == "trajectory" and sc.tracking is not None else None,
    }
