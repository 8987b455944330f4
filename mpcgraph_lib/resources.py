"""Where the bundled data files (maps, vessels) and the computed caches live.

In a wheel the repository's ``data/`` folder is shipped as ``mpcgraph_lib/data``;
in an editable install (the development set-up) it is the ``data/`` folder next to
the package.  :func:`data_dir` finds either.  :func:`cache_dir` is the folder of results that
are expensive to compute and depend only on their inputs (compiled NMPC code, terminal
ingredients), shared by every process of a Monte Carlo study.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

__all__ = ["data_dir", "cache_dir", "sweep_stale_temporaries", "TEMPORARY_NAME", "memory_available"]

#: Name of a temporary file of :func:`mpcgraph_lib.codegen.compile_source` in the cache:
#: ``.<name>_<key>_<pid>_<ns>.c`` or ``.so`` (pid of the process that writes it).
TEMPORARY_NAME = re.compile(r"\.(?P<name>.+)_(?P<key>[0-9a-f]{16})_(?P<pid>\d+)_(?P<ns>\d+)\.(?:c|so)")
#: Cache folders already swept by this process.
_SWEPT: set[Path] = set()


def cache_dir() -> Path:
    """Folder of cached computed results (``MPCGRAPH_CACHE``, default ``~/.cache/mpcgraph``).

    Returns
    -------
    pathlib.Path
        The folder (it may not exist yet).
    """
    path = Path(os.environ.get("MPCGRAPH_CACHE", Path.home() / ".cache" / "mpcgraph"))
    if path not in _SWEPT:  # the first time this process opens the cache
        _SWEPT.add(path)
        sweep_stale_temporaries(path)
    return path


def _proc_kb(path: str, key: str) -> int | None:
    """A ``key: N kB`` line of a /proc file, in kB (``None`` when absent)."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_room() -> int | None:
    """Bytes left under the cgroup (v2) memory limit, ``None`` without one."""
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit == "max":
            return None
        return int(limit) - int(Path("/sys/fs/cgroup/memory.current").read_text())
    except (OSError, ValueError):
        return None


def memory_available() -> int | None:
    """Bytes this process can still allocate, as far as the system tells.

    The least of: the address-space limit (``RLIMIT_AS``, ``ulimit -v``) less the address
    space the process already maps (``VmSize``), the system's available memory
    (``MemAvailable``) and the room left under a cgroup memory limit.

    Returns
    -------
    int or None
        Bytes, or ``None`` when none of them is known (not Linux).
    """
    import resource

    room = []
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    vm = _proc_kb("/proc/self/status", "VmSize")
    if soft != resource.RLIM_INFINITY and vm is not None:
        room.append(soft - 1024 * vm)
    avail = _proc_kb("/proc/meminfo", "MemAvailable")
    if avail is not None:
        room.append(1024 * avail)
    cg = _cgroup_room()
    if cg is not None:
        room.append(cg)
    return max(0, min(room)) if room else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OverflowError:  # a pid beyond the range: no such process
        return False
    return True


def sweep_stale_temporaries(cache: Path) -> list[Path]:
    """Remove the temporary files of compilations whose process is gone.

    A ``run`` killed while it compiles (SIGKILL, or a Monte Carlo worker ended by its pool)
    leaves its ``.<name>_<key>_<pid>_<ns>.c`` / ``.so`` (:data:`TEMPORARY_NAME`) in the cache;
    they are removed when no process of that pid is alive on this machine.  The compiled
    libraries, other files and the temporaries of live processes are never touched.  The cache
    is taken to be local to this machine (a pid is looked up here).

    Parameters
    ----------
    cache : pathlib.Path
        The cache folder (:func:`cache_dir`); a missing folder is nothing to sweep.

    Returns
    -------
    list of pathlib.Path
        The files removed.
    """
    removed = []
    try:
        entries = list(os.scandir(cache))
    except OSError:  # no cache yet, or not a folder
        return removed
    for entry in entries:
        m = TEMPORARY_NAME.fullmatch(entry.name)
        if m is None or not entry.is_file(follow_symlinks=False) or _alive(int(m["pid"])):
            continue
        try:
            os.unlink(entry.path)
        except OSError:  # removed meanwhile by another sweeping process
            continue
        removed.append(Path(entry.path))
    return removed


def data_dir(kind: str) -> Path:
    """Return the folder of bundled data of one kind.

    Parameters
    ----------
    kind : str
        Sub-folder name, ``"maps"`` or ``"vessels"``.

    Returns
    -------
    pathlib.Path
        The existing folder.
    """
    here = Path(__file__).resolve().parent
    for base in (here / "data", here.parent / "data"):
        if (base / kind).is_dir():
            return base / kind
    raise FileNotFoundError(f"bundled data folder {kind!r} not found next to {here}")
