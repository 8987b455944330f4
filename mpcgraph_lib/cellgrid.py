"""Free water as a grid of square-ish cells, and rectangles grown on it (paper Fig. 2b-c).

The graph's rectangles are unions of grid cells.  A cell is *blocked* when its closed
square leaves the workspace or meets an obstacle (after an optional clearance), so a
rectangle made of unblocked cells is obstacle-free by construction.  A summed-area table
makes the emptiness test of any cell range O(1), which is what the seed square and the
side-by-side expansion of a node need.

Cell ranges are half-open integer tuples ``(i0, j0, i1, j1)``: cells ``i0 <= i < i1``
along x and ``j0 <= j < j1`` along y.
"""

from __future__ import annotations

import numpy as np
import shapely

from .errors import ConfigError
from .maps import Map

__all__ = [
    "CellGrid",
    "CellBlocker",
    "rasterise",
    "grow_square",
    "expand_along",
    "overlap_pairs",
    "check_grid_size",
    "BYTES_PER_CELL",
    "MAX_GRID_BYTES",
]

Cells = tuple[int, int, int, int]

#: Cells rasterised at once: each holds a shapely box of a few hundred bytes while it is tested.
RASTER_CHUNK_CELLS = 250_000

#: Memory a grid takes per cell in bytes: the blocked flag (1) and the summed-area table
#: (8), plus its two int64 cumulative sums while it is built (16), rounded up.
BYTES_PER_CELL = 26

#: Largest grid :func:`rasterise` and :class:`CellGrid` are asked to hold, in bytes.
MAX_GRID_BYTES = 640 * 2**20


class CellBlocker:
    """The test of which closed grid cells no rectangle may contain.

    A cell is blocked when its closed square leaves the workspace or meets an obstacle
    inflated by ``clearance``; with a ``footprint`` radius (the vessel's hull,
    :mod:`~mpcgraph_lib.footprint`), also when any of its points lies within that radius of
    the workspace's edge or of an (inflated) obstacle, so that a disc of that radius about any
    point of a free cell lies in free water (exact distances, no polygon approximation of
    the buffer).  Shared by the sampling grid (:func:`rasterise`) and the repair phase's
    refined grids, so that both block the same cells.

    Parameters
    ----------
    m : Map
        The map (workspace and obstacles in m).
    clearance : float, optional
        Obstacles are inflated by this distance in m first.
    footprint : float, optional
        Radius in m of the vessel's footprint (0: the centre only, the paper's setting).
    """

    def __init__(self, m: Map, clearance: float = 0.0, footprint: float = 0.0) -> None:
        self.workspace = m.workspace
        self.obstacles = m.obstacles.buffer(clearance) if clearance > 0 else m.obstacles
        self.footprint = float(footprint)
        shapely.prepare(self.workspace)
        if not self.obstacles.is_empty:
            shapely.prepare(self.obstacles)
        self.edge = m.workspace.boundary if self.footprint > 0 else None
        if self.edge is not None:
            shapely.prepare(self.edge)

    def __call__(self, boxes: np.ndarray) -> np.ndarray:
        """Whether each closed box (shapely ``box`` array, m) is blocked.

        Parameters
        ----------
        boxes : ndarray of shapely Polygon
            The cells' squares.

        Returns
        -------
        bool ndarray of the same shape
        """
        out = ~shapely.covers(self.workspace, boxes)
        if self.edge is not None:
            out |= shapely.dwithin(self.edge, boxes, self.footprint)
        if not self.obstacles.is_empty:
            if self.footprint > 0:
                out |= shapely.dwithin(self.obstacles, boxes, self.footprint)
            else:
                out |= shapely.intersects(self.obstacles, boxes)
        return out


