"""The narrowest passage: the widest water path between two points and where it is narrowest.

The repair phase (:mod:`~mpcgraph_lib.connectivity`) measures its bridges with it, and the
error for a goal the vessel cannot reach (:mod:`~mpcgraph_lib.policy`) names the passage's
width and place with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .maps import Map

__all__ = ["Gap", "narrowest_gap"]


def _saddle(dist: np.ndarray, lo: float, hi: float, ca: tuple[int, int], cb: tuple[int, int]) -> tuple[int, int] | None:
    """The cell where the water around ``ca`` first meets the water around ``cb`` as the level falls.

    ``ca`` and ``cb`` lie in different 4-connected parts of ``dist >= hi`` and in one part of
    ``dist >= lo``.  The cells with ``lo <= dist < hi`` are added in decreasing distance to
    land (a union-find over the parts at ``hi`` and the added cells); the cell whose addition
    joins the two parts is the narrowest place of the best path (a saddle of the distance
    field).  Cells along the shore at the same distance elsewhere never join the two parts,
    so they are never named (the rule before picked any of them: for a wall with one gap it
    named the workspace's corner).

    Parameters
    ----------
    dist : (nx, ny) ndarray
        Distance to land of every raster cell, m.
    lo, hi : float
        Levels (m) at which ``ca`` and ``cb`` are, and are not, joined.
    ca, cb : tuple of int
        Raster cells of the two points.

    Returns
    -------
    tuple of int or None
        The saddle cell, or ``None`` if the cells in ``[lo, hi)`` do not join the points.
    """
    lab_hi, n_hi = ndimage.label(dist >= hi)
    bi, bj = np.nonzero((dist >= lo) & (dist < hi))
    order = np.argsort(-dist[bi, bj], kind="stable")
    parent = np.arange(n_hi + 1 + len(bi))
    added = np.zeros(dist.shape, dtype=np.int64)  # id of an added cell, 0: not added

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = int(parent[x])
        return x

    ra, rb = int(lab_hi[ca]), int(lab_hi[cb])
    nx, ny = dist.shape
    for k in order:
        i, j = int(bi[k]), int(bj[k])
        me = n_hi + 1 + int(k)
        added[i, j] = me
        for ni, nj in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= ni < nx and 0 <= nj < ny:
                other = int(lab_hi[ni, nj]) or int(added[ni, nj])
                if other:
                    parent[find(other)] = find(me)
        if find(ra) == find(rb):
            return i, j
    return None


@dataclass(frozen=True)
class Gap:
    """The widest water passage joining two points.

    Attributes
    ----------
    width_m : float
        Its narrowest width in m (twice the least distance to land along the best path);
        0 when the points lie in different water bodies.
    where : tuple of float
        ``(x, y)`` in m of that narrowest place (nan when there is none).
    """

    width_m: float
    where: tuple[float, float]


def narrowest_gap(
    m: Map,
    a: Sequence[float],
    b: Sequence[float],
    resolution: float,
    window: tuple[float, float, float, float] | None = None,
) -> Gap:
    """The bottleneck of the free water between two points (the passage a vessel would need).

    Among all water paths from ``a`` to ``b``, the one whose least distance to land is the
    largest; that distance, doubled, is the narrowest width the vessel must pass.  Computed
    on a raster of cell side ``resolution`` by bisection over the distance transform.

    Parameters
    ----------
    m : Map
        The map.
    a, b : (2,) sequence of float
        The two points in m.
    resolution : float
        Raster cell side in m.
    window : (4,) tuple of float, optional
        Look only at the water inside ``[xmin, ymin, xmax, ymax]`` (m); default the map.

    Returns
    -------
    Gap
    """
    xmin, ymin, xmax, ymax = m.bounds if window is None else window
    nx, ny = max(2, math.ceil((xmax - xmin) / resolution)), max(2, math.ceil((ymax - ymin) / resolution))
    xs = xmin + (np.arange(nx) + 0.5) * (xmax - xmin) / nx
    ys = ymin + (np.arange(ny) + 0.5) * (ymax - ymin) / ny
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    water = m.is_free(X, Y)
    h = ((xmax - xmin) / nx, (ymax - ymin) / ny)
    pad = np.pad(water, 1) if window is None else np.pad(water, 1, mode="edge")  # a window's edge is not land
    dist = ndimage.distance_transform_edt(pad, sampling=h)[1:-1, 1:-1]

    def cell(p: Sequence[float]) -> tuple[int, int]:
        return min(max(int((p[0] - xmin) / h[0]), 0), nx - 1), min(max(int((p[1] - ymin) / h[1]), 0), ny - 1)

    ca, cb = cell(a), cell(b)

    def joined(t: float) -> tuple[bool, np.ndarray]:
        lab, _ = ndimage.label(dist >= t)
        return bool(lab[ca] > 0 and lab[ca] == lab[cb]), lab

    lo, hi = 0.0, float(min(dist[ca], dist[cb]))
    if not joined(1e-12)[0]:
        return Gap(0.0, (math.nan, math.nan))
    if joined(hi)[0]:  # the narrowest place is an end point itself (the one nearer to land)
        i, j = ca if dist[ca] <= dist[cb] else cb
        return Gap(2.0 * hi, (float(xs[i]), float(ys[j])))
    while hi - lo > 0.05 * min(h):
        mid = 0.5 * (lo + hi)
        if joined(mid)[0]:
            lo = mid
        else:
            hi = mid
    where = _saddle(dist, max(lo, 1e-12), hi, ca, cb)
    if where is None:  # cannot happen: the cells in [lo, hi) join a and b, as joined(lo) says
        i, j = ca
    else:
        i, j = where
    return Gap(2.0 * lo, (float(xs[i]), float(ys[j])))
