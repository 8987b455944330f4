"""The QP of one RTI step by other QP solvers (DAQP, PIQP, qpOASES), beside CasADi's HPIPM.

At the states of a noisy run (SNR 1, seed 0) the default path's closed loop is replayed; at every
step the QP of the first SQP iteration (at the shifted warm start) is taken as it is and solved

- by CasADi's HPIPM plugin (the ``rti`` path's QP solver, called from Python),
- by qpOASES (in the pinned CasADi wheel, ``conic('qpoases')``) on the condensed QP (states
  eliminated through the dynamics, in numpy and not timed), once hot-started from the previous
  sample's QP over the whole run (one solver, called in sequence: its online active-set
  strategy) and once cold,
- by PIQP's sparse interface (the QP as it is, equality rows separate; its general sparse LDL'
  and its multistage KKT solver; tolerances 1e-6 as HPIPM's; PIQP's own run time),
- by DAQP on the condensed QP (DAQP's own solve time), a lower bound on a DAQP path,

and the whole step by ``rti`` (the fused CasADi call, linearisation included).  Each time is the
best of three calls (qpOASES: one call per QP): the CPU time of the
calling thread, or the solver's own solve time for PIQP and DAQP (setup left out).  DAQP and PIQP
are not dependencies of mpcgraph: their rows appear when they are installed (``uv pip install
daqp piqp``).  Run with ``python -m benchmarks.qp_candidates``; it prints a table and writes
``benchmarks/qp_candidates.json``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.files import write_json_atomic
from mpcgraph_lib.mpc import NodeMPC

BIG = 1e30  # DAQP's "no bound"
REPEATS = 3  # each time is the best of this many calls


def captured_qps(name: str, seed: int = 0, snr: float = 1.0) -> tuple[NodeMPC, list[dict]]:
    """The QPs of a replayed noisy run: ``H, g, A, lbx, ubx, lba, uba`` (dense) and the RTI's iterate."""
    sc = scenarios.get_scenario(name)
    mission = simulate.prepare(sc)
    run = simulate.run_mission(
        mission, seed=seed, noise=simulate.ActuatorNoise.for_scenario(sc, snr), record_predictions=False
    )
    mpc = NodeMPC(mission.vessel, dataclasses.replace(sc.mpc, solver="rti"), mission.terminal)
    ocp, pol, warm, out = mpc.ocp, mission.policy, None, []
    for x, node in zip(run.X[:-1], run.node):
        p = mpc.parameters(x, pol.rects[node], pol.ref[node], float(pol.heading[node]), int(node) == pol.goal_id)
        w0 = mpc._guess(x, warm)[0]
        lin = mpc._lin(w0, p, np.zeros(ocp.n_g))
        H, grad, g0, A = (np.array(v.full()) for v in lin)
        g0 = g0.ravel()
        out.append(
            dict(
                H=H, g=grad.ravel(), A=A, lbx=ocp.lbw - w0, ubx=ocp.ubw - w0, lba=ocp.lbg - g0, uba=ocp.ubg - g0,
                w0=w0, p=p, lam=np.zeros(ocp.n_g), casadi=lin,
            )
        )  # fmt: skip
        res = mpc.solve(x, pol.rects[node], pol.ref[node], float(pol.heading[node]), int(node) == pol.goal_id, warm)
        warm = res.warm
    return mpc, out


def condense(qp: dict) -> dict:
    """Eliminate the states through the equality rows (dynamics and the initial-state pin)."""
    eq = qp["lba"] == qp["uba"]
    A, H = qp["A"], qp["H"]
    free = np.isfinite(qp["lbx"]) | np.isfinite(qp["ubx"])  # the inputs (thrusts, slacks) are bounded
    Ex, Eu = A[eq][:, ~free], A[eq][:, free]
    T = np.zeros((A.shape[1], free.sum()))
    t = np.zeros(A.shape[1])
    T[free] = np.eye(free.sum())
    T[~free] = -np.linalg.solve(Ex, Eu)
    t[~free] = np.linalg.solve(Ex, qp["lba"][eq])
    Ai = A[~eq] @ T
    return dict(
        H=T.T @ H @ T,
        f=T.T @ (H @ t + qp["g"]),
        A=Ai,
        lo=np.concatenate([qp["lbx"][free], qp["lba"][~eq] - A[~eq] @ t]),
        hi=np.concatenate([qp["ubx"][free], qp["uba"][~eq] - A[~eq] @ t]),
        T=T,
        t=t,
    )


def daqp_times(qps: list[dict]) -> list[float]:
    import ctypes

    import daqp

    out = []
    for qp in qps:
        c = condense(qp)
        lo, hi = np.clip(c["lo"], -BIG, BIG), np.clip(c["hi"], -BIG, BIG)
        sense = np.zeros(len(lo), dtype=ctypes.c_int)
        best = np.inf
        for _ in range(REPEATS):
            _, _, flag, info = daqp.solve(c["H"], c["f"], c["A"], hi, lo, sense)
            best = min(best, info["solve_time"] * 1e3 if flag > 0 else np.nan)
        out.append(best)
    return out


