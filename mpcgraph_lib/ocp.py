"""The NMPC's optimal-control problem: its settings and its transcription (paper eq. 20; spec 5.4).

In the current node the MPC regulates the vessel to rest at the node's target frame
(origin ``ref``, heading ``psi_t``).  With the error state
``x~ = [R(psi_t)^T (p - ref), psi - psi_t, u, v, r]`` it solves, over a horizon of ``N``
steps of ``dt``::

    min   sum_k dt (x~_k^T Q x~_k + F_k^T R F_k) + x~_N^T P x~_N + rho (sum of slacks)
    s.t.  x_{k+1} = RK4_dt(x_k, F_k)                   multiple shooting, x_0 = measured state
          A_i [x_k y_k]^T <= B_i + s                   rectangle of the CURRENT node   (20a)
          r_min - s <= r_k <= r_max + s                                                 (20b)
          u_min - s <= u_k <= u_max + s                                                 (20c)
          F_min <= F_k <= F_max                        (hard)                           (20d)
          x~_N^T P x~_N <= alpha + s                   terminal region, goal node only  (10)

The state constraints are softened with non-negative slacks (exact L1 penalty ``rho`` plus a
small quadratic term) so the problem stays feasible after a noise kick; with the default
``rho`` the slacks are zero whenever the hard problem is feasible.  ``P`` is the
Chen–Allgöwer terminal weight where it exists (fully actuated vessel) and
``terminal_scale * Q`` otherwise.

:class:`MPCConfig` holds the settings; :func:`transcribe` builds the problem once per vessel and
configuration, parametric in the state, the rectangle, the target pose and the terminal-set
switch, as a :class:`NodeOCP`; :class:`~mpcgraph_lib.mpc.NodeMPC` solves it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError
from .terminal import TerminalIngredients
from .vessels import CASADI, Vessel, discrete_step, error_state

__all__ = ["MPCConfig", "NodeOCP", "SOLVERS", "transcribe", "transcribe_tracking"]

#: Solver configurations understood by :class:`~mpcgraph_lib.mpc.NodeMPC` (a new solver path
#: adds its name here and its ``_solve_<name>`` method there).
SOLVERS = ("rti", "rti-riccati", "ipopt")


@dataclass(frozen=True)
class MPCConfig:
    """NMPC settings.

    Attributes
    ----------
    horizon : int
        Prediction horizon N (steps).
    dt : float
        Sampling time in s.
    Q : tuple of float
        Diagonal stage weight of the error state ``[x_e, y_e, psi_e, u, v, r]``
        (1/m^2, 1/m^2, 1/rad^2, s^2/m^2, s^2/m^2, s^2/rad^2).
    R : tuple of float or None
        Diagonal input weight in 1/N^2 (one per thruster); ``None``: 0.01 each.
    terminal : str
        ``"lqr"`` (Chen–Allgöwer P where it exists, else the scaled Q) or ``"scaled-q"``.
    terminal_scale : float
        ``P = terminal_scale * diag(Q)`` when there is no LQR terminal weight.
    terminal_set : bool
        Impose the terminal region ``x~_N^T P x~_N <= alpha`` (softly) in the goal node.
    soft_l1 : float
        L1 penalty on constraint slacks (exact penalty).
    soft_l2 : float
        Quadratic penalty on constraint slacks.
    rk4_substeps : int
        RK4 steps per sampling interval in the prediction model.
    margin : tuple of float
        Tightening of the rectangle (m), surge (m/s) and yaw-rate (rad/s) constraints inside the
        NMPC, so that the plant keeps the true constraints despite the one-step linearisation of
        the real-time iteration and the coarser prediction integrator.
    rti_iterations : int
        SQP iterations per sample of the real-time iteration (1 = classic RTI).
    rti_switch_iterations : int
        SQP iterations in the sample where the node (rectangle and target) changes, since the
        shifted previous plan is then far from the new problem's solution.
    solver : str
        One of :data:`SOLVERS`: ``"rti-riccati"`` (the default: real-time iteration, one
        Gauss–Newton SQP step per sample, the whole step -- linearisation and a Riccati-based
        interior-point QP solver -- compiled to C as one function, :mod:`~mpcgraph_lib.riccati`;
        needs a C compiler; a QP it does not solve goes to robust HPIPM, a failed one to IPOPT),
        ``"rti"`` (the same real-time iteration and QP through CasADi's HPIPM plugin,
        linearisation compiled to C when a compiler is found; a sample whose QP fails is rescued
        by solving the full NLP with IPOPT) or ``"ipopt"`` (the full NLP solved to convergence,
        warm-started).
    """

    horizon: int = 20
    dt: float = 0.1
    Q: tuple[float, ...] = (1.0, 1.0, 1.0, 0.1, 0.1, 0.1)
    R: tuple[float, ...] | None = None
    terminal: str = "lqr"
    terminal_scale: float = 10.0
    terminal_set: bool = True
    soft_l1: float = 1.0e3
    soft_l2: float = 1.0e2
    rk4_substeps: int = 1
    margin: tuple[float, float, float] = (0.02, 0.01, 0.02)
    rti_iterations: int = 1
    rti_switch_iterations: int = 4
    solver: str = "rti-riccati"

    def validate(self, vessel: Vessel) -> None:
        """Raise :class:`ConfigError` for settings that cannot work with a vessel.

        Parameters
        ----------
        vessel : Vessel
            The vessel the NMPC is for (number of thrusters).
        """
        if not (isinstance(self.horizon, int) and 1 <= self.horizon <= 500):
            raise ConfigError(f"horizon must be an integer in [1, 500], got {self.horizon!r}")
        if not (math.isfinite(self.dt) and 0 < self.dt <= 10):
            raise ConfigError(f"dt must be in (0, 10] s, got {self.dt!r}")
        if len(self.margin) != 3 or min(self.margin) < 0:
            raise ConfigError(f"margin must be 3 non-negative numbers (m, m/s, rad/s), got {self.margin!r}")
        if len(self.Q) != 6 or min(self.Q) < 0:
            raise ConfigError(f"Q must be 6 non-negative weights, got {self.Q!r}")
        R = self.weights(vessel)[1]
        if len(R) != vessel.n_thrusters or min(R) <= 0:
            raise ConfigError(f"R must be {vessel.n_thrusters} positive weights, got {self.R!r}")
        if self.terminal not in ("lqr", "scaled-q"):
            raise ConfigError(f"terminal must be 'lqr' or 'scaled-q', got {self.terminal!r}")
        if not (
            isinstance(self.rti_iterations, int)
            and isinstance(self.rti_switch_iterations, int)
            and self.rti_iterations >= 1
            and self.rti_switch_iterations >= 1
        ):
            raise ConfigError(
                f"rti_iterations and rti_switch_iterations must be positive integers, "
                f"got {self.rti_iterations!r}, {self.rti_switch_iterations!r}"
            )
        if self.solver not in SOLVERS:
            raise ConfigError(f"unknown solver {self.solver!r} (choose from {', '.join(SOLVERS)})")

    def weights(self, vessel: Vessel) -> tuple[np.ndarray, np.ndarray]:
        """Diagonal stage weights for a vessel.

        Parameters
        ----------
        vessel : Vessel
            The vessel (its number of thrusters sets the size of R).

        Returns
        -------
        Q : (6,) ndarray
            Error-state weights.
        R : (m,) ndarray
            Thrust weights in 1/N^2.
        """
        R = self.R if self.R is not None else (0.01,) * vessel.n_thrusters
        return np.asarray(self.Q, dtype=float), np.asarray(R, dtype=float)


@dataclass(frozen=True)
class NodeOCP:
    """The NMPC's optimal-control problem, transcribed once per vessel and configuration.

    Multiple shooting with the decision vector ordered by stage, ``w = [x_0, u_0, x_1, u_1, ...,
    x_N]`` with ``u_k = [F_k, s_k]`` (thrust and the stage's slacks), and the constraints by
    stage, ``g = [gap_0, con_0, gap_1, con_1, ...]`` with ``gap_k = x_{k+1} - F(x_k, u_k)`` and
    ``con_k`` written in ``(x_k, u_k)`` only, so that HPIPM detects the optimal-control structure.
    The parameters are ``p = [x_0 (6), rect (4), ref (2), psi_t, use_terminal_set]``.

    Attributes
    ----------
    nlp : dict
        CasADi problem ``{"x": w, "p": p, "f": J, "g": g}`` (SX).
    lbw, ubw : ndarray
        Bounds on ``w`` (thrust in N, slacks >= 0, states free).
    lbg, ubg : ndarray
        Bounds on ``g``.
    x_idx : (N+1, 6) int ndarray
        Where the states of each stage are in ``w``.
    F_idx : (N, m) int ndarray
        Where the thrusts of each stage are in ``w``.
    s_idx : int ndarray
        Where the slacks are in ``w``.
    w_lab, g_lab : list of (int, int)
        ``(stage, slot)`` of every entry of ``w`` and ``g`` (the stage structure a QP solver uses).
    w_shift, g_shift : int ndarray
        Index maps moving stage ``k+1`` of ``w`` (of ``g``) to stage ``k`` (warm-start shift).
    step : casadi.Function
        The prediction model ``x_{k+1} = step(x_k, F_k)`` (:func:`~mpcgraph_lib.vessels.discrete_step`).
    rollout : casadi.Function
        ``(x_0, [F_0 .. F_{N-1}]) -> [x_1 .. x_N]`` under ``step``.
    P : (6, 6) ndarray
        Terminal weight.
    alpha : float or None
        Terminal-region level (``None``: no terminal set).
    """

    nlp: dict[str, Any]
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x_idx: np.ndarray
    F_idx: np.ndarray
    s_idx: np.ndarray
    w_lab: list[tuple[int, int]]
    g_lab: list[tuple[int, int]]
    w_shift: np.ndarray
    g_shift: np.ndarray
    step: Any
    rollout: Any
    P: np.ndarray
    alpha: float | None

    @property
    def n_w(self) -> int:
        """Number of decision variables."""
        return len(self.lbw)

    @property
    def n_g(self) -> int:
        """Number of constraints."""
        return len(self.lbg)


@dataclass
class _Blocks:
    """The pieces of ``w`` and ``g`` with their bounds and (stage, slot) labels, stage by stage."""

    w: list[Any] = field(default_factory=list)
    g: list[Any] = field(default_factory=list)
    lbw: list[float] = field(default_factory=list)
    ubw: list[float] = field(default_factory=list)
    lbg: list[float] = field(default_factory=list)
    ubg: list[float] = field(default_factory=list)
    # labels (stage, slot) of every entry of w and g: the warm-start shift maps stage k+1 to k
    w_lab: list[tuple[int, int]] = field(default_factory=list)
    g_lab: list[tuple[int, int]] = field(default_factory=list)

    def add_w(self, k: int, v: Any, lb: list[float], ub: list[float]) -> None:
        slot = sum(1 for kk, _ in self.w_lab if kk == k)
        self.w.append(v)
        self.lbw += lb
        self.ubw += ub
        self.w_lab += [(k, slot + j) for j in range(len(lb))]

    def add_g(self, k: int, slot: int, g: Any, lb: list[float], ub: list[float]) -> None:
        self.g.append(g)
        self.lbg += lb
        self.ubg += ub
        self.g_lab += [(k, slot + j) for j in range(len(lb))]


# slots of a stage's constraints in g (stage 0 alone has the initial-state pin)
_GAP, _PIN, _BOX, _TERMINAL = 0, 6, 12, 20


def _terminal_weight(cfg: MPCConfig, terminal: TerminalIngredients | None, Qd: np.ndarray) -> tuple[Any, Any]:
    if cfg.terminal == "lqr" and terminal is not None:
        return terminal.P, terminal.alpha
    return cfg.terminal_scale * np.diag(Qd), None


def transcribe(vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None = None) -> NodeOCP:
    """Transcribe the NMPC of the module docstring into a :class:`NodeOCP` (multiple shooting).

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig
        Horizon, weights, margins.
    terminal : TerminalIngredients or None, optional
        Chen–Allgöwer ingredients; ``None`` uses ``terminal_scale * Q`` and no terminal set.

    Returns
    -------
    NodeOCP
    """
    import casadi as ca

    cfg = config
    N, nF, nx = cfg.horizon, vessel.n_thrusters, 6
    Qd, Rd = cfg.weights(vessel)
    P, alpha = _terminal_weight(cfg, terminal, Qd)
    use_set = alpha is not None and cfg.terminal_set
    xs, Fs = ca.SX.sym("x", nx), ca.SX.sym("F", nF)
    step = ca.Function("step", [xs, Fs], [discrete_step(vessel, xs, Fs, cfg.dt, cfg.rk4_substeps, CASADI)])
    p = ca.SX.sym("p", nx + 4 + 3 + 1)
    Q, R = ca.diag(ca.DM(Qd)), ca.diag(ca.DM(Rd))
    blocks = _Blocks()
    J = 0
    X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    for k in range(N):
        terminal_set = use_set and k == N - 1
        U = ca.SX.sym(f"u{k}", nF + 2 + (1 if terminal_set else 0))
        Fk = U[:nF]
        blocks.add_w(k, X[k], [-ca.inf] * nx, [ca.inf] * nx)
        blocks.add_w(
            k,
            U,
            [vessel.bounds.F_min] * nF + [0.0] * (U.numel() - nF),
            [vessel.bounds.F_max] * nF + [ca.inf] * (U.numel() - nF),
        )
        ek = error_state(X[k], p[10:12], p[12], CASADI)
        J += cfg.dt * (ca.mtimes([ek.T, Q, ek]) + ca.mtimes([Fk.T, R, Fk]))
        J += cfg.soft_l1 * (U[nF] + U[nF + 1]) + cfg.soft_l2 * (U[nF] ** 2 + U[nF + 1] ** 2)
        xn = step(X[k], Fk)
        blocks.add_g(k, _GAP, X[k + 1] - xn, [0.0] * nx, [0.0] * nx)
        if k == 0:
            blocks.add_g(k, _PIN, X[0] - p[0:6], [0.0] * nx, [0.0] * nx)
        blocks.add_g(k, _BOX, _box_constraints(vessel, cfg, xn, p[6:10], U[nF], U[nF + 1]), [0.0] * 8, [ca.inf] * 8)
        if terminal_set:
            sT = U[nF + 2]
            eN = error_state(xn, p[10:12], p[12], CASADI)
            # soft terminal region (10), active only when p[13] = 1 (goal node)
            blocks.add_g(k, _TERMINAL, p[13] * (ca.mtimes([eN.T, ca.DM(P), eN]) - alpha) - sT, [-ca.inf], [0.0])
            J += cfg.soft_l1 * sT + cfg.soft_l2 * sT**2
    blocks.add_w(N, X[N], [-ca.inf] * nx, [ca.inf] * nx)
    eN = error_state(X[N], p[10:12], p[12], CASADI)
    J += ca.mtimes([eN.T, ca.DM(P), eN])
    return _ocp(blocks, {"x": ca.vertcat(*blocks.w), "p": p, "f": J, "g": ca.vertcat(*blocks.g)}, step, N, nF, P, alpha)


def _box_constraints(vessel: Vessel, cfg: MPCConfig, xn: Any, rect: Any, sp: Any, sv: Any) -> Any:
    """Soft rectangle (20a) and surge / yaw-rate bounds (20b-c) on ``x_{k+1}``, each ``>= 0``.

    Two slacks per stage: ``sp`` (m) shared by the four rectangle sides, ``sv`` shared by the
    surge (m/s) and yaw-rate (rad/s) bounds -- an exact L1 penalty on the stage's largest
    violation of each kind, with nF + 2 QP inputs per stage instead of nF + 4.
    """
    import casadi as ca

    mp = cfg.margin[0]
    return ca.vertcat(
        xn[0] + sp - rect[0] - mp,
        rect[2] - mp - xn[0] + sp,
        xn[1] + sp - rect[1] - mp,
        rect[3] - mp - xn[1] + sp,
        _velocity_constraints(vessel, cfg, xn, sv),
    )


def _velocity_constraints(vessel: Vessel, cfg: MPCConfig, xn: Any, sv: Any) -> Any:
    """Soft surge (m/s) and yaw-rate (rad/s) bounds (20b-c) on ``x_{k+1}`` sharing the slack ``sv``, each ``>= 0``."""
    import casadi as ca

    b = vessel.bounds
    mu, mr = cfg.margin[1], cfg.margin[2]
    return ca.vertcat(
        xn[3] + sv - b.u_min - mu,
        b.u_max - mu - xn[3] + sv,
        xn[5] + sv - b.r_min - mr,
        b.r_max - mr - xn[5] + sv,
    )


def transcribe_tracking(vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None = None) -> NodeOCP:
    """Transcribe the trajectory baseline's tracking NMPC (see :mod:`~mpcgraph_lib.tracking`).

    The same multiple shooting, model, weights, thrust bounds and softened surge and yaw-rate
    bounds as :func:`transcribe`, with a moving reference instead of a target frame and no
    rectangle: the parameters are ``p = [x_0 (6), x_ref,0 (6), ..., x_ref,N (6)]`` and the error
    of stage ``k`` is the :func:`~mpcgraph_lib.vessels.error_state` in the frame of
    ``x_ref,k`` minus the reference velocities ``[u_ref, v_ref, r_ref]``.  One slack per stage.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig
        Horizon, weights, margins.
    terminal : TerminalIngredients or None, optional
        Source of the terminal weight ``P`` (its region is not imposed); ``None``:
        ``terminal_scale * Q``.

    Returns
    -------
    NodeOCP
        ``alpha`` is ``None``.
    """
    import casadi as ca

    cfg = config
    N, nF, nx = cfg.horizon, vessel.n_thrusters, 6
    Qd, Rd = cfg.weights(vessel)
    P, _ = _terminal_weight(cfg, terminal, Qd)
    xs, Fs = ca.SX.sym("x", nx), ca.SX.sym("F", nF)
    step = ca.Function("step", [xs, Fs], [discrete_step(vessel, xs, Fs, cfg.dt, cfg.rk4_substeps, CASADI)])
    p = ca.SX.sym("p", nx * (N + 2))
    refs = [p[nx * (k + 1) : nx * (k + 2)] for k in range(N + 1)]
    Q, R = ca.diag(ca.DM(Qd)), ca.diag(ca.DM(Rd))

    def err(xk: Any, ref: Any) -> Any:
        return error_state(xk, ref[0:2], ref[2], CASADI) - ca.vertcat(0, 0, 0, ref[3], ref[4], ref[5])

    blocks = _Blocks()
    J = 0
    X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    for k in range(N):
        U = ca.SX.sym(f"u{k}", nF + 1)
        Fk, sv = U[:nF], U[nF]
        blocks.add_w(k, X[k], [-ca.inf] * nx, [ca.inf] * nx)
        blocks.add_w(k, U, [vessel.bounds.F_min] * nF + [0.0], [vessel.bounds.F_max] * nF + [ca.inf])
        ek = err(X[k], refs[k])
        J += cfg.dt * (ca.mtimes([ek.T, Q, ek]) + ca.mtimes([Fk.T, R, Fk]))
        J += cfg.soft_l1 * sv + cfg.soft_l2 * sv**2
        xn = step(X[k], Fk)
        blocks.add_g(k, _GAP, X[k + 1] - xn, [0.0] * nx, [0.0] * nx)
        if k == 0:
            blocks.add_g(k, _PIN, X[0] - p[0:6], [0.0] * nx, [0.0] * nx)
        blocks.add_g(k, _BOX, _velocity_constraints(vessel, cfg, xn, sv), [0.0] * 4, [ca.inf] * 4)
    blocks.add_w(N, X[N], [-ca.inf] * nx, [ca.inf] * nx)
    eN = err(X[N], refs[N])
    J += ca.mtimes([eN.T, ca.DM(P), eN])
    return _ocp(blocks, {"x": ca.vertcat(*blocks.w), "p": p, "f": J, "g": ca.vertcat(*blocks.g)}, step, N, nF, P, None)


def _ocp(blocks: _Blocks, nlp: dict[str, Any], step: Any, N: int, nF: int, P: Any, alpha: Any) -> NodeOCP:
    """The :class:`NodeOCP` of finished blocks: bounds as arrays, index and shift maps."""
    nx, lab = 6, blocks.w_lab
    return NodeOCP(
        nlp=nlp,
        lbw=np.array(blocks.lbw, dtype=float),
        ubw=np.array(blocks.ubw, dtype=float),
        lbg=np.array(blocks.lbg, dtype=float),
        ubg=np.array(blocks.ubg, dtype=float),
        x_idx=np.array([[i for i, (k, j) in enumerate(lab) if k == kk and j < nx] for kk in range(N + 1)]),
        F_idx=np.array([[i for i, (k, j) in enumerate(lab) if k == kk and nx <= j < nx + nF] for kk in range(N)]),
        s_idx=np.array([i for i, (k, j) in enumerate(lab) if k < N and j >= nx + nF]),
        w_lab=list(lab),
        g_lab=list(blocks.g_lab),
        w_shift=_shift_map(lab),
        g_shift=_shift_map(blocks.g_lab),
        step=step,
        rollout=step.mapaccum("rollout", N),
        P=P,
        alpha=alpha,
    )


def _shift_map(labels: list[tuple[int, int]]) -> np.ndarray:
    """Index map that moves every entry of stage k+1 to stage k (the last stage keeps its own)."""
    where = {lab: i for i, lab in enumerate(labels)}
    return np.array([where.get((k + 1, j), i) for i, (k, j) in enumerate(labels)], dtype=np.int64)
