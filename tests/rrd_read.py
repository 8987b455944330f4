"""Reading ``.rrd`` files back in tests (``rerun.chunk.RrdReader``): rows of one component."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rerun import chunk as rr_chunk


def component_rows(
    path: str | Path, entity: str, component: str, timeline: str | None = None
) -> tuple[np.ndarray | None, list[np.ndarray]]:
    """The rows of ``component`` logged to ``entity``, sorted by ``timeline`` (with their times)."""
    stream = rr_chunk.RrdReader(str(path)).stream().filter(content=entity, components=component)
    if timeline:
        stream = stream.filter(has_timeline=timeline)
    times, rows = [], []
    for ch in stream:
        rb = ch.to_record_batch()
        rows += [np.asarray(v) for v in rb.column(component).to_pylist()]
        if timeline:
            times += rb.column(timeline).to_pylist()
    if timeline:
        order = np.argsort(np.asarray(times), kind="stable")
        return np.asarray(times)[order], [rows[i] for i in order]
    return None, rows


def entity_paths(path: str | Path) -> set[str]:
    """Every entity path of the recording in ``path``."""
    return set(rr_chunk.RrdReader(str(path)).store().schema().entity_paths())
