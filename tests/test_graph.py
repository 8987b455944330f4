"""The sparse neighborhood graph: geometry of the nodes, overlap edges, eq. (14), stopping rule (13)."""

from __future__ import annotations

import math
import signal
from contextlib import contextmanager
from itertools import combinations

import numpy as np
import pytest
import shapely
from cases import BUILTIN_MAPS, GRAPH_SEEDS
from hypothesis import given
from hypothesis import strategies as st
from mapdocs import collection, feature, ring, two_basins

from mpcgraph_lib import connectivity, graph, maps
from mpcgraph_lib.errors import ConfigError, MapError

CASES = [(name, seed) for name in BUILTIN_MAPS for seed in GRAPH_SEEDS]


def boxes(rects: np.ndarray) -> np.ndarray:
    return shapely.box(rects[:, 0], rects[:, 1], rects[:, 2], rects[:, 3])


def brute_force_overlaps(rects: np.ndarray) -> dict[tuple[int, int], float]:
    """Every pair ``i < j`` whose shapely intersection has positive area, with that area (all n^2/2 pairs)."""
    if len(rects) < 2:
        return {}
    bx = boxes(rects)
    i, j = np.triu_indices(len(rects), k=1)
    area = shapely.area(shapely.intersection(bx[i], bx[j]))
    keep = area > 0
    return {(int(a), int(b)): float(c) for a, b, c in zip(i[keep], j[keep], area[keep])}


# ---------------------------------------------------------------------------------------
# nodes


@pytest.mark.parametrize("name,seed", CASES)
def test_nodes_lie_in_free_water(name, seed, built_graph):
    m, g = built_graph(name, seed)
    assert g.n_nodes > 10
    r = g.rects
    assert r.shape == (g.n_nodes, 4)
    assert np.all(r[:, 2] > r[:, 0]) and np.all(r[:, 3] > r[:, 1])
    bx = boxes(r)
    assert np.all(shapely.covered_by(bx, m.workspace))
    assert not np.any(shapely.intersects(bx, m.obstacles))
    assert np.all(shapely.area(shapely.intersection(bx, m.obstacles)) == 0)


@pytest.mark.parametrize("name,seed", CASES)
def test_node_sides_respect_max_side(name, seed, built_graph):
    m, g = built_graph(name, seed)
    max_side = g.params["max_side_resolved"]
    sides = np.column_stack([g.rects[:, 2] - g.rects[:, 0], g.rects[:, 3] - g.rects[:, 1]])
    assert np.all(sides <= max_side * (1 + 1e-9))
    # every node is a union of whole grid cells
    gr = g.grid
    np.testing.assert_allclose(g.rects[:, 0], gr["x0"] + g.cells[:, 0] * gr["dx"])
    np.testing.assert_allclose(g.rects[:, 3], gr["y0"] + g.cells[:, 3] * gr["dy"])


@pytest.mark.parametrize("name,seed", CASES)
def test_every_node_was_seeded_in_uncovered_water(name, seed, built_graph):
    """A new node is only seeded where no earlier node was: no sampled node lies inside the union of the earlier ones."""
    m, g = built_graph(name, seed)
    bx = boxes(g.rects)
    earlier = bx[0]
    for k in range(1, g.n_sampled):
        assert bx[k].difference(earlier).area > 0, k
        earlier = earlier.union(bx[k])


@pytest.mark.parametrize("name,seed", CASES)
def test_centres_and_areas(name, seed, built_graph):
    _, g = built_graph(name, seed)
    bx = boxes(g.rects)
    np.testing.assert_allclose(g.areas(), shapely.area(bx))
    cen = shapely.centroid(bx)
    np.testing.assert_allclose(g.centers(), np.column_stack([shapely.get_x(cen), shapely.get_y(cen)]))


# ---------------------------------------------------------------------------------------
# edges and eq. (14)


@pytest.mark.parametrize("name,seed", CASES)
def test_edge_exactly_for_positive_overlap_area(name, seed, built_graph):
    _, g = built_graph(name, seed)
    expected = brute_force_overlaps(g.rects)
    got = [tuple(int(t) for t in e) for e in g.edges]
    assert len(got) == len(set(got))
    assert all(u < v for u, v in got)
    assert set(got) == set(expected)
    assert len(got) > g.n_nodes // 2


