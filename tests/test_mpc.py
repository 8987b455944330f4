"""The NMPC's real-time iteration against the full NLP solved to convergence by IPOPT."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.cli import main
from mpcgraph_lib.mpc import NodeMPC


@pytest.mark.parametrize("solver", ["rti", "rti-riccati"])
@pytest.mark.parametrize("name", ["fully-actuated", "differential"])
def test_iterated_rti_reaches_the_ipopt_optimum(name, solver):
    """Iterated to convergence, the fused RTI step of every RTI path (``rti``: linearisation and
    HPIPM in one CasADi call, accepted on the QP's own residuals; ``rti-riccati``: the whole step
    in C with the Riccati interior-point solver, accepted on its status) reaches the optimal cost IPOPT finds, and the same plan.  Both solvers
    replay the states of the first seconds of the nominal mission, each warm-started from its own
    previous plan, so that they follow the same local optimum of this non-convex problem.  From the
    cold start of the first step the optimum is flat: the costs agree, the plans need not."""
    mission = simulate.prepare(scenarios.get_scenario(name))
    pol = mission.policy
    run = simulate.run_mission(mission, t_max=3.0, record_predictions=False)
    cfg = mission.scenario.mpc
    rti = NodeMPC(
        mission.vessel,
        dataclasses.replace(cfg, solver=solver, rti_iterations=30, rti_switch_iterations=30),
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
        assert a.robust_qp_calls == 0 and not a.rescued  # every fused step passed its own check
        J_rti, J_ipopt = rti.objective(a.warm), ipopt.objective(b.warm)
        # HPIPM stops at residuals of 1e-6; with the 1e3 L1 slack weight that is ~1e-3 in cost.
        # The cold-started first step may end at a neighbouring point of its flat optimum
        # (Gauss-Newton against IPOPT's exact Hessian): there the costs agree to 1e-4.
        rel = 1e-4 if k == 0 else 1e-5
        assert abs(J_rti - J_ipopt) <= 1e-3 + rel * abs(J_ipopt), (k, J_rti, J_ipopt)
        if k > 0:
            assert np.max(np.abs(a.U - b.U)) <= 1e-3 * span, (k, np.max(np.abs(a.U - b.U)))
            # states in m, rad, m/s, rad/s: HPIPM's 1e-6 residuals leave the plans about 1e-4
            # apart where soft constraints are active (arena seed 11: 1.1e-4 at k = 1 and 3)
            assert np.max(np.abs(a.X - b.X)) <= 2e-4, (k, np.max(np.abs(a.X - b.X)))


def test_rti_riccati_without_a_c_compiler_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    """``rti-riccati`` has no uncompiled fallback: without a cached library and without a C
    compiler the run stops with one line naming the solver and the compilers looked for (exit
    code 2) before anything is written."""
    monkeypatch.setenv("MPCGRAPH_CACHE", str(tmp_path / "cache"))  # nothing compiled yet
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("PATH", str(tmp_path))  # neither gcc nor cc
    out = tmp_path / "run"
    for solver in (["--solver", "rti-riccati"], []):  # named, and the default
        argv = ["run", "--scenario", "fully-actuated", *solver, "--no-rrd", "--out", str(out)]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--solver 'rti-riccati' needs a C compiler" in err[0], err
        assert "gcc" in err[0] and "use --solver rti" in err[0], err
        assert not out.exists()
