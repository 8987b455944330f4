"""The sparse neighborhood graph of axis-aligned rectangles (paper Sec. III.A, Fig. 2, eqs. 13-14).

Free water is sampled uniformly.  A sample in an obstacle (or outside the workspace)
is redrawn and not counted; a sample inside an existing node is a *failure*; any
other sample is a *success*: it resets the failure count and seeds a new node.  The
node starts as a square grown symmetrically around the sample (Fig. 2b) and is then
expanded in discrete steps along direction 1 and direction 2 (Fig. 2c), each side
moving outward while the rectangle stays obstacle-free, inside the workspace and no
longer than ``max_side``.  Sampling stops when the run of failures reaches

    m* = ceil( ln(1 - P_c) / ln(alpha) - 1 )                         (13)

i.e. when, with probability at least ``P_c``, the nodes cover at least a fraction
``alpha`` of the free space (Yang & LaValle 2004; uniform prior on the covered
fraction).

Rectangles live on a grid of cells of side ``delta`` (the expansion step): a cell is
*blocked* when its closed square leaves the workspace or meets an obstacle (after an
optional clearance), so every rectangle, being a union of free cells, is obstacle-free
by construction, and the obstacle test of a candidate strip is O(1) with a summed-area
table.  Two nodes are joined by an edge exactly when their overlap has positive area;
the cost is eq. (14)::

    cost = ||c_i - ref|| + ||c_j - ref|| + gamma / A

with ``c`` the node centres, ``ref`` the centre of the overlap and ``A`` its area.
Edges are found with a sort-and-sweep over the x intervals, about n log n.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import shapely

from .errors import ConfigError, MapError
from .maps import Map

__all__ = [
    "GraphConfig",
    "NeighborhoodGraph",
    "build_graph",
    "config_for_map",
    "required_failures",
    "overlap_pairs",
    "overlap_rect",
    "edge_cost",
    "rects_containing",
]


def required_failures(pc: float, alpha: float) -> int:
    """Run of successive failures that stops sampling, eq. (13).

    Parameters
    ----------
    pc : float
        Confidence P_c in (0, 1).
    alpha : float
        Coverage fraction alpha in (0, 1).

    Returns
    -------
    int
        ``m* = ceil(ln(1 - pc) / ln(alpha) - 1)`` (at least 1).
    """
    for nm, v in (("pc", pc), ("alpha", alpha)):
        if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
            raise ConfigError(f"{nm} must lie strictly between 0 and 1, got {v!r}")
    m = math.log(1.0 - pc) / math.log(alpha) - 1.0
    return max(1, math.ceil(m - 1e-9))


@dataclass(frozen=True)
class GraphConfig:
    """Settings of graph generation.

    Attributes
    ----------
    pc : float
        Confidence P_c of the stopping rule (13).
    alpha : float
        Coverage fraction alpha of the stopping rule (13).
    delta : float or None
        Expansion step and grid cell side in m; ``None``: 1 % of the longer workspace side.
    max_side : float or None
        Longest side a node may have, in m; ``None``: ``max_side_frac`` of the longer side.
    max_side_frac : float
        Used when ``max_side`` is ``None``.
    min_side_cells : int
        Side of the smallest admissible seed square, in cells (odd; 1 = one cell).
    gamma : float
        Weight of the reciprocal overlap area in the edge cost (14), in m^3.
    clearance : float
        Obstacles are inflated by this distance in m before rasterising.
    max_samples : int
        Hard cap on counted samples (guards maps where coverage cannot converge).
    """

    pc: float = 0.99
    alpha: float = 0.97
    delta: float | None = None
    max_side: float | None = None
    max_side_frac: float = 0.2
    min_side_cells: int = 1
    gamma: float = 1.0
    clearance: float = 0.0
    max_samples: int = 2_000_000

    def validate(self) -> None:
        """Raise :class:`ConfigError` for out-of-range settings."""
        required_failures(self.pc, self.alpha)
        for nm in ("delta", "max_side"):
            v = getattr(self, nm)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{nm} must be a positive number of metres, got {v!r}")
        if not 0 < self.max_side_frac <= 1:
            raise ConfigError(f"max_side_frac must lie in (0, 1], got {self.max_side_frac!r}")
        if not (isinstance(self.min_side_cells, int) and self.min_side_cells >= 1 and self.min_side_cells % 2 == 1):
            raise ConfigError(f"min_side_cells must be an odd positive integer, got {self.min_side_cells!r}")
        if not (math.isfinite(self.gamma) and self.gamma >= 0):
            raise ConfigError(f"gamma must be a non-negative number, got {self.gamma!r}")
        if not (math.isfinite(self.clearance) and self.clearance >= 0):
            raise ConfigError(f"clearance must be a non-negative number of metres, got {self.clearance!r}")
        if not (isinstance(self.max_samples, int) and self.max_samples > 0):
            raise ConfigError(f"max_samples must be a positive integer, got {self.max_samples!r}")


@dataclass
class NeighborhoodGraph:
    """Rectangular nodes and their overlap edges.

    Attributes
    ----------
    rects : (n, 4) ndarray
        Node rectangles ``[xmin, ymin, xmax, ymax]`` in m (world frame).
    cells : (n, 4) int ndarray
        The same rectangles as half-open cell ranges ``[i0, j0, i1, j1)`` on the grid.
    edges : (E, 2) int ndarray
        Node pairs ``(u, v)``, ``u < v``, whose overlap has positive area.
    cost : (E,) ndarray
        Edge costs of eq. (14) (m + m^3 / m^2).
    overlap : (E, 4) ndarray
        Overlap rectangles ``[xmin, ymin, xmax, ymax]`` in m.
    ref : (E, 2) ndarray
        Overlap centres (reference points) in m.
    grid : dict
        ``x0, y0, dx, dy, nx, ny``: grid origin and cell sides in m, cell counts.
    params : dict
        The :class:`GraphConfig` used, the resolved ``delta`` and ``max_side``, and the seed.
    stopping : dict
        ``m_required, samples, redraws, failures_in_a_row, stopped_by, wall_s``.
    map_name : str
        Name of the map it was built on.
    """

    rects: np.ndarray
    cells: np.ndarray
    edges: np.ndarray
    cost: np.ndarray
    overlap: np.ndarray
    ref: np.ndarray
    grid: dict[str, float]
    params: dict[str, Any]
    stopping: dict[str, Any]
    map_name: str = ""
    _adj: list[list[int]] | None = field(default=None, repr=False, compare=False)

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(len(self.rects))

    def centers(self) -> np.ndarray:
        """(n, 2) node centres (intersection of the diagonals) in m."""
        r = self.rects
        return np.column_stack([(r[:, 0] + r[:, 2]) / 2, (r[:, 1] + r[:, 3]) / 2])

    def areas(self) -> np.ndarray:
        """(n,) node areas in m^2."""
        r = self.rects
        return (r[:, 2] - r[:, 0]) * (r[:, 3] - r[:, 1])

    def nodes_containing(self, x: float, y: float) -> np.ndarray:
        """Ids of the nodes whose closed rectangle contains a point.

        Parameters
        ----------
        x, y : float
            The point in m (world frame).

        Returns
        -------
        int ndarray
            Node ids, ascending.
        """
        return rects_containing(self.rects, x, y)

    def to_dict(self) -> dict[str, Any]:
        """The ``graph.json`` document of the design."""
        return {
            "map": self.map_name,
            "nodes": [
                {"id": i, "xmin": float(a), "ymin": float(b), "xmax": float(c), "ymax": float(d)}
                for i, (a, b, c, d) in enumerate(self.rects)
            ],
            "edges": [
                {
                    "u": int(u),
                    "v": int(v),
                    "cost": float(w),
                    "overlap": [float(t) for t in o],
                    "ref": [float(t) for t in p],
                }
                for (u, v), w, o, p in zip(self.edges, self.cost, self.overlap, self.ref)
            ],
            "params": self.params,
            "grid": self.grid,
            "stopping": self.stopping,
        }

    def to_networkx(self) -> Any:
        """The graph as an undirected :class:`networkx.Graph` with ``weight`` = eq. (14) cost."""
        import networkx as nx

        g = nx.Graph()
        g.add_nodes_from(range(self.n_nodes))
        g.add_weighted_edges_from((int(u), int(v), float(w)) for (u, v), w in zip(self.edges, self.cost))
        return g


_TUNABLE = ("pc", "alpha", "delta", "max_side", "max_side_frac", "min_side_cells", "gamma", "clearance")


def config_for_map(m: Map, **overrides: Any) -> GraphConfig:
    """The graph settings for a map: defaults, then the map's ``graph_defaults``, then overrides.

    A map file may carry a top-level ``graph_defaults`` object (e.g. ``{"delta": 1.0,
    "max_side": 40.0}`` in m) with settings suited to its scale; ``None`` overrides are
    ignored, so command-line options can be passed straight through.

    Parameters
    ----------
    m : Map
        The map.
    **overrides
        Any :class:`GraphConfig` field.

    Returns
    -------
    GraphConfig
    """
    fields: dict[str, Any] = {}
    defaults = m.meta.get("graph_defaults", {})
    if not isinstance(defaults, dict) or not set(defaults) <= set(_TUNABLE):
        raise ConfigError(
            f"map {m.name!r}: graph_defaults must be an object with keys from {_TUNABLE}, got {defaults!r}"
        )
    fields.update(defaults)
    for k, v in overrides.items():
        if k not in GraphConfig.__dataclass_fields__:
            raise ConfigError(f"unknown graph setting {k!r}")
        if v is not None:
            fields[k] = v
    cfg = GraphConfig(**fields)
    cfg.validate()
    return cfg


def overlap_pairs(rects: np.ndarray) -> np.ndarray:
    """All index pairs ``(i, j)``, ``i < j``, of rectangles whose overlap has positive area.

    Sort-and-sweep over the x intervals: O(n log n + k) for k x-overlapping pairs.

    Parameters
    ----------
    rects : (n, 4) array
        ``[xmin, ymin, xmax, ymax]`` (any unit; integer cell ranges work exactly).

    Returns
    -------
    (k, 2) int ndarray, sorted lexicographically
    """
    rects = np.asarray(rects)
    n = len(rects)
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64)
    order = np.argsort(rects[:, 0], kind="stable")
    xs = rects[order, 0]
    # for each rectangle (in x order), the later ones whose xmin is strictly below its xmax
    stop = np.searchsorted(xs, rects[order, 2], side="left")
    out_i: list[np.ndarray] = []
    out_j: list[np.ndarray] = []
    for a in range(n):
        b = stop[a]
        if b <= a + 1:
            continue
        cand = order[a + 1 : b]
        i = order[a]
        ok = (np.minimum(rects[i, 2], rects[cand, 2]) > np.maximum(rects[i, 0], rects[cand, 0])) & (
            np.minimum(rects[i, 3], rects[cand, 3]) > np.maximum(rects[i, 1], rects[cand, 1])
        )
        if ok.any():
            js = cand[ok]
            out_i.append(np.full(len(js), i))
            out_j.append(js)
    if not out_i:
        return np.zeros((0, 2), dtype=np.int64)
    ii = np.concatenate(out_i)
    jj = np.concatenate(out_j)
    pairs = np.column_stack([np.minimum(ii, jj), np.maximum(ii, jj)]).astype(np.int64)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _rasterise(m: Map, nx: int, ny: int, x0: float, y0: float, dx: float, dy: float, clearance: float) -> np.ndarray:
    """Blocked-cell grid (nx, ny): True where the closed cell leaves the workspace or meets an obstacle."""
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    boxes = shapely.box(x0 + ii * dx, y0 + jj * dy, x0 + (ii + 1) * dx, y0 + (jj + 1) * dy)
    obst = m.obstacles.buffer(clearance) if clearance > 0 else m.obstacles
    blocked = ~shapely.covered_by(boxes, m.workspace)
    if not obst.is_empty:
        shapely.prepare(obst)
        blocked |= shapely.intersects(obst, boxes)
    return blocked


class _Grid:
    """Blocked cells with a summed-area table for O(1) emptiness tests of cell ranges."""

    def __init__(self, blocked: np.ndarray) -> None:
        self.blocked = blocked
        self.nx, self.ny = blocked.shape
        sat = np.zeros((self.nx + 1, self.ny + 1), dtype=np.int64)
        sat[1:, 1:] = np.cumsum(np.cumsum(blocked, axis=0), axis=1)
        self.sat = sat

    def free(self, i0: int, j0: int, i1: int, j1: int) -> bool:
        """Whether the half-open cell range [i0, i1) x [j0, j1) is inside the grid and unblocked."""
        if i0 < 0 or j0 < 0 or i1 > self.nx or j1 > self.ny:
            return False
        s = self.sat
        return s[i1, j1] - s[i0, j1] - s[i1, j0] + s[i0, j0] == 0

    def any_free_square(self, h: int) -> bool:
        """Whether some square of (2h+1) x (2h+1) cells lies inside the grid with no blocked cell."""
        w = 2 * h + 1
        if w > self.nx or w > self.ny:
            return False
        s = self.sat
        return bool(np.any(s[w:, w:] - s[:-w, w:] - s[w:, :-w] + s[:-w, :-w] == 0))


def _grow_square(g: _Grid, i: int, j: int, h0: int, hmax: int) -> tuple[int, int, int, int] | None:
    """Square of half-width h (cells) around cell (i, j), grown while free (Fig. 2b)."""
    if not g.free(i - h0, j - h0, i + h0 + 1, j + h0 + 1):
        return None
    h = h0
    while h < hmax and g.free(i - h - 1, j - h - 1, i + h + 2, j + h + 2):
        h += 1
    return (i - h, j - h, i + h + 1, j + h + 1)


def _expand(
    g: _Grid, c: tuple[int, int, int, int], first_axis: int, max_x: int, max_y: int
) -> tuple[int, int, int, int]:
    """Expand a rectangle side by side in one-cell steps along direction 1, then 2 (Fig. 2c)."""
    i0, j0, i1, j1 = c
    for axis in (first_axis, 1 - first_axis):
        if axis == 0:
            while i1 - i0 < max_x and g.free(i0 - 1, j0, i0, j1):
                i0 -= 1
            while i1 - i0 < max_x and g.free(i1, j0, i1 + 1, j1):
                i1 += 1
        else:
            while j1 - j0 < max_y and g.free(i0, j0 - 1, i1, j0):
                j0 -= 1
            while j1 - j0 < max_y and g.free(i0, j1, i1, j1 + 1):
                j1 += 1
    return i0, j0, i1, j1


def build_graph(m: Map, config: GraphConfig | None = None, seed: int = 0) -> NeighborhoodGraph:
    """Sample the sparse neighborhood graph of a map.

    Parameters
    ----------
    m : Map
        The map (workspace and obstacles in m).
    config : GraphConfig, optional
        Sampling, expansion and stopping settings; defaults reproduce the paper's node
        counts on the built-in maps (see ``docs/decisions.md``).
    seed : int, optional
        Seed of the sampler: the same map, config and seed give the identical graph.

    Returns
    -------
    NeighborhoodGraph

    Raises
    ------
    ConfigError
        Invalid settings or seed.
    """
    cfg = config or GraphConfig()
    cfg.validate()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    t_start = time.perf_counter()
    xmin, ymin, xmax, ymax = m.bounds
    W, H = xmax - xmin, ymax - ymin
    delta = cfg.delta if cfg.delta is not None else 0.01 * max(W, H)
    nx, ny = max(1, round(W / delta)), max(1, round(H / delta))
    if nx * ny > 25_000_000:
        raise ConfigError(f"delta = {delta!r} m gives {nx} x {ny} cells; choose a coarser expansion step")
    dx, dy = W / nx, H / ny
    max_side = cfg.max_side if cfg.max_side is not None else cfg.max_side_frac * max(W, H)
    max_x, max_y = max(1, int(max_side / dx + 1e-9)), max(1, int(max_side / dy + 1e-9))
    grid = _Grid(_rasterise(m, nx, ny, xmin, ymin, dx, dy, cfg.clearance))
    if grid.blocked.all():
        raise MapError(f"map {m.name!r}: no free cell at expansion step {delta:g} m (passages narrower than a cell?)")
    h0 = cfg.min_side_cells // 2
    if not grid.any_free_square(h0):  # no node could ever be seeded: sampling would never stop
        raise MapError(
            f"map {m.name!r}: no obstacle-free seed square of {cfg.min_side_cells} x "
            f"{cfg.min_side_cells} cells ({cfg.min_side_cells * dx:g} m) fits at expansion step {delta:g} m"
        )
    hmax = max(h0, (min(max_x, max_y) - 1) // 2)
    covered = np.zeros((nx, ny), dtype=bool)
    m_req = required_failures(cfg.pc, cfg.alpha)
    rng = np.random.default_rng(int(seed))
    cells: list[tuple[int, int, int, int]] = []
    fails = samples = redraws = 0
    stopped_by = "coverage"
    batch = 4096
    while fails < m_req:
        if samples >= cfg.max_samples:
            stopped_by = "max_samples"
            break
        u = rng.random((batch, 2))
        ci = np.minimum((u[:, 0] * nx).astype(np.int64), nx - 1)
        cj = np.minimum((u[:, 1] * ny).astype(np.int64), ny - 1)
        axes = rng.integers(0, 2, size=batch)
        for k in range(batch):
            i, j = int(ci[k]), int(cj[k])
            if grid.blocked[i, j]:
                redraws += 1  # in an obstacle or outside: redrawn, not counted
                continue
            samples += 1
            if covered[i, j]:
                fails += 1  # inside an existing node: a failure
                if fails >= m_req or samples >= cfg.max_samples:
                    break
                continue
            sq = _grow_square(grid, i, j, h0, hmax)
            if sq is None:  # no admissible seed square here
                redraws += 1
                samples -= 1
                continue
            fails = 0  # a success resets the run of failures
            c = _expand(grid, sq, int(axes[k]), max_x, max_y)
            cells.append(c)
            covered[c[0] : c[2], c[1] : c[3]] = True
            if samples >= cfg.max_samples:
                break
    cell_arr = np.array(cells, dtype=np.int64).reshape(-1, 4)
    rects = np.column_stack(
        [xmin + cell_arr[:, 0] * dx, ymin + cell_arr[:, 1] * dy, xmin + cell_arr[:, 2] * dx, ymin + cell_arr[:, 3] * dy]
    ).astype(float)
    pairs = overlap_pairs(cell_arr)
    edges, cost, overlap, ref = _edge_data(rects, pairs, cfg.gamma)
    params = asdict(cfg)
    params.update({"seed": int(seed), "delta_resolved": delta, "max_side_resolved": max_side})
    stopping = {
        "m_required": m_req,
        "samples": samples,
        "redraws": redraws,
        "failures_in_a_row": fails,
        "stopped_by": stopped_by,
        "wall_s": time.perf_counter() - t_start,
    }
    return NeighborhoodGraph(
        rects=rects,
        cells=cell_arr,
        edges=edges,
        cost=cost,
        overlap=overlap,
        ref=ref,
        grid={"x0": xmin, "y0": ymin, "dx": dx, "dy": dy, "nx": nx, "ny": ny},
        params=params,
        stopping=stopping,
        map_name=m.name,
    )


def rects_containing(rects: np.ndarray, x: float, y: float) -> np.ndarray:
    """Indices of the closed rectangles that contain a point.

    Parameters
    ----------
    rects : (n, 4) array
        Rectangles ``[xmin, ymin, xmax, ymax]`` in m.
    x, y : float
        The point in m.

    Returns
    -------
    int ndarray
        Indices, ascending.
    """
    r = rects
    return np.flatnonzero((r[:, 0] <= x) & (x <= r[:, 2]) & (r[:, 1] <= y) & (y <= r[:, 3]))


def overlap_rect(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection ``[xmin, ymin, xmax, ymax]`` of rectangles (broadcasts over leading axes).

    Parameters
    ----------
    a, b : (..., 4) arrays
        Rectangles ``[xmin, ymin, xmax, ymax]``.

    Returns
    -------
    (..., 4) ndarray
        The intersection; ``xmin >= xmax`` or ``ymin >= ymax`` where they do not overlap.
    """
    return np.concatenate([np.maximum(a[..., :2], b[..., :2]), np.minimum(a[..., 2:], b[..., 2:])], axis=-1)


