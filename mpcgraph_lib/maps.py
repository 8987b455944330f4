"""Maps: the GeoJSON map format, its validation, the built-in maps and free-space queries.

A map is a GeoJSON ``FeatureCollection`` in local metres (x east, y north).  Each
feature has ``properties.role``:

* exactly one ``"workspace"`` Polygon, the arena (if there is none, the bounding box
  of the obstacles is used);
* any number of ``"obstacle"`` Polygon or MultiPolygon features (land, islands,
  piers).

Optional top-level members ``name``, ``frame``, ``license``, ``attribution`` are kept
in :attr:`Map.meta`.  Built-in maps live in ``data/maps/`` and are loaded by name
(:func:`builtin_maps`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, box, shape
from shapely.validation import explain_validity

from .errors import MapError
from .files import file_sha256, read_at_most
from .resources import data_dir

__all__ = [
    "Map",
    "load_map",
    "map_from_geojson",
    "builtin_maps",
    "map_file_sha256",
    "MAX_MAP_BYTES",
    "MAX_COORD_M",
    "MAX_MAP_VERTICES",
]

#: Map files larger than this are refused before parsing (bytes).
MAX_MAP_BYTES = 64 * 1024 * 1024
#: Coordinates beyond this magnitude (m) are refused as absurd for a local metric frame.
MAX_COORD_M = 1.0e7
#: Most vertices a map may have in all its polygons: validating, unioning and rasterising a
#: workspace of 1.5 M vertices took minutes; a harbour at model scale needs a few thousand.
MAX_MAP_VERTICES = 500_000


@dataclass(frozen=True)
class Map:
    """A validated planning map.

    Attributes
    ----------
    name : str
        Map name.
    workspace : shapely.Polygon
        The arena in m (local frame, x east, y north).
    obstacles : shapely.MultiPolygon
        Union of all obstacles, clipped to the workspace, in m (may be empty).
    free : shapely.Polygon or shapely.MultiPolygon
        Free water: workspace minus obstacles.
    meta : dict
        Top-level GeoJSON members (``frame``, ``license``, ``attribution``, ...).
    warnings : tuple of str
        Repairs made while loading (e.g. a self-intersecting obstacle made valid).
    source : str
        Where the map came from (path or ``builtin:NAME``).
    """

    name: str
    workspace: Polygon
    obstacles: MultiPolygon
    free: Any
    meta: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        shapely.prepare(self.workspace)
        shapely.prepare(self.obstacles)
        shapely.prepare(self.free)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Workspace bounding box ``(xmin, ymin, xmax, ymax)`` in m."""
        return tuple(float(b) for b in self.workspace.bounds)  # type: ignore[return-value]

    def in_obstacle(self, x: Any, y: Any) -> np.ndarray:
        """Whether points lie in (or on the boundary of) an obstacle.

        Parameters
        ----------
        x, y : float or array
            World coordinates in m.

        Returns
        -------
        bool ndarray of the broadcast shape
        """
        return np.asarray(shapely.intersects_xy(self.obstacles, x, y))

    def in_workspace(self, x: Any, y: Any) -> np.ndarray:
        """Whether points lie in the workspace (boundary included).

        Parameters
        ----------
        x, y : float or array
            World coordinates in m.

        Returns
        -------
        bool ndarray of the broadcast shape
        """
        return np.asarray(shapely.intersects_xy(self.workspace, x, y))

    def is_free(self, x: Any, y: Any) -> np.ndarray:
        """Whether points lie in free water: inside the workspace and in no obstacle.

        Parameters
        ----------
        x, y : float or array
            World coordinates in m.

        Returns
        -------
        bool ndarray of the broadcast shape
        """
        return self.in_workspace(x, y) & ~self.in_obstacle(x, y)

    def to_geojson(self) -> dict[str, Any]:
        """The map as a GeoJSON FeatureCollection (the format :func:`load_map` reads)."""
        feats = [
            {
                "type": "Feature",
                "properties": {"role": "workspace"},
                "geometry": shapely.geometry.mapping(self.workspace),
            }
        ]
        for poly in self.obstacles.geoms:
            feats.append(
                {"type": "Feature", "properties": {"role": "obstacle"}, "geometry": shapely.geometry.mapping(poly)}
            )
        doc: dict[str, Any] = {"type": "FeatureCollection", "name": self.name}
        doc.update({k: v for k, v in self.meta.items() if k not in ("type", "features", "name")})
        doc["features"] = feats
        return doc


def builtin_maps() -> list[str]:
    """Names of the maps shipped in ``data/maps/``."""
    return sorted(p.name[: -len(".geojson")] for p in data_dir("maps").glob("*.geojson"))


