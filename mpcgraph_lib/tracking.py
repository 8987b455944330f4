"""The trajectory baseline's controller: a tracking NMPC along the timed path, with re-planning.

The NMPC is MPC-Graph's (:mod:`mpcgraph_lib.mpc`) with another objective and no rectangle:
the same prediction model, multiple shooting, horizon, sampling time, weights ``Q`` and ``R``,
terminal weight ``P``, thrust bounds (hard) and softened surge and yaw-rate bounds with their
margins, the same solver paths (real-time iteration with HPIPM, or IPOPT); a scenario's
``tracking`` settings give it weights and a horizon of its own (with the terminal weight of
those weights), e.g. tuned for it (:mod:`~mpcgraph_lib.tuning`).  Over the horizon it
follows a *moving* reference ``x_ref,k`` sampled from the :class:`~mpcgraph_lib.trajectory.Trajectory`
at ``t + k dt``::

    min   sum_k dt (e_k^T Q e_k + F_k^T R F_k) + e_N^T P e_N + rho (sum of slacks)
    e_k = [R(psi_ref,k)^T (p_k - p_ref,k), psi_k - psi_ref,k, u_k - u_ref,k, v_k, r_k - r_ref,k]
    s.t.  x_{k+1} = RK4_dt(x_k, F_k),  x_0 = measured state
          u_min - s <= u_k <= u_max + s,  r_min - s <= r_k <= r_max + s,  F_min <= F_k <= F_max

State constraints: none on the position, as a tracking controller usually has -- the
trajectory's safety is that of its path, which lies in the route's boxes.  The union of the
boxes is not convex, and a time-indexed box would turn the tracker into MPC-Graph again.

Recovery (:attr:`~mpcgraph_lib.trajectory.TrajectoryConfig.replan_error`): when the vessel is
farther than this from the reference point of the current time, the path is planned again from
where the vessel is, through the policy's route from the best node containing it, leaving along
its heading at its speed; ``None`` keeps the first plan whatever happens.

In a sea (:mod:`~mpcgraph_lib.sea`) the tracking NMPC does not know the current either, unless
the scenario's ``estimate`` is ``"current"``: then it is a :class:`CurrentAwareTrackingMPC`,
predicting in the current estimated by the same observer as MPC-Graph's
(:mod:`~mpcgraph_lib.estimate`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError, MpcGraphError
from .estimate import CurrentEstimating, CurrentObserver
from .mpc import MPCResult, NodeMPC, WarmStart
from .ocp import MPCConfig, NodeOCP, transcribe_tracking
from .simulate import Mission, Run, WarmStartedController, run_mission
from .terminal import TerminalIngredients, terminal_for
from .trajectory import Trajectory, TrajectoryConfig, plan_trajectory
from .vessels import Vessel

__all__ = [
    "METHODS",
    "TrackingMPC",
    "CurrentAwareTrackingMPC",
    "TrajectoryBaseline",
    "TrackingController",
    "prepare_baseline",
    "check_method",
    "run_method",
    "baseline_summary",
]

#: Planning-and-control methods of the closed loop: MPC-Graph (the paper's) and the baseline.
METHODS = ("mpc-graph", "trajectory")


class TrackingMPC(NodeMPC):
    """The tracking NMPC: :class:`~mpcgraph_lib.mpc.NodeMPC`'s solver paths on :func:`~mpcgraph_lib.ocp.transcribe_tracking`.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig, optional
        Horizon, weights, solver (MPC-Graph's settings of the scenario).
    terminal : TerminalIngredients or None, optional
        Source of the terminal weight.
    qp_settings : HpipmSettings or None, optional
        HPIPM's settings for the ``sqp-hpipm`` path (``None``: its defaults).
    """

    _kind = "_tracking"

    def _transcribe(self, vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None) -> NodeOCP:
        return transcribe_tracking(vessel, config, terminal)

    def track(
        self, x: np.ndarray, refs: np.ndarray, warm: WarmStart | None = None, replanned: bool = False
    ) -> MPCResult:
        """Solve the tracking NMPC at state ``x`` for a reference over the horizon.

        Parameters
        ----------
        x : (6,) array
            Measured state ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s).
        refs : (N+1, 6) array
            Reference states at ``t + k dt``, same units; the headings are shifted by a multiple
            of 2 pi to the copy nearest ``psi``.
        warm : WarmStart, optional
            The previous result's warm start (``None``: cold start).
        replanned : bool, optional
            The reference comes from a new plan: take the iterations of a node switch.

        Returns
        -------
        MPCResult
        """
        x = np.asarray(x, dtype=float)
        p, switched = self._track_parameters(x, refs, warm, replanned)
        return self._solve_parameters(x, p, warm, switched)

    def _track_parameters(
        self, x: np.ndarray, refs: np.ndarray, warm: WarmStart | None, replanned: bool
    ) -> tuple[np.ndarray, bool]:
        """The parameters ``[x, refs]`` (headings unwrapped to the copy nearest ``psi``) and
        whether the sample takes a switch's iterations."""
        refs = np.array(refs, dtype=float)
        refs[:, 2] += 2 * np.pi * np.round((x[2] - refs[0, 2]) / (2 * np.pi))
        return np.concatenate([x, refs.ravel()]), replanned or warm is None or warm.w is None