@pytest.mark.parametrize("name,seed", CASES)
def test_edge_costs_follow_eq14(name, seed, built_graph):
    _, g = built_graph(name, seed)
    gamma = g.params["gamma"]
    bx = boxes(g.rects)
    for k, (u, v) in enumerate(g.edges):
        inter = bx[u].intersection(bx[v])
        area = inter.area
        ref = np.array([inter.centroid.x, inter.centroid.y])
        cu = np.array([bx[u].centroid.x, bx[u].centroid.y])
        cv = np.array([bx[v].centroid.x, bx[v].centroid.y])
        cost = np.linalg.norm(cu - ref) + np.linalg.norm(cv - ref) + gamma / area
        assert math.isclose(g.cost[k], cost, rel_tol=1e-9), (u, v)
        np.testing.assert_allclose(g.ref[k], ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(g.overlap[k], inter.bounds, rtol=1e-12, atol=1e-12)
        assert inter.covers(shapely.Point(*g.ref[k]))


@given(
    st.lists(
        st.tuples(*(st.floats(-50, 50, allow_nan=False),) * 2, st.floats(0.1, 20), st.floats(0.1, 20)),
        min_size=2,
        max_size=2,
    ),
    st.floats(0, 10, allow_nan=False),
)
def test_edge_cost_function_on_random_pairs(pair, gamma):
    (x0, y0, w0, h0), (x1, y1, w1, h1) = pair
    a = np.array([x0, y0, x0 + w0, y0 + h0])
    b = np.array([x1, y1, x1 + w1, y1 + h1])
    cost, o, ref = graph.edge_cost(a, b, gamma)
    inter = shapely.box(*a).intersection(shapely.box(*b))
    if inter.area > 1e-9:
        ca, cb = (a[:2] + a[2:]) / 2, (b[:2] + b[2:]) / 2
        rr = np.array([inter.centroid.x, inter.centroid.y])
        np.testing.assert_allclose(ref, rr, rtol=1e-9, atol=1e-9)
        expect = np.linalg.norm(ca - rr) + np.linalg.norm(cb - rr) + gamma / inter.area
        assert math.isclose(float(cost), expect, rel_tol=1e-7, abs_tol=1e-9)
        # symmetric in the two rectangles
        assert math.isclose(float(graph.edge_cost(b, a, gamma)[0]), float(cost), rel_tol=1e-12)
    elif inter.area == 0:
        assert float(cost) == math.inf


@pytest.mark.parametrize("name,seed", [("four-obstacles", GRAPH_SEEDS[0])])
def test_larger_gamma_raises_every_cost_by_gamma_over_area(name, seed, built_graph):
    m, g = built_graph(name, seed)
    g2 = graph.build_graph(m, graph.config_for_map(m, gamma=5.0), seed)
    np.testing.assert_array_equal(g2.rects, g.rects)  # gamma does not touch sampling
    np.testing.assert_array_equal(g2.edges, g.edges)
    o = g.overlap
    area = (o[:, 2] - o[:, 0]) * (o[:, 3] - o[:, 1])
    np.testing.assert_allclose(g2.cost - g.cost, (5.0 - g.params["gamma"]) / area, rtol=1e-9)


rect_lists = st.lists(
    st.tuples(st.integers(0, 30), st.integers(0, 30), st.integers(0, 8), st.integers(0, 8)), min_size=0, max_size=40
)


@given(rect_lists)
def test_overlap_pairs_matches_brute_force_integer(spec):
    """Integer rectangles (as the graph uses): many exact ties, touching edges and zero-width ones."""
    rects = np.array([[x, y, x + w, y + h] for x, y, w, h in spec], dtype=np.int64).reshape(-1, 4)
    pairs = graph.overlap_pairs(rects)
    expect = sorted(
        (i, j)
        for i, j in combinations(range(len(rects)), 2)
        if min(rects[i, 2], rects[j, 2]) > max(rects[i, 0], rects[j, 0])
        and min(rects[i, 3], rects[j, 3]) > max(rects[i, 1], rects[j, 1])
    )
    assert pairs.shape == (len(expect), 2)
    assert [tuple(p) for p in pairs.tolist()] == expect
    # and the same as shapely's areas for the non-degenerate ones
    if len(rects) and np.all(rects[:, 2] > rects[:, 0]) and np.all(rects[:, 3] > rects[:, 1]):
        assert set(expect) == set(brute_force_overlaps(rects.astype(float)))


@given(
    st.lists(
        st.tuples(*(st.floats(-10, 10, allow_nan=False),) * 2, st.floats(0.01, 6), st.floats(0.01, 6)),
        min_size=0,
        max_size=30,
    )
)
def test_overlap_pairs_matches_shapely_float(spec):
    rects = np.array([[x, y, x + w, y + h] for x, y, w, h in spec], dtype=float).reshape(-1, 4)
    got = {tuple(p) for p in graph.overlap_pairs(rects).tolist()}
    assert got == set(brute_force_overlaps(rects))


def test_overlap_rect_broadcasts():
    a = np.array([[0.0, 0.0, 2.0, 2.0], [1.0, 1.0, 3.0, 4.0]])
    b = np.array([1.0, -1.0, 5.0, 1.5])
    np.testing.assert_array_equal(graph.overlap_rect(a, b), [[1.0, 0.0, 2.0, 1.5], [1.0, 1.0, 3.0, 1.5]])


# ---------------------------------------------------------------------------------------
# stopping rule (13)

SPEC_TABLE = [((0.9, 0.9), 21), ((0.95, 0.95), 58), ((0.99, 0.95), 89), ((0.95, 0.99), 298), ((0.99, 0.99), 458)]


@pytest.mark.parametrize("pc_alpha,m_star", SPEC_TABLE)
def test_required_failures_spec_table(pc_alpha, m_star):
    assert graph.required_failures(*pc_alpha) == m_star


def brute_force_m(pc: float, alpha: float) -> int:
    """Smallest integer m >= 1 with m >= ln(1 - pc) / ln(alpha) - 1, by counting up."""
    bound = math.log(1 - pc) / math.log(alpha) - 1
    m = 1
    while m < bound - 1e-9:
        m += 1
    return m


@given(st.floats(0.5, 0.999), st.floats(0.5, 0.995))
def test_required_failures_brute_force(pc, alpha):
    m_star = graph.required_failures(pc, alpha)
    assert m_star == brute_force_m(pc, alpha)
    # eq. (13) read directly: m* satisfies the bound and m* - 1 does not (unless m* is the floor 1)
    bound = math.log(1 - pc) / math.log(alpha) - 1
    assert m_star >= bound - 1e-9
    assert m_star == 1 or m_star - 1 < bound - 1e-9


@pytest.mark.parametrize(
    "pc,alpha",
    [
        (1.0, 0.9),
        (0.0, 0.9),
        (0.9, 0.0),
        (0.9, 1.0),
        (-0.1, 0.5),
        (0.5, 1.5),
        (math.nan, 0.9),
        (0.9, math.nan),
        ("0.9", 0.9),
    ],
)
def test_required_failures_rejects_bad_probabilities(pc, alpha):
    with pytest.raises(ConfigError):
        graph.required_failures(pc, alpha)


@pytest.mark.parametrize("name,seed", CASES)
def test_sampler_stopped_by_the_run_of_failures(name, seed, built_graph):
    _, g = built_graph(name, seed)
    s = g.stopping
    assert s["m_required"] == graph.required_failures(g.params["pc"], g.params["alpha"])
    assert s["stopped_by"] == "coverage"
    assert s["failures_in_a_row"] == s["m_required"]
    assert s["samples"] >= g.n_nodes + s["m_required"]
    assert s["wall_s"] >= 0


def test_max_samples_cap_stops_early(builtin_map):
    m = builtin_map("four-obstacles")
    g = graph.build_graph(m, graph.config_for_map(m, max_samples=20), 0)
    assert g.stopping["stopped_by"] == "max_samples"
    assert g.stopping["samples"] == 20
    assert g.stopping["failures_in_a_row"] < g.stopping["m_required"]


def test_a_higher_confidence_asks_for_more_failures(builtin_map):
    m = builtin_map("four-obstacles")
    lo = graph.build_graph(m, graph.config_for_map(m, pc=0.9, alpha=0.9, repair=False), 0)
    hi = graph.build_graph(m, graph.config_for_map(m, pc=0.99, alpha=0.99, repair=False), 0)
    assert lo.stopping["m_required"] == 21 and hi.stopping["m_required"] == 458
    assert hi.stopping["failures_in_a_row"] == 458
    # the same seed draws the same samples: the stricter rule only keeps sampling longer
    assert len(hi.rects) >= len(lo.rects)
    np.testing.assert_array_equal(hi.rects[: len(lo.rects)], lo.rects)
    # so it covers at least as much free water (measured independently with shapely)
    cover = [shapely.union_all(boxes(g.rects)).area / m.free.area for g in (lo, hi)]
    assert cover[0] <= cover[1] <= 1 + 1e-9


# ---------------------------------------------------------------------------------------
# determinism and configuration


def strip_timing(doc: dict) -> dict:
    doc = dict(doc)
    for section in ("stopping", "repair"):
        if section in doc:
            doc[section] = {k: v for k, v in doc[section].items() if k != "wall_s"}
    return doc


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_same_seed_same_graph(name, built_graph, builtin_map):
    m, g = built_graph(name, GRAPH_SEEDS[0])
    g2 = graph.build_graph(m, graph.config_for_map(m), GRAPH_SEEDS[0])
    for attr in ("rects", "cells", "edges", "cost", "overlap", "ref"):
        np.testing.assert_array_equal(getattr(g2, attr), getattr(g, attr))
    assert strip_timing(g2.to_dict()) == strip_timing(g.to_dict())
    # a freshly loaded map gives the same graph too (nothing hidden in the Map object)
    g3 = graph.build_graph(maps.load_map(name), graph.config_for_map(m), GRAPH_SEEDS[0])
    assert strip_timing(g3.to_dict()) == strip_timing(g.to_dict())


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_different_seed_different_graph(name, built_graph):
    _, a = built_graph(name, GRAPH_SEEDS[0])
    _, b = built_graph(name, GRAPH_SEEDS[1])
    assert a.rects.shape != b.rects.shape or not np.array_equal(a.rects, b.rects)
    assert strip_timing(a.to_dict())["nodes"] != strip_timing(b.to_dict())["nodes"]


def test_numpy_integer_seed_is_accepted(built_graph):
    m, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    g2 = graph.build_graph(m, graph.config_for_map(m), np.int64(GRAPH_SEEDS[0]))
    np.testing.assert_array_equal(g2.rects, g.rects)


def test_to_dict_has_the_design_keys(built_graph):
    _, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    doc = g.to_dict()
    assert {"nodes", "edges", "params", "stopping"} <= set(doc)
    assert doc["nodes"][0].keys() >= {"id", "xmin", "ymin", "xmax", "ymax"}
    assert [n["id"] for n in doc["nodes"]] == list(range(g.n_nodes))
    assert doc["edges"][0].keys() >= {"u", "v", "cost", "overlap", "ref"}
    assert doc["params"].keys() >= {"pc", "alpha", "gamma", "seed"}
    assert doc["stopping"].keys() >= {"m_required", "samples", "failures_in_a_row", "wall_s"}


def test_networkx_view(built_graph):
    _, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    nxg = g.to_networkx()
    assert nxg.number_of_nodes() == g.n_nodes and nxg.number_of_edges() == len(g.edges)
    for (u, v), w in zip(g.edges, g.cost):
        assert nxg[int(u)][int(v)]["weight"] == w


def test_nodes_containing(built_graph):
    _, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    rng = np.random.default_rng(0)
    bx = boxes(g.rects)
    for x, y in rng.uniform(0, 40, size=(50, 2)):
        ids = set(g.nodes_containing(x, y).tolist())
        assert ids == set(np.flatnonzero(shapely.intersects(bx, shapely.Point(x, y))).tolist())


@pytest.mark.parametrize(
    "overrides",
    [
        dict(pc=1.0),
        dict(pc=0.0),
        dict(alpha=0.0),
        dict(alpha=1.0),
        dict(delta=0.0),
        dict(delta=-1.0),
        dict(delta=math.nan),
        dict(max_side=0.0),
        dict(gamma=-1.0),
        dict(clearance=-0.1),
        dict(min_side_cells=2),
        dict(max_samples=0),
        dict(max_side_frac=0.0),
        dict(no_such_setting=1),
    ],
)
def test_bad_config_values(overrides, builtin_map):
    m = builtin_map("four-obstacles")
    with pytest.raises(ConfigError):
        graph.build_graph(m, graph.config_for_map(m, **overrides), 0)


@pytest.mark.parametrize("field,value", [("pc", 1.0), ("alpha", 0.0), ("delta", 0.0), ("delta", -2.0)])
def test_bad_config_dataclass_is_rejected_by_build_graph(field, value, builtin_map):
    with pytest.raises(ConfigError):
        graph.build_graph(builtin_map("four-obstacles"), graph.GraphConfig(**{field: value}), 0)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True, None])
