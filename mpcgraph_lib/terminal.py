"""Terminal ingredients of the quasi-infinite-horizon NMPC (Chen & Allgöwer 1998; paper eqs. 7-12).

For the error state ``x~ = [x_e, y_e, psi_e, u, v, r]`` in the target frame (position and
heading error in m, m, rad; body velocities in m/s, m/s, rad/s), the vessel at rest is an
equilibrium.  With its continuous-time Jacobian linearisation ``(A, B)``:

* ``K`` from :func:`control.lqr` (continuous, as the Chen–Allgöwer construction is), in
  the convention ``F = K x~`` so that ``A_K = A + B K`` is Hurwitz;
* ``kappa`` in ``[0, -lambda_max(A_K))`` (9), here ``kappa_frac * (-lambda_max)``;
* ``P`` from the Lyapunov equation (8),
  ``(A_K + kappa I)^T P + P (A_K + kappa I) = -(Q + K^T R K)``, with :func:`control.lyap`;
* ``alpha_1``: the largest level with ``K x~`` inside the thrust bounds and ``u, r`` inside
  their bounds on all of ``Omega = {x~ : x~^T P x~ <= alpha}`` (10) (closed form for an
  ellipsoid and a half-space: ``alpha <= b^2 / (c^T P^{-1} c)``);
* ``alpha``: the largest level ``<= alpha_1`` on which
  ``x~^T P phi(x~) <= kappa x~^T P x~`` with ``phi(x~) = f(x~, K x~) - A_K x~`` (12), found by
  bisection over a deterministic sample of ``Omega`` (``n_directions`` unit directions on
  ``n_shells`` ellipsoidal shells), then checked by a local maximisation of the condition's
  gap on the boundary shell started from the worst sampled directions (a sample of a few
  thousand directions in six dimensions misses the thin cone of violating directions: the
  level then depended on the seed and overstated the region), lowered along every violating
  direction found, and shrunk by ``safety`` so the condition holds with a margin.

A vessel whose linearisation fails the PBH test for an eigenvalue with non-negative real part
(the differential-thrust USV: rank [A - 0 I, B] = 5 < 6) has no such ingredients:
:func:`terminal_ingredients` raises :class:`NoTerminalIngredients`, as the paper reports.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MpcGraphError
from .files import to_jsonable, write_json_atomic
from .resources import cache_dir
from .vessels import Vessel, casadi_dynamics, state_derivative

__all__ = [
    "TerminalIngredients",
    "NoTerminalIngredients",
    "terminal_ingredients",
    "terminal_for",
    "linearize",
    "pbh_uncontrollable_modes",
    "is_stabilizable",
    "is_controllable",
    "ca_condition",
    "condition_along_rays",
    "decay_and_cost",
    "ellipsoid_points",
    "on_level",
]


class NoTerminalIngredients(MpcGraphError):
    """The linearisation at rest is not stabilizable, so no LQR terminal cost or region exists."""


@dataclass(frozen=True)
class TerminalIngredients:
    """Terminal cost and region of the quasi-infinite-horizon NMPC.

    Attributes
    ----------
    A : (6, 6) ndarray
        Continuous-time state Jacobian at rest (1/s).
    B : (6, m) ndarray
        Input Jacobian at rest (state units per N s).
    Q : (6, 6) ndarray
        Stage state weight.
    R : (m, m) ndarray
        Stage input weight (1/N^2).
    K : (m, 6) ndarray
        Terminal feedback ``F = K x~`` (N per state unit).
    eig_AK : (6,) complex ndarray
        Eigenvalues of ``A + B K`` (1/s).
    kappa : float
        Decay margin of (8)-(9) in 1/s.
    P : (6, 6) ndarray
        Terminal weight, solution of the Lyapunov equation (8).
    alpha_1 : float
        Largest level on which the linear feedback respects input and state bounds.
    alpha : float
        Terminal region level of (10): ``Omega_alpha = {x~ : x~^T P x~ <= alpha}``.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    eig_AK: np.ndarray
    kappa: float
    P: np.ndarray
    alpha_1: float
    alpha: float

    def to_dict(self) -> dict[str, Any]:
        """The ``terminal --json`` document of the design."""
        return {
            "exists": True,
            "time_domain": "continuous",
            "state_order": ["x", "y", "psi", "u", "v", "r"],
            "frame": "target frame (error state), vessel at rest",
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "Q": self.Q.tolist(),
            "R": self.R.tolist(),
            "K": self.K.tolist(),
            "convention": "F = K x, A_K = A + B K",
            "eig_AK": [[float(e.real), float(e.imag)] for e in self.eig_AK],
            "kappa": self.kappa,
            "P": self.P.tolist(),
            "alpha_1": self.alpha_1,
            "alpha": self.alpha,
        }


