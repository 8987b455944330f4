"""The sparse neighborhood graph of axis-aligned rectangles (paper Sec. III.A, Fig. 2, eqs. 13-14).

Free water is sampled uniformly.  A sample in an obstacle (or outside the workspace)
is redrawn and not counted; a sample inside an existing node is a *failure*; any
other sample is a *success*: it resets the failure count and seeds a new node.  The
node starts as a square grown symmetrically around the sample (Fig. 2b) and is then
expanded in discrete steps along direction 1 and direction 2 (Fig. 2c), the two sides
of a direction moving outward in turn (the first one chosen at random) while the
rectangle stays obstacle-free, inside the workspace and no longer than ``max_side``.  Sampling stops when the run of failures reaches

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

import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .cellgrid import (
    BYTES_PER_CELL,
    CellGrid,
    check_grid_size,
    expand_along,
    grow_square,
    overlap_pairs,
    rasterise,
)
from .connectivity import RepairNode, RepairStats, repair_steps
from .errors import ConfigError, MapError
from .graphconfig import (
    DerivedSettings,
    GraphConfig,
    GraphOverrides,
    clearance_radius,
    config_for_map,
    derived_settings,
    required_failures,
)
from .maps import Map

__all__ = [
    "GraphConfig",
    "GraphOverrides",
    "NeighborhoodGraph",
    "GraphGrid",
    "GraphParams",
    "StoppingStats",
    "ReadByKey",
    "GridReady",
    "Sample",
    "SeedSquare",
    "Expansion",
    "Stopped",
    "GenerationStep",
    "node_generation",
    "clearance_radius",
    "build_graph",
    "config_for_map",
    "derived_settings",
    "DerivedSettings",
    "required_failures",
    "overlap_pairs",
    "overlap_rect",
    "edge_cost",
    "rects_containing",
]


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
    grid : GraphGrid
        Grid origin and cell sides in m, cell counts.
    params : GraphParams
        The :class:`GraphConfig` used, the resolved ``delta`` and ``max_side``, and the seed.
    stopping : StoppingStats
        ``m_required, samples, redraws, failures_in_a_row, stopped_by, wall_s``.
    repair : RepairStats or None
        Summary of the repair phase (``None``: built without it); the nodes after the
        first ``n_nodes - repair.nodes`` are the repair phase's.
    map_name : str
        Name of the map it was built on.
    """

    rects: np.ndarray
    cells: np.ndarray
    edges: np.ndarray
    cost: np.ndarray
    overlap: np.ndarray
    ref: np.ndarray
    grid: GraphGrid
    params: GraphParams
    stopping: StoppingStats
    repair: RepairStats | None = None
    map_name: str = ""
    _adj: list[list[int]] | None = field(default=None, repr=False, compare=False)

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(len(self.rects))

    @property
    def n_sampled(self) -> int:
        """Number of nodes from the paper's sampling phase (the first ones; the rest are the repair's)."""
        return self.n_nodes - (self.repair.nodes if self.repair is not None else 0)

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
            "params": self.params.to_dict(),
            "grid": self.grid.to_dict(),
            "stopping": self.stopping.to_dict(),
            **({"repair": self.repair.to_dict()} if self.repair is not None else {}),
        }

    def to_networkx(self) -> Any:
        """The graph as an undirected :class:`networkx.Graph` with ``weight`` = eq. (14) cost."""
        import networkx as nx

        g = nx.Graph()
        g.add_nodes_from(range(self.n_nodes))
        g.add_weighted_edges_from((int(u), int(v), float(w)) for (u, v), w in zip(self.edges, self.cost))
        return g


class ReadByKey:
    """Dict-style reading (``obj["name"]``, ``obj.get("name")``) of a small result record."""

    def __getitem__(self, key: str) -> Any:
        if key.startswith("_"):
            raise KeyError(key)
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None

    def get(self, key: str, default: Any = None) -> Any:
        """The value of ``key``, or ``default`` when there is no such field.

        Parameters
        ----------
        key : str
            Field name.
        default : object, optional
            Returned for an unknown name.

        Returns
        -------
        object
        """
        try:
            return self[key]
        except KeyError:
            return default

    def to_dict(self) -> dict[str, Any]:
        """The record as a JSON-ready dictionary (the ``graph.json`` section)."""
        return asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True)
