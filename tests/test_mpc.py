"""The NMPC's real-time iteration against the full NLP solved to convergence by IPOPT."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.cli import main
from mpcgraph_lib.mpc import NodeMPC


def _cost(mpc: NodeMPC, warm) -> float:
    """The NLP objective at a plan with its slacks projected onto their bounds (``s >= 0``):
    IPOPT ends with slacks of about -8e-9, which the 1e3 L1 weight turns into -6e-4 of cost over
    a horizon's 80 slacks; projected, both solvers' plans are scored as plans of the same problem."""
    w = warm.w.copy()
    w[mpc.ocp.s_idx] = np.maximum(w[mpc.ocp.s_idx], 0.0)
    return mpc.objective(dataclasses.replace(warm, w=w))


def _converging(cfg, solver):
    return dataclasses.replace(cfg, solver=solver, rti_iterations=40, rti_switch_iterations=40, sqp_tol=1e-9)


@pytest.mark.parametrize("solver", ["sqp-hpipm", "rti"])
@pytest.mark.parametrize("name", ["fully-actuated"])
def test_iterated_sqp_reaches_the_ipopt_optimum(name, solver):
    """Iterated to convergence, every SQP path (``sqp-hpipm``: the iterations in C with HPIPM
    called directly; ``rti``: linearisation and CasADi's HPIPM plugin in one call) reaches the
    optimal cost IPOPT finds, to 1e-6 relative, and the same plan.  Both solvers replay the states
    of the first seconds of the nominal mission, each warm-started from its own previous plan, so
    that they follow the same local optimum of this non-convex problem.  (The differential
    vessel's Gauss–Newton SQP converges only linearly, and at some states not at all: see
    docs/performance.md; it is not claimed here.)"""
    mission = simulate.prepare(scenarios.get_scenario(name))
    pol = mission.policy
    run = simulate.run_mission(mission, t_max=2.0, record_predictions=False)
    cfg = mission.scenario.mpc
    sqp = NodeMPC(mission.vessel, _converging(cfg, solver), mission.terminal)
    ipopt = NodeMPC(mission.vessel, dataclasses.replace(cfg, solver="ipopt"), mission.terminal)
    span = mission.vessel.bounds.F_max - mission.vessel.bounds.F_min
    warm_sqp = warm_ipopt = None  # each solver carries its own warm start along the replay
    for k, (x, node) in enumerate(zip(run.X[:-1], run.node)):
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        a, b = sqp.solve(*args, warm=warm_sqp), ipopt.solve(*args, warm=warm_ipopt)
        warm_sqp, warm_ipopt = a.warm, b.warm
        assert a.success and b.success, (a.status, b.status)
        assert not a.rescued  # every QP solved by HPIPM (a robust retry is part of the path)
        J_sqp, J_ipopt = _cost(sqp, a.warm), _cost(ipopt, b.warm)
        assert abs(J_sqp - J_ipopt) <= 1e-6 * abs(J_ipopt), (k, J_sqp, J_ipopt)
        if k > 0:  # the cold first step's optimum is flat: there the costs agree, the plans need not
            # IPOPT ends an interior point 1e-4 N inside saturated thrust bounds, where the flat
            # optimum moves the other thrusts by up to 1e-2 N
            assert np.max(np.abs(a.U - b.U)) <= 1e-3 * span, (k, np.max(np.abs(a.U - b.U)))
            assert np.max(np.abs(a.X - b.X)) <= 2e-4, (k, np.max(np.abs(a.X - b.X)))


def _pushed_out(mission, node: int) -> tuple[np.ndarray, tuple]:
    """A state 1 cm inside the east side of a node's tightened rectangle, sailing east at 0.4 m/s:
    its next positions must leave it, so the plan's slacks are active."""
    rect = mission.policy.rects[node]
    margin = mission.scenario.mpc.margin[0]
    x = np.array([rect[2] - margin - 0.01, 0.5 * (rect[1] + rect[3]), 0.0, 0.4, 0.0, 0.0])
    pol = mission.policy
    return x, (pol.rects[node], pol.ref[node], float(pol.heading[node]))


@pytest.mark.parametrize("name", ["fully-actuated"])
def test_sqp_hpipm_reaches_the_ipopt_optimum_with_active_soft_constraints(name):
    """From a state that must leave its tightened rectangle, HPIPM's own slacks carry the violation: the converged SQP plan has the cost and the
    plan of IPOPT's, slacks included (one NLP slack per bound pair is HPIPM's pair of slacks)."""
    mission = simulate.prepare(scenarios.get_scenario(name))
    cfg = mission.scenario.mpc
    sqp = NodeMPC(mission.vessel, _converging(cfg, "sqp-hpipm"), mission.terminal)
    ipopt = NodeMPC(mission.vessel, dataclasses.replace(cfg, solver="ipopt"), mission.terminal)
    node = mission.policy.route[0]
    x, (rect, ref, heading) = _pushed_out(mission, node)
    a = b = None
    for _ in range(3):  # a few samples from the same state: each solver warm-starts on its own plan
        a = sqp.solve(x, rect, ref, heading, warm=a.warm if a else None)
        b = ipopt.solve(x, rect, ref, heading, warm=b.warm if b else None)
    assert a.success and b.success and not a.rescued, (a.status, b.status)
    assert a.slack_max > 1e-3, a.slack_max  # the soft constraints are active
    J_sqp, J_ipopt = _cost(sqp, a.warm), _cost(ipopt, b.warm)
    assert abs(J_sqp - J_ipopt) <= 1e-6 * abs(J_ipopt), (J_sqp, J_ipopt)
    s_a, s_b = a.warm.w[sqp.ocp.s_idx], np.maximum(b.warm.w[ipopt.ocp.s_idx], 0.0)
    assert np.max(np.abs(s_a - s_b)) <= 1e-5, np.max(np.abs(s_a - s_b))


def test_a_qp_hpipm_does_not_solve_is_retried_robustly_then_rescued():
    """HPIPM's status is read and acted on: a QP the configured mode leaves at its iteration limit
    (forced here with one interior-point iteration) is solved again in HPIPM's ROBUST mode, giving
    the same plan; when the robust mode fails too (forced likewise) the sample is solved by IPOPT
    (``rescued``), and its plan is IPOPT's."""
    from mpcgraph_lib.hpipm import HpipmSettings

    mission = simulate.prepare(scenarios.get_scenario("fully-actuated"))
    cfg, v, term = mission.scenario.mpc, mission.vessel, mission.terminal
    node = mission.policy.route[0]
    x = np.array([*mission.scenario.start, 0.0, 0.0, 0.0])
    pol = mission.policy
    args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
    normal = NodeMPC(v, cfg, term).solve(*args)
    retried = NodeMPC(v, cfg, term, qp_settings=HpipmSettings(iter_max=1)).solve(*args)
    assert normal.success and normal.robust_qp_calls == 0 and not normal.rescued
    assert retried.success and retried.robust_qp_calls >= 1 and not retried.rescued
    assert np.max(np.abs(retried.U - normal.U)) <= 1e-3
    rescued = NodeMPC(v, cfg, term, qp_settings=HpipmSettings(iter_max=1, robust_iter_max=1)).solve(*args)
    ipopt = NodeMPC(v, dataclasses.replace(cfg, solver="ipopt"), term).solve(*args)
    assert rescued.rescued and rescued.success and rescued.status.startswith("ipopt"), rescued.status
    assert np.allclose(rescued.U, ipopt.U)


def test_a_nan_state_is_a_failed_solve_not_a_crash():
    """A non-finite measured state makes HPIPM report a NaN solution: the solve fails (the closed
    loop then applies its fallback) instead of returning a plan."""
    mission = simulate.prepare(scenarios.get_scenario("fully-actuated"))
    pol, node = mission.policy, mission.policy.route[0]
    x = np.array([np.nan, 3.0, 0.0, 0.0, 0.0, 0.0])
    res = mission.mpc.solve(x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
    assert not res.success


def test_sqp_hpipm_without_a_c_compiler_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    """``sqp-hpipm`` has no uncompiled fallback: without a cached library and without a C
    compiler the run stops with one line naming the solver and the compilers looked for (exit
    code 2) before anything is written."""
    monkeypatch.setenv("MPCGRAPH_CACHE", str(tmp_path / "cache"))  # nothing compiled yet
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("PATH", str(tmp_path))  # neither gcc nor cc
    out = tmp_path / "run"
    for solver in (["--solver", "sqp-hpipm"], []):  # named, and the default
        argv = ["run", "--scenario", "fully-actuated", *solver, "--no-rrd", "--out", str(out)]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--solver 'sqp-hpipm' needs a C compiler" in err[0], err
        assert "gcc" in err[0] and "use --solver rti" in err[0], err
        assert not out.exists()


@pytest.mark.parametrize("name", ["fully-actuated", "differential"])
def test_a_solve_depends_on_its_arguments_not_on_earlier_solves(name):
    """One NodeMPC serves every run of a study, so nothing may carry over between its calls but
    the caller's WarmStart (HPIPM's dual warm start included): the same state and warm start
    give the same plan, bit for bit, whatever was solved in between."""
    mission = simulate.prepare(scenarios.get_scenario(name))
    mpc, pol = mission.mpc, mission.policy
    node = pol.route[0]
    args = (pol.rects[node], pol.ref[node], float(pol.heading[node]))
    x = np.array([*mission.scenario.start, 0.0, 0.0, 0.0])
    first = mpc.solve(x, *args)
    x1 = mpc.predict(x, first.F)
    second = mpc.solve(x1, *args, warm=first.warm)
    assert second.warm.qp is not None  # the warm start carries the QP's state
    for dx in (0.3, -0.2):  # other solves, cold and warm, in between
        other = mpc.solve(x + dx, *args)
        mpc.solve(mpc.predict(x + dx, other.F), *args, warm=other.warm)
    again = mpc.solve(x1, *args, warm=first.warm)
    assert np.array_equal(again.U, second.U) and np.array_equal(again.X, second.X)
    assert np.array_equal(mpc.solve(x, *args).U, first.U)


@pytest.mark.parametrize("name", ["fully-actuated", "differential"])
def test_hpipm_warm_start_variants_solve_the_same_qp(name):
    """The warm-start settings of ``HpipmSettings`` (shifted duals, slacks recomputed, costates
    recomputed, the capped clipping) change only where HPIPM's interior-point method starts: from
    the same state and warm start they give the default's plan, every QP solved without the
    robust retry or the IPOPT rescue being needed more than the default needs them."""
    from mpcgraph_lib.hpipm import HpipmSettings

    mission = simulate.prepare(scenarios.get_scenario(name))
    pol, cfg, v, term = mission.policy, mission.scenario.mpc, mission.vessel, mission.terminal
    run = simulate.run_mission(mission, t_max=3.0, record_predictions=False)
    variants = [
        HpipmSettings(shift_duals=True),
        HpipmSettings(shift_duals=True, warm_slacks=True),
        HpipmSettings(shift_duals=True, warm_slacks=True, warm_costates=True),
        HpipmSettings(warm_cap=1.0),
    ]
    others = [NodeMPC(v, cfg, term, qp_settings=s) for s in variants]
    span = v.bounds.F_max - v.bounds.F_min
    warm = None
    for x, node in zip(run.X[:-1], run.node):
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        ref = mission.mpc.solve(*args, warm=warm)
        for mpc in others:
            res = mpc.solve(*args, warm=warm)
            assert res.success and not res.rescued, res.status
            assert np.max(np.abs(res.U - ref.U)) <= 1e-3 * span, np.max(np.abs(res.U - ref.U))
        warm = ref.warm
