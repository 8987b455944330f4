"""Goal node, Dijkstra cost-to-go and next-node policy, routes and target frames (Sec. III.B).

The goal is a small axis-aligned square around the goal point (the paper replaces the
goal node by a square about 24 times smaller than the mean node of the route), joined
to every node it overlaps with eq. (14) costs.  Dijkstra from the goal over the
undirected overlap graph gives the cost-to-go of every node and the policy ``Po``: the
next node on a shortest path to the goal, for *every* node, so that a vessel knocked
into another rectangle simply continues from there (Sec. V.A.2).

Inside node ``n`` the MPC regulates towards the *target frame* of ``n``: origin at the
reference point ``ref = centre(n ∩ Po[n])`` (the goal point in the goal node), x axis
pointing to the next reference point along the policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra, shortest_path

from .errors import PlanningError
from .graph import NeighborhoodGraph, clearance_radius, edge_cost, overlap_pairs, rects_containing
from .maps import Map
from .passages import narrowest_gap

__all__ = ["Policy", "plan", "min_hop_nodes", "GOAL_AREA_RATIO"]

#: Two reference points closer than this (m) coincide: their transition has no direction.
_SAME_POINT = 1e-9

#: Mean route-node area divided by the goal-square area (paper Sec. V.A.1: "~24 times smaller").
GOAL_AREA_RATIO = 24.0


@dataclass
class Policy:
    """A goal, the policy towards it and the route from a start.

    Node ids ``0 .. n-1`` are the graph's rectangles; id ``n`` (:attr:`goal_id`) is the goal square.

    Attributes
    ----------
    rects : (n+1, 4) ndarray
        Node rectangles ``[xmin, ymin, xmax, ymax]`` in m; the last row is the goal square.
    goal : (2,) ndarray
        Goal point in m (world frame).
    start : (2,) ndarray
        Start point in m.
    next_node : (n+1,) int ndarray
        ``Po``: the next node towards the goal (the goal maps to itself; -1 where the goal
        cannot be reached).
    cost_to_go : (n+1,) ndarray
        Dijkstra distance to the goal node with eq. (14) edge costs (inf where unreachable).
    ref : (n+1, 2) ndarray
        Target-frame origin of every node in m: centre of its overlap with ``Po[n]``; the goal
        point for the goal node (nan where unreachable).
    heading : (n+1,) ndarray
        Target-frame heading of every node in rad (world frame, from the x axis): towards the
        next reference point.  Where the two references coincide (a goal square inside the last
        route node) and for the goal node: the heading of the route's last transition that had
        a direction (the arrival direction).
    route : list of int
        Node ids from the start node to the goal node.
    goal_side : float
        Side of the goal square in m.
    """

    rects: np.ndarray
    goal: np.ndarray
    start: np.ndarray
    next_node: np.ndarray
    cost_to_go: np.ndarray
    ref: np.ndarray
    heading: np.ndarray
    route: list[int]
    goal_side: float

    @property
    def goal_id(self) -> int:
        """Id of the goal node (the last row of :attr:`rects`)."""
        return len(self.rects) - 1

    def best_node_containing(self, x: float, y: float) -> int:
        """The node with the lowest cost-to-go whose rectangle contains a point.

        Parameters
        ----------
        x, y : float
            The point in m (world frame).

        Returns
        -------
        int
            Node id; -1 if no node containing the point reaches the goal.
        """
        inside = rects_containing(self.rects, x, y)
        if len(inside) == 0:
            return -1
        best = inside[np.argmin(self.cost_to_go[inside])]
        return int(best) if np.isfinite(self.cost_to_go[best]) else -1

    def route_from(self, node: int) -> list[int]:
        """The policy's route from a node to the goal node.

        Parameters
        ----------
        node : int
            Start node id (one that reaches the goal).

        Returns
        -------
        list of int
            Node ids from ``node`` to :attr:`goal_id`.
        """
        return _follow(self.next_node, int(node), self.goal_id)

    def route_refs(self) -> tuple[np.ndarray, np.ndarray]:
        """Reference points (k, 2) in m and headings (k,) in rad of the route's nodes."""
        ids = np.asarray(self.route)
        return self.ref[ids], self.heading[ids]

    def to_dict(self) -> dict[str, Any]:
        """The ``route.json`` document of the design."""
        g = self.rects[self.goal_id]
        refs, heads = self.route_refs()
        return {
            "start": [float(v) for v in self.start],
            "goal": [float(v) for v in self.goal],
            "goal_node": {
                "id": self.goal_id,
                "xmin": float(g[0]),
                "ymin": float(g[1]),
                "xmax": float(g[2]),
                "ymax": float(g[3]),
            },
            "goal_side": float(self.goal_side),
            "route": [int(i) for i in self.route],
            "refs": refs.tolist(),
            "headings": heads.tolist(),
            "cost_to_go": {str(i): float(c) for i, c in enumerate(self.cost_to_go) if np.isfinite(c)},
        }