def rasterise(
    m: Map,
    nx: int,
    ny: int,
    x0: float,
    y0: float,
    dx: float,
    dy: float,
    clearance: float = 0.0,
    footprint: float = 0.0,
) -> np.ndarray:
    """Blocked cells of a grid laid over a map.

    Parameters
    ----------
    m : Map
        The map (workspace and obstacles in m).
    nx, ny : int
        Number of cells along x and y.
    x0, y0 : float
        World position of the grid's lower-left corner in m.
    dx, dy : float
        Cell sides in m.
    clearance : float, optional
        Obstacles are inflated by this distance in m first.
    footprint : float, optional
        The vessel's footprint radius in m: the free water is shrunk by it
        (:class:`CellBlocker`); 0, the default, is the paper's setting.

    Returns
    -------
    (nx, ny) bool ndarray
        True where the closed cell leaves the workspace or meets an (inflated) obstacle, or
        comes within ``footprint`` of either.
    """
    test = CellBlocker(m, clearance, footprint)
    blocked = np.empty((nx, ny), dtype=bool)
    jj = np.arange(ny)
    rows = max(1, RASTER_CHUNK_CELLS // max(1, ny))  # a few hundred bytes per box: bounded memory
    for i0 in range(0, nx, rows):
        ii = np.arange(i0, min(nx, i0 + rows))[:, None]
        boxes = shapely.box(x0 + ii * dx, y0 + jj * dy, x0 + (ii + 1) * dx, y0 + (jj + 1) * dy)
        blocked[i0 : i0 + len(ii)] = test(boxes)
    return blocked


class CellGrid:
    """Blocked cells with a summed-area table for O(1) emptiness tests of cell ranges.

    Parameters
    ----------
    blocked : (nx, ny) bool ndarray
        True for cells no rectangle may contain.
    """

    def __init__(self, blocked: np.ndarray) -> None:
        self.blocked = blocked
        self.nx, self.ny = blocked.shape
        sat = np.zeros((self.nx + 1, self.ny + 1), dtype=np.int64)
        sat[1:, 1:] = np.cumsum(np.cumsum(blocked, axis=0), axis=1)
        self.sat = sat

    def free(self, i0: int, j0: int, i1: int, j1: int) -> bool:
        """Whether the half-open cell range [i0, i1) x [j0, j1) is inside the grid and unblocked.

        Parameters
        ----------
        i0, j0, i1, j1 : int
            The cell range (cells).

        Returns
        -------
        bool
        """
        if i0 < 0 or j0 < 0 or i1 > self.nx or j1 > self.ny:
            return False
        s = self.sat
        return s[i1, j1] - s[i0, j1] - s[i1, j0] + s[i0, j0] == 0

    def any_free_square(self, h: int) -> bool:
        """Whether some square of (2h+1) x (2h+1) cells lies inside the grid with no blocked cell.

        Parameters
        ----------
        h : int
            Half-width of the square in cells.

        Returns
        -------
        bool
        """
        w = 2 * h + 1
        if w > self.nx or w > self.ny:
            return False
        s = self.sat
        return bool(np.any(s[w:, w:] - s[:-w, w:] - s[w:, :-w] + s[:-w, :-w] == 0))


def grow_square(g: CellGrid, i: int, j: int, h0: int, hmax: int) -> Cells | None:
    """The seed square around a cell, grown symmetrically while it stays free (Fig. 2b).

    Parameters
    ----------
    g : CellGrid
        The grid.
    i, j : int
        The sampled cell.
    h0 : int
        Half-width of the smallest admissible square in cells.
    hmax : int
        Half-width at which growth stops, in cells.

    Returns
    -------
    tuple of int or None
        The square as a cell range ``(i - h, j - h, i + h + 1, j + h + 1)``; ``None`` if even
        the smallest square meets a blocked cell.
    """
    if not g.free(i - h0, j - h0, i + h0 + 1, j + h0 + 1):
        return None
    h = h0
    while h < hmax and g.free(i - h - 1, j - h - 1, i + h + 2, j + h + 2):
        h += 1
    return (i - h, j - h, i + h + 1, j + h + 1)


def expand_along(g: CellGrid, c: Cells, axis: int, max_cells: int, first_side: int = 0) -> Cells:
    """Expand a rectangle along one axis in one-cell steps while it stays free (Fig. 2c).

    The two sides move in turn, one cell each, starting with ``first_side``; a side that
    meets a blocked cell stops and the other one goes on, until the side length reaches
    ``max_cells``.  Moving the sides in turn keeps the seed near the middle of the node
    (moving one side to the cap first would push every node toward that side).

    Parameters
    ----------
    g : CellGrid
        The grid.
    c : tuple of int
        The rectangle as a cell range.
    axis : {0, 1}
        0: move the sides at x_min and x_max; 1: those at y_min and y_max.
    max_cells : int
        Longest side along that axis in cells.
    first_side : {0, 1}, optional
        0: the side at the smaller coordinate moves first; 1: the one at the larger.

    Returns
    -------
    tuple of int
        The expanded cell range.
    """
    lo, hi = (c[0], c[2]) if axis == 0 else (c[1], c[3])
    a0, a1 = (c[1], c[3]) if axis == 0 else (c[0], c[2])  # the other axis (fixed)

    def strip_free(k0: int, k1: int) -> bool:
        return g.free(k0, a0, k1, a1) if axis == 0 else g.free(a0, k0, a1, k1)

    moving = [True, True]
    side = first_side
    while hi - lo < max_cells and (moving[0] or moving[1]):
        if moving[side]:
            if side == 0 and strip_free(lo - 1, lo):
                lo -= 1
            elif side == 1 and strip_free(hi, hi + 1):
                hi += 1
            else:
                moving[side] = False
        side = 1 - side
    return (lo, c[1], hi, c[3]) if axis == 0 else (c[0], lo, c[2], hi)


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


def check_grid_size(width: float, height: float, delta: float) -> tuple[int, int]:
    """The sampling grid's size for a workspace and expansion step, refused beyond the memory limit.

    Shared by graph building and ``mpcgraph map import`` (which refuses a ``delta`` that the
    graph would refuse, before it writes the map).

    Parameters
    ----------
    width, height : float
        Workspace bounding box sides in m.
    delta : float
        Expansion step (grid cell side) in m.

    Returns
    -------
    nx, ny : int
        Cells along x and y.

    Raises
    ------
    ConfigError
        The grid would take more than :data:`MAX_GRID_BYTES` (at :data:`BYTES_PER_CELL`).
    """
    nx, ny = max(1, round(width / delta)), max(1, round(height / delta))
    if nx * ny * BYTES_PER_CELL > MAX_GRID_BYTES:
        raise ConfigError(
            f"delta = {delta!r} m gives {nx} x {ny} cells, about {nx * ny * BYTES_PER_CELL / 2**20:.0f} MiB, "
            f"more than the limit of {MAX_GRID_BYTES / 2**20:.0f} MiB; choose a coarser expansion step"
        )
    return nx, ny
