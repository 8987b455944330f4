"""The NMPC that knows it is being pushed (issue 24): a water-current observer and the NMPC that predicts in its estimate.

Two controller arms run in a sea (:mod:`~mpcgraph_lib.sea`): the NMPC unaware of it (model
mismatch, the paper's setting; ``Scenario.estimate = "none"``, the default) and, with
``estimate = "current"``, offset-free MPC in the sense of a disturbance model and observer:

* the disturbance is the water current ``V_c`` (2,) in the map frame (m/s), constant in the
  map frame as the plant's model has it;
* the NMPC's prediction model is the plant's own current model (the equations at the top of
  :mod:`~mpcgraph_lib.sea`, without wind), ``V_c`` entering as two more parameters
  ``p[14:16]`` of the compiled step (:func:`~mpcgraph_lib.ocp.transcribe` with ``current``, a
  separate compiled variant: the NMPC without the estimate is the same compiled code as
  before, bit for bit);
* :class:`CurrentObserver` updates the estimate once per sample from the measured state and
  the *commanded* thrust of the previous interval (the controller does not know the thrust
  noise; it is one of the things the estimate then absorbs, like the wind): the one-step
  prediction ``nu_hat_k = f_nu(x_{k-1}, F_{k-1}, V_hat)`` of the velocities ``[u, v, r]`` with
  the plant's integrator, its Jacobian ``J = d nu_hat / d V_c`` (3 x 2), and::

      V_hat <- V_hat + L * lstsq(J, nu_k - nu_hat_k),     L = 1 - exp(-dt / tau)

  a Gauss-Newton (one-step least-squares) correction applied with the fraction ``L``: on a
  model without mismatch the error of the estimate shrinks by ``(1 - L)`` per sample (time
  constant ``tau``), and with noise on the thrust the estimate is a first-order filter of the
  one-step estimates.  The estimate starts at zero (no seed, deterministic) and is held within
  ``max_speed``.

The observer's state rides in the NMPC's :class:`~mpcgraph_lib.mpc.WarmStart` (its
``observer``), which the run owns, so one :class:`CurrentAwareMPC` still serves every run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ConfigError, check_choice
from .mpc import MPCConfig, MPCResult, NodeMPC, WarmStart
from .ocp import NodeOCP, transcribe
from .terminal import TerminalIngredients
from .vessels import CASADI, Vessel, rk4_step

__all__ = [
    "ESTIMATES",
    "OBSERVER_TAU",
    "ObserverState",
    "CurrentObserver",
    "CurrentEstimating",
    "CurrentAwareMPC",
    "check_estimate",
    "check_observer_tau",
    "estimate_summary",
]

#: Values of ``Scenario.estimate``: the NMPC unaware of the sea, or with a current estimate.
ESTIMATES = ("none", "current")
#: Time constant of the observer in s (its gain ``L = 1 - exp(-dt / tau)``), see ``docs/decisions.md``.
OBSERVER_TAU = 1.0


def check_estimate(estimate: Any) -> str:
    """The estimate's name, checked.

    Parameters
    ----------
    estimate : str
        One of :data:`ESTIMATES`.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        For any other value (one line, naming ``estimate``).
    """
    return check_choice("estimate", estimate, ESTIMATES)


def check_observer_tau(tau: Any, name: str = "observer_tau") -> float:
    """The observer's time constant, checked.

    Parameters
    ----------
    tau : float
        Time constant in s; a positive, finite number.
    name : str, optional
        The setting's name in the error message.

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        For anything else (one line, naming the setting).
    """
    if not (isinstance(tau, (int, float)) and not isinstance(tau, bool) and math.isfinite(tau) and tau > 0):
        raise ConfigError(f"{name} must be a positive number of s, got {tau!r}", arguments=(name,))
    return float(tau)


@dataclass(frozen=True)
class ObserverState:
    """What the observer carries from one sample to the next.

    Attributes
    ----------
    current : (2,) ndarray
        Estimate of the water current ``V_c`` in the map frame in m/s.
    x : (6,) ndarray or None
        The measured state of the last sample (m, m, rad, m/s, m/s, rad/s); ``None`` at the start.
    F : (m,) ndarray or None
        The thrust commanded over the last interval in N; ``None`` when not known yet.
    """

    current: np.ndarray
    x: np.ndarray | None = None
    F: np.ndarray | None = None


class CurrentObserver:
    """The discrete current observer of the module docstring.

    Parameters
    ----------
    vessel : Vessel
        The model (the plant's, without wind).
    dt : float
        Sampling time in s.
    substeps : int
        RK4 steps of the observer's one-step prediction (the plant's ``plant_substeps``).
    tau : float, optional
        Time constant of the estimate in s (:data:`OBSERVER_TAU`).
    max_speed : float or None, optional
        Largest estimated current speed in m/s (the estimate is scaled back onto that circle);
        ``None``: the vessel's largest surge speed ``u_max``.
    """

    def __init__(
        self, vessel: Vessel, dt: float, substeps: int, tau: float = OBSERVER_TAU, max_speed: float | None = None
    ) -> None:
        import casadi as ca

        from .codegen import NumpyFunction
        from .sea import sea_derivative

        self.vessel, self.dt, self.tau = vessel, float(dt), check_observer_tau(tau, "tau")
        self.gain = 1.0 - math.exp(-self.dt / self.tau)
        self.max_speed = float(vessel.bounds.u_max if max_speed is None else max_speed)
        xs, Fs, cs = ca.SX.sym("x", 6), ca.SX.sym("F", vessel.n_thrusters), ca.SX.sym("c", 2)
        xn = rk4_step(lambda xx, FF: sea_derivative(vessel, xx, FF, cs, alg=CASADI), xs, Fs, self.dt, substeps)
        nu = xn[3:6]
        name = f"observer_{vessel.name.replace('-', '_')}"
        self._predict = NumpyFunction(ca.Function(name, [xs, Fs, cs], [nu, ca.jacobian(nu, cs)]))

    def start(self) -> ObserverState:
        """The state at the start of a run: no current estimated, nothing measured yet.

        Returns
        -------
        ObserverState
        """
        return ObserverState(np.zeros(2))

    def update(self, state: ObserverState | None, x: np.ndarray) -> ObserverState:
        """The estimate at the measured state ``x`` after the interval of ``state``.

        Parameters
        ----------
        state : ObserverState or None
            The last sample's (``None``: the start of a run).
        x : (6,) ndarray
            Measured state (m, m, rad, m/s, m/s, rad/s).

        Returns
        -------
        ObserverState
            The new estimate, with ``x`` as its last measurement and no command yet.
        """
        x = np.array(x, dtype=float)
        if state is None:
            return ObserverState(np.zeros(2), x)
        c = state.current
        if state.x is not None and state.F is not None:
            nu, J = self._predict(state.x, state.F, c)
            e = x[3:6] - np.asarray(nu).ravel()
            if np.all(np.isfinite(e)) and np.all(np.isfinite(J)):
                delta = np.linalg.lstsq(np.asarray(J), e, rcond=None)[0]
                c = c + self.gain * delta
                speed = float(np.hypot(c[0], c[1]))
                if speed > self.max_speed:
                    c = c * (self.max_speed / speed)
        return ObserverState(np.array(c, dtype=float), x)


class CurrentEstimating:
    """What an NMPC predicting in the observer's current estimate adds to its solver (a mixin).

    :class:`CurrentAwareMPC` (MPC-Graph's) and
    :class:`~mpcgraph_lib.tracking.CurrentAwareTrackingMPC` (the trajectory baseline's) put it
    before their NMPC class: a solve first updates the estimate from the warm start's observer
    state (:meth:`observe`), and the result's warm start carries the estimate, the measured
    state and the commanded thrust (:meth:`with_estimate`, :meth:`fallback`).  The class using
    it is built as ``Class(vessel, observer, config, terminal, qp_settings)`` (the NMPC's own
    arguments after the observer) and has a prediction model with the current as its parameters
    ``p[ocp.current]``.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    observer : CurrentObserver
        The observer (the plant's integrator and the gain).
    config : MPCConfig, optional
        Horizon, weights, solver.
    terminal : TerminalIngredients or None, optional
        The NMPC's terminal ingredients.
    qp_settings : HpipmSettings or None, optional
        HPIPM's settings for the ``sqp-hpipm`` path.

    Attributes
    ----------
    observer : CurrentObserver
        The observer.
    """

    observer: CurrentObserver

    def __init__(
        self,
        vessel: Vessel,
        observer: CurrentObserver,
        config: MPCConfig | None = None,
        terminal: TerminalIngredients | None = None,
        qp_settings: Any = None,
    ) -> None:
        self.observer = observer
        super().__init__(vessel, config, terminal, qp_settings)  # type: ignore[call-arg]

    def observe(self, x: np.ndarray, warm: WarmStart | None) -> ObserverState:
        """The current estimate at the measured state ``x``, updated from the run's observer state.

        Parameters
        ----------
        x : (6,) array
            Measured state (m, m, rad, m/s, m/s, rad/s).
        warm : WarmStart or None
            The run's warm start (its ``observer``); ``None`` at the start of a run.

        Returns
        -------
        ObserverState
        """
        return self.observer.update(warm.observer if warm is not None else None, x)

    def with_estimate(self, res: MPCResult, est: ObserverState) -> MPCResult:
        """``res`` with the estimate it used: its warm start carries the observer state and, when
        the solve succeeded, the plan's first thrust as the command; ``res.current`` is set.

        Parameters
        ----------
        res : MPCResult
            The solve's result (changed in place).
        est : ObserverState
            What :meth:`observe` returned for this solve.

        Returns
        -------
        MPCResult
            ``res``.
        """
        command = res.F.copy() if res.success else None
        res.warm = dataclasses.replace(res.warm or WarmStart(), observer=dataclasses.replace(est, F=command))
        res.current = est.current.copy()
        return res

    def fallback(self, x: np.ndarray, warm: WarmStart | None) -> tuple[np.ndarray, WarmStart | None]:
        """As :meth:`~mpcgraph_lib.mpc.NodeMPC.fallback`, the returned thrust kept as the observer's command.

        Parameters
        ----------
        x : (6,) array
            Current state (m, m, rad, m/s, m/s, rad/s).
        warm : WarmStart or None
            The run's warm start.

        Returns
        -------
        F : (m,) ndarray
            Thruster forces in N.
        warm : WarmStart
            The shifted warm start, its observer state holding ``x`` and ``F``.
        """
        F, nxt = super().fallback(x, warm)  # type: ignore[misc]
        obs = warm.observer if warm is not None and warm.observer is not None else self.observer.start()
        obs = dataclasses.replace(obs, x=np.array(x, dtype=float), F=np.array(F, dtype=float))
        return F, dataclasses.replace(nxt or WarmStart(), observer=obs)

    def predict(self, x: np.ndarray, F: np.ndarray, current: np.ndarray | None = None) -> np.ndarray:
        """One step of the prediction model in a current.

        Parameters
        ----------
        x : (6,) array
            State (m, m, rad, m/s, m/s, rad/s).
        F : (m,) array
            Thruster forces in N, held over the interval.
        current : (2,) array, optional
            Water current in the map frame in m/s (default zero).

        Returns
        -------
        (6,) ndarray
            The predicted state after ``dt``.
        """
        c = np.zeros(2) if current is None else np.asarray(current, dtype=float)
        return np.array(self.ocp.step(x, F, c)).ravel()  # type: ignore[attr-defined]


class CurrentAwareMPC(CurrentEstimating, NodeMPC):
    """The NMPC with a current estimate: :class:`~mpcgraph_lib.mpc.NodeMPC` predicting in ``V_hat``.

    Its problem is :func:`~mpcgraph_lib.ocp.transcribe` with ``current=True`` (parameters
    ``p[14:16]`` the current, map frame, m/s), compiled under its own name; each :meth:`solve`
    first updates the observer from the warm start's observer state, and the warm start it
    returns carries the estimate and the measured state, and, from :meth:`fallback` or a plan,
    the commanded thrust.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    observer : CurrentObserver
        The observer (the plant's integrator and the gain).
    config : MPCConfig, optional
        Horizon, weights, solver.
    terminal : TerminalIngredients or None, optional
        Chen–Allgöwer ingredients (their region and weight, designed in calm water, are used as
        they are).
    qp_settings : HpipmSettings or None, optional
        HPIPM's settings for the ``sqp-hpipm`` path.
    """

    _kind = "_current"

    def _transcribe(self, vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None) -> NodeOCP:
        return transcribe(vessel, config, terminal, current=True)

    def parameters(
        self,
        x: np.ndarray,
        rect: np.ndarray,
        ref: np.ndarray,
        heading: float,
        goal_node: bool = False,
        current: np.ndarray | None = None,
    ) -> np.ndarray:
        """The parameters ``p`` (16,): those of :meth:`NodeMPC.parameters` and the current.

        Parameters
        ----------
        x, rect, ref, heading, goal_node : as in :meth:`~mpcgraph_lib.mpc.NodeMPC.parameters`
            Measured state (m, m, rad, m/s, m/s, rad/s), node (m), target origin (m) and
            heading (rad), goal node.
        current : (2,) array, optional
            Water current in the map frame in m/s (default zero).

        Returns
        -------
        (16,) ndarray
        """
        c = np.zeros(2) if current is None else np.asarray(current, dtype=float)
        return np.concatenate([super().parameters(x, rect, ref, heading, goal_node), c])

    def solve(
        self,
        x: np.ndarray,
        rect: np.ndarray,
        ref: np.ndarray,
        heading: float,
        goal_node: bool = False,
        warm: WarmStart | None = None,
    ) -> MPCResult:
        """Update the current estimate, then solve the NMPC predicting in it.

        Parameters
        ----------
        x, rect, ref, heading, goal_node : as in :meth:`~mpcgraph_lib.mpc.NodeMPC.solve`
            Measured state (m, m, rad, m/s, m/s, rad/s), node (m), target origin (m) and
            heading (rad), goal node.
        warm : WarmStart, optional
            The previous result's warm start (with the observer's state); ``None`` at the start.

        Returns
        -------
        MPCResult
            ``current`` is the estimate used (map frame, m/s); the warm start carries it, with
            the plan's first thrust as the command when the solve succeeded.
        """
        x = np.asarray(x, dtype=float)
        est = self.observe(x, warm)
        p = self.parameters(x, rect, ref, heading, goal_node, est.current)
        switched = warm is None or warm.p is None or not np.array_equal(p[6:14], warm.p[6:14])
        return self.with_estimate(self._solve_parameters(x, p, warm, switched), est)


def estimate_summary(
    estimate: str, observer: CurrentObserver | None = None, series: np.ndarray | None = None, tau: float = OBSERVER_TAU
) -> dict[str, Any]:
    """The ``estimate`` section of a ``summary.json``.

    Parameters
    ----------
    estimate : str
        The scenario's estimate (:data:`ESTIMATES`).
    observer : CurrentObserver or None, optional
        The mission's observer (its gain and time constant are recorded); ``None``: only
        ``tau`` is.
    series : (K, 2) ndarray or None, optional
        A run's estimates (:attr:`~mpcgraph_lib.simulate.Run.current_estimate`, map frame, m/s):
        the last finite one is recorded as ``final_current_m_s``.
    tau : float, optional
        Without ``observer``: the time constant in s of the observer the scenario's missions
        get (its ``observer_tau``).

    Returns
    -------
    dict
        ``{"mode": "none"}`` or the mode with the observer's ``tau_s``, ``gain`` and
        ``max_speed_m_s`` (and ``final_current_m_s``).
    """
    out: dict[str, Any] = {"mode": estimate}
    if estimate == "current":
        out["what"] = "water current V_c in the map frame (m/s), a parameter of the NMPC's prediction model"
        if observer is not None:
            out |= {"tau_s": observer.tau, "gain": observer.gain, "max_speed_m_s": observer.max_speed}
        else:  # a study's summary: the observer that prepare builds
            out["tau_s"] = float(tau)
        if series is not None:
            finite = series[np.all(np.isfinite(series), axis=1)]
            out["final_current_m_s"] = finite[-1].tolist() if len(finite) else None
    return out
