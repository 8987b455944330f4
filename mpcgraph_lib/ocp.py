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

The state constraints are softened with non-negative slacks, one per softened row (exact L1
penalty ``rho`` plus a small quadratic term: HPIPM's soft-constraint form), so the problem stays
feasible after a noise kick; with the default ``rho`` the slacks are zero whenever the hard
problem is feasible.  ``P`` is the
Chen–Allgöwer terminal weight where it exists (fully actuated vessel) and
``terminal_scale * Q`` otherwise.

:class:`MPCConfig` holds the settings; :func:`transcribe` builds the problem once per vessel and
configuration, parametric in the state, the rectangle, the target pose and the terminal-set
switch, as a :class:`NodeOCP`; :class:`~mpcgraph_lib.mpc.NodeMPC` solves it.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .errors import ConfigError
from .terminal import TerminalIngredients
from .vessels import CASADI, Vessel, discrete_step, error_state

__all__ = ["MPCConfig", "NodeOCP", "QP_MODES", "SOLVERS", "repr_leaving_out", "transcribe", "transcribe_tracking"]

#: Solver configurations understood by :class:`~mpcgraph_lib.mpc.NodeMPC` (a new solver path
#: adds its name here and its ``_solve_<name>`` method there).
SOLVERS = ("sqp-hpipm", "rti", "ipopt", "fatrop")
#: HPIPM's interior-point modes, fastest first (its ``enum hpipm_mode``, in that order)
QP_MODES = ("speed_abs", "speed", "balance", "robust")
#: Fields of :class:`MPCConfig` added after studies were first recorded, with the value they all
#: had before: at that value the ``repr`` leaves them out, so the studies' identities hold.
_ADDED_LATER: dict[str, Any] = {"qp_mode": "speed"}


def repr_leaving_out(obj: Any, names: Collection[str]) -> str:
    """A dataclass's default ``repr`` without some of its fields.

    The form in which a configuration that gained fields after studies were recorded still
    reads as before at the fields' old values (:class:`MPCConfig` here, the scenario in
    :meth:`~mpcgraph_lib.montecarlo.StudyConfig.matches_first_form`).

    Parameters
    ----------
    obj : dataclass instance
        The configuration.
    names : collection of str
        Fields left out (besides those declared with ``repr=False``).

    Returns
    -------
    str
        ``Class(field=value!r, ...)``, as the dataclass would write it without those fields.
    """
    kept = (f for f in fields(obj) if f.repr and f.name not in names)
    return f"{type(obj).__qualname__}({', '.join(f'{f.name}={getattr(obj, f.name)!r}' for f in kept)})"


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
        SQP iterations per sample at most (Gauss–Newton steps from the shifted previous plan; 1
        with ``sqp_tol = None`` is the classic real-time iteration).
    rti_switch_iterations : int
        SQP iterations at most in the sample where the node (rectangle and target) changes,
        since the shifted previous plan is then far from the new problem's solution.
    sqp_tol : float or None
        The SQP iterations of a sample stop when the step's largest entry (states in m, rad,
        m/s, rad/s; thrusts in N) is at most this; ``None``: always the full count.
    solver : str
        One of :data:`SOLVERS`: ``"sqp-hpipm"`` (the default: Gauss–Newton SQP, the whole
        sample -- linearisation, HPIPM's OCP QP interior-point method called through its C
        API, the iterations and their stopping rule -- compiled to C as one function,
        :mod:`~mpcgraph_lib.hpipm`; needs a C compiler; a QP the fast HPIPM mode does not
        solve goes to its robust mode, a failed one to IPOPT), ``"rti"`` (the same iterations
        with the QP through CasADi's HPIPM plugin, linearisation compiled to C when a compiler
        is found; a sample whose QP fails is rescued by solving the full NLP with IPOPT),
        ``"ipopt"`` (the full NLP solved to convergence, warm-started) or ``"fatrop"`` (the
        same NLP to convergence by fatrop, the structure-exploiting interior-point solver in
        the pinned CasADi, which finds the stages itself; warm-started from the shifted plan).
    qp_mode : str
        HPIPM's mode for ``"sqp-hpipm"``, one of :data:`QP_MODES` (chosen by measurement,
        ``docs/decisions.md``): ``"speed"`` (the default) checks all four residuals;
        ``"speed_abs"`` only the complementarity, which on the fully actuated vessel gives the
        same plans (to 1.5e-2 N) for a quarter less time.  Left out of the ``repr`` at
        ``"speed"``, the value of every study recorded before the field existed.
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
    sqp_tol: float | None = 1e-2
    solver: str = "sqp-hpipm"
    qp_mode: str = "speed"

    def __repr__(self) -> str:
        return repr_leaving_out(self, [name for name, before in _ADDED_LATER.items() if getattr(self, name) == before])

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
        if self.sqp_tol is not None and not (math.isfinite(self.sqp_tol) and self.sqp_tol >= 0):
            raise ConfigError(f"sqp_tol must be None or a non-negative number, got {self.sqp_tol!r}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"unknown solver {self.solver!r} (choose from {', '.join(SOLVERS)})")
        if self.qp_mode not in QP_MODES:
            raise ConfigError(f"unknown qp_mode {self.qp_mode!r} (choose from {', '.join(QP_MODES)})")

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
    box_states : (nb,) int ndarray
        The state entries of ``x_1 .. x_N`` under soft two-sided bounds (0, 1: position; 3:
        surge; 5: yaw rate), the same at every stage.
    box_bounds : casadi.Function
        ``p -> (lo, hi)``, the bounds of those entries (margins applied) in their units.
    box_slacks : (N, nb) int ndarray
        Where in ``w`` the slack of each bound of ``x_{k+1}`` is (row ``k``): one slack per bound
        pair, ``lo - s <= x[j] <= hi + s``, penalised by ``soft_l1 s + soft_l2 s^2``.
    terminal_row : casadi.Function or None
        ``(x_N, p) -> h``, the terminal-region row ``h <= s_T`` (``None``: no terminal set).
    terminal_slack : int
        Where ``s_T`` is in ``w`` (-1 without a terminal set).
    soft : tuple of float
        ``(soft_l1, soft_l2)`` of the configuration.
    current : slice or None
        Where the water current ``V_c`` (map frame, m/s) is in ``p`` when the prediction model
        has one (``step(x, F, c)``, ``rollout(x_0, F, c)``); ``None``: ``step(x, F)``.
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
    box_states: np.ndarray
    box_bounds: Any
    box_slacks: np.ndarray
    terminal_row: Any
    terminal_slack: int
    soft: tuple[float, float]
    current: slice | None = None

    def stage_step(self, x: Any, F: Any, p: Any) -> Any:
        """The prediction model's next state at the parameters ``p`` (their current, if any).

        Parameters
        ----------
        x : CasADi (6, 1) or array
            State (m, m, rad, m/s, m/s, rad/s).
        F : CasADi (m, 1) or array
            Thruster forces in N.
        p : CasADi or array
            The problem's parameters.

        Returns
        -------
        CasADi (6, 1)
            ``step(x, F)``, or ``step(x, F, p[current])`` in a current.
        """
        return self.step(x, F) if self.current is None else self.step(x, F, p[self.current])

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


def transcribe(
    vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None = None, current: bool = False
) -> NodeOCP:
    """Transcribe the NMPC of the module docstring into a :class:`NodeOCP` (multiple shooting).

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig
        Horizon, weights, margins.
    terminal : TerminalIngredients or None, optional
        Chen–Allgöwer ingredients; ``None`` uses ``terminal_scale * Q`` and no terminal set.
    current : bool, optional
        Predict in a water current ``V_c`` (map frame, m/s) given as two more parameters
        ``p[14:16]``, with the plant's current model (:func:`~mpcgraph_lib.sea.sea_derivative`;
        issue 24's estimate).  ``False`` (default): the problem of before, unchanged.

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
    step, p, model = _prediction_model(vessel, cfg, nx + 4 + 3 + 1, current)
    box = _SoftBox.of(vessel, cfg, p, rectangle=True)
    Q, R = ca.diag(ca.DM(Qd)), ca.diag(ca.DM(Rd))
    h_T = None
    if use_set:
        xs = ca.SX.sym("x", nx)
        eT = error_state(xs, p[10:12], p[12], CASADI)
        # soft terminal region (10), active only when p[13] = 1 (goal node)
        h_T = ca.Function("terminal_row", [xs, p], [p[13] * (ca.mtimes([eT.T, ca.DM(P), eT]) - alpha)])
    blocks = _Blocks()
    J = 0
    X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    for k in range(N):
        terminal_set = h_T is not None and k == N - 1
        U = ca.SX.sym(f"u{k}", nF + box.n + (1 if terminal_set else 0))
        Fk, Sk = U[:nF], U[nF : nF + box.n]
        blocks.add_w(k, X[k], [-ca.inf] * nx, [ca.inf] * nx)
        blocks.add_w(
            k,
            U,
            [vessel.bounds.F_min] * nF + [0.0] * (U.numel() - nF),
            [vessel.bounds.F_max] * nF + [ca.inf] * (U.numel() - nF),
        )
        ek = error_state(X[k], p[10:12], p[12], CASADI)
        J += cfg.dt * (ca.mtimes([ek.T, Q, ek]) + ca.mtimes([Fk.T, R, Fk]))
        J += box.penalty(Sk)
        xn = step(X[k], Fk, *model)
        blocks.add_g(k, _GAP, X[k + 1] - xn, [0.0] * nx, [0.0] * nx)
        if k == 0:
            blocks.add_g(k, _PIN, X[0] - p[0:6], [0.0] * nx, [0.0] * nx)
        blocks.add_g(k, _BOX, box.rows(xn, Sk), [0.0] * 2 * box.n, [ca.inf] * 2 * box.n)
        if terminal_set:
            sT = U[nF + box.n]
            blocks.add_g(k, _TERMINAL, h_T(xn, p) - sT, [-ca.inf], [0.0])
            J += box.penalty(sT)
    blocks.add_w(N, X[N], [-ca.inf] * nx, [ca.inf] * nx)
    eN = error_state(X[N], p[10:12], p[12], CASADI)
    J += ca.mtimes([eN.T, ca.DM(P), eN])
    nlp = {"x": ca.vertcat(*blocks.w), "p": p, "f": J, "g": ca.vertcat(*blocks.g)}
    return _ocp(blocks, nlp, step, N, nF, P, alpha, box, h_T, slice(14, 16) if current else None)


def _prediction_model(vessel: Vessel, cfg: MPCConfig, n_p: int, current: bool) -> tuple[Any, Any, tuple]:
    """The stage step, the parameter vector and the step's extra arguments: ``step(x, F)`` on
    ``n_p`` parameters, or, with ``current``, ``step(x, F, c)`` with the current ``c`` as two more
    parameters ``p[n_p : n_p + 2]`` (map frame, m/s)."""
    import casadi as ca

    xs, Fs = ca.SX.sym("x", 6), ca.SX.sym("F", vessel.n_thrusters)
    if current:
        p = ca.SX.sym("p", n_p + 2)
        return _current_step(vessel, cfg, xs, Fs), p, (p[n_p : n_p + 2],)
    step = ca.Function("step", [xs, Fs], [discrete_step(vessel, xs, Fs, cfg.dt, cfg.rk4_substeps, CASADI)])
    return step, ca.SX.sym("p", n_p), ()


def _current_step(vessel: Vessel, cfg: MPCConfig, xs: Any, Fs: Any) -> Any:
    """``step(x, F, c) -> x`` after ``dt`` in the current ``c`` (map frame, m/s): RK4 of the plant's
    current model (:func:`~mpcgraph_lib.sea.sea_derivative`, no wind) with ``rk4_substeps`` steps."""
    import casadi as ca

    from .sea import sea_derivative
    from .vessels import rk4_step

    cs = ca.SX.sym("c", 2)
    xn = rk4_step(lambda xx, FF: sea_derivative(vessel, xx, FF, cs, alg=CASADI), xs, Fs, cfg.dt, cfg.rk4_substeps)
    return ca.Function("step", [xs, Fs, cs], [xn])


@dataclass(frozen=True)
class _SoftBox:
    """Soft two-sided bounds ``lo - s <= x[j] <= hi + s`` on state entries ``j`` of ``x_1 .. x_N``.

    One description for the NLP's rows (:meth:`rows`, IPOPT and CasADi's HPIPM plugin) and for
    the state bounds with HPIPM's own slacks (:mod:`~mpcgraph_lib.hpipm`): the same problem.
    """

    states: tuple[int, ...]
    lo: Any
    hi: Any
    p: Any
    soft: tuple[float, float]

    @property
    def n(self) -> int:
        return len(self.states)

    @classmethod
    def of(cls, vessel: Vessel, cfg: MPCConfig, p: Any, rectangle: bool) -> _SoftBox:
        """The rectangle (20a, ``p[6:10]``, when ``rectangle``) and surge / yaw-rate bounds (20b-c),
        tightened by the configuration's margins (m, m/s, rad/s)."""
        import casadi as ca

        b, (mp, mu, mr) = vessel.bounds, cfg.margin
        lo, hi, states = [b.u_min + mu, b.r_min + mr], [b.u_max - mu, b.r_max - mr], (3, 5)
        if rectangle:
            lo, hi, states = [p[6] + mp, p[7] + mp, *lo], [p[8] - mp, p[9] - mp, *hi], (0, 1, *states)
        return cls(states, ca.vertcat(*lo), ca.vertcat(*hi), p, (cfg.soft_l1, cfg.soft_l2))

    def rows(self, xn: Any, s: Any) -> Any:
        """The NLP's rows, each ``>= 0``: ``x[j] + s_j - lo_j`` and ``hi_j - x[j] + s_j`` for every ``j``."""
        import casadi as ca

        out = []
        for i, j in enumerate(self.states):
            out += [xn[j] + s[i] - self.lo[i], self.hi[i] - xn[j] + s[i]]
        return ca.vertcat(*out)

    def penalty(self, s: Any) -> Any:
        """``soft_l1 sum(s) + soft_l2 sum(s^2)`` (exact L1 penalty and a small quadratic term)."""
        import casadi as ca

        return self.soft[0] * ca.sum1(s) + self.soft[1] * ca.sumsqr(s)

    def function(self) -> Any:
        """``p -> (lo, hi)`` as a CasADi function."""
        import casadi as ca

        return ca.Function("box_bounds", [self.p], [self.lo, self.hi])


