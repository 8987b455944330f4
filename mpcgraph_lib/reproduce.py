"""Rebuilding the paper: the numbered notebooks, their short mode, and where they write.

Every notebook starts with ``S = notebook_settings()``:

* ``S.fast`` is true when the environment variable ``MPCGRAPH_FAST=1`` is set (the test suite
  and ``mpcgraph reproduce --fast``): fewer seeds and runs, same code;
* ``S.figures`` is the folder for figures (``MPCGRAPH_FIGURES``, default ``figures/`` of the
  repository, ``figures/fast/`` in the short mode, so a test run never overwrites the figures);
* ``S.recordings`` is the folder for Rerun recordings (``MPCGRAPH_RECORDINGS``, default
  ``recordings/``, ignored by git).

:func:`run_notebooks` executes the notebooks in order (``mpcgraph reproduce``).
"""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import time
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .interrupts import STOP_SIGNALS, Interrupted, signals_interrupt

__all__ = [
    "NotebookSettings",
    "STUDY_NOTEBOOKS",
    "notebook_settings",
    "repository_root",
    "run_notebooks",
    "notebook_paths",
    "NotebooksInterrupted",
    "NotebookOutputsMissing",
    "OUTPUTS",
    "missing_outputs",
]

#: Seconds the kernel gets to end an interrupted cell before it is shut down.
INTERRUPT_GRACE_S = 10.0


class NotebooksInterrupted(Interrupted):
    """:func:`run_notebooks` stopped by a signal; the notebook that was running is left as it was.

    Parameters
    ----------
    signum : int
        The signal (``signal.SIGINT``, ``SIGTERM`` or ``SIGHUP``).
    """


class NotebookOutputsMissing(RuntimeError):
    """A notebook ran without an error but did not write every file of :data:`OUTPUTS`.

    Parameters
    ----------
    notebook : str
        The notebook's file name.
    missing : list of str
        One entry per file: its name and what is wrong with it (:func:`missing_outputs`).
    """

    def __init__(self, notebook: str, missing: list[str]) -> None:
        super().__init__(f"{notebook} did not write {len(missing)} of its files: {'; '.join(missing)}")
        self.notebook = notebook
        self.missing = list(missing)


#: Every file each notebook writes to ``S.figures``, by notebook (the file name's stem);
#: :func:`run_notebooks` and the notebook tests check them after the notebook's last cell.
OUTPUTS: dict[str, tuple[str, ...]] = {
    "01_vessel_models": ("fig01_frames.png",),
    "02_neighborhood_graph": (
        "fig02_node_generation.png",
        "fig03_edge_cost.png",
        "fig07a_graph.png",
        "fig07b_route.png",
        "fig09a_map.png",
        "fig09b_graph.png",
        "fig09c_route.png",
        "node_counts.png",
    ),
    "03_terminal_ingredients": ("terminal_region.png", "terminal_decay.png"),
    "04_fully_actuated_nominal": ("fig07c_trajectory.png", "fig07d_forces.png", "fig07e_speeds.png"),
    "05_fully_actuated_monte_carlo": ("fig08a_mc_trajectories.png", "fig08b_noisy_vs_nominal.png", "fig08c_forces.png"),
    "06_differential_pearl_harbor": ("fig09d_trajectory.png", "fig09e_forces.png", "fig09f_speeds.png"),
    "07_differential_monte_carlo": ("fig10a_mc_trajectories.png", "fig10b_noisy_vs_nominal.png", "fig10c_forces.png"),
    "08_robustness_curves": ("robustness_snr.png", "robustness_snr.md"),
    "09_your_own_harbour": (
        "harbour_components.png",
        "harbour_repaired.png",
        "harbour_route.png",
        "harbour_nominal.png",
        "harbour_study.png",
    ),
    "10_trajectory_baseline": ("baseline_success_vs_snr.png", "baseline_comparison.md"),
    "11_results": ("results.md",),
    "12_currents_and_wind": (
        "sea_observer.png",
        "sea_success_vs_current.png",
        "sea_comparison.md",
        "sea_drift_run.png",
    ),
}

#: A figure smaller than this (bytes) is taken for an empty plot.
MIN_PNG_BYTES = 10_000
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def missing_outputs(notebook: str, figures: Path, since: float) -> list[str]:
    """What is wrong with the files a notebook run had to write (empty: nothing).

    Parameters
    ----------
    notebook : str
        The notebook's stem (``"05_fully_actuated_monte_carlo"``); one not in :data:`OUTPUTS` writes none.
    figures : pathlib.Path
        The folder it wrote to (``S.figures``).
    since : float
        When the run started (``time.time()``, s since the epoch): an older file is left over
        from an earlier run.

    Returns
    -------
    list of str
        ``"name (not written)"``, ``"name (written before this run)"``, ``"name (not a PNG of
        at least 10 kB)"`` or ``"name (empty)"``, in the order of :data:`OUTPUTS`.
    """
    problems = []
    for name in OUTPUTS.get(notebook, ()):
        f = Path(figures) / name
        if not f.is_file():
            problems.append(f"{name} (not written)")
            continue
        st = f.stat()
        if st.st_mtime < since - 1.0:  # 1 s: the coarsest file-time resolution in use
            problems.append(f"{name} (written before this run)")
        elif f.suffix == ".png" and (st.st_size < MIN_PNG_BYTES or f.read_bytes()[:8] != _PNG_MAGIC):
            problems.append(f"{name} (not a PNG of at least {MIN_PNG_BYTES // 1000} kB)")
        elif st.st_size == 0:
            problems.append(f"{name} (empty)")
    return problems