def test_bad_seed(seed, builtin_map):
    m = builtin_map("four-obstacles")
    with pytest.raises(ConfigError, match="seed"):
        graph.build_graph(m, graph.config_for_map(m), seed)


def test_bad_graph_defaults_in_map():
    doc = two_basins()
    doc["graph_defaults"] = {"delta": 0.5, "colour": "blue"}
    with pytest.raises(ConfigError, match="graph_defaults"):
        graph.config_for_map(maps.map_from_geojson(doc))


def test_graph_defaults_of_a_map_are_used_and_overridable():
    m = maps.map_from_geojson(two_basins())
    assert graph.config_for_map(m).delta == 0.5
    assert graph.config_for_map(m, delta=1.0, pc=None).delta == 1.0


def test_two_basins_graph_has_no_edge_across_the_wall():
    m = maps.map_from_geojson(two_basins())
    g = graph.build_graph(m, graph.config_for_map(m), 0)
    left = g.rects[:, 2] <= 9.0
    right = g.rects[:, 0] >= 11.0
    assert np.all(left | right) and left.any() and right.any()
    assert not np.any(left[g.edges[:, 0]] != left[g.edges[:, 1]])


def corridor(width: float) -> maps.Map:
    """A 20 m x 12 m arena whose free water is a corridor 4 m <= y <= 4 m + width."""
    return maps.map_from_geojson(
        collection(
            feature("workspace", [ring(0, 0, 20, 12)]),
            feature("obstacle", [ring(-1, -1, 21, 4)]),
            feature("obstacle", [ring(-1, 4 + width, 21, 13)]),
        )
    )


