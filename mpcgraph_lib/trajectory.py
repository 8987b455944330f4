"""The trajectory baseline's plan: a smooth path through the route's boxes and its timing.

The trajectory-based baseline plans with the same graph and the same Dijkstra route as
MPC-Graph, but turns the route into a *trajectory*: a reference pose and velocity for every
instant, which a tracking NMPC then follows (see :mod:`mpcgraph_lib.tracking`).

Path (the convex problem of Marcucci, Nobel, Tedrake, Boyd, "Fast path planning through large
collections of safe boxes", 2023): one Bézier curve of degree ``h`` per box of the route,
``p_k(t) = sum_j b_j,h((t - t_k) / T_k) P_kj``.  A Bézier curve lies in the convex hull of its
control points, so constraining the control points ``P_kj`` to box ``k`` keeps the whole curve
inside the box: the path is collision-free by construction.  With the segment durations ``T_k``
fixed, the problem is a QP::

    min   sum_k sum_i w_i  int_0^T_k |p_k^(i)(t)|^2 dt       (velocity, acceleration, jerk)
    s.t.  l_k + m <= P_kj <= u_k - m                           (box k shrunk by a margin m)
          p_k^(i)(t_k + T_k) = p_k+1^(i)(t_k+1),  i = 0..2    (C^2 joints: continuous curvature)
          p_0(0) = start,  p_K(end) = goal,  p_0'(0) parallel to the start heading

The integrals are exact quadratic forms in the control points (Bernstein products).  The
durations start proportional to the distance between consecutive waypoints (start, the centres
of the route's overlaps, goal) and are set once more to the arc lengths of the first solution.

Timing: the geometric path is sampled densely and given the fastest speed profile that keeps
the surge speed below ``speed_fraction * u_max``, the yaw rate ``kappa * speed`` below
``yaw_rate_fraction * r_max``, and the along-path acceleration below ``accel_fraction`` of what
the thrusters give (forward and backward passes, at rest at the goal).  The heading reference
is the path's tangent and the sway-velocity reference zero.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import comb

from .errors import ConfigError, PlanningError
from .vessels import Vessel

__all__ = [
    "TrajectoryConfig",
    "BezierPath",
    "Trajectory",
    "bezier_path",
    "shrink_boxes",
    "time_parameterise",
    "plan_trajectory",
    "steady_yaw_rate",
    "steady_yaw_moment",
]


@dataclass(frozen=True)
class TrajectoryConfig:
    """Settings of the path and its timing.

    Attributes
    ----------
    degree : int
        Degree ``h`` of each Bézier segment (``h + 1`` control points).
    weights : tuple of float
        Weights of the integrated squared velocity, acceleration and jerk of the path
        (derivatives with respect to the QP's own time, in which the path moves at about 1 m/s).
    box_margin : float or None
        Boxes are shrunk by this margin in m before the path is planned; ``None``: the NMPC's
        rectangle margin of the scenario, so that both methods keep the same distance from the
        rectangles' edges.
    start_tangent : bool
        Make the path leave the start along the start heading (dropped when the first box
        leaves no room for it).
    speed_fraction : float
        Reference speed limit as a fraction of the vessel's ``u_max``.
    yaw_rate_fraction : float
        Reference yaw-rate limit as a fraction of ``min(r_max, -r_min)`` and of the steady yaw
        rate the thrusters can hold (:func:`steady_yaw_rate`).
    accel_fraction : float
        Along-path acceleration limit as a fraction of the thrusters' surge force divided by
        the surge inertia (drag neglected), and yaw-acceleration limit as the same fraction of
        their yaw moment divided by the yaw inertia.
    spacing : float
        Largest distance in m between consecutive samples of the timed path.
    replan_error : float or None
        Recovery of the tracking controller: plan again from the vessel's position when it is
        farther than this (m) from the reference point; ``None``: never.
    """

    degree: int = 7
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    box_margin: float | None = None
    start_tangent: bool = True
    speed_fraction: float = 0.8
    yaw_rate_fraction: float = 0.8
    accel_fraction: float = 0.5
    spacing: float = 0.02
    replan_error: float | None = 1.0

    def validate(self) -> None:
        """Raise :class:`ConfigError` for settings that cannot work."""
        if not (isinstance(self.degree, int) and 3 <= self.degree <= 15):
            raise ConfigError(f"degree must be an integer in [3, 15], got {self.degree!r}")
        if len(self.weights) != 3 or min(self.weights) < 0 or max(self.weights) <= 0:
            raise ConfigError(f"weights must be 3 non-negative numbers, not all zero, got {self.weights!r}")
        if self.box_margin is not None and not (math.isfinite(self.box_margin) and self.box_margin >= 0):
            raise ConfigError(f"box_margin must be a non-negative number of metres, got {self.box_margin!r}")
        for name in ("speed_fraction", "yaw_rate_fraction", "accel_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 < value <= 1):
                raise ConfigError(f"{name} must be in (0, 1], got {value!r}")
        if not (math.isfinite(self.spacing) and 0 < self.spacing <= 1):
            raise ConfigError(f"spacing must be in (0, 1] m, got {self.spacing!r}")
        if self.replan_error is not None and not (math.isfinite(self.replan_error) and self.replan_error > 0):
            raise ConfigError(f"replan_error must be a positive number of metres or None, got {self.replan_error!r}")


@dataclass(frozen=True)
class BezierPath:
    """A piecewise Bézier curve, one segment per box.

    Attributes
    ----------
    points : (K, h+1, 2) ndarray
        Control points of the segments in m (world frame).
    durations : (K,) ndarray
        Parameter length of each segment (the QP's time, in s).
    boxes : (K, 4) ndarray
        The (shrunk) box ``[xmin, ymin, xmax, ymax]`` in m that holds each segment.
    box_ids : (K,) int ndarray
        Node id of each segment's box (``Policy.rects`` row).
    """

    points: np.ndarray
    durations: np.ndarray
    boxes: np.ndarray
    box_ids: np.ndarray

    def sample(self, per_segment: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positions, first and second derivatives and segment of evenly spaced parameters.

        Parameters
        ----------
        per_segment : int
            Samples per segment (both ends included).

        Returns
        -------
        p, dp, ddp : (n, 2) ndarray
            Position (m), velocity (m/s) and acceleration (m/s^2) in the QP's time.
        seg : (n,) int ndarray
            Segment of each sample.
        """
        h = self.points.shape[1] - 1
        sig = np.linspace(0.0, 1.0, per_segment)
        b0, b1, b2 = _bernstein(h, sig), _bernstein(h - 1, sig), _bernstein(h - 2, sig)  # the same for every segment
        out = [[], [], [], []]
        for k, (P, T) in enumerate(zip(self.points, self.durations)):
            D1 = h / T * np.diff(P, axis=0)
            D2 = (h - 1) / T * np.diff(D1, axis=0)
            out[0].append(b0 @ P)
            out[1].append(b1 @ D1)
            out[2].append(b2 @ D2)
            out[3].append(np.full(per_segment, k))
        return tuple(np.concatenate(o) for o in out)  # type: ignore[return-value]


@dataclass(frozen=True)
class Trajectory:
    """A timed path: the reference of the tracking NMPC.

    Attributes
    ----------
    t : (n,) ndarray
        Times in s from the start of the plan.
    xy : (n, 2) ndarray
        Reference positions in m (world frame).
    psi : (n,) ndarray
        Reference heading in rad (tangent of the path, unwrapped).
    speed : (n,) ndarray
        Reference surge speed in m/s (along the path).
    yaw_rate : (n,) ndarray
        Reference yaw rate in rad/s (curvature times speed).
    s : (n,) ndarray
        Arc length in m.
    node : (n,) int ndarray
        Node id of the box holding each sample.
    path : BezierPath
        The curve the samples come from.
    """

    t: np.ndarray
    xy: np.ndarray
    psi: np.ndarray
    speed: np.ndarray
    yaw_rate: np.ndarray
    s: np.ndarray
    node: np.ndarray
    path: BezierPath

    @property
    def duration(self) -> float:
        """Time to run the whole path in s."""
        return float(self.t[-1])

    @property
    def length(self) -> float:
        """Length of the path in m."""
        return float(self.s[-1])

    def reference(self, times: np.ndarray) -> np.ndarray:
        """Reference states at given times (held at rest at the goal after the end).

        Parameters
        ----------
        times : (k,) array
            Times in s from the start of the plan.

        Returns
        -------
        (k, 6) ndarray
            ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s; ``v = 0``.
        """
        tt = np.clip(np.asarray(times, dtype=float), 0.0, self.duration)
        after = np.asarray(times, dtype=float) >= self.duration
        ref = np.column_stack(
            [
                np.interp(tt, self.t, self.xy[:, 0]),
                np.interp(tt, self.t, self.xy[:, 1]),
                np.interp(tt, self.t, self.psi),
                np.where(after, 0.0, np.interp(tt, self.t, self.speed)),
                np.zeros_like(tt),
                np.where(after, 0.0, np.interp(tt, self.t, self.yaw_rate)),
            ]
        )
        return ref

    def closest_time(self, x: float, y: float) -> float:
        """Time in s of the sample nearest to a point.

        Parameters
        ----------
        x, y : float
            The point in m (world frame).

        Returns
        -------
        float
        """
        return float(self.t[np.argmin((self.xy[:, 0] - x) ** 2 + (self.xy[:, 1] - y) ** 2)])


# ---------------------------------------------------------------------------------------
# the path


def _bernstein(h: int, sig: np.ndarray) -> np.ndarray:
    """Bernstein basis of degree h at parameters sig in [0, 1]: (len(sig), h + 1)."""
    j = np.arange(h + 1)
    return comb(h, j) * sig[:, None] ** j * (1.0 - sig[:, None]) ** (h - j)


def _derivative_map(h: int, order: int, duration: float) -> np.ndarray:
    """Matrix mapping the h+1 control points to those of the order-th time derivative."""
    D = np.eye(h + 1)
    for i in range(order):
        m = h - i
        D = (m / duration) * (D[1:] - D[:-1])
    return D


@functools.cache
def _gram(m: int) -> np.ndarray:
    """int_0^1 b_a,m b_b,m dsig for a, b = 0..m (Bernstein products); computed once per degree, read-only."""
    a = np.arange(m + 1)
    g = comb(m, a)[:, None] * comb(m, a)[None, :] / comb(2 * m, a[:, None] + a[None, :]) / (2 * m + 1)
    g.flags.writeable = False
    return g


def shrink_boxes(boxes: np.ndarray, margin: float, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Boxes shrunk by a margin, keeping the start and goal inside and every overlap non-empty.

    Each box keeps at least a fifth of its side; the first box keeps the start and the last
    the goal; where shrinking would separate two consecutive boxes, both keep their original
    extent along that axis.

    Parameters
    ----------
    boxes : (K, 4) array
        ``[xmin, ymin, xmax, ymax]`` in m, consecutive boxes overlapping.
    margin : float
        Margin in m.
    start, goal : (2,) array
        Points in m that must stay in the first and last box.

    Returns
    -------
    (K, 4) ndarray
    """
    B = np.asarray(boxes, dtype=float)
    side = B[:, 2:] - B[:, :2]
    m = np.minimum(margin, 0.4 * side)
    lo, hi = B[:, :2] + m, B[:, 2:] - m
    lo[0], hi[0] = np.minimum(lo[0], start), np.maximum(hi[0], start)
    lo[-1], hi[-1] = np.minimum(lo[-1], goal), np.maximum(hi[-1], goal)
    for k in range(len(B) - 1):
        for d in range(2):
            if max(lo[k, d], lo[k + 1, d]) > min(hi[k, d], hi[k + 1, d]):
                for i in (k, k + 1):
                    lo[i, d] = min(lo[i, d], B[i, d])
                    hi[i, d] = max(hi[i, d], B[i, d + 2])
    return np.column_stack([lo, hi])


def _nonzeros(M: np.ndarray) -> Any:
    """``M`` as a CasADi sparse matrix of its nonzero entries (column-major, CasADi's order)."""
    import casadi as ca

    cols, rows = np.nonzero(M.T)
    return ca.DM(ca.Sparsity.triplet(*M.shape, rows.tolist(), cols.tolist()), M[rows, cols])


def _solve_qp(
    H: np.ndarray, A: np.ndarray, b: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, dense: bool = False
) -> np.ndarray | None:
    """min 1/2 z'Hz s.t. A z = b, lbx <= z <= ubx, by HiGHS (active set: bounds met exactly).

    HiGHS is given the nonzeros of ``H`` and ``A`` (a block-diagonal Hessian, a few nonzeros per
    row of ``A``): the model it solves is the one it builds from the dense matrices (``dense=True``,
    the test's and the benchmark's reference), which it strips of their zeros, so the solution is
    the same to the bit, in about 2/3 of the time."""
    import casadi as ca

    if dense:  # every entry, zeros included
        h = ca.DM(ca.Sparsity.dense(*H.shape), H.ravel(order="F"))
        a = ca.DM(ca.Sparsity.dense(*A.shape), A.ravel(order="F"))
    else:
        h, a = _nonzeros(H), _nonzeros(A)
    qp = ca.conic(
        "path_qp",
        "highs",
        {"h": h.sparsity(), "a": a.sparsity()},
        {"highs": {"output_flag": False}, "error_on_fail": False, "print_time": False},
    )
    sol = qp(h=h, g=np.zeros(len(H)), a=a, lba=b, uba=b, lbx=lbx, ubx=ubx)
    if not qp.stats().get("success", False):
        return None
    z = np.array(sol["x"]).ravel()
    return z if np.all(np.isfinite(z)) else None


def _bezier_qp(
    boxes: np.ndarray,
    durations: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    cfg: TrajectoryConfig,
    start_dir: np.ndarray | None,
) -> np.ndarray | None:
    """Control points (K, h+1, 2) of the QP's solution, or None when it has none."""
    K, h = len(boxes), cfg.degree
    n = h + 1
    nz = K * n * 2  # z[k, j, d] flattened
    idx = np.arange(nz).reshape(K, n, 2)
    H = np.zeros((nz, nz))
    rows: list[np.ndarray] = []
    rhs: list[float] = []

    def eq(coeffs: dict[int, float], value: float) -> None:
        r = np.zeros(nz)
        for i, c in coeffs.items():
            r[i] += c
        rows.append(r)
        rhs.append(value)

    for k in range(K):
        for order, w in enumerate(cfg.weights, start=1):
            if w == 0:
                continue
            D = _derivative_map(h, order, durations[k])
            Hk = 2 * w * durations[k] * D.T @ _gram(h - order) @ D
            for d in range(2):  # idx[k, :, d] is the slice k*2n + d :: 2 of z
                H[k * 2 * n + d : (k + 1) * 2 * n : 2, k * 2 * n + d : (k + 1) * 2 * n : 2] += Hk
    for d in range(2):
        eq({idx[0, 0, d]: 1.0}, float(start[d]))
        eq({idx[-1, -1, d]: 1.0}, float(goal[d]))
        if start_dir is not None:
            # p_0'(0) = h / T_0 (P_01 - P_00) = start_dir (1 m/s in the QP's time)
            eq({idx[0, 1, d]: h / durations[0], idx[0, 0, d]: -h / durations[0]}, float(start_dir[d]))
    for k in range(K - 1):
        for order in range(3):
            Da = _derivative_map(h, order, durations[k])[-1]
            Db = _derivative_map(h, order, durations[k + 1])[0]
            for d in range(2):
                c: dict[int, float] = {}
                for j in range(n):
                    c[idx[k, j, d]] = c.get(idx[k, j, d], 0.0) + Da[j]
                    c[idx[k + 1, j, d]] = c.get(idx[k + 1, j, d], 0.0) - Db[j]
                eq(c, 0.0)
    lbx = np.repeat(boxes[:, None, :2], n, axis=1).ravel()
    ubx = np.repeat(boxes[:, None, 2:], n, axis=1).ravel()
    H += 1e-9 * np.eye(nz)  # strictly convex: a segment's constant shift costs nothing otherwise
    z = _solve_qp(H, np.array(rows), np.array(rhs), lbx, ubx)
    return None if z is None else z.reshape(K, n, 2)


def _arc_lengths(points: np.ndarray, durations: np.ndarray, samples: int = 64) -> np.ndarray:
    path = BezierPath(points, durations, np.zeros((len(points), 4)), np.zeros(len(points), dtype=np.int64))
    p, _, _, seg = path.sample(samples)
    ds = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return np.array([ds[(seg[:-1] == k) & (seg[1:] == k)].sum() for k in range(len(points))])


def bezier_path(
    boxes: np.ndarray,
    box_ids: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    config: TrajectoryConfig | None = None,
    start_heading: float | None = None,
) -> BezierPath:
    """The smooth path from ``start`` to ``goal`` through a sequence of overlapping boxes.

    Parameters
    ----------
    boxes : (K, 4) array
        ``[xmin, ymin, xmax, ymax]`` in m (already shrunk), consecutive boxes overlapping; the
        first contains ``start`` and the last ``goal``.
    box_ids : (K,) int array
        Node id of every box.
    start, goal : (2,) array
        End points in m (world frame).
    config : TrajectoryConfig, optional
    start_heading : float, optional
        Leave the start along this heading in rad (with ``config.start_tangent``).

    Returns
    -------
    BezierPath

    Raises
    ------
    PlanningError
        The QP has no solution (boxes that do not chain, or ends outside their boxes).
    """
    cfg = config or TrajectoryConfig()
    cfg.validate()
    B = np.asarray(boxes, dtype=float).reshape(-1, 4)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    lo = np.maximum(B[:-1, :2], B[1:, :2])
    hi = np.minimum(B[:-1, 2:], B[1:, 2:])
    wp = np.vstack([start, (lo + hi) / 2, goal])
    dist = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    durations = np.maximum(dist, 0.25 * max(float(dist.mean()), 1e-3))
    direction = None
    if cfg.start_tangent and start_heading is not None:
        direction = np.array([math.cos(start_heading), math.sin(start_heading)])
    points = None
    for rep in range(2):  # the second pass re-times the segments by the first solution's arc lengths
        if rep:
            arc = _arc_lengths(points, durations)
            durations = np.maximum(arc, 0.25 * max(float(arc.mean()), 1e-3))
        points = _bezier_qp(B, durations, start, goal, cfg, direction)
        if points is None and direction is not None:
            direction = None
            points = _bezier_qp(B, durations, start, goal, cfg, None)
        if points is None:
            raise PlanningError(
                f"no smooth path through the {len(B)} boxes from ({start[0]:g}, {start[1]:g}) "
                f"to ({goal[0]:g}, {goal[1]:g})"
            )
    return BezierPath(points, durations, B, np.asarray(box_ids, dtype=np.int64))


# ---------------------------------------------------------------------------------------
# timing


def _force_range(row: np.ndarray, F_min: float, F_max: float) -> tuple[float, float]:
    """Least and greatest value of ``row . F`` over thrusts within ``[F_min, F_max]``."""
    lo, hi = row * F_min, row * F_max
    return float(np.sum(np.minimum(lo, hi))), float(np.sum(np.maximum(lo, hi)))


def steady_yaw_moment(vessel: Vessel) -> float:
    """The largest yaw moment the thrusters give in both directions, in N m.

    Parameters
    ----------
    vessel : Vessel

    Returns
    -------
    float
    """
    lo, hi = _force_range(np.asarray(vessel.T, dtype=float)[2], vessel.bounds.F_min, vessel.bounds.F_max)
    return min(hi, -lo)


def steady_yaw_rate(vessel: Vessel) -> float:
    """The largest steady yaw rate the thrusters can hold against the yaw damping.

    The positive root of ``N_r r + N_rr r^2 = tau_N`` with ``tau_N`` the smaller of the largest
    yaw moments in both directions (sway coupling neglected).

    Parameters
    ----------
    vessel : Vessel

    Returns
    -------
    float
        Yaw rate in rad/s (``inf`` without yaw damping).
    """
    tau = steady_yaw_moment(vessel)
    d1, d2 = float(vessel.D_linear[2, 2]), float(vessel.D_quadratic[2])
    if d2 > 0:
        return (-d1 + math.sqrt(d1 * d1 + 4 * d2 * tau)) / (2 * d2)
    return tau / d1 if d1 > 0 else math.inf


def time_parameterise(
    path: BezierPath, vessel: Vessel, config: TrajectoryConfig | None = None, speed0: float = 0.0
) -> Trajectory:
    """The fastest timing of a path within the vessel's speed, yaw-rate and thrust limits.

    Parameters
    ----------
    path : BezierPath
    vessel : Vessel
        Its bounds ``u_max``, ``r_min``, ``r_max`` and its surge thrust and inertia.
    config : TrajectoryConfig, optional
    speed0 : float, optional
        Speed in m/s at the start of the path (0: at rest); the end is always at rest.

    Returns
    -------
    Trajectory
    """
    cfg = config or TrajectoryConfig()
    b = vessel.bounds
    v_cap = cfg.speed_fraction * b.u_max
    r_cap = cfg.yaw_rate_fraction * min(b.r_max, -b.r_min, steady_yaw_rate(vessel))
    surge = np.asarray(vessel.T, dtype=float)[0]
    m_u = float(np.asarray(vessel.M)[0, 0])
    a_acc = cfg.accel_fraction * _force_range(surge, b.F_min, b.F_max)[1] / m_u
    a_dec = -cfg.accel_fraction * _force_range(surge, b.F_min, b.F_max)[0] / m_u
    if a_acc <= 0 or a_dec <= 0:
        raise ConfigError(f"vessel {vessel.name!r} has no surge thrust in both directions; cannot time a path")
    seg_len = _arc_lengths(path.points, path.durations)
    per = int(max(16, math.ceil(float(seg_len.max()) / cfg.spacing) + 1))
    p, dp, ddp, seg = path.sample(per)
    keep = np.ones(len(p), dtype=bool)
    keep[per::per] = False  # a segment's first sample repeats the previous segment's last
    p, dp, ddp, seg = p[keep], dp[keep], ddp[keep], seg[keep]
    speed_par = np.maximum(np.linalg.norm(dp, axis=1), 1e-9)
    kappa = (dp[:, 0] * ddp[:, 1] - dp[:, 1] * ddp[:, 0]) / speed_par**3
    ds = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    # yaw acceleration d(kappa v)/dt ~ v^2 dkappa/ds (at constant speed) within the thrusters' means
    rdot_cap = cfg.accel_fraction * steady_yaw_moment(vessel) / float(np.asarray(vessel.M)[2, 2])
    dkds = np.abs(np.gradient(kappa, s)) if len(s) > 2 else np.zeros_like(kappa)
    vmax = np.minimum.reduce(
        [
            np.full_like(kappa, v_cap),
            r_cap / np.maximum(np.abs(kappa), 1e-9),
            np.sqrt(rdot_cap / np.maximum(dkds, 1e-9)),
        ]
    )
    v = _speed_profile(vmax, ds, speed0, a_acc, a_dec)
    vm = v[:-1] + v[1:]
    dt = np.where(vm > 0, 2 * ds / np.maximum(vm, 1e-12), 0.0)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    psi = np.unwrap(np.arctan2(dp[:, 1], dp[:, 0]))
    return Trajectory(
        t=t, xy=p, psi=psi, speed=v, yaw_rate=kappa * v, s=s, node=path.box_ids[seg].astype(np.int64), path=path
    )


def _speed_profile(vmax: np.ndarray, ds: np.ndarray, speed0: float, a_acc: float, a_dec: float) -> np.ndarray:
    """Speeds (m/s) at the samples: within ``vmax``, reached from ``speed0`` at acceleration ``a_acc``
    and brought to rest at the end at deceleration ``a_dec`` (m/s^2) over the sample spacings ``ds`` (m).

    A forward and a backward pass (the recurrences are sequential): ``v[i+1] = min(vmax[i+1],
    sqrt(v[i]**2 + 2 a ds[i]))``, and the same backwards from rest.  They run in C
    (``speed_profile.c``, compiled once, about 10x faster on a path's 10^4-10^5 samples) with the
    floating-point operations of :func:`_speed_profile_py`, which runs without a C compiler: the
    two give the same speeds bit for bit (tested)."""
    c = _speed_profile_c()
    if c is None:
        return _speed_profile_py(vmax, ds, speed0, a_acc, a_dec)
    caps = np.ascontiguousarray(vmax, dtype=float)
    steps = np.ascontiguousarray(ds, dtype=float)
    fwd, out = np.empty(len(caps)), np.empty(len(caps))
    v0 = min(max(speed0, 0.0), float(caps[0]))
    c(caps.ctypes.data, steps.ctypes.data, len(caps), v0, 2 * a_acc, 2 * a_dec, fwd.ctypes.data, out.ctypes.data)
    return out


def _speed_profile_py(vmax: np.ndarray, ds: np.ndarray, speed0: float, a_acc: float, a_dec: float) -> np.ndarray:
    """:func:`_speed_profile` over Python floats (``prev**2`` is libm's ``pow``, as in the C code)."""
    sqrt = math.sqrt
    two_acc, two_dec = 2 * a_acc, 2 * a_dec
    caps = vmax.tolist()
    steps = ds.tolist()
    prev = min(max(speed0, 0.0), caps[0])
    fwd = [prev]
    for cap, d in zip(caps[1:], steps):
        x = sqrt(prev**2 + two_acc * d)
        prev = x if x < cap else cap  # min(cap, x)
        fwd.append(prev)
    prev = 0.0  # at rest at the end
    back = [prev]
    for cap, d in zip(reversed(fwd[:-1]), reversed(steps)):
        x = sqrt(prev**2 + two_dec * d)
        prev = x if x < cap else cap
        back.append(prev)
    return np.array(back[::-1])


@functools.cache
def _speed_profile_c() -> Any:
    """The compiled ``speed_profile.c``, loaded once per process (``None`` without a C compiler)."""
    import ctypes
    from importlib import resources

    from .codegen import compile_source

    source = resources.files(__package__).joinpath("speed_profile.c").read_text()
    so = compile_source("speed_profile", source, ("-O1", "-ffp-contract=off"))
    if so is None:
        return None
    fn = ctypes.CDLL(str(so)).speed_profile
    fn.restype = None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_long] + [ctypes.c_double] * 3
    fn.argtypes += [ctypes.c_void_p, ctypes.c_void_p]
    return fn


def plan_trajectory(
    rects: np.ndarray,
    route: list[int] | np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    vessel: Vessel,
    config: TrajectoryConfig | None = None,
    start_heading: float | None = None,
    speed0: float = 0.0,
) -> Trajectory:
    """The timed smooth path from ``start`` to ``goal`` through the boxes of a route.

    Parameters
    ----------
    rects : (n, 4) array
        Node rectangles ``[xmin, ymin, xmax, ymax]`` in m (``Policy.rects``).
    route : sequence of int
        Node ids from the node containing ``start`` to the node containing ``goal``.
    start, goal : (2,) array
        End points in m (world frame).
    vessel : Vessel
        Speed, yaw-rate and thrust limits of the timing.
    config : TrajectoryConfig, optional
        ``box_margin`` must be set (``None`` means the default 0 m here).
    start_heading : float, optional
        Heading in rad along which the path leaves ``start``.
    speed0 : float, optional
        Speed in m/s at ``start``.

    Returns
    -------
    Trajectory

    Raises
    ------
    PlanningError
        No path through the boxes.
    """
    cfg = config or TrajectoryConfig()
    cfg.validate()
    ids = np.asarray(route, dtype=np.int64)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    boxes = shrink_boxes(np.asarray(rects, dtype=float)[ids], cfg.box_margin or 0.0, start, goal)
    path = bezier_path(boxes, ids, start, goal, cfg, start_heading)
    return time_parameterise(path, vessel, cfg, speed0)
