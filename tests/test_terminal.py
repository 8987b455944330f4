"""Terminal ingredients (Chen & Allgöwer 1998; paper eqs. 7-12) of the fully actuated vessel."""

from __future__ import annotations

import numpy as np
import pytest

from mpcgraph_lib import terminal, vessels
from mpcgraph_lib.errors import MpcGraphError

Q = np.diag([1.0, 1.0, 1.0, 0.1, 0.1, 0.1])
FRESH_SEED = 20231  # differs from the seed terminal_ingredients samples with (0)


@pytest.fixture(scope="module")
def full(vessel):
    return vessel("fully-actuated")


@pytest.fixture(scope="module")
def ti(full):
    """Terminal ingredients, computed once (about a second or more), never read from the cache."""
    return terminal.terminal_ingredients(full, Q, 0.01 * np.eye(full.n_thrusters), cache=False)


def test_cache_returns_the_computed_result(ti, full, tmp_path, monkeypatch):
    """A cached result is bit-identical to the computation; a corrupt cache file is recomputed."""
    monkeypatch.setenv("MPCGRAPH_CACHE", str(tmp_path))
    R = 0.01 * np.eye(full.n_thrusters)
    first = terminal.terminal_ingredients(full, Q, R)
    files = list(tmp_path.glob("terminal_*.json"))
    assert len(files) == 1
    for corrupt in (None, "{not json", '{"A": 1}'):
        if corrupt is not None:
            files[0].write_text(corrupt)
        again = terminal.terminal_ingredients(full, Q, R)
        for name in ("A", "B", "Q", "R", "K", "eig_AK", "P"):
            np.testing.assert_array_equal(getattr(again, name), getattr(ti, name))
            np.testing.assert_array_equal(getattr(first, name), getattr(ti, name))
        assert (again.kappa, again.alpha_1, again.alpha) == (ti.kappa, ti.alpha_1, ti.alpha)
    # other weights are another computation, with another cache file
    terminal.terminal_ingredients(full, 2 * Q, R)
    assert len(list(tmp_path.glob("terminal_*.json"))) == 2


