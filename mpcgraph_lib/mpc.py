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

import hashlib
import math
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ConfigError
from .resources import cache_dir
from .terminal import TerminalIngredients
from .vessels import CASADI, Vessel, rk4_step, state_derivative

__all__ = ["MPCConfig", "MPCResult", "NodeMPC", "SOLVERS", "wrap_angle", "compile_cached"]

#: Solver configurations understood by :class:`NodeMPC`.
SOLVERS = ("rti", "ipopt")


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
        One of :data:`SOLVERS`: ``"rti"`` (real-time iteration: one Gauss–Newton SQP step per
        sample, QP by HPIPM, linearisation compiled to C; a sample whose QP fails is rescued by
        solving the full NLP with IPOPT) or ``"ipopt"`` (the full NLP solved to convergence,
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
    solver: str = "rti"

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


def compile_cached(f: Any, flags: tuple[str, ...] = ("-O1",)) -> Any:
    """Compile a CasADi function to a shared library once, keyed by its code, and load it.

    The C code of ``f`` is generated, hashed together with the compiler flags and the CasADi
    version, and compiled with ``gcc`` into ``<cache>/<name>_<hash>.so`` (written to a temporary
    name and renamed, so concurrent Monte Carlo workers can race safely).  Later processes load
    the library without compiling.

    Parameters
    ----------
    f : casadi.Function
        The function (SX, no external calls).
    flags : tuple of str, optional
        Compiler flags.

    Returns
    -------
    casadi.Function
        The compiled function, or ``f`` itself when no C compiler is available.
    """
    import casadi as ca

    cg = ca.CodeGenerator(f.name(), {"with_header": False})
    cg.add(f)
    src = cg.dump()
    key = hashlib.sha1((src + " ".join(flags) + ca.__version__).encode()).hexdigest()[:16]
    cache = cache_dir()
    so = cache / f"{f.name()}_{key}.so"
    if not so.exists():
        cc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
        if cc is None:
            return f
        cache.mkdir(parents=True, exist_ok=True)
        tag = f"{os.getpid()}_{time.monotonic_ns()}"
        c_file = cache / f".{f.name()}_{key}_{tag}.c"
        tmp_so = cache / f".{f.name()}_{key}_{tag}.so"
        c_file.write_text(src)
        try:
            subprocess.run(
                [cc, "-fPIC", "-shared", *flags, str(c_file), "-o", str(tmp_so), "-lm"], check=True, capture_output=True
            )
            os.replace(tmp_so, so)
        except (OSError, subprocess.CalledProcessError):
            return f
        finally:
            c_file.unlink(missing_ok=True)
            tmp_so.unlink(missing_ok=True)
    return ca.external(f.name(), str(so))


#: HPIPM settings: its default tolerances (1e-8) are never met on this QP, so it would always
#: run to its iteration limit; 1e-6 residuals give about 11 interior-point iterations.
_HPIPM = {"mode": "speed", "iter_max": 60, "res_g_max": 1e-6, "res_b_max": 1e-6, "res_d_max": 1e-6, "res_m_max": 1e-6}


#: Acceptance of a fused RTI step's QP solution: largest violation of the linearised constraints
#: (units of the constrained quantities: m, m/s, rad/s, N) and the stationarity residual
#: ``|H dw + g + A' lam_a + lam_x|_inf`` (units of the cost gradient).  HPIPM's own residual
#: tolerances are 1e-6; these leave room for its scaling.
_QP_PRIMAL_TOL = 1e-5
_QP_DUAL_TOL = 1e-4


class NodeMPC:
    """The NMPC of one vessel and configuration, built once and reused for every node.

    The decision vector is ordered by stage, ``w = [x_0, u_0, x_1, u_1, ..., x_N]`` with
    ``u_k = [F_k, s_k]`` (thrust and the stage's two slacks), and the constraints by stage,
    ``g = [gap_0, con_0, gap_1, con_1, ...]`` with ``gap_k = x_{k+1} - F(x_k, u_k)`` and ``con_k``
    written in ``(x_k, u_k)`` only, so that HPIPM detects the optimal-control structure.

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

    def __init__(
        self, vessel: Vessel, config: MPCConfig | None = None, terminal: TerminalIngredients | None = None
    ) -> None:
        import casadi as ca

        cfg = config or MPCConfig()
        cfg.validate(vessel)
        self.vessel, self.config, self.terminal = vessel, cfg, terminal
        N, nF, nx = cfg.horizon, vessel.n_thrusters, 6
        Qd, Rd = cfg.weights(vessel)
        if cfg.terminal == "lqr" and terminal is not None:
            P, alpha = terminal.P, terminal.alpha
        else:
            P, alpha = cfg.terminal_scale * np.diag(Qd), None
        use_set = alpha is not None and cfg.terminal_set
        self.P, self.alpha = P, alpha
        b = vessel.bounds
        xs = ca.SX.sym("x", nx)
        Fs = ca.SX.sym("F", nF)
        f = lambda xx, FF: state_derivative(vessel, xx, FF, CASADI)  # noqa: E731
        step = ca.Function("step", [xs, Fs], [rk4_step(f, xs, Fs, cfg.dt, cfg.rk4_substeps)])
        self._step = step
        self._rollout = step.mapaccum("rollout", N)  # (x0, F_0..F_{N-1}) -> x_1..x_N
        p = ca.SX.sym("p", nx + 4 + 3 + 1)
        x0, rect, tgt, use_T = p[0:6], p[6:10], p[10:13], p[13]
        c, s = ca.cos(tgt[2]), ca.sin(tgt[2])

        def err(xk: Any) -> Any:
            dx, dy = xk[0] - tgt[0], xk[1] - tgt[1]
            return ca.vertcat(c * dx + s * dy, -s * dx + c * dy, xk[2] - tgt[2], xk[3], xk[4], xk[5])

        Q, R, Pm = ca.diag(ca.DM(Qd)), ca.diag(ca.DM(Rd)), ca.DM(P)
        mp, mu, mr = cfg.margin
        w_parts, g_parts = [], []
        lbw: list[float] = []
        ubw: list[float] = []
        lbg: list[float] = []
        ubg: list[float] = []
        # labels (stage, slot) of every entry of w and g: the warm-start shift maps stage k+1 to k
        w_lab: list[tuple[int, int]] = []
        g_lab: list[tuple[int, int]] = []
        J = 0
        X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
        self._sl = {}
        for k in range(N):
            nu_k = nF + 2 + (1 if (use_set and k == N - 1) else 0)
            U = ca.SX.sym(f"u{k}", nu_k)
            Fk, sp, sv = U[:nF], U[nF], U[nF + 1]
            w_parts += [X[k], U]
            lbw += [-ca.inf] * nx + [b.F_min] * nF + [0.0] * (nu_k - nF)
            ubw += [ca.inf] * nx + [b.F_max] * nF + [ca.inf] * (nu_k - nF)
            w_lab += [(k, j) for j in range(nx + nu_k)]
            ek = err(X[k])
            J += cfg.dt * (ca.mtimes([ek.T, Q, ek]) + ca.mtimes([Fk.T, R, Fk]))
            J += cfg.soft_l1 * (sp + sv) + cfg.soft_l2 * (sp**2 + sv**2)
            xn = step(X[k], Fk)
            g_parts.append(X[k + 1] - xn)
            lbg += [0.0] * nx
            ubg += [0.0] * nx
            con = []
            if k == 0:
                con.append(X[0] - x0)
                lbg += [0.0] * nx
                ubg += [0.0] * nx
            # soft rectangle (20a) and surge / yaw-rate bounds (20b-c) on x_{k+1} = F(x_k, F_k)
            # two slacks per stage: sp (m) shared by the four rectangle sides, sv shared by the
            # surge (m/s) and yaw-rate (rad/s) bounds -- an exact L1 penalty on the stage's largest
            # violation of each kind, with nF + 2 QP inputs per stage instead of nF + 4
            con += [
                xn[0] + sp - rect[0] - mp,
                rect[2] - mp - xn[0] + sp,
                xn[1] + sp - rect[1] - mp,
                rect[3] - mp - xn[1] + sp,
                xn[3] + sv - b.u_min - mu,
                b.u_max - mu - xn[3] + sv,
                xn[5] + sv - b.r_min - mr,
                b.r_max - mr - xn[5] + sv,
            ]
            lbg += [0.0] * 8
            ubg += [ca.inf] * 8
            if use_set and k == N - 1:
                sT = U[nF + 2]
                eN = err(xn)
                # soft terminal region (10), active only when use_T = 1 (goal node)
                con.append(use_T * (ca.mtimes([eN.T, Pm, eN]) - alpha) - sT)
                lbg.append(-ca.inf)
                ubg.append(0.0)
                J += cfg.soft_l1 * sT + cfg.soft_l2 * sT**2
            g_parts += con
            n_con = nx + (nx if k == 0 else 0) + 8 + (1 if (use_set and k == N - 1) else 0)
            g_lab += [(k, j + (0 if k == 0 else (nx if j >= nx else 0))) for j in range(n_con)]
        w_parts.append(X[N])
        lbw += [-ca.inf] * nx
        ubw += [ca.inf] * nx
        w_lab += [(N, j) for j in range(nx)]
        eN = err(X[N])
        J += ca.mtimes([eN.T, Pm, eN])
        w = ca.vertcat(*w_parts)
        g = ca.vertcat(*g_parts)
        self._lbw, self._ubw = np.array(lbw, dtype=float), np.array(ubw, dtype=float)
        self._lbg, self._ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        self._nw, self._ng = int(w.shape[0]), int(g.shape[0])
        self._w_shift = _shift_map(w_lab)
        self._g_shift = _shift_map(g_lab)
        # where the pieces of each stage live in w
        self._x_idx = np.array([[i for i, (k, j) in enumerate(w_lab) if k == kk and j < nx] for kk in range(N + 1)])
        self._F_idx = np.array(
            [[i for i, (k, j) in enumerate(w_lab) if k == kk and nx <= j < nx + nF] for kk in range(N)]
        )
        self._s_idx = np.array([i for i, (k, j) in enumerate(w_lab) if k < N and j >= nx + nF])
        nlp = {"x": w, "p": p, "f": J, "g": g}
        self.solver_name = cfg.solver
        self._make_solver(nlp)
        self._warm: _Warm | None = None
        self._last_p: np.ndarray | None = None
        #: QPs that needed the robust HPIPM settings, and RTI steps rescued by IPOPT (diagnostics)
        self.robust_qp_calls = 0
        self.rescues = 0

    # -- solver construction ---------------------------------------------------------------
    def _make_solver(self, nlp: dict[str, Any]) -> None:
        import casadi as ca

        self._nlp = nlp
        self._ipopt: Any = None
        if self.config.solver == "ipopt":
            self._solver = self._ipopt_solver()
            return
        # real-time iteration: one SQP step per sample, the QP solved by HPIPM
        w, p, J, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        lam = ca.SX.sym("lam", g.numel())
        L = J  # Gauss-Newton: the cost is exactly quadratic in w
        name = f"rti_{self.config.solver.replace('-', '_')}_{self.vessel.name.replace('-', '_')}"
        lin = ca.Function(name, [w, p, lam], [ca.hessian(L, w)[0], ca.gradient(J, w), g, ca.jacobian(g, w)])
        self._lin = compile_cached(lin)
        qp_structure = {"h": lin.sparsity_out(0), "a": lin.sparsity_out(3)}
        self._qp = ca.conic(
            "node_qp", "hpipm", qp_structure, {"error_on_fail": False, "print_time": False, "hpipm": dict(_HPIPM)}
        )
        # the fallback QP solver when the fast one stops at its iteration limit
        self._qp_robust = ca.conic(
            "node_qp_robust",
            "hpipm",
            qp_structure,
            {"error_on_fail": False, "print_time": False, "hpipm": dict(_HPIPM, mode="robust", iter_max=300)},
        )
        self._rti = self._fused_step()

    def _fused_step(self) -> Any:
        """One SQP iteration (linearisation, QP, update) as a single CasADi call.

        The problem data then never crosses into Python, which halves the cost of an iteration
        on these small QPs.  HPIPM's return status is not visible through an embedded call, so
        the step also returns the QP's own optimality residuals (primal infeasibility of the
        linearised constraints and the stationarity residual), which :meth:`solve` checks.
        """
        import casadi as ca

        W = ca.MX.sym("w", self._nw)
        Pp = ca.MX.sym("p", self._nlp["p"].numel())
        Lam = ca.MX.sym("lam", self._ng)
        H, grad, g0, A = self._lin(W, Pp, Lam)
        lbx, ubx = ca.DM(self._lbw) - W, ca.DM(self._ubw) - W
        lba, uba = ca.DM(self._lbg) - g0, ca.DM(self._ubg) - g0
        sol = self._qp(h=H, g=grad, a=A, lbx=lbx, ubx=ubx, lba=lba, uba=uba)
        dw, lam_a, lam_x = sol["x"], sol["lam_a"], sol["lam_x"]
        Adw = ca.mtimes(A, dw)
        r_primal = ca.mmax(
            ca.vertcat(ca.fmax(lba - Adw, 0), ca.fmax(Adw - uba, 0), ca.fmax(lbx - dw, 0), ca.fmax(dw - ubx, 0))
        )
        r_dual = ca.norm_inf(ca.mtimes(H, dw) + grad + ca.mtimes(A.T, lam_a) + lam_x)
        return ca.Function("rti_step", [W, Pp, Lam], [W + dw, lam_a, r_primal, r_dual])

    def _ipopt_solver(self) -> Any:
        """The warm-started IPOPT solver of the full NLP (the baseline, and the RTI's rescue)."""
        import casadi as ca

        if self._ipopt is None:
            opts = {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.max_iter": 200,
                "ipopt.tol": 1e-6,
                "ipopt.acceptable_tol": 1e-4,
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": 1e-3,
                "ipopt.warm_start_bound_push": 1e-6,
                "ipopt.warm_start_mult_bound_push": 1e-6,
                "error_on_fail": False,
            }
            self._ipopt = ca.nlpsol("node_mpc", "ipopt", self._nlp, opts)
        return self._ipopt

    def _solve_ipopt(
        self, w0: np.ndarray, p: np.ndarray, lam_x: np.ndarray | None, lam_g: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, str, int]:
        solver = self._ipopt_solver()
        args = dict(x0=w0, p=p, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg, ubg=self._ubg)
        if lam_x is not None and lam_g is not None:
            args.update(lam_x0=lam_x, lam_g0=lam_g)
        sol = solver(**args)
        stats = solver.stats()
        return (
            np.array(sol["x"]).ravel(),
            np.array(sol["lam_x"]).ravel(),
            np.array(sol["lam_g"]).ravel(),
            bool(stats.get("success", False)),
            f"ipopt {stats.get('return_status', '')}",
            int(stats.get("iter_count", 0)),
        )

    # -- helpers ---------------------------------------------------------------------------
    def _unpack(self, wv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return wv[self._x_idx], wv[self._F_idx], wv[self._s_idx]

    def _initial_guess(self, x0: np.ndarray) -> np.ndarray:
        """Zero thrust and the prediction model's coasting response from the measured state."""
        w = np.zeros(self._nw)
        w[self._x_idx[0]] = x0
        X = np.array(self._rollout(x0, np.zeros((self.vessel.n_thrusters, self.config.horizon)))).T
        w[self._x_idx[1:]] = X if np.all(np.isfinite(X)) else x0
        return w

    def _shift(self, w: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Shift a solution one stage forward (the last stage repeated) and pin x_0 to the state.

        When the measured state is off the plan's prediction (a disturbance, noise), the states
        of the guess are instead re-simulated from the measured state under the shifted inputs,
        so that the guess stays dynamically consistent: without this, IPOPT and the QP of the
        real-time iteration often fail after a noise kick.
        """
        out = w[self._w_shift]
        predicted = out[self._x_idx[0]]
        out[self._x_idx[0]] = x0
        if np.max(np.abs(predicted - x0)) > 1e-2:  # m, rad, m/s, rad/s: well above model mismatch
            X = np.array(self._rollout(x0, out[self._F_idx].T)).T
            if np.all(np.isfinite(X)):
                out[self._x_idx[1:]] = X
        return out

    def reset(self) -> None:
        """Forget the warm start (call at the start of every mission)."""
        self._warm = None
        self._last_p = None

    # -- the step ----------------------------------------------------------------------------
    def solve(
        self, x: np.ndarray, rect: np.ndarray, ref: np.ndarray, heading: float, goal_node: bool = False
    ) -> MPCResult:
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
        psi_t = float(heading + 2 * np.pi * np.round((x[2] - heading) / (2 * np.pi)))  # nearest copy
        p = np.concatenate(
            [x, np.asarray(rect, dtype=float), np.asarray(ref, dtype=float), [psi_t], [1.0 if goal_node else 0.0]]
        )
        if self._warm is None:
            w0, lam_x, lam_g = self._initial_guess(x), None, None
        else:
            w0 = self._shift(self._warm.w, x)
            lam_x = self._warm.lam_x[self._w_shift] if self._warm.lam_x is not None else None
            lam_g = self._warm.lam_g[self._g_shift] if self._warm.lam_g is not None else None
        t0 = time.perf_counter()
        try:
            if self.config.solver == "ipopt":
                wv, lx, lg, success, status, iters = self._solve_ipopt(w0, p, lam_x, lam_g)
            else:
                switched = self._last_p is None or not np.array_equal(p[6:], self._last_p[6:])
                n_it = self.config.rti_switch_iterations if switched else self.config.rti_iterations
                wv, lam = w0, (lam_g if lam_g is not None else np.zeros(self._ng))
                success, status = True, ""
                for _ in range(n_it):
                    w_new, lam_new, r_p, r_d = self._rti(wv, p, lam)
                    if float(r_p) <= _QP_PRIMAL_TOL and float(r_d) <= _QP_DUAL_TOL:
                        wv, lam = np.array(w_new).ravel(), np.array(lam_new).ravel()
                        continue
                    # not solved to tolerance: the same QP again, by robust HPIPM with its status
                    self.robust_qp_calls += 1
                    H, gf, g0, A = self._lin(wv, p, lam)
                    g0 = np.array(g0).ravel()
                    sol = self._qp_robust(
                        h=H, g=gf, a=A, lbx=self._lbw - wv, ubx=self._ubw - wv, lba=self._lbg - g0, uba=self._ubg - g0
                    )
                    st = self._qp_robust.stats()
                    if not st.get("success", False):
                        success, status = False, f"hpipm status {st.get('return_status', '')}"
                        break
                    wv = wv + np.array(sol["x"]).ravel()
                    lam = np.array(sol["lam_a"]).ravel()
                lx, lg = None, lam
                status = status or "hpipm ok"
                iters = n_it
                if not success:
                    # rescue: the full NLP, warm-started from the shifted plan
                    self.rescues += 1
                    wv, lx, lg, success, status, iters = self._solve_ipopt(w0, p, None, None)
                    lx = None
        except RuntimeError as exc:  # e.g. NaN in the problem data
            wv, lx, lg, success, status, iters = w0, None, None, False, f"exception: {exc}".splitlines()[0], 0
        solve_s = time.perf_counter() - t0
        if not np.all(np.isfinite(wv)):
            success, status = False, f"{status} (non-finite solution)"
        self._last_p = p
        if success:
            self._warm = _Warm(wv, lx, lg)
        X, U, S = self._unpack(wv if np.all(np.isfinite(wv)) else w0)
        slack = float(np.max(S)) if S.size else 0.0
        return MPCResult(
            F=U[0].copy(), X=X, U=U, success=success, status=status, solve_s=solve_s, slack_max=slack, iterations=iters
        )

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


def _shift_map(labels: list[tuple[int, int]]) -> np.ndarray:
    """Index map that moves every entry of stage k+1 to stage k (the last stage keeps its own)."""
    where = {lab: i for i, lab in enumerate(labels)}
    return np.array([where.get((k + 1, j), i) for i, (k, j) in enumerate(labels)], dtype=np.int64)
