"""Result files written safely: complete, synced and renamed into place, or not at all.

Every file goes to a temporary name in its destination folder, is written in full (a short
write is an error, never a truncated file), synced to disk and renamed over the destination.
A crash, an interrupt, a full disk or a file-size limit therefore never leaves a half-written
file where a good one was, nor a temporary file behind.

The output-path checks live here too: a result may replace only a regular file (never a
device, a FIFO or a socket) or go into a folder; pseudo file systems (``/proc``, ``/sys``,
``/dev``) are refused.  Messages name the library's arguments (``out``, ``force``); the
command line words them as its flags (see :class:`mpcgraph_lib.errors.MpcGraphError`).
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

__all__ = [
    "to_jsonable",
    "read_at_most",
    "file_sha256",
    "write_all",
    "write_bytes_atomic",
    "write_text_atomic",
    "write_json_atomic",
    "write_npy_atomic",
    "check_out_file",
    "prepare_out_dir",
    "PSEUDO_FILE_SYSTEMS",
]

#: Folders of kernel pseudo files: results are never written below them.
PSEUDO_FILE_SYSTEMS = ("/proc", "/sys", "/dev")


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars and arrays (recursively) to plain JSON types; non-finite floats to None.

    Parameters
    ----------
    obj : object
        A value built of dicts, lists, tuples, numpy arrays and scalars, and JSON types.

    Returns
    -------
    object
        The same value made of ``dict``, ``list``, ``str``, ``int``, ``float``, ``bool`` and ``None``.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_all(fd: int, data: bytes, path: str | Path) -> None:
    """Write every byte of ``data`` to the open file ``fd`` (a short write is retried, never ignored).

    Parameters
    ----------
    fd : int
        An open file descriptor.
    data : bytes
        What to write.
    path : str or pathlib.Path
        The file's name, for the error message.

    Raises
    ------
    OSError
        The write failed (full disk, file-size limit): ``cannot write 'path': reason``.
    """
    view = memoryview(data)
    try:
        while view:
            n = os.write(fd, view)
            if n <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            view = view[n:]
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {str(path)!r}: {exc.strerror}") from exc


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` completely, fsync it, and rename it into place.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file (its folder must exist).
    data : bytes
        The whole content.

    Returns
    -------
    pathlib.Path
        The destination.

    Raises
    ------
    OSError
        The file could not be written in full (full disk, file-size limit, permissions); the
        destination is then untouched and no temporary file is left.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:100]}.", suffix=".tmp", dir=path.parent)
    try:
        try:
            os.chmod(tmp, 0o666 & ~_umask())
            write_all(fd, data, path)
            os.fsync(fd)
            if os.fstat(fd).st_size != len(data):
                raise OSError(errno.EIO, f"cannot write {str(path)!r}: {os.fstat(fd).st_size} of {len(data)} bytes")
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`write_bytes_atomic`).

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file.
    text : str
        Content (UTF-8).

    Returns
    -------
    pathlib.Path
        The destination.
    """
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | Path, doc: Any) -> Path:
    """Write a JSON document atomically (see :func:`write_bytes_atomic`), numpy types converted.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file.
    doc : object
        The document (see :func:`to_jsonable`); non-finite floats are written as ``null``.

    Returns
    -------
    pathlib.Path
        The destination.
    """
    return write_text_atomic(path, json.dumps(to_jsonable(doc), indent=1, allow_nan=False) + "\n")


def write_npy_atomic(path: str | Path, array: np.ndarray) -> Path:
    """Write a numpy array as a ``.npy`` file atomically (see :func:`write_bytes_atomic`).

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file.
    array : numpy.ndarray
        The array (no object dtype: the file is read without pickle).

    Returns
    -------
    pathlib.Path
        The destination.
    """
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    return write_bytes_atomic(path, buf.getvalue())


def file_sha256(path: str | Path, limit: int, error: type[Exception], kind: str) -> str:
    """SHA-256 of a file's bytes, read with :func:`read_at_most` (what a study was run on).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    limit : int
        Largest accepted size in bytes.
    error : type
        Exception raised, with one line naming the file, when it is larger.
    kind : str
        What the file is, for that line (``"map"``, ``"vessel"``).

    Returns
    -------
    str
        The hexadecimal digest.
    """
    data = read_at_most(path, limit)
    if data is None:
        raise error(f"{path}: {kind} file is larger than the limit of {limit} bytes")
    return hashlib.sha256(data).hexdigest()