def edge_cost(rect_i: np.ndarray, rect_j: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (14) for rectangle pairs: cost, overlap rectangle and reference point.

    Parameters
    ----------
    rect_i, rect_j : (..., 4) arrays
        Parent and child rectangles ``[xmin, ymin, xmax, ymax]`` in m.
    gamma : float
        Weight of the reciprocal overlap area (m^3).

    Returns
    -------
    cost : (...,) ndarray
        ``||c_i - ref|| + ||c_j - ref|| + gamma / A`` (inf where the overlap has no area).
    overlap : (..., 4) ndarray
        Overlap rectangle in m.
    ref : (..., 2) ndarray
        Overlap centre in m.
    """
    o = overlap_rect(rect_i, rect_j)
    area = np.clip(o[..., 2] - o[..., 0], 0, None) * np.clip(o[..., 3] - o[..., 1], 0, None)
    ref = np.stack([(o[..., 0] + o[..., 2]) / 2, (o[..., 1] + o[..., 3]) / 2], axis=-1)
    ci = np.stack([(rect_i[..., 0] + rect_i[..., 2]) / 2, (rect_i[..., 1] + rect_i[..., 3]) / 2], axis=-1)
    cj = np.stack([(rect_j[..., 0] + rect_j[..., 2]) / 2, (rect_j[..., 1] + rect_j[..., 3]) / 2], axis=-1)
    with np.errstate(divide="ignore"):
        cost = (
            np.linalg.norm(ci - ref, axis=-1)
            + np.linalg.norm(cj - ref, axis=-1)
            + np.where(area > 0, gamma / np.where(area > 0, area, 1.0), np.inf)
        )
    return cost, o, ref


def _edge_data(rects: np.ndarray, pairs: np.ndarray, gamma: float) -> tuple[np.ndarray, ...]:
    if len(pairs) == 0:
        return pairs, np.zeros(0), np.zeros((0, 4)), np.zeros((0, 2))
    cost, o, ref = edge_cost(rects[pairs[:, 0]], rects[pairs[:, 1]], gamma)
    return pairs, cost, o, ref
