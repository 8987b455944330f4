"""Maps: the built-in maps, validation of map files, free-space queries."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from cases import BUILTIN_MAPS
from hypothesis import given
from hypothesis import strategies as st
from mapdocs import collection, feature, ring, two_basins, write_json

from mpcgraph_lib import maps
from mpcgraph_lib.errors import MapError

WS = feature("workspace", [ring(0, 0, 10, 10)])


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_builtin_map_loads(name, builtin_map):
    assert name in maps.builtin_maps()
    m = builtin_map(name)
    assert m.name == name
    assert m.source == f"builtin:{name}"
    assert m.warnings == ()
    assert m.workspace.is_valid and m.workspace.area > 0
    assert m.obstacles.is_valid and len(m.obstacles.geoms) >= 1
    assert m.free.is_valid and 0 < m.free.area < m.workspace.area
    # free = workspace - obstacles, obstacles clipped to the workspace
    assert m.obstacles.difference(m.workspace).area <= 1e-9 * m.workspace.area
    assert math.isclose(m.free.area + m.obstacles.area, m.workspace.area, rel_tol=1e-9)
    for key in ("frame", "license", "attribution"):
        assert isinstance(m.meta.get(key), str) and m.meta[key]
    xmin, ymin, xmax, ymax = m.bounds
    assert xmin < xmax and ymin < ymax


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_free_space_queries_agree_with_shapely(name, builtin_map):
    m = builtin_map(name)
    xmin, ymin, xmax, ymax = m.bounds
    rng = np.random.default_rng(2)
    x = rng.uniform(xmin - 5, xmax + 5, 2000)
    y = rng.uniform(ymin - 5, ymax + 5, 2000)
    pts = shapely.points(x, y)
    np.testing.assert_array_equal(m.in_workspace(x, y), shapely.intersects(m.workspace, pts))
    np.testing.assert_array_equal(m.in_obstacle(x, y), shapely.intersects(m.obstacles, pts))
    free = m.is_free(x, y)
    # strictly inside the free polygon => free; free => in the closed free polygon
    assert np.all(free[shapely.contains(m.free, pts)])
    assert np.all(shapely.intersects(m.free, pts)[free])
    assert free.any() and (~free).any()


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_geojson_round_trip(name, builtin_map, tmp_path):
    m = builtin_map(name)
    path = write_json(tmp_path / f"{name}-copy.geojson", m.to_geojson())
    m2 = maps.load_map(path)
    assert m2.name == m.name
    assert m2.workspace.equals(m.workspace)
    assert m2.obstacles.symmetric_difference(m.obstacles).area <= 1e-9 * m.workspace.area
    assert math.isclose(m2.free.area, m.free.area, rel_tol=1e-9)
    assert m2.meta == m.meta


def test_map_file_with_json_suffix_and_name_from_file(tmp_path):
    doc = collection(WS, feature("obstacle", [ring(2, 2, 4, 4)]))
    m = maps.load_map(write_json(tmp_path / "harbour.json", doc))
    assert m.name == "harbour"
    assert math.isclose(m.free.area, 96.0)


def test_no_workspace_uses_the_obstacle_bounding_box():
    doc = collection(feature("obstacle", [ring(1, 1, 2, 2)]), feature("obstacle", [ring(5, 5, 8, 9)]))
    m = maps.map_from_geojson(doc)
    assert m.bounds == (1.0, 1.0, 8.0, 9.0)
    assert any("bounding box" in w for w in m.warnings)
    assert math.isclose(m.free.area, 7 * 8 - 1 - 12)


def test_obstacles_are_clipped_to_the_workspace():
    m = maps.map_from_geojson(collection(WS, feature("obstacle", [ring(8, 8, 20, 20)])))
    assert math.isclose(m.obstacles.area, 4.0)
    assert math.isclose(m.free.area, 96.0)


def test_self_intersecting_obstacle_is_repaired_with_a_warning():
    bowtie = [[[2, 2], [6, 6], [6, 2], [2, 6], [2, 2]]]
    m = maps.map_from_geojson(collection(WS, feature("obstacle", bowtie)))
    assert len(m.warnings) == 1 and "feature 1" in m.warnings[0] and "repaired" in m.warnings[0]
    assert "Self-intersection" in m.warnings[0]
    assert m.obstacles.is_valid
    assert math.isclose(m.obstacles.area, 8.0)  # two triangles of 4 m^2
    assert bool(m.in_obstacle(2.5, 4.0)) and not bool(m.in_obstacle(4.0, 5.8))


# ---------------------------------------------------------------------------------------
# bad maps

BAD_DOCS = {
    "not a FeatureCollection": ({"type": "Feature", "geometry": None}, ["FeatureCollection", "'Feature'"]),
    "a list": ([WS], ["FeatureCollection", "'list'"]),
    "features not a list": ({"type": "FeatureCollection", "features": {}}, ["features"]),
    "feature not a Feature": (collection({"type": "Polygon"}), ["feature 0", "Feature"]),
    "feature without role": (collection(WS, feature(None, [ring(1, 1, 2, 2)])), ["feature 1", "role", "None"]),
    "unknown role": (collection(WS, feature("island", [ring(1, 1, 2, 2)])), ["feature 1", "'island'"]),
    "two workspaces": (collection(WS, feature("workspace", [ring(0, 0, 5, 5)])), ["2 workspace"]),
    "zero-area workspace (collinear)": (
        collection(feature("workspace", [[[0, 0], [5, 0], [10, 0], [0, 0]]])),
        ["zero area"],
    ),
    "zero-area workspace (flat box)": (collection(feature("workspace", [ring(0, 0, 10, 0)])), ["zero area"]),
    "self-intersecting workspace": (
        collection(feature("workspace", [[[0, 0], [10, 10], [10, 0], [0, 10], [0, 0]]])),
        ["invalid workspace", "Self-intersection"],
    ),
    "unclosed ring": (collection(feature("workspace", [ring(0, 0, 10, 10)[:-1] + [[0, 1]]])), ["not closed"]),
    "ring too short": (collection(WS, feature("obstacle", [[[1, 1], [2, 2], [1, 1]]])), ["feature 1", "4 positions"]),
    "LineString": (collection(WS, feature("obstacle", [[1, 1], [2, 2]], "LineString")), ["LineString"]),
    "Point": (collection(WS, feature("obstacle", [1, 1], "Point")), ["'Point'"]),
    "no geometry": (
        collection(WS, {"type": "Feature", "properties": {"role": "obstacle"}, "geometry": None}),
        ["feature 1", "None"],
    ),
    "MultiPolygon workspace": (
        collection(feature("workspace", [[ring(0, 0, 10, 10)]], "MultiPolygon")),
        ["single Polygon"],
    ),
    "NaN coordinate": (
        collection(feature("workspace", [[[0, 0], [10, 0], [10, math.nan], [0, 10], [0, 0]]])),
        ["nan", "not finite"],
    ),
    "infinite coordinate": (
        collection(WS, feature("obstacle", [[[1, 1], [math.inf, 1], [2, 2], [1, 1]]])),
        ["inf", "not finite"],
    ),
    "absurd coordinate": (collection(feature("workspace", [ring(0, 0, 1e9, 10)])), ["1000000000.0", "beyond"]),
    "string coordinate": (collection(feature("workspace", [[[0, 0], [10, "a"], [10, 10], [0, 10], [0, 0]]])), ["'a'"]),
    "boolean coordinate": (
        collection(feature("workspace", [[[0, 0], [10, True], [10, 10], [0, 10], [0, 0]]])),
        ["True"],
    ),
    "coordinates not arrays": (collection(feature("workspace", "0 0 10 10")), ["coordinates must be arrays"]),
    "obstacles cover everything": (collection(WS, feature("obstacle", [ring(-1, -1, 11, 11)])), ["no free water"]),
    "obstacles cover everything (pieces)": (
        collection(WS, feature("obstacle", [ring(-1, -1, 5, 11)]), feature("obstacle", [ring(5, -1, 11, 11)])),
        ["no free water"],
    ),
    "empty collection": (collection(), ["no workspace and no obstacles"]),
}


@pytest.mark.parametrize("case", sorted(BAD_DOCS))
def test_bad_map_document_raises_map_error_naming_the_problem(case, tmp_path):
    doc, needles = BAD_DOCS[case]
    path = write_json(tmp_path / "bad.geojson", doc)
    with pytest.raises(MapError) as info:
        maps.load_map(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(path) in msg
    for needle in needles:
        assert needle in msg, (case, msg)


def test_not_json(tmp_path):
    path = tmp_path / "broken.geojson"
    path.write_text('{"type": "FeatureCollection", "features": [', encoding="utf-8")
    with pytest.raises(MapError, match="not valid JSON"):
        maps.load_map(path)


def test_not_utf8(tmp_path):
    path = tmp_path / "binary.geojson"
    path.write_bytes(b"\xff\xfe\x00\x01garbage")
    with pytest.raises(MapError, match="not valid JSON"):
        maps.load_map(path)


def test_json_nested_too_deeply(tmp_path):
    path = tmp_path / "deep.geojson"
    path.write_text("[" * 200_000 + "]" * 200_000, encoding="utf-8")
    with pytest.raises(MapError):
        maps.load_map(path)


def test_oversized_file_is_refused_before_parsing(tmp_path, monkeypatch):
    path = write_json(tmp_path / "big.geojson", collection(WS))
    monkeypatch.setattr(maps, "MAX_MAP_BYTES", 10)
    with pytest.raises(MapError, match="limit of 10 bytes"):
        maps.load_map(path)


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.geojson"
    with pytest.raises(MapError, match="not found") as info:
        maps.load_map(path)
    assert str(path) in str(info.value)


def test_folder_is_not_a_map(tmp_path):
    with pytest.raises(MapError, match="not found"):
        maps.load_map(tmp_path)


def test_unknown_map_name():
    with pytest.raises(MapError, match="unknown map 'atlantis'") as info:
        maps.load_map("atlantis")
    for name in BUILTIN_MAPS:
        assert name in str(info.value)


def test_two_basins_map_has_two_free_components():
    m = maps.map_from_geojson(two_basins())
    assert m.free.geom_type == "MultiPolygon" and len(m.free.geoms) == 2
    assert math.isclose(m.free.area, 2 * 9 * 10)


@given(
    st.lists(
        st.tuples(st.integers(0, 18), st.integers(0, 18), st.integers(1, 6), st.integers(1, 6)), min_size=0, max_size=6
    )
)
def test_free_area_is_workspace_minus_union_of_obstacles(boxes):
    """Property: area(free) = area(workspace) - area(union of obstacles within it), whatever the overlaps."""
    obst = [feature("obstacle", [ring(x, y, x + w, y + h)]) for x, y, w, h in boxes]
    doc = collection(feature("workspace", [ring(0, 0, 20, 20)]), *obst)
    union = shapely.union_all([shapely.box(x, y, x + w, y + h) for x, y, w, h in boxes]) if boxes else shapely.Polygon()
    blocked = union.intersection(shapely.box(0, 0, 20, 20)).area
    if blocked >= 400 - 1e-9:
        with pytest.raises(MapError):
            maps.map_from_geojson(doc)
        return
    m = maps.map_from_geojson(doc)
    assert math.isclose(m.free.area, 400 - blocked, abs_tol=1e-9)
    assert math.isclose(m.obstacles.area, blocked, abs_tol=1e-9)


def test_map_documents_are_json_serialisable(builtin_map):
    json.dumps(builtin_map("four-obstacles").to_geojson(), allow_nan=False)
