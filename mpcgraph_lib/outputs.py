"""Writing result files safely: every file goes to a temporary name and is renamed into place.

A crash or an interrupt therefore never leaves a half-written file where a good one was.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

__all__ = ["write_text_atomic", "write_json_atomic", "prepare_out_dir", "to_jsonable", "trajectory_csv", "write_run"]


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


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file in the same folder and an atomic rename.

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
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_json_atomic(path: str | Path, doc: Any) -> Path:
    """Write a JSON document atomically (see :func:`write_text_atomic`), numpy types converted.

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
        Allow overwriting earlier results.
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
        ``out`` is an existing file, cannot be created or written, or holds results and
        neither ``force`` nor ``resume`` is set.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a file, not a folder")
    if (out / marker).exists() and not (force or resume):
        raise ConfigError(f"--out {str(out)!r} already holds results ({marker}); use --force to overwrite")
    if not create:
        parent = out
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if not parent.is_dir():
            raise ConfigError(f"--out {str(out)!r} cannot be created ({str(parent)!r} is a file)")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ConfigError(f"--out {str(out)!r} is not writable")
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {str(out)!r} cannot be created ({exc.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {str(out)!r} is not writable")
    return out


def trajectory_csv(run: Any, thruster_names: list[str] | tuple[str, ...]) -> str:
    """The ``trajectory.csv`` text of a run.

    Columns ``t,x,y,psi,u,v,r,node,F1_cmd..Fm_cmd,F1_applied..Fm_applied,solve_ms``: row k is
    the state at ``t_k`` (s, m, m, rad, m/s, m/s, rad/s), the node active then, and the inputs
    (N) and solve time (ms) held over ``[t_k, t_k + dt)``, empty on the last row.

    Parameters
    ----------
    run : simulate.Run
    thruster_names : sequence of str
        Names of the thrusters (``F1`` ...).

    Returns
    -------
    str
    """
    head = ["t", "x", "y", "psi", "u", "v", "r", "node"]
    head += [f"{n}_cmd" for n in thruster_names] + [f"{n}_applied" for n in thruster_names] + ["solve_ms"]
    lines = [",".join(head)]
    m = len(thruster_names)
    for k in range(len(run.X)):
        row = [f"{run.t[k]:.4f}"] + [f"{v:.9g}" for v in run.X[k]] + [str(int(run.node[k]))]
        if k < run.steps:
            row += [f"{v:.9g}" for v in run.F_cmd[k]] + [f"{v:.9g}" for v in run.F_applied[k]]
            row += [f"{run.solve_ms[k]:.4f}"]
        else:
            row += [""] * (2 * m + 1)
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def write_run(run: Any, mission: Any, out: str | Path, rrd: bool = True) -> dict[str, Any]:
    """Write ``summary.json``, ``trajectory.csv``, ``graph.json``, ``route.json`` and ``run.rrd``.

    Every file is written atomically; ``summary.json`` comes last, so its presence marks a
    complete result folder.

    Parameters
    ----------
    run : simulate.Run
    mission : simulate.Mission
    out : str or pathlib.Path
        Existing output folder (see :func:`prepare_out_dir`).
    rrd : bool, optional
        Also write the Rerun recording.

    Returns
    -------
    dict
        The summary.
    """
    from .simulate import run_summary

    out = Path(out)
    write_text_atomic(out / "trajectory.csv", trajectory_csv(run, mission.vessel.thruster_names))
    write_json_atomic(out / "graph.json", mission.graph.to_dict())
    write_json_atomic(out / "route.json", mission.policy.to_dict())
    if rrd:
        from .recording import to_rrd

        to_rrd(run, mission, out / "run.rrd")
    summary = run_summary(run, mission)
    write_json_atomic(out / "summary.json", summary)
    return summary