def transcribe_tracking(
    vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None = None, current: bool = False
) -> NodeOCP:
    """Transcribe the trajectory baseline's tracking NMPC (see :mod:`~mpcgraph_lib.tracking`).

    The same multiple shooting, model, weights, thrust bounds and softened surge and yaw-rate
    bounds as :func:`transcribe`, with a moving reference instead of a target frame and no
    rectangle: the parameters are ``p = [x_0 (6), x_ref,0 (6), ..., x_ref,N (6)]`` and the error
    of stage ``k`` is the :func:`~mpcgraph_lib.vessels.error_state` in the frame of
    ``x_ref,k`` minus the reference velocities ``[u_ref, v_ref, r_ref]``.  Two slacks per stage
    (surge, yaw rate).

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig
        Horizon, weights, margins.
    terminal : TerminalIngredients or None, optional
        Source of the terminal weight ``P`` (its region is not imposed); ``None``:
        ``terminal_scale * Q``.
    current : bool, optional
        Predict in a water current ``V_c`` (map frame, m/s) given as two more parameters after
        the references, ``p[6 (N + 2) :]``, as :func:`transcribe` does; ``False`` (default):
        the problem of before, unchanged.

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
    n_ref = nx * (N + 2)
    step, p, model = _prediction_model(vessel, cfg, n_ref, current)
    refs = [p[nx * (k + 1) : nx * (k + 2)] for k in range(N + 1)]
    Q, R = ca.diag(ca.DM(Qd)), ca.diag(ca.DM(Rd))

    def err(xk: Any, ref: Any) -> Any:
        return error_state(xk, ref[0:2], ref[2], CASADI) - ca.vertcat(0, 0, 0, ref[3], ref[4], ref[5])

    box = _SoftBox.of(vessel, cfg, p, rectangle=False)
    blocks = _Blocks()
    J = 0
    X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    for k in range(N):
        U = ca.SX.sym(f"u{k}", nF + box.n)
        Fk, Sk = U[:nF], U[nF:]
        blocks.add_w(k, X[k], [-ca.inf] * nx, [ca.inf] * nx)
        blocks.add_w(k, U, [vessel.bounds.F_min] * nF + [0.0] * box.n, [vessel.bounds.F_max] * nF + [ca.inf] * box.n)
        ek = err(X[k], refs[k])
        J += cfg.dt * (ca.mtimes([ek.T, Q, ek]) + ca.mtimes([Fk.T, R, Fk]))
        J += box.penalty(Sk)
        xn = step(X[k], Fk, *model)
        blocks.add_g(k, _GAP, X[k + 1] - xn, [0.0] * nx, [0.0] * nx)
        if k == 0:
            blocks.add_g(k, _PIN, X[0] - p[0:6], [0.0] * nx, [0.0] * nx)
        blocks.add_g(k, _BOX, box.rows(xn, Sk), [0.0] * 2 * box.n, [ca.inf] * 2 * box.n)
    blocks.add_w(N, X[N], [-ca.inf] * nx, [ca.inf] * nx)
    eN = err(X[N], refs[N])
    J += ca.mtimes([eN.T, ca.DM(P), eN])
    nlp = {"x": ca.vertcat(*blocks.w), "p": p, "f": J, "g": ca.vertcat(*blocks.g)}
    return _ocp(blocks, nlp, step, N, nF, P, None, box, None, slice(n_ref, n_ref + 2) if current else None)


def _ocp(
    blocks: _Blocks,
    nlp: dict[str, Any],
    step: Any,
    N: int,
    nF: int,
    P: Any,
    alpha: Any,
    box: _SoftBox,
    h_T: Any,
    current: slice | None = None,
) -> NodeOCP:
    """The :class:`NodeOCP` of finished blocks: bounds as arrays, index and shift maps (and the
    roll-out in the current ``p[current]`` when the model has one)."""
    nx, lab = 6, blocks.w_lab
    if current is None:
        rollout = step.mapaccum("rollout", N)
    else:
        import casadi as ca

        x0, Fm, c = ca.SX.sym("x0", nx), ca.SX.sym("F", nF, N), ca.SX.sym("c", 2)
        rollout = ca.Function("rollout", [x0, Fm, c], [step.mapaccum("roll", N)(x0, Fm, ca.repmat(c, 1, N))])
    slots = [[i for i, (k, j) in enumerate(lab) if k == kk and j >= nx + nF] for kk in range(N)]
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
        rollout=rollout,
        P=P,
        alpha=alpha,
        box_states=np.array(box.states, dtype=np.int64),
        box_bounds=box.function(),
        box_slacks=np.array([sl[: box.n] for sl in slots], dtype=np.int64),
        terminal_row=h_T,
        terminal_slack=slots[N - 1][box.n] if h_T is not None else -1,
        soft=box.soft,
        current=current,
    )


def _shift_map(labels: list[tuple[int, int]]) -> np.ndarray:
    """Index map that moves every entry of stage k+1 to stage k (the last stage keeps its own)."""
    where = {lab: i for i, lab in enumerate(labels)}
    return np.array([where.get((k + 1, j), i) for i, (k, j) in enumerate(labels)], dtype=np.int64)
