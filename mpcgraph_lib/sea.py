"""A real sea for the plant: ocean current and wind (issue 24), unknown to the NMPC.

Current (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., 2021,
Ch. 10, ocean currents): the hydrodynamic terms act on the velocity relative to the water,
``nu_r = nu - nu_c`` with ``nu_c = [R(psi)^T V_c, 0]``, ``V_c`` the current's velocity in the map
frame.  For a current that is irrotational and constant in the map frame, the rigid-body terms
obey ``M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r) nu_r`` (Fossen's property for a
``C_RB`` written independently of the linear velocity; the vector ``C_RB(nu) nu`` is the same in
the library's ``m2c`` form), so the whole model is the library's own model in ``nu_r``::

    eta_dot  = R(psi) nu_r + [V_c, 0]
    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r = T F + tau_wind
    nu_dot   = nu_r_dot + [r v_c, -r u_c, 0]        (d/dt R^T V_c = -S(r) R^T V_c)

The state stays ``[x, y, psi, u, v, r]`` with ``u, v`` over ground (what the NMPC measures).
The slowly varying part of the current (first-order Gauss-Markov in speed and direction,
Fossen 2021 Ch. 10) is held constant over each control interval: within it the equations are
exact; the terms in ``dV_c/dt`` (the water's acceleration acting on the added mass) are
neglected, the approximation Fossen makes for slowly varying currents.

Wind (Fossen 2021, Sec. 10.1, wind forces on a ship from the relative wind)::

    u_rw, v_rw = [u, v] - R(psi)^T V_w,   V_rw = |(u_rw, v_rw)|,   gamma_rw = -atan2(v_rw, u_rw)
    tau_wind = 1/2 rho_a V_rw^2 [C_X A_F, C_Y A_L, C_N A_L L_oa]
    C_X = -c_x cos(gamma_rw),  C_Y = c_y sin(gamma_rw),  C_N = c_n sin(2 gamma_rw)

written here without the angle: ``V_rw^2 C_X = -c_x u_rw V_rw``, ``V_rw^2 C_Y = -c_y v_rw V_rw``,
``V_rw^2 C_N = -2 c_n u_rw v_rw``.  The wind speed is a mean plus gusts (a first-order
Gauss-Markov process, i.e. first-order filtered white noise).

Directions are in degrees counter-clockwise from the map's x axis (east), like the heading
``psi``, and both say where the water or the air *goes to* (0: towards +x, 90: towards +y).
Speeds are model-scale m/s: the CyberShip II is a 1:70 model, and Froude scaling divides real
speeds by sqrt(70) ~ 8.37 (1 m/s real is 0.12 m/s here), times by the same factor and forces by
70^3 at equal density (see ``docs/decisions.md``, "Currents and wind (issue 24)").

Each run's sea is seeded by the run's seed on a stream of its own, so the thrust noise draws
(and so every run without a sea) stay as they were.  With no current and no wind the scenario
has no sea (``Scenario.sea is None``) and the plant is the same compiled function as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError
from .vessels import CASADI, NUMPY, Vessel, rk4_step, state_derivative

__all__ = [
    "Sea",
    "Windage",
    "SeaPlant",
    "SeaRun",
    "SeaRecord",
    "FROUDE_SCALE",
    "RHO_AIR",
    "SEA_STREAM",
    "froude_speed",
    "sea_derivative",
    "wind_load",
    "sea_plant_function",
    "sea_summary",
    "gauss_markov",
]

#: Scale of the CyberShip II model (1:70, Skjetne, Fossen, Kokotovic 2005).
FROUDE_SCALE = 70.0
#: Density of air in kg/m^3 (ISA sea level, 15 C), the same at model and full scale.
RHO_AIR = 1.225
#: Tag of the random stream of a run's sea: ``default_rng([SEA_STREAM, seed])``, apart from the
#: thrust noise's ``default_rng(seed)``.
SEA_STREAM = 0x5EA


def froude_speed(full_scale: float, scale: float = FROUDE_SCALE) -> float:
    """A full-scale speed in model m/s by Froude scaling (divided by ``sqrt(scale)``).

    Parameters
    ----------
    full_scale : float
        Speed at full scale in m/s.
    scale : float, optional
        Model scale 1:``scale`` (default 70, CyberShip II).

    Returns
    -------
    float
        Model-scale speed in m/s.
    """
    return float(full_scale) / math.sqrt(scale)


def _finite(name: str, value: Any, minimum: float | None = None, positive: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not math.isfinite(x):
        raise ConfigError(f"{name} must be a finite number, got {value!r}", arguments=(name,))
    if positive and x <= 0:
        raise ConfigError(f"{name} must be positive, got {value!r}", arguments=(name,))
    if minimum is not None and x < minimum:
        raise ConfigError(f"{name} must be at least {minimum:g}, got {value!r}", arguments=(name,))
    return x


@dataclass(frozen=True)
class Windage:
    """What the wind acts on: force coefficients, projected areas, air density.

    Attributes
    ----------
    c_x, c_y, c_n : float
        Coefficients of ``C_X = -c_x cos(gamma_rw)``, ``C_Y = c_y sin(gamma_rw)``, ``C_N = c_n
        sin(2 gamma_rw)`` (dimensionless).  Fossen (2021, Sec. 10.1) gives this form for ships;
        ``c_y = 0.95``, ``c_n = 0.15`` are the values used with it in the exercises built on the
        book; ``c_x = 0.7`` [proposed] lies in the range Fossen states for ships (0.5-0.9).
    height : float
        Mean height of the hull and superstructure above the water in model m, used for the
        areas not given: [proposed] 0.1 m (7 m at 1:70, freeboard plus a low deckhouse of a
        supply ship; the CyberShip II's above-water geometry is not published).
    frontal_area, lateral_area : float or None
        Projected areas ``A_F``, ``A_L`` above the water in m^2; ``None``: ``beam * height`` and
        ``length * height`` of the vessel (0.029 and 0.126 m^2 for the CyberShip II).
    rho_air : float
        Air density in kg/m^3 (:data:`RHO_AIR`).
    """

    c_x: float = 0.7
    c_y: float = 0.95
    c_n: float = 0.15
    height: float = 0.1
    frontal_area: float | None = None
    lateral_area: float | None = None
    rho_air: float = RHO_AIR

    def __post_init__(self) -> None:
        for name in ("c_x", "c_y", "c_n"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), minimum=0.0))
        for name in ("height", "rho_air"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), positive=True))
        for name in ("frontal_area", "lateral_area"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _finite(name, getattr(self, name), positive=True))

    def areas(self, vessel: Vessel) -> tuple[float, float, float]:
        """``(A_F, A_L, L_oa)`` in m^2, m^2, m for a vessel (its length and beam where not given).

        Parameters
        ----------
        vessel : Vessel

        Returns
        -------
        tuple of float
        """
        a_f = self.frontal_area if self.frontal_area is not None else vessel.beam * self.height
        a_l = self.lateral_area if self.lateral_area is not None else vessel.length * self.height
        return float(a_f), float(a_l), float(vessel.length)


@dataclass(frozen=True)
class Sea:
    """Ocean current and wind of a scenario (model scale; the NMPC does not know them).

    Attributes
    ----------
    current_speed : float
        Mean current speed in model m/s (>= 0).
    current_direction : float
        Direction the water flows to, degrees counter-clockwise from the map's x axis.
    current_speed_sigma : float
        Standard deviation of the slowly varying part of the speed in m/s (stationary
        first-order Gauss-Markov; the speed is clipped at 0).
    current_direction_sigma : float
        Standard deviation of the slowly varying part of the direction in degrees.
    current_speed_tau, current_direction_tau : float
        Correlation times of the two Gauss-Markov processes in model s ([proposed] 60 s,
        about 8 minutes at full scale).
    wind_speed : float
        Mean wind speed in model m/s (>= 0; 10 m/s real is 1.2 m/s at 1:70).
    wind_direction : float
        Direction the wind blows to, degrees counter-clockwise from the map's x axis.
    gust_intensity : float
        Standard deviation of the gusts over the mean speed (dimensionless, [proposed] 0.1).
    gust_tau : float
        Correlation time of the gusts in model s ([proposed] 2 s, about 17 s at full scale).
    windage : Windage
        Coefficients and areas of the wind load.
    """

    current_speed: float = 0.0
    current_direction: float = 0.0
    current_speed_sigma: float = 0.0
    current_direction_sigma: float = 0.0
    current_speed_tau: float = 60.0
    current_direction_tau: float = 60.0
    wind_speed: float = 0.0
    wind_direction: float = 0.0
    gust_intensity: float = 0.1
    gust_tau: float = 2.0
    windage: Windage = field(default_factory=Windage)

    def __post_init__(self) -> None:
        for name in ("current_speed", "current_speed_sigma", "current_direction_sigma", "wind_speed"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), minimum=0.0))
        for name in ("current_direction", "wind_direction"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        object.__setattr__(self, "gust_intensity", _finite("gust_intensity", self.gust_intensity, minimum=0.0))
        for name in ("current_speed_tau", "current_direction_tau", "gust_tau"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), positive=True))
        if not isinstance(self.windage, Windage):
            raise ConfigError(f"windage must be a Windage, got {self.windage!r}", arguments=("windage",))

    @property
    def calm(self) -> bool:
        """No current and no wind (the speed sigma alone, around a zero mean, is a current)."""
        return self.current_speed == 0 and self.current_speed_sigma == 0 and self.wind_speed == 0

    @property
    def has_wind(self) -> bool:
        """Whether the wind load is applied (a mean wind speed above 0)."""
        return self.wind_speed > 0

    def describe(self) -> str:
        """One line for the terminal: the current and the wind with their units.

        Returns
        -------
        str
        """
        parts = []
        if self.current_speed > 0 or self.current_speed_sigma > 0:
            var = ""
            if self.current_speed_sigma > 0 or self.current_direction_sigma > 0:
                var = (
                    f" +- {self.current_speed_sigma:g} m/s, {self.current_direction_sigma:g} deg "
                    f"(Gauss-Markov, {self.current_speed_tau:g}/{self.current_direction_tau:g} s)"
                )
            parts.append(f"current {self.current_speed:g} m/s to {self.current_direction:g} deg{var}")
        if self.has_wind:
            parts.append(
                f"wind {self.wind_speed:g} m/s to {self.wind_direction:g} deg, gusts {self.gust_intensity:g} x mean "
                f"({self.gust_tau:g} s)"
            )
        return "; ".join(parts) + f" (model scale 1:{FROUDE_SCALE:g})"

    def to_dict(self) -> dict[str, Any]:
        """The ``sea`` section of a ``summary.json``: every parameter with its unit in its key.

        Returns
        -------
        dict
        """
        w = self.windage
        return {
            "frame": "directions in degrees counter-clockwise from the map's x axis, where the flow goes to",
            "model_scale": f"1:{FROUDE_SCALE:g} (Froude: real speed = model speed * {math.sqrt(FROUDE_SCALE):.3f})",
            "current": {
                "speed_m_s": self.current_speed,
                "direction_deg": self.current_direction,
                "speed_sigma_m_s": self.current_speed_sigma,
                "direction_sigma_deg": self.current_direction_sigma,
                "speed_tau_s": self.current_speed_tau,
                "direction_tau_s": self.current_direction_tau,
            },
            "wind": {
                "speed_m_s": self.wind_speed,
                "direction_deg": self.wind_direction,
                "gust_intensity": self.gust_intensity,
                "gust_tau_s": self.gust_tau,
                "c_x": w.c_x,
                "c_y": w.c_y,
                "c_n": w.c_n,
                "height_m": w.height,
                "frontal_area_m2": w.frontal_area,
                "lateral_area_m2": w.lateral_area,
                "rho_air_kg_m3": w.rho_air,
            },
        }


def sea_summary(sea: Sea | None) -> dict[str, Any] | None:
    """The ``sea`` section of a ``summary.json`` (``None``: calm water, the paper's setting).

    Parameters
    ----------
    sea : Sea or None

    Returns
    -------
    dict or None
    """
    return None if sea is None else sea.to_dict()


def wind_load(vessel: Vessel, x: Any, wind: Any, windage: Windage, alg: Any = NUMPY) -> list[Any]:
    """Wind force and moment ``[X, Y, N]`` (N, N, N m) on the vessel from the relative wind.

    Parameters
    ----------
    vessel : Vessel
        Its length and beam give the areas not set in ``windage``.
    x : (..., 6) array or CasADi (6, 1)
        State ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s (velocities over ground).
    wind : (..., 2) array or CasADi (2, 1)
        Wind velocity in the map frame in m/s.
    windage : Windage
    alg : namespace, optional
        :data:`~mpcgraph_lib.vessels.NUMPY` (default) or :data:`~mpcgraph_lib.vessels.CASADI`.

    Returns
    -------
    list of three arrays or CasADi expressions
        ``[X, Y, N]`` in the body frame.
    """
    ix = alg.index
    psi, u, v = ix(x, 2), ix(x, 3), ix(x, 4)
    c, s = alg.cos(psi), alg.sin(psi)
    wx, wy = ix(wind, 0), ix(wind, 1)
    u_rw = u - (c * wx + s * wy)
    v_rw = v - (-s * wx + c * wy)
    V_rw = (u_rw * u_rw + v_rw * v_rw) ** 0.5
    a_f, a_l, L = windage.areas(vessel)
    q = 0.5 * windage.rho_air
    return [
        -q * windage.c_x * a_f * u_rw * V_rw,
        -q * windage.c_y * a_l * v_rw * V_rw,
        -2.0 * q * windage.c_n * a_l * L * u_rw * v_rw,
    ]


def sea_derivative(
    vessel: Vessel, x: Any, F: Any, current: Any, wind: Any = None, windage: Windage | None = None, alg: Any = NUMPY
) -> Any:
    """Time derivative of the state in a current (and wind): the model of the module docstring.

    Parameters
    ----------
    vessel : Vessel
    x : (..., 6) array or CasADi (6, 1)
        State ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s (velocities over ground).
    F : (..., m) array or CasADi (m, 1)
        Thruster forces in N.
    current : (..., 2) array or CasADi (2, 1)
        Current velocity ``V_c`` in the map frame in m/s (constant over the step).
    wind : (..., 2) array or CasADi (2, 1), optional
        Wind velocity in the map frame in m/s; ignored without ``windage``.
    windage : Windage, optional
        ``None``: no wind load.
    alg : namespace, optional
        :data:`~mpcgraph_lib.vessels.NUMPY` (default) or :data:`~mpcgraph_lib.vessels.CASADI`.

    Returns
    -------
    (..., 6) array or CasADi (6, 1)
        ``[x_dot, y_dot, psi_dot, u_dot, v_dot, r_dot]``.
    """
    ix = alg.index
    psi, u, v, r = ix(x, 2), ix(x, 3), ix(x, 4), ix(x, 5)
    c, s = alg.cos(psi), alg.sin(psi)
    cx, cy = ix(current, 0), ix(current, 1)
    u_c, v_c = c * cx + s * cy, -s * cx + c * cy
    d = state_derivative(vessel, alg.stack([ix(x, 0), ix(x, 1), psi, u - u_c, v - v_c, r]), F, alg)
    nu_dot = [ix(d, 3) + r * v_c, ix(d, 4) - r * u_c, ix(d, 5)]
    if windage is not None and wind is not None:
        tau = wind_load(vessel, x, wind, windage, alg)
        Minv = np.linalg.inv(vessel.M)
        nu_dot = [nu_dot[i] + sum(Minv[i, j] * tau[j] for j in range(3) if Minv[i, j] != 0.0) for i in range(3)]
    return alg.stack([ix(d, 0) + cx, ix(d, 1) + cy, ix(d, 2), *nu_dot])


def sea_plant_function(vessel: Vessel, dt: float, substeps: int, windage: Windage | None = None) -> Any:
    """The plant in a current (and wind) as a CasADi function (zero-order hold over ``dt``).

    Parameters
    ----------
    vessel : Vessel
    dt : float
        Control interval in s.
    substeps : int
        RK4 steps per interval.
    windage : Windage, optional
        ``None``: no wind load (the ``w`` input is then unused).

    Returns
    -------
    casadi.Function
        ``plant_sea(x[6], F[m], c[2], w[2]) -> x[6]``: current ``c`` and wind ``w`` (map frame,
        m/s) held over the interval.
    """
    import casadi as ca

    xs = ca.SX.sym("x", 6)
    Fs = ca.SX.sym("F", vessel.n_thrusters)
    cs, ws = ca.SX.sym("c", 2), ca.SX.sym("w", 2)

    def f(xx: Any, FF: Any) -> Any:
        return sea_derivative(vessel, xx, FF, cs, ws, windage, CASADI)

    return ca.Function("plant_sea", [xs, Fs, cs, ws], [rk4_step(f, xs, Fs, dt, substeps)])


def gauss_markov(previous: float, sigma: float, tau: float, dt: float, z: float) -> float:
    """One exact step of a stationary first-order Gauss-Markov process.

    ``b_{k+1} = a b_k + sigma sqrt(1 - a^2) z`` with ``a = exp(-dt / tau)``: the sampled
    solution of ``b_dot = -b / tau + w`` whose stationary standard deviation is ``sigma``.

    Parameters
    ----------
    previous : float
        ``b_k``.
    sigma : float
        Stationary standard deviation (unit of ``b``).
    tau : float
        Correlation time in s.
    dt : float
        Step in s.
    z : float
        A standard normal draw.

    Returns
    -------
    float
        ``b_{k+1}``.
    """
    a = math.exp(-dt / tau)
    return a * previous + sigma * math.sqrt(1.0 - a * a) * z


@dataclass
class SeaRecord:
    """The sea of a run, interval by interval (for figures and a later observer).

    Attributes
    ----------
    current : (K, 2) ndarray
        Current velocity in the map frame in m/s, held over ``[t_k, t_k + dt)``.
    wind : (K, 2) ndarray
        Wind velocity (mean plus gust) in the map frame in m/s.
    tau_wind : (K, 3) ndarray
        Wind force and moment ``[X, Y, N]`` (N, N, N m, body frame) at ``t_k`` (zero without wind).
    """

    current: np.ndarray
    wind: np.ndarray
    tau_wind: np.ndarray


class SeaRun:
    """The sea of one run: its seeded processes and the disturbed plant step.

    Parameters
    ----------
    plant : SeaPlant
    seed : int
        The run's seed (the stream is ``[SEA_STREAM, seed]``).
    """

    def __init__(self, plant: SeaPlant, seed: int) -> None:
        self.plant = plant
        sea = plant.sea
        self._rng = np.random.default_rng([SEA_STREAM, int(seed)])
        z = self._rng.standard_normal(3)  # the processes start in their stationary distribution
        self._b = [sea.current_speed_sigma * z[0], sea.current_direction_sigma * z[1], z[2]]
        self._log: list[tuple[float, float, float, float, float, float, float]] = []

    def advance(self) -> tuple[np.ndarray, np.ndarray]:
        """The current and wind of the next control interval (and the processes one step on).

        Returns
        -------
        current, wind : (2,) ndarray
            Velocities in the map frame in m/s.
        """
        sea, dt = self.plant.sea, self.plant.dt
        speed = max(0.0, sea.current_speed + self._b[0])
        heading = math.radians(sea.current_direction + self._b[1])
        current = np.array([speed * math.cos(heading), speed * math.sin(heading)])
        wind_speed = max(0.0, sea.wind_speed * (1.0 + sea.gust_intensity * self._b[2]))
        w_dir = math.radians(sea.wind_direction)
        wind = np.array([wind_speed * math.cos(w_dir), wind_speed * math.sin(w_dir)])
        z = self._rng.standard_normal(3)
        self._b = [
            gauss_markov(self._b[0], sea.current_speed_sigma, sea.current_speed_tau, dt, z[0]),
            gauss_markov(self._b[1], sea.current_direction_sigma, sea.current_direction_tau, dt, z[1]),
            gauss_markov(self._b[2], 1.0, sea.gust_tau, dt, z[2]),
        ]
        return current, wind

    def step(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The state one control interval later, in this interval's current and wind.

        Parameters
        ----------
        x : (6,) ndarray
            State (m, m, rad, m/s, m/s, rad/s).
        F : (m,) ndarray
            Applied thruster forces in N.

        Returns
        -------
        (6,) ndarray
        """
        current, wind = self.advance()
        p = self.plant
        tau = wind_load(p.vessel, x, wind, p.sea.windage) if p.sea.has_wind else [0.0, 0.0, 0.0]
        self._log.append((*current.tolist(), *wind.tolist(), *(float(t) for t in tau)))
        return np.asarray(p.function(x, F, current, wind)).ravel()

    def record(self) -> SeaRecord:
        """What the run met so far, one row per interval.

        Returns
        -------
        SeaRecord
        """
        a = np.array(self._log, dtype=float).reshape(-1, 7)
        return SeaRecord(current=a[:, 0:2].copy(), wind=a[:, 2:4].copy(), tau_wind=a[:, 4:7].copy())


class SeaPlant:
    """The disturbed plant of a mission: the compiled :func:`sea_plant_function` and its sea.

    Parameters
    ----------
    vessel : Vessel
    sea : Sea
    dt : float
        Control interval in s.
    substeps : int
        RK4 steps per interval.

    Attributes
    ----------
    function : codegen.NumpyFunction
        ``function(x, F, c, w) -> x`` (compiled when a C compiler is there).
    """

    def __init__(self, vessel: Vessel, sea: Sea, dt: float, substeps: int) -> None:
        from .codegen import NumpyFunction

        self.vessel, self.sea, self.dt = vessel, sea, float(dt)
        windage = sea.windage if sea.has_wind else None
        self.function = NumpyFunction(sea_plant_function(vessel, dt, substeps, windage))

    def run(self, seed: int) -> SeaRun:
        """The sea of the run with this seed.

        Parameters
        ----------
        seed : int

        Returns
        -------
        SeaRun
        """
        return SeaRun(self, seed)
