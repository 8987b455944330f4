"""The NMPC that knows it is being pushed (issue 24): the current observer, the NMPC predicting in
its estimate, the arm without it unchanged, the CLI option and the study identity."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from cases import repr_before_added_fields
from cli_checks import assert_user_error, run

from mpcgraph_lib import estimate, montecarlo, ocp, scenarios, sea, simulate
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.mpc import NodeMPC

#: A steady current of 0.25 m/s crossing the fully actuated scenario's route (which runs north-east).
CROSS = sea.Sea(current_speed=0.25, current_direction=135.0)
TRUTH = 0.25 * np.array([math.cos(math.radians(135.0)), math.sin(math.radians(135.0))])


def _fully(**changes) -> scenarios.Scenario:
    return dataclasses.replace(scenarios.get_scenario("fully-actuated"), **changes)


@pytest.fixture(scope="module")
def cross_runs():
    """The fully actuated nominal mission in the cross current, unaware and with the estimate."""
    out = {}
    for est in ("none", "current"):
        mission = simulate.prepare(_fully(sea=CROSS, estimate=est))
        out[est] = (mission, simulate.run_mission(mission, seed=0))
    return out


def test_the_observer_converges_on_a_constant_current(cross_runs):
    """Within 5 % of the true current vector from 5 s on (measured: from 3.1 s on, tau = 1 s);
    the NMPC predicted in the estimate it logged, and the unaware arm logs none."""
    mission, r = cross_runs["current"]
    assert isinstance(mission.mpc, estimate.CurrentAwareMPC)
    est = r.current_estimate
    assert est.shape == (r.steps, 2) and np.all(np.isfinite(est))
    assert np.array_equal(est[0], [0.0, 0.0])  # starts from nothing, deterministic
    err = np.linalg.norm(est - TRUTH, axis=1) / 0.25
    k5 = int(round(5.0 / mission.scenario.mpc.dt))
    assert np.all(err[k5:] <= 0.05), float(np.max(err[k5:]))
    assert err[-1] < 1e-6  # no model mismatch left: the observer's model is the plant's
    assert cross_runs["none"][1].current_estimate is None


def test_with_the_estimate_the_cross_current_costs_less_time_and_drift(cross_runs):
    """Measured: unaware 59.3 s to the goal, 0.67 m largest distance from the calm run's path; with
    the estimate 49.9 s and 0.13 m (calm water: 50.1 s)."""
    calm = simulate.run_mission(simulate.prepare(_fully()), seed=0)
    r0, (m1, r1) = cross_runs["none"][1], cross_runs["current"]
    assert r0.success and r1.success
    assert r1.sim_time <= r0.sim_time - 5.0
    dev0 = simulate.path_deviation(r0.X[:, :2], calm.X[:, :2])[0].max()
    dev1 = simulate.path_deviation(r1.X[:, :2], calm.X[:, :2])[0].max()
    assert dev1 <= 0.5 * dev0, (dev0, dev1)
    assert simulate.violations(r1, m1) == {"rect": 0, "u": 0, "r": 0, "F": 0}


def test_estimate_none_is_todays_code_path_bit_for_bit():
    """With ``estimate = "none"`` (the default) the mission's NMPC is the plain NodeMPC on the
    problem of before (14 parameters, no current), and nominal, noisy and sea runs are those of
    an NMPC built from :func:`~mpcgraph_lib.ocp.transcribe` as before, bit for bit."""
    sc = _fully(t_max=8.0)
    assert sc.estimate == "none" and dataclasses.replace(sc, estimate="none") == sc
    mission = simulate.prepare(sc)
    assert type(mission.mpc) is NodeMPC and mission.mpc.ocp.current is None
    assert mission.mpc.ocp.nlp["p"].numel() == 14
    before = dataclasses.replace(mission, mpc=NodeMPC(mission.vessel, sc.mpc, mission.terminal))
    noise = simulate.ActuatorNoise.for_scenario(sc, 1.0)
    for m_sea in (None, CROSS):
        a_m = mission if m_sea is None else simulate.prepare(dataclasses.replace(sc, sea=m_sea))
        b_m = before if m_sea is None else dataclasses.replace(a_m, mpc=before.mpc)
        for kw in ({}, {"noise": noise}):
            a, b = simulate.run_mission(a_m, seed=2, **kw), simulate.run_mission(b_m, seed=2, **kw)
            assert np.array_equal(a.X, b.X) and np.array_equal(a.F_cmd, b.F_cmd)
            assert a.current_estimate is None


def test_with_the_estimate_and_no_sea_the_run_reaches_the_goal():
    """No sea: the estimate stays near zero (the observer's model is the plant) and the run is the
    calm one's to rounding (measured: the same 50.1 s)."""
    mission = simulate.prepare(_fully(estimate="current"))
    r = simulate.run_mission(mission, seed=0)
    calm = simulate.run_mission(simulate.prepare(_fully()), seed=0)
    assert r.success and abs(r.sim_time - calm.sim_time) <= 0.5
    assert np.max(np.abs(r.current_estimate)) < 1e-6


def test_the_current_problem_predicts_in_its_parameter():
    """The aware NMPC's step in a current is the plant's current model (one RK4 step), and its
    extra parameters are ``p[14:16]``."""
    mission = simulate.prepare(_fully(estimate="current"))
    mpc = mission.mpc
    assert mpc.ocp.current == slice(14, 16) and mpc.ocp.nlp["p"].numel() == 16
    x, F = np.array([1.0, 2.0, 0.3, 0.2, -0.05, 0.01]), np.array([1.0, -0.5, 0.3, 0.2])
    c = np.array([0.1, -0.2])
    plant = sea.sea_plant_function(mission.vessel, mission.scenario.mpc.dt, mission.scenario.mpc.rk4_substeps)
    np.testing.assert_allclose(mpc.predict(x, F, c), np.array(plant(x, F, c, np.zeros(2))).ravel(), atol=1e-12)
    p = mpc.parameters(x, np.array([0, 0, 5, 5.0]), np.array([2.0, 2.0]), 0.0, current=c)
    assert p.shape == (16,) and np.array_equal(p[14:], c)
    assert ocp.transcribe(mission.vessel, mission.scenario.mpc).current is None


def test_the_observer_alone():
    """From the state and command of the last sample and the state now: the error shrinks by at
    least ``1 - L`` per sample in the model's own current, by that near the truth; no command:
    no update."""
    sc = _fully()
    v = simulate.load_vessel(sc.vessel)
    obs = estimate.CurrentObserver(v, sc.mpc.dt, sc.plant_substeps, tau=0.5)
    assert obs.gain == pytest.approx(1 - math.exp(-0.2))
    plant = simulate.prepare(_fully(sea=CROSS, t_max=1.0)).sea_plant
    x, F = np.array([3.0, 3.0, 0.7, 0.1, 0.0, 0.0]), np.array([0.5, 0.5, 0.0, 0.1])
    s = obs.update(None, x)
    assert np.array_equal(s.current, [0, 0]) and s.F is None
    assert np.array_equal(obs.update(s, x).current, [0, 0])  # no command known yet
    errors = []
    for _ in range(10):
        x_next = np.asarray(plant.function(x, F, TRUTH, np.zeros(2))).ravel()
        s = obs.update(dataclasses.replace(s, x=x, F=F), x_next)
        errors.append(np.linalg.norm(s.current - TRUTH))
        x = x_next
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    # at least as fast as the linear rate (measured 0.72-0.81 against 0.82), and that rate near the truth
    assert np.all(ratios <= (1 - obs.gain) * 1.001), ratios
    assert ratios[-1] == pytest.approx(1 - obs.gain, rel=0.02)
    with pytest.raises(ConfigError, match="tau"):
        estimate.CurrentObserver(v, sc.mpc.dt, sc.plant_substeps, tau=0.0)


def test_bad_estimates_are_refused():
    with pytest.raises(ConfigError, match="estimate"):
        _fully(estimate="wind")
    with pytest.raises(ConfigError, match="estimate"):
        _fully(estimate=None)
    assert estimate.check_estimate("current") == "current"


@pytest.mark.parametrize("cmd", ["run", "montecarlo"])
@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--estimate", "wind"], ("--estimate", "'wind'")),
        (["--estimate", ""], ("--estimate",)),
    ],
)
def test_bad_estimate_options_are_one_line_errors_and_nothing_is_written(tmp_path, capsys, cmd, extra, needles):
    out = tmp_path / "out"
    argv = [cmd, "--scenario", "fully-actuated", *extra, "--out", str(out)] + (
        ["--runs", "2"] if cmd == "montecarlo" else []
    )
    assert_user_error(capsys, run(argv), *needles)
    assert not out.exists()