def in_ellipsoid(P: np.ndarray, level: float, n: int, seed: int, boundary: bool) -> np.ndarray:
    """``n`` points with x^T P x = level (boundary) or uniform in {x^T P x <= level}."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, P.shape[0]))
    z /= np.linalg.norm(z, axis=1, keepdims=True)  # uniform on the unit sphere
    if not boundary:
        z *= rng.random((n, 1)) ** (1.0 / P.shape[0])  # uniform in the unit ball
    L = np.linalg.cholesky(np.linalg.inv(P))  # x = sqrt(level) L z: x^T P x = level |z|^2
    return np.sqrt(level) * z @ L.T


def test_ellipsoid_points_lie_on_or_fill_the_level(ti):
    d = ti.P.shape[0]
    edge = terminal.ellipsoid_points(ti.P, 4000, FRESH_SEED, level=ti.alpha)
    np.testing.assert_allclose(np.einsum("ij,jk,ik->i", edge, ti.P, edge), ti.alpha, rtol=1e-12)
    inside = terminal.ellipsoid_points(ti.P, 4000, FRESH_SEED, level=ti.alpha, inside=True)
    q = np.einsum("ij,jk,ik->i", inside, ti.P, inside) / ti.alpha
    assert np.all(q <= 1.0 + 1e-12)
    # the radial law of a uniform ball: P(|x|_P^2 <= c alpha) = c^(d/2); at c = 1/4 that is 2^-d
    assert abs(np.mean(q <= 0.25) - 0.5**d) < 0.01
    # the same seed gives the same points, along the same rays as the boundary points
    np.testing.assert_array_equal(terminal.ellipsoid_points(ti.P, 4000, FRESH_SEED, level=ti.alpha), edge)
    np.testing.assert_allclose(terminal.on_level(ti.P, inside, ti.alpha), edge, rtol=1e-12)


def test_shapes_and_weights(ti, full):
    m = full.n_thrusters
    assert ti.A.shape == (6, 6) and ti.B.shape == (6, m) and ti.K.shape == (m, 6)
    np.testing.assert_array_equal(ti.Q, Q)
    np.testing.assert_array_equal(ti.R, 0.01 * np.eye(m))
    A, B = terminal.linearize(full)
    np.testing.assert_array_equal(ti.A, A)
    np.testing.assert_array_equal(ti.B, B)


def test_P_solves_the_lyapunov_equation_8(ti):
    A_K = ti.A + ti.B @ ti.K
    Ak = A_K + ti.kappa * np.eye(6)
    Qstar = ti.Q + ti.K.T @ ti.R @ ti.K
    residual = Ak.T @ ti.P + ti.P @ Ak + Qstar
    assert np.max(np.abs(residual)) <= 1e-9 * max(1.0, np.max(np.abs(ti.P)) * np.max(np.abs(Ak)))


def test_P_symmetric_positive_definite(ti):
    np.testing.assert_allclose(ti.P, ti.P.T, rtol=0, atol=1e-12 * np.abs(ti.P).max())
    assert np.min(np.linalg.eigvalsh(ti.P)) > 0
    np.linalg.cholesky(ti.P)


def test_closed_loop_is_hurwitz_and_kappa_admissible(ti):
    A_K = ti.A + ti.B @ ti.K
    eig = np.linalg.eigvals(A_K)
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(ti.eig_AK), rtol=1e-9, atol=1e-12)
    lam_max = float(np.max(eig.real))
    assert lam_max < 0
    assert 0 < ti.kappa < -lam_max  # eq. (9)


def test_K_is_the_lqr_gain(ti):
    """K = -R^-1 B^T X with X the stabilizing solution of the continuous Riccati equation."""
    from scipy.linalg import solve_continuous_are

    X = solve_continuous_are(ti.A, ti.B, ti.Q, ti.R)
    np.testing.assert_allclose(ti.K, -np.linalg.solve(ti.R, ti.B.T @ X), rtol=1e-6, atol=1e-8)


def test_linear_feedback_respects_bounds_on_omega_alpha1(ti, full):
    b = full.bounds
    x = in_ellipsoid(ti.P, ti.alpha_1, 20_000, FRESH_SEED, boundary=True)
    np.testing.assert_allclose(np.einsum("ij,jk,ik->i", x, ti.P, x), ti.alpha_1, rtol=1e-9)
    F = x @ ti.K.T
    tol = 1e-9 * max(abs(b.F_min), abs(b.F_max))
    assert np.all(F >= b.F_min - tol) and np.all(F <= b.F_max + tol)
    assert np.all(x[:, 3] >= b.u_min - 1e-12) and np.all(x[:, 3] <= b.u_max + 1e-12)
    assert np.all(x[:, 5] >= b.r_min - 1e-12) and np.all(x[:, 5] <= b.r_max + 1e-12)


def test_alpha1_is_the_largest_such_level(ti, full):
    """At level alpha_1 some bound is active: the maximiser of c^T x on the ellipsoid reaches its limit."""
    b = full.bounds
    Pinv = np.linalg.inv(ti.P)
    rows = [(ti.K[j], min(-b.F_min, b.F_max)) for j in range(full.n_thrusters)]
    rows += [(np.eye(6)[3], min(-b.u_min, b.u_max)), (np.eye(6)[5], min(-b.r_min, b.r_max))]
    reach = []
    for c, lim in rows:
        x_star = np.sqrt(ti.alpha_1) * Pinv @ c / np.sqrt(c @ Pinv @ c)  # argmax of c^T x on x^T P x = alpha_1
        assert np.isclose(x_star @ ti.P @ x_star, ti.alpha_1)
        reach.append(c @ x_star / lim)
    assert max(reach) == pytest.approx(1.0, rel=1e-9)
    assert all(r <= 1 + 1e-9 for r in reach)


def test_alpha_within_alpha1(ti):
    assert 0 < ti.alpha <= ti.alpha_1


def chen_allgower_gap(vessel, ti, x: np.ndarray) -> np.ndarray:
    """x^T P phi(x) - kappa x^T P x with phi(x) = f(x, K x) - A_K x, evaluated here with CasADi."""
    f = vessels.casadi_dynamics(vessel).map(len(x))
    A_K = ti.A + ti.B @ ti.K
    fx = np.array(f(x.T, ti.K @ x.T)).T  # one column per point
    phi = fx - x @ A_K.T
    return np.einsum("ij,jk,ik->i", x, ti.P, phi) - ti.kappa * np.einsum("ij,jk,ik->i", x, ti.P, x)


def test_chen_allgower_condition_on_fresh_samples(ti, full):
    inside = in_ellipsoid(ti.P, ti.alpha, 20_000, FRESH_SEED + 1, boundary=False)
    edge = in_ellipsoid(ti.P, ti.alpha, 20_000, FRESH_SEED + 2, boundary=True)
    x = np.vstack([inside, edge])
    gap = chen_allgower_gap(full, ti, x)
    assert np.all(gap <= 0), float(gap.max())
    # and the library's own evaluation agrees with the independent one
    A_K = ti.A + ti.B @ ti.K
    np.testing.assert_allclose(
        terminal.ca_condition(full, ti.K, A_K, ti.P, ti.kappa, x), gap, rtol=1e-9, atol=1e-12 * ti.alpha
    )


@pytest.mark.parametrize("seed", [1, 2])
def test_alpha_does_not_depend_on_the_sample(seed, ti, full):
    """A coarse sample with another seed finds the same terminal level: the local search, not the luck
    of the draw, decides where condition (12) first fails (it used to vary 0.06-0.12 with the seed)."""
    coarse = terminal.terminal_ingredients(
        full, Q, 0.01 * np.eye(full.n_thrusters), n_directions=300, n_shells=5, seed=seed
    )
    np.testing.assert_array_equal(coarse.P, ti.P)
    assert coarse.alpha == pytest.approx(ti.alpha, rel=1e-2)


def test_closed_loop_decays_inside_omega_alpha(ti, full):
    """Consequence of (8) and (12): V = x^T P x decreases along f(x, K x) from points of Omega_alpha."""

    def f(x, F):
        return vessels.state_derivative(full, x, F)

    x = in_ellipsoid(ti.P, ti.alpha, 30, FRESH_SEED + 3, boundary=True)
    for _ in range(50):
        x_new = vessels.rk4_step(f, x, x @ ti.K.T, 0.05)
        V, V_new = np.einsum("ij,jk,ik->i", x, ti.P, x), np.einsum("ij,jk,ik->i", x_new, ti.P, x_new)
        assert np.all(V_new < V)
        x = x_new


def test_differential_vessel_has_no_terminal_ingredients(vessel):
    v = vessel("differential")
    with pytest.raises(terminal.NoTerminalIngredients, match="not stabilizable") as info:
        terminal.terminal_ingredients(v, Q, 0.01 * np.eye(v.n_thrusters))
    assert isinstance(info.value, MpcGraphError)
    assert "differential" in str(info.value)


@pytest.mark.parametrize("kappa_frac", [0.0, 1.0, -0.5, 2.0])
def test_kappa_fraction_out_of_range(kappa_frac, full):
    with pytest.raises(MpcGraphError, match="kappa_frac"):
        terminal.terminal_ingredients(full, Q, 0.01 * np.ones(full.n_thrusters), kappa_frac=kappa_frac)


def test_to_dict_has_the_design_fields(ti):
    doc = ti.to_dict()
    assert doc["exists"] is True
    assert doc["time_domain"] == "continuous"
    assert doc["state_order"] == ["x", "y", "psi", "u", "v", "r"]
    for key in ("A", "B", "Q", "R", "K", "eig_AK", "kappa", "P", "alpha_1", "alpha"):
        assert key in doc
    np.testing.assert_array_equal(doc["K"], ti.K)
    import json

    json.dumps(doc, allow_nan=False)


def test_decay_and_cost_of_a_held_state(ti, full):
    """At a held state the cost accumulates linearly, on a non-uniform time grid too."""
    x = terminal.ellipsoid_points(ti.P, 3, FRESH_SEED + 4, level=ti.alpha)
    t = np.array([0.0, 0.1, 0.5, 2.0])
    X = np.repeat(x[:, None, :], len(t), axis=1)
    F = X @ ti.K.T
    V, J = terminal.decay_and_cost(t, X, F, ti)
    np.testing.assert_allclose(V, ti.alpha, rtol=1e-12)
    stage = np.einsum("ij,jk,ik->i", x, ti.Q, x) + np.einsum("ij,jk,ik->i", F[:, 0], ti.R, F[:, 0])
    np.testing.assert_allclose(J, stage * t[-1], rtol=1e-12)
