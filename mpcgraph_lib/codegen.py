"""C code compiled once and cached: the NMPC's linearisation and the ``sqp-hpipm`` step.

Generated C (CasADi's code generator, or the source :mod:`~mpcgraph_lib.hpipm` assembles) is
hashed together with the compiler flags and the CasADi version and compiled into
``<cache>/<name>_<hash>.so`` (:func:`~mpcgraph_lib.resources.cache_dir`).  The library is written
to a temporary name and renamed, so concurrent Monte Carlo workers can race safely, and later
processes load it without compiling.  The compiler is ``$CC``, else ``gcc``, else ``cc``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from .resources import cache_dir

__all__ = ["c_compiler", "compile_source", "compile_cached", "NumpyFunction"]


def c_compiler() -> str | None:
    """The C compiler used: ``$CC``, else ``gcc``, else ``cc`` on the ``PATH``.

    Returns
    -------
    str or None
        Path of the compiler, ``None`` when there is none.
    """
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compile_source(name: str, src: str, flags: tuple[str, ...] = ("-O1",), libs: tuple[str, ...] = ()) -> Path | None:
    """Compile C source to a shared library in the cache once, keyed by its hash.

    Parameters
    ----------
    name : str
        Stem of the library file.
    src : str
        C source (CasADi's bundled headers are on the include path).
    flags : tuple of str, optional
        Compiler flags.
    libs : tuple of str, optional
        Linker arguments after the source (``-L``, ``-l``, ``-Wl,...``).

    Returns
    -------
    pathlib.Path or None
        The library, or ``None`` when it is not cached and there is no C compiler or compiling fails.
    """
    import casadi as ca

    key = hashlib.sha1((src + " ".join(flags + libs) + ca.__version__).encode()).hexdigest()[:16]
    cache = cache_dir()
    so = cache / f"{name}_{key}.so"
    if so.exists():
        return so
    cc = c_compiler()
    if cc is None:
        return None
    cache.mkdir(parents=True, exist_ok=True)
    tag = f"{os.getpid()}_{time.monotonic_ns()}"
    c_file = cache / f".{name}_{key}_{tag}.c"
    tmp_so = cache / f".{name}_{key}_{tag}.so"
    include = os.path.join(os.path.dirname(ca.__file__), "include")
    try:  # the source is written inside: a signal during the write still removes it
        c_file.write_text(src)
        cmd = [cc, "-fPIC", "-shared", *flags, f"-I{include}", str(c_file), "-o", str(tmp_so), *libs, "-lm"]
        subprocess.run(cmd, check=True, capture_output=True)
        os.replace(tmp_so, so)
    except (OSError, subprocess.CalledProcessError):
        return None
    finally:
        c_file.unlink(missing_ok=True)
        tmp_so.unlink(missing_ok=True)
    return so


def compile_cached(f: Any, flags: tuple[str, ...] = ("-O1",)) -> Any:
    """Compile a CasADi function to a shared library once, keyed by its code, and load it.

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

    so = _library(f, flags)
    return f if so is None else ca.external(f.name(), str(so))


def _library(f: Any, flags: tuple[str, ...] = ("-O1",)) -> Path | None:
    """CasADi's C code of ``f`` compiled by :func:`compile_source` (``None`` without a compiler)."""
    import casadi as ca

    cg = ca.CodeGenerator(f.name(), {"with_header": False})
    cg.add(f)
    return compile_source(f.name(), cg.dump(), flags)


class NumpyFunction:
    """A CasADi SX function on numpy arrays, compiled to C and called through ``ctypes``.

    CasADi's Python call converts every numpy argument to a ``DM`` and back, about 60 µs a call
    whatever the function; the closed loop calls the plant and the warm start's roll-out at
    every step.  The generated C function is called here directly on preallocated buffers (a
    few µs).  It computes the same operations in the same order as CasADi's virtual machine
    (``-O1``, no fast-math: bit-identical results, tested).  Without a C compiler (and no cached
    library) it calls the CasADi function itself, with the same results.

    Parameters
    ----------
    f : casadi.Function
        An SX function with dense inputs and outputs.

    Attributes
    ----------
    compiled : bool
        Whether the C library is used.
    """

    def __init__(self, f: Any) -> None:
        import ctypes

        self.f = f
        self._shape_out = [f.size_out(i) for i in range(f.n_out())]
        dense = all(f.sparsity_in(i).is_dense() for i in range(f.n_in())) and all(
            f.sparsity_out(i).is_dense() for i in range(f.n_out())
        )
        self._c = None
        if dense:
            so = _library(f)
            if so is not None:
                self._lib = ctypes.CDLL(str(so))
                self._c = getattr(self._lib, f.name())
                self._c.restype = ctypes.c_int
                self._c.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self.compiled = self._c is not None
        if self.compiled:
            self._in = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
            self._out = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
            ptr = ctypes.c_void_p
            arg = [b.ctypes.data for b in self._in] + [None] * (f.sz_arg() - f.n_in())
            res = [b.ctypes.data for b in self._out] + [None] * (f.sz_res() - f.n_out())
            self._arg, self._res = (ptr * len(arg))(*arg), (ptr * len(res))(*res)
            self._iw = np.zeros(max(1, f.sz_iw()), dtype=np.int64)
            self._w = np.zeros(max(1, f.sz_w()))
            self._call_args = (self._arg, self._res, self._iw.ctypes.data, self._w.ctypes.data, 0)

    def __call__(self, *args: Any) -> Any:
        """Evaluate on numpy arrays (column-major like CasADi: a (6, N) input as a 6 x N matrix).

        Returns
        -------
        ndarray or tuple of ndarray
            Each output as a 2-D array of its CasADi shape (one output: the array itself).
        """
        if not self.compiled:
            outs = [o.full() for o in self.f.call(list(args))]
        else:
            for buf, a in zip(self._in, args):
                buf[:] = a if getattr(a, "ndim", 2) == 1 else np.ravel(a, order="F")
            if self._c(*self._call_args) != 0:
                raise RuntimeError(f"compiled function {self.f.name()} failed")
            if len(self._out) == 1:
                return self._out[0].reshape(self._shape_out[0], order="F").copy()
            outs = [b.reshape(s, order="F").copy() for b, s in zip(self._out, self._shape_out)]
        return outs[0] if len(outs) == 1 else tuple(outs)

    def __reduce__(self) -> tuple:
        return (NumpyFunction, (self.f,))
