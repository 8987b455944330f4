"""Connectivity of the graph: the repair phase after the paper's sampling, and the narrowest gap.

The stopping rule (13) bounds the uncovered area, not connectivity: sampling can stop
with two parts of one water body in different graph components (a narrow or diagonal
passage where the nodes only touch, or no node at all).  The *repair phase* runs after it
and makes the graph follow the water the vessel fits through:

* the vessel's clearance need is a radius ``r = vessel_width / 2 + clearance + footprint`` (m,
  the footprint being the hull's radius, 0 in the paper's setting); the *eroded
  water* is the free water shrunk by ``r``, and each of its connected parts is a body of
  water the vessel's centre can cross;
* within each part that holds the start or the goal (every part, for a graph without them;
  water the mission cannot reach is left as sampled, and the repair's arrays span only a
  window around the parts it joins, so its work is in proportion to them, not to the map),
  graph components are joined by a breadth-first search over the
  grid cells that are free and meet the part, from the largest component to the nearest
  cell of another one; along the path, new nodes are seeded as two-cell dominoes (each
  sharing a cell with the node before it, so that consecutive nodes overlap with positive
  area) and expanded as in the sampling phase;
* points that must be in a node (start and goal) and lie in no node are covered by a
  node seeded in their cell;
* where the grid is too coarse for a passage (a diagonal narrows whose cells touch only at
  corners), the grid is refined by 2, 4, ... up to the factor ``k`` at which every cell
  meeting the eroded water is free (``sqrt(2) delta / k < vessel_width / 2``), so a passage of
  the eroded water always becomes a chain of free cells.

:func:`~mpcgraph_lib.passages.narrowest_gap` measures the widest passage joining two points
(the bottleneck of the free water's distance to land): the width of each bridge made.
"""

from __future__ import annotations

import math
import time
from collections.abc import Generator, Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import shapely
from scipy import sparse
from scipy.sparse.csgraph import breadth_first_order, connected_components

from .cellgrid import RASTER_CHUNK_CELLS, CellBlocker, CellGrid, expand_along, grow_square, overlap_pairs
from .errors import ConfigError
from .maps import Map
from .passages import narrowest_gap
from .resources import memory_available

__all__ = [
    "RepairNode",
    "RepairStats",
    "eroded_water",
    "repair_steps",
    "MAX_REPAIR_CELLS",
    "REPAIR_BYTES_PER_CELL",
    "check_repair_size",
]

Cells = tuple[int, int, int, int]

#: Largest grid (cells) the refinement may use; a finer one is not tried.
MAX_REPAIR_CELLS = 16_000_000
#: Memory the repair phase takes per cell of the grid it works on, in bytes: the refined
#: blocked flags and each part's cell masks, node owners (8), the grid's summed-area table
#: (26) and the breadth-first search's cell graph.  Measured (docs/reliability.md): about 100
#: bytes a cell on a refined grid with bridges to build, 42 on one without.
REPAIR_BYTES_PER_CELL = 110


@dataclass(frozen=True)
class RepairNode:
    """A node added by the repair phase.

    Attributes
    ----------
    node : int
        Node id.
    cells : tuple of int
        Half-open cell range on the grid refined by ``level``.
    rect : (4,) ndarray
        ``[xmin, ymin, xmax, ymax]`` in m.
    level : int
        Refinement factor of the grid it was made on (1: the sampling grid).
    reason : str
        ``"bridge"`` (joins two components) or ``"cover"`` (covers a required point).
    """

    node: int
    cells: Cells
    rect: np.ndarray
    level: int
    reason: str


@dataclass(frozen=True)
class RepairStats:
    """Summary of the repair phase (``graph.json`` ``repair``).

    Attributes
    ----------
    nodes : int
        Nodes added.
    level : int
        Refinement factor of the grid the nodes' ``cells`` refer to (1: not refined).
    radius_m : float
        Clearance need r in m (vessel_width / 2 + clearance): water is eroded by it.
    components_before, components_after : int
        Graph components meeting the repaired parts of the eroded water (those holding the
        required points; every part without points), before and after.
    narrowest_passage_m : float or None
        Narrowest water (twice the least distance to land, m) along the bridges made;
        ``None`` if none was needed.
    unresolved : int
        Parts of the eroded water still split over several components (0 when the phase
        succeeded), plus required points left uncovered.
    wall_s : float
        Wall time in s.
    """

    nodes: int
    level: int
    radius_m: float
    components_before: int
    components_after: int
    narrowest_passage_m: float | None
    unresolved: int
    wall_s: float

    def to_dict(self) -> dict[str, Any]:
        """The record as a JSON-ready dictionary."""
        return asdict(self)


