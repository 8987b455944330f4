"""Vessel models: the Fossen 3-DOF horizontal-plane model and the vessel files.

The model (paper eqs. 1-3)::

    eta_dot = J(psi) nu                                   (1)
    M nu_dot + C(nu) nu + D(nu) nu = tau = T F            (2a)
    D(nu) = D_l + D_n(nu),  D_n = -diag(X_uu|u|, Y_vv|v|, N_rr|r|)   (3)

with the state ``x = [x, y, psi, u, v, r]``: world position (m, x east, y north),
heading (rad, from the world x axis), body surge and sway velocity (m/s) and yaw rate
(rad/s).  ``F`` are the thruster forces in N and ``T`` the 3 x m thruster
configuration matrix.  ``C(nu)`` is the rigid-body plus added-mass Coriolis matrix
written from the total inertia ``M`` (Fossen's ``m2c``, 3-DOF branch), which equals
``C_RB + C_A`` for ``x_g = 0``.

The equations are written once, in :func:`state_derivative`, over an *algebra* (numpy
or CasADi), so the same definition serves the NMPC (symbolic) and the plant and
tests (numeric).

A vessel is a TOML file in ``data/vessels/``; every parameter carries its value, its
unit and its source.  A user adds a vessel by adding a file (see
``data/vessels/fully-actuated.toml``) and loads it with :func:`load_vessel`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .errors import VesselError
from .files import file_sha256, read_at_most
from .resources import data_dir

__all__ = [
    "vessel_file_sha256",
    "Vessel",
    "Bounds",
    "STATE_NAMES",
    "MAX_VESSEL_BYTES",
    "MAX_THRUSTERS",
    "load_vessel",
    "vessel_from_dict",
    "builtin_vessels",
    "state_derivative",
    "NUMPY",
    "CASADI",
    "casadi_dynamics",
    "rk4_step",
    "discrete_step",
    "error_state",
    "wrap_angle",
]

STATE_NAMES = ("x", "y", "psi", "u", "v", "r")

#: Vessel files larger than this are refused before parsing (bytes; the built-in ones are ~3 kB).
MAX_VESSEL_BYTES = 1024 * 1024
#: Most thrusters a vessel may have.  The NMPC's generated C code (its linearisation and the
#: ``rti-riccati`` step) grows with the thruster count times the horizon: 10 000 thrusters
#: validated in milliseconds and then kept gcc busy for minutes.  A 3-DOF surface vessel
#: rarely has more than 8 (CyberShip II: 4).
MAX_THRUSTERS = 16

#: Numeric algebra for :func:`state_derivative` (numpy arrays, broadcasting over leading axes).
NUMPY = SimpleNamespace(
    cos=np.cos,
    sin=np.sin,
    abs=np.abs,
    stack=lambda xs: np.stack(np.broadcast_arrays(*xs), axis=-1),
    index=lambda a, i: a[..., i],
)


def _casadi_algebra() -> SimpleNamespace:
    import casadi as ca

    return SimpleNamespace(
        cos=ca.cos, sin=ca.sin, abs=ca.fabs, stack=lambda xs: ca.vertcat(*xs), index=lambda a, i: a[i]
    )


class _LazyCasadi:
    """Symbolic algebra for :func:`state_derivative`, importing CasADi on first use."""

    _ns: SimpleNamespace | None = None

    def __getattr__(self, name: str) -> Any:
        if _LazyCasadi._ns is None:
            _LazyCasadi._ns = _casadi_algebra()
        return getattr(_LazyCasadi._ns, name)


#: Symbolic algebra for :func:`state_derivative` (CasADi SX/MX column vectors).
CASADI = _LazyCasadi()

# expected units of every parameter in a vessel file: section -> name -> unit
_SCHEMA: dict[str, dict[str, str]] = {
    "rigid_body": {"m": "kg", "I_z": "kg m^2", "x_g": "m"},
    "added_mass": {"X_udot": "kg", "Y_vdot": "kg", "Y_rdot": "kg m", "N_vdot": "kg m", "N_rdot": "kg m^2"},
    "linear_damping": {"X_u": "kg/s", "Y_v": "kg/s", "Y_r": "kg m/s", "N_v": "kg m/s", "N_r": "kg m^2/s"},
    "quadratic_damping": {"X_uu": "kg/m", "Y_vv": "kg/m", "N_rr": "kg m^2"},
    "geometry": {"length": "m", "beam": "m"},
    "bounds": {"F_min": "N", "F_max": "N", "u_min": "m/s", "u_max": "m/s", "r_min": "rad/s", "r_max": "rad/s"},
}
_T_UNIT = "1; 1; m"


@dataclass(frozen=True)
class Bounds:
    """Box constraints of the NMPC (paper eq. 20b-d and Sec. V).

    Attributes
    ----------
    F_min, F_max : float
        Thruster force bounds in N (the same for every thruster).
    u_min, u_max : float
        Surge velocity bounds in m/s.
    r_min, r_max : float
        Yaw-rate bounds in rad/s.
    """

    F_min: float
    F_max: float
    u_min: float
    u_max: float
    r_min: float
    r_max: float


@dataclass(frozen=True)
class Vessel:
    """A 3-DOF surface vessel (Fossen model) with its thrusters and bounds.

    Attributes
    ----------
    name : str
        Vessel name (the file stem of a built-in vessel).
    m : float
        Mass in kg.
    I_z : float
        Moment of inertia about the vertical axis in kg m^2.
    x_g : float
        Longitudinal position of the centre of gravity in m (body frame).
    added_mass : dict
        ``X_udot, Y_vdot`` (kg), ``Y_rdot, N_vdot`` (kg m), ``N_rdot`` (kg m^2).
    linear_damping : dict
        ``X_u, Y_v`` (kg/s), ``Y_r, N_v`` (kg m/s), ``N_r`` (kg m^2/s).
    quadratic_damping : dict
        ``X_uu, Y_vv`` (kg/m), ``N_rr`` (kg m^2): the coefficients X_|u|u, Y_|v|v, N_|r|r.
    T : (3, m) ndarray
        Thruster configuration matrix, ``tau = [X, Y, N] = T F`` in N, N, N m.
    thruster_names : tuple of str
        One name per column of ``T``.
    bounds : Bounds
        Input and state bounds of the NMPC.
    length, beam : float
        Hull length and beam in m (for drawing).
    description : str
        Free text.
    sources : dict
        Parameter name to its source (citation) as written in the file.
    """

    name: str
    m: float
    I_z: float
    x_g: float
    added_mass: dict[str, float]
    linear_damping: dict[str, float]
    quadratic_damping: dict[str, float]
    T: np.ndarray
    thruster_names: tuple[str, ...]
    bounds: Bounds
    length: float = 1.0
    beam: float = 0.3
    description: str = ""
    sources: dict[str, str] = field(default_factory=dict)

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters (columns of ``T``)."""
        return int(self.T.shape[1])

    @property
    def M(self) -> np.ndarray:
        """(3, 3) total inertia matrix ``M_RB + M_A`` in kg, kg m, kg m^2."""
        a = self.added_mass
        m, xg = self.m, self.x_g
        return np.array(
            [
                [m - a["X_udot"], 0.0, 0.0],
                [0.0, m - a["Y_vdot"], m * xg - a["Y_rdot"]],
                [0.0, m * xg - a["N_vdot"], self.I_z - a["N_rdot"]],
            ]
        )

    @property
    def D_linear(self) -> np.ndarray:
        """(3, 3) linear damping matrix ``D_l``: the damping force is ``D_l nu`` (N, N, N m)."""
        d = self.linear_damping
        return 0.0 - np.array([[d["X_u"], 0.0, 0.0], [0.0, d["Y_v"], d["Y_r"]], [0.0, d["N_v"], d["N_r"]]])

    @property
    def D_quadratic(self) -> np.ndarray:
        """(3,) quadratic damping ``d`` with ``D_n(nu) = diag(d) |nu|`` (kg/m, kg/m, kg m^2)."""
        q = self.quadratic_damping
        return 0.0 - np.array([q["X_uu"], q["Y_vv"], q["N_rr"]])

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (the ``vessel show --json`` format of the design)."""
        b = self.bounds
        return {
            "name": self.name,
            "description": self.description,
            "n_thrusters": self.n_thrusters,
            "thruster_names": list(self.thruster_names),
            "mass": self.m,
            "I_z": self.I_z,
            "x_g": self.x_g,
            "added_mass": dict(self.added_mass),
            "M": self.M.tolist(),
            "D_linear": self.D_linear.tolist(),
            "D_quadratic": self.D_quadratic.tolist(),
            "T": self.T.tolist(),
            "bounds": {k: getattr(b, k) for k in ("F_min", "F_max", "u_min", "u_max", "r_min", "r_max")},
            "coriolis": "fossen_rb_plus_added_mass",
            "length": self.length,
            "beam": self.beam,
        }


def state_derivative(vessel: Vessel, x: Any, F: Any, alg: Any = NUMPY) -> Any:
    """Time derivative of the state, paper eqs. (1)-(3).

    Parameters
    ----------
    vessel : Vessel
        The vessel model.
    x : (..., 6) array or CasADi (6, 1)
        State ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s (world position and
        heading, body velocities).
    F : (..., m) array or CasADi (m, 1)
        Thruster forces in N.
    alg : namespace, optional
        :data:`NUMPY` (default) or :data:`CASADI`.

    Returns
    -------
    (..., 6) array or CasADi (6, 1)
        ``[x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot]`` in m/s, m/s, rad/s, m/s^2, m/s^2, rad/s^2.
    """
    ix = alg.index
    psi, u, v, r = ix(x, 2), ix(x, 3), ix(x, 4), ix(x, 5)
    M = vessel.M
    Minv = np.linalg.inv(M)
    Dl = vessel.D_linear
    dq = vessel.D_quadratic
    T = vessel.T
    tau = [sum(T[i, j] * ix(F, j) for j in range(T.shape[1]) if T[i, j] != 0.0) for i in range(3)]
    # Coriolis and centripetal C(nu) nu from the total inertia (Fossen m2c, 3-DOF)
    c13 = -M[1, 1] * v - M[1, 2] * r
    c23 = M[0, 0] * u
    cnu = [c13 * r, c23 * r, -c13 * u - c23 * v]
    nu = [u, v, r]
    anu = [alg.abs(u), alg.abs(v), alg.abs(r)]
    rhs = []
    for i in range(3):
        damp = sum(Dl[i, j] * nu[j] for j in range(3) if Dl[i, j] != 0.0) + dq[i] * anu[i] * nu[i]
        rhs.append(tau[i] - cnu[i] - damp)
    nu_dot = [sum(Minv[i, j] * rhs[j] for j in range(3) if Minv[i, j] != 0.0) for i in range(3)]
    c, s = alg.cos(psi), alg.sin(psi)
    return alg.stack([c * u - s * v, s * u + c * v, r, nu_dot[0], nu_dot[1], nu_dot[2]])


def rk4_step(f: Any, x: Any, F: Any, dt: float, substeps: int = 1) -> Any:
    """Integrate ``x_dot = f(x, F)`` over ``dt`` with ``substeps`` classical RK4 steps.

    ``F`` is held constant (zero-order hold).  Works on numpy arrays and CasADi
    expressions alike.

    Parameters
    ----------
    f : callable
        ``f(x, F)`` returning the state derivative.
    x : state (see :func:`state_derivative`)
    F : thruster forces in N
    dt : float
        Step in s.
    substeps : int, optional
        Number of RK4 steps of length ``dt / substeps``.

    Returns
    -------
    state after ``dt``
    """
    h = dt / substeps
    for _ in range(substeps):
        k1 = f(x, F)
        k2 = f(x + h / 2 * k1, F)
        k3 = f(x + h / 2 * k2, F)
        k4 = f(x + h * k3, F)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def discrete_step(vessel: Vessel, x: Any, F: Any, dt: float, substeps: int = 1, alg: Any = NUMPY) -> Any:
    """The state one sampling interval later: :func:`rk4_step` of :func:`state_derivative`.

    The one discrete-time model of the library: the NMPC's prediction (CasADi, ``substeps =
    rk4_substeps``) and the plant of the closed loop (``substeps = plant_substeps``) are this
    function with their own number of sub-steps.

    Parameters
    ----------
    vessel : Vessel
        The vessel model.
    x : (..., 6) array or CasADi (6, 1)
        State ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s.
    F : (..., m) array or CasADi (m, 1)
        Thruster forces in N, held over the interval (zero-order hold).
    dt : float
        Sampling interval in s.
    substeps : int, optional
        RK4 steps of length ``dt / substeps``.
    alg : namespace, optional
        :data:`NUMPY` (default) or :data:`CASADI`.

    Returns
    -------
    (..., 6) array or CasADi (6, 1)
        The state after ``dt``, in the units of ``x``.
    """
    return rk4_step(lambda xx, FF: state_derivative(vessel, xx, FF, alg), x, F, dt, substeps)


def wrap_angle(a: Any) -> Any:
    """Wrap angles to [-pi, pi).

    Parameters
    ----------
    a : float or array
        Angles in rad.

    Returns
    -------
    ndarray
        The same angles in [-pi, pi) rad.
    """
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def error_state(x: Any, ref: Any, heading: Any, alg: Any = NUMPY, wrap: bool = False) -> Any:
    """The error state in a target frame: ``x~ = [R(psi_t)^T (p - ref), psi - psi_t, u, v, r]``.

    The NMPC's stage and terminal costs (CasADi) and :func:`~mpcgraph_lib.simulate.closed_loop_cost`
    (numpy) use this one definition.

    Parameters
    ----------
    x : (..., 6) array or CasADi (6, 1)
        State ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s (world frame).
    ref : (..., 2) array or CasADi (2, 1)
        Target-frame origin in m (world frame).
    heading : float, (...,) array or CasADi scalar
        Target-frame heading ``psi_t`` in rad.
    alg : namespace, optional
        :data:`NUMPY` (default) or :data:`CASADI`.
    wrap : bool, optional
        Wrap the heading error to [-pi, pi) with :func:`wrap_angle` (numpy only); the NMPC
        instead picks the copy of ``psi_t`` nearest to ``psi``.

    Returns
    -------
    (..., 6) array or CasADi (6, 1)
        ``[x_e, y_e, psi_e, u, v, r]`` in m, m, rad, m/s, m/s, rad/s (target frame).
    """
    ix = alg.index
    c, s = alg.cos(heading), alg.sin(heading)
    dx, dy = ix(x, 0) - ix(ref, 0), ix(x, 1) - ix(ref, 1)
    psi_e = ix(x, 2) - heading
    if wrap:
        psi_e = wrap_angle(psi_e)
    return alg.stack([c * dx + s * dy, -s * dx + c * dy, psi_e, ix(x, 3), ix(x, 4), ix(x, 5)])


def casadi_dynamics(vessel: Vessel) -> Any:
    """CasADi function ``f(x, F) -> x_dot`` of :func:`state_derivative` (SX, for the NMPC).

    Parameters
    ----------
    vessel : Vessel

    Returns
    -------
    casadi.Function
        ``f(x[6], F[m]) -> x_dot[6]`` in the units of :func:`state_derivative`.
    """
    import casadi as ca

    x = ca.SX.sym("x", 6)
    F = ca.SX.sym("F", vessel.n_thrusters)
    return ca.Function("f", [x, F], [state_derivative(vessel, x, F, CASADI)], ["x", "F"], ["x_dot"])


# ---------------------------------------------------------------------------------------
# loading


def builtin_vessels() -> list[str]:
    """Names of the vessels shipped in ``data/vessels/``."""
    return sorted(p.stem for p in data_dir("vessels").glob("*.toml"))


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise VesselError(f"vessel file not found: {str(p)!r}")
        return p
    cand = data_dir("vessels") / f"{name_or_path}.toml"
    if not cand.is_file():
        raise VesselError(f"unknown vessel {str(name_or_path)!r} (built-in: {', '.join(builtin_vessels())})")
    return cand


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VesselError(f"{where} must be a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range
        raise VesselError(f"{where} must be finite, got an integer of {value.bit_length()} bits") from None
    if not math.isfinite(x):
        raise VesselError(f"{where} must be finite, got {value!r}")
    return x


def _param(doc: dict, section: str, name: str, unit: str, src: str) -> tuple[Any, str]:
    sec = doc.get(section)
    if not isinstance(sec, dict):
        raise VesselError(f"{src}: missing section [{section}]")
    if name not in sec:
        raise VesselError(f"{src}: missing parameter {section}.{name}")
    entry = sec[name]
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
        raise VesselError(f'{src}: {section}.{name} must be a table {{ value = ..., unit = "{unit}" }}, got {entry!r}')
    if entry["unit"] != unit:
        raise VesselError(f"{src}: {section}.{name} has unit {entry['unit']!r}, expected {unit!r}")
    return entry["value"], str(entry.get("source", ""))


def vessel_from_dict(doc: dict, src: str = "<vessel>") -> Vessel:
    """Build and validate a :class:`Vessel` from a parsed vessel document.

    Parameters
    ----------
    doc : dict
        The parsed TOML (see ``data/vessels/fully-actuated.toml`` for the format).
    src : str, optional
        Name used in error messages.

    Returns
    -------
    Vessel

    Raises
    ------
    VesselError
        A parameter is missing, has the wrong unit or type, or the model is not physical
        (non-positive mass or inertia, M not positive definite, bounds with min > max,
        thruster matrix not 3 x m).
    """
    if not isinstance(doc, dict):
        raise VesselError(f"{src}: not a vessel document")
    vals: dict[str, dict[str, float]] = {}
    sources: dict[str, str] = {}
    for section, params in _SCHEMA.items():
        vals[section] = {}
        for name, unit in params.items():
            value, source = _param(doc, section, name, unit, src)
            vals[section][name] = _number(value, f"{src}: {section}.{name}")
            sources[name] = source
    rb = vals["rigid_body"]
    if rb["m"] <= 0:
        raise VesselError(f"{src}: mass m must be positive, got {rb['m']!r} kg")
    if rb["I_z"] <= 0:
        raise VesselError(f"{src}: inertia I_z must be positive, got {rb['I_z']!r} kg m^2")
    geo = vals["geometry"]
    for k in ("length", "beam"):
        if geo[k] <= 0:
            raise VesselError(f"{src}: geometry.{k} must be positive, got {geo[k]!r} m")
    b = vals["bounds"]
    for lo, hi in (("F_min", "F_max"), ("u_min", "u_max"), ("r_min", "r_max")):
        if not b[lo] < b[hi]:
            raise VesselError(f"{src}: bounds.{lo} = {b[lo]!r} must be below bounds.{hi} = {b[hi]!r}")
    if not (b["F_min"] <= 0 <= b["F_max"] and b["u_min"] <= 0 <= b["u_max"] and b["r_min"] <= 0 <= b["r_max"]):
        raise VesselError(f"{src}: every bound interval must contain 0 (rest must be admissible), got {b!r}")
    thr = doc.get("thrusters")
    if not isinstance(thr, dict) or "T" not in thr:
        raise VesselError(f"{src}: missing parameter thrusters.T")
    t_entry = thr["T"]
    if not isinstance(t_entry, dict) or t_entry.get("unit") != _T_UNIT:
        raise VesselError(f'{src}: thrusters.T must be {{ value = [[...],[...],[...]], unit = "{_T_UNIT}" }}')
    try:
        T = np.array(t_entry.get("value"), dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise VesselError(f"{src}: thrusters.T is not a numeric matrix: {t_entry.get('value')!r}") from None
    if T.ndim != 2 or T.shape[0] != 3 or T.shape[1] < 1:
        raise VesselError(f"{src}: thrusters.T must be 3 x m (rows X, Y, N), got shape {T.shape}")
    if T.shape[1] > MAX_THRUSTERS:
        raise VesselError(
            f"{src}: thrusters.T has {T.shape[1]} columns (thrusters), more than the limit of {MAX_THRUSTERS} "
            "(vessels.MAX_THRUSTERS: the NMPC's generated code grows with the thruster count)"
        )
    if not np.all(np.isfinite(T)):
        raise VesselError(f"{src}: thrusters.T has non-finite entries")
    names = thr.get("names", [f"F{j + 1}" for j in range(T.shape[1])])
    if not isinstance(names, list) or len(names) != T.shape[1] or not all(isinstance(n, str) for n in names):
        raise VesselError(f"{src}: thrusters.names must list {T.shape[1]} strings, got {names!r}")
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise VesselError(f"{src}: missing top-level name")
    vessel = Vessel(
        name=name,
        m=rb["m"],
        I_z=rb["I_z"],
        x_g=rb["x_g"],
        added_mass=vals["added_mass"],
        linear_damping=vals["linear_damping"],
        quadratic_damping=vals["quadratic_damping"],
        T=T,
        thruster_names=tuple(names),
        bounds=Bounds(**b),
        length=geo["length"],
        beam=geo["beam"],
        description=str(doc.get("description", "")),
        sources=sources,
    )
    M = vessel.M
    if not np.all(np.isfinite(M)):
        raise VesselError(f"{src}: inertia matrix M = M_RB + M_A overflows, got {M.tolist()}")
    if not np.allclose(M, M.T) or np.min(np.linalg.eigvalsh(0.5 * (M + M.T))) <= 0:
        raise VesselError(f"{src}: inertia matrix M = M_RB + M_A must be symmetric positive definite, got {M.tolist()}")
    if np.any(np.diag(vessel.D_linear) < 0) or np.any(vessel.D_quadratic < 0):
        raise VesselError(f"{src}: damping must be dissipative (Fossen signs: X_u, Y_v, N_r, X_uu, Y_vv, N_rr <= 0)")
    return vessel


def vessel_file_sha256(name_or_path: str | Path) -> str:
    """SHA-256 of the bytes of a vessel file, built-in (by name) or given by path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        As for :func:`load_vessel`.

    Returns
    -------
    str
        The hexadecimal digest of the file's content (what a study was run on).

    Raises
    ------
    VesselError
        Unknown name, a missing file, or one over :data:`MAX_VESSEL_BYTES`.
    """
    path = _resolve(name_or_path)
    return file_sha256(path, MAX_VESSEL_BYTES, VesselError, "vessel")


def load_vessel(name_or_path: str | Path) -> Vessel:
    """Load a built-in vessel by name or a vessel TOML file by path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        ``"fully-actuated"``, ``"differential"`` (see :func:`builtin_vessels`) or a path
        to a ``.toml`` file.

    Returns
    -------
    Vessel

    Raises
    ------
    VesselError
        Unknown name, missing file, a file over :data:`MAX_VESSEL_BYTES`, malformed TOML or an
        invalid parameter.
    """
    path = _resolve(name_or_path)
    data = read_at_most(path, MAX_VESSEL_BYTES)
    if data is None:
        raise VesselError(f"{path}: vessel file is larger than the limit of {MAX_VESSEL_BYTES} bytes")
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except ValueError as exc:  # TOMLDecodeError, UnicodeDecodeError, integers beyond the digit limit
        msg = str(exc).splitlines()
        raise VesselError(f"{path}: not valid TOML ({msg[0] if msg else type(exc).__name__})") from None
    except RecursionError:
        raise VesselError(f"{path}: TOML nested too deeply") from None
    return vessel_from_dict(doc, str(path))