@contextmanager
def time_limit(seconds: int):
    """Fail instead of hanging (SIGALRM; main thread on POSIX)."""

    def stop(signum, frame):
        raise TimeoutError(f"did not finish within {seconds} s")

    old = signal.signal(signal.SIGALRM, stop)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def test_no_admissible_seed_square_is_an_error_not_a_hang():
    """With 1 m cells a 3 m corridor has one row of free cells: no 3 x 3 seed square fits anywhere."""
    m = corridor(3.0)
    with time_limit(20), pytest.raises(MapError, match="seed square of 3 x 3 cells"):
        graph.build_graph(m, graph.config_for_map(m, delta=1.0, min_side_cells=3), 0)
    g = graph.build_graph(m, graph.config_for_map(m, delta=1.0, min_side_cells=1), 0)  # one cell is fine
    assert g.n_nodes >= 1


def test_min_side_cells_bounds_the_node_sides_from_below():
    m = corridor(7.0)
    with time_limit(20):
        g = graph.build_graph(m, graph.config_for_map(m, delta=1.0, min_side_cells=3), 0)
    cells = g.cells
    assert g.n_nodes >= 1
    assert np.all(cells[:, 2] - cells[:, 0] >= 3) and np.all(cells[:, 3] - cells[:, 1] >= 3)
    bx = boxes(g.rects)
    assert not np.any(shapely.intersects(bx, m.obstacles))