class CurrentAwareTrackingMPC(CurrentEstimating, TrackingMPC):
    """The tracking NMPC with a current estimate (``Scenario.estimate = "current"``).

    Its problem is :func:`~mpcgraph_lib.ocp.transcribe_tracking` with ``current=True`` (the
    current, map frame, m/s, after the references in ``p``), compiled under its own name; each
    :meth:`track` first updates the observer from the warm start's observer state, as
    :class:`~mpcgraph_lib.estimate.CurrentAwareMPC` does for MPC-Graph.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    observer : CurrentObserver
        The observer (the plant's integrator and the gain).
    config : MPCConfig, optional
        Horizon, weights, solver.
    terminal : TerminalIngredients or None, optional
        Source of the terminal weight.
    qp_settings : HpipmSettings or None, optional
        HPIPM's settings for the ``sqp-hpipm`` path.
    """

    _kind = "_tracking_current"

    def _transcribe(self, vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None) -> NodeOCP:
        return transcribe_tracking(vessel, config, terminal, current=True)

    def track(
        self, x: np.ndarray, refs: np.ndarray, warm: WarmStart | None = None, replanned: bool = False
    ) -> MPCResult:
        """Update the current estimate, then solve the tracking NMPC predicting in it.

        Parameters
        ----------
        x : (6,) array
            Measured state ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s).
        refs : (N+1, 6) array
            Reference states at ``t + k dt``, same units.
        warm : WarmStart, optional
            The previous result's warm start (with the observer's state); ``None`` at the start.
        replanned : bool, optional
            The reference comes from a new plan: take the iterations of a node switch.

        Returns
        -------
        MPCResult
            ``current`` is the estimate used (map frame, m/s).
        """
        x = np.asarray(x, dtype=float)
        est = self.observe(x, warm)
        p, switched = self._track_parameters(x, refs, warm, replanned)
        return self.with_estimate(self._solve_parameters(x, np.concatenate([p, est.current]), warm, switched), est)


@dataclass(frozen=True)
class TrajectoryBaseline:
    """What the trajectory baseline adds to a mission, built once and shared by its runs.

    Attributes
    ----------
    mission : Mission
        Graph, policy, vessel, plant, and MPC-Graph's NMPC settings.
    config : TrajectoryConfig
        Path, timing and recovery settings (box margin resolved).
    trajectory : Trajectory
        The plan from the mission's start pose at rest.
    mpc : TrackingMPC
        The tracking NMPC (a :class:`CurrentAwareTrackingMPC` with ``estimate = "current"``).
    plan_s : float
        Wall time of the first plan in s.
    """

    mission: Mission
    config: TrajectoryConfig
    trajectory: Trajectory
    mpc: TrackingMPC
    plan_s: float