def linearize(vessel: Vessel) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time Jacobians ``(A, B)`` of the vessel at rest (state 0, thrust 0).

    The error dynamics in a fixed target frame have the same form as the world-frame model
    (the heading error replaces the heading), so this is also the target-frame linearisation.

    Parameters
    ----------
    vessel : Vessel

    Returns
    -------
    A : (6, 6) ndarray
    B : (6, m) ndarray
    """
    import casadi as ca

    x = ca.SX.sym("x", 6)
    F = ca.SX.sym("F", vessel.n_thrusters)
    f = casadi_dynamics(vessel)(x, F)
    jac = ca.Function("linearization", [x, F], [ca.jacobian(f, x), ca.jacobian(f, F)])
    A, B = jac(np.zeros(6), np.zeros(vessel.n_thrusters))
    return np.array(A), np.array(B)


def pbh_uncontrollable_modes(A: np.ndarray, B: np.ndarray, tol: float = 1e-9) -> list[complex]:
    """Eigenvalues of ``A`` at which the PBH rank test fails: rank [A - lambda I, B] < n.

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix.
    B : (n, m) ndarray
        Input matrix.
    tol : float, optional
        Relative tolerance on the smallest singular value of ``[A - lambda I, B]``.

    Returns
    -------
    list of complex
        The uncontrollable modes (empty if ``(A, B)`` is controllable).
    """
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A):
        M = np.hstack([A - lam * np.eye(n), B])
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] < tol * max(1.0, s[0]):
            bad.append(complex(lam))
    return bad


def is_controllable(A: np.ndarray, B: np.ndarray) -> bool:
    """Whether ``(A, B)`` is controllable (PBH test at every eigenvalue).

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix.
    B : (n, m) ndarray
        Input matrix.

    Returns
    -------
    bool
    """
    return not pbh_uncontrollable_modes(A, B)


def is_stabilizable(A: np.ndarray, B: np.ndarray) -> bool:
    """Whether every uncontrollable mode of ``(A, B)`` is strictly stable (continuous time).

    Parameters
    ----------
    A : (n, n) ndarray
        State matrix.
    B : (n, m) ndarray
        Input matrix.

    Returns
    -------
    bool
    """
    return all(lam.real < -1e-9 for lam in pbh_uncontrollable_modes(A, B))


#: A bound closer to the rest point than this fraction of its range (a forward-only thruster
#: with ``F_min = 0``, a speed bound of ~0) leaves no terminal region around the target.
REST_MARGIN_FRAC = 1e-6


def _rest_on_a_bound(vessel: Vessel) -> str | None:
    """The bound that the rest point (F = 0, u = r = 0) lies on or next to, as text, or None."""
    b = vessel.bounds
    for lo, hi, unit in (("F_min", "F_max", "N"), ("u_min", "u_max", "m/s"), ("r_min", "r_max", "rad/s")):
        vlo, vhi = getattr(b, lo), getattr(b, hi)
        for name, value in ((lo, vlo), (hi, vhi)):
            if abs(value) <= REST_MARGIN_FRAC * (vhi - vlo):
                return f"{name} = {value:g} {unit}"
    return None


def _alpha_1(P: np.ndarray, K: np.ndarray, vessel: Vessel) -> float:
    b = vessel.bounds
    Pinv = np.linalg.inv(P)
    rows = [(K[j], min(-b.F_min, b.F_max)) for j in range(K.shape[0])]
    e = np.eye(6)
    rows += [(e[3], min(-b.u_min, b.u_max)), (e[5], min(-b.r_min, b.r_max))]
    return float(min(lim**2 / (c @ Pinv @ c) for c, lim in rows))


def on_level(P: np.ndarray, x: np.ndarray, level: float = 1.0) -> np.ndarray:
    """Points moved along their rays from the origin onto the ellipsoid ``x^T P x = level``.

    Parameters
    ----------
    P : (n, n) ndarray
        Symmetric positive definite matrix (the terminal weight).
    x : (k, n) ndarray
        Non-zero points (error states ``[x_e, y_e, psi_e, u, v, r]`` for the terminal weight).
    level : float, optional
        Level of the ellipsoid (``alpha`` for the boundary of ``Omega_alpha``).

    Returns
    -------
    (k, n) ndarray
        ``sqrt(level) x / sqrt(x^T P x)`` row by row, in the units of ``x``.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return np.sqrt(level) * (x / np.sqrt(np.einsum("ij,jk,ik->i", x, P, x))[:, None])