class GraphGrid(ReadByKey):
    """The cell grid the nodes live on (``graph.json`` ``grid``).

    Attributes
    ----------
    x0, y0 : float
        World position of the grid's lower-left corner in m.
    dx, dy : float
        Cell sides in m.
    nx, ny : int
        Cell counts along x and y.
    """

    x0: float
    y0: float
    dx: float
    dy: float
    nx: int
    ny: int

    def rect(self, c: tuple[int, int, int, int]) -> np.ndarray:
        """A cell range ``(i0, j0, i1, j1)`` as a rectangle ``[xmin, ymin, xmax, ymax]`` in m.

        Parameters
        ----------
        c : tuple of int
            Half-open cell range.

        Returns
        -------
        (4,) ndarray
        """
        return np.array(
            [self.x0 + c[0] * self.dx, self.y0 + c[1] * self.dy, self.x0 + c[2] * self.dx, self.y0 + c[3] * self.dy]
        )


@dataclass(frozen=True)
class GraphParams(ReadByKey):
    """The settings a graph was built with (``graph.json`` ``params``).

    Reading by key also finds the :class:`GraphConfig` fields (``params["gamma"]``).

    Attributes
    ----------
    config : GraphConfig
        The settings given.
    seed : int
        Seed of the sampler.
    delta_resolved : float
        Grid cell side (expansion step) in m.
    max_side_resolved : float
        Longest node side in m.
    """

    config: GraphConfig
    seed: int
    delta_resolved: float
    max_side_resolved: float

    def __getitem__(self, key: str) -> Any:
        if key in GraphConfig.__dataclass_fields__:
            return getattr(self.config, key)
        return super().__getitem__(key)

    def to_dict(self) -> dict[str, Any]:
        """The flat ``graph.json`` ``params`` object: the config fields, then the resolved values."""
        d = asdict(self.config)
        d.update(
            {"seed": self.seed, "delta_resolved": self.delta_resolved, "max_side_resolved": self.max_side_resolved}
        )
        return d


@dataclass(frozen=True)
class StoppingStats(ReadByKey):
    """How sampling ended (``graph.json`` ``stopping``).

    Attributes
    ----------
    m_required : int
        Run of failures that stops sampling, eq. (13).
    samples : int
        Counted samples (free water).
    redraws : int
        Samples redrawn (in an obstacle, outside, or where no seed square fits).
    failures_in_a_row : int
        The final run of failures.
    stopped_by : str
        ``"coverage"`` (eq. 13 met) or ``"max_samples"``.
    wall_s : float
        Wall time of the sampling in s.
    """

    m_required: int
    samples: int
    redraws: int
    failures_in_a_row: int
    stopped_by: str
    wall_s: float


@dataclass(frozen=True)
class GridReady:
    """First step of node generation: the grid is laid over the map.

    Attributes
    ----------
    grid : GraphGrid
        Origin, cell sides (m) and cell counts.
    cells : CellGrid
        Blocked cells and their summed-area table.
    delta : float
        Expansion step in m.
    max_side : float
        Longest node side in m.
    """

    grid: GraphGrid
    cells: CellGrid
    delta: float
    max_side: float


@dataclass(frozen=True)
class Sample:
    """One uniform sample q_rand and what became of it.

    Attributes
    ----------
    point : tuple of float
        q_rand ``(x, y)`` in m (world frame).
    cell : tuple of int
        The grid cell ``(i, j)`` it falls in.
    outcome : str
        ``"redraw"`` (obstacle or outside; not counted), ``"no_seed"`` (no admissible seed
        square; not counted), ``"failure"`` (inside an existing node) or ``"success"``.
    samples : int
        Counted samples so far, this one included.
    failures_in_a_row : int
        The current run of failures.
    """

    point: tuple[float, float]
    cell: tuple[int, int]
    outcome: str
    samples: int
    failures_in_a_row: int