def prepare_baseline(mission: Mission, config: TrajectoryConfig | None = None) -> TrajectoryBaseline:
    """Plan the trajectory of a mission and build its tracking NMPC.

    Parameters
    ----------
    mission : Mission
        From :func:`~mpcgraph_lib.simulate.prepare`.
    config : TrajectoryConfig, optional
        Default: the scenario's; a ``box_margin`` of ``None`` becomes the NMPC's rectangle margin.

    Returns
    -------
    TrajectoryBaseline

    Raises
    ------
    PlanningError
        No smooth path through the route's boxes.
    """
    sc = mission.scenario
    cfg = config or sc.trajectory
    cfg.validate()
    if cfg.box_margin is None:
        from dataclasses import replace

        cfg = replace(cfg, box_margin=float(sc.mpc.margin[0]))
    pol = mission.policy
    t0 = time.perf_counter()
    tr = plan_trajectory(pol.rects, pol.route, sc.start[:2], pol.goal, mission.vessel, cfg, start_heading=sc.start[2])
    plan_s = time.perf_counter() - t0
    # MPC-Graph's settings and terminal weight, or the baseline's own (tuned)
    mcfg, term = (
        (sc.mpc, mission.terminal)
        if sc.tracking is None
        else (sc.tracking, terminal_for(mission.vessel, sc.tracking)[0])
    )
    if sc.estimate == "none":
        mpc = TrackingMPC(mission.vessel, mcfg, term)
    else:
        observer = CurrentObserver(mission.vessel, mcfg.dt, sc.plant_substeps, sc.observer_tau)
        mpc = CurrentAwareTrackingMPC(mission.vessel, observer, mcfg, term)
    return TrajectoryBaseline(mission=mission, config=cfg, trajectory=tr, mpc=mpc, plan_s=plan_s)


@dataclass
class TrackingController(WarmStartedController):
    """The baseline's controller of one run (the closed loop's controller seam).

    Parameters
    ----------
    baseline : TrajectoryBaseline
        From :func:`prepare_baseline`.

    Attributes
    ----------
    trajectory : Trajectory
        The plan being tracked (a new one after every re-plan).
    t_plan : float
        Mission time in s at which :attr:`trajectory` starts.
    replans : int
        Re-plans so far.
    tracking_error : list of float
        Distance in m from the reference point at every control step.
    plans : list of (float, Trajectory)
        Every plan of the run with its start time in s.
    plan_s : list of float
        Wall time of every re-plan in s.
    warm : WarmStart or None
        The tracking NMPC's warm start, carried from step to step.
    """

    baseline: TrajectoryBaseline
    trajectory: Trajectory = field(init=False)
    t_plan: float = field(init=False, default=0.0)
    replans: int = field(init=False, default=0)
    tracking_error: list[float] = field(init=False, default_factory=list)
    plans: list[tuple[float, Trajectory]] = field(init=False, default_factory=list)
    plan_s: list[float] = field(init=False, default_factory=list)
    warm: WarmStart | None = field(init=False, default=None)
    _k: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.trajectory = self.baseline.trajectory
        self.plans = [(0.0, self.trajectory)]

    def _replan(self, x: np.ndarray, t: float) -> bool:
        mission, cfg = self.baseline.mission, self.baseline.config
        pol = mission.policy
        node = pol.best_node_containing(float(x[0]), float(x[1]))
        if node < 0:
            return False
        t0 = time.perf_counter()
        try:
            tr = plan_trajectory(
                pol.rects,
                pol.route_from(node),
                x[:2],
                pol.goal,
                mission.vessel,
                cfg,
                float(x[2]),
                max(float(x[3]), 0.0),
            )
        except MpcGraphError:
            return False
        self.plan_s.append(time.perf_counter() - t0)
        self.trajectory, self.t_plan = tr, t
        self.replans += 1
        self.plans.append((t, tr))
        return True

    def control(self, x: np.ndarray, node: int) -> MPCResult:
        """Track the plan at the current time; re-plan first when the vessel is too far off it.

        Parameters
        ----------
        x : (6,) ndarray
            Measured state (m, m, rad, m/s, m/s, rad/s).
        node : int
            Active node of the policy (unused: the reference is a function of time).

        Returns
        -------
        MPCResult
        """
        cfg = self.baseline.config
        dt, N = self.baseline.mpc.config.dt, self.baseline.mpc.config.horizon
        t = self._k * dt
        self._k += 1
        ref0 = self.trajectory.reference(np.array([t - self.t_plan]))[0]
        err = math.hypot(float(x[0] - ref0[0]), float(x[1] - ref0[1]))
        replanned = cfg.replan_error is not None and err > cfg.replan_error and self._replan(x, t)
        if replanned:
            err = 0.0
        self.tracking_error.append(err)
        refs = self.trajectory.reference(t - self.t_plan + dt * np.arange(N + 1))
        return self.solved(x, lambda warm: self.baseline.mpc.track(x, refs, warm, replanned))

    @property
    def mission(self) -> Mission:
        """The baseline's mission."""
        return self.baseline.mission

    @property
    def solver(self) -> TrackingMPC:
        """The baseline's tracking NMPC."""
        return self.baseline.mpc


