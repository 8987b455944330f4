"""The trajectory baseline's plan: a smooth path inside the route's boxes, timed within the vessel's bounds."""

from __future__ import annotations

import numpy as np
import pytest

from mpcgraph_lib import policy, scenarios, trajectory
from mpcgraph_lib.errors import ConfigError, PlanningError

SCENARIOS = ["fully-actuated", "differential", "halifax-fully-actuated"]


@pytest.fixture(scope="module", params=SCENARIOS)
def planned(request, vessel):
    sc = scenarios.get_scenario(request.param)
    m, _, g = scenarios.scenario_graph(sc)  # the graph its missions plan on (repair phase included)
    pol = policy.plan(g, sc.start[:2], sc.goal, m)
    v = vessel(sc.vessel)
    cfg = trajectory.TrajectoryConfig(box_margin=sc.mpc.margin[0])
    tr = trajectory.plan_trajectory(pol.rects, pol.route, sc.start[:2], sc.goal, v, cfg, start_heading=sc.start[2])
    return sc, m, pol, v, tr


def _in_union(rects: np.ndarray, p: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    x, y = p[:, 0:1], p[:, 1:2]
    inside = (rects[:, 0] - tol <= x) & (x <= rects[:, 2] + tol) & (rects[:, 1] - tol <= y) & (y <= rects[:, 3] + tol)
    return inside.any(axis=1)


def test_path_stays_inside_the_route_boxes(planned):
    sc, m, pol, _, tr = planned
    route_rects = pol.rects[pol.route]
    dense, _, _, seg = tr.path.sample(2000)
    assert len(dense) >= 2000 * len(pol.route) // 2
    assert _in_union(route_rects, dense).all()
    # each segment stays in its own (shrunk) box, which lies inside its node
    b = tr.path.boxes[seg]
    assert np.all((dense >= b[:, :2] - 1e-7) & (dense <= b[:, 2:] + 1e-7))
    assert set(tr.path.box_ids) <= set(pol.route)
    # the boxes hold no land, so the path is collision-free
    assert not m.in_obstacle(dense[:, 0], dense[:, 1]).any()
    assert m.in_workspace(dense[:, 0], dense[:, 1]).all()


def test_path_keeps_the_margin_from_box_edges_away_from_the_ends(planned):
    sc, _, pol, _, tr = planned
    margin = sc.mpc.margin[0]
    p, _, _, seg = tr.path.sample(500)
    R = pol.rects[tr.path.box_ids[seg]]
    gap = np.minimum.reduce([p[:, 0] - R[:, 0], R[:, 2] - p[:, 0], p[:, 1] - R[:, 1], R[:, 3] - p[:, 1]])
    far = (np.hypot(*(p - pol.start).T) > 2 * margin) & (np.hypot(*(p - pol.goal).T) > 2 * margin)
    assert gap[far].min() >= min(margin, 0.4 * np.min(R[:, 2:] - R[:, :2])) - 1e-7


def test_path_starts_and_ends_at_the_mission_ends(planned):
    sc, _, _, _, tr = planned
    assert np.allclose(tr.xy[0], sc.start[:2], atol=1e-7)
    assert np.allclose(tr.xy[-1], sc.goal, atol=1e-7)
    # it leaves along the start heading, and is at rest at both ends
    assert abs(np.angle(np.exp(1j * (tr.psi[0] - sc.start[2])))) < 1e-6
    assert tr.speed[0] == 0.0 and tr.speed[-1] == 0.0
    ref_end = tr.reference(np.array([tr.duration, tr.duration + 10.0]))
    assert np.allclose(ref_end[:, :2], sc.goal, atol=1e-7) and np.all(ref_end[:, 3:] == 0.0)


def test_timing_respects_speed_yaw_rate_and_acceleration(planned):
    _, _, _, v, tr = planned
    b = v.bounds
    assert tr.speed.max() <= b.u_max + 1e-12 and tr.speed.min() >= 0.0
    assert np.all(tr.yaw_rate <= b.r_max + 1e-9) and np.all(tr.yaw_rate >= b.r_min - 1e-9)
    # the reference is self-consistent: positions advance at the reference speed
    assert np.all(np.diff(tr.t) >= 0)
    mid = slice(1, -1)
    step = np.hypot(*np.diff(tr.xy, axis=0).T)
    v_fd = step / np.maximum(np.diff(tr.t), 1e-12)
    v_mean = 0.5 * (tr.speed[:-1] + tr.speed[1:])
    assert np.allclose(v_fd[mid], v_mean[mid], rtol=1e-6, atol=1e-9)
    # length and duration agree with the samples
    assert tr.length == pytest.approx(step.sum())
    assert tr.duration > tr.length / b.u_max


def test_compiled_speed_profile_is_the_python_one_bit_for_bit(planned):
    """The speed profile's passes run in C; on the plan's own samples and on random ones (caps
    that bind and that do not, a start in motion, at rest or faster than its cap) they give the
    Python passes' speeds exactly, and those speeds keep to the caps and the accelerations."""
    assert trajectory._speed_profile_c() is not None, "no C compiler: the compiled passes are not tested"
    _, _, _, v, tr = planned
    rng = np.random.default_rng(7)
    cases = [(np.maximum(tr.speed, 1e-3) * 1.3, np.diff(tr.s), 0.0, 0.05, 0.03)]
    for n in (2, 3, 50, 20_000):
        vmax = rng.uniform(0.01, 0.4, n) * np.where(rng.random(n) < 0.1, 0.1, 1.0)
        cases.append((vmax, rng.uniform(1e-4, 0.02, n - 1), float(rng.choice([0.0, 0.2, 5.0])), 0.08, 0.12))
    for vmax, ds, v0, a_acc, a_dec in cases:
        fast = trajectory._speed_profile(vmax, ds, v0, a_acc, a_dec)
        assert np.array_equal(fast, trajectory._speed_profile_py(vmax, ds, v0, a_acc, a_dec))
        assert np.all(fast <= vmax) and fast[-1] == 0.0 and fast[0] <= min(v0, vmax[0])
        assert np.all(np.diff(fast**2) <= 2 * a_acc * ds * (1 + 1e-9))  # accelerating at most a_acc
        assert np.all(np.diff(fast**2) >= -2 * a_dec * ds * (1 + 1e-9))  # and braking at most a_dec


def test_highs_given_the_nonzeros_solves_the_dense_qp_to_the_bit(planned, monkeypatch):
    """The path QP goes to HiGHS as its nonzeros; on the QPs of planning the route (both passes)
    the solution is the one HiGHS gives for the same QP handed over as dense matrices."""
    sc, _, pol, v, _ = planned
    qps = []
    solve = trajectory._solve_qp
    monkeypatch.setattr(trajectory, "_solve_qp", lambda *qp: qps.append((qp, solve(*qp))) or qps[-1][1])
    cfg = trajectory.TrajectoryConfig(box_margin=sc.mpc.margin[0])
    trajectory.plan_trajectory(pol.rects, pol.route, sc.start[:2], sc.goal, v, cfg, start_heading=sc.start[2])
    assert len(qps) >= 2
    for qp, z in qps:
        assert z is not None and np.array_equal(solve(*qp, dense=True), z)


def test_path_is_smooth_at_the_joints(planned):
    """C^2 joints: the heading and the curvature (so the yaw-rate reference) are continuous."""
    _, _, _, _, tr = planned
    dpsi = np.abs(np.diff(tr.psi))
    # rad between samples 2 cm apart: a C^0 corner would turn by the angle between two legs at
    # once (0.2 rad and more on these routes); the tightest smooth bend here turns 0.054 rad
    assert dpsi.max() < 0.1
    P = tr.path.points
    h = P.shape[1] - 1
    T = tr.path.durations
    v_end = h / T[:-1, None] * (P[:-1, -1] - P[:-1, -2])
    v_start = h / T[1:, None] * (P[1:, 1] - P[1:, 0])
    assert np.allclose(v_end, v_start, atol=1e-6)


def test_boxes_that_do_not_chain_have_no_path(vessel):
    boxes = np.array([[0.0, 0.0, 1.0, 1.0], [2.0, 0.0, 3.0, 1.0]])
    with pytest.raises(PlanningError, match="no smooth path"):
        trajectory.plan_trajectory(boxes, [0, 1], np.array([0.5, 0.5]), np.array([2.5, 0.5]), vessel("differential"))


def test_shrunk_boxes_keep_the_ends_and_the_overlaps():
    boxes = np.array([[0.0, 0.0, 2.0, 2.0], [1.9, 0.0, 4.0, 2.0]])  # a 0.1 m overlap
    s = trajectory.shrink_boxes(boxes, 0.3, np.array([0.05, 1.0]), np.array([3.0, 1.0]))
    assert s[0, 0] <= 0.05  # the start stays in the first box
    assert max(s[0, 0], s[1, 0]) <= min(s[0, 2], s[1, 2])  # the boxes still overlap along x
    assert np.all(s[:, :2] >= boxes[:, :2]) and np.all(s[:, 2:] <= boxes[:, 2:])


@pytest.mark.parametrize(
    "field, value", [("degree", 2), ("weights", (0.0, 0.0, 0.0)), ("speed_fraction", 1.5), ("box_margin", -1.0)]
)
def test_bad_settings_name_the_setting(field, value):
    with pytest.raises(ConfigError, match=field):
        trajectory.TrajectoryConfig(**{field: value}).validate()