# ---------------------------------------------------------------------------------------
# the node-generation steps


@pytest.mark.parametrize("name", BUILTIN_MAPS)
def test_node_generation_steps_are_the_graph(name, built_graph):
    """The public generator yields the graph's own nodes, in order, and its stopping statistics."""
    m, g = built_graph(name, GRAPH_SEEDS[0])
    steps = list(graph.node_generation(m, graph.config_for_map(m), GRAPH_SEEDS[0]))
    assert isinstance(steps[0], graph.GridReady) and isinstance(steps[-1], connectivity.RepairStats)
    (stopped,) = [s for s in steps if isinstance(s, graph.Stopped)]
    repaired = [s for s in steps if isinstance(s, connectivity.RepairNode)]
    assert steps.index(stopped) == len(steps) - len(repaired) - 2  # the repair phase follows the sampling
    assert steps[-1] == g.repair or steps[-1].nodes == g.repair.nodes == len(repaired)
    nodes = [s for s in steps if isinstance(s, graph.Expansion) and s.direction == 2]
    assert len(nodes) == g.n_sampled
    np.testing.assert_array_equal(np.array([s.rect for s in nodes + repaired]), g.rects)
    if g.repair.level == 1:
        np.testing.assert_array_equal(np.array([s.cells for s in nodes + repaired]), g.cells)
    samples = [s for s in steps if isinstance(s, graph.Sample)]
    outcome = [s.outcome for s in samples]
    stop = stopped.stopping
    assert outcome.count("success") == g.n_sampled
    assert outcome.count("success") + outcome.count("failure") == stop.samples == g.stopping.samples
    assert outcome.count("redraw") + outcome.count("no_seed") == stop.redraws
    assert samples[-1].failures_in_a_row == stop.failures_in_a_row == stop.m_required
    for k, s in enumerate(steps):  # every success: its seed square, then directions 1 and 2 on other axes
        if isinstance(s, graph.Sample) and s.outcome == "success":
            sq, e1, e2 = steps[k + 1 : k + 4]
            assert isinstance(sq, graph.SeedSquare) and (e1.direction, e2.direction) == (1, 2)
            assert e1.node == e2.node == sq.node and e1.axis != e2.axis
            i, j = s.cell
            assert sq.cells[0] <= i < sq.cells[2] and sq.cells[1] <= j < sq.cells[3]
            assert sq.cells[2] - sq.cells[0] == sq.cells[3] - sq.cells[1]  # a square (in cells)
            inside = [a <= b for a, b in zip(e1.cells[:2], sq.cells[:2])] + [
                a >= b for a, b in zip(e1.cells[2:], sq.cells[2:])
            ]
            assert all(inside)
            x, y = s.point
            assert sq.rect[0] <= x <= sq.rect[2] and sq.rect[1] <= y <= sq.rect[3]


