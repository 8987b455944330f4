"""The recordings of a Monte Carlo study (``record``): which runs get their full recording, writing
``runs/<seed>.rrd`` as runs finish, and ``study.rrd`` rebuilt from the study folder.

The recordings' content is :mod:`~mpcgraph_lib.recording`'s; the folder's layout is
:mod:`~mpcgraph_lib.studyfolder`'s; :func:`~mpcgraph_lib.montecarlo.run_many` calls these.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import check_choice
from .files import write_bytes_atomic, write_npy_atomic
from .rates import rate_text, wilson_interval
from .studyfolder import RECORD_MODES, StudyFolder, path_times

__all__ = ["check_record", "save_run_recordings", "check_same_run", "write_study_recording"]


def check_record(record: Any) -> str:
    """``record`` if it is one of :data:`RECORD_MODES`, else a one-line :class:`ConfigError`.

    Parameters
    ----------
    record : Any

    Returns
    -------
    str
    """
    return check_choice("record", record, RECORD_MODES)


def save_run_recordings(folder: StudyFolder, row: dict[str, Any]) -> None:
    """Write a finished run's recovery places and its recording (both popped from ``row``), atomically.

    Parameters
    ----------
    folder : StudyFolder
        The study folder: ``trajectories/seed_NNNNNN_recoveries.npy`` (rows ``[t, x, y]`` in s,
        m, m) and ``runs/<seed>.rrd`` are written in it.
    row : dict
        The run's result as :func:`~mpcgraph_lib.montecarlo.run_one_seed` returns it; its
        ``recovery_xy``, ``rrd`` and ``path`` are removed, the rest is left for ``results.csv``.
    """
    rec_xy, rrd = row.pop("recovery_xy", None), row.pop("rrd", None)
    row.pop("path", None)
    if rec_xy is not None and len(rec_xy):
        write_npy_atomic(folder.recoveries_file(row["seed"]), rec_xy)
    if rrd is not None:
        folder.ensure_runs_folder()
        write_bytes_atomic(folder.run_recording(row["seed"]), rrd)


def check_same_run(old: dict[str, Any], new: dict[str, Any], note: Callable[[str], None]) -> None:
    """Note it when a run made again for its recording does not end as it did (it always should).

    Parameters
    ----------
    old, new : dict
        The stored row of ``results.csv`` and the row of the run made again (same seed).
    note : callable
        Called with one line naming the seed and what differs (success, reason, steps,
        recoveries) when they differ; not called otherwise.
    """
    keys = ("success", "reason", "steps", "recoveries")
    if any(str(old[k]) != str(new[k]) for k in keys):
        note(
            f"seed {new['seed']}: run again for its recording, it ended otherwise "
            f"({', '.join(f'{k} {old[k]} -> {new[k]}' for k in keys)}); results.csv keeps the first"
        )


def write_study_recording(folder: StudyFolder, cfg: Any, done: dict[int, dict[str, Any]]) -> Path:
    """Write ``study.rrd`` from the study folder: the map, graph and route, and every finished run.

    Parameters
    ----------
    folder : StudyFolder
    cfg : StudyConfig
    done : dict
        Row by seed (the runs drawn, in seed order; those without a path file are left out).

    Returns
    -------
    pathlib.Path
        ``study.rrd``.
    """
    from .policy import plan
    from .recording import study_rrd_bytes
    from .scenarios import scenario_graph

    sc = cfg.scenario
    m, _, g = scenario_graph(sc)
    pol = plan(g, sc.start[:2], sc.goal, m)
    runs = []
    for s in sorted(done):
        r, f = done[s], folder.trajectory_file(s)
        if not f.exists():
            continue
        xy = np.load(f)
        ev = folder.recoveries_file(s)
        runs.append(
            {
                "seed": s,
                "reason": r["reason"],
                "sim_time_s": float(r["sim_time_s"]),
                "effort_N2s": float(r["effort_N2s"]),
                "t": path_times(len(xy), int(r["steps"]), sc.mpc.dt),
                "xy": xy,
                "recoveries": np.load(ev) if ev.exists() else np.zeros((0, 3)),
            }
        )
    k = np.cumsum([r["reason"] == "goal" for r in runs])
    wilson = np.array([wilson_interval(int(k[i]), i + 1) for i in range(len(runs))]).reshape(-1, 2)
    data = study_rrd_bytes(m, g, pol, runs, wilson, _study_text(cfg, runs), _study_id(cfg))
    return write_bytes_atomic(folder.recording, data)


def _study_id(cfg: Any) -> str:
    return f"{cfg.scenario.name}-{cfg.method}-study-{cfg.digest()}"


def _study_text(cfg: Any, runs: list[dict[str, Any]]) -> str:
    """The study's text panel: settings, success rate, failures with their recordings."""
    n = len(runs)
    k = sum(r["reason"] == "goal" for r in runs)
    lines = [
        f"# Monte Carlo study: {cfg.scenario.name} ({cfg.method})",
        "",
        f"* noise: SNR {cfg.snr}{' dB' if cfg.snr_db else ''}, seeds {cfg.seed_base}..; solver {cfg.scenario.mpc.solver}",
        f"* reached the goal: {rate_text(k, n) if n else 'no run finished'}",
    ]
    failed = [r for r in runs if r["reason"] != "goal"]
    if failed:
        lines += ["", "| seed | outcome | ended at [s] | recording |", "|---:|---|---:|---|"]
        lines += [
            f"| {r['seed']} | {r['reason']} | {r['sim_time_s']:.1f} | runs/{r['seed']}.rrd |" for r in failed[:200]
        ]
        if len(failed) > 200:
            lines.append(f"| … | {len(failed) - 200} more in results.csv | | |")
    return "\n".join(lines) + "\n"
