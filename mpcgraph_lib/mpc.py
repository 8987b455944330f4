"""The per-rectangle nonlinear MPC (paper Sec. III.C, eq. 20; spec 5.4): the solver of the node's problem.

In the current node the MPC regulates the vessel to rest at the node's target frame
(origin ``ref``, heading ``psi_t``) by solving the problem of :mod:`~mpcgraph_lib.ocp`
(:func:`~mpcgraph_lib.ocp.transcribe`, built once per vessel and configuration).

:class:`NodeMPC` adds the solver: each step warm-starts from the shifted previous solution, a
:class:`WarmStart` that the caller carries from one solve to the next (the NodeMPC itself does
not change, so one serves every run).  A failed solve is reported (``success = False``) and the
caller falls back on the shifted previous plan.  :class:`MPCConfig` and :data:`SOLVERS` are
re-exported from :mod:`~mpcgraph_lib.ocp`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .codegen import NumpyFunction, compile_cached
from .ocp import SOLVERS, MPCConfig, NodeOCP, transcribe
from .terminal import TerminalIngredients
from .vessels import Vessel

__all__ = ["MPCConfig", "MPCResult", "WarmStart", "NodeMPC", "SOLVERS"]


@dataclass(frozen=True)
class WarmStart:
    """What the NMPC carries from one sample to the next within a run (the run owns it).

    Attributes
    ----------
    w : ndarray or None
        Decision vector of the last accepted plan (see :class:`NodeOCP`); ``None`` before the
        first accepted solve.
    lam_x : ndarray or None
        Multipliers of the bounds on ``w`` of that plan (IPOPT only).
    lam_g : ndarray or None
        Multipliers of the constraints ``g`` of that plan.
    p : ndarray or None
        Parameters of the last solve, accepted or not (the real-time iteration runs more SQP
        iterations when the node, i.e. ``p[6:]``, changed).
    qp : ndarray or None
        ``sqp-hpipm``: the last QP's solution (multipliers and slacks), from which the next
        sample's QP starts (HPIPM's dual warm start); ``None``: a cold start.
    observer : Any
        What a disturbance observer carries to the next sample (issue 24's estimate,
        :mod:`~mpcgraph_lib.estimate`); ``None`` without one.
    """

    w: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    p: np.ndarray | None = None
    qp: np.ndarray | None = None
    observer: Any = None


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
    solve_cpu_s : float
        CPU time of the solving thread during the solve in s (on a shared machine nearer the
        time a quiet machine takes than the wall time).
    slack_max : float
        Largest constraint slack in the plan (0 when all softened constraints hold).
    iterations : int
        Solver iterations (SQP iterations of the real-time paths, IPOPT's iterations).
    qp_iterations : int
        Interior-point iterations of all the sample's QPs (``sqp-hpipm``; 0 otherwise).
    warm : WarmStart or None
        The warm start for the next sample (pass it to the next :meth:`NodeMPC.solve`); ``None``
        from a result not made by :meth:`NodeMPC.solve`.
    robust_qp_calls : int
        QPs of this solve that needed the robust HPIPM settings (real-time iteration).
    rescued : bool
        Whether the real-time iteration failed and IPOPT solved the full NLP instead.
    current : (2,) ndarray or None
        The water current the plan was predicted in (map frame, m/s: the observer's estimate,
        :mod:`~mpcgraph_lib.estimate`); ``None`` for the NMPC unaware of the sea.
    """

    F: np.ndarray
    X: np.ndarray
    U: np.ndarray
    success: bool
    status: str
    solve_s: float
    slack_max: float
    iterations: int = 0
    warm: WarmStart | None = None
    robust_qp_calls: int = 0
    rescued: bool = False
    solve_cpu_s: float = 0.0
    qp_iterations: int = 0
    current: np.ndarray | None = None


@dataclass(frozen=True)
class _Start:
    """What a solver path starts from: the shifted warm start (or the coasting guess) ``w0``, the
    parameters ``p``, the shifted multipliers, whether the node changed, and the run's QP state."""

    w0: np.ndarray
    p: np.ndarray
    lam_x: np.ndarray | None
    lam_g: np.ndarray | None
    switched: bool
    qp: np.ndarray | None


