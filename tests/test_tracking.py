"""The trajectory baseline in closed loop: nominal runs reach the goal, studies are worker-independent, --method."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from cli_checks import assert_user_error, run
from test_montecarlo import assert_same_study

from mpcgraph_lib import scenarios, simulate, tracking
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.montecarlo import StudyConfig, run_many

SCENARIOS = ["fully-actuated", "differential", "halifax-fully-actuated"]


@pytest.fixture(scope="module", params=SCENARIOS)
def nominal(request):
    mission = simulate.prepare(scenarios.get_scenario(request.param))
    baseline = tracking.prepare_baseline(mission)
    run, ctl = tracking.run_method(mission, "trajectory", baseline)
    return mission, baseline, run, ctl


@pytest.mark.slow
def test_nominal_baseline_run_reaches_the_goal_without_collision(nominal):
    mission, baseline, run, ctl = nominal
    assert run.success, f"{mission.scenario.name}: {run.reason} after {run.sim_time} s"
    assert np.hypot(*(run.X[-1, :2] - mission.policy.goal)) <= mission.goal_tolerance
    assert not mission.map.in_obstacle(run.X[:, 0], run.X[:, 1]).any()
    assert mission.map.in_workspace(run.X[:, 0], run.X[:, 1]).all()
    assert run.mpc_ok.all()
    assert run.recoveries == ctl.replans and len(ctl.tracking_error) == run.steps  # a re-plan is its recovery
    if mission.scenario.vessel == "fully-actuated":
        # the vessel followed the first plan: no re-plan, and it arrived near the plan's duration
        assert ctl.replans == 0
        assert max(ctl.tracking_error) < baseline.config.replan_error
        assert abs(run.sim_time - baseline.trajectory.duration) < 0.1 * baseline.trajectory.duration
    else:
        # the differential vessel falls behind its plan in the tight turns of the Pearl Harbor route
        # (graph seed 5: twice) and re-plans from where it is
        assert ctl.replans <= 2


@pytest.mark.slow
def test_nominal_baseline_run_keeps_the_thrust_speed_and_yaw_rate_bounds(nominal):
    mission, _, run, _ = nominal
    b, tol = mission.vessel.bounds, simulate.VIOLATION_TOL
    assert np.all((run.F_cmd >= b.F_min - tol) & (run.F_cmd <= b.F_max + tol))
    assert np.all((run.X[:, 3] >= b.u_min - tol) & (run.X[:, 3] <= b.u_max + tol))
    assert np.all((run.X[:, 5] >= b.r_min - tol) & (run.X[:, 5] <= b.r_max + tol))


def test_tracking_nmpc_follows_a_reference_it_starts_on(vessel):
    """From rest on a straight reference at constant speed, the first plan accelerates along it."""
    sc = scenarios.get_scenario("fully-actuated")
    mpc = tracking.TrackingMPC(vessel(sc.vessel), dataclasses.replace(sc.mpc, terminal="scaled-q"))
    N, dt = sc.mpc.horizon, sc.mpc.dt
    t = dt * np.arange(N + 1)
    speed = np.minimum(t, 1.0)  # 1 m/s^2 up to 1 m/s along +x
    xs = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])
    refs = np.column_stack([xs, np.zeros_like(t), np.zeros_like(t), speed, np.zeros_like(t), np.zeros_like(t)])
    res = mpc.track(np.zeros(6), refs)
    assert res.success
    assert res.F[:2].sum() > 0  # the main propellers push forward
    assert res.X[-1, 0] > 0.5 * xs[-1] and abs(res.X[-1, 1]) < 0.05


def test_unknown_method_is_a_library_error():
    with pytest.raises(ConfigError, match="unknown method 'rrt'"):
        tracking.check_method("rrt")


@pytest.mark.parametrize("cmd", ["run", "montecarlo"])
def test_unknown_method_is_a_one_line_cli_error(cmd, capsys, tmp_path):
    argv = [cmd, "--scenario", "fully-actuated", "--method", "rrt", "--out", str(tmp_path / "o")]
    if cmd == "montecarlo":
        argv += ["--runs", "1"]
    assert_user_error(capsys, run(argv), "--method", "'rrt'", "mpc-graph, trajectory")
    assert not (tmp_path / "o").exists()


#: The short scenario of the Monte Carlo tests (2 s): the baseline's runs all end by timeout, so
#: the runs are compared by their recorded paths, which depend on every noise draw.
SHORT = dataclasses.replace(scenarios.get_scenario("fully-actuated"), t_max=2.0)


@pytest.mark.slow
def test_baseline_study_is_the_same_with_one_and_two_workers(tmp_path):
    a, b = tmp_path / "1w", tmp_path / "2w"
    cfg = StudyConfig(SHORT, snr=0.25, method="trajectory")
    sa = run_many(cfg, 4, a, workers=1, progress=False)
    sb = run_many(cfg, 4, b, workers=2, progress=False)
    assert sa["method"] == sb["method"] == "trajectory" and sb["workers"] == 2
    assert_same_study(a, b)
    # and it is not MPC-Graph's study: the method is part of the study's identity
    assert json.loads((a / "study.json").read_text())["method"] == "trajectory"
    with pytest.raises(ConfigError, match="other settings"):
        run_many(StudyConfig(SHORT, snr=0.25), 4, a, workers=1, progress=False)


@pytest.mark.slow
def test_run_command_with_the_baseline_writes_the_method_and_the_plan(tmp_path, capsys):
    out = tmp_path / "run"
    assert run(["run", "--scenario", "fully-actuated", "--method", "trajectory", "--out", str(out), "--no-rrd"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["method"] == "trajectory" and s["success"]
    assert s["trajectory"]["replans"] == 0 and s["trajectory"]["length_m"] > 0
    head = (out / "trajectory.csv").read_text().splitlines()[0]
    assert head.startswith("t,x,y,psi,u,v,r,node,F1_cmd")


def test_recording_shows_the_planned_path(tmp_path):
    rr_chunk = pytest.importorskip("rerun.chunk")
    from mpcgraph_lib import recording

    mission = simulate.prepare(dataclasses.replace(scenarios.get_scenario("fully-actuated"), t_max=1.0))
    baseline = tracking.prepare_baseline(mission)
    run, ctl = tracking.run_method(mission, "trajectory", baseline)
    path = recording.to_rrd(run, mission, tmp_path / "run.rrd", plans=ctl.plans)
    stream = rr_chunk.RrdReader(str(path)).stream().filter(content="/world/plan", components="LineStrips2D:strips")
    strips = [np.asarray(s) for ch in stream for s in ch.to_record_batch().column("LineStrips2D:strips").to_pylist()]
    assert len(strips) == 1 + ctl.replans
    xy = np.asarray(strips[0][0])
    assert np.allclose(xy[0], mission.scenario.start[:2]) and np.allclose(xy[-1], mission.policy.goal)


def test_without_replanning_the_baseline_never_plans_again(tmp_path):
    """``replan_error=None`` switches the recovery off: pushed off its path, the vessel keeps tracking it."""
    noise = simulate.ActuatorNoise.for_scenario(SHORT, 0.25)
    counts = {}
    for value in (0.02, None):
        sc = scenarios.with_replan_error(dataclasses.replace(SHORT, t_max=5.0), value)
        mission = simulate.prepare(sc)
        run, ctl = tracking.run_method(mission, "trajectory", seed=1, noise=noise)
        assert ctl.baseline.config.replan_error == value
        counts[value] = (ctl.replans, max(ctl.tracking_error))
    assert counts[0.02][0] > 0  # a 2 cm threshold is crossed under this noise ...
    assert counts[None][0] == 0 and counts[None][1] > 0.02  # ... and without recovery nothing re-plans


@pytest.mark.parametrize("cmd", ["run", "montecarlo"])
def test_replan_error_option_sets_the_baseline_recovery(cmd, tmp_path, capsys):
    short = ["--scenario", "fully-actuated", "--method", "trajectory", "--snr", "1"]
    for value, expected in (("off", None), ("0.5", 0.5)):
        out = tmp_path / f"{cmd}-{value}"
        extra = ["--runs", "1", "--quiet"] if cmd == "montecarlo" else ["--no-rrd"]
        assert run([cmd, *short, "--replan-error", value, "--out", str(out), *extra]) == 0
        s = json.loads((out / "summary.json").read_text())
        key = "replan_error" if cmd == "montecarlo" else "replan_error_m"
        assert s["trajectory"][key] == expected
    capsys.readouterr()
    if cmd == "montecarlo":  # the recovery setting is part of the study's identity
        argv = ["montecarlo", *short, "--replan-error", "0.5", "--runs", "1", "--quiet", "--out"]
        assert_user_error(capsys, run([*argv, str(tmp_path / f"{cmd}-off")]), "other settings")


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["--method", "trajectory", "--replan-error", "-1"], ("--replan-error", "'-1'", "positive number of metres")),
        (["--method", "trajectory", "--replan-error", "never"], ("--replan-error", "'never'", "or off")),
        (["--replan-error", "1"], ("--replan-error", "--method trajectory", "--method mpc-graph")),
    ],
)
def test_bad_replan_error_is_a_one_line_cli_error(argv, needles, capsys, tmp_path):
    out = tmp_path / "o"
    assert_user_error(capsys, run(["run", "--scenario", "fully-actuated", *argv, "--out", str(out)]), *needles)
    assert not out.exists()


def test_with_replan_error_replaces_only_the_recovery_and_checks_it():
    sc = scenarios.get_scenario("differential")
    off = scenarios.with_replan_error(sc, None)
    assert off.trajectory.replan_error is None
    assert dataclasses.replace(off.trajectory, replan_error=sc.trajectory.replan_error) == sc.trajectory
    assert dataclasses.replace(off, trajectory=sc.trajectory) == sc
    with pytest.raises(ConfigError, match="replan_error must be a positive number of metres"):
        scenarios.with_replan_error(sc, -1.0)