def check_method(method: str) -> str:
    """Return ``method`` if it is one of :data:`METHODS`, else raise a one-line :class:`ConfigError`.

    Parameters
    ----------
    method : str
        ``"mpc-graph"`` or ``"trajectory"``.

    Returns
    -------
    str
    """
    if method not in METHODS:
        raise ConfigError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    return method


def run_method(
    mission: Mission, method: str = "mpc-graph", baseline: TrajectoryBaseline | None = None, **kwargs: Any
) -> tuple[Run, TrackingController | None]:
    """One closed-loop run of a mission with MPC-Graph or with the trajectory baseline.

    Parameters
    ----------
    mission : Mission
        From :func:`~mpcgraph_lib.simulate.prepare`.
    method : str, optional
        One of :data:`METHODS`.
    baseline : TrajectoryBaseline, optional
        The prepared baseline of ``mission`` (built here when needed and not given).
    **kwargs
        Passed to :func:`~mpcgraph_lib.simulate.run_mission` (``seed``, ``noise``, ...).

    Returns
    -------
    run : Run
        For the trajectory baseline, ``recoveries`` counts its re-plans.
    controller : TrackingController or None
        The baseline's controller (plans, tracking errors); ``None`` for MPC-Graph.
    """
    if check_method(method) == "mpc-graph":
        return run_mission(mission, **kwargs), None
    ctl = TrackingController(baseline if baseline is not None else prepare_baseline(mission))
    run = run_mission(mission, controller=ctl, **kwargs)
    run.recoveries = ctl.replans
    return run, ctl


def baseline_summary(controller: TrackingController) -> dict[str, Any]:
    """The ``trajectory`` section of a baseline run's ``summary.json``.

    Parameters
    ----------
    controller : TrackingController
        The run's controller.

    Returns
    -------
    dict
        ``length_m`` and ``duration_s`` of the first plan, ``plan_s`` (its wall time),
        ``replans`` with their median wall time, the recovery threshold ``replan_error_m`` and
        the tracking error ``{median, p90, max}`` in m.
    """
    bl, e = controller.baseline, np.asarray(controller.tracking_error or [np.nan])
    return {
        "length_m": bl.trajectory.length,
        "duration_s": bl.trajectory.duration,
        "plan_s": bl.plan_s,
        "replans": controller.replans,
        "replan_s_median": float(np.median(controller.plan_s)) if controller.plan_s else None,
        "replan_error_m": bl.config.replan_error,
        "speed_limit_m_s": bl.config.speed_fraction * bl.mission.vessel.bounds.u_max,
        "tracking_error_m": {
            "median": float(np.median(e)),
            "p90": float(np.percentile(e, 90)),
            "max": float(np.max(e)),
        },
    }
