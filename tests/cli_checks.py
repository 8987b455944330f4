"""Calling the command line in-process and checking its one-line user errors (shared by the CLI tests)."""

from __future__ import annotations

from mpcgraph_lib.cli import main


def run(argv: list[str]) -> int:
    """``main(argv)``; argparse's own errors exit through SystemExit, which counts as the return code."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def assert_user_error(capsys, code: int, *needles: str) -> str:
    """Exit code 2, exactly one stderr line ``mpcgraph <cmd>: error: ...`` holding every needle, no traceback."""
    out, err = capsys.readouterr()
    assert code == 2, (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("mpcgraph"), line
    assert "error:" in line, line
    assert "Traceback" not in err and "Traceback" not in out
    for needle in needles:
        assert needle in line, (needle, line)
    return line