def eroded_water(m: Map, radius: float) -> list[Any]:
    """The connected parts of the free water shrunk by a clearance radius.

    Parameters
    ----------
    m : Map
        The map.
    radius : float
        Erosion radius in m (distance a point must keep from land and the workspace edge).

    Returns
    -------
    list of shapely Polygon
        One polygon per part the vessel's centre can cross, largest first.
    """
    e = m.free.buffer(-radius) if radius > 0 else m.free
    parts = [p for p in getattr(e, "geoms", [e]) if not p.is_empty and p.area > 0]
    return sorted(parts, key=lambda p: -p.area)


def _boxes(x0: float, y0: float, d: tuple[float, float], ii: np.ndarray, jj: np.ndarray) -> np.ndarray:
    return shapely.box(x0 + ii * d[0], y0 + jj * d[1], x0 + (ii + 1) * d[0], y0 + (jj + 1) * d[1])


def _sub_cells(bi: np.ndarray, bj: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k x k fine cells of coarse cells (bi, bj)."""
    oi, oj = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    return (bi[:, None] * k + oi.ravel()[None, :]).ravel(), (bj[:, None] * k + oj.ravel()[None, :]).ravel()


def _cells_meeting(
    part: Any, x0: float, y0: float, d: tuple[float, float], shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """The grid cells whose closed square meets a polygon, and which of them it contains.

    Only the cells of the polygon's bounding box (and one around it) are looked at, in chunks
    of :data:`~mpcgraph_lib.cellgrid.RASTER_CHUNK_CELLS` with the polygon prepared: memory
    stays bounded (a tree of every cell's square took about 470 bytes a cell) and the work is
    in proportion to the polygon's extent.

    Parameters
    ----------
    part : shapely Polygon
        The polygon (m).
    x0, y0 : float
        Grid origin in m.
    d : (2,) tuple of float
        Cell sides in m.
    shape : (2,) tuple of int
        Grid size ``(nx, ny)``.

    Returns
    -------
    touch : ndarray of int64
        Flat ids ``i * ny + j`` of the cells meeting ``part``, ascending.
    inside : ndarray of bool
        For each of them, whether ``part`` contains the cell.
    """
    nx, ny = shape
    shapely.prepare(part)
    bx0, by0, bx1, by1 = part.bounds
    i0, i1 = max(0, math.floor((bx0 - x0) / d[0]) - 1), min(nx, math.ceil((bx1 - x0) / d[0]) + 1)
    j0, j1 = max(0, math.floor((by0 - y0) / d[1]) - 1), min(ny, math.ceil((by1 - y0) / d[1]) + 1)
    touch, inside = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=bool)]
    if i1 <= i0 or j1 <= j0:
        return touch[0], inside[0]
    rows = max(1, RASTER_CHUNK_CELLS // (j1 - j0))
    jj_row = np.arange(j0, j1, dtype=np.int64)
    for a in range(i0, i1, rows):
        ii = np.repeat(np.arange(a, min(a + rows, i1), dtype=np.int64), len(jj_row))
        jj = np.tile(jj_row, min(a + rows, i1) - a)
        b = _boxes(x0, y0, d, ii, jj)
        hit = shapely.intersects(part, b)
        touch.append(ii[hit] * ny + jj[hit])
        inside.append(shapely.contains(part, b[hit]))
    return np.concatenate(touch), np.concatenate(inside)


def _parts_holding(parts: list[Any], pts: list[np.ndarray]) -> list[Any]:
    """The parts of the eroded water a mission can use, in their order: each part holding a
    required point, and for a point in none (nearer land than the clearance need) the part
    nearest to it.  Water the mission cannot reach from its start or its goal is left as
    sampled.  Without points: every part (a graph of all the water)."""
    if not pts or not parts:
        return parts
    keep: set[int] = set()
    for p in pts:
        q = shapely.Point(*p)
        hold = {i for i, part in enumerate(parts) if part.contains(q)}
        keep |= hold or {min(range(len(parts)), key=lambda i: parts[i].distance(q))}
    return [parts[i] for i in sorted(keep)]


class _Water:
    """The sampling grid against the eroded water: which cells meet which part, at any refinement.

    The work is done in a *window* of the sampling grid, the cell range ``(i0, j0, i1, j1)``
    of the cells meeting the parts, widened by ``pad`` cells (a node grown from a cell meeting
    a part never reaches its edge): every array of the repair is the window's size, not the
    grid's.
    """

    def __init__(
        self,
        m: Map,
        origin: tuple[float, float],
        d: tuple[float, float],
        blocked: np.ndarray,
        parts: list[Any],
        clearance: float,
        footprint: float = 0.0,
        pad: int = 0,
    ):
        self.m, self.parts, self.blocked = m, parts, blocked
        self.x0, self.y0 = origin
        self.d = d
        self.blocks = CellBlocker(m, clearance, footprint)  # the sampling grid's own test
        nx, self.ny = blocked.shape
        self.touch, self.inside = [], []  # per part: flat base-cell ids (i * ny + j) meeting it; contained
        for p in parts:
            touch, inside = _cells_meeting(p, self.x0, self.y0, d, blocked.shape)
            self.touch.append(touch)
            self.inside.append(inside)
        ti, tj = self.ij(np.concatenate([np.zeros(0, dtype=np.int64), *self.touch]))
        if len(ti) == 0:
            self.window: Cells = (0, 0, nx, self.ny)
        else:
            lo_i, lo_j = max(0, int(ti.min()) - pad), max(0, int(tj.min()) - pad)
            self.window = (lo_i, lo_j, min(nx, int(ti.max()) + 1 + pad), min(self.ny, int(tj.max()) + 1 + pad))
        self.cells = (self.window[2] - self.window[0]) * (self.window[3] - self.window[1])

    def ij(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell indices ``(i, j)`` of flat base-cell ids."""
        return np.divmod(flat, self.ny)

    def level(self, k: int) -> tuple[np.ndarray, list[tuple[Cells, np.ndarray]]]:
        """Blocked cells of the window and, per part, the cells meeting it, on the grid refined by k.

        Only coarse cells that meet a part are looked at finely: a path of the repair runs
        through cells meeting the eroded water, so the rest may stay coarse.  A part's cells
        are a mask over its own window (cell range in the work window's fine cells) of the
        cells meeting it, so that the work on a part is in proportion to its extent.
        """
        nx, ny = self.blocked.shape
        w0, w1, w2, w3 = self.window
        oi, oj = w0 * k, w1 * k  # the work window's first fine cell on the refined grid
        blocked = np.repeat(np.repeat(self.blocked[w0:w2, w1:w3], k, axis=0), k, axis=1)
        fd = (self.d[0] / k, self.d[1] / k)
        meets = []
        look = np.zeros(nx * ny, dtype=bool)
        for touch, inside in zip(self.touch, self.inside):
            ti, tj = self.ij(touch)
            if len(touch) == 0:
                meets.append(((0, 0, 0, 0), np.zeros((0, 0), dtype=bool)))
                continue
            i0, j0 = int(ti.min()) * k, int(tj.min()) * k
            win = (i0 - oi, j0 - oj, (int(ti.max()) + 1) * k - oi, (int(tj.max()) + 1) * k - oj)
            mask = np.zeros((win[2] - win[0], win[3] - win[1]), dtype=bool)
            fi, fj = _sub_cells(ti[inside], tj[inside], k)
            mask[fi - i0, fj - j0] = True
            if k == 1:
                mask[ti - i0, tj - j0] = True
            else:
                mixed = touch[~inside]
                fi, fj = _sub_cells(*self.ij(mixed), k)
                hit = shapely.STRtree(_boxes(self.x0, self.y0, fd, fi, fj)).query(
                    self.parts[len(meets)], predicate="intersects"
                )
                mask[fi[hit] - i0, fj[hit] - j0] = True
            meets.append((win, mask))
            look[touch] = True
        if k > 1:
            cand = np.flatnonzero(look & self.blocked.ravel())
            fi, fj = _sub_cells(*self.ij(cand), k)
            blocked[fi - oi, fj - oj] = self.blocks(_boxes(self.x0, self.y0, fd, fi, fj))
        return blocked, meets


class _Nodes:
    """Node cell ranges on the current grid with their component labels, kept up to date."""

    def __init__(self, cells: list[Cells]) -> None:
        self.arr = np.array(cells, dtype=np.int64).reshape(-1, 4)
        n = len(self.arr)
        pairs = overlap_pairs(self.arr)
        adj = sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        self.labels = connected_components(adj, directed=False)[1] if n else np.zeros(0, dtype=np.int64)

        self._node_at: np.ndarray | None = None  # per cell: the last node covering it, -1: none

    def refine(self, factor: int) -> None:
        self.arr = self.arr * factor
        self._node_at = None

    def crop(self, window: Cells) -> None:
        """Cell ranges relative to a window of the grid, clipped to it (a node outside is empty
        there); the component labels stay those of the whole graph."""
        i0, j0, i1, j1 = window
        self.arr = np.clip(self.arr - np.array([i0, j0, i0, j0]), 0, np.array([i1 - i0, j1 - j0] * 2))
        self._node_at = None

    def add(self, c: Cells) -> None:
        a = self.arr
        ov = (np.minimum(a[:, 2], c[2]) > np.maximum(a[:, 0], c[0])) & (
            np.minimum(a[:, 3], c[3]) > np.maximum(a[:, 1], c[1])
        )
        new = int(self.labels.max()) + 1 if len(self.labels) else 0
        self.labels[np.isin(self.labels, self.labels[ov])] = new
        self.arr = np.vstack([a, np.array(c, dtype=np.int64)[None, :]])
        self.labels = np.append(self.labels, new)
        if self._node_at is not None:
            self._node_at[c[0] : c[2], c[1] : c[3]] = len(self.arr) - 1

    def owner(self, shape: tuple[int, int], window: Cells | None = None) -> np.ndarray:
        """Per cell the component label of the nodes covering it (-1: none), in a window.

        Nodes that share a cell overlap with positive area, so they have one label: the label
        of the last node laid over a cell is the cell's.  Which node that is, is kept from call
        to call (a new node is laid over it), so a call costs one array lookup over the window
        (default the whole grid), not a pass over every node (the repair asks after every bridge).
        """
        if self._node_at is None or self._node_at.shape != tuple(shape):
            self._node_at = np.full(shape, -1, dtype=np.int64)
            for n, c in enumerate(self.arr):
                self._node_at[c[0] : c[2], c[1] : c[3]] = n
        at = self._node_at if window is None else self._node_at[window[0] : window[2], window[1] : window[3]]
        return np.append(self.labels, -1)[at]


class _PathSearch:
    """Shortest 4-connected paths over the admissible cells of one part at one level.

    The cell graph is built once; each search adds only its sources (the repair asks again
    after every bridge, with the same admissible cells).
    """

    def __init__(self, adm: np.ndarray) -> None:
        self.adm = adm
        self.idx = np.full(adm.shape, -1, dtype=np.int64)
        self.ai, self.aj = np.nonzero(adm)
        self.n = len(self.ai)
        self.idx[self.ai, self.aj] = np.arange(self.n)
        rows, cols = [], []
        for a, b in ((self.idx[:-1, :], self.idx[1:, :]), (self.idx[:, :-1], self.idx[:, 1:])):
            ok = (a >= 0) & (b >= 0)
            rows.append(a[ok])
            cols.append(b[ok])
        self.rows, self.cols = np.concatenate(rows), np.concatenate(cols)

    def path(self, sources: np.ndarray, targets: np.ndarray) -> list[tuple[int, int]] | None:
        """Shortest path of admissible cells from any source to the nearest target, or ``None``."""
        n = self.n
        src = self.idx[sources & self.adm]
        r = np.concatenate([self.rows, np.full(len(src), n)])
        c = np.concatenate([self.cols, src])
        g = sparse.coo_matrix((np.ones(len(r)), (r, c)), shape=(n + 1, n + 1)).tocsr()
        order, pred = breadth_first_order(g, n, directed=False, return_predecessors=True)
        is_target = np.zeros(n + 1, dtype=bool)
        is_target[self.idx[targets & self.adm]] = True
        hit = order[is_target[order]]
        if len(hit) == 0:
            return None
        path = []
        v = int(hit[0])
        while v != n:
            path.append((int(self.ai[v]), int(self.aj[v])))
            v = int(pred[v])
        return path[::-1]


def _grow(g: CellGrid, c: Cells, rng: np.random.Generator, max_cells: tuple[int, int]) -> Cells:
    first = int(rng.integers(0, 2))
    for axis in (first, 1 - first):
        c = expand_along(g, c, axis, max_cells[axis], int(rng.integers(0, 2)))
    return c


def _bridge(
    path: list[tuple[int, int]], g: CellGrid, rng: np.random.Generator, max_cells: tuple[int, int]
) -> list[Cells]:
    """Nodes along a path of cells, each sharing a cell with the one before (positive overlap)."""
    out: list[Cells] = []
    t = 1
    L = len(path) - 1
    while t <= L:
        (a, b), (c, d) = path[t - 1], path[t]
        node = _grow(g, (min(a, c), min(b, d), max(a, c) + 1, max(b, d) + 1), rng, max_cells)
        out.append(node)
        while t <= L and node[0] <= path[t][0] < node[2] and node[1] <= path[t][1] < node[3]:
            t += 1
    return out


def _passage_width(
    m: Map, path: list[tuple[int, int]], origin: tuple[float, float], d: tuple[float, float], radius: float
) -> float:
    """Narrowest water width (m) between the ends of a bridge path, measured in a window around it."""
    xy = np.array([[origin[0] + (i + 0.5) * d[0], origin[1] + (j + 0.5) * d[1]] for i, j in path])
    pad = 4 * max(d) + 2 * radius
    lo, hi = xy.min(axis=0) - pad, xy.max(axis=0) + pad
    res = max(min(d) / 4, float(np.max(hi - lo)) / 400)
    return narrowest_gap(m, xy[0], xy[-1], res, window=(lo[0], lo[1], hi[0], hi[1])).width_m


def _repair_node(
    n: int, c: Cells, off: tuple[int, int], origin: tuple[float, float], d: tuple[float, float], k: int, why: str
) -> RepairNode:
    """A new node, its cells given in the work window (first cell ``off`` of the refined grid)."""
    g = (c[0] + off[0], c[1] + off[1], c[2] + off[0], c[3] + off[1])
    x0, y0 = origin
    return RepairNode(n, g, np.array([x0 + g[0] * d[0], y0 + g[1] * d[1], x0 + g[2] * d[0], y0 + g[3] * d[1]]), k, why)


def _split(nodes: _Nodes, shape: tuple[int, int], meets: list[tuple[Cells, np.ndarray]], free: np.ndarray) -> int:
    """Number of graph components meeting the eroded water (cells that are free and meet a part)."""
    labs: set[int] = set()
    for (i0, j0, i1, j1), mk in meets:
        own = nodes.owner(shape, (i0, j0, i1, j1))
        labs |= set(np.unique(own[mk & free[i0:i1, j0:j1] & (own >= 0)]).tolist())
    return len(labs)


def repair_steps(
    m: Map,
    cells: list[Cells],
    blocked: np.ndarray,
    origin: tuple[float, float],
    cell_size: tuple[float, float],
    max_side: float,
    radius: float,
    clearance: float,
    seed: int,
    points: Sequence[Sequence[float]] = (),
    footprint: float = 0.0,
) -> Iterator[RepairNode | RepairStats]:
    """The repair phase: join the components of each part of the eroded water, cover points.

    Parameters
    ----------
    m : Map
        The map.
    cells : list of tuple of int
        The sampled nodes as cell ranges on the sampling grid (not modified).
    blocked : (nx, ny) bool ndarray
        Blocked cells of the sampling grid.
    origin : (2,) tuple of float
        Grid origin ``(x0, y0)`` in m.
    cell_size : (2,) tuple of float
        Cell sides ``(dx, dy)`` of the sampling grid in m.
    max_side : float
        Longest node side in m.
    radius : float
        Clearance need r in m (vessel_width / 2 + clearance + footprint); must exceed
        ``clearance + footprint``.
    clearance : float
        Obstacle inflation of the rasterisation in m.
    seed : int
        Seed of the expansion sides of the new nodes.
    points : sequence of (x, y), optional
        Points in m that must lie in a node (start and goal).
    footprint : float, optional
        The vessel's footprint radius in m the sampling grid was rasterised with
        (:class:`~mpcgraph_lib.cellgrid.CellBlocker`); refined grids block cells by the same test.

    Yields
    ------
    RepairNode
        Every node added; its ``cells`` refer to the grid refined by its ``level``.
    RepairStats
        Last: the summary.  ``level`` is the refinement of the final cell ranges: the
        sampled nodes' ranges are then ``level`` times theirs.
    """
    t0 = time.perf_counter()
    rng = np.random.default_rng([int(seed), 0x5EED])
    pts = [np.asarray(p, dtype=float).reshape(2) for p in points]
    parts = _parts_holding(eroded_water(m, radius), pts)
    nodes = _Nodes(cells)
    pad = math.ceil(max_side / min(cell_size) + 1e-9) + 2
    water = _Water(m, origin, cell_size, blocked, parts, clearance, footprint, pad)
    nodes.crop(water.window)
    levels = _refinement_levels(max_side, cell_size, radius - clearance - footprint, water.cells)
    fine_blocked, meets = water.level(1)
    before = _split(nodes, fine_blocked.shape, meets, ~fine_blocked)
    narrowest: float | None = None
    k_used = 1
    unresolved = 0
    for k in levels:
        if k > 1:
            check_repair_memory(water.cells, k)
            fine_blocked, meets = water.level(k)
            nodes.refine(k // k_used)
            k_used = k
        grid = CellGrid(fine_blocked)
        d = (cell_size[0] / k, cell_size[1] / k)
        shape = fine_blocked.shape
        max_cells = (max(1, int(max_side / d[0] + 1e-9)), max(1, int(max_side / d[1] + 1e-9)))
        off = (water.window[0] * k, water.window[1] * k)  # the window's first cell on the refined grid

        unresolved = 0
        for pi, part in enumerate(parts):
            win, mk = meets[pi]  # the part's cells in its window: the work below is in proportion to it
            adm = mk & ~fine_blocked[win[0] : win[2], win[1] : win[3]]
            inside = [p for p in pts if part.contains(shapely.Point(*p))]
            unresolved += yield from _cover(inside, nodes, grid, rng, max_cells, origin, d, k, off)
            search = _PathSearch(adm)
            while True:
                own = nodes.owner(shape, win)
                counts = np.bincount(own[adm & (own >= 0)])  # cells of each component (label) in the part
                if np.count_nonzero(counts) <= 1:
                    break
                main = int(np.argmax(counts))  # the largest; ties to the smallest label
                path = search.path(own == main, (own >= 0) & (own != main))
                if path is None:
                    unresolved += 1
                    break
                path = [(i + win[0], j + win[1]) for i, j in path]
                width = _passage_width(m, [(i + off[0], j + off[1]) for i, j in path], origin, d, radius)
                narrowest = width if narrowest is None else min(narrowest, width)
                for c in _bridge(path, grid, rng, max_cells):
                    nodes.add(c)
                    yield _repair_node(len(nodes.arr) - 1, c, off, origin, d, k, "bridge")
        if unresolved == 0:
            break
    yield RepairStats(
        nodes=len(nodes.arr) - len(cells),
        level=k_used,
        radius_m=float(radius),
        components_before=before,
        components_after=_split(nodes, fine_blocked.shape, meets, ~fine_blocked),
        narrowest_passage_m=narrowest,
        unresolved=unresolved,
        wall_s=time.perf_counter() - t0,
    )


def _first_level(max_side: float, cell_size: tuple[float, float]) -> int:
    """The first refinement: a bridge's two-cell domino must fit under ``max_side`` (m)."""
    k0 = 1
    while max_side * k0 < 2 * max(cell_size) * (1 - 1e-9):
        k0 *= 2
    return k0


def check_repair_size(n_cells: int, cell_size: tuple[float, float], max_side: float) -> int:
    """Refuse settings whose repair phase could not even start within its cell cap.

    Parameters
    ----------
    n_cells : int
        Cells of the sampling grid.
    cell_size : (2,) tuple of float
        Cell sides in m.
    max_side : float
        Longest node side in m.

    Returns
    -------
    int
        The first refinement factor of the repair (1 unless ``max_side`` is under two cells).

    Raises
    ------
    ConfigError
        ``max_side`` so much smaller than two cells that the first refined grid exceeds
        :data:`MAX_REPAIR_CELLS` (it was allocated regardless: 77 GiB for ``max_side = 1e-6``).
    """
    k0 = _first_level(max_side, cell_size)
    if k0 > 1 and k0 * k0 * n_cells > MAX_REPAIR_CELLS:
        raise ConfigError(
            f"max_side = {max_side!r} m is less than two grid cells ({2 * max(cell_size):.3g} m): the repair phase "
            f"would refine the grid x{k0} to {k0 * k0 * n_cells:.3g} cells, more than its limit of {MAX_REPAIR_CELLS} "
            f"(connectivity.MAX_REPAIR_CELLS); choose max_side >= {2 * max(cell_size):.3g} m"
        )
    return k0


def check_repair_memory(n_cells: int, k: int) -> None:
    """Refuse a repair level whose grid would not fit in the memory this process can still allocate.

    Parameters
    ----------
    n_cells : int
        Cells of the sampling grid.
    k : int
        Refinement factor of the level.

    Raises
    ------
    ConfigError
        ``n_cells k^2`` cells at :data:`REPAIR_BYTES_PER_CELL` exceed
        :func:`~mpcgraph_lib.resources.memory_available`.
    """
    need = n_cells * k * k * REPAIR_BYTES_PER_CELL
    room = memory_available()
    if room is not None and need > room:
        raise ConfigError(
            f"the repair phase needs the grid refined x{k} ({n_cells * k * k} cells, about {need / 2**20:.0f} MiB), "
            f"more than the {room / 2**20:.0f} MiB this process can still allocate (address-space limit or free "
            "memory); build the graph without the repair phase (repair=False, --no-repair) or on a machine with more memory"
        )


def _refinement_levels(max_side: float, cell_size: tuple[float, float], margin: float, n_cells: int) -> list[int]:
    """Grid refinement factors the repair tries in turn (powers of two).

    The first lets a bridge's two-cell domino fit under ``max_side``; refinement goes on
    until a cell's diagonal fits within ``margin`` (m, the clearance need beyond the
    rasterisation's clearance) or the refined grid would exceed ``MAX_REPAIR_CELLS``.
    """
    k_need = math.sqrt(2.0) * max(cell_size) / max(margin, 1e-12)
    k0 = _first_level(max_side, cell_size)
    levels = [k0]
    while levels[-1] < k_need and (2 * levels[-1]) ** 2 * n_cells <= MAX_REPAIR_CELLS:
        levels.append(2 * levels[-1])
    return levels


def _cover(
    pts: list[np.ndarray],
    nodes: _Nodes,
    grid: CellGrid,
    rng: np.random.Generator,
    max_cells: tuple[int, int],
    origin: tuple[float, float],
    d: tuple[float, float],
    k: int,
    off: tuple[int, int],
) -> Generator[RepairNode, None, int]:
    """Seed a node in the cell of every point (m) that no node holds; returns how many could not be.

    ``grid`` is the work window, whose first cell is ``off`` on the grid refined by ``k``."""
    shape = grid.blocked.shape
    missed = 0
    for p in pts:
        i = min(max(int((p[0] - origin[0]) / d[0]) - off[0], 0), shape[0] - 1)
        j = min(max(int((p[1] - origin[1]) / d[1]) - off[1], 0), shape[1] - 1)
        if nodes.owner(shape)[i, j] >= 0:
            continue
        sq = grow_square(grid, i, j, 0, 0)
        if sq is None:
            missed += 1
            continue
        c = _grow(grid, sq, rng, max_cells)
        nodes.add(c)
        yield _repair_node(len(nodes.arr) - 1, c, off, origin, d, k, "cover")
    return missed