@dataclass(frozen=True)
class SeedSquare:
    """The square node grown around a successful sample (Fig. 2b).

    Attributes
    ----------
    node : int
        Id the node will have.
    cells : tuple of int
        Half-open cell range ``(i0, j0, i1, j1)``.
    rect : (4,) ndarray
        ``[xmin, ymin, xmax, ymax]`` in m.
    """

    node: int
    cells: tuple[int, int, int, int]
    rect: np.ndarray


@dataclass(frozen=True)
class Expansion:
    """The node after its expansion along one direction (Fig. 2c).

    Attributes
    ----------
    node : int
        Node id.
    direction : int
        1 or 2, in the order of the paper's Fig. 2(c).
    axis : int
        0: along x, 1: along y.
    cells : tuple of int
        Half-open cell range after this expansion.
    rect : (4,) ndarray
        ``[xmin, ymin, xmax, ymax]`` in m after this expansion.
    """

    node: int
    direction: int
    axis: int
    cells: tuple[int, int, int, int]
    rect: np.ndarray


@dataclass(frozen=True)
class Stopped:
    """Last step of node generation: the stopping statistics.

    Attributes
    ----------
    stopping : StoppingStats
    """

    stopping: StoppingStats


GenerationStep = GridReady | Sample | SeedSquare | Expansion | Stopped | RepairNode | RepairStats


def check_graph_memory(
    nx: int, ny: int, cell_size: tuple[float, float], max_side: float, repair: bool, delta: float
) -> int:
    """Estimate the memory of graph building (and of the repair phase's first grid), refuse beyond what is left.

    Parameters
    ----------
    nx, ny : int
        Cells of the sampling grid.
    cell_size : (2,) tuple of float
        Cell sides in m.
    max_side : float
        Longest node side in m.
    repair : bool
        Whether the repair phase runs.
    delta : float
        The expansion step in m (named in the message).

    Returns
    -------
    int
        The estimate in bytes: :data:`BYTES_PER_CELL` a cell, plus
        :data:`~mpcgraph_lib.connectivity.REPAIR_BYTES_PER_CELL` a cell of the repair's first grid.

    Raises
    ------
    ConfigError
        A ``max_side`` the repair cannot start with
        (:func:`~mpcgraph_lib.connectivity.check_repair_size`), or an estimate above
        :func:`~mpcgraph_lib.resources.memory_available`.
    """
    from .connectivity import REPAIR_BYTES_PER_CELL, check_repair_size
    from .resources import memory_available

    n = nx * ny
    need = n * BYTES_PER_CELL
    if repair:
        k0 = check_repair_size(n, cell_size, max_side)
        need += n * k0 * k0 * REPAIR_BYTES_PER_CELL
    room = memory_available()
    if room is not None and need > room:
        raise ConfigError(
            f"delta = {delta!r} m gives {nx} x {ny} cells: building the graph{' and repairing it' if repair else ''} "
            f"needs about {need / 2**20:.0f} MiB, more than the {room / 2**20:.0f} MiB this process can still "
            "allocate (address-space limit or free memory); choose a coarser expansion step"
        )
    return need


