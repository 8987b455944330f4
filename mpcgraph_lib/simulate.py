"""The closed loop: plant, actuator noise and saturation, node switching, recovery, outcome (spec 5.5-5.6).

Every ``dt`` the NMPC of the current node computes thruster forces; they are held over the
interval (zero-order hold) while the plant, the same Fossen model, is integrated with
``plant_substeps`` RK4 steps.  In a noisy run the applied force is
``sat(F_cmd + w, +-saturation)`` with white Gaussian ``w`` whose power is the measured signal
power of ``F_cmd`` divided by the SNR (MATLAB ``awgn(..., 'measured')``), unknown to the MPC.

Switching (sequential composition): as soon as the vessel is inside ``Po[current]`` it
switches to that node.  Recovery (Sec. V.A.2): if the vessel is outside its current node, it
continues from the node with the lowest cost-to-go that contains it, with the same policy.
Outcome: ``goal`` when in the goal node within ``goal_side / 2`` of the goal point;
``collision`` when the position is in an obstacle; ``left_workspace``; ``timeout`` after
``t_max``; ``solver`` when the MPC fails for a whole horizon and no plan is left.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError
from .graph import NeighborhoodGraph, build_graph, config_for_map
from .maps import Map, load_map
from .mpc import NodeMPC
from .policy import Policy, plan
from .scenarios import Scenario
from .terminal import NoTerminalIngredients, TerminalIngredients, terminal_ingredients
from .vessels import CASADI, Vessel, load_vessel, rk4_step, state_derivative

__all__ = [
    "Mission",
    "Run",
    "ActuatorNoise",
    "prepare",
    "run_mission",
    "violations",
    "closed_loop_cost",
    "OUTCOMES",
    "RECT_TOL",
    "MAX_SNR_DB",
    "VIOLATION_TOL",
]

#: A position within this distance (m) of its current node still counts as inside it: the
#: solver meets the softened rectangle constraint only to its tolerance.
RECT_TOL = 1e-3

#: Tolerance of :func:`violations` in each constraint's unit (m, m/s, rad/s, N): the NMPC
#: predicts with one RK4 step per interval while the plant takes ten, so an active bound can be
#: exceeded by O(1e-4) between what was predicted and what happened.
VIOLATION_TOL = 1e-3

#: Largest SNR magnitude in dB (:class:`ActuatorNoise`): 10^30 either way is noise-free or
#: pure noise for any thrust, and far from float overflow (10^308).
MAX_SNR_DB = 300.0

#: Possible values of :attr:`Run.reason`.
OUTCOMES = ("goal", "collision", "left_workspace", "timeout", "solver")


@dataclass
class Mission:
    """A prepared scenario: map, vessel, graph, policy, terminal ingredients and the NMPC.

    Built once by :func:`prepare` and shared by every run of a study ("same map with the
    same nodes").

    Attributes
    ----------
    scenario : Scenario
    map : Map
    vessel : Vessel
    graph : NeighborhoodGraph
    policy : Policy
    terminal : TerminalIngredients or None
        ``None`` when the vessel has none (not stabilizable).
    terminal_reason : str
        Why there are no terminal ingredients (empty when there are).
    mpc : NodeMPC
    """

    scenario: Scenario
    map: Map
    vessel: Vessel
    graph: NeighborhoodGraph
    policy: Policy
    terminal: TerminalIngredients | None
    terminal_reason: str
    mpc: NodeMPC
    _plant: Any = field(default=None, repr=False)

    @property
    def goal_tolerance(self) -> float:
        """Success radius around the goal point in m (half the goal square's side)."""
        return 0.5 * self.policy.goal_side

    def plant_step(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """Integrate the plant over one control interval (zero-order hold).

        Parameters
        ----------
        x : (6,) array
            State ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s.
        F : (m,) array
            Applied thruster forces in N.

        Returns
        -------
        (6,) ndarray
            The state after ``dt`` (``plant_substeps`` RK4 steps).
        """
        if self._plant is None:
            import casadi as ca

            xs = ca.SX.sym("x", 6)
            Fs = ca.SX.sym("F", self.vessel.n_thrusters)
            f = lambda a, b: state_derivative(self.vessel, a, b, CASADI)  # noqa: E731
            self._plant = ca.Function(
                "plant", [xs, Fs], [rk4_step(f, xs, Fs, self.scenario.mpc.dt, self.scenario.plant_substeps)]
            )
        return np.array(self._plant(x, F)).ravel()


#: How the noise power is measured: over the commanded vector (``awgn`` on the vector of all
#: thrusters) or thruster by thruster (``awgn`` on each thruster's command).
NOISE_POWER = ("pooled", "per-thruster")


@dataclass(frozen=True)
class ActuatorNoise:
    """Additive white thrust noise at a given SNR, then saturation (spec 3.6).

    The noise power is the *measured* power of the command divided by the SNR, as MATLAB's
    ``awgn(F, snr, 'measured')``; the paper's noise model is not stated beyond "SNR = 1", so
    its readings are settings (notebook 08 compares them).

    Attributes
    ----------
    snr : float
        Signal-to-noise ratio (linear power ratio, or dB if ``snr_db``).
    saturation : float
        Applied forces are clipped to ``[-saturation, saturation]`` N.
    snr_db : bool
        Read ``snr`` in dB (MATLAB ``awgn`` convention): 0 dB is an SNR of 1, negative values
        mean more noise than signal; at most :data:`MAX_SNR_DB` in magnitude.
    power : str
        ``"pooled"``: one noise power for all thrusters, ``mean(F_cmd^2) / SNR`` (N^2);
        ``"per-thruster"``: thruster ``j`` gets ``F_cmd[j]^2 / SNR``.
    hold : int
        The unit-variance draw is held for this many control intervals (1: white noise at the
        sampling rate); its scale follows the measured command power at every step.
    """

    snr: float
    saturation: float = 25.0
    snr_db: bool = False
    power: str = "pooled"
    hold: int = 1

    def __post_init__(self) -> None:
        for name in ("snr", "saturation"):
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                number = math.nan
            if isinstance(value, bool) or not math.isfinite(number):
                raise ConfigError(f"{name} must be a finite number, got {value!r}", arguments=(name,))
            object.__setattr__(self, name, number)
        if not self.snr_db and self.snr <= 0:
            raise ConfigError(
                f"snr must be a positive number (linear power ratio), got {self.snr!r}", arguments=("snr",)
            )
        if self.snr_db and abs(self.snr) > MAX_SNR_DB:
            raise ConfigError(
                f"snr in dB must lie in [-{MAX_SNR_DB:g}, {MAX_SNR_DB:g}] (beyond, 10^(snr/10) is no usable "
                f"power ratio), got {self.snr!r}",
                arguments=("snr",),
            )
        if self.saturation <= 0:
            raise ConfigError(f"saturation must be a positive number of newtons, got {self.saturation!r}")
        if self.power not in NOISE_POWER:
            raise ConfigError(f"power must be one of {', '.join(NOISE_POWER)}, got {self.power!r}")
        if isinstance(self.hold, bool) or not isinstance(self.hold, (int, np.integer)) or self.hold < 1:
            raise ConfigError(f"hold must be a positive whole number of control intervals, got {self.hold!r}")
        object.__setattr__(self, "hold", int(self.hold))

    @classmethod
    def for_scenario(cls, scenario: Scenario, snr: float, snr_db: bool = False) -> ActuatorNoise:
        """The noise of a scenario's noisy runs: its saturation and noise model at a given SNR.

        Parameters
        ----------
        scenario : Scenario
            Gives ``saturation`` (N), ``noise_power`` and ``noise_hold``.
        snr : float
            Signal-to-noise ratio (linear, or dB with ``snr_db``).
        snr_db : bool, optional
            Read ``snr`` in dB.

        Returns
        -------
        ActuatorNoise
        """
        return cls(snr, scenario.saturation, snr_db=snr_db, power=scenario.noise_power, hold=scenario.noise_hold)

    @property
    def snr_linear(self) -> float:
        """The SNR as a linear power ratio."""
        return 10 ** (self.snr / 10) if self.snr_db else float(self.snr)

    def sigma(self, F_cmd: np.ndarray) -> np.ndarray:
        """Standard deviation of the noise on each thruster in N.

        Parameters
        ----------
        F_cmd : (m,) array
            Commanded thruster forces in N.

        Returns
        -------
        (m,) ndarray
            ``sqrt(mean(F_cmd^2) / SNR)`` on every thruster (pooled) or ``|F_cmd| / sqrt(SNR)``
            (per thruster), in N.
        """
        F_cmd = np.asarray(F_cmd, dtype=float)
        power = F_cmd**2 if self.power == "per-thruster" else np.full(F_cmd.shape, np.mean(F_cmd**2))
        return np.sqrt(power / self.snr_linear)

    def apply(self, F_cmd: np.ndarray, rng: np.random.Generator, z: np.ndarray | None = None) -> np.ndarray:
        """Applied forces ``sat(F_cmd + sigma(F_cmd) z)`` with ``z ~ N(0, I)``.

        Parameters
        ----------
        F_cmd : (m,) array
            Commanded thruster forces in N.
        rng : numpy.random.Generator
            Source of the noise (drawn from when ``z`` is not given).
        z : (m,) array, optional
            A unit-variance draw to use instead of a fresh one (a held draw).

        Returns
        -------
        (m,) ndarray
            Applied forces in N, within ``[-saturation, saturation]``.
        """
        if z is None:
            z = rng.standard_normal(np.shape(F_cmd))
        return np.clip(F_cmd + self.sigma(F_cmd) * z, -self.saturation, self.saturation)

    def process(self, rng: np.random.Generator) -> Callable[[np.ndarray], np.ndarray]:
        """The noise of one run: a function from the command to the applied forces, step by step.

        A fresh unit draw every :attr:`hold` calls (with ``hold = 1`` the same draws as calling
        :meth:`apply` at every step).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the noise (seeded per run).

        Returns
        -------
        callable
            ``F_applied = f(F_cmd)``, forces in N.
        """
        state: dict[str, Any] = {"k": 0, "z": None}

        def step(F_cmd: np.ndarray) -> np.ndarray:
            if state["k"] % self.hold == 0:
                state["z"] = rng.standard_normal(np.shape(F_cmd))
            state["k"] += 1
            return self.apply(F_cmd, rng, state["z"])

        return step


@dataclass
class Run:
    """One closed-loop mission.

    Row ``k`` of the state arrays is the state at ``t_k = k dt``; row ``k`` of the input arrays
    is held over ``[t_k, t_k + dt)`` (there are ``steps`` inputs and ``steps + 1`` states).

    Attributes
    ----------
    t : (K+1,) ndarray
        Times in s.
    X : (K+1, 6) ndarray
        States ``[x, y, psi, u, v, r]`` in m, m, rad, m/s, m/s, rad/s.
    node : (K+1,) int ndarray
        Node active at ``t_k`` (after switching); the goal node is ``policy.goal_id``.
    F_cmd : (K, m) ndarray
        Thruster forces computed by the MPC in N.
    F_applied : (K, m) ndarray
        Forces applied to the plant in N (``F_cmd`` in a noise-free run).
    solve_ms : (K,) ndarray
        MPC solve time per step in ms.
    mpc_ok : (K,) bool ndarray
        Whether the solve succeeded (else the shifted previous plan was applied).
    slack : (K,) ndarray
        Largest softened-constraint slack of each plan.
    prediction : (K, N+1, 2) ndarray or None
        Predicted positions of each plan in m.
    success : bool
    reason : str
        One of :data:`OUTCOMES`.
    recoveries : int
        Times the vessel was found outside its node and continued from another node.
    outside_steps : int
        Steps spent outside every node (kept on the last node; soft constraints pull back).
    seed : int
    snr : float or None
    """

    t: np.ndarray
    X: np.ndarray
    node: np.ndarray
    F_cmd: np.ndarray
    F_applied: np.ndarray
    solve_ms: np.ndarray
    mpc_ok: np.ndarray
    slack: np.ndarray
    prediction: np.ndarray | None
    success: bool
    reason: str
    recoveries: int
    outside_steps: int
    seed: int
    snr: float | None

    @property
    def steps(self) -> int:
        """Number of control steps."""
        return int(len(self.F_cmd))

    @property
    def sim_time(self) -> float:
        """Simulated time in s."""
        return float(self.t[-1])


def prepare(scenario: Scenario) -> Mission:
    """Build the map, vessel, graph, policy, terminal ingredients and NMPC of a scenario.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    Mission

    Raises
    ------
    MpcGraphError
        Bad map, vessel, settings, or an impossible start/goal.
    """
    m = load_map(scenario.map)
    v = load_vessel(scenario.vessel)
    g = build_graph(m, config_for_map(m, **scenario.graph), seed=scenario.graph_seed)
    sx, sy, spsi = scenario.start
    pol = plan(g, (sx, sy), scenario.goal, m)
    Q, R = scenario.mpc.weights(v)
    term: TerminalIngredients | None = None
    reason = ""
    if scenario.mpc.terminal == "lqr":
        try:
            term = terminal_ingredients(v, Q, R)
        except NoTerminalIngredients as exc:
            reason = str(exc)
    else:
        reason = "terminal = 'scaled-q' in the MPC configuration"
    mpc = NodeMPC(v, scenario.mpc, term)
    return Mission(
        scenario=scenario, map=m, vessel=v, graph=g, policy=pol, terminal=term, terminal_reason=reason, mpc=mpc
    )


def _inside(rect: np.ndarray, x: float, y: float, tol: float = 0.0) -> bool:
    return rect[0] - tol <= x <= rect[2] + tol and rect[1] - tol <= y <= rect[3] + tol


def run_mission(
    mission: Mission,
    seed: int = 0,
    noise: ActuatorNoise | None = None,
    record_predictions: bool = True,
    x0: np.ndarray | None = None,
    until_node: int | None = None,
    t_max: float | None = None,
) -> Run:
    """Simulate one mission in closed loop.

    Parameters
    ----------
    mission : Mission
        From :func:`prepare`.
    seed : int, optional
        Seed of the actuator noise (unused without noise).
    noise : ActuatorNoise, optional
        Thrust noise and saturation; ``None`` for a nominal run.
    record_predictions : bool, optional
        Keep the predicted positions of every plan (for figures and recordings).
    x0 : (6,) array, optional
        Initial state ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s); default: the
        scenario's start pose at rest.  The first node is the best node containing it.
    until_node : int, optional
        Stop with success (``reason = "goal"``) as soon as the vessel is inside this node
        instead of at the goal: a single funnel of the sequential composition.
    t_max : float, optional
        Time limit in s (default: the scenario's).

    Returns
    -------
    Run
    """
    sc, pol, mpc = mission.scenario, mission.policy, mission.mpc
    rng = np.random.default_rng(seed)
    dt = sc.mpc.dt
    k_max = int(math.ceil((sc.t_max if t_max is None else t_max) / dt))
    if x0 is None:
        x = np.array([sc.start[0], sc.start[1], sc.start[2], 0.0, 0.0, 0.0])
        node = pol.route[0]
    else:
        x = np.asarray(x0, dtype=float).copy()
        node = pol.best_node_containing(x[0], x[1])
        if node < 0:
            raise ConfigError(f"initial position ({x[0]:g}, {x[1]:g}) is in no node of the graph")
    goal_id = pol.goal_id
    rects, nxt = pol.rects, pol.next_node
    tol = mission.goal_tolerance
    mpc.reset()
    disturb = noise.process(rng) if noise is not None else None
    X, nodes, Fc, Fa, sms, oks, slk, preds = [x.copy()], [], [], [], [], [], [], []
    recoveries = outside = fails_in_row = 0
    reason = "timeout"
    for k in range(k_max + 1):
        # invariant: len(X) == k + 1 == len(Fc) + 1; every iteration appends one node
        px, py = float(x[0]), float(x[1])
        nodes.append(node)
        if not np.all(np.isfinite(x)):
            reason = "solver"
            break
        if mission.map.in_obstacle(px, py):
            reason = "collision"
            break
        if not mission.map.in_workspace(px, py):
            reason = "left_workspace"
            break
        while node != goal_id and _inside(rects[nxt[node]], px, py):
            node = int(nxt[node])
        if not _inside(rects[node], px, py, RECT_TOL):
            best = pol.best_node_containing(px, py)
            if best >= 0:
                node = best
                recoveries += 1
                while node != goal_id and _inside(rects[nxt[node]], px, py):
                    node = int(nxt[node])
            else:
                outside += 1
        nodes[-1] = node
        if until_node is not None:
            if _inside(rects[until_node], px, py):
                reason = "goal"
                break
        elif node == goal_id and math.hypot(px - pol.goal[0], py - pol.goal[1]) <= tol:
            reason = "goal"
            break
        if k == k_max:
            break
        try:
            res = mpc.solve(x, rects[node], pol.ref[node], float(pol.heading[node]), goal_node=node == goal_id)
        except Exception as exc:  # noqa: BLE001 - a crashing solve is a failed solve, not a crashed study
            res = _failed_result(mission, x, exc)
        ok = bool(res.success and np.all(np.isfinite(res.F)))
        if ok:
            F, fails_in_row = res.F, 0
        else:
            fails_in_row += 1
            if fails_in_row > sc.mpc.horizon:
                reason = "solver"
                break
            F = mpc.fallback(x)
        Fap = disturb(F) if disturb is not None else F
        Fc.append(F.copy())
        Fa.append(Fap)
        sms.append(res.solve_s * 1e3)
        oks.append(ok)
        slk.append(res.slack_max)
        if record_predictions:
            preds.append(res.X[:, :2].copy())
        x = mission.plant_step(x, Fap)
        X.append(x.copy())
    m_thr = mission.vessel.n_thrusters
    n_in = len(Fc)
    return Run(
        t=np.arange(n_in + 1) * dt,
        X=np.array(X),
        node=np.array(nodes, dtype=np.int64),
        F_cmd=np.array(Fc).reshape(n_in, m_thr),
        F_applied=np.array(Fa).reshape(n_in, m_thr),
        solve_ms=np.array(sms),
        mpc_ok=np.array(oks, dtype=bool),
        slack=np.array(slk),
        prediction=np.array(preds) if record_predictions and preds else None,
        success=reason == "goal",
        reason=reason,
        recoveries=recoveries,
        outside_steps=outside,
        seed=int(seed),
        snr=None if noise is None else float(noise.snr),
    )


def _failed_result(mission: Mission, x: np.ndarray, exc: BaseException) -> Any:
    from .mpc import MPCResult

    N, m = mission.scenario.mpc.horizon, mission.vessel.n_thrusters
    return MPCResult(
        F=np.zeros(m),
        X=np.repeat(x[None, :], N + 1, axis=0),
        U=np.zeros((N, m)),
        success=False,
        status=f"exception: {type(exc).__name__}: {exc}".splitlines()[0],
        solve_s=0.0,
        slack_max=0.0,
    )


def violations(run: Run, mission: Mission, tol: float = VIOLATION_TOL) -> dict[str, int]:
    """Count constraint violations along a run.

    ``rect``: steps whose next position leaves the node the MPC planned for (20a); ``u`` and
    ``r``: logged states outside the surge and yaw-rate bounds (20b-c); ``F``: commanded forces
    outside the thrust bounds (20d).

    Parameters
    ----------
    run : Run
    mission : Mission
    tol : float, optional
        Tolerance in each constraint's own unit (m, m/s, rad/s, N).

    Returns
    -------
    dict
        ``{"rect": int, "u": int, "r": int, "F": int}``
    """
    b = mission.vessel.bounds
    rects = mission.policy.rects
    n = run.steps
    rect = sum(0 if _inside(rects[run.node[k]], run.X[k + 1, 0], run.X[k + 1, 1], tol) else 1 for k in range(n))
    u = int(np.sum((run.X[:, 3] < b.u_min - tol) | (run.X[:, 3] > b.u_max + tol)))
    r = int(np.sum((run.X[:, 5] < b.r_min - tol) | (run.X[:, 5] > b.r_max + tol)))
    F = int(np.sum(np.any((run.F_cmd < b.F_min - tol) | (run.F_cmd > b.F_max + tol), axis=1)))
    return {"rect": int(rect), "u": u, "r": r, "F": F}


def closed_loop_cost(run: Run, mission: Mission) -> float:
    """The NMPC stage cost accumulated along the actual trajectory.

    ``sum_k dt (x~_k^T Q x~_k + F_k^T R F_k)`` with ``x~_k`` the error state in the target frame
    of the node active at step k: the number the NMPC minimises, measured on what happened.
    Used to compare solver configurations on the same mission.

    Parameters
    ----------
    run : Run
    mission : Mission

    Returns
    -------
    float
    """
    sc, pol = mission.scenario, mission.policy
    Qd, Rd = sc.mpc.weights(mission.vessel)
    k = np.arange(run.steps)
    n = run.node[k]
    ref, h = pol.ref[n], pol.heading[n]
    X = run.X[k]
    c, s = np.cos(h), np.sin(h)
    dx, dy = X[:, 0] - ref[:, 0], X[:, 1] - ref[:, 1]
    e = np.column_stack(
        [c * dx + s * dy, -s * dx + c * dy, (X[:, 2] - h + np.pi) % (2 * np.pi) - np.pi, X[:, 3], X[:, 4], X[:, 5]]
    )
    F = run.F_cmd[k]
    return float(sc.mpc.dt * (np.sum(e * e * Qd) + np.sum(F * F * Rd)))
