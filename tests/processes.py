"""The processes of this machine as /proc shows them (shared by the fault and Monte Carlo tests)."""

from __future__ import annotations

from pathlib import Path


def proc_stats() -> dict[int, list[str]]:
    """``/proc/<pid>/stat`` of every live process, split after the command name:
    field 0 is the state, 1 the parent pid, 2 the process group."""
    stats = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            stats[int(d.name)] = stat[stat.rindex(")") + 2 :].split()
    return stats