def test_graph_records_read_as_fields_and_by_key(built_graph):
    _, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    assert g.params["gamma"] == g.params.config.gamma
    assert g.params["max_side_resolved"] == g.params.max_side_resolved
    assert g.stopping["samples"] == g.stopping.samples and g.grid["dx"] == g.grid.dx
    assert g.params.get("no such setting", 7) == 7
    with pytest.raises(KeyError):
        g.stopping["no such field"]
    doc = g.to_dict()
    assert doc["params"]["seed"] == GRAPH_SEEDS[0] and doc["params"]["pc"] == g.params.config.pc
    assert doc["grid"] == {
        "x0": g.grid.x0,
        "y0": g.grid.y0,
        "dx": g.grid.dx,
        "dy": g.grid.dy,
        "nx": g.grid.nx,
        "ny": g.grid.ny,
    }


def test_seed_sits_at_the_node_centre_on_average():
    """Expansion bias (issue 11): the sample's offset from its node's centre has zero mean.

    On an open square arena every direction is alike, so a sampler without a preferred side
    gives offsets whose mean is within a few standard errors of zero along x and y.  (The
    former expansion, which moved the -x / -y side to the cap before the + side, put the
    seed ~0.6 m on the + side of the centre here: a dozen standard errors.)
    """
    m = maps.map_from_geojson(
        collection(
            feature("workspace", [ring(0, 0, 30, 30)]), name="open", graph_defaults={"delta": 0.5, "max_side": 6.0}
        )
    )
    cfg = graph.config_for_map(m)
    offsets = []
    for seed in range(15):
        steps = graph.node_generation(m, cfg, seed)
        q = None
        for s in steps:
            if isinstance(s, graph.Sample) and s.outcome == "success":
                q = s.point
            elif isinstance(s, graph.Expansion) and s.direction == 2:
                offsets.append([q[0] - (s.rect[0] + s.rect[2]) / 2, q[1] - (s.rect[1] + s.rect[3]) / 2])
    off = np.array(offsets)
    assert len(off) > 300
    se = off.std(axis=0, ddof=1) / math.sqrt(len(off))
    assert np.all(np.abs(off.mean(axis=0)) < 3 * se), (off.mean(axis=0), se)
    # and the expansion does not simply shrink nodes: most reach the cap of 6 m along both axes
    sides = np.array([[r[2] - r[0], r[3] - r[1]] for r in graph.build_graph(m, cfg, 0).rects])
    assert np.mean(np.all(sides > 6.0 - 1e-9, axis=1)) > 0.5