def piqp_times(qps: list[dict], kkt: str) -> list[float]:
    import piqp
    import scipy.sparse as sp

    out = []
    for qp in qps:
        eq = qp["lba"] == qp["uba"]
        solver = piqp.SparseSolver()
        solver.settings.verbose = False
        solver.settings.kkt_solver = getattr(piqp.KKTSolver, kkt)
        solver.settings.eps_abs = solver.settings.eps_rel = 1e-6  # HPIPM's tolerances on the rti path
        solver.settings.compute_timings = True
        solver.setup(
            sp.csc_matrix(np.triu(qp["H"])),
            qp["g"],
            sp.csc_matrix(qp["A"][eq]),
            qp["lba"][eq],
            sp.csc_matrix(qp["A"][~eq]),
            qp["lba"][~eq],
            qp["uba"][~eq],
            qp["lbx"],
            qp["ubx"],
        )
        best = np.inf
        for _ in range(REPEATS):
            ok = solver.solve() == piqp.PIQP_SOLVED
            best = min(best, solver.result.info.solve_time * 1e3 if ok else np.nan)
        out.append(best)
    return out


def cpu_ms(call) -> float:
    """The smallest CPU time of this thread over a few calls, in ms."""
    best = np.inf
    for _ in range(REPEATS):
        c0 = time.thread_time()
        call()
        best = min(best, (time.thread_time() - c0) * 1e3)
    return best


def hpipm_times(mpc: NodeMPC, qps: list[dict]) -> list[float]:
    def call(qp: dict) -> None:
        H, grad, _, A = qp["casadi"]
        mpc._qp(h=H, g=grad, a=A, **{k: qp[k] for k in ("lbx", "ubx", "lba", "uba")})

    return [cpu_ms(lambda qp=qp: call(qp)) for qp in qps]


def fused_times(mpc: NodeMPC, qps: list[dict]) -> list[float]:
    return [cpu_ms(lambda qp=qp: mpc._rti(qp["w0"], qp["p"], qp["lam"])) for qp in qps]


def qpoases_times(qps: list[dict], hot: bool) -> list[float]:
    """qpOASES on the condensed QPs, one call each: one solver called on the QPs in order
    (hot-started from the previous one's active set), or a new solver for each (cold)."""
    import casadi as ca

    cs = [condense(qp) for qp in qps]
    n, m = cs[0]["H"].shape[0], cs[0]["A"].shape[0]
    nb = len(cs[0]["lo"]) - m

    def make() -> Any:
        sp = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        opts = {"printLevel": "none", "error_on_fail": False, "hessian_type": "posdef"}
        return ca.conic("condensed_qp", "qpoases", sp, opts)

    solver, out = make(), []
    for c in cs:
        lo, hi = np.clip(c["lo"], -BIG, BIG), np.clip(c["hi"], -BIG, BIG)
        if not hot:
            solver = make()
        c0 = time.thread_time()
        solver(h=c["H"], g=c["f"], a=c["A"], lbx=lo[:nb], ubx=hi[:nb], lba=lo[nb:], uba=hi[nb:])
        t = (time.thread_time() - c0) * 1e3
        out.append(t if solver.stats()["success"] else np.nan)
    return out


def main() -> None:
    results = {"load_before": list(os.getloadavg()), "rows": []}
    for name in ("fully-actuated", "differential"):
        mpc, qps = captured_qps(name)
        hot = qpoases_times(qps, hot=True)  # every QP of the run, in order
        qps = qps[:: max(1, len(qps) // 100)]  # about 100 QPs per vessel for the others
        rows = {
            "rti fused step (CasADi: linearisation + HPIPM; CPU)": fused_times(mpc, qps),
            "HPIPM via CasADi (QP only; CPU)": hpipm_times(mpc, qps),
            "qpOASES condensed, hot-started in sequence (QP only; CPU)": hot,
            "qpOASES condensed, cold (QP only; CPU)": qpoases_times(qps, hot=False),
        }
        if importlib.util.find_spec("piqp"):
            rows["PIQP sparse_ldlt (QP only; its solve time)"] = piqp_times(qps, "sparse_ldlt")
            rows["PIQP sparse_multistage (QP only; its solve time)"] = piqp_times(qps, "sparse_multistage")
        if importlib.util.find_spec("daqp"):
            rows["DAQP condensed (QP only; its solve time)"] = daqp_times(qps)
        for label, t in rows.items():
            t = np.array(t)
            ok = np.isfinite(t)
            results["rows"].append(
                {
                    "scenario": name,
                    "solver": label,
                    "qps": len(t),
                    "solved": int(ok.sum()),
                    "median_ms": float(np.median(t[ok])),
                    "p90_ms": float(np.percentile(t[ok], 90)),
                }
            )
    results["load_after"] = list(os.getloadavg())
    print(f"{'scenario':16s} {'solver':58s} {'QPs':>4s} {'solved':>6s} {'median ms':>9s} {'p90 ms':>8s}")
    for r in results["rows"]:
        print(
            f"{r['scenario']:16s} {r['solver']:58s} {r['qps']:4d} {r['solved']:6d} {r['median_ms']:9.3f} {r['p90_ms']:8.3f}"
        )
    print(f"load average (1 min) before {results['load_before'][0]:.2f}, after {results['load_after'][0]:.2f}")
    write_json_atomic(Path(__file__).parent / "qp_candidates.json", results)


if __name__ == "__main__":
    main()
