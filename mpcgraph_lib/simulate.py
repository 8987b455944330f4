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
``t_max``; ``solver`` when the MPC fails for a whole horizon and no plan is left.  With the
scenario's ``footprint = "hull"`` (:mod:`~mpcgraph_lib.footprint`), ``collision`` and
``left_workspace`` are tested with the hull polygon at the sample's pose instead of the
position.
With a scenario's ``sea`` (:mod:`~mpcgraph_lib.sea`) the plant is integrated in its
current and wind (seeded by the run's seed on a stream of its own); the NMPC does not know them,
unless the scenario's ``estimate`` is ``"current"`` (:mod:`~mpcgraph_lib.estimate`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .codegen import NumpyFunction
from .errors import ConfigError, PlanningError
from .estimate import CurrentAwareMPC, CurrentObserver
from .footprint import HullCheck
from .graph import NeighborhoodGraph
from .maps import Map
from .mpc import MPCResult, NodeMPC, WarmStart
from .noise import MAX_SNR_DB, NOISE_POWER, ActuatorNoise
from .policy import Policy, plan
from .scenarios import Scenario, scenario_graph
from .sea import SeaPlant
from .terminal import TerminalIngredients, terminal_for
from .vessels import CASADI, Vessel, discrete_step, error_state, load_vessel

__all__ = [
    "Mission",
    "Run",
    "ActuatorNoise",
    "Controller",
    "NodeMPCController",
    "plant_function",
    "prepare",
    "run_mission",
    "violations",
    "closed_loop_cost",
    "path_deviation",
    "failed_result",
    "WarmStartedController",
    "OUTCOMES",
    "RECT_TOL",
    "MAX_SNR_DB",
    "NOISE_POWER",
    "VIOLATION_TOL",
]

#: A position within this distance (m) of its current node still counts as inside it: the
#: solver meets the softened rectangle constraint only to its tolerance.
RECT_TOL = 1e-3

#: Tolerance of :func:`violations` in each constraint's unit (m, m/s, rad/s, N): the NMPC
#: predicts with one RK4 step per interval while the plant takes ten, so an active bound can be
#: exceeded by O(1e-4) between what was predicted and what happened.
VIOLATION_TOL = 1e-3

#: Possible values of :attr:`Run.reason`.
OUTCOMES = ("goal", "collision", "left_workspace", "timeout", "solver")


@dataclass(frozen=True)
class Mission:
    """A prepared scenario: map, vessel, graph, policy, terminal ingredients, the NMPC and the plant.

    Built once by :func:`prepare` and shared, unchanged, by every run of a study ("same map
    with the same nodes"); what changes along a run (the NMPC's warm start) lives in the run's
    controller (:class:`NodeMPCController`).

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
        With ``estimate = "current"``, an :class:`~mpcgraph_lib.estimate.CurrentAwareMPC`.
    plant : codegen.NumpyFunction
        ``plant(x, F) -> x`` after ``dt``: :func:`~mpcgraph_lib.vessels.discrete_step` with
        ``plant_substeps`` RK4 steps (the CasADi function of :func:`plant_function`, compiled
        and called on numpy arrays; its ``f`` is the CasADi function).
    sea_plant : sea.SeaPlant or None
        The plant in the scenario's current and wind (:mod:`~mpcgraph_lib.sea`); ``None`` in
        calm water, where :attr:`plant` alone is integrated.
    """

    scenario: Scenario
    map: Map
    vessel: Vessel
    graph: NeighborhoodGraph
    policy: Policy
    terminal: TerminalIngredients | None
    terminal_reason: str
    mpc: NodeMPC
    plant: Any = field(repr=False)
    sea_plant: Any = field(default=None, repr=False)

    @functools.cached_property
    def hull(self) -> HullCheck | None:
        """The hull's outcome test when the scenario's footprint is ``"hull"``, else ``None``."""
        if self.scenario.footprint != "hull":
            return None
        return HullCheck(self.map, self.vessel.length, self.vessel.beam)

    @functools.cached_property
    def free_rects(self) -> np.ndarray:
        """Whether each policy rectangle, closed, lies in the workspace and meets no obstacle.

        Rectangles are unions of free grid cells (:mod:`~mpcgraph_lib.cellgrid`), so this holds
        for every node; it is checked here once, with the map's own geometry, so that the
        closed loop may skip the exact obstacle and workspace tests while the vessel is inside
        its current node (:func:`_outcome`) without trusting the construction.  With the hull
        footprint, a rectangle counts as free when every point of it lies farther than the
        footprint radius from land and the workspace's edge
        (:meth:`~mpcgraph_lib.footprint.HullCheck.clear_rects`): the hull of a vessel whose
        centre is inside is then in free water.

        Returns
        -------
        (n,) bool ndarray
        """
        import shapely

        if self.hull is not None:
            return self.hull.clear_rects(self.policy.rects)
        boxes = shapely.box(*np.asarray(self.policy.rects, dtype=float).T)
        return np.asarray(shapely.covers(self.map.workspace, boxes) & ~shapely.intersects(self.map.obstacles, boxes))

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
        return self.plant(x, F).ravel()


def plant_function(vessel: Vessel, dt: float, substeps: int) -> Any:
    """The plant of the closed loop as a CasADi function (zero-order hold over ``dt``).

    Parameters
    ----------
    vessel : Vessel
        The vessel model.
    dt : float
        Control interval in s.
    substeps : int
        RK4 steps per interval.

    Returns
    -------
    casadi.Function
        ``plant(x[6], F[m]) -> x[6]`` (:func:`~mpcgraph_lib.vessels.discrete_step`).
    """
    import casadi as ca

    xs = ca.SX.sym("x", 6)
    Fs = ca.SX.sym("F", vessel.n_thrusters)
    return ca.Function("plant", [xs, Fs], [discrete_step(vessel, xs, Fs, dt, substeps, CASADI)])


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
    recovery_steps : (recoveries,) int ndarray
        The steps ``k`` at which the recoveries took place (the vessel at ``X[k]``).
    sea : sea.SeaRecord or None
        Current, wind and wind load of every interval; ``None`` in calm water.
    current_estimate : (K, 2) ndarray or None
        The NMPC's current estimate at each step (map frame, m/s; NaN where a solve raised);
        ``None`` without an estimate.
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
    recovery_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    sea: Any = None
    current_estimate: np.ndarray | None = None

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
    m, _, g = scenario_graph(scenario)
    v = load_vessel(scenario.vessel)
    sx, sy, spsi = scenario.start
    pol = plan(g, (sx, sy), scenario.goal, m)
    _check_goal_square(pol, scenario.mpc.margin[0], g.params.config.footprint_radius)
    term, reason = terminal_for(v, scenario.mpc)
    if scenario.estimate == "none":
        mpc = NodeMPC(v, scenario.mpc, term)
    else:
        mpc = CurrentAwareMPC(
            v, CurrentObserver(v, scenario.mpc.dt, scenario.plant_substeps, scenario.observer_tau), scenario.mpc, term
        )
    plant = NumpyFunction(plant_function(v, scenario.mpc.dt, scenario.plant_substeps))
    sea = None if scenario.sea is None else SeaPlant(v, scenario.sea, scenario.mpc.dt, scenario.plant_substeps)
    return Mission(
        scenario=scenario,
        map=m,
        vessel=v,
        graph=g,
        policy=pol,
        terminal=term,
        terminal_reason=reason,
        mpc=mpc,
        plant=plant,
        sea_plant=sea,
    )


def _check_goal_square(pol: Policy, margin: float, footprint: float) -> None:
    """Refuse a goal square no wider than twice the NMPC's rectangle margin (m): the centre could not enter it.

    The goal square shrinks near land (with the hull footprint, to keep the footprint radius
    ``footprint`` (m) from it); the NMPC keeps the centre ``margin`` inside its node, so a
    square of side ``2 margin`` or less would leave the vessel waiting at its edge until the
    time limit.
    """
    if pol.goal_side > 2 * margin:
        return
    hull = f" (with the hull's footprint radius {footprint:.3g} m kept from land)" if footprint > 0 else ""
    raise PlanningError(
        f"goal ({pol.goal[0]:g}, {pol.goal[1]:g}): its goal square is {pol.goal_side:.3g} m wide{hull}, no wider "
        f"than twice the NMPC's rectangle margin ({margin:g} m), so the vessel could not enter it; choose a goal "
        "farther from land or a smaller margin"
    )


def _inside(rect: np.ndarray, x: float, y: float, tol: float = 0.0) -> bool:
    return rect[0] - tol <= x <= rect[2] + tol and rect[1] - tol <= y <= rect[3] + tol


class Controller(Protocol):
    """What the closed loop asks of a controller: the seam where another controller plugs in.

    :func:`run_mission` owns the plant, the noise, node switching and the outcome; at every
    control step it hands the controller the measured state and the active node of the policy
    and applies the first input of the returned plan.  A controller object belongs to one run
    (it may keep state from step to step, like the NMPC's warm start); make a new one per run.
    """

    def control(self, x: np.ndarray, node: int) -> MPCResult:
        """The plan at state ``x`` (m, m, rad, m/s, m/s, rad/s) in node ``node`` of the policy.

        Parameters
        ----------
        x : (6,) ndarray
            Measured state.
        node : int
            Active node of ``mission.policy`` (after switching).

        Returns
        -------
        MPCResult
            ``F`` is applied when ``success`` and finite; ``X`` is recorded as the prediction.
        """
        ...

    def fallback(self, x: np.ndarray) -> np.ndarray:
        """Thruster forces in N to apply after a failed :meth:`control` at state ``x``.

        Parameters
        ----------
        x : (6,) ndarray
            Measured state (m, m, rad, m/s, m/s, rad/s).

        Returns
        -------
        (m,) ndarray
        """
        ...


class WarmStartedController:
    """What the closed loop's NMPC controllers share: the warm start carried from step to step,
    a solve that raises counted as a failed solve, and the fallback to the last good plan.

    A subclass provides :attr:`mission`, :attr:`solver` (the NMPC whose ``fallback`` shifts the
    plan) and :attr:`warm`, and wraps its solve in :meth:`solved`.

    Attributes
    ----------
    mission : Mission
        The mission of the run.
    solver : NodeMPC
        The NMPC (or one built on it, like the baseline's tracking NMPC).
    warm : WarmStart or None
        The NMPC's warm start (``None`` at the start of a run).
    """

    mission: Mission
    solver: NodeMPC
    warm: WarmStart | None

    def solved(self, x: np.ndarray, solve: Callable[[WarmStart | None], MPCResult]) -> MPCResult:
        """The result of ``solve(warm)``, a failed result if it raises; its warm start is kept.

        Parameters
        ----------
        x : (6,) ndarray
            Measured state (m, m, rad, m/s, m/s, rad/s).
        solve : callable
            ``solve(warm) -> MPCResult``, one NMPC solve from the current warm start.

        Returns
        -------
        MPCResult
        """
        try:
            res = solve(self.warm)
        except Exception as exc:  # noqa: BLE001 - a crashing solve is a failed solve, not a crashed study
            res = failed_result(self.mission, x, exc, self.solver.config.horizon)
        if res.warm is not None:
            self.warm = res.warm
        return res

    def fallback(self, x: np.ndarray) -> np.ndarray:
        """The next input of the last good plan (see :meth:`~mpcgraph_lib.mpc.NodeMPC.fallback`).

        Parameters
        ----------
        x : (6,) ndarray
            Measured state (m, m, rad, m/s, m/s, rad/s).

        Returns
        -------
        (m,) ndarray
            Thruster forces in N.
        """
        F, self.warm = self.solver.fallback(x, self.warm)
        return F


class NodeMPCController(WarmStartedController):
    """The MPC-Graph controller of a run: the NMPC of the active node, warm-started along the run.

    Parameters
    ----------
    mission : Mission
        Its :attr:`Mission.mpc` and :attr:`Mission.policy` (target frames, goal node).

    Attributes
    ----------
    warm : WarmStart or None
        The NMPC's warm start, carried from step to step (``None`` at the start).
    """

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.solver = mission.mpc
        self.warm: WarmStart | None = None

    def control(self, x: np.ndarray, node: int) -> MPCResult:
        """Solve the NMPC of ``node`` at ``x``; a solve that raises counts as a failed solve.

        Parameters
        ----------
        x : (6,) ndarray
            Measured state (m, m, rad, m/s, m/s, rad/s).
        node : int
            Active node of the policy.

        Returns
        -------
        MPCResult
        """
        pol = self.mission.policy
        rect, ref, heading = pol.rects[node], pol.ref[node], float(pol.heading[node])
        return self.solved(
            x, lambda warm: self.solver.solve(x, rect, ref, heading, goal_node=node == pol.goal_id, warm=warm)
        )


class _RunLog:
    """What a run records, step by step, in arrays allocated once (turned into a :class:`Run` at the end).

    ``k`` inputs and ``k + 1`` states are logged; the arrays hold ``k_max + 1`` of each.
    """

    def __init__(self, x0: np.ndarray, k_max: int, m: int, predictions: bool) -> None:
        n = k_max + 1
        self.X = np.empty((n + 1, 6))
        self.X[0] = x0
        self.node = np.empty(n + 1, dtype=np.int64)
        self.F_cmd, self.F_applied = np.empty((n, m)), np.empty((n, m))
        self.solve_ms, self.slack = np.empty(n), np.empty(n)
        self.mpc_ok = np.empty(n, dtype=bool)
        self.current = np.full((n, 2), np.nan)
        self.predictions = predictions
        self.prediction: np.ndarray | None = None  # allocated at the first step: the controller's horizon
        self.k = 0  # inputs logged
        self.n_node = 0
        self.recoveries = 0
        self.recovery_steps: list[int] = []
        self.outside_steps = 0

    def log_node(self, node: int) -> None:
        self.node[self.n_node] = node
        self.n_node += 1

    def step(self, res: MPCResult, F: np.ndarray, F_applied: np.ndarray, ok: bool, x_next: np.ndarray) -> None:
        k = self.k
        self.F_cmd[k] = F
        self.F_applied[k] = F_applied
        self.solve_ms[k] = res.solve_s * 1e3
        self.mpc_ok[k] = ok
        self.slack[k] = res.slack_max
        if res.current is not None:
            self.current[k] = res.current
        if self.predictions:
            if self.prediction is None:
                self.prediction = np.empty((len(self.F_cmd), len(res.X), 2))
            self.prediction[k] = res.X[:, :2]
        self.X[k + 1] = x_next
        self.k = k + 1

    def run(self, mission: Mission, reason: str, seed: int, noise: ActuatorNoise | None) -> Run:
        n_in = self.k
        return Run(
            t=np.arange(n_in + 1) * mission.scenario.mpc.dt,
            X=self.X[: n_in + 1].copy(),
            node=self.node[: self.n_node].copy(),
            F_cmd=self.F_cmd[:n_in].copy(),
            F_applied=self.F_applied[:n_in].copy(),
            solve_ms=self.solve_ms[:n_in].copy(),
            mpc_ok=self.mpc_ok[:n_in].copy(),
            slack=self.slack[:n_in].copy(),
            prediction=self.prediction[:n_in].copy() if self.prediction is not None and n_in else None,
            success=reason == "goal",
            reason=reason,
            recoveries=self.recoveries,
            outside_steps=self.outside_steps,
            seed=int(seed),
            snr=None if noise is None else float(noise.snr),
            recovery_steps=np.array(self.recovery_steps, dtype=np.int64),
            current_estimate=self.current[:n_in].copy() if mission.scenario.estimate != "none" else None,
        )


def _initial(mission: Mission, x0: np.ndarray | None) -> tuple[np.ndarray, int]:
    """Initial state and node: the scenario's start at rest on the first route node, or ``x0`` in its best node."""
    sc, pol = mission.scenario, mission.policy
    if x0 is None:
        return np.array([sc.start[0], sc.start[1], sc.start[2], 0.0, 0.0, 0.0]), pol.route[0]
    x = np.asarray(x0, dtype=float).copy()
    node = pol.best_node_containing(x[0], x[1])
    if node < 0:
        raise ConfigError(f"initial position ({x[0]:g}, {x[1]:g}) is in no node of the graph")
    return x, node


def _outcome(mission: Mission, x: np.ndarray, node: int) -> str | None:
    """The reason a run ends at state ``x`` before any control (non-finite, collision, outside), or None.

    Inside its current node (a rectangle checked free, :attr:`Mission.free_rects`) the position is
    in the workspace and in no obstacle (with the hull footprint: the hull's disc is, and so the
    hull); elsewhere the map's exact tests decide, on the hull polygon at the pose with the hull
    footprint."""
    if not all(math.isfinite(v) for v in x.tolist()):
        return "solver"
    px, py = float(x[0]), float(x[1])
    if mission.free_rects[node] and _inside(mission.policy.rects[node], px, py):
        return None
    if mission.hull is not None:
        return mission.hull.outcome(px, py, float(x[2]))
    if mission.map.in_obstacle(px, py):
        return "collision"
    if not mission.map.in_workspace(px, py):
        return "left_workspace"
    return None


def _advance(pol: Policy, node: int, px: float, py: float) -> int:
    """Sequential composition: follow the policy while the position is inside the next node."""
    while node != pol.goal_id and _inside(pol.rects[pol.next_node[node]], px, py):
        node = int(pol.next_node[node])
    return node


def _switch(pol: Policy, node: int, px: float, py: float) -> tuple[int, int, int]:
    """The active node at ``(px, py)``, and whether it took a recovery or the vessel is outside every node."""
    node = _advance(pol, node, px, py)
    if _inside(pol.rects[node], px, py, RECT_TOL):
        return node, 0, 0
    best = pol.best_node_containing(px, py)
    if best >= 0:
        return _advance(pol, best, px, py), 1, 0
    return node, 0, 1


def _arrived(mission: Mission, x: np.ndarray, node: int, until_node: int | None) -> bool:
    """Success: inside ``until_node`` if given, else in the goal node within the goal tolerance."""
    pol, px, py = mission.policy, float(x[0]), float(x[1])
    if until_node is not None:
        return _inside(pol.rects[until_node], px, py)
    return node == pol.goal_id and math.hypot(px - pol.goal[0], py - pol.goal[1]) <= mission.goal_tolerance


def run_mission(
    mission: Mission,
    seed: int = 0,
    noise: ActuatorNoise | None = None,
    record_predictions: bool = True,
    x0: np.ndarray | None = None,
    until_node: int | None = None,
    t_max: float | None = None,
    controller: Controller | None = None,
) -> Run:
    """Simulate one mission in closed loop.

    Parameters
    ----------
    mission : Mission
        From :func:`prepare`.
    seed : int, optional
        Seed of the actuator noise and of the scenario's sea (each its own stream; unused
        without them).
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
    controller : Controller, optional
        A fresh controller for this run; default: :class:`NodeMPCController` of the mission.

    Returns
    -------
    Run
    """
    sc = mission.scenario
    rng = np.random.default_rng(seed)
    k_max = int(math.ceil((sc.t_max if t_max is None else t_max) / sc.mpc.dt))
    x, node = _initial(mission, x0)
    ctl = controller if controller is not None else NodeMPCController(mission)
    disturb = noise.process(rng) if noise is not None else None
    sea = mission.sea_plant.run(seed) if mission.sea_plant is not None else None  # its own random stream
    log = _RunLog(x, k_max, mission.vessel.n_thrusters, record_predictions)
    reason, fails_in_row = "timeout", 0
    for k in range(k_max + 1):
        # invariant: log.k == k inputs and k + 1 states logged; every iteration logs one node
        ended = _outcome(mission, x, node)
        if ended is not None:
            log.log_node(node)
            reason = ended
            break
        node, recovered, outside = _switch(mission.policy, node, float(x[0]), float(x[1]))
        log.log_node(node)
        if recovered:
            log.recoveries += 1
            log.recovery_steps.append(k)
        log.outside_steps += outside
        if _arrived(mission, x, node, until_node):
            reason = "goal"
            break
        if k == k_max:
            break
        res = ctl.control(x, node)
        ok = bool(res.success and math.isfinite(float(np.sum(res.F))))
        fails_in_row = 0 if ok else fails_in_row + 1
        if fails_in_row > len(res.U):  # failed for a whole horizon of the controller's NMPC
            reason = "solver"
            break
        F = res.F if ok else ctl.fallback(x)
        F_applied = disturb(F) if disturb is not None else F
        x = mission.plant_step(x, F_applied) if sea is None else sea.step(x, F_applied)
        log.step(res, F, F_applied, ok, x)
    run = log.run(mission, reason, seed, noise)
    run.sea = None if sea is None else sea.record()
    return run


def failed_result(mission: Mission, x: np.ndarray, exc: BaseException, horizon: int | None = None) -> MPCResult:
    """The result of a solve that raised: failed, zero thrust, the state held over the horizon.

    Parameters
    ----------
    mission : Mission
        Its horizon and number of thrusters.
    x : (6,) ndarray
        Measured state (m, m, rad, m/s, m/s, rad/s).
    exc : BaseException
        What the solve raised (its first line becomes the status).
    horizon : int, optional
        The NMPC's horizon (steps); default the scenario's ``mpc.horizon``.

    Returns
    -------
    MPCResult
    """
    N = mission.scenario.mpc.horizon if horizon is None else horizon
    m = mission.vessel.n_thrusters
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
    e = error_state(run.X[k], ref, h, wrap=True)
    F = run.F_cmd[k]
    return float(sc.mpc.dt * (np.sum(e * e * Qd) + np.sum(F * F * Rd)))


def path_deviation(path: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of every position of a path to the nearest position of a reference path.

    Parameters
    ----------
    path : (k, 2) array
        Positions ``[x, y]`` in m (e.g. a noisy run's ``X[:, :2]``).
    reference : (j, 2) array
        Positions in m (e.g. the noise-free run's), at least one.

    Returns
    -------
    distance : (k,) ndarray
        In m.
    nearest : (k,) int ndarray
        Index into ``reference`` of the nearest position.
    """
    from scipy.spatial import cKDTree

    distance, nearest = cKDTree(np.asarray(reference, dtype=float)).query(np.asarray(path, dtype=float))
    return np.asarray(distance, dtype=float), np.asarray(nearest, dtype=np.int64)