def _goal_square(m: Map | None, goal: np.ndarray, side: float, footprint: float = 0.0) -> np.ndarray:
    """Goal square of the given side, or the largest smaller one that is obstacle-free (bisection).

    With a ``footprint`` radius (m), every point of the square keeps that distance from land
    and the workspace's edge, as the graph's rectangles do."""
    import shapely

    def free(h: float) -> bool:
        sq = shapely.box(goal[0] - h, goal[1] - h, goal[0] + h, goal[1] + h)
        if m is None:
            return True
        if footprint > 0:
            return bool(_clearance(m, sq) > footprint)
        return shapely.covered_by(sq, m.workspace) and not shapely.intersects(m.obstacles, sq)

    h = side / 2
    if not free(h):
        lo, hi = 0.0, h
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if free(mid) else (lo, mid)
        if lo <= 0.0:
            raise PlanningError(f"goal ({goal[0]:g}, {goal[1]:g}) has no obstacle-free square around it")
        h = lo
    return np.array([goal[0] - h, goal[1] - h, goal[0] + h, goal[1] + h])


def _clearance(m: Map, geom: Any) -> float:
    """Least distance in m from a geometry inside the workspace to land or the workspace's edge (0 if it leaves or meets them)."""
    if not shapely.covered_by(geom, m.workspace) or shapely.intersects(m.obstacles, geom):
        return 0.0
    d = float(shapely.distance(m.workspace.boundary, geom))
    if not m.obstacles.is_empty:
        d = min(d, float(shapely.distance(m.obstacles, geom)))
    return d