def test_the_estimate_option_sets_the_scenario():
    from mpcgraph_lib.cli import _controlled_scenario, build_parser

    args = build_parser().parse_args(["run", "--scenario", "fully-actuated", "--estimate", "current"])
    assert _controlled_scenario(args, "mpc-graph").estimate == "current"
    plain = build_parser().parse_args(["run", "--scenario", "fully-actuated"])
    assert _controlled_scenario(plain, "mpc-graph") == scenarios.get_scenario("fully-actuated")
    none = build_parser().parse_args(["run", "--scenario", "fully-actuated", "--estimate", "none"])
    assert _controlled_scenario(none, "trajectory") == scenarios.get_scenario("fully-actuated")
    assert _controlled_scenario(args, "trajectory").estimate == "current"  # the baseline's NMPC takes it too
    assert set(estimate.ESTIMATES) == {"none", "current"}


def test_a_study_with_the_estimate_is_another_study_and_one_without_resumes(tmp_path):
    sc = scenarios.get_scenario("fully-actuated")
    ident = montecarlo.StudyConfig(sc, snr=1.0).identity()
    assert "estimate" not in ident["scenario_settings"]  # as every study had it before
    on = montecarlo.StudyConfig(dataclasses.replace(sc, estimate="current"), snr=1.0).identity()
    assert on != ident and on["scenario_settings"]["estimate"] == "'current'"
    assert {k: v for k, v in on["scenario_settings"].items() if k != "estimate"} == ident["scenario_settings"]
    # the first identity form (repr of the scenario, written before these fields) still matches
    old_repr = repr_before_added_fields(sc)
    first = {"scenario": sc.name, "scenario_repr": old_repr, "snr": 1.0, "snr_db": False, "seed_base": 0}
    assert montecarlo.StudyConfig(sc, snr=1.0).matches_first_form({**first, "method": "mpc-graph"})
    # a study written without the key resumes; the same folder refuses the study with the estimate
    short = dataclasses.replace(sc, t_max=0.5, mpc=dataclasses.replace(sc.mpc, terminal="scaled-q"))
    cfg = montecarlo.StudyConfig(short, snr=1.0)
    out = tmp_path / "study"
    s = montecarlo.run_many(cfg, 1, out, workers=1, progress=False, record="none")
    assert s["estimate"] == {"mode": "none"}
    assert "estimate" not in json.loads((out / "study.json").read_text())["scenario_settings"]
    assert montecarlo.run_many(cfg, 1, out, workers=1, progress=False, record="none")["runs"] == 1
    aware = montecarlo.StudyConfig(dataclasses.replace(short, estimate="current"), snr=1.0)
    with pytest.raises(ConfigError, match="settings"):
        montecarlo.run_many(aware, 1, out, workers=1, progress=False, record="none")


