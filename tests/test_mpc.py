"""The NMPC's real-time iteration against the full NLP solved to convergence by IPOPT."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.mpc import NodeMPC


@pytest.mark.parametrize("name", ["fully-actuated", "differential"])
def test_iterated_rti_reaches_the_ipopt_optimum(name):
    """Iterated to convergence, the fused RTI step (linearisation and HPIPM in one call, accepted on
    the QP's own residuals) reaches the optimal cost IPOPT finds, and the same plan.  Both solvers
    replay the states of the first seconds of the nominal mission, each warm-started from its own
    previous plan, so that they follow the same local optimum of this non-convex problem.  From the
    cold start of the first step the optimum is flat: the costs agree, the plans need not."""
    mission = simulate.prepare(scenarios.get_scenario(name))
    pol = mission.policy
    run = simulate.run_mission(mission, t_max=3.0, record_predictions=False)
    cfg = mission.scenario.mpc
    rti = NodeMPC(
        mission.vessel,
        dataclasses.replace(cfg, solver="rti", rti_iterations=30, rti_switch_iterations=30),
        mission.terminal,
    )
    ipopt = NodeMPC(mission.vessel, dataclasses.replace(cfg, solver="ipopt"), mission.terminal)
    span = mission.vessel.bounds.F_max - mission.vessel.bounds.F_min
    warm_rti = warm_ipopt = None  # each solver carries its own warm start along the replay
    for k, (x, node) in enumerate(zip(run.X[:-1], run.node)):
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        a, b = rti.solve(*args, warm=warm_rti), ipopt.solve(*args, warm=warm_ipopt)
        warm_rti, warm_ipopt = a.warm, b.warm
        assert a.success and b.success, (a.status, b.status)
        assert a.robust_qp_calls == 0 and not a.rescued  # every fused step passed its residual check
        J_rti, J_ipopt = rti.objective(a.warm), ipopt.objective(b.warm)
        # HPIPM stops at residuals of 1e-6; with the 1e3 L1 slack weight that is ~1e-3 in cost.
        # The cold-started first step may end at a neighbouring point of its flat optimum
        # (Gauss-Newton against IPOPT's exact Hessian): there the costs agree to 1e-4.
        rel = 1e-4 if k == 0 else 1e-5
        assert abs(J_rti - J_ipopt) <= 1e-3 + rel * abs(J_ipopt), (k, J_rti, J_ipopt)
        if k > 0:
            assert np.max(np.abs(a.U - b.U)) <= 1e-3 * span, (k, np.max(np.abs(a.U - b.U)))
            assert np.max(np.abs(a.X - b.X)) <= 1e-4, (k, np.max(np.abs(a.X - b.X)))
