"""The NMPC's real-time iteration against the full NLP solved to convergence by IPOPT."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.cli import main
from mpcgraph_lib.errors import ConfigError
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


def test_fatrop_reaches_the_ipopt_optimum():
    """The ``fatrop`` path (the structure-exploiting interior-point solver in the pinned CasADi,
    the stages detected from the transcription) solves the same NLP as IPOPT: on the first
    seconds of the fully actuated nominal mission, each warm-started from its own previous plan,
    the optimal costs agree to 1e-3 relative (the two solvers' tolerances are not the same
    measure; measured median 2e-5 over the whole mission) and the thrusts to 1 % of their range."""
    mission = simulate.prepare(scenarios.get_scenario("fully-actuated"))
    pol = mission.policy
    run = simulate.run_mission(mission, t_max=2.0, record_predictions=False)
    cfg = mission.scenario.mpc
    fatrop = NodeMPC(mission.vessel, dataclasses.replace(cfg, solver="fatrop"), mission.terminal)
    ipopt = NodeMPC(mission.vessel, dataclasses.replace(cfg, solver="ipopt"), mission.terminal)
    span = mission.vessel.bounds.F_max - mission.vessel.bounds.F_min
    warm_f = warm_i = None
    for k, (x, node) in enumerate(zip(run.X[:-1:4], run.node[::4])):
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        a, b = fatrop.solve(*args, warm=warm_f), ipopt.solve(*args, warm=warm_i)
        warm_f, warm_i = a.warm, b.warm
        assert a.success and b.success, (k, a.status, b.status)
        assert a.status.startswith("fatrop") and a.iterations > 0
        J_f, J_i = _cost(fatrop, a.warm), _cost(ipopt, b.warm)
        assert abs(J_f - J_i) <= 1e-3 * abs(J_i), (k, J_f, J_i)
        assert np.max(np.abs(a.U - b.U)) <= 1e-2 * span, (k, np.max(np.abs(a.U - b.U)))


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
    first, second, again, cold_again = _solved_again_after_others(mission, mission.mpc)
    assert second.warm.qp is not None  # the warm start carries the QP's state
    assert np.array_equal(again.U, second.U) and np.array_equal(again.X, second.X)
    assert np.array_equal(cold_again.U, first.U)


def _solved_again_after_others(mission, mpc):
    """At the mission's start: a cold solve, a warm one from it, other cold and warm solves, then
    the warm one again and the cold one again (first, second, again, cold_again)."""
    pol = mission.policy
    node = pol.route[0]
    args = (pol.rects[node], pol.ref[node], float(pol.heading[node]))
    x = np.array([*mission.scenario.start, 0.0, 0.0, 0.0])
    first = mpc.solve(x, *args)
    x1 = mpc.predict(x, first.F)
    second = mpc.solve(x1, *args, warm=first.warm)
    for dx in (0.3, -0.2):  # other solves, cold and warm, in between
        other = mpc.solve(x + dx, *args)
        mpc.solve(mpc.predict(x + dx, other.F), *args, warm=other.warm)
    again = mpc.solve(x1, *args, warm=first.warm)
    return first, second, again, mpc.solve(x, *args)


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


def _qp_bound(cfg, vessel, settings) -> float:
    """How far apart (N) two thrust plans of the same QP may be when both meet HPIPM's tolerances.

    Each solve stops with every entry of the stationarity residual at most ``tol_stat`` (units
    of the cost gradient), so its Euclidean norm is at most ``sqrt(n) tol_stat`` over the ``n``
    thrust entries of the plan; the QP's curvature along any thrust plan, the states eliminated
    through the dynamics, is at least the stage weight's ``2 dt R_min`` (the state weights and
    the barrier of active bounds only add curvature).  So each solve is within
    ``sqrt(n) tol_stat / (2 dt R_min)`` of the exact minimiser and two solves within twice that:
    8.9e-3 N (fully actuated) and 3.6e-3 N (differential), 2.2e-4 and 1.2e-4 of the thrust
    ranges.  Measured: at most 3e-5 N.
    """
    n = cfg.horizon * vessel.n_thrusters
    return 2.0 * np.sqrt(n) * settings.tol_stat / (2.0 * cfg.dt * float(np.min(cfg.weights(vessel)[1])))


@pytest.mark.parametrize(
    "name,n2", [("fully-actuated", 5), ("fully-actuated", 10), ("differential", 10), ("differential", 5)]
)
def test_partial_condensing_solves_the_same_qp(name, n2):
    """HPIPM's partial condensing (``HpipmSettings.cond_horizon``) changes how the QP is solved,
    not which QP: from the same state and primal warm start (the duals cold, since the condensed
    QP's dual state is not the full QP's), the condensed and the uncondensed path give the same
    plan to the QPs' tolerance (:func:`_qp_bound`), along the first seconds of the nominal mission
    and at a state whose plan must use the soft constraints (slacks included).  No sample needs
    the IPOPT rescue; a QP may need the ROBUST retry where the uncondensed one does not (in SPEED
    mode the condensed QP loses stationarity accuracy once the barrier parameter is near 1e-13,
    measured on the differential's first sample; ``abs_form = 1`` avoids it there).  The retry
    solves the same QP, so the plan is still the same."""
    from mpcgraph_lib.hpipm import HpipmSettings

    mission = simulate.prepare(scenarios.get_scenario(name))
    pol, cfg, v, term = mission.policy, mission.scenario.mpc, mission.vessel, mission.terminal
    settings = HpipmSettings(cond_horizon=n2)
    full, cond = NodeMPC(v, cfg, term), NodeMPC(v, cfg, term, qp_settings=settings)
    bound = _qp_bound(cfg, v, settings)
    run = simulate.run_mission(mission, t_max=3.0, record_predictions=False)
    warm = None
    for x, node in zip(run.X[:-1], run.node):
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        w0 = None if warm is None else dataclasses.replace(warm, qp=None)
        a, b = full.solve(*args, warm=w0), cond.solve(*args, warm=w0)
        assert a.success and b.success and not b.rescued, b.status
        assert np.max(np.abs(a.U - b.U)) <= bound, (np.max(np.abs(a.U - b.U)), bound)
        warm = a.warm
    x, args = _pushed_out(mission, pol.route[0])
    a, b = full.solve(x, *args), cond.solve(x, *args)
    assert a.success and b.success and not b.rescued, b.status
    assert a.slack_max > 1e-3 and b.slack_max > 1e-3, (a.slack_max, b.slack_max)  # active
    assert np.max(np.abs(a.U - b.U)) <= bound, (np.max(np.abs(a.U - b.U)), bound)
    s_a, s_b = a.warm.w[full.ocp.s_idx], b.warm.w[cond.ocp.s_idx]
    assert np.max(np.abs(s_a - s_b)) <= 1e-6, np.max(np.abs(s_a - s_b))


@pytest.mark.parametrize("name,n2", [("fully-actuated", 5), ("differential", 10)])
def test_condensed_sqp_hpipm_reaches_the_optimum_of_the_uncondensed_path(name, n2):
    """Iterated to convergence with partial condensing, ``sqp-hpipm`` ends where it ends without:
    from a state that must leave its tightened rectangle (soft constraints active), the same cost
    to 1e-6 relative and the same slacks; on the fully actuated vessel that is IPOPT's optimum (as
    ``test_sqp_hpipm_reaches_the_ipopt_optimum_with_active_soft_constraints`` asserts for the
    uncondensed path), also asserted here.  (On the differential vessel neither path is claimed
    to reach IPOPT's optimum: its Gauss–Newton SQP does not converge in 40 iterations from this
    state, and IPOPT's plan is another local optimum, 10 % costlier.)"""
    from mpcgraph_lib.hpipm import HpipmSettings

    mission = simulate.prepare(scenarios.get_scenario(name))
    cfg, v, term = _converging(mission.scenario.mpc, "sqp-hpipm"), mission.vessel, mission.terminal
    full = NodeMPC(v, cfg, term)
    cond = NodeMPC(v, cfg, term, qp_settings=HpipmSettings(cond_horizon=n2))
    ipopt = NodeMPC(v, dataclasses.replace(cfg, solver="ipopt"), term)
    x, (rect, ref, heading) = _pushed_out(mission, mission.policy.route[0])
    a = b = c = None
    for _ in range(3):  # a few samples from the same state, each solver on its own warm start
        a = full.solve(x, rect, ref, heading, warm=a.warm if a else None)
        b = cond.solve(x, rect, ref, heading, warm=b.warm if b else None)
        c = ipopt.solve(x, rect, ref, heading, warm=c.warm if c else None)
    assert a.success and b.success and not b.rescued, (a.status, b.status)
    assert b.slack_max > 1e-3, b.slack_max
    J_full, J_cond, J_ipopt = _cost(full, a.warm), _cost(cond, b.warm), _cost(ipopt, c.warm)
    assert abs(J_cond - J_full) <= 1e-6 * abs(J_full), (J_cond, J_full)
    assert np.max(np.abs(a.warm.w[full.ocp.s_idx] - b.warm.w[cond.ocp.s_idx])) <= 1e-5
    if name == "fully-actuated":
        assert abs(J_cond - J_ipopt) <= 1e-6 * abs(J_ipopt), (J_cond, J_ipopt)


def test_cond_horizon_is_checked():
    """A negative condensing horizon, one longer than the horizon, or one combined with the
    warm-start options that act on the full QP's stages is refused with a ValueError."""
    from mpcgraph_lib.hpipm import HpipmSettings, HpipmStep

    with pytest.raises(ValueError, match="cond_horizon"):
        HpipmSettings(cond_horizon=-1)
    for opt in ({"shift_duals": True}, {"warm_slacks": True}, {"warm_costates": True}, {"warm_cap": 1.0}):
        with pytest.raises(ValueError, match=next(iter(opt))):
            HpipmSettings(cond_horizon=5, **opt)
    mission = simulate.prepare(scenarios.get_scenario("fully-actuated"))
    with pytest.raises(ValueError, match="exceeds the horizon"):
        HpipmStep(mission.mpc.ocp, "too_long", HpipmSettings(cond_horizon=21))


@pytest.mark.parametrize("cond_horizon", [0, 5])
@pytest.mark.parametrize("mode", ["speed", "speed_abs"])
def test_each_mode_solve_depends_on_its_arguments_not_on_earlier_solves(mode, cond_horizon):
    """As ``test_a_solve_depends_on_its_arguments_not_on_earlier_solves``, in each mode, with and
    without partial condensing: the QP's state (the dual warm start) holds only numbers HPIPM
    computed for this QP.  (SPEED_ABS does not compute the dynamics multipliers unless asked;
    with condensing they were then stale workspace values, the plan depended on earlier solves,
    and the state grew to 1e52 over a replay; without condensing the merit penalty of the SQP's
    line search read them.)"""
    from mpcgraph_lib.hpipm import HpipmSettings

    mission = simulate.prepare(scenarios.get_scenario("differential"))
    mpc = NodeMPC(
        mission.vessel,
        mission.scenario.mpc,
        mission.terminal,
        qp_settings=HpipmSettings(mode=mode, cond_horizon=cond_horizon),
    )
    _, second, again, _ = _solved_again_after_others(mission, mpc)
    assert np.array_equal(again.warm.qp, second.warm.qp)
    assert np.array_equal(again.U, second.U) and np.array_equal(again.X, second.X)


@pytest.mark.parametrize("name", ["fully-actuated", "differential"])
def test_speed_abs_solves_the_same_qp_as_speed(name):
    """HPIPM's SPEED_ABS mode (complementarity-only exit test) gives SPEED's plan to within the
    accuracy of its exit test, on a cold start (the node's first sample: several SQP iterations,
    the line search weighing the dynamics gaps by the QP's multipliers) and warm-started from it.
    SPEED_ABS computes the dynamics multipliers only when asked; before it was asked, the line
    search read stale ones and the two modes' thrusts differed by 1-23 N here."""
    from mpcgraph_lib.hpipm import HpipmSettings

    mission = simulate.prepare(scenarios.get_scenario(name))
    pol = mission.policy
    node = pol.route[0]
    args = (pol.rects[node], pol.ref[node], float(pol.heading[node]))
    x = np.array([*mission.scenario.start, 0.0, 0.0, 0.0])
    plans = []
    for mode in ("speed", "speed_abs"):
        mpc = NodeMPC(mission.vessel, mission.scenario.mpc, mission.terminal, qp_settings=HpipmSettings(mode=mode))
        cold = mpc.solve(x, *args)
        plans.append((cold, mpc.solve(mpc.predict(x, cold.F), *args, warm=cold.warm)))
    for speed, speed_abs in zip(*plans):
        assert speed.success and speed_abs.success and not speed_abs.rescued
        assert np.max(np.abs(speed.U - speed_abs.U)) <= 0.05, np.max(np.abs(speed.U - speed_abs.U))  # N


def test_the_qp_mode_is_the_scenarios_and_names_its_studies():
    """``MPCConfig.qp_mode`` reaches HPIPM (the fully actuated scenarios run SPEED_ABS, the
    differential one SPEED), an explicit ``qp_settings`` wins over it, a study in another mode
    is another study, and at ``"speed"`` the field is left out of the ``repr``, so the identity
    of every study recorded before it existed holds.  A bad mode is a one-line error."""
    from mpcgraph_lib.hpipm import HpipmSettings
    from mpcgraph_lib.montecarlo import StudyConfig

    for name, mode in (
        ("fully-actuated", "speed_abs"),
        ("halifax-fully-actuated", "speed_abs"),
        ("differential", "speed"),
    ):
        sc = scenarios.get_scenario(name)
        assert sc.mpc.qp_mode == mode
        assert simulate.prepare(sc).mpc.qp_settings.mode == mode
    sc = scenarios.get_scenario("differential")
    assert "qp_mode" not in repr(sc.mpc) and "qp_mode" not in repr(sc)
    # the dataclass's own repr as it read before the field: every other field, in order
    before = ", ".join(
        f"{f.name}={getattr(sc.mpc, f.name)!r}" for f in dataclasses.fields(sc.mpc) if f.name != "qp_mode"
    )
    assert repr(sc.mpc) == f"MPCConfig({before})"
    abs_sc = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, qp_mode="speed_abs"))
    assert "qp_mode='speed_abs'" in repr(abs_sc.mpc)
    assert StudyConfig(abs_sc, snr=1.0).identity() != StudyConfig(sc, snr=1.0).identity()
    mission = simulate.prepare(sc)
    mpc = NodeMPC(mission.vessel, sc.mpc, mission.terminal, qp_settings=HpipmSettings(mode="balance"))
    assert mpc.qp_settings.mode == "balance"
    with pytest.raises(ConfigError, match="unknown qp_mode 'fast'") as err:
        dataclasses.replace(sc.mpc, qp_mode="fast").validate(mission.vessel)
    assert "\n" not in str(err.value)
