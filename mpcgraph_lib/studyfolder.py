"""The folder of a Monte Carlo study: ``results.csv``, ``study.json``, ``summary.json``,
``trajectories/``, the recordings (``study.rrd``, ``runs/<seed>.rrd``) and the lock that keeps
a second study out.

``results.csv`` holds one complete line per finished run, appended in a single synced write
(:class:`ResultsAppender`); a reader keeps only complete, well-formed lines
(:func:`read_results`), so a study stopped at any moment can be resumed
(:meth:`StudyFolder.resume`).  ``study.json`` holds the settings a resume must match
(:meth:`StudyFolder.check_settings`).  Every rewrite is atomic (temporary file, then rename).
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .files import write_all, write_json_atomic, write_text_atomic

__all__ = [
    "COLUMNS",
    "RECORD_MODES",
    "TRAJECTORY_STRIDE",
    "path_times",
    "format_row",
    "read_results",
    "rewrite_results",
    "ResultsAppender",
    "StudyLock",
    "StudyFolder",
]

#: Columns of ``results.csv`` (the design's contract first, then extra diagnostics).
COLUMNS = (
    "seed",
    "success",
    "reason",
    "sim_time_s",
    "steps",
    "recoveries",
    "solve_ms_median",
    "outside_steps",
    "mpc_failures",
    "slack_steps",
    "max_abs_applied_N",
    "effort_N2s",
)


#: What a study records: ``"none"``; ``"failures"`` (the default: ``study.rrd`` and the full
#: recording of every run that missed the goal); ``"all"`` (every run's full recording);
#: ``"full"`` (as ``"all"``, and ``study.rrd`` with every sample instead of 2 Hz).
RECORD_MODES = ("none", "failures", "all", "full")

#: Keep every k-th position of a run's path in ``trajectories/`` (every one with ``record="full"``).
TRAJECTORY_STRIDE = 5


def format_row(row: dict[str, Any]) -> str:
    """One ``results.csv`` line (newline included) of a row with the :data:`COLUMNS` as keys.

    Parameters
    ----------
    row : dict
        A run's row.

    Returns
    -------
    str
    """
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in COLUMNS])
    return buf.getvalue()


#: Converters of the ``results.csv`` columns, in :data:`COLUMNS` order.
_TYPES: tuple[Callable[[str], Any], ...] = (int, int, str, float, int, int, float, int, int, int, float, float)


def _parse_line(line: str) -> dict[str, Any] | None:
    """The row of one ``results.csv`` line, or ``None`` when the line is not a complete row."""
    try:
        [rec] = list(csv.reader([line], strict=True))
    except (csv.Error, ValueError):
        return None
    if len(rec) != len(COLUMNS):
        return None
    try:
        row = {c: conv(v) for c, conv, v in zip(COLUMNS, _TYPES, rec, strict=True)}
    except ValueError:
        return None
    if row["seed"] < 0 or row["success"] not in (0, 1) or not row["reason"].isidentifier():
        return None
    return row


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Read the complete, well-formed rows of a ``results.csv``, line by line.

    Each line is parsed on its own, so a malformed line (a torn write, a stray quote) costs
    only itself; a line without its newline at the end of the file is a torn write and is
    dropped.  When a seed occurs more than once, its first complete row is kept (later ones
    cannot replace a genuine result).  Linear in the file's size.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    list of dict
        One dict per run with the :data:`COLUMNS` as keys (numbers converted), by seed.
    """
    path = Path(path)
    if not path.exists():
        return []
    rows: dict[int, dict[str, Any]] = {}
    with open(path, encoding="utf-8", errors="replace", newline="") as fh:
        for line in fh:
            if not line.endswith("\n"):
                break  # torn last line
            row = _parse_line(line[:-1].removesuffix("\r"))
            if row is not None and row["seed"] not in rows:
                rows[row["seed"]] = row
    return [rows[s] for s in sorted(rows)]


