"""``mpcgraph reproduce``: the notebooks run in order, stream their progress, and write every figure.

The real notebooks run once in the test suite, under nbval (``make test`` collects
``notebooks/``), and ``notebooks/conftest.py`` checks there, after each notebook, the files
:data:`mpcgraph_lib.reproduce.OUTPUTS` names for it, as :func:`~mpcgraph_lib.reproduce.run_notebooks`
does; the tests here run :func:`~mpcgraph_lib.reproduce.run_notebooks` on tiny notebooks with
the figures and recordings redirected to temporary folders, so the repository's ``figures/``
and ``recordings/`` are never touched.
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys

import pytest

from mpcgraph_lib import reproduce


@pytest.fixture(autouse=True)
def _environment_restored():
    """`run_notebooks` sets ``MPCGRAPH_FAST`` and ``MPCGRAPH_PROGRESS`` in this process, for its
    kernels; each test here gets the environment back as it was, so that a notebook that nbval
    runs next in the same worker starts its kernel in the short mode, not in full mode."""
    saved = dict(os.environ)
    yield
    os.environ.clear()
    os.environ.update(saved)


def test_expected_names_match_the_notebooks():
    """The list above is the set of file names the notebooks' sources write (no more, no less)."""
    import nbformat

    written = set()
    for path in reproduce.notebook_paths():
        nb = nbformat.read(path, as_version=4)
        src = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
        written |= set(re.findall(r"""savefig\([^)]*?["']([\w.-]+\.png)["']""", src))
        written |= set(re.findall(r"""S\.figures\s*/\s*["']([\w.-]+\.md)["']""", src))
    expected = {name for names in reproduce.OUTPUTS.values() for name in names}
    assert written == expected, {"not expected": sorted(written - expected), "not written": sorted(expected - written)}
    assert {p.stem for p in reproduce.notebook_paths()} == set(reproduce.OUTPUTS)


def test_reproduce_leaves_the_extended_studies_to_studies():
    """`mpcgraph reproduce` (full mode) runs the paper's notebooks; the studies beyond the paper,
    which take hours on 2 cores, only with --studies; both lists keep the numbered order."""
    every = reproduce.notebook_paths()
    paper = reproduce.notebook_paths(studies=False)
    assert set(reproduce.STUDY_NOTEBOOKS) <= {p.stem for p in every}
    assert [p for p in every if p.stem not in reproduce.STUDY_NOTEBOOKS] == paper
    assert paper == sorted(paper) and paper[-1].stem.endswith("results")


_WRITES_A_FIGURE = """
import matplotlib.pyplot as plt
import numpy as np
from mpcgraph_lib.reproduce import notebook_settings
S = notebook_settings()
fig, ax = plt.subplots()
ax.imshow(np.random.default_rng(0).random((64, 64)))
fig.savefig(S.figures / "fig01_frames.png")
"""


def _notebook(path, *code, heading=None):
    """Write a notebook of the given code cells (after a markdown ``heading`` cell, if given)
    for the ``python3`` kernel, and return its path."""
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = ([nbformat.v4.new_markdown_cell(heading)] if heading else []) + [
        nbformat.v4.new_code_cell(source) for source in code
    ]
    nbformat.write(nb, path)
    return path


