"""Vessel models: one set of equations for numpy and CasADi, physical properties, vessel files."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from cases import BUILTIN_VESSELS
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mpcgraph_lib import terminal, vessels
from mpcgraph_lib.cli import main
from mpcgraph_lib.errors import VesselError
from mpcgraph_lib.resources import data_dir

FULL = "fully-actuated"
DIFF = "differential"


@pytest.fixture(scope="module")
def ca_dynamics(vessel):
    """CasADi dynamics of each built-in vessel, built once."""
    return {name: vessels.casadi_dynamics(vessel(name)) for name in BUILTIN_VESSELS}


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


states = st.tuples(
    finite(-100, 100), finite(-100, 100), finite(-10, 10), finite(-3, 3), finite(-3, 3), finite(-3, 3)
).map(np.array)


def coriolis(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) of Fossen's 3-DOF m2c written out from the total inertia (independent of the library)."""
    u, v, r = nu
    c13 = -M[1, 1] * v - 0.5 * (M[1, 2] + M[2, 1]) * r
    c23 = M[0, 0] * u
    return np.array([[0.0, 0.0, c13], [0.0, 0.0, c23], [-c13, -c23, 0.0]])


def kinetic_energy(v: vessels.Vessel, x: np.ndarray) -> np.ndarray:
    nu = np.asarray(x)[..., 3:]
    return 0.5 * np.einsum("...i,ij,...j->...", nu, v.M, nu)