def ellipsoid_points(P: np.ndarray, n: int, seed: int, level: float = 1.0, inside: bool = False) -> np.ndarray:
    """Random points on the ellipsoid ``x^T P x = level``, or inside it.

    Each point is a standard normal draw moved along its ray onto the ellipsoid
    (:func:`on_level`); the directions are those of the normal draws, not uniform over the
    surface.  This is the sample behind :func:`terminal_ingredients` (``seed`` there) and the
    rays of :func:`mpcgraph_lib.plotting.fig_terminal_region`.

    Parameters
    ----------
    P : (d, d) ndarray
        Symmetric positive definite matrix (the terminal weight).
    n : int
        Number of points.
    seed : int
        Seed of the draws: the same seed gives the same points.
    level : float, optional
        Level of the ellipsoid (``alpha`` for ``Omega_alpha``).
    inside : bool, optional
        Scale each point by ``w^(1/d)``, ``w`` uniform in ``[0, 1)`` (drawn after the
        directions): points filling the ellipsoid, with the radial law of a uniform ball.

    Returns
    -------
    (n, d) ndarray
        The points, in the units of the state (error states for the terminal weight).
    """
    rng = np.random.default_rng(seed)
    x = on_level(P, rng.standard_normal((n, P.shape[0])), level)
    if inside:
        x *= rng.random((n, 1)) ** (1.0 / P.shape[0])
    return x


def ca_condition(
    vessel: Vessel, K: np.ndarray, A_K: np.ndarray, P: np.ndarray, kappa: float, x: np.ndarray
) -> np.ndarray:
    """Left minus right side of the Chen–Allgöwer condition at points ``x``.

    Parameters
    ----------
    vessel : Vessel
        The vessel model (its nonlinear dynamics ``f``).
    K : (m, 6) ndarray
        Terminal feedback ``F = K x``.
    A_K : (6, 6) ndarray
        Closed-loop Jacobian ``A + B K``.
    P : (6, 6) ndarray
        Terminal weight.
    kappa : float
        Decay margin in 1/s.
    x : (n, 6) ndarray
        Error states ``[x_e, y_e, psi_e, u, v, r]``.

    Returns
    -------
    (n,) ndarray
        ``x^T P phi(x) - kappa x^T P x`` with ``phi(x) = f(x, K x) - A_K x``; the condition
        holds where the value is ``<= 0``.
    """
    F = x @ K.T
    phi = state_derivative(vessel, x, F) - x @ A_K.T
    return np.einsum("ij,jk,ik->i", x, P, phi) - kappa * np.einsum("ij,jk,ik->i", x, P, x)