def test_a_notebook_that_does_not_write_its_files_fails_reproduce(tmp_path, monkeypatch, capsys):
    """`mpcgraph reproduce` checks, after each notebook, every file OUTPUTS names for it: one
    not written, or left from an earlier run, is a one-line error (exit 1) naming the notebook and
    the file, and in full mode the notebook is not written; a notebook that writes them passes."""
    from mpcgraph_lib.cli import main

    figures = tmp_path / "figures"
    path = _notebook(tmp_path / "01_vessel_models.ipynb", "print('no figure')")
    before = path.read_bytes()
    monkeypatch.setattr(reproduce, "notebook_paths", lambda studies=True: [path])
    monkeypatch.setenv("MPCGRAPH_FIGURES", str(figures))
    monkeypatch.setenv("MPCGRAPH_RECORDINGS", str(tmp_path / "recordings"))
    monkeypatch.setenv("MPCGRAPH_FAST", "0")
    with pytest.raises(reproduce.NotebookOutputsMissing, match=r"fig01_frames\.png \(not written\)"):
        reproduce.run_notebooks(fast=False, stream=io.StringIO())
    assert path.read_bytes() == before, "a notebook that missed its figures was written"
    figures.mkdir(exist_ok=True)
    (figures / "fig01_frames.png").write_bytes(b"old")
    os.utime(figures / "fig01_frames.png", (1e9, 1e9))
    capsys.readouterr()
    assert main(["reproduce", "--only", "01"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (
        "mpcgraph reproduce: error: 01_vessel_models.ipynb did not write 1 of its files: "
        "fig01_frames.png (written before this run)"
    ), err
    _notebook(path, _WRITES_A_FIGURE)
    assert [n for n, _ in reproduce.run_notebooks(fast=True, stream=io.StringIO())] == [path.name]
    assert reproduce.missing_outputs(path.stem, figures, since=0.0) == []
    (figures / "fig01_frames.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    assert reproduce.missing_outputs(path.stem, figures, since=0.0) == [
        "fig01_frames.png (not a PNG of at least 10 kB)"
    ]


@pytest.mark.slow
def test_nbval_fails_a_notebook_that_does_not_write_its_figure(tmp_path):
    """Under nbval (`make test`) the notebooks' conftest makes the same check after a notebook's
    last cell: its test fails naming the file; with the figure written, it passes."""
    import shutil

    from mpcgraph_lib.reproduce import repository_root

    folder = tmp_path / "notebooks"
    folder.mkdir()
    shutil.copy(repository_root() / "notebooks" / "conftest.py", folder / "conftest.py")
    env = {**os.environ, "MPCGRAPH_FAST": "1", "MPCGRAPH_FIGURES": str(tmp_path / "figures"), "MPLBACKEND": "Agg"}
    env["MPCGRAPH_RECORDINGS"] = str(tmp_path / "recordings")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--nbval-lax", "--nbval-current-env"]
    cmd += ["-p", "no:xdist", str(folder)]
    nb = _notebook(folder / "01_vessel_models.ipynb", "print('no figure')")
    bad = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 1, bad.stdout + bad.stderr
    assert "01_vessel_models.ipynb did not write 1 of its files: fig01_frames.png (not written)" in bad.stdout
    _notebook(nb, _WRITES_A_FIGURE)
    good = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stdout + good.stderr
    assert "1 passed" in good.stdout, good.stdout


def test_reproduce_streams_cells_and_kernel_output(tmp_path, monkeypatch):
    """`mpcgraph reproduce` shows, while a notebook runs, which cell runs and what the kernel prints
    (a Monte Carlo study's progress line included), not only the notebook's time at its end."""
    path = _notebook(
        tmp_path / "01_tiny.ipynb",
        "import sys\nsys.stderr.write('\\r3/10 runs, 1.00 runs/s, ETA 7 s')",
        "print('done')",
        heading="# a study",
    )
    monkeypatch.setattr(reproduce, "notebook_paths", lambda studies=True: [path])
    monkeypatch.setenv("MPCGRAPH_FIGURES", str(tmp_path / "figures"))
    monkeypatch.setenv("MPCGRAPH_RECORDINGS", str(tmp_path / "recordings"))
    out = io.StringIO()
    before = path.read_bytes()
    times = reproduce.run_notebooks(fast=True, stream=out)
    text = out.getvalue()
    assert [name for name, _ in times] == ["01_tiny.ipynb"]
    assert path.read_bytes() == before, "the short mode rewrote the notebook"
    assert "01_tiny.ipynb: cell 1/2" in text and "01_tiny.ipynb: cell 2/2" in text
    assert "3/10 runs, 1.00 runs/s, ETA 7 s" in text and "done" in text
    assert text.index("cell 1/2") < text.index("3/10 runs") < text.index("cell 2/2") < text.index("done")


def test_progress_lines_reach_the_terminal_but_not_the_notebook(tmp_path, monkeypatch):
    """In full mode the executed notebook is committed: a study's progress line (drawn because
    `run_notebooks` sets MPCGRAPH_PROGRESS) shows live on the terminal, while the notebook keeps
    only the kernel's other output."""
    import nbformat

    path = _notebook(
        tmp_path / "01_study.ipynb",
        (
            "import sys\n"
            "from mpcgraph_lib.montecarlo import _Progress\n"
            "from mpcgraph_lib.reproduce import notebook_settings\n"
            "S = notebook_settings()\n"
            "bar = _Progress(3, 0, S.progress)\n"
            "for ok in (True, False, True):\n"
            "    bar.update(ok)\n"
            "sys.stderr.write('a warning\\n')\n"
            "print('progress drawn:', S.progress)"
        ),
    )
    monkeypatch.setattr(reproduce, "notebook_paths", lambda studies=True: [path])
    monkeypatch.setenv("MPCGRAPH_FIGURES", str(tmp_path / "figures"))
    monkeypatch.setenv("MPCGRAPH_RECORDINGS", str(tmp_path / "recordings"))
    monkeypatch.setenv("MPCGRAPH_PROGRESS", "0")  # run_notebooks sets it to 1; restored afterwards
    out = io.StringIO()
    reproduce.run_notebooks(fast=False, stream=out)
    terminal = out.getvalue()
    assert "1/3 runs" in terminal and "3/3 runs" in terminal and "a warning" in terminal
    kept = "".join(o.get("text", "") for c in nbformat.read(path, as_version=4).cells for o in c.outputs)
    assert "progress drawn: True" in kept and "a warning" in kept
    assert "runs/s" not in kept and "[#" not in kept, kept


def test_only_runs_the_named_notebooks(tmp_path, monkeypatch, capsys):
    """`mpcgraph reproduce --only 02` runs notebook 02 alone; an unknown number is one line, exit 2."""

    from mpcgraph_lib.cli import main

    paths = [_notebook(tmp_path / f"{n}_tiny.ipynb", f"print('notebook {n} ran')") for n in ("01", "02")]
    monkeypatch.setattr(reproduce, "notebook_paths", lambda studies=True: paths)
    monkeypatch.setenv("MPCGRAPH_FIGURES", str(tmp_path / "figures"))
    monkeypatch.setenv("MPCGRAPH_RECORDINGS", str(tmp_path / "recordings"))
    monkeypatch.setenv("MPCGRAPH_FAST", "1")
    assert [name for name, _ in reproduce.run_notebooks(fast=True, only=["02"])] == ["02_tiny.ipynb"]
    capsys.readouterr()
    assert main(["reproduce", "--fast", "--only", "7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mpcgraph reproduce: error: --only: no notebook numbered '7' (choose from 01, 02)"], err


# ---------------------------------------------------------------------------------------
# interrupted (issue 23): one line and exit 130 / 143 / 129 as every other command, the
# notebook left as it was

_DRIVER = """
import signal, sys
from pathlib import Path
from mpcgraph_lib import cli, reproduce
# as started from a terminal, whatever the runner's dispositions (a shell starts background jobs
# with SIGINT ignored; nohup ignores SIGHUP, which reproduce then keeps ignoring by design)
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGHUP, signal.SIG_DFL)
signal.signal(signal.SIGTERM, signal.SIG_DFL)
notebook = Path(sys.argv[1])
reproduce.notebook_paths = lambda studies=True: [notebook]
sys.exit(cli.main(["reproduce"]))
"""


@pytest.mark.parametrize(
    ("signame", "group", "code"), [("SIGINT", True, 130), ("SIGTERM", False, 143), ("SIGHUP", False, 129)]
)
def test_an_interrupted_reproduce_is_one_line_and_leaves_the_notebook(signame, group, code, tmp_path):
    """Ctrl-C (SIGINT to the process group), SIGTERM or SIGHUP to ``mpcgraph reproduce`` in full
    mode while a cell runs: before, three tracebacks (ZMQError, DeadKernelError, an nbclient
    assertion) and exit 1."""
    import os
    import signal
    import subprocess
    import sys
    import time

    nb, marker = tmp_path / "01_tiny.ipynb", tmp_path / "running"
    sleeps = f"import pathlib, time\npathlib.Path({str(marker)!r}).write_text('running')\ntime.sleep(120)"
    _notebook(nb, sleeps, heading="a tiny notebook")
    before = nb.read_bytes()
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER)
    proc = subprocess.Popen(
        [sys.executable, str(driver), str(nb)],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        t0 = time.monotonic()
        while not marker.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        assert marker.exists(), proc.communicate()
        sig = getattr(signal, signame)
        os.killpg(proc.pid, sig) if group else os.kill(proc.pid, sig)
        t0 = time.monotonic()
        stdout, stderr = proc.communicate(timeout=60)
        stop_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == code, (proc.returncode, stderr)
    assert stderr.splitlines()[-1] == f"mpcgraph reproduce: interrupted ({signame})", stderr
    assert "Traceback" not in stderr + stdout and "Error" not in stderr, stderr
    assert stop_s < 15, f"took {stop_s:.1f} s to stop"
    assert nb.read_bytes() == before  # the full mode writes a notebook only when it ran to its end
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
