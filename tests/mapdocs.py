"""GeoJSON map documents for tests (plain functions, no fixtures)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def ring(xmin: float, ymin: float, xmax: float, ymax: float) -> list[list[float]]:
    """Closed counter-clockwise ring of an axis-aligned box."""
    return [[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]]


def feature(role: str | None, coords: Any, gtype: str = "Polygon") -> dict[str, Any]:
    """A GeoJSON Feature with ``properties.role`` (omitted when ``role`` is None)."""
    props = {} if role is None else {"role": role}
    return {"type": "Feature", "properties": props, "geometry": {"type": gtype, "coordinates": coords}}


def collection(*features: dict[str, Any], **top: Any) -> dict[str, Any]:
    """A GeoJSON FeatureCollection of the given features."""
    return {"type": "FeatureCollection", **top, "features": list(features)}


def two_basins() -> dict[str, Any]:
    """A 20 m x 10 m arena cut in two by a wall at 9 m <= x <= 11 m: two disconnected basins."""
    return collection(
        feature("workspace", [ring(0, 0, 20, 10)]),
        feature("obstacle", [ring(9, -1, 11, 11)]),
        name="two-basins",
        graph_defaults={"delta": 0.5, "max_side": 4.0},
    )


def write_json(path: Path, doc: Any) -> Path:
    """Write ``doc`` as JSON (NaN and Infinity allowed, as Python writes them) and return ``path``."""
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path
