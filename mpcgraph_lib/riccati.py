"""The whole real-time-iteration step in C: linearisation and a Riccati-based QP solver.

The RTI path through CasADi's HPIPM plugin spends most of its time outside the arithmetic: the
plugin rebuilds HPIPM's structures and workspace on every call and turns every slack into an
extra input.  Here one compiled function does the whole SQP step: the CasADi-generated
linearisation of the NMPC (:class:`~mpcgraph_lib.mpc.NodeMPC`), a scatter of its sparse output into
the stage blocks of the optimal-control QP (dynamics ``A_k, B_k``, cost ``Q_k, S_k, R_k``,
constraint rows ``C_k, D_k``), and a primal-dual interior-point method (Mehrotra
predictor-corrector, infeasible start) whose Newton systems are solved by a Riccati recursion in
O(N) with a workspace kept between calls.  The QP is the same as the HPIPM path's (same variables,
slacks and bounds), so both paths converge to the same plan.

The C source (``riccati.c``) is compiled once with ``-O3 -march=native`` into the cache, keyed by a
hash of the generated code (:func:`~mpcgraph_lib.codegen.compile_source`).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from .codegen import c_compiler, compile_source
from .errors import ConfigError

__all__ = ["RiccatiStep"]

#: interior-point iteration limit and tolerances: complementarity and primal residual (units
#: of the constrained quantities) below ``IPM_TOL``, the stationarity residual below
#: ``IPM_DUAL_TOL`` (units of the cost gradient; the tolerance the ``rti`` path accepts HPIPM's
#: solution with)
IPM_ITER_MAX = 60
IPM_TOL = 1e-8
IPM_DUAL_TOL = 1e-4

#: states per stage (the vessel's [x, y, psi, u, v, r])
NX = 6


def _c_ints(name: str, vals: list[int]) -> str:
    vals = list(vals) or [0]
    return f"static const int {name}[{len(vals)}] = {{{','.join(str(int(v)) for v in vals)}}};\n"


def _c_doubles(name: str, vals: np.ndarray) -> str:
    vals = [float(v) if np.isfinite(v) else 0.0 for v in vals] or [0.0]
    return f"static const double {name}[{len(vals)}] = {{{','.join(repr(v) for v in vals)}}};\n"


#: the per-stage blocks of the QP in the C buffer (column-major): dynamics ``A, B, b``, cost
#: ``Q, S, R, q, r``, general rows ``C, D`` with bounds ``lg, ug`` and their masks ``lgm, ugm``
#: (1 where the bound exists), input bounds ``lbu, ubu`` with masks ``lbum, ubum``
_BLOCKS = ("A", "B", "b", "Q", "S", "R", "q", "r", "C", "D", "lg", "ug", "lgm", "ugm", "lbu", "ubu", "lbum", "ubum")


@dataclass
class _Layout:
    """Where every entry of ``w`` and ``g`` goes in the stage blocks of the QP.

    ``wpos[i]`` is ``("x" | "u", stage, index)`` of ``w[i]``; ``rows[i]`` is ``("gap" | "x0" |
    "con", stage, index)`` of ``g[i]``; ``nu[k]`` and ``ngs[k]`` are the inputs and general rows of
    stage ``k``; ``off[(block, k)]`` is the offset of a block in a buffer of ``size`` doubles.
    """

    N: int
    wpos: list[tuple[str, int, int]]
    rows: list[tuple[str, int, int]]
    nu: list[int]
    ngs: list[int]
    off: dict[tuple[str, int], int]
    size: int

    @classmethod
    def of(cls, w_lab: list, g_lab: list) -> _Layout:
        N = max(k for k, _ in w_lab)
        wpos = [("x", k, j) if j < NX else ("u", k, j - NX) for (k, j) in w_lab]
        nu = [sum(1 for t, k, _ in wpos if t == "u" and k == kk) for kk in range(N)] + [0]
        con: dict[int, list[int]] = {}
        rows: list[tuple[str, int, int]] = []
        for i, (k, j) in enumerate(g_lab):
            if j < NX:
                rows.append(("gap", k, j))
            elif k == 0 and j < 2 * NX:
                rows.append(("x0", 0, j - NX))
            else:
                con.setdefault(k, []).append(i)
                rows.append(("con", k, len(con[k]) - 1))
        ngs = [len(con.get(k, [])) for k in range(N)] + [0]
        off: dict[tuple[str, int], int] = {}
        pos = 0
        for k in range(N + 1):
            m, c = nu[k], ngs[k]
            sizes = (NX * NX, NX * m, NX, NX * NX, m * NX, m * m, NX, m, c * NX, c * m) + (c,) * 4 + (m,) * 4
            for key, n in zip(_BLOCKS, sizes):
                off[(key, k)] = pos
                pos += n
        off[("lbx", 0)] = pos
        return cls(N, wpos, rows, nu, ngs, off, pos + NX)

    def hessian_targets(self, sp: Any) -> list[int]:
        """Buffer position of every non-zero of the cost Hessian (``-1``: the upper triangle of ``S``)."""
        out = []
        for r, c in zip(sp.row(), sp.get_col()):
            (tr, kr, ir), (tc, kc, ic) = self.wpos[r], self.wpos[c]
            if kr != kc:
                raise ValueError("the cost is not separable by stage")
            if tr == tc == "x":
                out.append(self.off[("Q", kr)] + ir + NX * ic)
            elif tr == tc == "u":
                out.append(self.off[("R", kr)] + ir + self.nu[kr] * ic)
            else:
                out.append(self.off[("S", kr)] + ir + self.nu[kr] * ic if tr == "u" else -1)
        return out

    def jacobian_targets(self, sp: Any) -> tuple[list[int], list[int]]:
        """Buffer position and sign of every non-zero of the constraint Jacobian (``-1``: not stored)."""
        dst, sign = [], []
        for r, c in zip(sp.row(), sp.get_col()):
            kind, k, i = self.rows[r]
            t, kc, ic = self.wpos[c]
            if kind == "x0" or (kind == "gap" and kc == k + 1):  # x_0 pinned by a bound; the identity of x_{k+1}
                dst.append(-1)
                sign.append(0)
            elif kc != k:
                raise ValueError(f"constraint row {r} couples stages {k} and {kc}")
            elif kind == "gap":
                dst.append(self.off[("A" if t == "x" else "B", k)] + i + NX * ic)
                sign.append(-1)
            else:
                dst.append(self.off[("C" if t == "x" else "D", k)] + i + self.ngs[k] * ic)
                sign.append(1)
        return dst, sign

    def initial_buffer(self, bounds: tuple[np.ndarray, ...]) -> np.ndarray:
        """The buffer before the first step: the masks of the bounds that exist."""
        lbw, ubw, lbg, ubg = bounds
        buf = np.zeros(self.size)
        for i, (kind, k, j) in enumerate(self.rows):
            if kind == "con":
                buf[self.off[("lgm", k)] + j] = float(np.isfinite(lbg[i]))
                buf[self.off[("ugm", k)] + j] = float(np.isfinite(ubg[i]))
        for i, (t, k, j) in enumerate(self.wpos):
            if t == "u":
                buf[self.off[("lbum", k)] + j] = float(np.isfinite(lbw[i]))
                buf[self.off[("ubum", k)] + j] = float(np.isfinite(ubw[i]))
        return buf

    def tables(self, lin: Any) -> dict[str, list[int]]:
        """The scatter tables of the C step (see ``riccati.c``) for the linearisation ``lin``."""
        # a row's value goes to b (gap), to the pinned x_0 (x0), or to both bounds of a general row (con)
        kinds = {"gap": (0, "b", None), "x0": (1, "lbx", None), "con": (2, "lg", "ug")}
        g_kind, g_dst, g_dst2 = [], [], []
        for kind, k, j in self.rows:
            code, first, second = kinds[kind]
            k = 0 if kind == "x0" else k
            g_kind.append(code)
            g_dst.append(self.off[(first, k)] + j)
            g_dst2.append(self.off[(second, k)] + j if second else 0)
        u_w = [i for i, t in enumerate(self.wpos) if t[0] == "u"]
        a_dst, a_sgn = self.jacobian_targets(lin.sparsity_out(3))
        tables = {"NU": self.nu, "NGS": self.ngs, "H_DST": self.hessian_targets(lin.sparsity_out(0))}
        tables |= {"GR_DST": [self.off[("q" if t == "x" else "r", k)] + i for (t, k, i) in self.wpos]}
        tables |= {"A_DST": a_dst, "A_SGN": a_sgn, "G_KIND": g_kind, "G_DST": g_dst, "G_DST2": g_dst2, "U_W": u_w}
        tables |= {"X_W": [i for k in range(self.N + 1) for i, t in enumerate(self.wpos) if t[:2] == ("x", k)]}
        tables |= {"U_LB": [self.off[("lbu", self.wpos[i][1])] + self.wpos[i][2] for i in u_w]}
        tables |= {"U_UB": [self.off[("ubu", self.wpos[i][1])] + self.wpos[i][2] for i in u_w]}
        return tables | {f"OFF_{key}": [self.off[(key, k)] for k in range(self.N + 1)] for key in _BLOCKS}


def _source(lin: Any, layout: _Layout, bounds: tuple[np.ndarray, ...]) -> str:
    """The C source of the step: the generated linearisation, the sizes, the tables, ``riccati.c``."""
    import casadi as ca

    name = lin.name()
    cg = ca.CodeGenerator(name, {"with_header": False, "casadi_real": "double", "casadi_int": "long long int"})
    cg.add(lin)
    tables = layout.tables(lin)
    sizes = {"NS": layout.N, "NW": len(layout.wpos), "NG": len(layout.rows), "NBUF": layout.size}
    sizes |= {"NNZH": len(tables["H_DST"]), "NNZA": len(tables["A_DST"]), "NUW": len(tables["U_W"])}
    sizes |= {"NUMAX": max(layout.nu), "NGMAX": max(max(layout.ngs), 1), "OFF_LBX": layout.off[("lbx", 0)]}
    sizes |= {"LIN": name, "LIN_WORK": f"{name}_work", "IPM_ITER_MAX": IPM_ITER_MAX, "IPM_TOL": repr(IPM_TOL)}
    sizes |= {"IPM_DUAL_TOL": repr(IPM_DUAL_TOL)}
    parts = [cg.dump(), "\n", *(f"#define {k} {v}\n" for k, v in sizes.items())]
    parts += [_c_ints(k, v) for k, v in tables.items()]
    lbw, ubw, lbg, ubg = bounds
    arrays = {"LBG": lbg, "UBG": ubg, "LBW": lbw, "UBW": ubw, "BUF0": layout.initial_buffer(bounds)}
    parts += [_c_doubles(k, v) for k, v in arrays.items()]
    parts.append(resources.files(__package__).joinpath("riccati.c").read_text())
    return "".join(parts)


class RiccatiStep:
    """One SQP step of a stage-ordered NLP with a Gauss-Newton (exact quadratic) cost, in C.

    Parameters
    ----------
    nlp : dict
        CasADi SX problem ``{"x": w, "p": p, "f": J, "g": g}``, ``w`` ordered by stage
        (``x_0, u_0, x_1, ..., x_N``) and ``g`` by stage (dynamics gap ``x_{k+1} - F(x_k, u_k)``
        first, then the stage's constraints in ``(x_k, u_k)``; the rows ``x_0 - x0`` at stage 0).
    w_lab, g_lab : list of (int, int)
        ``(stage, slot)`` of every entry of ``w`` and ``g``; slots below 6 are states (in ``w``) or
        dynamics gaps (in ``g``), and slots 6..11 of stage 0 of ``g`` pin the initial state.
    bounds : tuple of 4 arrays
        ``lbw, ubw, lbg, ubg`` (infinite entries are absent constraints); only inputs may be bounded.
    name : str
        Name of the compiled library (a C identifier).

    Raises
    ------
    ConfigError
        When the library is not cached and there is no C compiler (the message names ``solver``).
    """

    def __init__(self, nlp: dict[str, Any], w_lab: list, g_lab: list, bounds: tuple, name: str) -> None:
        import casadi as ca

        bounds = tuple(np.asarray(b, dtype=float) for b in bounds)
        lbw, ubw = bounds[:2]
        layout = _Layout.of(w_lab, g_lab)
        if any(np.isfinite(lbw[i]) or np.isfinite(ubw[i]) for i, t in enumerate(layout.wpos) if t[0] == "x"):
            raise ValueError("only inputs may have bounds in w")
        w, p, J, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
        lin = ca.Function(name, [w, p], [ca.hessian(J, w)[0], ca.gradient(J, w), g, ca.jacobian(g, w)])
        so = compile_source(name, _source(lin, layout, bounds), ("-O3", "-march=native"))
        if so is None and c_compiler() is None:
            raise ConfigError(
                "solver 'rti-riccati' needs a C compiler and found none ($CC, gcc or cc); install one (gcc, clang) or set solver rti",
                arguments=("solver",),
            )
        if so is None:
            raise RuntimeError(f"compiling the rti-riccati step {name} with {c_compiler()} failed")
        self._lib = ctypes.CDLL(str(so))
        self._lib.rti_create.restype = ctypes.c_void_p
        self._lib.rti_step.argtypes = [ctypes.c_void_p] * 5
        self._lib.rti_step.restype = ctypes.c_int
        self._lib.rti_free.argtypes = [ctypes.c_void_p]
        self._ctx = self._lib.rti_create()
        if not self._ctx:
            raise MemoryError("rti_create failed")
        self._out = np.zeros(len(layout.wpos))
        self._info = np.zeros(8)

    def __del__(self) -> None:
        if getattr(self, "_ctx", None):
            self._lib.rti_free(self._ctx)
            self._ctx = None

    def __call__(self, w: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, int, int]:
        """One SQP step from the iterate ``w`` at the parameters ``p``.

        Parameters
        ----------
        w : (nw,) array
            Current iterate of the decision vector (units of the NLP's variables).
        p : (np,) array
            Parameters of the NLP.

        Returns
        -------
        w_new : (nw,) ndarray
            ``w`` plus the QP step.
        status : int
            0 when the interior-point method converged, 1 at its iteration limit.
        iterations : int
            Interior-point iterations.
        """
        w = np.ascontiguousarray(w, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        status = self._lib.rti_step(
            self._ctx, w.ctypes.data, p.ctypes.data, self._out.ctypes.data, self._info.ctypes.data
        )
        return self._out.copy(), int(status), int(self._info[1])