def test_the_run_summary_and_recording_hold_the_estimate(cross_runs, tmp_path):
    from mpcgraph_lib.outputs import run_summary

    mission, r = cross_runs["current"]
    doc = json.loads(json.dumps(run_summary(r, mission)))
    assert doc["estimate"]["mode"] == "current" and doc["estimate"]["tau_s"] == estimate.OBSERVER_TAU
    np.testing.assert_allclose(doc["estimate"]["final_current_m_s"], TRUTH, atol=1e-6)
    m0, r0 = cross_runs["none"]
    assert json.loads(json.dumps(run_summary(r0, m0)))["estimate"] == {"mode": "none"}
    pytest.importorskip("rerun")
    from mpcgraph_lib.recording import run_rrd_bytes

    data = run_rrd_bytes(r, mission)
    assert b"plots/current/estimate_x" in data and b"plots/current/true_y" in data


@pytest.fixture(scope="module")
def baseline_cross_runs():
    """The trajectory baseline on the fully actuated nominal mission in the cross current, unaware
    and with the estimate."""
    from mpcgraph_lib import tracking

    out = {}
    for est in ("none", "current"):
        mission = simulate.prepare(_fully(sea=CROSS, estimate=est))
        base = tracking.prepare_baseline(mission)
        out[est] = (base, *tracking.run_method(mission, "trajectory", base, seed=0))
    return out