def _resolve(name_or_path: str | Path) -> tuple[Path, str]:
    p = Path(name_or_path)
    if p.suffix in (".geojson", ".json") or p.exists():
        if not p.is_file():
            raise MapError(f"map file not found: {str(p)!r}")
        return p, str(p)
    cand = data_dir("maps") / f"{name_or_path}.geojson"
    if not cand.is_file():
        raise MapError(f"unknown map {str(name_or_path)!r} (built-in: {', '.join(builtin_maps())})")
    return cand, f"builtin:{name_or_path}"


def map_file_sha256(name_or_path: str | Path) -> str:
    """SHA-256 of the bytes of a map file, built-in (by name) or given by path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        As for :func:`load_map`.

    Returns
    -------
    str
        The hexadecimal digest of the file's content (what a study was run on).

    Raises
    ------
    MapError
        Unknown name, a missing file, or one over :data:`MAX_MAP_BYTES`.
    """
    path, _ = _resolve(name_or_path)
    return file_sha256(path, MAX_MAP_BYTES, MapError, "map")


def load_map(name_or_path: str | Path) -> Map:
    """Load a built-in map by name or a GeoJSON map file by path, and validate it.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A name from :func:`builtin_maps` (``"four-obstacles"``, ``"pearl-harbor"``) or a
        path to a ``.geojson`` / ``.json`` file in local metres.

    Returns
    -------
    Map

    Raises
    ------
    MapError
        Unknown name, missing, oversized or malformed file, invalid geometry, or no
        free water.
    """
    path, source = _resolve(name_or_path)
    size = path.stat().st_size
    data = None if size > MAX_MAP_BYTES else read_at_most(path, MAX_MAP_BYTES)
    if data is None:
        raise MapError(f"{path}: map file is {size} bytes, more than the limit of {MAX_MAP_BYTES} bytes")
    try:
        doc = json.loads(data)
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, integers beyond the digit limit
        raise MapError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise MapError(f"{path}: JSON nested too deeply") from None
    default_name = path.name.removesuffix(".geojson").removesuffix(".json")
    return map_from_geojson(doc, name=default_name, source=source)


def _check_coords(coords: Any, where: str, depth: int = 0) -> int:
    """Check nested GeoJSON coordinates; the number of positions they hold."""
    if depth > 4:
        raise MapError(f"{where}: coordinates nested too deeply")
    if not isinstance(coords, list):
        raise MapError(f"{where}: coordinates must be arrays, got {type(coords).__name__}")
    if coords and not isinstance(coords[0], list):
        if len(coords) < 2 or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in coords):
            raise MapError(f"{where}: a position must be [x, y] numbers, got {coords!r}")
        for c in coords[:2]:
            # floats only: math.isfinite overflows on huge JSON integers, which the next test refuses
            if isinstance(c, float) and not math.isfinite(c):
                raise MapError(f"{where}: coordinate {c!r} is not finite")
            if abs(c) > MAX_COORD_M:
                raise MapError(f"{where}: coordinate {c!r} m is beyond {MAX_COORD_M:g} m (not a local metric frame?)")
        return 1
    return sum(_check_coords(c, where, depth + 1) for c in coords)


def _check_rings(geom: dict, where: str) -> None:
    polys = [geom["coordinates"]] if geom["type"] == "Polygon" else geom["coordinates"]
    for poly in polys:
        if not isinstance(poly, list) or not poly:
            raise MapError(f"{where}: a polygon needs at least one ring")
        for ring in poly:
            if not isinstance(ring, list) or len(ring) < 4:
                raise MapError(
                    f"{where}: a ring needs at least 4 positions, got {len(ring) if isinstance(ring, list) else ring!r}"
                )
            if not all(isinstance(pt, list) and pt and not isinstance(pt[0], list) for pt in ring):
                raise MapError(
                    f"{where}: coordinates nested wrongly for a {geom['type']} (a ring must list [x, y] positions)"
                )
            if ring[0][:2] != ring[-1][:2]:
                raise MapError(f"{where}: ring not closed (first {ring[0]!r} != last {ring[-1]!r})")


def _polygonal(geom: Any) -> Any:
    """Keep only the polygonal part of a geometry (after make_valid or set operations)."""
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    return shapely.union_all(parts) if parts else Polygon()


def _as_multi(geom: Any) -> MultiPolygon:
    geom = _polygonal(geom)
    if geom.is_empty:
        return MultiPolygon()
    if isinstance(geom, Polygon):
        return MultiPolygon([geom])
    return geom


