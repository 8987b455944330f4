"""Why the differential QPs take many interior-point iterations: HPIPM settings compared (issue 21).

At the states of a noisy run (SNR 1, seed 0, the default path's closed loop) every candidate
``HpipmSettings`` replays the closed loop carrying its own warm start (as ``benchmarks.replay``
does), all candidates interleaved in one process, ``--repeats`` times.  Per candidate: mean
interior-point iterations per QP, CPU time per QP and per sample (median over samples of the
per-sample minimum over the repeats), ROBUST retries, and the plan's suboptimality against IPOPT
converged from the same guess (every ``--stride``-th state, first repeat); with ``--nominal`` the
nominal mission run with the candidate (goal, time, violated steps).  Run with
``python -m benchmarks.hpipm_iterations [--states 400] [--only differential]``; it prints a table
and writes ``benchmarks/hpipm_iterations.json`` (``--out``: another file).  Candidates with a
``cond_horizon`` run only on the vessels whose horizon they divide into blocks of 2 stages or more.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.files import write_json_atomic
from mpcgraph_lib.hpipm import HpipmSettings
from mpcgraph_lib.mpc import NodeMPC

#: the candidates: name -> changes to the default HpipmSettings
_SW = {"shift_duals": True, "warm_slacks": True}
CANDIDATES: dict[str, dict] = {
    "default (unshifted duals)": {},
    "shifted duals": {"shift_duals": True},
    "warm_slacks": {"warm_slacks": True},
    "shifted + warm_slacks": _SW,
    "shifted + warm_slacks + costates": {**_SW, "warm_costates": True},
    "warm_cap 1 (start mu ~0.6)": {"warm_cap": 1.0},
    "cold start": {"warm_start": False},
    "cold, mu0 1e3": {"warm_start": False, "mu0": 1e3},
    "speed_abs": {"mode": "speed_abs"},
    "shifted + warm_slacks, speed_abs": {**_SW, "mode": "speed_abs"},
    "tol_comp 1e-6": {"tol_comp": 1e-6},
    "soft_l1 1e2 (another problem)": {"mpc": {"soft_l1": 100.0}},
}
for _n2 in (20, 10, 8, 5):  # HPIPM's partial condensing to _n2 stages, SPEED, SPEED_ABS, SPEED + abs_form
    CANDIDATES[f"cond {_n2}"] = {"cond_horizon": _n2}
    CANDIDATES[f"cond {_n2} speed_abs"] = {"cond_horizon": _n2, "mode": "speed_abs"}
    CANDIDATES[f"cond {_n2} abs_form"] = {"cond_horizon": _n2, "abs_form": 1}  # SPEED, absolute formulation
CANDIDATES["abs_form"] = {"abs_form": 1}
# SPEED with condensing loses stationarity accuracy near mu 1e-13 (docs/performance.md): a floor on
# the barrier parameter, or the classical Riccati recursion in the IPM
CANDIDATES["tau_min 1e-10"] = {"tau_min": 1e-10}
for _n2 in (20, 10, 5):
    CANDIDATES[f"cond {_n2} tau_min 1e-10"] = {"cond_horizon": _n2, "tau_min": 1e-10}
CANDIDATES["cond 10 ric_alg 0"] = {"cond_horizon": 10, "ric_alg": 0}


def fits(changes: dict, horizon: int) -> bool:
    """Whether a candidate applies to a horizon of ``horizon`` stages: a condensing horizon must
    divide it into equal blocks of at least 2 stages (the others are skipped on that vessel).

    Parameters
    ----------
    changes : dict
        The candidate's changes to the default ``HpipmSettings``.
    horizon : int
        The vessel's NMPC horizon N (stages).

    Returns
    -------
    bool
    """
    n2 = changes.get("cond_horizon", 0)
    return n2 == 0 or (n2 < horizon and horizon % n2 == 0)


def states_of(name: str, seed: int = 0, snr: float = 1.0) -> tuple[simulate.Mission, simulate.Run]:
    sc = scenarios.get_scenario(name)
    mission = simulate.prepare(sc)
    run = simulate.run_mission(
        mission, seed=seed, noise=simulate.ActuatorNoise.for_scenario(sc, snr), record_predictions=False
    )
    return mission, run


class Candidate:
    """One settings candidate on one mission: its NMPC and what its replays measured."""

    def __init__(self, mission: simulate.Mission, label: str, changes: dict) -> None:
        self.label, self.changes = label, changes
        qp = {k: v for k, v in changes.items() if k != "mpc"}  # "mpc": changes to the MPCConfig
        self.settings = dataclasses.replace(HpipmSettings(), **qp)
        cfg = dataclasses.replace(mission.scenario.mpc, **changes.get("mpc", {}))
        self.mpc = NodeMPC(mission.vessel, cfg, mission.terminal, qp_settings=self.settings)
        self.mission = dataclasses.replace(mission, mpc=self.mpc)
        self.cpu: list[np.ndarray] = []  # per repeat: CPU ms per sample
        self.ipm: np.ndarray | None = None
        self.qps: np.ndarray | None = None
        self.robust = 0
        self.rescued = 0
        self.subopt: list[float] = []


def replay(c: Candidate, run: simulate.Run, states: int, ipopt: NodeMPC | None, stride: int) -> None:
    ctrl = simulate.NodeMPCController(c.mission)
    pol = c.mission.policy
    cpu, ipm, qps, robust, rescued = [], [], [], 0, 0
    for k, (x, node) in enumerate(zip(run.X[:states], run.node[:states])):
        before = ctrl.warm
        a = ctrl.control(x, int(node))
        cpu.append(a.solve_cpu_s * 1e3)
        ipm.append(a.qp_iterations)
        qps.append(a.iterations + a.robust_qp_calls)
        robust += a.robust_qp_calls
        rescued += int(a.rescued)
        if ipopt is None or k % stride:
            continue
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        b = ipopt.solve(*args, goal_node=int(node) == pol.goal_id, warm=before)
        if a.success and b.success:
            J_a, J_b = c.mpc.objective(a.warm), ipopt.objective(b.warm)
            c.subopt.append((J_a - J_b) / max(abs(J_b), 1e-9))
    c.cpu.append(np.array(cpu))
    c.ipm, c.qps, c.robust, c.rescued = np.array(ipm), np.array(qps), robust, rescued


def nominal(c: Candidate) -> dict:
    run = simulate.run_mission(c.mission, record_predictions=False)
    return {
        "success": bool(run.success),
        "reason": run.reason,
        "sim_time_s": float(run.sim_time),
        "violated_steps": int(sum(simulate.violations(run, c.mission).values())),
        "median_ms": float(np.median(run.solve_ms)),
    }


def measure(name: str, candidates: dict[str, dict], states: int, repeats: int, stride: int, nom: bool) -> list[dict]:
    mission, run = states_of(name)
    states = min(states, len(run.node))
    horizon = mission.scenario.mpc.horizon
    cands = [Candidate(mission, label, ch) for label, ch in candidates.items() if fits(ch, horizon)]
    ipopt = NodeMPC(mission.vessel, dataclasses.replace(mission.scenario.mpc, solver="ipopt"), mission.terminal)
    for rep in range(repeats):
        for c in cands:  # interleaved: every candidate once per round
            replay(c, run, states, ipopt if rep == 0 else None, stride)
    rows = []
    for c in cands:
        cpu = np.min(np.stack(c.cpu), axis=0)  # per sample, the least over the repeats
        n_qp = np.maximum(c.qps, 1)
        row = {
            "scenario": name,
            "candidate": c.label,
            "changes": c.changes,
            "states": states,
            "ipm_per_qp_mean": float(np.sum(c.ipm) / np.sum(n_qp)),
            "qps_per_sample_mean": float(np.mean(c.qps)),
            "us_per_qp_median": float(np.median(cpu / n_qp) * 1e3),
            "us_per_ipm_iteration_median": float(np.median(cpu / np.maximum(c.ipm, 1)) * 1e3),
            "ms_per_sample_median": float(np.median(cpu)),
            "ms_per_sample_p90": float(np.percentile(cpu, 90)),
            "robust_retries": c.robust,
            "rescued": c.rescued,
            "subopt_median": float(np.median(c.subopt)) if c.subopt else None,
            "subopt_p95": float(np.percentile(c.subopt, 95)) if c.subopt else None,
            "subopt_states": len(c.subopt),
        }
        if nom:
            row["nominal"] = nominal(c)
        rows.append(row)
    return rows


def print_rows(rows: list[dict]) -> None:
    print(
        f"{'scenario':15s} {'candidate':28s} {'IPM/QP':>7s} {'QP/smp':>6s} {'us/QP':>7s} {'us/it':>6s} "
        f"{'ms/smp':>7s} {'p90':>6s} {'rob':>4s} {'resc':>4s} {'subopt med':>10s} {'p95':>7s}  nominal"
    )
    for r in rows:
        nom = r.get("nominal")
        ns = (
            f"{'goal' if nom['success'] else nom['reason']} {nom['sim_time_s']:.2f} s, {nom['violated_steps']} viol"
            if nom
            else ""
        )
        so = (
            f"{100 * r['subopt_median']:9.3f}% {100 * r['subopt_p95']:6.2f}%"
            if r["subopt_median"] is not None
            else f"{'-':>10s} {'-':>7s}"
        )
        print(
            f"{r['scenario']:15s} {r['candidate']:28s} {r['ipm_per_qp_mean']:7.2f} {r['qps_per_sample_mean']:6.2f} "
            f"{r['us_per_qp_median']:7.0f} {r['us_per_ipm_iteration_median']:6.1f} {r['ms_per_sample_median']:7.3f} "
            f"{r['ms_per_sample_p90']:6.2f} {r['robust_retries']:4d} {r['rescued']:4d} {so}  {ns}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.hpipm_iterations")
    ap.add_argument("--states", type=int, default=400, help="states of the noisy run replayed (default 400)")
    ap.add_argument("--repeats", type=int, default=3, help="replays per candidate, interleaved (default 3)")
    ap.add_argument("--stride", type=int, default=4, help="IPOPT at every stride-th state (default 4)")
    ap.add_argument("--only", default=None, help="one vessel: fully-actuated or differential")
    ap.add_argument("--candidates", default=None, help="comma-separated candidate labels (default all)")
    ap.add_argument("--nominal", action="store_true", help="also run the nominal mission with each candidate")
    ap.add_argument("--out", default=None, help="JSON file written (default benchmarks/hpipm_iterations.json)")
    args = ap.parse_args()
    cands = CANDIDATES
    if args.candidates:
        cands = {k: CANDIDATES[k] for k in args.candidates.split(",")}
    results = {"load_before": list(os.getloadavg()), "rows": []}
    t0 = time.perf_counter()
    for name in [args.only] if args.only else ["fully-actuated", "differential"]:
        results["rows"] += measure(name, cands, args.states, args.repeats, args.stride, args.nominal)
    results["load_after"] = list(os.getloadavg())
    print_rows(results["rows"])
    print(
        f"load average (1 min) before {results['load_before'][0]:.2f}, after {results['load_after'][0]:.2f}; "
        f"{time.perf_counter() - t0:.0f} s"
    )
    write_json_atomic(Path(args.out) if args.out else Path(__file__).parent / "hpipm_iterations.json", results)


if __name__ == "__main__":
    main()
