"""C code compiled once and cached: the NMPC's linearisation and the ``rti-riccati`` step.

Generated C (CasADi's code generator, or the source :mod:`~mpcgraph_lib.riccati` assembles) is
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

from .resources import cache_dir

__all__ = ["c_compiler", "compile_source", "compile_cached"]


def c_compiler() -> str | None:
    """The C compiler used: ``$CC``, else ``gcc``, else ``cc`` on the ``PATH``.

    Returns
    -------
    str or None
        Path of the compiler, ``None`` when there is none.
    """
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")


def compile_source(name: str, src: str, flags: tuple[str, ...] = ("-O1",)) -> Path | None:
    """Compile C source to a shared library in the cache once, keyed by its hash.

    Parameters
    ----------
    name : str
        Stem of the library file.
    src : str
        C source (CasADi's bundled headers are on the include path).
    flags : tuple of str, optional
        Compiler flags.

    Returns
    -------
    pathlib.Path or None
        The library, or ``None`` when it is not cached and there is no C compiler or compiling fails.
    """
    import casadi as ca

    key = hashlib.sha1((src + " ".join(flags) + ca.__version__).encode()).hexdigest()[:16]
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
    c_file.write_text(src)
    include = os.path.join(os.path.dirname(ca.__file__), "include")
    try:
        cmd = [cc, "-fPIC", "-shared", *flags, f"-I{include}", str(c_file), "-o", str(tmp_so), "-lm"]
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

    cg = ca.CodeGenerator(f.name(), {"with_header": False})
    cg.add(f)
    so = compile_source(f.name(), cg.dump(), flags)
    return f if so is None else ca.external(f.name(), str(so))
