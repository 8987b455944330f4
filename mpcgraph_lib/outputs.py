"""Results of one closed-loop run: ``summary.json``, ``trajectory.csv``, graph, route and recording.

The top of the module chain: it reads :mod:`simulate` results and writes them through the
atomic writers of :mod:`files` (which the lower modules use directly).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .estimate import estimate_summary
from .files import prepare_out_dir as prepare_out_dir  # the folder write_run expects (notebooks 04, 06)
from .files import write_json_atomic, write_text_atomic
from .scenarios import footprint_summary
from .sea import sea_summary
from .simulate import Mission, Run, violations

__all__ = ["run_summary", "trajectory_csv", "write_run"]


def trajectory_csv(run: Run, thruster_names: list[str] | tuple[str, ...]) -> str:
    """The ``trajectory.csv`` text of a run.

    Columns ``t,x,y,psi,u,v,r,node,F1_cmd..Fm_cmd,F1_applied..Fm_applied,solve_ms``: row k is
    the state at ``t_k`` (s, m, m, rad, m/s, m/s, rad/s), the node active then, and the inputs
    (N) and solve time (ms) held over ``[t_k, t_k + dt)``, empty on the last row.

    Parameters
    ----------
    run : simulate.Run
    thruster_names : sequence of str
        Names of the thrusters (``F1`` ...).

    Returns
    -------
    str
    """
    head = ["t", "x", "y", "psi", "u", "v", "r", "node"]
    head += [f"{n}_cmd" for n in thruster_names] + [f"{n}_applied" for n in thruster_names] + ["solve_ms"]
    lines = [",".join(head)]
    m = len(thruster_names)
    for k in range(len(run.X)):
        row = [f"{run.t[k]:.4f}"] + [f"{v:.9g}" for v in run.X[k]] + [str(int(run.node[k]))]
        if k < run.steps:
            row += [f"{v:.9g}" for v in run.F_cmd[k]] + [f"{v:.9g}" for v in run.F_applied[k]]
            row += [f"{run.solve_ms[k]:.4f}"]
        else:
            row += [""] * (2 * m + 1)
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def write_run(run: Run, mission: Mission, out: str | Path, rrd: bool = True, controller: Any = None) -> dict[str, Any]:
    """Write ``summary.json``, ``trajectory.csv``, ``graph.json``, ``route.json`` and ``run.rrd``.

    Every file is written atomically; ``summary.json`` comes last, so its presence marks a
    complete result folder.

    Parameters
    ----------
    run : simulate.Run
    mission : simulate.Mission
    out : str or pathlib.Path
        Existing output folder (see :func:`prepare_out_dir`).
    rrd : bool, optional
        Also write the Rerun recording.
    controller : tracking.TrackingController, optional
        The trajectory baseline's controller of the run (its plans go into the recording and
        the summary); ``None`` for an MPC-Graph run.

    Returns
    -------
    dict
        The summary.
    """
    out = Path(out)
    write_text_atomic(out / "trajectory.csv", trajectory_csv(run, mission.vessel.thruster_names))
    write_json_atomic(out / "graph.json", mission.graph.to_dict())
    write_json_atomic(out / "route.json", mission.policy.to_dict())
    if rrd:
        from .recording import to_rrd

        to_rrd(run, mission, out / "run.rrd", plans=None if controller is None else controller.plans)
    summary = run_summary(run, mission, controller)
    write_json_atomic(out / "summary.json", summary)
    return summary


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("mpcgraph", "casadi", "numpy", "scipy", "shapely", "control", "rerun-sdk"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def run_summary(run: Run, mission: Mission, controller: Any = None) -> dict[str, Any]:
    """The ``summary.json`` document of a run (design's contract).

    Parameters
    ----------
    run : Run
    mission : Mission
    controller : tracking.TrackingController, optional
        The trajectory baseline's controller: ``method`` is then ``"trajectory"`` and a
        ``trajectory`` section is added (:func:`~mpcgraph_lib.tracking.baseline_summary`).

    Returns
    -------
    dict
    """
    sc = mission.scenario
    ms = run.solve_ms if run.steps else np.array([np.nan])
    doc = {
        "method": "mpc-graph" if controller is None else "trajectory",
        "success": bool(run.success),
        "reason": run.reason,
        "scenario": sc.name,
        "map": mission.map.name,
        "map_file": mission.map.source,
        "vessel": mission.vessel.name,
        "start": list(sc.start),
        "goal": list(sc.goal),
        "goal_tolerance_m": mission.goal_tolerance,
        "footprint": footprint_summary(sc, mission.vessel),
        "sea": sea_summary(sc.sea),
        "estimate": estimate_summary(sc.estimate, getattr(mission.mpc, "observer", None), run.current_estimate),
        "saturation_N": sc.saturation if run.snr is not None else None,
        "seed": run.seed,
        "snr": run.snr,
        "dt": sc.mpc.dt,
        "sim_time_s": run.sim_time,
        "steps": run.steps,
        "graph": {"nodes": mission.graph.n_nodes, "route_nodes": len(mission.policy.route), "seed": sc.graph_seed},
        "route": [int(i) for i in mission.policy.route],
        "recoveries": run.recoveries,
        "outside_steps": run.outside_steps,
        "mpc": {
            "solver": mission.mpc.solver_name,
            "horizon": sc.mpc.horizon,
            "solve_ms": {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "max": float(np.max(ms))},
            "failures": int(np.sum(~run.mpc_ok)),
            "slack_active_steps": int(np.sum(run.slack > 1e-6)),
            "terminal": "chen-allgower" if mission.terminal is not None else "scaled-q",
            "terminal_note": mission.terminal_reason,
        },
        "violations": violations(run, mission),
        "versions": _versions(),
    }
    if controller is not None:
        from .tracking import baseline_summary

        doc["trajectory"] = baseline_summary(controller)
    return doc
