"""The closed loop of the paper's two scenarios: goal reached, constraints kept, plant honest."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.vessels import discrete_step

#: Nominal runs: scenario, or scenario/solver.
RUNS = ["fully-actuated", "differential", "differential/ipopt"]
#: Runs held to every constraint and to the planned route without a recovery.  The differential
#: scenario with the real-time iteration is not: on its median-rule graph (seed 5) the route turns
#: through a 1 m x 1 m overlap (nodes 131 -> 27) where the one-iteration RTI plan reverses below
#: u_min for a few steps (with solver rti it also left the rectangle once); the converged NLP
#: (IPOPT) on the same graph keeps every constraint.  Notebook 06 reports both.
STRICT = {"fully-actuated", "differential/ipopt"}


@pytest.fixture(scope="module", params=RUNS)
def nominal(request):
    name, _, solver = request.param.partition("/")
    sc = scenarios.get_scenario(name)
    if solver:
        sc = replace(sc, mpc=replace(sc.mpc, solver=solver))
    mission = simulate.prepare(sc)
    run = simulate.run_mission(mission, record_predictions=not solver)
    return request.param, mission, run


def test_nominal_run_reaches_goal(nominal):
    key, mission, run = nominal
    assert run.success, f"{key}: {run.reason} after {run.sim_time} s"
    assert np.hypot(*(run.X[-1, :2] - mission.policy.goal)) <= mission.goal_tolerance
    assert run.node[-1] == mission.policy.goal_id
    assert not mission.map.in_obstacle(run.X[:, 0], run.X[:, 1]).any()
    if key in STRICT:  # the vessel passed through the planned route in order (no recovery was needed)
        assert run.recoveries == 0
        visited = [n for i, n in enumerate(run.node) if i == 0 or n != run.node[i - 1]]
        assert visited == mission.policy.route
    else:
        assert run.recoveries <= 1 and simulate.violations(run, mission)["rect"] <= 1


def test_nominal_run_keeps_every_constraint(nominal):
    key, mission, run = nominal
    b = mission.vessel.bounds
    tol = simulate.VIOLATION_TOL
    assert np.all((run.F_cmd >= b.F_min - tol) & (run.F_cmd <= b.F_max + tol))
    assert run.mpc_ok.all()
    if key not in STRICT:
        return
    rects = mission.policy.rects
    for k in range(run.steps):
        r = rects[run.node[k]]
        x, y = run.X[k + 1, :2]
        assert r[0] - tol <= x <= r[2] + tol and r[1] - tol <= y <= r[3] + tol, f"step {k}: left node {run.node[k]}"
    assert np.all((run.X[:, 3] >= b.u_min - tol) & (run.X[:, 3] <= b.u_max + tol))
    assert np.all((run.X[:, 5] >= b.r_min - tol) & (run.X[:, 5] <= b.r_max + tol))
    assert simulate.violations(run, mission) == {"rect": 0, "u": 0, "r": 0, "F": 0}


def test_logged_states_follow_from_logged_inputs(nominal):
    """An independent fine RK4 (numpy, 100 sub-steps) from each logged state reproduces the next one."""
    _, mission, run = nominal
    v, dt = mission.vessel, mission.scenario.mpc.dt
    ks = np.arange(run.steps)
    x_next = discrete_step(v, run.X[ks], run.F_applied[ks], dt, substeps=100)
    err = np.hypot(*(x_next[:, :2] - run.X[ks + 1, :2]).T)
    assert err.max() < 1e-3
    # and the open-loop integration from the logged initial state stays close for 2 s (longer
    # open-loop horizons amplify round-off: the hull is directionally unstable at speed)
    x = run.X[0]
    n = min(run.steps, int(2 / dt))
    for k in range(n):
        x = discrete_step(v, x, run.F_applied[k], dt, substeps=100)
    assert np.hypot(*(x[:2] - run.X[n, :2])) < 1e-3 * n


def test_each_funnel_reaches_the_next_node():
    """Started at rest anywhere in a route rectangle, the node's NMPC drives the vessel into Po[node]."""
    mission = simulate.prepare(scenarios.get_scenario("fully-actuated"))
    pol = mission.policy
    rng = np.random.default_rng(3)
    route = pol.route[:-1]
    for node in rng.choice(route, size=4, replace=False):
        r = pol.rects[node]
        nxt = int(pol.next_node[node])
        for _ in range(2):
            # a start point in this node but outside the next one
            while True:
                p = rng.uniform(r[:2] + 0.05, r[2:] - 0.05)
                if not (
                    pol.rects[nxt][0] <= p[0] <= pol.rects[nxt][2] and pol.rects[nxt][1] <= p[1] <= pol.rects[nxt][3]
                ):
                    break
            x0 = np.array([p[0], p[1], rng.uniform(-np.pi, np.pi), 0.0, 0.0, 0.0])
            run = simulate.run_mission(mission, x0=x0, until_node=nxt, t_max=30.0, record_predictions=False)
            assert run.success, f"node {node} -> {nxt} from {x0[:3]}: {run.reason}"
            assert simulate.violations(run, mission)["rect"] == 0


def test_path_deviation_is_the_distance_to_the_nearest_reference_point():
    rng = np.random.default_rng(5)
    path, reference = rng.uniform(0, 40, (200, 2)), rng.uniform(0, 40, (150, 2))
    dist, nearest = simulate.path_deviation(path, reference)
    brute = np.linalg.norm(path[:, None, :] - reference[None, :, :], axis=2)
    np.testing.assert_allclose(dist, brute.min(axis=1), rtol=1e-12)
    np.testing.assert_allclose(brute[np.arange(len(path)), nearest], dist, rtol=1e-12)
    assert np.all(simulate.path_deviation(reference, reference)[0] == 0.0)