def condition_along_rays(vessel: Vessel, ti: TerminalIngredients, directions: np.ndarray, levels: Any) -> np.ndarray:
    """The Chen–Allgöwer condition (12) along rays, normalised by the level.

    Parameters
    ----------
    vessel : Vessel
        The vessel model (its nonlinear dynamics).
    ti : TerminalIngredients
        ``A``, ``B``, ``K``, ``P``, ``kappa``.
    directions : (k, 6) ndarray
        Ray directions with ``d^T P d = 1`` (:func:`ellipsoid_points`, :func:`on_level`), error
        states ``[x_e, y_e, psi_e, u, v, r]``.
    levels : (L,) array_like
        Levels ``c = x^T P x`` (positive).

    Returns
    -------
    (L, k) ndarray
        ``g(sqrt(c) d) / c`` in 1/s, with ``g`` the value of :func:`ca_condition`; the condition
        holds where it is ``<= 0`` and tends to ``-kappa`` as ``c -> 0``.
    """
    A_K = ti.A + ti.B @ ti.K
    return np.array(
        [ca_condition(vessel, ti.K, A_K, ti.P, float(ti.kappa), math.sqrt(c) * directions) / c for c in levels]
    )


def decay_and_cost(
    t: np.ndarray, X: np.ndarray, F: np.ndarray, ti: TerminalIngredients
) -> tuple[np.ndarray, np.ndarray]:
    """``x~^T P x~`` along trajectories, and the stage cost they accumulate (the two sides of eq. 12).

    Parameters
    ----------
    t : (n,) ndarray
        Times in s (uniform or not).
    X : (k, n, 6) ndarray
        ``k`` trajectories of the error state ``[x_e, y_e, psi_e, u, v, r]`` (m, m, rad, m/s,
        m/s, rad/s).
    F : (k, n, m) ndarray
        The forces along them in N.
    ti : TerminalIngredients
        ``P``, ``Q``, ``R``.

    Returns
    -------
    V : (k, n) ndarray
        ``x~^T P x~`` at every time.
    J : (k,) ndarray
        ``int (x~^T Q x~ + F^T R F) dt`` over ``[t_0, t_end]`` (trapezoid rule); eq. (12) bounds
        it by ``V[:, 0]``.
    """
    V = np.einsum("knj,jl,knl->kn", X, ti.P, X)
    stage = np.einsum("knj,jl,knl->kn", X, ti.Q, X) + np.einsum("knj,jl,knl->kn", F, ti.R, F)
    J = np.sum(0.5 * (stage[:, 1:] + stage[:, :-1]) * np.diff(t)[None, :], axis=1)
    return V, J


def _worst_on_shell(gap: Any, P: np.ndarray, level: float, starts: np.ndarray) -> np.ndarray:
    """Local maximiser of ``gap`` on the shell ``x^T P x = level``, from each start (BFGS); the best one.

    The random sample of directions is sparse in six dimensions, so the violating directions,
    a thin cone, can fall between its points; a local search from the worst sampled points
    finds them.
    """
    from scipy.optimize import minimize

    L = np.linalg.cholesky(np.linalg.inv(P))  # x = sqrt(level) L w / |w| has x^T P x = level
    L_inv = np.linalg.inv(L)

    def point(w: np.ndarray) -> np.ndarray:
        return np.sqrt(level) * (L @ w) / np.linalg.norm(w)

    def objective(w: np.ndarray) -> float:
        return -float(gap(point(w)[None, :])[0]) / level

    best, best_val = starts[0], -np.inf
    for x0 in starts:
        res = minimize(objective, L_inv @ x0, method="BFGS", options={"maxiter": 200})
        if -res.fun > best_val:
            best, best_val = point(res.x), -res.fun
    return best


