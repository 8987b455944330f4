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


def assert_same_run(a: str | Path, b: str | Path) -> None:
    """Two recordings of one run: the same hull, active rectangle, predictions, speeds and forces at
    every step, and the same entities (they may differ in the measured solve times only)."""
    for entity, component in (
        ("/world/usv", "LineStrips2D:strips"),
        ("/world/mpc/rect", "Boxes2D:centers"),
        ("/world/mpc/prediction", "LineStrips2D:strips"),
        ("/plots/states/u", "Scalars:scalars"),
        ("/plots/inputs/F1_applied", "Scalars:scalars"),
    ):
        ta, ra = component_rows(a, entity, component, "step")
        tb, rb = component_rows(b, entity, component, "step")
        assert len(ra) > 10 and np.array_equal(ta, tb), entity
        assert all(np.array_equal(x, y) for x, y in zip(ra, rb, strict=True)), entity
    assert entity_paths(a) == entity_paths(b)