def rewrite_results(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """Write ``results.csv`` anew (atomically): the header, then the rows sorted by seed.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    rows : iterable of dict
        Rows with the :data:`COLUMNS` as keys.
    """
    write_text_atomic(
        path, ",".join(COLUMNS) + "\n" + "".join(format_row(r) for r in sorted(rows, key=lambda r: r["seed"]))
    )


class ResultsAppender:
    """Appends complete lines to ``results.csv``: every byte written (or an error), then synced.

    Parameters
    ----------
    path : pathlib.Path
        The file (created if missing).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)

    def add(self, row: dict[str, Any]) -> None:
        """Append one row's line in a single write, then sync the file.

        Parameters
        ----------
        row : dict
            A run's row with the :data:`COLUMNS` as keys.
        """
        write_all(self.fd, format_row(row).encode("utf-8"), self.path)
        os.fsync(self.fd)

    def close(self) -> None:
        """Close the file."""
        os.close(self.fd)


class StudyLock:
    """An exclusive ``flock`` on ``out/.study.lock``, naming the holder's pid, held for the study's life.

    The lock file is removed on release (while still locked); a process that opened it just
    before checks, once it holds the lock, that the file is still the one in the folder.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.

    Raises
    ------
    ConfigError
        Another study holds the lock (its pid is named).
    """

    NAME = ".study.lock"

    def __init__(self, out: Path) -> None:
        self.path = out / self.NAME
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise ConfigError(
                    f"out {str(out)!r} is in use by a running study (pid {holder}); wait for it to end "
                    "or choose another folder",
                    arguments=("out",),
                ) from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file after we opened it: take the new one
        self.fd = fd
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)

    def release(self) -> None:
        """Remove the lock file and release the lock."""
        self.path.unlink(missing_ok=True)
        os.close(self.fd)


@dataclass
class StudyFolder:
    """The study's files, and which of them this invocation created (removed if it fails early).

    Attributes
    ----------
    out : pathlib.Path
        The study folder.
    created_out : bool
        This invocation created the folder itself.
    created : list of pathlib.Path
        Files and folders this invocation created, in order.
    """

    out: Path
    created_out: bool
    created: list[Path] = field(default_factory=list)

    @property
    def study(self) -> Path:
        """``study.json``: the settings of the study."""
        return self.out / "study.json"

    @property
    def results(self) -> Path:
        """``results.csv``: one row per finished run."""
        return self.out / "results.csv"

    @property
    def summary(self) -> Path:
        """``summary.json``: the study's outcome."""
        return self.out / "summary.json"

    @property
    def trajectories(self) -> Path:
        """``trajectories/``: the decimated path of every run."""
        return self.out / "trajectories"

    def trajectory_file(self, seed: int) -> Path:
        """The path file of one run: ``trajectories/seed_NNNNNN.npy`` (positions in m).

        Parameters
        ----------
        seed : int
            The run's noise seed.

        Returns
        -------
        pathlib.Path
        """
        return self.trajectories / f"seed_{seed:06d}.npy"

    def recoveries_file(self, seed: int) -> Path:
        """Where a run continued from another node: ``trajectories/seed_NNNNNN_recoveries.npy``.

        Rows ``[t, x, y]`` in s and m; written only for a run with a recovery (or, for the
        trajectory baseline, a re-plan).

        Parameters
        ----------
        seed : int
            The run's noise seed.

        Returns
        -------
        pathlib.Path
        """
        return self.trajectories / f"seed_{seed:06d}_recoveries.npy"

    @property
    def runs(self) -> Path:
        """``runs/``: the full recording of each recorded run."""
        return self.out / "runs"

    def run_recording(self, seed: int) -> Path:
        """The full Rerun recording of one run: ``runs/<seed>.rrd``.

        Parameters
        ----------
        seed : int
            The run's noise seed.

        Returns
        -------
        pathlib.Path
        """
        return self.runs / f"{seed}.rrd"

    @property
    def recording(self) -> Path:
        """``study.rrd``: every run of the study in one Rerun recording."""
        return self.out / "study.rrd"

    def ensure_runs_folder(self) -> None:
        """Create ``runs/`` (remembered as created by this invocation) when missing."""
        if not self.runs.exists():
            self.runs.mkdir()
            self.created.append(self.runs)

    def has_results(self) -> bool:
        """Whether ``results.csv`` holds a row beyond its header."""
        return self.results.exists() and self.results.stat().st_size > len(",".join(COLUMNS)) + 1

    def remove_temporaries(self) -> None:
        """Remove the temporary files that an interrupted atomic write left in the study folder.

        Their names are :func:`~mpcgraph_lib.files.write_bytes_atomic`'s (``.<name>.<random>.tmp``):
        a signal can arrive inside :func:`tempfile.mkstemp`, after the file exists and before
        the write's own clean-up is armed.  The study's lock makes this process the folder's only
        writer, so every such file is its own.
        """
        for d in (self.out, self.trajectories, self.runs):
            _remove_temporaries(d)

    def remove_created(self) -> None:
        """Remove what this invocation created (nothing finished, so nothing of value is lost)."""
        for p in reversed(self.created):
            if p.is_dir():
                _remove_temporaries(p)
                try:
                    p.rmdir()
                except OSError:
                    pass  # not empty: it holds something we did not create
            else:
                p.unlink(missing_ok=True)
        if self.created_out:
            try:
                self.out.rmdir()
            except OSError:
                pass

    def check_settings(
        self, ident: dict[str, Any], force: bool, first_form: Callable[[Any], bool] | None = None
    ) -> None:
        """Refuse (or, with ``force``, discard) a study of other settings in the folder; write ``study.json``.

        Parameters
        ----------
        ident : dict
            The settings that must match for a resume (JSON-able).
        force : bool
            Discard a study of other settings (its results, summary, trajectories and recordings).
        first_form : callable, optional
            Given the parsed ``study.json`` of an earlier form of the identity, whether its
            settings match; such a study is resumed and ``study.json`` rewritten as ``ident``.

        Raises
        ------
        ConfigError
            The folder holds a study of other settings and ``force`` is false.
        """
        if self.study.exists():
            try:
                old = json.loads(self.study.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError):
                old = None
            if old != ident and not (first_form is not None and first_form(old)):
                if not force:
                    raise ConfigError(
                        f"out {str(self.out)!r} holds a study with other settings; set force to discard it",
                        arguments=("out", "force"),
                    )
                for p in (
                    self.results,
                    self.summary,
                    self.recording,
                    *self.trajectories.glob("seed_*.npy"),
                    *self.runs.glob("*.rrd"),
                ):
                    p.unlink(missing_ok=True)
        else:
            self.created.append(self.study)
        write_json_atomic(self.study, ident)
        if not self.trajectories.exists():
            self.trajectories.mkdir()
            self.created.append(self.trajectories)

    def resume(self, seeds: range, force: bool) -> dict[int, dict[str, Any]]:
        """The finished rows of the study's seeds; ``results.csv`` rewritten without torn or foreign lines.

        Parameters
        ----------
        seeds : range
            The study's noise seeds.
        force : bool
            Drop finished runs outside ``seeds``.

        Returns
        -------
        dict
            Row by seed.

        Raises
        ------
        ConfigError
            Finished runs outside ``seeds`` and ``force`` is false.
        """
        if not self.results.exists():
            self.created.append(self.results)
        previous = read_results(self.results)
        beyond = sum(1 for r in previous if r["seed"] not in seeds)
        if beyond and not force:
            raise ConfigError(
                f"out {str(self.out)!r} holds {beyond} finished runs outside seeds "
                f"{seeds[0]}..{seeds[-1]} (runs = {len(seeds)} is smaller than the study?); set force to drop them",
                arguments=("out", "force"),
            )
        done = {r["seed"]: r for r in previous if r["seed"] in seeds}
        for r in previous:
            if r["seed"] not in seeds:
                self.run_recording(r["seed"]).unlink(missing_ok=True)
        self.write_results(done.values())  # drop torn lines before appending
        return done

    def write_results(self, rows: Iterable[dict[str, Any]]) -> None:
        """Rewrite ``results.csv`` with these rows, sorted by seed (:func:`rewrite_results`).

        Parameters
        ----------
        rows : iterable of dict
            Rows with the :data:`COLUMNS` as keys.
        """
        rewrite_results(self.results, rows)


def _remove_temporaries(folder: Path) -> None:
    """Unlink the ``.*.tmp`` files of atomic writes in ``folder`` (nothing when it does not exist)."""
    if folder.is_dir():
        for q in folder.glob(".*.tmp"):
            q.unlink(missing_ok=True)


def path_times(n_points: int, steps: int, dt: float) -> np.ndarray:
    """The times of the points of a path of ``trajectories/`` (its last point is where the run ended).

    Parameters
    ----------
    n_points : int
        Points of the path.
    steps : int
        Control steps of the run.
    dt : float
        Sample time in s.

    Returns
    -------
    (n_points,) ndarray
        Times in s.
    """
    stride = 1 if n_points == steps + 2 else TRAJECTORY_STRIDE
    t = np.minimum(np.arange(n_points) * stride, steps) * dt
    t[-1] = steps * dt
    return t