def _solve(graph: NeighborhoodGraph, goal_rect: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from the goal node: (cost_to_go, next_node) over n+1 nodes."""
    n = graph.n_nodes
    rects = np.vstack([graph.rects, goal_rect[None, :]])
    g_pairs = overlap_pairs(rects)
    g_pairs = g_pairs[g_pairs[:, 1] == n]  # edges to the goal square
    cost_g, _, _ = edge_cost(rects[g_pairs[:, 0]], rects[g_pairs[:, 1]], gamma)
    u = np.concatenate([graph.edges[:, 0], g_pairs[:, 0]]).astype(np.int64)
    v = np.concatenate([graph.edges[:, 1], g_pairs[:, 1]]).astype(np.int64)
    w = np.concatenate([graph.cost, cost_g])
    adj = csr_matrix((np.concatenate([w, w]), (np.concatenate([u, v]), np.concatenate([v, u]))), shape=(n + 1, n + 1))
    dist, pred = dijkstra(adj, directed=True, indices=n, return_predecessors=True)
    nxt = np.where(pred >= 0, pred, -1).astype(np.int64)
    nxt[n] = n
    return dist, nxt


def _follow(next_node: np.ndarray, start: int, goal_id: int) -> list[int]:
    route = [start]
    while route[-1] != goal_id:
        route.append(int(next_node[route[-1]]))
        if len(route) > len(next_node) + 1:  # pragma: no cover - a Dijkstra tree has no cycles
            raise RuntimeError("policy has a cycle")
    return route


def plan(
    graph: NeighborhoodGraph, start: Any, goal: Any, m: Map | None = None, goal_side: float | None = None
) -> Policy:
    """Goal node, Dijkstra policy and route from ``start`` to ``goal``.

    Parameters
    ----------
    graph : NeighborhoodGraph
        The sampled graph.
    start : (2,) array_like
        Start position ``[x, y]`` in m.
    goal : (2,) array_like
        Goal position ``[x, y]`` in m.
    m : Map, optional
        The map: checks that start and goal lie in free water and keeps the goal square
        obstacle-free.
    goal_side : float, optional
        Side of the goal square in m.  Default: the square whose area is the mean area of the
        route's nodes divided by :data:`GOAL_AREA_RATIO` (found by one refinement pass),
        reduced to the largest obstacle-free square if it meets land.

    Returns
    -------
    Policy

    Raises
    ------
    PlanningError
        Start or goal outside free water or not covered by any node, or the goal not
        reachable from the start: the message names the narrowest water passage on the
        best path and its width against the vessel's need.
    """
    start = np.asarray(start, dtype=float).reshape(2)
    goal = np.asarray(goal, dtype=float).reshape(2)
    footprint = float(graph.params.get("footprint_radius", 0.0) or 0.0)
    for label, p in (("start", start), ("goal", goal)):
        if not np.all(np.isfinite(p)):
            raise PlanningError(f"{label} {tuple(p)} is not a finite point")
        if m is not None:
            if not m.in_workspace(p[0], p[1]):
                raise PlanningError(f"{label} ({p[0]:g}, {p[1]:g}) is outside the workspace {m.bounds}")
            if m.in_obstacle(p[0], p[1]):
                raise PlanningError(f"{label} ({p[0]:g}, {p[1]:g}) is inside an obstacle")
            if footprint > 0 and (room := _clearance(m, shapely.Point(p[0], p[1]))) <= footprint:
                raise PlanningError(
                    f"{label} ({p[0]:g}, {p[1]:g}) is {room:.3g} m from land or the workspace's edge: the vessel's "
                    f"hull (footprint radius {footprint:.3g} m) does not fit there"
                )
    if graph.n_nodes == 0:
        raise PlanningError("the graph has no nodes")
    gamma = float(graph.params.get("gamma", 1.0))
    if len(graph.nodes_containing(*goal)) == 0:
        raise PlanningError(f"goal ({goal[0]:g}, {goal[1]:g}) is not covered by any rectangle of the graph")
    if goal_side is not None and not (math.isfinite(goal_side) and goal_side > 0):
        raise PlanningError(f"goal_side must be a positive number of metres, got {goal_side!r}")
    side = goal_side if goal_side is not None else math.sqrt(np.mean(graph.areas()) / GOAL_AREA_RATIO)
    passes = 1 if goal_side is not None else 2
    for p in range(passes):
        grect = _goal_square(m, goal, side, footprint)
        dist, nxt = _solve(graph, grect, gamma)
        rects = np.vstack([graph.rects, grect[None, :]])
        inside = rects_containing(rects, start[0], start[1])
        if len(inside) == 0:
            raise PlanningError(f"start ({start[0]:g}, {start[1]:g}) is not covered by any rectangle of the graph")
        s_node = int(inside[np.argmin(dist[inside])])
        if not np.isfinite(dist[s_node]):
            raise PlanningError(_unreachable(graph, m, start, goal))
        route = _follow(nxt, s_node, graph.n_nodes)
        if p + 1 < passes:
            body = [i for i in route if i != graph.n_nodes]
            if body:
                side = math.sqrt(np.mean(graph.areas()[body]) / GOAL_AREA_RATIO)
    ref, heading = _targets(rects, nxt, start, goal, route)
    return Policy(
        rects=rects,
        goal=goal,
        start=start,
        next_node=nxt,
        cost_to_go=dist,
        ref=ref,
        heading=heading,
        route=route,
        goal_side=float(grect[2] - grect[0]),
    )


def _unreachable(graph: NeighborhoodGraph, m: Map | None, start: np.ndarray, goal: np.ndarray) -> str:
    """Why the graph does not join start and goal: the water's narrowest gap against the vessel's need."""
    what = f"goal ({goal[0]:g}, {goal[1]:g}) is not reachable from start ({start[0]:g}, {start[1]:g})"
    cfg = graph.params.config
    need = 2 * clearance_radius(cfg, graph.params.delta_resolved)
    if m is None:
        return f"{what}: the graph does not join them (pass the map to name the narrowest water passage)"
    xmin, ymin, xmax, ymax = m.bounds
    res = max(min(graph.params.delta_resolved / 2, need / 4), max(xmax - xmin, ymax - ymin) / 1500)
    gap = narrowest_gap(m, start, goal, res)
    if gap.width_m == 0:
        water = getattr(m.free, "geoms", [m.free])
        if any(w.covers(shapely.Point(*start)) and w.covers(shapely.Point(*goal)) for w in water):
            return (
                f"{what}: no water passage at least {need:.3g} m wide joins start and goal; "
                f"the narrowest gap on the best path is narrower than {res:.3g} m"
            )
        return f"{what}: no water joins them (they lie in separate bodies of water)"
    at = f"the narrowest gap on the best path is {gap.width_m:.3g} m at ({gap.where[0]:.1f}, {gap.where[1]:.1f})"
    if gap.width_m < need:
        return f"{what}: no water passage at least {need:.3g} m wide joins start and goal; {at}"
    if not cfg.repair:
        return (
            f"{what}: the graph was built without the repair phase (repair=False) and does not join them, "
            f"although water at least {need:.3g} m wide does ({at}); build it with repair=True"
        )
    return f"{what}: the repair phase did not join them although water at least {need:.3g} m wide does ({at})"


def _targets(
    rects: np.ndarray, nxt: np.ndarray, start: np.ndarray, goal: np.ndarray, route: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """Reference point and target-frame heading of every node (nan where unreachable).

    A node's heading points from its reference to the next node's reference.  Where the two
    coincide (the goal square inside the last route node makes that node's reference the goal
    point) and at the goal node, the heading is that of the last transition before it that had a
    direction: along the route for the route's nodes (the arrival direction at the goal); for a
    node off the route, the direction from its rectangle's centre to its reference (the way a
    vessel knocked into it travels), else the goal node's heading.
    """
    n1 = len(rects)
    gid = n1 - 1
    ref = np.full((n1, 2), np.nan)
    ok = nxt >= 0
    ids = np.flatnonzero(ok)
    o_lo = np.maximum(rects[ids, :2], rects[nxt[ids], :2])
    o_hi = np.minimum(rects[ids, 2:], rects[nxt[ids], 2:])
    ref[ids] = (o_lo + o_hi) / 2
    ref[gid] = goal
    heading = np.full(n1, np.nan)
    d = ref[nxt[ids]] - ref[ids]
    heading[ids] = np.arctan2(d[:, 1], d[:, 0])
    degenerate = np.zeros(n1, dtype=bool)
    degenerate[ids] = np.hypot(d[:, 0], d[:, 1]) <= _SAME_POINT
    degenerate[gid] = True

    def direction(a: np.ndarray, b: np.ndarray) -> float | None:
        return math.atan2(b[1] - a[1], b[0] - a[0]) if math.hypot(*(b - a)) > _SAME_POINT else None

    # along the route: carry the last heading that had a direction (before the first one: from
    # the start point to the start node's reference, the way the vessel sets off)
    centre = (rects[:, :2] + rects[:, 2:]) / 2
    last = direction(start, ref[route[0]])
    on_route = set(route)
    for k in route:
        if degenerate[k]:
            heading[k] = last if last is not None else 0.0
        else:
            last = float(heading[k])
    for k in np.flatnonzero(degenerate):
        if k not in on_route:
            own = direction(centre[k], ref[k])
            heading[k] = own if own is not None else heading[gid]
    return ref, heading


def min_hop_nodes(graph: NeighborhoodGraph, policy: Policy) -> int:
    """Fewest nodes of any chain of overlapping nodes from the route's start node to the goal square.

    A lower bound on the length of any route on this graph: Dijkstra with eq. (14) costs picks
    the cheapest chain, which cannot have fewer nodes.

    Parameters
    ----------
    graph : NeighborhoodGraph
        The graph the policy was planned on.
    policy : Policy
        From :func:`plan` on ``graph``.

    Returns
    -------
    int
        Node count, the start node and the goal square included.
    """
    g_pairs = overlap_pairs(policy.rects)
    g_pairs = g_pairs[g_pairs[:, 1] == policy.goal_id]  # edges to the goal square
    u = np.concatenate([graph.edges[:, 0], g_pairs[:, 0]]).astype(np.int64)
    v = np.concatenate([graph.edges[:, 1], g_pairs[:, 1]]).astype(np.int64)
    n = len(policy.rects)
    adj = csr_matrix((np.ones(len(u)), (u, v)), shape=(n, n))
    hops = shortest_path(adj, directed=False, unweighted=True, indices=policy.route[0])[policy.goal_id]
    return int(hops) + 1  # finite: plan() only returns a route that reaches the goal
