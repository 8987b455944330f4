"""Goal square, Dijkstra cost-to-go and next-node policy, route and reference points."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
import shapely
from cases import GRAPH_SEEDS
from mapdocs import two_basins

from mpcgraph_lib import graph, maps, policy
from mpcgraph_lib.errors import PlanningError

# start and goal of the paper's scenarios, plus one more pair per map
MISSIONS = {
    "four-obstacles": [((3.0, 3.0), (37.0, 37.0)), ((37.0, 3.0), (3.0, 37.0))],
    "pearl-harbor": [((118.0, 12.0), (170.0, 100.0))],
}
CASES = [(name, seed, s, gl) for name, pairs in MISSIONS.items() for seed in GRAPH_SEEDS for s, gl in pairs]


@pytest.fixture(scope="module")
def planned(built_graph):
    cache = {}

    def get(name, seed, start, goal):
        key = (name, seed, start, goal)
        if key not in cache:
            m, g = built_graph(name, seed)
            cache[key] = (m, g, policy.plan(g, start, goal, m))
        return cache[key]

    return get


def rect_box(r) -> shapely.Polygon:
    return shapely.box(*r)


def overlap_area(a, b) -> float:
    return rect_box(a).intersection(rect_box(b)).area


def eq14(a, b, gamma: float) -> float:
    """Edge cost (14) from the two rectangles, computed with shapely."""
    inter = rect_box(a).intersection(rect_box(b))
    ref = np.array(inter.centroid.coords[0])
    ca, cb = np.array(rect_box(a).centroid.coords[0]), np.array(rect_box(b).centroid.coords[0])
    return float(np.linalg.norm(ca - ref) + np.linalg.norm(cb - ref) + gamma / inter.area)


def graph_with_goal(g: graph.NeighborhoodGraph, goal_rect: np.ndarray) -> nx.Graph:
    """The graph's networkx view plus the goal square, joined to every node it overlaps (positive area)."""
    G = g.to_networkx()
    gid = g.n_nodes
    G.add_node(gid)
    gamma = g.params["gamma"]
    for k, r in enumerate(g.rects):
        if overlap_area(r, goal_rect) > 0:
            G.add_edge(k, gid, weight=eq14(r, goal_rect, gamma))
    return G


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_cost_to_go_is_dijkstra_from_the_goal(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    assert p.rects.shape == (g.n_nodes + 1, 4)
    np.testing.assert_array_equal(p.rects[:-1], g.rects)
    G = graph_with_goal(g, p.rects[-1])
    assert G.degree(p.goal_id) >= 1
    dist = nx.single_source_dijkstra_path_length(G, p.goal_id)
    for k in range(g.n_nodes + 1):
        if k in dist:
            assert math.isclose(p.cost_to_go[k], dist[k], rel_tol=1e-9, abs_tol=1e-12), k
        else:
            assert p.cost_to_go[k] == math.inf, k
    assert p.cost_to_go[p.goal_id] == 0.0


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_next_node_lies_on_a_shortest_path(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    G = graph_with_goal(g, p.rects[-1])
    assert p.next_node[p.goal_id] == p.goal_id
    for k in range(g.n_nodes):
        nxt = int(p.next_node[k])
        if not np.isfinite(p.cost_to_go[k]):
            assert nxt == -1
            assert np.all(np.isnan(p.ref[k]))
            continue
        assert G.has_edge(k, nxt), (k, nxt)
        w = G[k][nxt]["weight"]
        assert math.isclose(p.cost_to_go[k], w + p.cost_to_go[nxt], rel_tol=1e-9), k
        assert p.cost_to_go[nxt] < p.cost_to_go[k]  # positive costs: strictly downhill, no cycles


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_route_follows_the_policy_from_the_best_start_node(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    pt = shapely.Point(*start)
    containing = [k for k in range(len(p.rects)) if rect_box(p.rects[k]).covers(pt)]
    assert containing
    best = min(containing, key=lambda k: p.cost_to_go[k])
    assert math.isclose(p.cost_to_go[p.route[0]], p.cost_to_go[best])
    assert p.route[0] in containing
    assert p.route[-1] == p.goal_id
    assert len(set(p.route)) == len(p.route)
    for a, b in zip(p.route, p.route[1:]):
        assert p.next_node[a] == b
        assert overlap_area(p.rects[a], p.rects[b]) > 0
    assert p.best_node_containing(*start) in containing
    assert p.cost_to_go[p.best_node_containing(*start)] == p.cost_to_go[best]
    np.testing.assert_array_equal(p.start, start)
    np.testing.assert_array_equal(p.goal, goal)


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_min_hop_nodes_is_the_fewest_node_chain_and_bounds_the_route(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    G = graph_with_goal(g, p.rects[-1])
    hops = policy.min_hop_nodes(g, p)
    assert hops == nx.shortest_path_length(G, p.route[0], p.goal_id) + 1
    assert 2 <= hops <= len(p.route)  # Dijkstra's cheapest route cannot have fewer nodes


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_refs_are_overlap_centres_inside_both_rectangles(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    for k in range(g.n_nodes):
        nxt = int(p.next_node[k])
        if nxt < 0:
            continue
        inter = rect_box(p.rects[k]).intersection(rect_box(p.rects[nxt]))
        np.testing.assert_allclose(p.ref[k], inter.centroid.coords[0], rtol=1e-12, atol=1e-12)
        pt = shapely.Point(*p.ref[k])
        assert rect_box(p.rects[k]).covers(pt) and rect_box(p.rects[nxt]).covers(pt)
        assert m.is_free(*p.ref[k])
    np.testing.assert_array_equal(p.ref[p.goal_id], goal)
    refs, heads = p.route_refs()
    np.testing.assert_array_equal(refs, p.ref[p.route])
    assert refs.shape == (len(p.route), 2) and heads.shape == (len(p.route),)


def arrival_heading(p: policy.Policy) -> float:
    """Direction of the route's last step between two distinct reference points (rad)."""
    refs = [p.start, *p.ref[p.route]]
    for a, b in zip(refs[-2::-1], refs[:0:-1]):
        if np.linalg.norm(b - a) > 1e-9:
            return math.atan2(b[1] - a[1], b[0] - a[0])
    raise AssertionError("the route never moves")


def same_angle(a: float, b: float) -> bool:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi) < 1e-9


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_headings_point_to_the_next_reference(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    for k in p.route[:-1]:
        d = p.ref[p.next_node[k]] - p.ref[k]
        if np.linalg.norm(d) > 1e-9:
            assert math.isclose(p.heading[k], math.atan2(d[1], d[0]), abs_tol=1e-12)
        else:  # coinciding references: the arrival direction, never the atan2(0, 0) = 0 of no step
            assert same_angle(p.heading[k], arrival_heading(p))
    assert same_angle(p.heading[p.goal_id], arrival_heading(p))
    assert np.all(np.isfinite(p.heading[np.isfinite(p.cost_to_go)]))


def test_the_arena_goal_square_lies_inside_the_last_route_node(planned):
    """The case of the goal-heading bug: the last route node's reference is the goal point.

    On the arena the goal square often lies inside the last route node; every such seed of
    0-19 is checked (at least three must exist, so the case stays covered).
    """
    inside = 0
    for seed in range(20):
        m, g, p = planned("four-obstacles", seed, (3.0, 3.0), (37.0, 37.0))
        last, gr = p.rects[p.route[-2]], p.rects[p.goal_id]
        if not (last[0] <= gr[0] and last[1] <= gr[1] and gr[2] <= last[2] and gr[3] <= last[3]):
            continue
        inside += 1
        np.testing.assert_array_equal(p.ref[p.route[-2]], p.goal)
        # the arrival direction (here not east: the old rule gave atan2(0, 0) = 0)
        assert same_angle(p.heading[p.goal_id], arrival_heading(p))
        assert not same_angle(p.heading[p.goal_id], 0.0)
        assert p.heading[p.route[-2]] == p.heading[p.goal_id]
    assert inside >= 3, inside


def rects_graph(rects) -> graph.NeighborhoodGraph:
    """A graph made of given rectangles (m), with eq. (14) edges (gamma = 1 m^3)."""
    rects = np.asarray(rects, dtype=float)
    pairs = graph.overlap_pairs(rects)
    cost, overlap, ref = graph.edge_cost(rects[pairs[:, 0]], rects[pairs[:, 1]], 1.0)
    return graph.NeighborhoodGraph(
        rects=rects,
        cells=np.zeros((len(rects), 4), dtype=np.int64),
        edges=pairs,
        cost=cost,
        overlap=overlap,
        ref=ref,
        grid={},
        params={"gamma": 1.0},
        stopping={},
    )


def rotate(points: np.ndarray, quarter_turns: int) -> np.ndarray:
    c, s = round(math.cos(quarter_turns * math.pi / 2)), round(math.sin(quarter_turns * math.pi / 2))
    return points @ np.array([[c, s], [-s, c]])


@pytest.mark.parametrize("turns", [0, 1, 2, 3])
def test_goal_inside_the_last_node_keeps_the_arrival_heading(turns):
    # an L-shaped corridor: east along A, then north along B to a goal inside B, rotated by
    # quarter turns (rectangles stay axis-aligned), so that the arrival heading is north, west,
    # south or east
    corners = np.array([[[0, 0], [10, 2]], [[8, 0], [10, 10]]], dtype=float)
    c = rotate(corners.reshape(-1, 2), turns).reshape(2, 2, 2)
    rects = np.column_stack([c.min(axis=1), c.max(axis=1)])
    start, goal = rotate(np.array([[1.0, 1.0], [9.0, 9.0]]), turns)
    p = policy.plan(rects_graph(rects), start, goal, goal_side=0.5)
    assert p.route == [0, 1, p.goal_id]
    north = math.pi / 2 + turns * math.pi / 2
    assert same_angle(p.heading[0], north)  # towards B's reference, the goal point
    assert same_angle(p.heading[1], north) and same_angle(p.heading[p.goal_id], north)


def test_goal_inside_the_start_node_heads_from_the_start():
    p = policy.plan(rects_graph([[0, 0, 10, 10]]), (1.0, 1.0), (1.0, 9.0), goal_side=0.5)
    assert p.route == [0, p.goal_id]
    assert same_angle(p.heading[0], math.pi / 2) and same_angle(p.heading[p.goal_id], math.pi / 2)


def test_a_node_off_the_route_whose_reference_is_the_goal_heads_from_its_centre():
    # C overlaps the goal square's node B around the goal; the route comes from A
    rects = [[0, 0, 10, 2], [8, 0, 10, 10], [8, 8, 20, 10]]
    p = policy.plan(rects_graph(rects), (1.0, 1.0), (9.0, 9.0), goal_side=0.5)
    assert 2 not in p.route
    np.testing.assert_allclose(p.ref[2], (9.0, 9.0))  # C ∩ goal square is the goal square
    assert same_angle(p.heading[2], math.pi)  # C's centre (14, 9) lies east of the goal


@pytest.mark.parametrize("name,seed,start,goal", CASES)
def test_goal_square_size_and_place(name, seed, start, goal, planned):
    m, g, p = planned(name, seed, start, goal)
    gr = p.rects[-1]
    side = p.goal_side
    np.testing.assert_allclose(gr, [goal[0] - side / 2, goal[1] - side / 2, goal[0] + side / 2, goal[1] + side / 2])
    box = rect_box(gr)
    assert m.workspace.covers(box) and not box.intersects(m.obstacles)
    # the refinement pass: the first route (goal square from the mean node area) sets the size ...
    side0 = math.sqrt(np.mean(g.areas()) / policy.GOAL_AREA_RATIO)
    first = policy.plan(g, start, goal, m, goal_side=side0)
    body = [k for k in first.route if k != first.goal_id]
    side1 = math.sqrt(np.mean(g.areas()[body]) / policy.GOAL_AREA_RATIO)
    # ... reduced only as far as needed to keep the square obstacle-free: either it has the
    # refined size, or it is the largest free square (1 % larger would meet land)
    assert side <= side1 * (1 + 1e-9)
    if side < side1 * (1 - 1e-9):
        h = 0.505 * side
        bigger = shapely.box(goal[0] - h, goal[1] - h, goal[0] + h, goal[1] + h)
        assert not m.workspace.covers(bigger) or bigger.intersects(m.obstacles)
    else:
        # the goal square is GOAL_AREA_RATIO times smaller than the route's nodes (within the
        # change of route that the refinement pass may cause)
        final_body = [k for k in p.route if k != p.goal_id]
        ratio = np.mean(g.areas()[final_body]) / (side * side)
        assert policy.GOAL_AREA_RATIO / 2 <= ratio <= policy.GOAL_AREA_RATIO * 2


def test_explicit_goal_side(built_graph):
    m, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    p = policy.plan(g, (3.0, 3.0), (37.0, 37.0), m, goal_side=0.3)
    assert math.isclose(p.goal_side, 0.3)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(PlanningError, match="goal_side"):
            policy.plan(g, (3.0, 3.0), (37.0, 37.0), m, goal_side=bad)


def test_route_json_document(planned):
    m, g, p = planned("four-obstacles", GRAPH_SEEDS[0], (3.0, 3.0), (37.0, 37.0))
    doc = p.to_dict()
    assert doc["start"] == [3.0, 3.0] and doc["goal"] == [37.0, 37.0]
    assert doc["goal_node"]["id"] == g.n_nodes
    assert {"id", "xmin", "ymin", "xmax", "ymax"} <= set(doc["goal_node"])
    assert doc["route"] == list(p.route)
    assert len(doc["refs"]) == len(doc["headings"]) == len(doc["route"])
    assert set(doc["cost_to_go"]) == {str(k) for k in range(len(p.rects)) if np.isfinite(p.cost_to_go[k])}


# ---------------------------------------------------------------------------------------
# planning errors


def obstacle_point(m: maps.Map) -> tuple[float, float]:
    pt = m.obstacles.geoms[0].representative_point()
    return (pt.x, pt.y)


def uncovered_free_point(m: maps.Map, g: graph.NeighborhoodGraph) -> tuple[float, float]:
    """A point of free water that no node covers (the sampler leaves slivers along the shores)."""
    rng = np.random.default_rng(0)
    xmin, ymin, xmax, ymax = m.bounds
    for x, y in rng.uniform([xmin, ymin], [xmax, ymax], size=(200_000, 2)):
        if m.is_free(x, y) and len(g.nodes_containing(x, y)) == 0:
            return (float(x), float(y))
    raise AssertionError("no uncovered free point found")


@pytest.mark.parametrize("which", ["start", "goal"])
def test_point_in_an_obstacle(which, built_graph):
    m, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    pts = {"start": (3.0, 3.0), "goal": (37.0, 37.0)}
    pts[which] = obstacle_point(m)
    with pytest.raises(PlanningError, match=f"{which} .* inside an obstacle"):
        policy.plan(g, pts["start"], pts["goal"], m)


@pytest.mark.parametrize("which", ["start", "goal"])
@pytest.mark.parametrize("point", [(-5.0, 3.0), (3.0, 41.0), (1e6, 1e6)])
def test_point_outside_the_workspace(which, point, built_graph):
    m, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    pts = {"start": (3.0, 3.0), "goal": (37.0, 37.0)}
    pts[which] = point
    with pytest.raises(PlanningError, match=f"{which} .* outside the workspace"):
        policy.plan(g, pts["start"], pts["goal"], m)


@pytest.mark.parametrize("which", ["start", "goal"])
def test_point_not_finite(which, built_graph):
    m, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    pts = {"start": (3.0, 3.0), "goal": (37.0, 37.0)}
    pts[which] = (math.nan, 1.0)
    with pytest.raises(PlanningError, match=f"{which} .* not a finite point"):
        policy.plan(g, pts["start"], pts["goal"], m)


@pytest.mark.parametrize("which", ["start", "goal"])
def test_point_not_covered_by_the_graph(which, built_graph):
    m, g = built_graph("pearl-harbor", GRAPH_SEEDS[0])
    pts = {"start": (118.0, 12.0), "goal": (170.0, 100.0)}
    pts[which] = uncovered_free_point(m, g)
    with pytest.raises(PlanningError, match=f"{which} .* not covered"):
        policy.plan(g, pts["start"], pts["goal"], m)


def test_goal_unreachable_in_two_basins():
    m = maps.map_from_geojson(two_basins())
    g = graph.build_graph(m, graph.config_for_map(m), 0)
    with pytest.raises(PlanningError, match="not reachable") as info:
        policy.plan(g, (3.0, 5.0), (17.0, 5.0), m)
    assert "(17, 5)" in str(info.value) and "(3, 5)" in str(info.value)
    # inside one basin the plan works, and the other basin is unreachable in the policy
    p = policy.plan(g, (3.0, 5.0), (7.0, 2.0), m)
    right = g.rects[:, 0] >= 11.0
    assert np.all(np.isinf(p.cost_to_go[:-1][right])) and np.all(p.next_node[:-1][right] == -1)
    assert np.all(np.isfinite(p.cost_to_go[:-1][~right]))


def test_plan_without_a_map_skips_the_free_water_checks(built_graph):
    m, g = built_graph("four-obstacles", GRAPH_SEEDS[0])
    with_map = policy.plan(g, (3.0, 3.0), (37.0, 37.0), m)
    without = policy.plan(g, (3.0, 3.0), (37.0, 37.0))
    assert without.route[0] == with_map.route[0] and without.route[-1] == with_map.route[-1]