@dataclass
class _Solution:
    """What a solver path returns: the new decision vector, multipliers and status."""

    w: np.ndarray
    lam_x: np.ndarray | None
    lam_g: np.ndarray | None
    success: bool
    status: str
    iterations: int
    robust_qp_calls: int = 0
    rescued: bool = False
    qp_iterations: int = 0
    qp: np.ndarray | None = None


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
    """The NMPC of one vessel and configuration, built once and reused for every node and run.

    Construction transcribes the problem (:func:`transcribe`, kept as :attr:`ocp`) and builds the
    configured solver path; after that the object does not change, so one NodeMPC serves every
    run of a study.  What carries over from one sample to the next is a :class:`WarmStart`,
    returned in every :class:`MPCResult` and owned by the caller (the closed loop keeps it in
    the run)::

        warm = None
        for each sample:
            res = mpc.solve(x, rect, ref, heading, warm=warm)
            warm = res.warm

    Solver paths (:data:`SOLVERS`): a path is a method ``_solve_<name>(start) -> _Solution``
    taking a ``_Start`` (the shifted warm start or the coasting initial guess, the parameters,
    the multipliers, the switch flag, the QP state), listed in :attr:`_paths`; whatever it needs is built in
    ``_build_<name>``.  :meth:`solve` does the common part around it: the parameters, the warm
    start, timing, and the result.

    Parameters
    ----------
    vessel : Vessel
        Prediction model and bounds.
    config : MPCConfig, optional
        Horizon, weights, solver.
    terminal : TerminalIngredients or None, optional
        Chen–Allgöwer ingredients (fully actuated vessel); ``None`` uses ``terminal_scale * Q``
        and no terminal set.
    qp_settings : HpipmSettings or None, optional
        HPIPM's settings for the ``sqp-hpipm`` path (:class:`~mpcgraph_lib.hpipm.HpipmSettings`;
        ``None``: its defaults in the configuration's ``qp_mode``).
    """

    def __init__(
        self,
        vessel: Vessel,
        config: MPCConfig | None = None,
        terminal: TerminalIngredients | None = None,
        qp_settings: Any = None,
    ) -> None:
        cfg = config or MPCConfig()
        cfg.validate(vessel)
        self.vessel, self.config, self.terminal = vessel, cfg, terminal
        self.qp_settings = qp_settings
        #: the transcribed problem
        self.ocp = self._transcribe(vessel, cfg, terminal)
        self._rollout = NumpyFunction(self.ocp.rollout)  # the warm start's roll-out, compiled
        self.P, self.alpha = self.ocp.P, self.ocp.alpha
        self.solver_name = cfg.solver
        self._paths = {
            "sqp-hpipm": self._solve_sqp_hpipm,
            "rti": self._solve_rti,
            "ipopt": self._solve_ipopt,
            "fatrop": self._solve_fatrop,
        }
        # the entries of w an SQP step's size is measured on (states and thrusts, not slacks)
        self._xf = np.sort(np.concatenate([self.ocp.x_idx.ravel(), self.ocp.F_idx.ravel()]))
        # flat index maps of the warm-start shift: x_0, the states x_1..x_N and the thrusts in stage order
        self._x0 = self.ocp.x_idx[0]
        self._x_rest = self.ocp.x_idx[1:].ravel()
        self._F_flat = self.ocp.F_idx.ravel()
        getattr(self, f"_build_{cfg.solver.replace('-', '_')}")()

    #: suffix of the compiled functions' names (a subclass with another problem sets its own)
    _kind = ""

    def _transcribe(self, vessel: Vessel, config: MPCConfig, terminal: TerminalIngredients | None) -> NodeOCP:
        """The problem this NMPC solves (:func:`~mpcgraph_lib.ocp.transcribe`; a subclass may transcribe another)."""
        return transcribe(vessel, config, terminal)

    # -- solver construction ---------------------------------------------------------------
    def _build_ipopt(self) -> None:
        """IPOPT is built on first use (:attr:`_ipopt`)."""

    def _build_fatrop(self) -> None:
        """fatrop is built on first use (:attr:`_fatrop`)."""

    def _build_sqp_hpipm(self) -> None:
        """The SQP iterations in C with HPIPM called directly (:class:`~mpcgraph_lib.hpipm.HpipmStep`)."""
        from .hpipm import HpipmSettings, HpipmStep

        if self.qp_settings is None:
            self.qp_settings = HpipmSettings(mode=self.config.qp_mode)
        self._hpipm = HpipmStep(
            self.ocp, f"sqp_hpipm_{self.vessel.name.replace('-', '_')}{self._kind}", self.qp_settings
        )

    def _build_rti(self) -> None:
        """Real-time iteration through CasADi: the compiled Gauss–Newton linearisation and the HPIPM plugin."""
        import casadi as ca

        w, p, J, g = (self.ocp.nlp[k] for k in ("x", "p", "f", "g"))
        lam = ca.SX.sym("lam", g.numel())
        L = J  # Gauss-Newton: the cost is exactly quadratic in w
        name = f"rti_{self.vessel.name.replace('-', '_')}{self._kind}"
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
        linearised constraints and the stationarity residual), which :meth:`_solve_rti` checks.
        """
        import casadi as ca

        ocp = self.ocp
        W = ca.MX.sym("w", ocp.n_w)
        Pp = ca.MX.sym("p", ocp.nlp["p"].numel())
        Lam = ca.MX.sym("lam", ocp.n_g)
        H, grad, g0, A = self._lin(W, Pp, Lam)
        lbx, ubx = ca.DM(ocp.lbw) - W, ca.DM(ocp.ubw) - W
        lba, uba = ca.DM(ocp.lbg) - g0, ca.DM(ocp.ubg) - g0
        sol = self._qp(h=H, g=grad, a=A, lbx=lbx, ubx=ubx, lba=lba, uba=uba)
        dw, lam_a, lam_x = sol["x"], sol["lam_a"], sol["lam_x"]
        Adw = ca.mtimes(A, dw)
        r_primal = ca.mmax(
            ca.vertcat(ca.fmax(lba - Adw, 0), ca.fmax(Adw - uba, 0), ca.fmax(lbx - dw, 0), ca.fmax(dw - ubx, 0))
        )
        r_dual = ca.norm_inf(ca.mtimes(H, dw) + grad + ca.mtimes(A.T, lam_a) + lam_x)
        return ca.Function("rti_step", [W, Pp, Lam], [W + dw, lam_a, r_primal, r_dual])

    @functools.cached_property
    def _ipopt(self) -> Any:
        """The warm-started IPOPT solver of the full NLP (the baseline, and the RTI's rescue), built on first use."""
        import casadi as ca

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
        return ca.nlpsol("node_mpc", "ipopt", self.ocp.nlp, opts)

    @functools.cached_property
    def _fatrop(self) -> Any:
        """fatrop on the full NLP, its stage structure detected by CasADi from the transcription's
        order (``x_k, F_k, slacks`` then the gap, pin and bound rows of each stage), built on first use;
        the tolerance and iteration limit of :attr:`_ipopt`."""
        import casadi as ca

        opts = {
            "structure_detection": "auto",
            "equality": [bool(e) for e in self.ocp.lbg == self.ocp.ubg],
            "expand": True,
            "print_time": False,
            "error_on_fail": False,
            "fatrop": {"print_level": 0, "max_iter": 200, "tol": 1e-6, "mu_init": 1e-3},
        }
        return ca.nlpsol("node_mpc_fatrop", "fatrop", self.ocp.nlp, opts)

    @functools.cached_property
    def _cost(self) -> Any:
        import casadi as ca

        return ca.Function("J", [self.ocp.nlp["x"], self.ocp.nlp["p"]], [self.ocp.nlp["f"]])

    # -- solver paths ------------------------------------------------------------------------
    def _solve_ipopt(self, start: _Start) -> _Solution:
        """The full NLP solved to convergence by IPOPT, warm-started (primal and, if given, dual)."""
        return self._solve_nlp(self._ipopt, "ipopt", start)

    def _solve_fatrop(self, start: _Start) -> _Solution:
        """The full NLP solved to convergence by fatrop, warm-started (primal and, if given, dual)."""
        return self._solve_nlp(self._fatrop, "fatrop", start)

    def _solve_nlp(self, solver: Any, label: str, start: _Start) -> _Solution:
        """The full NLP solved by a CasADi ``nlpsol`` from the start (its multipliers when given)."""
        ocp = self.ocp
        args = dict(x0=start.w0, p=start.p, lbx=ocp.lbw, ubx=ocp.ubw, lbg=ocp.lbg, ubg=ocp.ubg)
        if start.lam_x is not None and start.lam_g is not None:
            args.update(lam_x0=start.lam_x, lam_g0=start.lam_g)
        sol = solver(**args)
        stats = solver.stats()
        return _Solution(
            w=np.array(sol["x"]).ravel(),
            lam_x=np.array(sol["lam_x"]).ravel(),
            lam_g=np.array(sol["lam_g"]).ravel(),
            success=bool(stats.get("success", False)),
            status=f"{label} {stats.get('return_status', '')}",
            iterations=int(stats.get("iter_count", 0)),
        )

    def _iterations(self, switched: bool) -> int:
        """SQP iterations at most in this sample (more after a node switch)."""
        return self.config.rti_switch_iterations if switched else self.config.rti_iterations

    def _solve_sqp_hpipm(self, start: _Start) -> _Solution:
        """Gauss–Newton SQP in C, HPIPM solving each QP (:class:`~mpcgraph_lib.hpipm.HpipmStep`):
        up to the sample's budget, stopping at a step of at most ``sqp_tol``, the first QP warm-
        started from the run's last QP state ``qp``; a QP neither HPIPM mode solves sends the
        sample to the rescue by IPOPT."""
        it = self._iterations(start.switched)
        w, status, state = self._hpipm(start.w0, start.p, it, self.config.sqp_tol, start.qp)
        info = self._hpipm.info
        robust = int(info[2])
        if status != 0 or not np.all(np.isfinite(w)):
            return self._rescue(start, robust)
        return _Solution(
            w, None, None, True, "hpipm ok", int(info[0]), robust_qp_calls=robust, qp_iterations=int(info[1]), qp=state
        )

    def _solve_rti(self, start: _Start) -> _Solution:
        """SQP through CasADi: up to the sample's budget of fused steps (:meth:`_fused_iteration`),
        stopping at a step of at most ``sqp_tol``, each retried by robust HPIPM when its QP is
        not solved to tolerance; if that fails too, the rescue by IPOPT."""
        p = start.p
        wv, lam = start.w0, (start.lam_g if start.lam_g is not None else np.zeros(self.ocp.n_g))
        robust, done, tol = 0, 0, self.config.sqp_tol
        for _ in range(self._iterations(start.switched)):
            step = self._fused_iteration(wv, p, lam)
            if step is None:
                robust += 1
                step = self._robust_iteration(wv, p, lam)
                if isinstance(step, str):
                    return self._rescue(start, robust)
            size = float(np.max(np.abs(step[0][self._xf] - wv[self._xf])))
            (wv, lam), done = step, done + 1
            if tol is not None and size <= tol:
                break
        return _Solution(wv, None, lam, True, "hpipm ok", done, robust_qp_calls=robust)

    def _fused_iteration(self, wv: np.ndarray, p: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """One SQP step by the fused CasADi call: the new ``(w, lam)``, or ``None`` when its QP
        missed the residual tolerances."""
        w_new, lam_new, r_p, r_d = self._rti(wv, p, lam)
        if float(r_p) <= _QP_PRIMAL_TOL and float(r_d) <= _QP_DUAL_TOL:
            return np.array(w_new).ravel(), np.array(lam_new).ravel()
        return None

    def _robust_iteration(self, wv: np.ndarray, p: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray] | str:
        """The SQP step's QP again, by robust HPIPM with its status: the new ``(w, lam)``, or the failed status."""
        ocp = self.ocp
        H, gf, g0, A = self._lin(wv, p, lam)
        g0 = np.array(g0).ravel()
        sol = self._qp_robust(h=H, g=gf, a=A, lbx=ocp.lbw - wv, ubx=ocp.ubw - wv, lba=ocp.lbg - g0, uba=ocp.ubg - g0)
        st = self._qp_robust.stats()
        if not st.get("success", False):
            return f"hpipm status {st.get('return_status', '')}"
        return wv + np.array(sol["x"]).ravel(), np.array(sol["lam_a"]).ravel()

    def _rescue(self, start: _Start, robust: int) -> _Solution:
        """A failed real-time iteration: the full NLP by IPOPT, warm-started from the shifted plan."""
        sol = self._solve_ipopt(dataclasses.replace(start, lam_x=None, lam_g=None))
        return dataclasses.replace(sol, lam_x=None, robust_qp_calls=robust, rescued=True)

    # -- warm start ------------------------------------------------------------------------
    def _unpack(self, wv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return wv[self.ocp.x_idx], wv[self.ocp.F_idx], wv[self.ocp.s_idx]

    def _roll(self, x0: np.ndarray, F: np.ndarray, p: np.ndarray | None) -> np.ndarray:
        """The prediction model's states ``x_1 .. x_N`` as columns, in the current of ``p`` if it has one."""
        if self.ocp.current is None or p is None:
            return self._rollout(x0, F)
        return self._rollout(x0, F, p[self.ocp.current])

    def _initial_guess(self, x0: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        """Zero thrust and the prediction model's coasting response from the measured state."""
        ocp = self.ocp
        w = np.zeros(ocp.n_w)
        w[ocp.x_idx[0]] = x0
        X = self._roll(x0, np.zeros((self.vessel.n_thrusters, self.config.horizon)), p).T
        w[ocp.x_idx[1:]] = X if np.all(np.isfinite(X)) else x0
        return w

    def _shift(self, w: np.ndarray, x0: np.ndarray, p: np.ndarray | None = None) -> np.ndarray:
        """Shift a solution one stage forward (the last stage repeated) and pin x_0 to the state.

        When the measured state is off the plan's prediction (a disturbance, noise), the states
        of the guess are instead re-simulated from the measured state under the shifted inputs,
        so that the guess stays dynamically consistent: without this, IPOPT and the QP of the
        real-time iteration often fail after a noise kick.
        """
        out = w[self.ocp.w_shift]
        predicted = out[self._x0]
        out[self._x0] = x0
        if np.max(np.abs(predicted - x0)) > 1e-2:  # m, rad, m/s, rad/s: well above model mismatch
            X = self._roll(x0, out[self._F_flat], p)  # (6, N): x_1 .. x_N as columns
            if np.all(np.isfinite(X)):
                out[self._x_rest] = X.ravel(order="F")
        return out

    def _guess(
        self, x: np.ndarray, warm: WarmStart | None, p: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Primal and dual starting point: the shifted warm start, or the coasting guess without one."""
        if warm is None or warm.w is None:
            return self._initial_guess(x, p), None, None
        lam_x = warm.lam_x[self.ocp.w_shift] if warm.lam_x is not None else None
        lam_g = warm.lam_g[self.ocp.g_shift] if warm.lam_g is not None else None
        return self._shift(warm.w, x, p), lam_x, lam_g

    # -- public ------------------------------------------------------------------------------
    def parameters(
        self, x: np.ndarray, rect: np.ndarray, ref: np.ndarray, heading: float, goal_node: bool = False
    ) -> np.ndarray:
        """The parameter vector ``p`` of the problem (see :class:`NodeOCP`) for a state and node.

        Parameters
        ----------
        x : (6,) array
            Measured state ``[x, y, psi, u, v, r]`` (m, m, rad, m/s, m/s, rad/s).
        rect : (4,) array
            Current node ``[xmin, ymin, xmax, ymax]`` in m.
        ref : (2,) array
            Target-frame origin in m.
        heading : float
            Target-frame heading in rad, unwrapped here to the copy nearest to ``psi``.
        goal_node : bool, optional
            Impose the terminal region (when the configuration has one).

        Returns
        -------
        (14,) ndarray
        """
        x = np.asarray(x, dtype=float)
        heading = float(heading)
        psi_t = heading + 2 * math.pi * round((float(x[2]) - heading) / (2 * math.pi))  # nearest copy
        p = np.empty(14)
        p[0:6], p[6:10], p[10:12], p[12], p[13] = x, rect, ref, psi_t, 1.0 if goal_node else 0.0
        return p

    def solve(
        self,
        x: np.ndarray,
        rect: np.ndarray,
        ref: np.ndarray,
        heading: float,
        goal_node: bool = False,
        warm: WarmStart | None = None,
    ) -> MPCResult:
        """Solve the NMPC at state ``x`` for the node ``rect`` and its target frame.

        Parameters
        ----------
        x, rect, ref, heading, goal_node : as in :meth:`parameters`
            Measured state (m, m, rad, m/s, m/s, rad/s), current node (m), target-frame origin
            (m) and heading (rad), and whether it is the goal node.
        warm : WarmStart, optional
            The previous result's :attr:`MPCResult.warm`; ``None`` at the start of a run (cold
            start from the coasting response).

        Returns
        -------
        MPCResult
            With the warm start for the next sample in ``warm``.
        """
        x = np.asarray(x, dtype=float)
        p = self.parameters(x, rect, ref, heading, goal_node)
        switched = warm is None or warm.p is None or not np.array_equal(p[6:], warm.p[6:])
        return self._solve_parameters(x, p, warm, switched)

    def _solve_parameters(self, x: np.ndarray, p: np.ndarray, warm: WarmStart | None, switched: bool) -> MPCResult:
        """The common part of a solve: warm start, the configured solver path, timing, result."""
        w0, lam_x, lam_g = self._guess(x, warm, p)
        start = _Start(w0, p, lam_x, lam_g, switched, warm.qp if warm is not None else None)
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            sol = self._paths[self.config.solver](start)
        except RuntimeError as exc:  # e.g. NaN in the problem data
            sol = _Solution(w0, None, None, False, f"exception: {exc}".splitlines()[0], 0)
        res = self._result(sol, w0, p, warm, time.perf_counter() - t0)
        res.solve_cpu_s = time.thread_time() - c0
        return res

    def _result(
        self, sol: _Solution, w0: np.ndarray, p: np.ndarray, warm: WarmStart | None, solve_s: float
    ) -> MPCResult:
        finite = bool(np.all(np.isfinite(sol.w)))
        success, status = sol.success and finite, sol.status if finite else f"{sol.status} (non-finite solution)"
        if success:
            nxt = WarmStart(sol.w, sol.lam_x, sol.lam_g, p, sol.qp, warm.observer if warm is not None else None)
        else:  # keep the last good plan for the fallback
            nxt = dataclasses.replace(warm or WarmStart(), p=p)
        X, U, S = self._unpack(sol.w if finite else w0)
        return MPCResult(
            F=U[0].copy(),
            X=X,
            U=U,
            success=success,
            status=status,
            solve_s=solve_s,
            slack_max=float(np.max(S)) if S.size else 0.0,
            iterations=sol.iterations,
            warm=nxt,
            robust_qp_calls=sol.robust_qp_calls,
            rescued=sol.rescued,
            qp_iterations=sol.qp_iterations,
        )

    def fallback(self, x: np.ndarray, warm: WarmStart | None) -> tuple[np.ndarray, WarmStart | None]:
        """Input to apply after a failed solve: the next input of the last good plan.

        Parameters
        ----------
        x : (6,) array
            Current state (m, m, rad, m/s, m/s, rad/s); pinned as the first stage of the shifted plan.
        warm : WarmStart or None
            The run's warm start.

        Returns
        -------
        F : (m,) ndarray
            Thruster forces in N (zero when there is no plan yet).
        warm : WarmStart or None
            The warm start with the plan shifted by one stage (its multipliers dropped).
        """
        if warm is None or warm.w is None:
            return np.zeros(self.vessel.n_thrusters), warm
        nxt = WarmStart(self._shift(warm.w, np.asarray(x, dtype=float), warm.p), p=warm.p, observer=warm.observer)
        _, U, _ = self._unpack(nxt.w)
        return U[0].copy(), nxt

    def objective(self, warm: WarmStart) -> float:
        """The NLP objective ``J`` (module docstring) at a warm start's plan and parameters.

        Parameters
        ----------
        warm : WarmStart
            E.g. :attr:`MPCResult.warm` of an accepted solve: its plan ``w`` and parameters ``p``.

        Returns
        -------
        float
            The cost of the plan, slack penalties included (units of the weighted squares).
        """
        if warm.w is None or warm.p is None:
            raise ValueError("warm has no plan: objective needs a WarmStart of an accepted solve")
        return float(self._cost(warm.w, warm.p))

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
        return np.array(self.ocp.step(x, F)).ravel()