#: Notebooks that go beyond the paper with thousands of extra missions in full mode (robustness
#: curves over the SNR, the trajectory baseline): ``mpcgraph reproduce`` runs them only with
#: ``--studies``; in the short mode (tests) every notebook runs.
STUDY_NOTEBOOKS = ("08_robustness_curves", "10_trajectory_baseline", "12_currents_and_wind")


@dataclass(frozen=True)
class NotebookSettings:
    """Settings every notebook reads.

    Attributes
    ----------
    fast : bool
        Short mode (tests, ``--fast``).
    figures : pathlib.Path
        Folder the figures are written to (created).
    recordings : pathlib.Path
        Folder the ``.rrd`` recordings are written to (created).
    progress : bool
        Studies draw their progress line (``MPCGRAPH_PROGRESS=1``, set by :func:`run_notebooks`,
        which shows it on the terminal and keeps it out of the executed notebook).
    """

    fast: bool
    figures: Path
    recordings: Path
    progress: bool = False


def repository_root() -> Path:
    """The repository folder (the parent of the package in an editable install), else the cwd."""
    here = Path(__file__).resolve().parent.parent
    return here if (here / "notebooks").is_dir() else Path.cwd()


def notebook_settings() -> NotebookSettings:
    """Read ``MPCGRAPH_FAST``, ``MPCGRAPH_FIGURES``, ``MPCGRAPH_RECORDINGS`` and ``MPCGRAPH_PROGRESS``; create the folders."""
    root = repository_root()
    fast = _flag("MPCGRAPH_FAST")
    # the short mode never overwrites the full-mode figures kept in the repository
    sub = ("fast",) if fast else ()
    figures = Path(os.environ.get("MPCGRAPH_FIGURES", root.joinpath("figures", *sub)))
    recordings = Path(os.environ.get("MPCGRAPH_RECORDINGS", root.joinpath("recordings", *sub)))
    figures.mkdir(parents=True, exist_ok=True)
    recordings.mkdir(parents=True, exist_ok=True)
    return NotebookSettings(fast=fast, figures=figures, recordings=recordings, progress=_flag("MPCGRAPH_PROGRESS"))


def _flag(name: str) -> bool:
    return os.environ.get(name, "0") not in ("", "0", "false", "False")