def terminal_ingredients(
    vessel: Vessel,
    Q: Any,
    R: Any,
    kappa_frac: float = 0.5,
    n_directions: int = 4000,
    n_shells: int = 25,
    safety: float = 0.9,
    seed: int = 0,
    n_refine_starts: int = 8,
    n_refine_rounds: int = 10,
    cache: bool = True,
) -> TerminalIngredients:
    """LQR gain, Lyapunov terminal weight and terminal region of a vessel.

    Parameters
    ----------
    vessel : Vessel
    Q : (6,) or (6, 6) array_like
        Stage weight of the error state ``[x_e, y_e, psi_e, u, v, r]`` (diagonal if 1-D).
    R : (m,) or (m, m) array_like
        Stage weight of the thruster forces in 1/N^2 (diagonal if 1-D).
    kappa_frac : float, optional
        ``kappa = kappa_frac * (-lambda_max(A_K))``, in (0, 1) so that (9) holds.
    n_directions, n_shells : int, optional
        Density of the sample of ``Omega_alpha`` used for condition (12).
    safety : float, optional
        The reported ``alpha`` is ``safety`` times the largest sampled level that passes.
    seed : int, optional
        Seed of the direction sample.
    n_refine_starts : int, optional
        The level found on the sample is then checked by a local maximisation of the condition's
        gap on the shell ``x~^T P x~ = alpha``, started from this many worst sampled directions.
    n_refine_rounds : int, optional
        Each violation found lowers the level along its direction (and ``safety`` is applied);
        at most this many rounds.
    cache : bool, optional
        Reuse the result of an earlier call with the same vessel, weights and settings: a JSON
        file in :func:`~mpcgraph_lib.resources.cache_dir`, keyed by a hash of those and of the
        code of this module and of the vessel model.  The search takes seconds; every Monte Carlo
        worker would otherwise repeat it.

    Returns
    -------
    TerminalIngredients

    Raises
    ------
    NoTerminalIngredients
        If the linearisation at rest is not stabilizable, or the rest point lies on an input
        or speed bound (``F_min = 0``, a speed bound of about 0; see :data:`REST_MARGIN_FRAC`).
    """
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
    R = np.diag(R) if np.ndim(R) == 1 else np.asarray(R, dtype=float)
    if not 0 < kappa_frac < 1:
        raise MpcGraphError(f"kappa_frac must lie in (0, 1) so that kappa < -lambda_max(A_K), got {kappa_frac!r}")
    A, B = linearize(vessel)
    bad = [lam for lam in pbh_uncontrollable_modes(A, B) if lam.real >= -1e-9]
    if bad:
        raise NoTerminalIngredients(
            f"vessel {vessel.name!r}: linearisation at rest is not stabilizable "
            f"(PBH rank test fails at eigenvalue {bad[0].real:.3g}{bad[0].imag:+.3g}j), "
            "so no LQR terminal cost or terminal region exists"
        )
    on_bound = _rest_on_a_bound(vessel)
    if on_bound is not None:
        raise NoTerminalIngredients(
            f"vessel {vessel.name!r}: the rest point lies on the bound {on_bound} (a forward-only "
            "thruster or a zero speed bound), so no terminal region around the target exists"
        )
    settings = dict(
        kappa_frac=kappa_frac,
        n_directions=n_directions,
        n_shells=n_shells,
        safety=safety,
        seed=seed,
        n_refine_starts=n_refine_starts,
        n_refine_rounds=n_refine_rounds,
    )
    path = _cache_path(vessel, Q, R, settings) if cache else None
    if path is not None and path.exists():
        try:
            return _from_cache(json.loads(path.read_text()), Q, R)
        except (OSError, ValueError, KeyError, TypeError):
            pass  # unreadable: compute again and overwrite
    result = _compute(vessel, Q, R, A, B, **settings)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json_atomic(path, result.to_dict())
        except OSError:
            pass  # a read-only cache only costs time
    return result


def _cache_path(vessel: Vessel, Q: np.ndarray, R: np.ndarray, settings: dict[str, Any]) -> Path:
    """Cache file of one terminal-ingredients computation, keyed by everything it depends on."""
    from . import vessels as vessels_module

    code = Path(__file__).read_bytes() + Path(vessels_module.__file__).read_bytes()
    doc = {
        "vessel": to_jsonable(asdict(vessel)),
        "Q": Q.tolist(),
        "R": R.tolist(),
        "settings": settings,
        "numpy": np.__version__,
    }
    key = hashlib.sha1(code + json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]
    return cache_dir() / f"terminal_{vessel.name}_{key}.json"


