"""Property tests over random maps: graph invariants on every valid map, MapError on every bad one.

The maps are small (a workspace of at most 24 m x 24 m, a grid of at most ~48 x 48 cells)
so that each example builds its graph in milliseconds.  Obstacles are axis-aligned boxes,
convex polygons (hulls of random points) and star-shaped simple polygons, all passed
through :func:`maps.map_from_geojson` as GeoJSON, like a user's file.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given
from hypothesis import strategies as st
from mapdocs import collection, feature, ring

from mpcgraph_lib import graph, maps
from mpcgraph_lib.errors import MapError

coord = st.floats(-10, 10, allow_nan=False).map(lambda v: round(v, 3))


@st.composite
def workspace_box(draw):
    """(xmin, ymin, xmax, ymax) of a workspace between 4 m and 24 m a side."""
    x0, y0 = draw(coord), draw(coord)
    w = draw(st.floats(4, 24).map(lambda v: round(v, 2)))
    h = draw(st.floats(4, 24).map(lambda v: round(v, 2)))
    return (x0, y0, x0 + w, y0 + h)


@st.composite
def obstacle_ring(draw, ws):
    """A closed ring (list of [x, y]) of a box, a convex polygon or a star-shaped simple polygon near ``ws``."""
    x0, y0, x1, y1 = ws
    px = st.floats(x0 - 2, x1 + 2, allow_nan=False).map(lambda v: round(v, 3))
    py = st.floats(y0 - 2, y1 + 2, allow_nan=False).map(lambda v: round(v, 3))
    kind = draw(st.sampled_from(["box", "convex", "star"]))
    if kind == "box":
        a, b = draw(px), draw(py)
        w, h = draw(st.floats(0.3, 8)), draw(st.floats(0.3, 8))
        return ring(a, b, round(a + w, 3), round(b + h, 3))
    if kind == "convex":
        pts = draw(st.lists(st.tuples(px, py), min_size=3, max_size=8, unique=True))
        hull = shapely.MultiPoint(pts).convex_hull
        if hull.geom_type != "Polygon":  # collinear points: fall back to a small box
            a, b = pts[0]
            return ring(a, b, a + 1, b + 1)
        return [list(c) for c in shapely.geometry.polygon.orient(hull, 1.0).exterior.coords]
    # star-shaped: increasing angles, positive radii around a centre -> a simple polygon
    cx, cy = draw(px), draw(py)
    n = draw(st.integers(3, 9))
    radii = draw(st.lists(st.floats(0.3, 5), min_size=n, max_size=n))
    angles = [2 * math.pi * (k + draw(st.floats(0.05, 0.95))) / n for k in range(n)]
    pts = [[round(cx + r * math.cos(t), 3), round(cy + r * math.sin(t), 3)] for r, t in zip(radii, angles)]
    return pts + [pts[0]]


@st.composite
def map_doc(draw):
    """A GeoJSON map document: a workspace box and 0-5 obstacles (boxes, convex or star polygons)."""
    ws = draw(workspace_box())
    obst = draw(st.lists(obstacle_ring(ws), max_size=5))
    doc = collection(feature("workspace", [ring(*ws)]), *(feature("obstacle", [r]) for r in obst), name="random")
    return doc, ws


@st.composite
def graph_settings(draw, ws):
    """(delta, max_side, seed): a coarse grid (at most ~48 cells a side)."""
    span = max(ws[2] - ws[0], ws[3] - ws[1])
    delta = draw(st.sampled_from([0.5, 0.75, 1.0])) * max(1.0, span / 24)
    max_side = draw(st.floats(2 * delta, span))
    return delta, max_side, draw(st.integers(0, 2**31))


def _valid_map_and_graph(doc, delta, max_side, seed):
    try:
        m = maps.map_from_geojson(doc)
    except MapError:
        return None, None  # e.g. the obstacles cover the workspace: covered by the bad-map test
    try:
        g = graph.build_graph(m, graph.GraphConfig(delta=delta, max_side=max_side), seed)
    except MapError:
        return m, None  # no free cell at this step: a MapError, as promised
    return m, g


@given(st.data())
def test_graph_invariants_on_random_maps(data):
    """Nodes in free water, edges exactly the positive-area overlaps, costs = eq. (14), seeded."""
    doc, ws = data.draw(map_doc())
    delta, max_side, seed = data.draw(graph_settings(ws))
    m, g = _valid_map_and_graph(doc, delta, max_side, seed)
    if g is None:
        return
    assert g.n_nodes >= 1
    boxes = shapely.box(g.rects[:, 0], g.rects[:, 1], g.rects[:, 2], g.rects[:, 3])
    # every rectangle inside the workspace and disjoint from the obstacles (closed sets, exact)
    assert shapely.covered_by(boxes, m.workspace).all()
    if not m.obstacles.is_empty:
        assert not shapely.intersects(boxes, m.obstacles).any()
    # sides within max_side (up to one cell of rounding of max_side to the grid) and positive
    sides = np.column_stack([g.rects[:, 2] - g.rects[:, 0], g.rects[:, 3] - g.rects[:, 1]])
    assert (sides > 0).all() and (sides <= max_side + 1e-9).all()
    # edges: exactly the pairs whose shapely intersection has positive area
    n = g.n_nodes
    ii, jj = np.triu_indices(n, k=1)
    inter = shapely.intersection(boxes[ii], boxes[jj])
    area = shapely.area(inter)
    expected = {(int(a), int(b)) for a, b, ar in zip(ii, jj, area) if ar > 0}
    got = [(int(u), int(v)) for u, v in g.edges]
    assert len(got) == len(set(got))
    assert set(got) == expected
    # costs: eq. (14) with ref = centroid of the overlap and A its area
    gamma = graph.GraphConfig().gamma
    centres = g.centers()
    lookup = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(ii, jj))}
    for (u, v), c, ref in zip(got, g.cost, g.ref):
        k = lookup[(u, v)]
        cen = inter[k].centroid
        a = area[k]
        want = math.hypot(*(centres[u] - (cen.x, cen.y))) + math.hypot(*(centres[v] - (cen.x, cen.y))) + gamma / a
        assert math.isclose(c, want, rel_tol=1e-9, abs_tol=1e-9), (u, v, c, want)
        np.testing.assert_allclose(ref, (cen.x, cen.y), rtol=0, atol=1e-9)
    # the same seed gives the same graph
    g2 = graph.build_graph(m, graph.GraphConfig(delta=delta, max_side=max_side), seed)
    np.testing.assert_array_equal(g2.rects, g.rects)
    np.testing.assert_array_equal(g2.edges, g.edges)
    np.testing.assert_array_equal(g2.cost, g.cost)


# ---------------------------------------------------------------------------------------
# bad maps: every one is a MapError, never another exception


def _rings(doc):
    """Every ring of every feature of a map document (lists of positions, mutable in place)."""
    for f in doc["features"]:
        yield from f["geometry"]["coordinates"]


def _insert_bad_number(doc, data):
    rings = list(_rings(doc))
    r = rings[data.draw(st.integers(0, len(rings) - 1))]
    k = data.draw(st.integers(0, len(r) - 1))
    axis = data.draw(st.integers(0, 1))
    r[k][axis] = data.draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e12, -3e9, 10**30]))


def _unclose(doc, data):
    rings = list(_rings(doc))
    r = rings[data.draw(st.integers(0, len(rings) - 1))]
    r[-1] = [r[0][0] + data.draw(st.floats(0.5, 3)), r[0][1]]


def _drop_role(doc, data):
    f = doc["features"][data.draw(st.integers(0, len(doc["features"]) - 1))]
    how = data.draw(st.sampled_from(["delete", "none", "other", "no properties"]))
    if how == "delete":
        del f["properties"]["role"]
    elif how == "none":
        f["properties"]["role"] = None
    elif how == "other":
        f["properties"]["role"] = data.draw(st.sampled_from(["land", "Workspace", "", "obstacles"]))
    else:
        del f["properties"]


def _cover(doc, data):
    x0, y0, x1, y1 = shapely.box(*shapely.geometry.shape(doc["features"][0]["geometry"]).bounds).bounds
    m = data.draw(st.floats(0, 2))
    if data.draw(st.booleans()):
        doc["features"].append(feature("obstacle", [ring(x0 - m, y0 - m, x1 + m, y1 + m)]))
    else:  # in two pieces that meet
        xm = (x0 + x1) / 2
        doc["features"].append(feature("obstacle", [ring(x0 - m, y0 - m, xm, y1 + m)]))
        doc["features"].append(feature("obstacle", [ring(xm, y0 - m, x1 + m, y1 + m)]))


def _flatten_workspace(doc, data):
    x0, y0 = doc["features"][0]["geometry"]["coordinates"][0][0]
    w = data.draw(st.floats(1, 10))
    kind = data.draw(st.sampled_from(["flat box", "collinear", "thin line"]))
    if kind == "flat box":
        r = ring(x0, y0, x0 + w, y0)
    elif kind == "collinear":
        r = [[x0, y0], [x0 + w, y0 + w], [x0 + 2 * w, y0 + 2 * w], [x0, y0]]
    else:
        r = [[x0, y0], [x0, y0 + w], [x0, y0 + 2 * w], [x0, y0 + w], [x0, y0]]
    doc["features"][0]["geometry"]["coordinates"] = [r]


def _second_workspace(doc, data):
    doc["features"].append(copy.deepcopy(doc["features"][0]))


def _wrong_geometry(doc, data):
    f = doc["features"][data.draw(st.integers(0, len(doc["features"]) - 1))]
    kind = data.draw(st.sampled_from(["Point", "LineString", "GeometryCollection", None, "polygon"]))
    if kind is None:
        f["geometry"] = None
    else:
        f["geometry"]["type"] = kind


MUTATIONS = {
    "bad number": _insert_bad_number,
    "ring not closed": _unclose,
    "role removed": _drop_role,
    "obstacles cover the workspace": _cover,
    "zero-area workspace": _flatten_workspace,
    "two workspaces": _second_workspace,
    "wrong geometry type": _wrong_geometry,
}


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
@given(st.data())
def test_bad_random_map_raises_map_error(mutation, data):
    doc, _ = data.draw(map_doc())
    try:
        maps.map_from_geojson(copy.deepcopy(doc))  # a valid map before the mutation...
    except MapError:
        assume(False)
    MUTATIONS[mutation](doc, data)
    with pytest.raises(MapError) as info:  # ...after it, it is always a MapError
        maps.map_from_geojson(doc)
    assert "\n" not in str(info.value)


def test_nearly_collinear_workspace_is_zero_area():
    """Collinear points in rounded decimals enclose a sliver of ~1e-15 m^2: refused as zero area."""
    w = 5.598398390179008
    doc = collection(feature("workspace", [[[0.0, 3.0], [w, 3.0 + w], [2 * w, 3.0 + 2 * w], [0.0, 3.0]]]))
    with pytest.raises(MapError, match="zero area"):
        maps.map_from_geojson(doc)


def test_obstacle_with_no_area_after_repair_is_refused():
    """make_valid repairs an obstacle only when area is left: a collapsed ring is refused."""
    doc = collection(
        feature("workspace", [ring(0, 0, 10, 10)]), feature("obstacle", [[[1, 1], [3, 3], [5, 5], [1, 1]]])
    )
    with pytest.raises(MapError, match="feature 1: invalid obstacle polygon .* no area after repair"):
        maps.map_from_geojson(doc)