def notebook_paths(studies: bool = True) -> list[Path]:
    """The numbered notebooks ``notebooks/NN_*.ipynb`` in order.

    Parameters
    ----------
    studies : bool, optional
        Include the extended studies of :data:`STUDY_NOTEBOOKS` (default true).
    """
    paths = sorted((repository_root() / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    return [p for p in paths if studies or p.stem not in STUDY_NOTEBOOKS]


def _streaming_client(nb: Any, path: Path, timeout: int, stream: Any, watched: tuple[int, ...] = ()) -> Any:
    """An nbclient executor that also writes to ``stream``, as it happens, which code cell of
    which notebook runs and everything the kernel prints (a Monte Carlo study's progress line:
    runs done / total, rate, time left); the ``watched`` signals stop it (``stopped_by``)."""
    from nbclient import NotebookClient

    from .montecarlo import PROGRESS_LINE

    n_code = sum(c.cell_type == "code" for c in nb.cells)
    seen: dict[int, int] = {}

    class _Streaming(NotebookClient):
        def output(self, outs: Any, msg: dict, display_id: Any, cell_index: int) -> Any:
            if msg["msg_type"] == "stream":
                text = msg["content"]["text"]
                stream.write(text)
                stream.flush()
                kept = PROGRESS_LINE.sub("", text)  # progress lines: on the terminal only
                if not kept:
                    return None
                msg = {**msg, "content": {**msg["content"], "text": kept}}
            return super().output(outs, msg, display_id, cell_index)

    def note_cell(cell: Any, cell_index: int) -> None:
        if cell.cell_type == "code":
            seen[cell_index] = len(seen) + 1
            stream.write(f"\n{path.name}: cell {seen[cell_index]}/{n_code}\n")
            stream.flush()

    class _Stoppable(_Streaming):
        """A signal interrupts the running cell (the kernel's KeyboardInterrupt) and is remembered;
        nbclient's own handlers, which shut the kernel down under the running cell (three
        tracebacks), are replaced.  A kernel that does not end the cell within
        :data:`INTERRUPT_GRACE_S`, or a second signal, shuts the kernel down."""

        stopped_by: int | None = None

        def _stop(self, signum: int) -> None:
            loop = asyncio.get_event_loop()
            if self.stopped_by is None:
                self.stopped_by = signum
                asyncio.ensure_future(self.km.interrupt_kernel())
                loop.call_later(INTERRUPT_GRACE_S, self._kill)
            else:
                self._kill()

        def _kill(self) -> None:
            if self.km is not None and self.km.has_kernel:
                asyncio.ensure_future(self.km.shutdown_kernel(now=True))

        @asynccontextmanager
        async def async_setup_kernel(self, **kwargs: Any) -> Any:
            async with super().async_setup_kernel(**kwargs):
                loop = asyncio.get_event_loop()
                for s in STOP_SIGNALS:
                    if s in watched:
                        loop.add_signal_handler(s, self._stop, s)
                    elif loop.remove_signal_handler(s):  # nbclient's, on a signal that was ignored
                        signal.signal(s, signal.SIG_IGN)
                try:
                    yield
                finally:
                    for s in watched:
                        loop.remove_signal_handler(s)

    def on_cell_start(cell: Any, cell_index: int) -> None:
        if client.stopped_by is not None:  # a signal between two cells: run no other
            raise NotebooksInterrupted(client.stopped_by)
        note_cell(cell, cell_index)

    client = _Stoppable(
        nb,
        timeout=timeout,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
        on_cell_start=on_cell_start,
    )
    return client


def run_notebooks(
    fast: bool = False,
    timeout: int = 6 * 3600,
    stream: Any = None,
    studies: bool | None = None,
    only: list[str] | None = None,
) -> list[tuple[str, float]]:
    """Execute the numbered notebooks in order, in place (outputs kept), and return their wall times.

    While a notebook runs, the terminal shows which code cell runs and everything the kernel
    prints, as it prints it (so a Monte Carlo study's progress line appears live).

    Parameters
    ----------
    fast : bool, optional
        Run the short mode (``MPCGRAPH_FAST=1``).
    timeout : int, optional
        Per-cell timeout in s (a 1000-run study is one cell: on 2 cores the differential one takes about an hour).
    stream : file-like, optional
        Where the progress goes (default ``sys.stderr``).
    studies : bool, optional
        Also run the extended studies of :data:`STUDY_NOTEBOOKS` (default: only in the short
        mode, where they take seconds; in full mode they take hours on 2 cores).
    only : list of str, optional
        Run only the notebooks with these two-digit numbers (``["05", "11"]``), in order.

    Raises
    ------
    ConfigError
        A number in ``only`` that no notebook has.
    NotebookOutputsMissing
        A notebook ran but did not write every file :data:`OUTPUTS` names for it (in full
        mode the notebook is then not written either).
    NotebooksInterrupted
        SIGINT, SIGTERM or SIGHUP (each unless ignored when the run starts): the running cell
        is interrupted, the kernel shut down, and the notebook that was running is not
        written (it keeps what it held).

    Returns
    -------
    list of (str, float)
        Notebook name and wall time in s.
    """
    import nbformat

    from .files import write_text_atomic

    os.environ["MPCGRAPH_FAST"] = "1" if fast else "0"
    os.environ["MPCGRAPH_PROGRESS"] = "1"
    os.environ.setdefault("MPLBACKEND", "Agg")
    times = []
    paths = notebook_paths(studies=fast if studies is None else studies)
    if only is not None:
        known = sorted({p.name[:2] for p in notebook_paths()})
        bad = [n for n in only if n not in known]
        if bad:
            raise ConfigError(
                f"only: no notebook numbered {bad[0]!r} (choose from {', '.join(known)})", arguments=("only",)
            )
        paths = [p for p in paths if p.name[:2] in only]
    watched = tuple(s for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN)
    for path in paths:
        t0, started = time.perf_counter(), time.time()
        with signals_interrupt(NotebooksInterrupted, watched):
            nb = nbformat.read(path, as_version=4)
            client = _streaming_client(nb, path, timeout, stream or sys.stderr, watched)
            try:
                client.execute()
            except Exception:
                if client.stopped_by is not None:  # the interrupted cell's error, or the kernel shut down
                    raise NotebooksInterrupted(client.stopped_by) from None
                raise
            if client.stopped_by is not None:  # the signal came as the last cell ended
                raise NotebooksInterrupted(client.stopped_by)
            missing = missing_outputs(path.stem, notebook_settings().figures, started)
            if missing:
                raise NotebookOutputsMissing(path.name, missing)
            if not fast:
                write_text_atomic(path, nbformat.writes(nb))
        times.append((path.name, time.perf_counter() - t0))
        print(f"{path.name}: {times[-1][1]:.1f} s", flush=True)
    return times
