"""The NMPC's SQP step in C, its QPs solved by HPIPM called directly (solver ``sqp-hpipm``).

HPIPM (Frison and Diehl, 2020) is the interior-point solver for optimal-control QPs that the
field's NMPC tools use; the pinned CasADi wheel ships it (``libhpipm.so``, ``libblasfeo.so`` and
their headers).  Through CasADi's ``conic('hpipm')`` plugin it is slow on these small QPs: the
plugin rebuilds HPIPM's structures and workspace on every call and turns every slack into an
extra input.  Here one compiled function does a whole sample:

* a CasADi-generated function writes the stage blocks of the Gauss–Newton QP at the current
  iterate (dynamics ``B_0, A_k, B_k, b_k``, cost ``Q_k, q_k, R_k, r_k``, thrust bounds, the soft
  state bounds of :attr:`~mpcgraph_lib.ocp.NodeOCP.box_states` and the linearised terminal
  row) straight into the buffers handed to HPIPM;
* HPIPM's dimensions, QP, solution, arguments and workspaces are made once (per
  :class:`~mpcgraph_lib.mpc.NodeMPC`) and only their numbers are written at every call; the
  soft constraints use HPIPM's own slacks (``idxs``, ``Zl, Zu, zl, zu``: the NLP's exact L1 plus
  quadratic penalty, no extra inputs); the measured state is eliminated (stage 0 has no state);
* the SQP iterations run in C, up to a budget, stopping when the step is small; a QP that the
  configured mode does not solve is solved again in HPIPM's ROBUST mode, and a QP that neither
  solves is reported (the caller rescues the sample with IPOPT).

The QP is the one :func:`~mpcgraph_lib.ocp.transcribe` defines (the NLP's slacks are HPIPM's
slacks: ``lo - s <= x <= hi + s`` with one slack per bound pair has the same optimum as HPIPM's
``lo - s_l <= x <= hi + s_u``, since at most one of the two is positive), so iterated to
convergence the step reaches IPOPT's optimum (tested).  The source (``hpipm_step.c`` after the
generated code) is compiled once into the cache and linked against the wheel's libraries.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from .codegen import c_compiler, compile_source
from .errors import ConfigError
from .ocp import QP_MODES, NodeOCP

__all__ = ["HpipmSettings", "HpipmStep", "casadi_library_dir"]

#: HPIPM's modes (``enum hpipm_mode``)
MODES = {name: i for i, name in enumerate(QP_MODES)}


@dataclass(frozen=True)
class HpipmSettings:
    """HPIPM's interior-point settings (chosen by measurement: ``docs/decisions.md``).

    Attributes
    ----------
    mode : str
        ``"speed_abs"``, ``"speed"``, ``"balance"`` or ``"robust"`` (HPIPM's ``hpipm_mode``).
    iter_max : int
        Interior-point iterations at most (HPIPM's default of 15 is hit on saturated QPs).
    tol_stat, tol_eq, tol_ineq, tol_comp : float
        Tolerances on the stationarity, equality, inequality and complementarity residuals
        (units of the cost gradient; m, rad, m/s, rad/s; the same; their products).
    robust_iter_max : int
        Iterations at most of the ROBUST retry of a QP the configured mode did not solve.
    warm_start : bool
        Start each QP's interior-point method from the multipliers and slacks where the last
        QP ended (the previous SQP iteration, or the previous sample), the primal step at 0.
    mu0 : float
        HPIPM's initial barrier parameter (0: its default; used by cold starts only).
    shift_duals : bool
        Shift the run's QP state (the previous sample's last QP) by one stage before the first
        QP of a sample, as the primal iterate is shifted (stage ``k`` starts from the previous
        stage ``k + 1``; the last two stages keep their own); ``False``: unshifted.
    hot_start : bool
        With ``warm_start``, HPIPM's hot start (``warm_start = 3``: the multipliers and slacks
        used as they are) instead of its warm start (``2``: clipped from below first).
    split_step, abs_form, pred_corr, cond_pred_corr, t0_init : int
        HPIPM's interior-point options of those names (negative: the mode's default).
    lam0_min, t0_min, reg_prim : float
        HPIPM's options of those names (0: the mode's default; this HPIPM's warm start ignores
        ``lam0_min`` and ``t0_min``).
    warm_mu : float
        With ``warm_start``: > 0 recentres the warm start instead of HPIPM's own warm start
        (which raises every multiplier and slack to at least 0.1: for the soft bounds' slacks,
        whose multipliers are near ``soft_l1``, products near 100): of each multiplier-slack pair
        whose product is below ``warm_mu`` the smaller is raised to make it ``warm_mu``, and
        HPIPM hot-starts from there (``warm_start = 3``); 0: HPIPM's warm start.
    warm_cap : float
        With ``warm_start`` (and ``warm_mu`` 0): > 0 applies HPIPM's warm-start rule (multipliers
        and slacks raised to at least 0.1) except that a pair whose smaller member was below 0.1
        is raised only up to a product of ``warm_cap``, then hot-starts; 0: HPIPM's warm start.
    warm_slacks : bool
        With ``warm_start``: the constraint slacks of the warm start recomputed for the new QP at
        its primal start (the iterate: each bound's distance, plus the soft slack), the
        multipliers kept; ``False``: the last QP's slacks as they are.
    warm_costates : bool
        With ``warm_start``: the dynamics multipliers of the warm start recomputed for the new QP
        by the adjoint recursion from its bound multipliers (the states' stationarity rows zero
        at the primal start); ``False``: the last QP's.
    cond_horizon : int
        Number of stages (dimensionless, ``1 .. N``) of the QP after HPIPM's partial condensing
        (``d_part_cond_qp_*``: blocks of ``N / cond_horizon`` consecutive stages, each block's
        states but its first eliminated, the eliminated states' soft bounds made soft general
        rows with the same slacks), solved by the same interior-point method and expanded back to
        the full QP's solution; the dual warm start is then the condensed QP's.  0: no condensing.
        Not combined with ``shift_duals``, ``warm_slacks``, ``warm_costates``, ``warm_mu`` or
        ``warm_cap`` (they work on the full QP's stages; ``ValueError``).  In ``"speed"`` mode
        the condensed QPs need the ROBUST retry more often than the full ones (they lose
        stationarity accuracy near convergence); ``"speed_abs"`` does not (measured in
        ``docs/performance.md``).
    ric_alg : int
        HPIPM's Riccati algorithm in the interior-point method (``0`` classical, ``1`` square
        root; negative: the mode's default, 1); the ROBUST retry keeps its default.
    tau_min : float
        HPIPM's smallest barrier parameter the interior-point method aims at (dimensionless
        product of multiplier and slack units; 0: the mode's default, 1e-16); the ROBUST retry
        keeps its default.

    Raises
    ------
    ValueError
        For a negative ``cond_horizon`` or one combined with the full-QP warm-start options.
    """

    mode: str = "speed"
    iter_max: int = 50
    tol_stat: float = 1e-6
    tol_eq: float = 1e-8
    tol_ineq: float = 1e-8
    tol_comp: float = 1e-8
    robust_iter_max: int = 300
    warm_start: bool = True
    mu0: float = 0.0
    shift_duals: bool = False
    hot_start: bool = False
    split_step: int = -1
    lam0_min: float = 0.0
    t0_min: float = 0.0
    abs_form: int = -1
    pred_corr: int = -1
    cond_pred_corr: int = -1
    reg_prim: float = 0.0
    t0_init: int = -1
    warm_mu: float = 0.0
    warm_cap: float = 0.0
    warm_slacks: bool = False
    warm_costates: bool = False
    cond_horizon: int = 0
    ric_alg: int = -1
    tau_min: float = 0.0

    def __post_init__(self) -> None:
        if self.cond_horizon < 0:
            raise ValueError(f"cond_horizon must be >= 0 (0: no condensing), got {self.cond_horizon}")
        if self.cond_horizon:
            full = {"shift_duals": self.shift_duals, "warm_slacks": self.warm_slacks,
                    "warm_costates": self.warm_costates, "warm_mu": self.warm_mu > 0,
                    "warm_cap": self.warm_cap > 0}  # fmt: skip
            bad = [k for k, v in full.items() if v]
            if bad:
                raise ValueError(
                    f"cond_horizon {self.cond_horizon} cannot be combined with {', '.join(bad)}: "
                    "they act on the full QP's stages, the warm start of a condensed QP is its own"
                )

    def vector(self) -> np.ndarray:
        """The settings in ``mpc_create``'s order."""
        return np.array(
            [MODES[self.mode], self.iter_max, self.tol_stat, self.tol_eq, self.tol_ineq, self.tol_comp,
             self.robust_iter_max, (3 if self.hot_start else 2) if self.warm_start else 0, self.mu0,
             int(self.shift_duals), self.split_step, self.lam0_min, self.t0_min, self.abs_form, self.pred_corr,
             self.cond_pred_corr, self.reg_prim, self.t0_init, self.warm_mu,
             self.warm_cap, int(self.warm_slacks), int(self.warm_costates), self.cond_horizon,
             self.ric_alg, self.tau_min],
            dtype=float,
        )  # fmt: skip


def casadi_library_dir() -> str:
    """The folder of the installed ``casadi`` package (``libhpipm.so``, ``libblasfeo.so``, ``include/``).

    Returns
    -------
    str
    """
    import casadi as ca

    return os.path.dirname(ca.__file__)


def _qp_function(ocp: NodeOCP, name: str) -> Any:
    """The CasADi function ``(w, p) -> stage blocks`` of the Gauss–Newton QP at the iterate ``w``.

    Outputs in ``hpipm_step.c``'s order, each the stages' blocks stacked column-major: ``B``
    (stages 0..N-1), ``b``, ``A`` (1..N-1), ``Q, q`` (1..N), ``R, r`` (0..N-1), the thrust bounds
    ``lbu, ubu`` and the soft state bounds ``lbx, ubx`` (1..N) relative to the iterate, and the
    terminal row's ``C`` and ``ug`` (zero without one).  The measured state ``p[0:6]`` stands for
    ``x_0``.
    """
    import casadi as ca

    w, p, J = ocp.nlp["x"], ocp.nlp["p"], ocp.nlp["f"]
    N = len(ocp.F_idx)
    H, grad = ca.hessian(J, w)
    X = [p[0:6]] + [w[list(ocp.x_idx[k])] for k in range(1, N + 1)]
    F = [w[list(ocp.F_idx[k])] for k in range(N)]
    xi = [list(ocp.x_idx[k]) for k in range(N + 1)]
    fi = [list(ocp.F_idx[k]) for k in range(N)]
    s_all = set(int(i) for i in ocp.s_idx)
    not_s = [i for i in range(ocp.n_w) if i not in s_all]
    if H[list(s_all), not_s].nnz() or any(H[fi[k], xi[k]].nnz() for k in range(N)):
        raise ValueError("the cost couples slacks or thrusts with states: not HPIPM's stage form")
    out: dict[str, list[Any]] = {k: [] for k in ("B", "b", "A", "Q", "q", "R", "r", "lbu", "ubu", "lbx", "ubx")}
    lo, hi = ocp.box_bounds(p)
    bs = list(ocp.box_states)
    for k in range(N):
        xn = ocp.stage_step(X[k], F[k], p)
        out["B"].append(ca.vec(ca.jacobian(xn, F[k])))
        out["b"].append(xn - X[k + 1])
        if k > 0:
            out["A"].append(ca.vec(ca.jacobian(xn, X[k])))
        out["R"].append(ca.vec(ca.densify(H[fi[k], fi[k]])))
        out["r"].append(grad[fi[k]])
        out["lbu"].append(ca.DM(ocp.lbw[fi[k]]) - F[k])
        out["ubu"].append(ca.DM(ocp.ubw[fi[k]]) - F[k])
        out["Q"].append(ca.vec(ca.densify(H[xi[k + 1], xi[k + 1]])))
        out["q"].append(grad[xi[k + 1]])
        out["lbx"].append(lo - X[k + 1][bs])
        out["ubx"].append(hi - X[k + 1][bs])
    if not out["A"]:
        out["A"].append(ca.DM.zeros(36))
    if ocp.terminal_row is not None:
        h = ocp.terminal_row(X[N], p)
        C, ug = ca.vec(ca.jacobian(h, X[N])), -h
    else:
        C, ug = ca.DM.zeros(6), ca.DM.zeros(1)
    outs = [ca.densify(ca.vertcat(*v)) for v in out.values()] + [ca.densify(C), ca.densify(ug)]
    return ca.Function(name, [w, p], outs)


def _merit_function(ocp: NodeOCP, name: str) -> Any:
    """The CasADi function ``(w, p) -> (J, gaps, s)`` of the line search's exact L1 merit.

    ``J`` is the NLP cost with every slack at its smallest feasible value for the iterate's
    states (``max(0, lo - x, x - hi)`` for the state bounds of ``x_1 .. x_N``, ``max(0, h(x_N))``
    for the terminal row), ``gaps`` the sum of the dynamics' absolute gaps (m, rad, m/s, rad/s),
    and ``s`` those slacks in the order of ``box_slacks`` then the terminal slack.  The merit
    ``J + nu gaps`` is exact for ``nu`` above the dynamics multipliers.
    """
    import casadi as ca

    w, p, J = ocp.nlp["x"], ocp.nlp["p"], ocp.nlp["f"]
    N = len(ocp.F_idx)
    lo, hi = ocp.box_bounds(p)
    bs = list(ocp.box_states)
    slack_sym, slack_val = [], []
    for k in range(N):
        xk = w[list(ocp.x_idx[k + 1])][bs]
        slack_sym.append(w[list(ocp.box_slacks[k])])
        slack_val.append(ca.fmax(0, ca.fmax(lo - xk, xk - hi)))
    if ocp.terminal_row is not None:
        slack_sym.append(w[ocp.terminal_slack])
        slack_val.append(ca.fmax(0, ocp.terminal_row(w[list(ocp.x_idx[N])], p)))
    s_sym, s_val = ca.vertcat(*slack_sym), ca.vertcat(*slack_val)
    J_s = ca.substitute(J, s_sym, s_val)
    X = [p[0:6]] + [w[list(ocp.x_idx[k])] for k in range(1, N + 1)]
    gaps = sum(ca.sum1(ca.fabs(ocp.stage_step(X[k], w[list(ocp.F_idx[k])], p) - X[k + 1])) for k in range(N))
    return ca.Function(name, [w, p], [J_s, gaps, s_val])


def _c_ints(name: str, vals: Any) -> str:
    vals = [int(v) for v in np.ravel(vals)] or [0]
    return f"static const int {name}[{len(vals)}] = {{{','.join(map(str, vals))}}};\n"


def _source(ocp: NodeOCP, fun: Any, merit: Any) -> str:
    """The C source of the step: the generated QP and merit functions, the sizes and tables, ``hpipm_step.c``."""
    import casadi as ca

    cg = ca.CodeGenerator(fun.name(), {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
    cg.add(fun)
    cg.add(merit)
    N, nF = ocp.F_idx.shape
    sizes = {"NS": N, "NF": nF, "NB": len(ocp.box_states), "NT": int(ocp.terminal_row is not None)}
    sizes |= {"NWV": ocp.n_w, "QP_FUN": fun.name(), "SOFT_L1": repr(float(ocp.soft[0]))}
    sizes |= {"SOFT_L2": repr(float(ocp.soft[1])), "QP_SZ_ARG": fun.sz_arg(), "QP_SZ_RES": fun.sz_res()}
    sizes |= {"QP_SZ_IW": fun.sz_iw(), "QP_SZ_W": fun.sz_w(), "ST_W": max(ocp.terminal_slack, 0)}
    sizes |= {"MERIT_FUN": merit.name(), "MERIT_SZ_ARG": merit.sz_arg(), "MERIT_SZ_RES": merit.sz_res()}
    sizes |= {"MERIT_SZ_IW": merit.sz_iw(), "MERIT_SZ_W": merit.sz_w()}
    parts = [cg.dump(), "\n", *(f"#define {k} {v}\n" for k, v in sizes.items())]
    parts += [_c_ints("BOX_IDX", ocp.box_states), _c_ints("X_W", ocp.x_idx), _c_ints("F_W", ocp.F_idx)]
    parts.append(_c_ints("SB_W", ocp.box_slacks))
    parts.append(resources.files(__package__).joinpath("hpipm_step.c").read_text())
    return "".join(parts)


class HpipmStep:
    """The SQP iterations of one sample of a :class:`~mpcgraph_lib.ocp.NodeOCP`, in C with HPIPM.

    Parameters
    ----------
    ocp : NodeOCP
        The transcribed problem (its soft-bound description and index maps).
    name : str
        Name of the compiled library (a C identifier).
    settings : HpipmSettings, optional
        HPIPM's mode and tolerances.

    Raises
    ------
    ConfigError
        When the library is not cached and there is no C compiler (the message names ``solver``).
    ValueError
        When ``settings.cond_horizon`` exceeds the horizon ``N``.
    """

    def __init__(self, ocp: NodeOCP, name: str, settings: HpipmSettings | None = None) -> None:
        self.settings = settings or HpipmSettings()
        if self.settings.cond_horizon > len(ocp.F_idx):
            raise ValueError(f"cond_horizon {self.settings.cond_horizon} exceeds the horizon N = {len(ocp.F_idx)}")
        fun = _qp_function(ocp, f"{name}_qp")
        lib_dir = casadi_library_dir()
        libs = (f"-L{lib_dir}", f"-Wl,-rpath,{lib_dir}", "-lhpipm", "-lblasfeo")
        merit = _merit_function(ocp, f"{name}_merit")
        so = compile_source(name, _source(ocp, fun, merit), ("-O2",), libs)
        if so is None and c_compiler() is None:
            raise ConfigError(
                "solver 'sqp-hpipm' needs a C compiler and found none ($CC, gcc or cc); install one (gcc, clang) or set solver rti",
                arguments=("solver",),
            )
        if so is None:
            raise RuntimeError(f"compiling the sqp-hpipm step {name} with {c_compiler()} failed")
        self._lib = ctypes.CDLL(str(so))
        self._lib.mpc_create.restype = ctypes.c_void_p
        self._lib.mpc_create.argtypes = [ctypes.c_void_p]
        self._lib.mpc_step.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_int, ctypes.c_double] + [ctypes.c_void_p] * 2
        self._lib.mpc_state_size.argtypes = [ctypes.c_void_p]
        self._lib.mpc_state_size.restype = ctypes.c_int
        self._lib.mpc_step.restype = ctypes.c_int
        self._lib.mpc_free.argtypes = [ctypes.c_void_p]
        self._lib.mpc_last_stat.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
        self._lib.mpc_last_stat.restype = ctypes.c_int
        vec = self.settings.vector()
        self._ctx = self._lib.mpc_create(vec.ctypes.data)
        if not self._ctx:
            raise MemoryError("mpc_create failed")
        self._out = np.zeros(ocp.n_w)
        self.info = np.zeros(7)
        #: size of the QP state that carries the dual warm start from one sample to the next
        self.state_size = int(self._lib.mpc_state_size(self._ctx))

    def last_stat(self) -> np.ndarray:
        """HPIPM's convergence statistics of the last QP solved in the configured mode (a diagnostic).

        Returns
        -------
        (iterations + 1, stat_m) ndarray
            One row per interior-point iteration, HPIPM's columns (``alpha_aff, mu_aff, sigma,
            alpha_prim, alpha_dual, mu, res_stat, res_eq, res_ineq, res_comp``, ...).
        """
        buf = np.zeros(64 * 400)
        it = ctypes.c_int(0)
        m = int(self._lib.mpc_last_stat(self._ctx, buf.ctypes.data, buf.size, ctypes.byref(it)))
        return buf[: m * (it.value + 1)].reshape(it.value + 1, m) if m else np.zeros((0, 0))

    def __del__(self) -> None:
        if getattr(self, "_ctx", None):
            self._lib.mpc_free(self._ctx)
            self._ctx = None

    def __call__(
        self, w: np.ndarray, p: np.ndarray, max_iterations: int, tol: float | None, state: np.ndarray | None = None
    ) -> tuple[np.ndarray, int, np.ndarray]:
        """SQP iterations from the iterate ``w`` at the parameters ``p``.

        Parameters
        ----------
        w : (nw,) array
            Starting iterate of the decision vector (units of the NLP's variables); its ``x_0``
            is replaced by the measured state ``p[0:6]``.
        p : (np,) array
            Parameters of the NLP.
        max_iterations : int
            SQP iterations at most.
        tol : float or None
            Stop after a step whose largest entry is at most this (m, rad, m/s, rad/s, N);
            ``None``: always ``max_iterations``.
        state : (state_size,) array or None, optional
            The QP state returned by the previous sample of the same run (the dual warm start:
            multipliers and slacks of its last QP); ``None``: a cold start.  The result depends on
            the arguments alone, never on earlier calls.

        Returns
        -------
        w_new : (nw,) ndarray
            The last iterate.
        status : int
            0, or HPIPM's status of a QP neither mode solved (1 iteration limit, 2 minimum step,
            3 NaN in the solution, 4 inconsistent equalities); ``info`` then counts the
            iterations before it.  :attr:`info` holds ``[iterations, interior-point iterations,
            robust retries, last step, last status, largest interior-point count of one QP,
            line-search halvings]``.
        state : (state_size,) ndarray
            The QP state for the next sample's warm start.
        """
        w = np.ascontiguousarray(w, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        state_out = np.empty(self.state_size)
        state_in = None
        if state is not None and self.settings.warm_start:
            state_in = np.ascontiguousarray(state, dtype=float)
            if state_in.shape != (self.state_size,):
                raise ValueError(f"QP state of size {state_in.size}, expected {self.state_size}")
        status = self._lib.mpc_step(
            self._ctx,
            w.ctypes.data,
            p.ctypes.data,
            self._out.ctypes.data,
            self.info.ctypes.data,
            int(max_iterations),
            -1.0 if tol is None else float(tol),
            None if state_in is None else state_in.ctypes.data,
            state_out.ctypes.data,
        )
        return self._out.copy(), int(status), state_out