def read_at_most(path: str | Path, limit: int) -> bytes | None:
    """The content of a file, or ``None`` when it holds more than ``limit`` bytes.

    Reads at most ``limit + 1`` bytes whatever the file's reported size (a file growing
    meanwhile, or one whose size the system reports as 0), so memory stays bounded.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    limit : int
        Largest accepted size in bytes.

    Returns
    -------
    bytes or None
    """
    with open(path, "rb") as fh:
        data = fh.read(limit + 1)
    return None if len(data) > limit else data


def _on_pseudo_fs(path: Path) -> bool:
    real = os.path.realpath(path)
    return any(real == root or real.startswith(root + os.sep) for root in PSEUDO_FILE_SYSTEMS)


def check_out_file(path: str | Path, force: bool = False) -> Path:
    """Check that a result file may be written at ``path`` (nothing is written).

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write.
    force : bool, optional
        Allow replacing an existing regular file.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigError
        ``path`` is a folder, a device, FIFO or socket (never replaced, even with ``force``),
        lies under ``/proc``, ``/sys`` or ``/dev``, exists without ``force``, or its folder is
        missing or not writable.
    """
    p = Path(path)
    if _on_pseudo_fs(p):
        raise ConfigError(
            f"out {str(path)!r} is under a kernel pseudo file system; choose a normal file", arguments=("out",)
        )
    if p.is_dir():
        raise ConfigError(f"out {str(path)!r} is a folder, expected a file name", arguments=("out",))
    if os.path.lexists(p):
        if not (p.exists() and stat.S_ISREG(p.stat().st_mode)):
            raise ConfigError(f"out {str(path)!r} is not a regular file; it is never replaced", arguments=("out",))
        if not force:
            raise ConfigError(f"out {str(path)!r} already exists; set force to overwrite", arguments=("out", "force"))
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"out {str(path)!r}: folder {str(parent)!r} does not exist", arguments=("out",))
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"out {str(path)!r}: folder is not writable", arguments=("out",))
    return p


def prepare_out_dir(
    out: str | Path, marker: str, force: bool = False, resume: bool = False, create: bool = True
) -> Path:
    """Check and create an output folder.

    Parameters
    ----------
    out : str or pathlib.Path
        The folder.
    marker : str
        A file whose presence means the folder already holds results (e.g. ``summary.json``).
    force : bool, optional
        Allow overwriting earlier results (a folder holding ``marker``; anything that is not a
        folder is never replaced).
    resume : bool, optional
        Earlier results are expected and kept (a resumed study).
    create : bool, optional
        Create the folder (default).  ``False`` only checks, writing nothing: a missing
        folder must then be creatable in its nearest existing parent.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigError
        ``out`` is an existing file, lies under ``/proc``, ``/sys`` or ``/dev``, cannot be
        created or written, or holds results and neither ``force`` nor ``resume`` is set.
    """
    out = Path(out)
    if _on_pseudo_fs(out):
        raise ConfigError(
            f"out {str(out)!r} is under a kernel pseudo file system; choose a normal folder", arguments=("out",)
        )
    if out.exists() and not out.is_dir():
        raise ConfigError(f"out {str(out)!r} is a file, not a folder", arguments=("out",))
    if (out / marker).exists() and not (force or resume):
        raise ConfigError(
            f"out {str(out)!r} already holds results ({marker}); set force to overwrite", arguments=("out", "force")
        )
    if not create:
        parent = out
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if not parent.is_dir():
            raise ConfigError(f"out {str(out)!r} cannot be created ({str(parent)!r} is a file)", arguments=("out",))
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ConfigError(f"out {str(out)!r} is not writable", arguments=("out",))
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"out {str(out)!r} cannot be created ({exc.strerror})", arguments=("out",)) from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(f"out {str(out)!r} is not writable", arguments=("out",))
    return out