# ---------------------------------------------------------------------------------------
# the equations


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
@given(x=states, data=st.data())
def test_numpy_and_casadi_dynamics_agree(name, x, data, vessel, ca_dynamics):
    v = vessel(name)
    b = v.bounds
    F = np.array(data.draw(st.lists(finite(2 * b.F_min, 2 * b.F_max), min_size=v.n_thrusters, max_size=v.n_thrusters)))
    num = vessels.state_derivative(v, x, F)
    sym = np.array(ca_dynamics[name](x, F)).ravel()
    assert num.shape == (6,)
    np.testing.assert_allclose(num, sym, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_numpy_dynamics_broadcast_over_leading_axes(name, vessel):
    v = vessel(name)
    rng = np.random.default_rng(7)
    X = rng.uniform(-2, 2, size=(5, 3, 6))
    F = rng.uniform(v.bounds.F_min, v.bounds.F_max, size=(5, 3, v.n_thrusters))
    batched = vessels.state_derivative(v, X, F)
    assert batched.shape == (5, 3, 6)
    for i in range(5):
        for j in range(3):
            np.testing.assert_allclose(batched[i, j], vessels.state_derivative(v, X[i, j], F[i, j]), rtol=1e-13)


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
@given(x=states, data=st.data())
def test_dynamics_match_the_matrix_form_of_eq2(name, x, data, vessel):
    """M nu_dot + C(nu) nu + D(nu) nu = T F and eta_dot = J(psi) nu, built from the public matrices."""
    v = vessel(name)
    F = np.array(data.draw(st.lists(finite(-30, 30), min_size=v.n_thrusters, max_size=v.n_thrusters)))
    xd = vessels.state_derivative(v, x, F)
    psi, nu = x[2], x[3:]
    J = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(xd[:3], J @ nu, rtol=1e-12, atol=1e-12)
    D = v.D_linear + np.diag(v.D_quadratic * np.abs(nu))
    lhs = v.M @ xd[3:] + coriolis(v.M, nu) @ nu + D @ nu
    np.testing.assert_allclose(lhs, v.T @ F, rtol=1e-9, atol=1e-9 * (1 + np.abs(v.T @ F).max()))


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_inertia_matrix_is_symmetric_positive_definite(name, vessel):
    M = vessel(name).M
    assert M.shape == (3, 3)
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    np.linalg.cholesky(M)  # raises unless positive definite


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_rest_is_an_equilibrium(name, vessel):
    v = vessel(name)
    x = np.array([3.0, -2.0, 0.7, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(vessels.state_derivative(v, x, np.zeros(v.n_thrusters)), np.zeros(6))


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_discrete_step_is_one_model_in_numpy_and_casadi(name, vessel):
    """The discrete-time model of the plant and the NMPC: numpy (batched) and CasADi give the same step."""
    import casadi as ca

    v = vessel(name)
    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, size=(20, 6))
    F = rng.uniform(v.bounds.F_min, v.bounds.F_max, size=(20, v.n_thrusters))
    xs, Fs = ca.SX.sym("x", 6), ca.SX.sym("F", v.n_thrusters)
    step = ca.Function("step", [xs, Fs], [vessels.discrete_step(v, xs, Fs, 0.1, 10, vessels.CASADI)])
    num = vessels.discrete_step(v, X, F, 0.1, 10)
    assert num.shape == (20, 6)
    for k in range(len(X)):
        np.testing.assert_allclose(num[k], np.array(step(X[k], F[k])).ravel(), rtol=1e-12, atol=1e-12)


@given(x=states, ref=arrays(float, 2, elements=finite(-100, 100)), heading=finite(-10, 10))
def test_error_state_is_the_target_frame_error(x, ref, heading):
    """The error state rotates the position error into the target frame (same length), the heading
    error is psi - psi_t (wrapped into [-pi, pi) on request) and the body velocities pass through;
    numpy and CasADi agree."""
    import casadi as ca

    e = vessels.error_state(x, ref, heading, wrap=True)
    np.testing.assert_allclose(np.hypot(e[0], e[1]), np.hypot(*(x[:2] - ref)), rtol=1e-12, atol=1e-9)
    assert -np.pi <= e[2] < np.pi
    np.testing.assert_allclose(
        [np.cos(e[2]), np.sin(e[2])], [np.cos(x[2] - heading), np.sin(x[2] - heading)], atol=1e-9
    )
    np.testing.assert_array_equal(e[3:], x[3:])
    # the target frame's +x axis points along psi_t
    c, s = np.cos(heading), np.sin(heading)
    np.testing.assert_allclose(e[0], c * (x[0] - ref[0]) + s * (x[1] - ref[1]), rtol=1e-12, atol=1e-9)
    xs, rs, hs = ca.SX.sym("x", 6), ca.SX.sym("r", 2), ca.SX.sym("h")
    f = ca.Function("e", [xs, rs, hs], [vessels.error_state(xs, rs, hs, vessels.CASADI)])
    np.testing.assert_allclose(
        np.array(f(x, ref, heading)).ravel(), vessels.error_state(x, ref, heading), rtol=1e-12, atol=1e-9
    )


# ---------------------------------------------------------------------------------------
# linearisation, controllability


def controllability_rank(A: np.ndarray, B: np.ndarray) -> int:
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    return int(np.linalg.matrix_rank(np.hstack(blocks)))


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_linearisation_matches_finite_differences(name, vessel):
    v = vessel(name)
    A, B = terminal.linearize(v)
    assert A.shape == (6, 6) and B.shape == (6, v.n_thrusters)
    h = 1e-7  # |v| v terms have a central-difference error of O(h) at rest
    x0, F0 = np.zeros(6), np.zeros(v.n_thrusters)
    A_fd = np.column_stack(
        [
            (vessels.state_derivative(v, x0 + h * e, F0) - vessels.state_derivative(v, x0 - h * e, F0)) / (2 * h)
            for e in np.eye(6)
        ]
    )
    B_fd = np.column_stack(
        [
            (vessels.state_derivative(v, x0, F0 + h * e) - vessels.state_derivative(v, x0, F0 - h * e)) / (2 * h)
            for e in np.eye(v.n_thrusters)
        ]
    )
    np.testing.assert_allclose(A, A_fd, atol=1e-6)
    np.testing.assert_allclose(B, B_fd, atol=1e-6)


def test_fully_actuated_linearisation_is_controllable(vessel):
    A, B = terminal.linearize(vessel(FULL))
    assert terminal.is_controllable(A, B)
    assert terminal.is_stabilizable(A, B)
    assert terminal.pbh_uncontrollable_modes(A, B) == []
    assert controllability_rank(A, B) == 6


def test_differential_linearisation_is_not_stabilizable(vessel):
    A, B = terminal.linearize(vessel(DIFF))
    assert not terminal.is_controllable(A, B)
    assert not terminal.is_stabilizable(A, B)
    modes = terminal.pbh_uncontrollable_modes(A, B)
    assert modes and any(abs(lam) < 1e-9 for lam in modes), modes
    # independent PBH check at lambda = 0: rank [A, B] < 6
    assert np.linalg.matrix_rank(np.hstack([A, B])) < 6
    assert controllability_rank(A, B) < 6


def test_pbh_test_on_textbook_systems():
    """Double integrator with force input: controllable; an extra unactuated integrator is not."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    assert terminal.is_controllable(A, B)
    A3 = np.block([[A, np.zeros((2, 1))], [np.zeros((1, 3))]])
    B3 = np.vstack([B, [[0.0]]])
    assert not terminal.is_stabilizable(A3, B3)
    A3s = A3.copy()
    A3s[2, 2] = -1.0  # the unactuated mode is stable
    assert not terminal.is_controllable(A3s, B3)
    assert terminal.is_stabilizable(A3s, B3)
    assert any(abs(lam + 1.0) < 1e-12 for lam in terminal.pbh_uncontrollable_modes(A3s, B3))


# ---------------------------------------------------------------------------------------
# energy: C(nu) does no work, damping dissipates (or does it?)


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
@given(nu=st.tuples(finite(-3, 3), finite(-3, 3), finite(-3, 3)).map(np.array), psi=finite(-4, 4))
def test_unforced_energy_rate_is_minus_damping_power(name, nu, psi, vessel):
    """With F = 0: d/dt (1/2 nu^T M nu) = -nu^T D(nu) nu exactly, i.e. nu^T C(nu) nu = 0."""
    v = vessel(name)
    x = np.concatenate([[1.0, 2.0, psi], nu])
    nu_dot = vessels.state_derivative(v, x, np.zeros(v.n_thrusters))[3:]
    D = v.D_linear + np.diag(v.D_quadratic * np.abs(nu))
    assert abs(nu @ coriolis(v.M, nu) @ nu) <= 1e-12 * (1 + np.abs(nu).max()) ** 3
    scale = 1 + abs(nu @ D @ nu) + np.abs(nu).max() ** 3 * 100
    assert abs(nu @ v.M @ nu_dot + nu @ D @ nu) <= 1e-11 * scale


def free_decay(v: vessels.Vessel, x0: np.ndarray, dt: float = 0.02, steps: int = 300) -> np.ndarray:
    def f(x, F):
        return vessels.state_derivative(v, x, F)

    xs = [np.asarray(x0, dtype=float)]
    F = np.zeros(v.n_thrusters)
    for _ in range(steps):
        xs.append(vessels.rk4_step(f, xs[-1], F, dt))
    return np.array(xs)


def with_diagonal_linear_damping(v: vessels.Vessel) -> vessels.Vessel:
    """The same vessel with the sway-yaw cross terms of the linear damping removed (Y_r = N_v = 0)."""
    from dataclasses import replace

    return replace(v, linear_damping={**v.linear_damping, "Y_r": 0.0, "N_v": 0.0})


@given(nu0=st.tuples(finite(-1.5, 1.5), finite(-1.0, 1.0), finite(-1.0, 1.0)).map(np.array), psi0=finite(-3.2, 3.2))
def test_free_decay_energy_non_increasing_with_dissipative_damping(nu0, psi0, vessel):
    """With a dissipative D(nu) (positive definite symmetric part) the unforced energy never grows."""
    v = with_diagonal_linear_damping(vessel(FULL))
    assert np.all(np.linalg.eigvalsh(0.5 * (v.D_linear + v.D_linear.T)) > 0)
    E = kinetic_energy(v, free_decay(v, np.concatenate([[0.0, 0.0, psi0], nu0]), steps=150))
    assert np.all(np.diff(E) <= 1e-12 * (1 + E[0]))
    assert E[-1] <= E[0]


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_free_decay_energy_decreases_from_generic_states(name, vessel):
    """Energy at the end of a free decay is below the start for a spread of initial velocities."""
    v = vessel(name)
    rng = np.random.default_rng(11)
    for nu0 in rng.uniform([-1.5, -1.0, -1.0], [1.5, 1.0, 1.0], size=(20, 3)):
        E = kinetic_energy(v, free_decay(v, np.concatenate([[0.0, 0.0, 0.0], nu0])))
        assert E[-1] < E[0]


def test_builtin_linear_damping_has_an_indefinite_symmetric_part(vessel):
    """Finding, not a wish: with Y_r = -7.25 kg m/s and N_v = +0.0313 kg m/s (CyberShip II, paper eq. 3
    structure without the Y_|r|v, N_|v|v... cross terms) the symmetric part of D_l is indefinite, so
    at low speed with v and r of opposite sign the damping *feeds* energy into the hull."""
    v = vessel(FULL)
    eig = np.linalg.eigvalsh(0.5 * (v.D_linear + v.D_linear.T))
    assert eig.min() < 0 < eig.max()


# ---------------------------------------------------------------------------------------
# vessel show --json


@pytest.mark.parametrize("name", BUILTIN_VESSELS)
def test_vessel_show_json_has_the_design_fields(name, vessel, capsys):
    assert main(["vessel", "show", name, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    v = vessel(name)
    m = v.n_thrusters
    assert doc["name"] == name
    assert doc["n_thrusters"] == m
    assert np.array(doc["M"]).shape == (3, 3)
    np.testing.assert_allclose(doc["M"], v.M)
    assert np.array(doc["D_linear"]).shape == (3, 3)
    assert np.array(doc["D_quadratic"]).shape == (3,)
    assert doc["mass"] == v.m and doc["x_g"] == v.x_g
    assert set(doc["added_mass"]) == {"X_udot", "Y_vdot", "Y_rdot", "N_vdot", "N_rdot"}
    assert np.array(doc["T"]).shape == (3, m)
    assert set(doc["bounds"]) == {"F_min", "F_max", "u_min", "u_max", "r_min", "r_max"}
    assert doc["coriolis"] == "fossen_rb_plus_added_mass"
    # the documented meaning of the matrices reproduces the model: M nu_dot = T F - C nu - D_l nu - diag(d)|nu| nu
    rng = np.random.default_rng(5)
    x, F = rng.uniform(-1, 1, 6), rng.uniform(-5, 5, m)
    nu = x[3:]
    Mj = np.array(doc["M"])
    M_added = np.array(
        [
            [-doc["added_mass"]["X_udot"], 0, 0],
            [0, -doc["added_mass"]["Y_vdot"], -doc["added_mass"]["Y_rdot"]],
            [0, -doc["added_mass"]["N_vdot"], -doc["added_mass"]["N_rdot"]],
        ]
    )
    np.testing.assert_allclose(
        Mj - M_added,
        [[doc["mass"], 0, 0], [0, doc["mass"], doc["mass"] * doc["x_g"]], [0, doc["mass"] * doc["x_g"], doc["I_z"]]],
    )
    rhs = (
        np.array(doc["T"]) @ F
        - coriolis(Mj, nu) @ nu
        - np.array(doc["D_linear"]) @ nu
        - np.array(doc["D_quadratic"]) * np.abs(nu) * nu
    )
    np.testing.assert_allclose(np.linalg.solve(Mj, rhs), vessels.state_derivative(v, x, F)[3:], rtol=1e-10)


def test_builtin_vessels_are_listed(vessel):
    assert set(BUILTIN_VESSELS) <= set(vessels.builtin_vessels())
    for name in vessels.builtin_vessels():
        assert vessels.load_vessel(name).name == name


# ---------------------------------------------------------------------------------------
# bad vessel files


BASE_TEXT = (data_dir("vessels") / f"{FULL}.toml").read_text(encoding="utf-8")


def edit(text: str, section: str, name: str, new: str | None) -> str:
    """Replace (or with ``new=None`` delete) the line ``name = ...`` of ``[section]``."""
    lines = text.splitlines()
    current = None
    for i, line in enumerate(lines):
        head = re.match(r"^\[(\w+)\]", line)
        if head:
            current = head.group(1)
        elif current == section and re.match(rf"^\s*{re.escape(name)}\s*=", line):
            if new is None:
                del lines[i]
            else:
                lines[i] = f"{name} = {new}"
            return "\n".join(lines) + "\n"
    raise AssertionError(f"{section}.{name} not in the base file")


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "boat.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_a_copy_of_the_builtin_file_loads(tmp_path):
    v = vessels.load_vessel(write(tmp_path, BASE_TEXT))
    np.testing.assert_array_equal(v.M, vessels.load_vessel(FULL).M)


BAD_FILES = {
    "missing parameter": (edit(BASE_TEXT, "quadratic_damping", "N_rr", None), ["quadratic_damping.N_rr", "missing"]),
    "missing section": (re.sub(r"\[geometry\][^\[]*", "", BASE_TEXT), ["[geometry]"]),
    "wrong unit": (edit(BASE_TEXT, "rigid_body", "I_z", '{ value = 1.76, unit = "kg m2" }'), ["I_z", "'kg m2'"]),
    "wrong type": (edit(BASE_TEXT, "linear_damping", "X_u", '{ value = "fast", unit = "kg/s" }'), ["X_u", "'fast'"]),
    "boolean value": (edit(BASE_TEXT, "linear_damping", "Y_v", '{ value = true, unit = "kg/s" }'), ["Y_v", "True"]),
    "bare number": (edit(BASE_TEXT, "rigid_body", "m", "23.8"), ["rigid_body.m", "23.8"]),
    "nan value": (edit(BASE_TEXT, "rigid_body", "x_g", '{ value = nan, unit = "m" }'), ["x_g", "finite"]),
    "negative mass": (edit(BASE_TEXT, "rigid_body", "m", '{ value = -23.8, unit = "kg" }'), ["mass", "-23.8"]),
    "zero mass": (edit(BASE_TEXT, "rigid_body", "m", '{ value = 0.0, unit = "kg" }'), ["mass", "0.0"]),
    "negative inertia": (edit(BASE_TEXT, "rigid_body", "I_z", '{ value = -1.76, unit = "kg m^2" }'), ["I_z", "-1.76"]),
    "M not positive definite": (
        edit(BASE_TEXT, "added_mass", "X_udot", '{ value = 100.0, unit = "kg" }'),
        ["positive definite", "-76.2"],
    ),
    "M not symmetric": (edit(BASE_TEXT, "added_mass", "Y_rdot", '{ value = -0.5, unit = "kg m" }'), ["symmetric"]),
    "bounds min > max": (
        edit(BASE_TEXT, "bounds", "u_min", '{ value = 2.0, unit = "m/s" }'),
        ["u_min", "2.0", "u_max"],
    ),
    "bounds exclude rest": (edit(BASE_TEXT, "bounds", "F_min", '{ value = 1.0, unit = "N" }'), ["contain 0"]),
    "damping of the wrong sign": (
        edit(BASE_TEXT, "quadratic_damping", "Y_vv", '{ value = 36.0, unit = "kg/m" }'),
        ["dissipative"],
    ),
    "thruster matrix wrong shape": (
        edit(BASE_TEXT, "thrusters", "T", '{ value = [[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]], unit = "1; 1; m" }'),
        ["thrusters.T", "(2, 4)"],
    ),
    "10 000 thrusters": (
        edit(
            BASE_TEXT,
            "thrusters",
            "T",
            "{ value = ["
            + ", ".join("[" + ", ".join([v] * 10_000) + "]" for v in ("1.0", "0.0", "0.1"))
            + '], unit = "1; 1; m" }',
        ),
        ["thrusters.T has 10000 columns", "more than the limit of 16", "MAX_THRUSTERS"],
    ),
    "ragged thruster matrix": (
        edit(BASE_TEXT, "thrusters", "T", '{ value = [[1.0, 1.0], [0.0], [0.1, 0.2]], unit = "1; 1; m" }'),
        ["thrusters.T"],
    ),
    "thruster names mismatch": (edit(BASE_TEXT, "thrusters", "names", '["F1", "F2"]'), ["thrusters.names", "4"]),
    "malformed TOML": (BASE_TEXT.replace("[rigid_body]", "[rigid_body", 1), ["not valid TOML"]),
    "no name": (re.sub(r"^name = .*$", "", BASE_TEXT, count=1, flags=re.M), ["name"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_vessel_file_raises_vessel_error_naming_the_problem(case, tmp_path):
    text, needles = BAD_FILES[case]
    path = write(tmp_path, text)
    with pytest.raises(VesselError) as info:
        vessels.load_vessel(path)
    msg = str(info.value)
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, (case, msg)


def test_unknown_vessel_name():
    with pytest.raises(VesselError, match="unknown vessel 'no-such-boat'") as info:
        vessels.load_vessel("no-such-boat")
    for name in BUILTIN_VESSELS:
        assert name in str(info.value)


def test_missing_vessel_file(tmp_path):
    with pytest.raises(VesselError, match="not found"):
        vessels.load_vessel(tmp_path / "nowhere.toml")


def test_vessel_document_must_be_a_table():
    with pytest.raises(VesselError, match="not a vessel document"):
        vessels.vessel_from_dict(["not", "a", "table"])


@given(arrays(np.float64, 6, elements=finite(-2, 2)), st.integers(1, 4), finite(0.01, 0.1))
def test_rk4_substeps_converge_to_the_same_state(x0, substeps, dt):
    """RK4 converges: halving the step cuts the error at least in half.

    The damping terms |u|u, |v|v, |r|r are only once differentiable at rest, so across a
    velocity zero crossing RK4 loses its fourth order (about second order remains).
    """
    v = vessels.load_vessel(FULL)

    def f(x, F):
        return vessels.state_derivative(v, x, F)

    F = np.array([2.0, -1.0, 0.5, 0.3])
    a = vessels.rk4_step(f, x0, F, dt, substeps)
    b = vessels.rk4_step(f, x0, F, dt, 2 * substeps)
    ref = vessels.rk4_step(f, x0, F, dt, 32 * substeps)
    assert np.all(np.isfinite(a))
    e1, e2 = np.max(np.abs(a - ref)), np.max(np.abs(b - ref))
    assert e2 <= e1 / 2 + 1e-13


def test_a_vessel_of_10000_thrusters_is_refused_at_load_through_run(tmp_path, capsys):
    """Before: the file validated and ``run`` then sat in gcc for minutes."""
    import time

    from cli_checks import assert_user_error, run

    big = tmp_path / "big.toml"
    big.write_text(BAD_FILES["10 000 thrusters"][0])
    out = tmp_path / "out"
    argv = ["run", "--map", "four-obstacles", "--vessel", str(big), "--start", "3,3", "--goal", "37,37"]
    t0 = time.monotonic()
    line = assert_user_error(capsys, run([*argv, "--out", str(out)]), "thrusters.T has 10000 columns", "limit of 16")
    assert time.monotonic() - t0 < 10 and str(big) in line
    assert not out.exists()