def _lay_grid(m: Map, cfg: GraphConfig) -> GridReady:
    """The grid of a map for the settings, with the checks that sampling can ever stop."""
    xmin, ymin, xmax, ymax = m.bounds
    W, H = xmax - xmin, ymax - ymin
    delta = cfg.delta if cfg.delta is not None else 0.01 * max(W, H)
    nx, ny = check_grid_size(W, H, delta)
    dx, dy = W / nx, H / ny
    max_side = cfg.max_side if cfg.max_side is not None else cfg.max_side_frac * max(W, H)
    check_graph_memory(nx, ny, (dx, dy), max_side, cfg.repair, delta)
    cg = CellGrid(rasterise(m, nx, ny, xmin, ymin, dx, dy, cfg.clearance, cfg.footprint_radius))
    if cg.blocked.all():
        if cfg.footprint_radius > 0:
            raise MapError(
                f"map {m.name!r}: the vessel's hull (footprint radius {cfg.footprint_radius:.3g} m) fits in no cell "
                f"of the water at expansion step {delta:g} m: no place is that far from land and the workspace's edge"
            )
        raise MapError(f"map {m.name!r}: no free cell at expansion step {delta:g} m (passages narrower than a cell?)")
    if not cg.any_free_square(cfg.min_side_cells // 2):  # no node could ever be seeded: sampling would never stop
        raise MapError(
            f"map {m.name!r}: no obstacle-free seed square of {cfg.min_side_cells} x "
            f"{cfg.min_side_cells} cells ({cfg.min_side_cells * dx:g} m) fits at expansion step {delta:g} m"
        )
    return GridReady(GraphGrid(xmin, ymin, dx, dy, nx, ny), cg, delta, max_side)


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def node_generation(
    m: Map, config: GraphConfig | None = None, seed: int = 0, points: Sequence[Sequence[float]] = ()
) -> Iterator[GenerationStep]:
    """The steps of the paper's node generation (Sec. III.A, Fig. 2, eq. 13), one by one.

    Yields a :class:`GridReady` first, then for every draw a :class:`Sample`; a successful
    sample is followed by its :class:`SeedSquare` and two :class:`Expansion` steps
    (directions 1 and 2; the node is the rectangle of the second).  Sampling ends with
    :class:`Stopped`.  With ``config.repair``, the repair phase follows: a
    :class:`~mpcgraph_lib.connectivity.RepairNode` for every node it adds, then its
    :class:`~mpcgraph_lib.connectivity.RepairStats`.  :func:`build_graph` consumes exactly
    this sequence, so the nodes yielded are the nodes of ``build_graph(m, config, seed,
    points)``, in order.

    Parameters
    ----------
    m : Map
        The map (workspace and obstacles in m).
    config : GraphConfig, optional
        Sampling, expansion and stopping settings (default :class:`GraphConfig`).
    seed : int, optional
        Seed of the sampler.
    points : sequence of (x, y), optional
        Points in m (world frame) the repair phase covers with a node if none does (start
        and goal of a mission).

    Yields
    ------
    GridReady, Sample, SeedSquare, Expansion, Stopped, RepairNode or RepairStats

    Raises
    ------
    ConfigError
        Invalid settings or seed.
    MapError
        No free cell, or no admissible seed square anywhere.
    """
    cfg = config or GraphConfig()
    cfg.validate()
    seed = _check_seed(seed)
    t_start = time.perf_counter()
    ready = _lay_grid(m, cfg)
    yield ready
    gg, grid = ready.grid, ready.cells
    nx, ny = gg.nx, gg.ny
    max_cells = (max(1, int(ready.max_side / gg.dx + 1e-9)), max(1, int(ready.max_side / gg.dy + 1e-9)))
    h0 = cfg.min_side_cells // 2
    hmax = max(h0, (min(max_cells) - 1) // 2)
    W, H = nx * gg.dx, ny * gg.dy
    covered = np.zeros((nx, ny), dtype=bool)
    m_req = required_failures(cfg.pc, cfg.alpha)
    rng = np.random.default_rng(seed)
    nodes: list[tuple[int, int, int, int]] = []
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
        sides = rng.integers(0, 2, size=(batch, 2))
        for k in range(batch):
            i, j = int(ci[k]), int(cj[k])
            q = (gg.x0 + float(u[k, 0]) * W, gg.y0 + float(u[k, 1]) * H)
            if grid.blocked[i, j]:
                redraws += 1  # in an obstacle or outside: redrawn, not counted
                yield Sample(q, (i, j), "redraw", samples, fails)
                continue
            samples += 1
            if covered[i, j]:
                fails += 1  # inside an existing node: a failure
                yield Sample(q, (i, j), "failure", samples, fails)
                if fails >= m_req or samples >= cfg.max_samples:
                    break
                continue
            sq = grow_square(grid, i, j, h0, hmax)
            if sq is None:  # no admissible seed square here
                redraws += 1
                samples -= 1
                yield Sample(q, (i, j), "no_seed", samples, fails)
                continue
            fails = 0  # a success resets the run of failures
            yield Sample(q, (i, j), "success", samples, fails)
            yield SeedSquare(len(nodes), sq, gg.rect(sq))
            c = sq
            first = int(axes[k])
            for direction, axis in ((1, first), (2, 1 - first)):
                c = expand_along(grid, c, axis, max_cells[axis], int(sides[k, direction - 1]))
                yield Expansion(len(nodes), direction, axis, c, gg.rect(c))
            nodes.append(c)
            covered[c[0] : c[2], c[1] : c[3]] = True
            if samples >= cfg.max_samples:
                break
    yield Stopped(StoppingStats(m_req, samples, redraws, fails, stopped_by, time.perf_counter() - t_start))
    if cfg.repair:
        yield from repair_steps(
            m,
            nodes,
            grid.blocked,
            (gg.x0, gg.y0),
            (gg.dx, gg.dy),
            ready.max_side,
            clearance_radius(cfg, ready.delta),
            cfg.clearance,
            seed,
            points,
            footprint=cfg.footprint_radius,
        )


def build_graph(
    m: Map, config: GraphConfig | None = None, seed: int = 0, points: Sequence[Sequence[float]] = ()
) -> NeighborhoodGraph:
    """Sample the sparse neighborhood graph of a map, then (by default) repair its connectivity.

    Parameters
    ----------
    m : Map
        The map (workspace and obstacles in m).
    config : GraphConfig, optional
        Sampling, expansion, stopping and repair settings; defaults reproduce the paper's
        node counts on the built-in maps (see ``docs/decisions.md``).
    seed : int, optional
        Seed of the sampler: the same map, config, seed and points give the identical graph.
    points : sequence of (x, y), optional
        Points in m the repair phase makes sure lie in a node (a mission's start and goal).

    Returns
    -------
    NeighborhoodGraph

    Raises
    ------
    ConfigError
        Invalid settings or seed.
    MapError
        No free cell, or no admissible seed square anywhere.
    """
    cfg = config or GraphConfig()
    cells: list[tuple[int, int, int, int]] = []
    repaired: list[RepairNode] = []
    repair: RepairStats | None = None
    for step in node_generation(m, cfg, seed, points):
        if isinstance(step, GridReady):
            ready = step
        elif isinstance(step, Expansion) and step.direction == 2:
            cells.append(step.cells)
        elif isinstance(step, Stopped):
            stopping = step.stopping
        elif isinstance(step, RepairNode):
            repaired.append(step)
        elif isinstance(step, RepairStats):
            repair = step
    gg = ready.grid
    cell_arr = np.array(cells, dtype=np.int64).reshape(-1, 4)
    rects = np.column_stack(
        [
            gg.x0 + cell_arr[:, 0] * gg.dx,
            gg.y0 + cell_arr[:, 1] * gg.dy,
            gg.x0 + cell_arr[:, 2] * gg.dx,
            gg.y0 + cell_arr[:, 3] * gg.dy,
        ]
    ).astype(float)
    if repair is not None and repaired:  # every node's cells on the finest grid the repair used
        k = repair.level
        more = np.array([[v * (k // r.level) for v in r.cells] for r in repaired], dtype=np.int64)
        cell_arr = np.vstack([cell_arr * k, more])
        rects = np.vstack([rects, np.array([r.rect for r in repaired], dtype=float)])
        gg = GraphGrid(gg.x0, gg.y0, gg.dx / k, gg.dy / k, gg.nx * k, gg.ny * k)
    pairs = overlap_pairs(cell_arr)
    edges, cost, overlap, ref = _edge_data(rects, pairs, cfg.gamma)
    return NeighborhoodGraph(
        rects=rects,
        cells=cell_arr,
        edges=edges,
        cost=cost,
        overlap=overlap,
        ref=ref,
        grid=gg,
        params=GraphParams(cfg, int(seed), ready.delta, ready.max_side),
        stopping=stopping,
        repair=repair,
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