def map_from_geojson(doc: Any, name: str = "map", source: str = "<geojson>") -> Map:
    """Validate a parsed GeoJSON map document and build a :class:`Map`.

    Parameters
    ----------
    doc : dict
        Parsed GeoJSON FeatureCollection (see the module docstring).
    name : str, optional
        Name used when the document has no ``name`` member.
    source : str, optional
        Where the document came from, used in error messages.

    Returns
    -------
    Map

    Raises
    ------
    MapError
        The document is not a FeatureCollection of role-tagged polygons, a geometry is
        invalid beyond safe repair, the workspace has no area, or there is no free water.
    """
    src = source
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        got = doc.get("type") if isinstance(doc, dict) else type(doc).__name__
        raise MapError(f"{src}: expected a GeoJSON FeatureCollection, got {got!r}")
    feats = doc.get("features")
    if not isinstance(feats, list):
        raise MapError(f"{src}: 'features' must be a list")
    workspaces: list[Polygon] = []
    obstacles: list[Any] = []
    warnings: list[str] = []
    vertices = 0
    for i, feat in enumerate(feats):
        where = f"{src}: feature {i}"
        if not isinstance(feat, dict) or feat.get("type") != "Feature":
            raise MapError(f"{where}: not a GeoJSON Feature")
        props = feat.get("properties")
        role = props.get("role") if isinstance(props, dict) else None
        if role not in ("workspace", "obstacle"):
            raise MapError(f"{where}: properties.role must be 'workspace' or 'obstacle', got {role!r}")
        geom = feat.get("geometry")
        if not isinstance(geom, dict) or geom.get("type") not in ("Polygon", "MultiPolygon"):
            gtype = geom.get("type") if isinstance(geom, dict) else geom
            raise MapError(f"{where} ({role}): geometry must be a Polygon or MultiPolygon, got {gtype!r}")
        if role == "workspace" and geom["type"] != "Polygon":
            raise MapError(f"{where}: the workspace must be a single Polygon, got {geom['type']!r}")
        vertices += _check_coords(geom.get("coordinates"), where)
        if vertices > MAX_MAP_VERTICES:
            raise MapError(
                f"{src}: more than {MAX_MAP_VERTICES} vertices (at feature {i}); simplify the shoreline "
                "first (e.g. 'mpcgraph map import --simplify', or shapely's simplify at about a grid cell)"
            )
        _check_rings(geom, where)
        try:
            g = shape(geom)
        except Exception as exc:  # shapely raises several types for bad coordinates
            raise MapError(f"{where}: unreadable geometry ({exc})") from None
        if not g.is_valid:
            reason = explain_validity(g)
            if role == "workspace":
                # a collapsed ring (collinear or repeated points) is invalid in GEOS, so the
                # zero-area case must be recognised here, before the generic validity error
                if _polygonal(shapely.make_valid(g)).area <= 0:
                    raise MapError(f"{where}: workspace has zero area (bounds {tuple(g.bounds)}; {reason})")
                raise MapError(f"{where}: invalid workspace polygon ({reason})")
            fixed = _polygonal(shapely.make_valid(g))
            if fixed.is_empty or fixed.area <= 0:
                raise MapError(f"{where}: invalid obstacle polygon ({reason}) with no area after repair")
            warnings.append(f"feature {i}: obstacle repaired with make_valid ({reason})")
            g = fixed
        if role == "workspace":
            workspaces.append(g)
        else:
            obstacles.append(g)
    if len(workspaces) > 1:
        raise MapError(f"{src}: {len(workspaces)} workspace features, expected exactly one")
    obst = shapely.union_all(obstacles) if obstacles else Polygon()
    if workspaces:
        ws = workspaces[0]
    elif not obst.is_empty:
        ws = box(*obst.bounds)
        warnings.append("no workspace feature: using the bounding box of the obstacles")
    else:
        raise MapError(f"{src}: no workspace and no obstacles")
    # "collinear" points written with rounded decimals make a sliver of ~1e-15 m^2: zero area too
    if not ws.area > 1e-12 * ws.length**2:
        raise MapError(f"{src}: workspace has zero area (bounds {tuple(ws.bounds)}, area {ws.area:.3g} m^2)")
    obst = _as_multi(obst.intersection(ws)) if not obst.is_empty else MultiPolygon()
    free = _polygonal(ws.difference(obst)) if not obst.is_empty else ws
    if free.is_empty or free.area <= 1e-9 * ws.area:
        raise MapError(f"{src}: obstacles leave no free water in the workspace")
    meta = {k: v for k, v in doc.items() if k not in ("type", "features", "name")}
    map_name = doc.get("name") if isinstance(doc.get("name"), str) and doc.get("name") else name
    return Map(name=map_name, workspace=ws, obstacles=obst, free=free, meta=meta, warnings=tuple(warnings), source=src)