def _from_cache(doc: dict[str, Any], Q: np.ndarray, R: np.ndarray) -> TerminalIngredients:
    arr = lambda k: np.array(doc[k], dtype=float)  # noqa: E731
    eig = np.array([complex(re, im) for re, im in doc["eig_AK"]])
    return TerminalIngredients(
        A=arr("A"),
        B=arr("B"),
        Q=Q,
        R=R,
        K=arr("K"),
        eig_AK=eig,
        kappa=float(doc["kappa"]),
        P=arr("P"),
        alpha_1=float(doc["alpha_1"]),
        alpha=float(doc["alpha"]),
    )


def _compute(
    vessel: Vessel,
    Q: np.ndarray,
    R: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    kappa_frac: float,
    n_directions: int,
    n_shells: int,
    safety: float,
    seed: int,
    n_refine_starts: int,
    n_refine_rounds: int,
) -> TerminalIngredients:
    import control

    K_lqr, _, _ = control.lqr(A, B, Q, R)
    K = -np.asarray(K_lqr)
    A_K = A + B @ K
    eig = np.linalg.eigvals(A_K)
    lam_max = float(np.max(eig.real))
    kappa = kappa_frac * (-lam_max)
    Qs = Q + K.T @ R @ K
    Qs = 0.5 * (Qs + Qs.T)
    P = np.asarray(control.lyap((A_K + kappa * np.eye(6)).T, Qs))
    P = 0.5 * (P + P.T)
    a1 = _alpha_1(P, K, vessel)
    radii = np.linspace(1.0 / n_shells, 1.0, n_shells)  # the same directions on shells x^T P x in (0, 1]
    unit = (radii[:, None, None] * ellipsoid_points(P, n_directions, seed)[None, :, :]).reshape(-1, P.shape[0])

    def gap(x: np.ndarray) -> np.ndarray:
        return ca_condition(vessel, K, A_K, P, kappa, x)

    def ok(level: float) -> bool:
        return bool(np.all(gap(np.sqrt(level) * unit) <= 0.0))

    if ok(a1):
        level, shrink = a1, 1.0
    else:
        lo, hi = 0.0, a1
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        level, shrink = lo, safety
    # polish: search locally for violations the sample missed, and lower the level along each
    # violating direction found until the condition holds there too
    shell = unit[-n_directions:]  # the directions, x^T P x = 1
    for _ in range(n_refine_rounds):
        values = gap(np.sqrt(level) * shell)
        starts = np.sqrt(level) * shell[np.argsort(values)[-n_refine_starts:]]
        x_worst = _worst_on_shell(gap, P, level, starts)
        if gap(x_worst[None, :])[0] <= 0.0:
            break
        d = x_worst / np.sqrt(level)
        lo, hi = 0.0, level
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gap(np.sqrt(mid) * d[None, :])[0] <= 0.0 else (lo, mid)
        level, shrink = lo, safety
        shell = np.vstack([shell, d])
    alpha = shrink * level
    return TerminalIngredients(A=A, B=B, Q=Q, R=R, K=K, eig_AK=eig, kappa=kappa, P=P, alpha_1=a1, alpha=alpha)


def terminal_for(vessel: Vessel, config: Any) -> tuple[TerminalIngredients | None, str]:
    """The terminal ingredients an NMPC's settings ask for, or why there are none.

    Parameters
    ----------
    vessel : Vessel
        The vessel.
    config : MPCConfig
        The NMPC's settings: ``terminal`` (``"lqr"``: :func:`terminal_ingredients` of its
        weights ``Q`` and ``R``, see :meth:`~mpcgraph_lib.ocp.MPCConfig.weights`).

    Returns
    -------
    terminal : TerminalIngredients or None
        ``None`` when the settings ask for none (``"scaled-q"``) or the vessel has none.
    reason : str
        Why there are none (empty when there are).
    """
    if config.terminal != "lqr":
        return None, f"terminal = {config.terminal!r} in the MPC configuration"
    Q, R = config.weights(vessel)
    try:
        return terminal_ingredients(vessel, Q, R), ""
    except NoTerminalIngredients as exc:
        return None, str(exc)
