"""The per-rectangle nonlinear MPC (paper Sec. III.C, eq. 20; spec 5.4).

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

The problem is built once per vessel and configuration, parametric in the state, the
rectangle, the target pose and the terminal-set switch; each step warm-starts from the
shifted previous solution.  A failed solve is reported (``success = False``) and the caller
falls back on the shifted previous plan.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError
from .terminal import TerminalIngredients
from .vessels import CASADI, Vessel, rk4_step, state_derivative

__all__ = ["MPCConfig", "MPCResult", "NodeMPC", "SOLVERS", "wrap_angle"]

#: Solver configurations understood by :class:`NodeMPC`.
SOLVERS = ("ipopt",)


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
    solver : str
        One of :data:`SOLVERS`.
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
    solver: str = "ipopt"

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
        if len(self.Q) != 6 or min(self.Q) < 0:
            raise ConfigError(f"Q must be 6 non-negative weights, got {self.Q!r}")
        R = self.weights(vessel)[1]
        if len(R) != vessel.n_thrusters or min(R) <= 0:
            raise ConfigError(f"R must be {vessel.n_thrusters} positive weights, got {self.R!r}")
        if self.terminal not in ("lqr", "scaled-q"):
            raise ConfigError(f"terminal must be 'lqr' or 'scaled-q', got {self.terminal!r}")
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


@dataclass
class MPCResult:
    """Outcome of one NMPC solve.

    Attributes
    ----------
    F : (m,) ndarray
        First input of the plan, thruster forces in N.
    X : (N+1, 6) ndarray
        Predicted states (world frame, units of :func:`~mpcgraph_lib.vessels.state_derivative`).
    U : (N, m) ndarray
        Planned thruster forces in N.
    success : bool
        Whether the solver reported success.
    status : str
        The solver's return status.
    solve_s : float
        Wall time of the solve in s.
    slack_max : float
        Largest constraint slack in the plan (0 when all softened constraints hold).
    iterations : int
        Solver iterations.
    """

    F: np.ndarray
    X: np.ndarray
    U: np.ndarray
    success: bool
    status: str
    solve_s: float
    slack_max: float
    iterations: int = 0


@dataclass
class _Warm:
    w: np.ndarray
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


class NodeMPC:
    """The NMPC of one vessel and configuration, built once and reused for every node.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig, optional
        Horizon, weights, solver.
    terminal : TerminalIngredients or None, optional
        Chen–Allgöwer ingredients (fully actuated vessel); ``None`` uses ``terminal_scale * Q``
        and no terminal set.
    """

    def __init__(self, vessel: Vessel, config: MPCConfig | None = None,
                 terminal: TerminalIngredients | None = None) -> None:
        import casadi as ca

        cfg = config or MPCConfig()
        cfg.validate(vessel)
        self.vessel, self.config, self.terminal = vessel, cfg, terminal
        N, nu = cfg.horizon, vessel.n_thrusters
        Qd, Rd = cfg.weights(vessel)
        if cfg.terminal == "lqr" and terminal is not None:
            P, alpha = terminal.P, terminal.alpha
        else:
            P, alpha = cfg.terminal_scale * np.diag(Qd), None
        self.P, self.alpha = P, alpha
        b = vessel.bounds
        nx = 6
        x = ca.SX.sym("x", nx)
        F = ca.SX.sym("F", nu)
        f = lambda xx, FF: state_derivative(vessel, xx, FF, CASADI)  # noqa: E731
        step = ca.Function("step", [x, F], [rk4_step(f, x, F, cfg.dt, cfg.rk4_substeps)])
        self._step = step
        # decision variables: per stage k: x_k (6), then F_k (nu), slacks s_k (4: x, y, u, r)
        X = ca.SX.sym("X", nx, N + 1)
        U = ca.SX.sym("U", nu, N)
        S = ca.SX.sym("S", 4, N)
        sT = ca.SX.sym("sT", 1)
        p = ca.SX.sym("p", nx + 4 + 3 + 1)
        x0, rect, tgt, use_T = p[0:6], p[6:10], p[10:13], p[13]
        c, s = ca.cos(tgt[2]), ca.sin(tgt[2])

        def err(xk: Any) -> Any:
            dx, dy = xk[0] - tgt[0], xk[1] - tgt[1]
            return ca.vertcat(c * dx + s * dy, -s * dx + c * dy, xk[2] - tgt[2], xk[3], xk[4], xk[5])

        Q = ca.diag(ca.DM(Qd))
        R = ca.diag(ca.DM(Rd))
        J = 0
        g, lbg, ubg = [X[:, 0] - x0], [0.0] * nx, [0.0] * nx
        for k in range(N):
            ek = err(X[:, k])
            J += cfg.dt * (ca.mtimes([ek.T, Q, ek]) + ca.mtimes([U[:, k].T, R, U[:, k]]))
            g.append(X[:, k + 1] - step(X[:, k], U[:, k]))
            lbg += [0.0] * nx
            ubg += [0.0] * nx
            xk1, sk = X[:, k + 1], S[:, k]
            # soft rectangle (20a) and speed / yaw-rate bounds (20b-c), on the predicted states 1..N
            g += [xk1[0] + sk[0] - rect[0], rect[2] - xk1[0] + sk[0],
                  xk1[1] + sk[1] - rect[1], rect[3] - xk1[1] + sk[1],
                  xk1[3] + sk[2] - b.u_min, b.u_max - xk1[3] + sk[2],
                  xk1[5] + sk[3] - b.r_min, b.r_max - xk1[5] + sk[3]]
            lbg += [0.0] * 8
            ubg += [ca.inf] * 8
            J += cfg.soft_l1 * ca.sum1(sk) + cfg.soft_l2 * ca.sumsqr(sk)
        eN = err(X[:, N])
        J += ca.mtimes([eN.T, ca.DM(P), eN])
        if alpha is not None and cfg.terminal_set:
            # soft terminal region, active only when use_T = 1 (goal node)
            g.append(use_T * (ca.mtimes([eN.T, ca.DM(P), eN]) - alpha) - sT)
            lbg.append(-ca.inf)
            ubg.append(0.0)
            J += cfg.soft_l1 * sT + cfg.soft_l2 * sT ** 2
        # variable vector, stage-wise ordered: [x_0, F_0, s_0, x_1, F_1, s_1, ..., x_N, sT]
        parts = []
        for k in range(N):
            parts += [X[:, k], U[:, k], S[:, k]]
        parts += [X[:, N], sT]
        w = ca.vertcat(*parts)
        lbw, ubw = [], []
        for k in range(N):
            lbw += [-ca.inf] * nx + [b.F_min] * nu + [0.0] * 4
            ubw += [ca.inf] * nx + [b.F_max] * nu + [ca.inf] * 4
        lbw += [-ca.inf] * nx + [0.0]
        ubw += [ca.inf] * nx + [ca.inf]
        self._lbw, self._ubw = np.array(lbw, dtype=float), np.array(ubw, dtype=float)
        self._lbg, self._ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        self._stage = nx + nu + 4
        self._nw = int(w.shape[0])
        nlp = {"x": w, "p": p, "f": J, "g": ca.vertcat(*g)}
        self.solver_name = cfg.solver
        self._solver = self._make_solver(nlp)
        self._warm: _Warm | None = None

    # -- solver construction ---------------------------------------------------------------
    def _make_solver(self, nlp: dict[str, Any]) -> Any:
        import casadi as ca

        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": 200, "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4,
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                "error_on_fail": False}
        return ca.nlpsol("node_mpc", "ipopt", nlp, opts)

    # -- helpers ---------------------------------------------------------------------------
    def _unpack(self, wv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        N, nu, st = self.config.horizon, self.vessel.n_thrusters, self._stage
        body = wv[: N * st].reshape(N, st)
        X = np.vstack([body[:, :6], wv[N * st: N * st + 6][None, :]])
        return X, body[:, 6:6 + nu], body[:, 6 + nu:]

    def _initial_guess(self, x0: np.ndarray) -> np.ndarray:
        N, nu, st = self.config.horizon, self.vessel.n_thrusters, self._stage
        w = np.zeros(self._nw)
        body = w[: N * st].reshape(N, st)
        body[:, :6] = x0
        w[N * st: N * st + 6] = x0
        return w

    def _shift(self, w: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Shift a solution one stage forward (last stage repeated) and pin x_0 to the state."""
        N, st = self.config.horizon, self._stage
        out = w.copy()
        out[: (N - 1) * st] = w[st: N * st]
        out[(N - 1) * st: (N - 1) * st + 6] = w[N * st: N * st + 6]      # x_{N-1} <- x_N
        out[(N - 1) * st + 6: N * st] = w[(N - 1) * st + 6: N * st]       # keep last input, slacks
        out[:6] = x0
        return out

    def reset(self) -> None:
        """Forget the warm start (call at the start of every mission)."""
        self._warm = None

    # -- the step ----------------------------------------------------------------------------
    def solve(self, x: np.ndarray, rect: np.ndarray, ref: np.ndarray, heading: float,
              goal_node: bool = False) -> MPCResult:
        """Solve the NMPC at state ``x`` for the node ``rect`` and its target frame.

        Parameters
        ----------
        x : (6,) array
            Measured state ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s).
        rect : (4,) array
            Current node ``[xmin, ymin, xmax, ymax]`` in m.
        ref : (2,) array
            Target-frame origin in m.
        heading : float
            Target-frame heading ``psi_t`` in rad (unwrapped here to the nearest copy of ``psi``).
        goal_node : bool, optional
            Impose the terminal region (when the configuration has one).

        Returns
        -------
        MPCResult
        """
        x = np.asarray(x, dtype=float)
        psi_t = float(x[2] + wrap_angle(heading - x[2]))
        p = np.concatenate([x, np.asarray(rect, dtype=float), np.asarray(ref, dtype=float), [psi_t],
                            [1.0 if goal_node else 0.0]])
        if self._warm is None:
            w0, lam_x, lam_g = self._initial_guess(x), None, None
        else:
            w0 = self._shift(self._warm.w, x)
            lam_x, lam_g = self._warm.lam_x, self._warm.lam_g
        args = dict(x0=w0, p=p, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg)
        if lam_x is not None:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        t0 = time.perf_counter()
        sol = self._solver(**args)
        solve_s = time.perf_counter() - t0
        stats = self._solver.stats()
        success = bool(stats.get("success", False))
        status = str(stats.get("return_status", ""))
        wv = np.array(sol["x"]).ravel()
        if not np.all(np.isfinite(wv)):
            success, status = False, f"{status} (non-finite solution)"
        if success:
            self._warm = _Warm(wv, np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel())
        X, U, S = self._unpack(wv if np.all(np.isfinite(wv)) else w0)
        slack = float(np.max(S)) if S.size else 0.0
        return MPCResult(F=U[0].copy(), X=X, U=U, success=success, status=status, solve_s=solve_s,
                         slack_max=slack, iterations=int(stats.get("iter_count", 0)))

    def fallback(self, x: np.ndarray) -> np.ndarray:
        """Input to apply after a failed solve: the next input of the last good plan.

        Parameters
        ----------
        x : (6,) array
            Current state (m, m, rad, m/s, m/s, rad/s); pinned as the first stage of the shifted plan.

        Returns
        -------
        (m,) ndarray
            Thruster forces in N (zero when there is no plan yet).
        """
        if self._warm is None:
            return np.zeros(self.vessel.n_thrusters)
        self._warm = _Warm(self._shift(self._warm.w, np.asarray(x, dtype=float)))
        _, U, _ = self._unpack(self._warm.w)
        return U[0].copy()

    def predict(self, x: np.ndarray, F: np.ndarray) -> np.ndarray:
        """One step of the prediction model.

        Parameters
        ----------
        x : (6,) array
            State (m, m, rad, m/s, m/s, rad/s).
        F : (m,) array
            Thruster forces in N, held over the interval.

        Returns
        -------
        (6,) ndarray
            The predicted state after ``dt``.
        """
        return np.array(self._step(x, F)).ravel()