def test_the_baselines_observer_converges_and_its_nmpc_predicts_in_the_estimate(baseline_cross_runs):
    """The baseline's tracking NMPC with ``estimate = "current"`` carries the same observer: its
    estimate is within 5 % of the true current from 5 s on; the unaware baseline's NMPC is the
    plain tracking NMPC of before (the problem without the current's parameters) and logs none."""
    from mpcgraph_lib import tracking

    base, r, _ = baseline_cross_runs["current"]
    assert isinstance(base.mpc, tracking.CurrentAwareTrackingMPC)
    N = base.mpc.config.horizon
    assert base.mpc.ocp.current == slice(6 * (N + 2), 6 * (N + 2) + 2)
    est = r.current_estimate
    assert est.shape == (r.steps, 2) and np.array_equal(est[0], [0.0, 0.0])
    err = np.linalg.norm(est - TRUTH, axis=1) / 0.25
    k5 = int(round(5.0 / base.mission.scenario.mpc.dt))
    assert np.all(err[k5:] <= 0.05), float(np.max(err[k5:]))
    plain, r0, _ = baseline_cross_runs["none"]
    assert type(plain.mpc) is tracking.TrackingMPC and plain.mpc.ocp.current is None
    assert plain.mpc.ocp.nlp["p"].numel() == 6 * (N + 2) and r0.current_estimate is None


def test_with_the_estimate_the_baseline_tracks_closer_in_the_cross_current(baseline_cross_runs):
    """Both baselines reach the goal; once the observer has converged (from 5 s on) the one with
    the estimate stays nearer its plan: mean tracking error at most a quarter of the unaware
    one's (measured: 0.05 m against 0.37 m), and it re-plans no more often."""
    (base, r0, c0), (_, r1, c1) = baseline_cross_runs["none"], baseline_cross_runs["current"]
    assert r0.success and r1.success
    k5 = int(round(5.0 / base.mission.scenario.mpc.dt))
    e0, e1 = np.mean(c0.tracking_error[k5:]), np.mean(c1.tracking_error[k5:])
    assert e1 <= 0.25 * e0, (e0, e1)
    assert c1.replans <= c0.replans


def test_the_observers_time_constant_is_the_scenarios_and_names_only_the_studies_it_acts_in():
    """``Scenario.observer_tau`` reaches both methods' observers (the fully actuated scenarios
    1 s, the differential one 10 s: measured on tuning seeds, ``docs/decisions.md``); without
    the estimate it acts on nothing and is left out of the study's identity (so the differential
    studies recorded before it existed keep theirs), with it another value is another study;
    a bad value is a one-line error."""
    from mpcgraph_lib import tracking

    for name, tau in (("fully-actuated", 1.0), ("halifax-fully-actuated", 1.0), ("differential", 10.0)):
        sc = dataclasses.replace(scenarios.get_scenario(name), estimate="current")
        assert sc.observer_tau == tau
        mission = simulate.prepare(sc)
        assert mission.mpc.observer.tau == tau
        if name == "fully-actuated":
            assert tracking.prepare_baseline(mission).mpc.observer.tau == tau
    diff = scenarios.get_scenario("differential")
    ident = montecarlo.StudyConfig(diff, snr=1.0).identity()
    assert "observer_tau" not in ident["scenario_settings"]
    assert montecarlo.StudyConfig(dataclasses.replace(diff, observer_tau=1.0), snr=1.0).identity() == ident
    aware = dataclasses.replace(diff, estimate="current")
    other = dataclasses.replace(aware, observer_tau=3.0)
    assert montecarlo.StudyConfig(aware, snr=1.0).identity() != montecarlo.StudyConfig(other, snr=1.0).identity()
    for bad in (0.0, -1.0, math.inf, "slow"):
        with pytest.raises(ConfigError, match="observer_tau must be a positive number") as err:
            dataclasses.replace(aware, observer_tau=bad)
        assert "\n" not in str(err.value)
