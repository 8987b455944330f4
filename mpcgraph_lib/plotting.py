"""Paper figures: one function per figure (panel), each returning a matplotlib Figure.

Every map panel is drawn in the map's local metric frame (x east, y north, in m) with
equal aspect.  The building blocks :func:`draw_map` and :func:`draw_rects` draw into a
given :class:`~matplotlib.axes.Axes`, so panels compose; the ``fig*`` functions return a
new :class:`~matplotlib.figure.Figure` (created with :mod:`matplotlib.pyplot`, so
``plt.show()`` works in a script and notebooks display it inline).

=========================  ===============================================================
function                   paper figure
=========================  ===============================================================
:func:`fig02_node_generation`  Fig. 2 (a)-(c): arena, square seed node, expansion 1 and 2
:func:`fig03_edge_cost`        Fig. 3: overlap, centres, ref and the terms of eq. (14)
:func:`fig_graph`              Fig. 7(a), Fig. 9(b): all nodes of the graph
:func:`fig_route`              Fig. 7(b), Fig. 9(c): route nodes, goal square, refs, frames
:func:`fig09a_map`             Fig. 9(a): the Pearl Harbor map (stands in for the satellite view)
:func:`fig_node_counts`        node counts over sampler seeds beside the paper's 114 / 255
=========================  ===============================================================

The paper's own numbers appear only as the named constants :data:`PAPER_NODE_COUNTS`
and :data:`PAPER_ROUTE_NODES`; every other number drawn is computed from the inputs.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.ticker import MaxNLocator
from shapely.geometry import MultiPolygon, Polygon

from .graph import GraphConfig, NeighborhoodGraph, edge_cost
from .maps import Map

__all__ = [
    "PAPER_NODE_COUNTS",
    "PAPER_ROUTE_NODES",
    "NodeGenerationSteps",
    "node_generation_steps",
    "draw_map",
    "draw_rects",
    "fig02_node_generation",
    "fig03_edge_cost",
    "fig_graph",
    "fig_route",
    "fig09a_map",
    "fig_node_counts",
    "savefig",
]

#: Node counts reported by the paper: Sec. V.A.1 / Fig. 7(a) ("a total of 114 nodes") on the
#: four-obstacle map and Sec. V.B.1 / Fig. 9(b) ("255 nodes") on Pearl Harbor.
PAPER_NODE_COUNTS: dict[str, int] = {"four-obstacles": 114, "pearl-harbor": 255}
#: Route lengths reported by the paper: Sec. V.A.1 / Fig. 7(b) (14 nodes) and Sec. V.B.1 /
#: Fig. 9(c) (21 nodes), goal square included.
PAPER_ROUTE_NODES: dict[str, int] = {"four-obstacles": 14, "pearl-harbor": 21}

OBSTACLE_GREY = "0.62"
LAND = "#d9c29a"
WATER = "#cfe3f3"
NODE_EDGE = "#1f5fa8"
ROUTE_FACE = "#f4a259"
ROUTE_EDGE = "#b3541e"
GOAL_FACE = "#2a9d4b"
REF_PINK = "#e75480"
ARROW_RED = "#d62728"


# ---------------------------------------------------------------------------------------
# building blocks


def _ring_codes(n: int) -> list[int]:
    return [MplPath.MOVETO] + [MplPath.LINETO] * (n - 2) + [MplPath.CLOSEPOLY]


def _polygon_path(geom: Polygon | MultiPolygon) -> MplPath:
    """A compound matplotlib path of a (multi)polygon, holes included (even-odd)."""
    polys = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
    verts: list[np.ndarray] = []
    codes: list[int] = []
    for poly in polys:
        if poly.is_empty:
            continue
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)[:, :2]
            verts.append(xy)
            codes.extend(_ring_codes(len(xy)))
    if not verts:
        return MplPath(np.zeros((0, 2)))
    return MplPath(np.concatenate(verts), codes)


def _setup_map_axes(ax: Axes, m: Map, margin: float = 0.02) -> None:
    xmin, ymin, xmax, ymax = m.bounds
    pad = margin * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_map(
    ax: Axes,
    m: Map,
    *,
    obstacle_color: str = OBSTACLE_GREY,
    water_color: str | None = None,
    outline_color: str = "k",
    zorder: float = 1.0,
) -> Axes:
    """Draw a map: obstacles filled, workspace outline, equal aspect, axes in m.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    m : Map
        The map (local metres, x east, y north).
    obstacle_color : str, optional
        Fill colour of the obstacles (land); default grey as in the paper's figures.
    water_color : str, optional
        Fill colour of the workspace (free water); default: no fill.
    outline_color : str, optional
        Colour of the workspace outline.
    zorder : float, optional
        Drawing order of the obstacles; the workspace outline is drawn 4 above (over the nodes).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``, with limits set to the workspace (2 % margin) and labels ``x [m]``, ``y [m]``.
    """
    if water_color is not None:
        ax.add_patch(
            PathPatch(_polygon_path(m.workspace), facecolor=water_color, edgecolor="none", zorder=zorder - 0.1)
        )
    if not m.obstacles.is_empty:
        ax.add_patch(
            PathPatch(
                _polygon_path(m.obstacles), facecolor=obstacle_color, edgecolor="0.35", linewidth=0.4, zorder=zorder
            )
        )
    ax.add_patch(
        PathPatch(
            _polygon_path(m.workspace), facecolor="none", edgecolor=outline_color, linewidth=1.0, zorder=zorder + 4.0
        )
    )
    _setup_map_axes(ax, m)
    return ax


def draw_rects(ax: Axes, rects: Any, **style: Any) -> PatchCollection:
    """Draw axis-aligned rectangles ``[xmin, ymin, xmax, ymax]`` (m) as one collection.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    rects : (n, 4) array_like
        Rectangles in m; a single ``(4,)`` rectangle is accepted.
    **style
        :class:`~matplotlib.collections.PatchCollection` keywords.  Defaults:
        ``facecolor="none"``, ``edgecolor`` dark blue, ``linewidth=0.7``, ``zorder=2``.

    Returns
    -------
    matplotlib.collections.PatchCollection
    """
    r = np.asarray(rects, dtype=float).reshape(-1, 4)
    patches = [Rectangle((a, b), c - a, d - b) for a, b, c, d in r]
    kw: dict[str, Any] = {"facecolor": "none", "edgecolor": NODE_EDGE, "linewidth": 0.7, "zorder": 2}
    kw.update(style)
    coll = PatchCollection(patches, match_original=False, **kw)
    ax.add_collection(coll)
    return coll


def savefig(fig: Figure, folder: str | Path, name: str, dpi: int = 150) -> Path:
    """Save a figure as a PNG with a tight bounding box.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    folder : str or pathlib.Path
        Destination folder (created).
    name : str
        File name, e.g. ``"fig07c_trajectory.png"``.
    dpi : int, optional
        Resolution in dots per inch.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(folder) / name
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


# ---------------------------------------------------------------------------------------
# Fig. 2: generation of one node


@dataclass(frozen=True)
class NodeGenerationSteps:
    """One node grown by the library's algorithm (Fig. 2b-c).

    Attributes
    ----------
    q_rand : (2,) ndarray
        The sample in m.
    cell : tuple of int
        Grid cell ``(i, j)`` of the sample.
    square : (4,) ndarray
        Square seed node ``[xmin, ymin, xmax, ymax]`` in m (Fig. 2b).
    rect : (4,) ndarray
        The node after expansion along directions 1 and 2, in m (Fig. 2c).
    first_axis : int
        Direction 1: 0 = x (east-west), 1 = y (north-south); direction 2 is the other axis.
    sample_index : int
        Position of the sample in the sampler's stream for this seed (0 = first draw).
    delta : tuple of float
        Cell sides ``(dx, dy)`` in m (the expansion step).
    """

    q_rand: np.ndarray
    cell: tuple[int, int]
    square: np.ndarray
    rect: np.ndarray
    first_axis: int
    sample_index: int
    delta: tuple[float, float]


def node_generation_steps(
    m: Map,
    config: GraphConfig | None = None,
    seed: int = 0,
    pick: str = "visible",
    min_growth_cells: int = 2,
    max_draws: int = 20000,
) -> NodeGenerationSteps:
    """Seed square and expanded rectangle for one sample, with the library's own algorithm.

    The samples are drawn exactly as :func:`mpcgraph_lib.graph.build_graph` draws them for
    ``seed`` (same generator, same batch layout), so ``pick="first"`` reproduces node 0 of
    ``build_graph(m, config, seed)``.  Growth and expansion call the graph module's
    ``_rasterise``, ``_Grid``, ``_grow_square`` and ``_expand`` (private helpers; a public
    hook for one node would remove the grid set-up repeated here).

    Parameters
    ----------
    m : Map
        The map.
    config : GraphConfig, optional
        Graph settings (default :class:`GraphConfig`).
    seed : int, optional
        Sampler seed.
    pick : {"visible", "first"}, optional
        ``"first"``: the first free sample (node 0 of the graph).  ``"visible"``: the first
        sample whose expansion grows the square by at least ``min_growth_cells`` cells along
        *both* directions, so that Fig. 2(c) shows both steps; if none is found within
        ``max_draws`` samples, the one with the largest growth.
    min_growth_cells : int, optional
        Growth required per direction for ``pick="visible"``, in cells.
    max_draws : int, optional
        Samples examined for ``pick="visible"``.

    Returns
    -------
    NodeGenerationSteps
    """
    from . import graph as G

    if pick not in ("visible", "first"):
        raise ValueError(f"pick must be 'visible' or 'first', got {pick!r}")
    cfg = config or GraphConfig()
    cfg.validate()
    # grid set-up as in build_graph
    xmin, ymin, xmax, ymax = m.bounds
    W, H = xmax - xmin, ymax - ymin
    delta = cfg.delta if cfg.delta is not None else 0.01 * max(W, H)
    nx, ny = max(1, round(W / delta)), max(1, round(H / delta))
    dx, dy = W / nx, H / ny
    max_side = cfg.max_side if cfg.max_side is not None else cfg.max_side_frac * max(W, H)
    max_x, max_y = max(1, int(max_side / dx + 1e-9)), max(1, int(max_side / dy + 1e-9))
    grid = G._Grid(G._rasterise(m, nx, ny, xmin, ymin, dx, dy, cfg.clearance))
    h0 = cfg.min_side_cells // 2
    hmax = max(h0, (min(max_x, max_y) - 1) // 2)

    def to_m(c: tuple[int, int, int, int]) -> np.ndarray:
        return np.array([xmin + c[0] * dx, ymin + c[1] * dy, xmin + c[2] * dx, ymin + c[3] * dy])

    rng = np.random.default_rng(int(seed))
    batch = 4096
    best: tuple[int, NodeGenerationSteps] | None = None
    drawn = 0
    while drawn < max_draws:
        u = rng.random((batch, 2))
        ci = np.minimum((u[:, 0] * nx).astype(np.int64), nx - 1)
        cj = np.minimum((u[:, 1] * ny).astype(np.int64), ny - 1)
        axes = rng.integers(0, 2, size=batch)
        for k in range(batch):
            idx = drawn
            drawn += 1
            i, j = int(ci[k]), int(cj[k])
            if grid.blocked[i, j]:
                continue
            sq = G._grow_square(grid, i, j, h0, hmax)
            if sq is None:
                continue
            c = G._expand(grid, sq, int(axes[k]), max_x, max_y)
            steps = NodeGenerationSteps(
                q_rand=np.array([xmin + u[k, 0] * W, ymin + u[k, 1] * H]),
                cell=(i, j),
                square=to_m(sq),
                rect=to_m(c),
                first_axis=int(axes[k]),
                sample_index=idx,
                delta=(dx, dy),
            )
            if pick == "first":
                return steps
            growth = min((c[2] - c[0]) - (sq[2] - sq[0]), (c[3] - c[1]) - (sq[3] - sq[1]))
            if growth >= min_growth_cells:
                return steps
            if best is None or growth > best[0]:
                best = (growth, steps)
            if drawn >= max_draws:
                break
    if best is None:
        raise ValueError(f"no admissible seed square in {max_draws} samples on map {m.name!r}")
    return best[1]


def _label_arrow(ax: Axes, p0: np.ndarray, p1: np.ndarray, label: str, color: str) -> None:
    """Arrow from p0 to p1 (m) with a circled label beside its middle."""
    ax.annotate(
        "",
        xy=p1,
        xytext=p0,
        zorder=6,
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 2.0, "mutation_scale": 14, "shrinkA": 0, "shrinkB": 0},
    )
    mid = 0.5 * (p0 + p1)
    along_x = abs(p1[0] - p0[0]) >= abs(p1[1] - p0[1])
    ax.annotate(
        label,
        xy=mid,
        xytext=(0, 11) if along_x else (11, 0),
        textcoords="offset points",
        color=color,
        fontsize=10,
        fontweight="bold",
        ha="center",
        va="center",
        zorder=7,
        bbox={"boxstyle": "circle,pad=0.18", "facecolor": "white", "edgecolor": color, "lw": 1.0},
    )


def _zoom(ax: Axes, m: Map, rect: np.ndarray, factor: float = 2.2) -> tuple[float, float, float, float]:
    cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
    half = factor * max(rect[2] - rect[0], rect[3] - rect[1]) / 2
    xmin, ymin, xmax, ymax = m.bounds
    half = min(half, max(xmax - xmin, ymax - ymin) / 2)
    cx = min(max(cx, xmin + half), xmax - half) if xmax - xmin > 2 * half else (xmin + xmax) / 2
    cy = min(max(cy, ymin + half), ymax - half) if ymax - ymin > 2 * half else (ymin + ymax) / 2
    win = (cx - half, cy - half, cx + half, cy + half)
    ax.set_xlim(win[0], win[2])
    ax.set_ylim(win[1], win[3])
    return win


def fig02_node_generation(
    m: Map,
    graph_config: GraphConfig | None = None,
    seed: int = 0,
    *,
    steps: NodeGenerationSteps | None = None,
    zoom: bool = True,
) -> Figure:
    """Fig. 2: (a) the arena, (b) a square seed node around q_rand, (c) its expansion along 1 and 2.

    Parameters
    ----------
    m : Map
        The map (m).
    graph_config : GraphConfig, optional
        Graph settings (expansion step ``delta``, ``max_side``, ...).
    seed : int, optional
        Sampler seed; the sample is chosen by :func:`node_generation_steps` (``pick="visible"``).
    steps : NodeGenerationSteps, optional
        Use these steps instead of drawing a sample.
    zoom : bool, optional
        Panels (b) and (c) show a window around the node (marked in panel a).

    Returns
    -------
    matplotlib.figure.Figure
        Three panels side by side, axes in m, equal aspect.
    """
    st = steps if steps is not None else node_generation_steps(m, graph_config, seed)
    fig, axs = plt.subplots(1, 3, figsize=(13.5, 4.8), layout="constrained")
    for ax in axs:
        draw_map(ax, m)
    axs[0].set_title("(a) initial map of the arena")
    # (b) the square seed node
    ax = axs[1]
    draw_rects(ax, st.square, facecolor="#9ecae1", edgecolor=NODE_EDGE, linewidth=1.4, alpha=0.8, zorder=3)
    ax.plot(*st.q_rand, marker="x", color=ARROW_RED, ms=8, mew=2, zorder=5, linestyle="none", label=r"$q_{rand}$")
    side = st.square[2] - st.square[0]
    ax.set_title(f"(b) square node around $q_{{rand}}$ (side {side:.2f} m)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    # (c) expansion along directions 1 and 2
    ax = axs[2]
    draw_rects(ax, st.rect, facecolor="#9ecae1", edgecolor=NODE_EDGE, linewidth=1.4, alpha=0.8, zorder=3)
    draw_rects(ax, st.square, facecolor="none", edgecolor="k", linewidth=1.0, linestyle="--", zorder=4)
    ax.plot(*st.q_rand, marker="x", color=ARROW_RED, ms=8, mew=2, zorder=5, linestyle="none")
    sq, rc = st.square, st.rect
    scx, scy = (sq[0] + sq[2]) / 2, (sq[1] + sq[3]) / 2
    tol = 1e-9
    for number, axis in (("1", st.first_axis), ("2", 1 - st.first_axis)):
        color = ARROW_RED if number == "1" else "#6a3d9a"
        if axis == 0:  # x: left and right sides, arrows along the square's mid-height
            for s_side, r_side in ((sq[0], rc[0]), (sq[2], rc[2])):
                if abs(r_side - s_side) > tol:
                    _label_arrow(ax, np.array([s_side, scy]), np.array([r_side, scy]), number, color)
        else:
            for s_side, r_side in ((sq[1], rc[1]), (sq[3], rc[3])):
                if abs(r_side - s_side) > tol:
                    _label_arrow(ax, np.array([scx, s_side]), np.array([scx, r_side]), number, color)
    w, h = rc[2] - rc[0], rc[3] - rc[1]
    names = {0: "x", 1: "y"}
    ax.set_title(f"(c) expanded: 1 = {names[st.first_axis]}, 2 = {names[1 - st.first_axis]} ({w:.2f} m x {h:.2f} m)")
    ax.plot([], [], color="k", linestyle="--", label="square node (b)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    if zoom:
        win = _zoom(axs[1], m, st.rect)
        _zoom(axs[2], m, st.rect)
        axs[0].add_patch(
            Rectangle(
                (win[0], win[1]),
                win[2] - win[0],
                win[3] - win[1],
                fill=False,
                edgecolor=ARROW_RED,
                linestyle=":",
                linewidth=1.2,
                zorder=5,
            )
        )
        axs[0].plot(*st.q_rand, marker="x", color=ARROW_RED, ms=6, mew=1.5, linestyle="none", zorder=5)
    return fig


# ---------------------------------------------------------------------------------------
# Fig. 3: edge cost


def fig03_edge_cost(rect_i: Any, rect_j: Any, gamma: float = 1.0, *, ax: Axes | None = None) -> Figure:
    """Fig. 3: the terms of the edge cost (14) for a parent node i and a child node i+1.

    Draws both rectangles, their centres, the overlap ``A_i`` (dark grey), its centre
    ``ref_i`` and the two distance segments, annotated with the cost from
    :func:`mpcgraph_lib.graph.edge_cost`::

        cost = ||center_i - ref_i|| + ||center_{i+1} - ref_i|| + gamma / A_i

    Parameters
    ----------
    rect_i, rect_j : (4,) array_like
        Parent and child rectangles ``[xmin, ymin, xmax, ymax]`` in m; they must overlap.
    gamma : float, optional
        Weight of the reciprocal overlap area, in m^3 (paper: 1).
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ri = np.asarray(rect_i, dtype=float).reshape(4)
    rj = np.asarray(rect_j, dtype=float).reshape(4)
    cost, o, ref = edge_cost(ri, rj, gamma)
    cost = float(cost)
    if not np.isfinite(cost):
        raise ValueError("the rectangles do not overlap with positive area")
    area = float((o[2] - o[0]) * (o[3] - o[1]))
    ci = np.array([(ri[0] + ri[2]) / 2, (ri[1] + ri[3]) / 2])
    cj = np.array([(rj[0] + rj[2]) / 2, (rj[1] + rj[3]) / 2])
    di, dj = float(np.linalg.norm(ci - ref)), float(np.linalg.norm(cj - ref))
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 5.4), layout="constrained")
    else:
        fig = ax.figure
    draw_rects(ax, ri, facecolor="#dbe9f6", edgecolor=NODE_EDGE, linewidth=1.6, zorder=2)
    draw_rects(ax, rj, facecolor="#fde5cf", edgecolor=ROUTE_EDGE, linewidth=1.6, alpha=0.85, zorder=2)
    draw_rects(ax, o, facecolor="0.35", edgecolor="k", linewidth=1.0, zorder=3)
    ax.plot([ci[0], ref[0]], [ci[1], ref[1]], color=NODE_EDGE, lw=1.8, ls="--", zorder=4)
    ax.plot([cj[0], ref[0]], [cj[1], ref[1]], color=ROUTE_EDGE, lw=1.8, ls="--", zorder=4)
    ax.plot(*ci, "o", color=NODE_EDGE, ms=7, zorder=5, label=r"center $c_i$ of $n_i$")
    ax.plot(*cj, "o", color=ROUTE_EDGE, ms=7, zorder=5, label=r"center $c_{i+1}$ of $n_{i+1}$")
    ax.plot(*ref, "*", color=REF_PINK, mec="k", ms=14, zorder=6, label=r"ref$_i$ (centre of $A_i$)")
    for c, color, lab in ((ci, NODE_EDGE, r"$d_i$"), (cj, ROUTE_EDGE, r"$d_{i+1}$")):
        seg = ref - c
        nrm = np.array([-seg[1], seg[0]]) / max(float(np.linalg.norm(seg)), 1e-12)
        ax.annotate(
            lab,
            xy=0.5 * (c + ref),
            xytext=tuple(12 * nrm),
            textcoords="offset points",
            color=color,
            fontsize=11,
            ha="center",
            va="center",
            zorder=7,
            bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 0.5},
        )
    info = (
        rf"$d_i = \|c_i - ref_i\|$ = {di:.2f} m"
        "\n"
        rf"$d_{{i+1}} = \|c_{{i+1}} - ref_i\|$ = {dj:.2f} m"
        "\n"
        rf"$A_i$ = {area:.2f} m$^2$, $\gamma$ = {gamma:g} m$^3$"
        "\n"
        rf"$\gamma / A_i$ = {gamma / area:.3f} m"
        "\n"
        rf"cost = {cost:.3f} m"
    )
    ax.text(
        1.03,
        0.0,
        info,
        transform=ax.transAxes,
        fontsize=9,
        va="bottom",
        ha="left",
        bbox={"facecolor": "white", "edgecolor": "0.6", "boxstyle": "round,pad=0.4"},
    )
    ax.text(
        o[0] + 0.04 * (o[2] - o[0]),
        o[3] - 0.04 * (o[3] - o[1]),
        r"$A_i$",
        color="white",
        fontsize=11,
        fontweight="bold",
        ha="left",
        va="top",
        zorder=7,
    )
    ax.annotate(
        r"node $n_i$ (parent)",
        xy=(ri[0], ri[3]),
        xytext=(2, 3),
        textcoords="offset points",
        color=NODE_EDGE,
        fontsize=9,
        va="bottom",
        ha="left",
    )
    ax.annotate(
        r"node $n_{i+1}$ (child)",
        xy=(rj[2], rj[1]),
        xytext=(-2, -4),
        textcoords="offset points",
        color=ROUTE_EDGE,
        fontsize=9,
        va="top",
        ha="right",
    )
    lo = np.minimum(ri[:2], rj[:2])
    hi = np.maximum(ri[2:], rj[2:])
    pad = 0.1 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - 1.6 * pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ax.set_title(r"edge cost (14): $d_i + d_{i+1} + \gamma / A_i$" + f" = {cost:.3f} m", fontsize=11)
    return fig


# ---------------------------------------------------------------------------------------
# Fig. 7(a-b), 9(b-c): graph and route


def _new_map_axes(ax: Axes | None, m: Map, size: float = 6.0) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax
    xmin, ymin, xmax, ymax = m.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-12)
    fig, ax = plt.subplots(figsize=(size, max(3.0, size * aspect * 0.95)), layout="constrained")
    return fig, ax


def fig_graph(
    m: Map, graph: NeighborhoodGraph, *, ax: Axes | None = None, title: str | None = None, panel: str = ""
) -> Figure:
    """Fig. 7(a) / Fig. 9(b): every node of the sparse neighborhood graph over the map.

    Parameters
    ----------
    m : Map
        The map (m).
    graph : NeighborhoodGraph
        The sampled graph.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    title : str, optional
        Axes title; default states the node and edge counts.
    panel : str, optional
        Panel letter prefix, e.g. ``"(a)"``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_map_axes(ax, m)
    draw_map(ax, m)
    draw_rects(ax, graph.rects, facecolor=(0.12, 0.37, 0.66, 0.10), edgecolor=NODE_EDGE, linewidth=0.6)
    if title is None:
        title = f"{graph.n_nodes} nodes generated ({len(graph.edges)} overlap edges)"
    ax.set_title(f"{panel} {title}".strip())
    return fig


def fig_route(
    m: Map,
    graph: NeighborhoodGraph,
    policy: Any,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    panel: str = "",
    ref_color: str = REF_PINK,
    arrow_length: float | None = None,
) -> Figure:
    """Fig. 7(b) / Fig. 9(c): the route's nodes, the goal square, reference points and target frames.

    Parameters
    ----------
    m : Map
        The map (m).
    graph : NeighborhoodGraph
        The graph (its nodes are drawn faintly for context).
    policy : Policy
        From :func:`mpcgraph_lib.policy.plan`; ``policy.route`` (node ids, goal square last),
        ``policy.route_refs()`` (reference points in m, headings in rad), ``policy.rects``.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    title : str, optional
        Axes title; default states the route length.
    panel : str, optional
        Panel letter prefix, e.g. ``"(b)"``.
    ref_color : str, optional
        Colour of the reference points (pink in Fig. 7, orange in Fig. 9).
    arrow_length : float, optional
        Length of the target-frame +x_t arrows in m; default 4 % of the longer workspace side.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _new_map_axes(ax, m)
    draw_map(ax, m)
    draw_rects(ax, graph.rects, facecolor="none", edgecolor="0.75", linewidth=0.4, zorder=1.5)
    route = list(policy.route)
    body = [i for i in route if i != policy.goal_id]
    draw_rects(
        ax, policy.rects[body], facecolor=(0.96, 0.64, 0.35, 0.28), edgecolor=ROUTE_EDGE, linewidth=1.0, zorder=2
    )
    draw_rects(ax, policy.rects[policy.goal_id], facecolor=GOAL_FACE, edgecolor="k", linewidth=0.8, alpha=0.9, zorder=4)
    refs, heads = policy.route_refs()
    xmin, ymin, xmax, ymax = m.bounds
    L = arrow_length if arrow_length is not None else 0.04 * max(xmax - xmin, ymax - ymin)
    ax.quiver(
        refs[:, 0],
        refs[:, 1],
        L * np.cos(heads),
        L * np.sin(heads),
        angles="xy",
        scale_units="xy",
        scale=1.0,
        color=ARROW_RED,
        width=0.004,
        zorder=5,
        label=r"target frame $+x_t$",
    )
    ax.plot(
        refs[:, 0],
        refs[:, 1],
        "o",
        color=ref_color,
        mec="k",
        mew=0.5,
        ms=5,
        zorder=6,
        linestyle="none",
        label="reference points",
    )
    ax.plot(*policy.start, "s", color="k", ms=6, zorder=7, linestyle="none", label="start")
    ax.plot(
        *policy.goal,
        "*",
        color=GOAL_FACE,
        mec="k",
        mew=0.6,
        ms=13,
        zorder=7,
        linestyle="none",
        label=f"goal (square of side {policy.goal_side:.2f} m)",
    )
    ax.plot([], [], "s", color=(0.96, 0.64, 0.35, 0.6), mec=ROUTE_EDGE, ms=8, linestyle="none", label="route nodes")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    if title is None:
        title = f"route of {len(route)} nodes (goal square included)"
    ax.set_title(f"{panel} {title}".strip())
    return fig


# ---------------------------------------------------------------------------------------
# Fig. 9(a): the Pearl Harbor map


def _nice_length(span: float) -> float:
    """A 1-2-5 length close to a fifth of ``span``."""
    target = span / 5
    p = 10 ** math.floor(math.log10(target))
    for k in (5, 2, 1):
        if k * p <= target:
            return k * p
    return p


def fig09a_map(m: Map, *, ax: Axes | None = None, panel: str = "(a)") -> Figure:
    """Fig. 9(a): a land/water render of the map, standing in for the paper's satellite view.

    Parameters
    ----------
    m : Map
        The map; ``m.meta['attribution']`` (shoreline source and licence) is printed in small
        type under the map, and ``m.meta['scale']`` (model scale), if present, in the title.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    panel : str, optional
        Panel letter prefix.

    Returns
    -------
    matplotlib.figure.Figure
        Land (tan) and water (blue), a scale bar in m, a north arrow, axes in m.
    """
    fig, ax = _new_map_axes(ax, m)
    draw_map(ax, m, obstacle_color=LAND, water_color=WATER)
    xmin, ymin, xmax, ymax = m.bounds
    W, H = xmax - xmin, ymax - ymin
    L = _nice_length(W)
    x0, y0 = xmin + 0.05 * W, ymin + 0.05 * H
    ax.add_patch(Rectangle((x0, y0), L, 0.012 * H, facecolor="k", edgecolor="k", zorder=6))
    ax.add_patch(Rectangle((x0 + L / 2, y0), L / 2, 0.012 * H, facecolor="white", edgecolor="k", zorder=7))
    ax.text(
        x0 + L / 2,
        y0 + 0.025 * H,
        f"{L:g} m",
        ha="center",
        va="bottom",
        fontsize=9,
        zorder=7,
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1},
    )
    nxp, nyp = xmax - 0.06 * W, ymax - 0.16 * H
    ax.annotate(
        "N",
        xy=(nxp, nyp + 0.10 * H),
        xytext=(nxp, nyp),
        ha="center",
        va="top",
        fontsize=10,
        fontweight="bold",
        zorder=7,
        arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.5},
    )
    scale = m.meta.get("scale")
    name = m.name.replace("-", " ").title()
    title = f"{panel} {name}"
    if isinstance(scale, (int, float)) and 0 < scale < 1:
        title += f" (model scale 1:{1 / scale:.0f})"
    ax.set_title(title.strip())
    attribution = m.meta.get("attribution")
    if attribution:
        ax.text(
            0.0,
            -0.13,
            "\n".join(textwrap.wrap(str(attribution), 95)),
            transform=ax.transAxes,
            fontsize=5.5,
            color="0.3",
            ha="left",
            va="top",
        )
    ax.plot([], [], "s", color=LAND, mec="0.35", ms=8, linestyle="none", label="land")
    ax.plot([], [], "s", color=WATER, mec="0.35", ms=8, linestyle="none", label="water")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return fig


# ---------------------------------------------------------------------------------------
# node-count statistics


def fig_node_counts(counts_by_map: Mapping[str, Sequence[int]], paper: Mapping[str, int] | None = None) -> Figure:
    """Node counts over sampler seeds, one panel per map, with the paper's value as a line.

    Parameters
    ----------
    counts_by_map : mapping of str to sequence of int
        Map name to the node counts of graphs built with different seeds.
    paper : mapping of str to int, optional
        The paper's node count per map name; default :data:`PAPER_NODE_COUNTS`.

    Returns
    -------
    matplotlib.figure.Figure
        Per map: a histogram of the counts, the seeds as a jittered strip, our mean (solid)
        and the paper's value (dashed red).
    """
    paper = PAPER_NODE_COUNTS if paper is None else paper
    names = list(counts_by_map)
    fig, axs = plt.subplots(1, len(names), figsize=(4.6 * len(names), 3.6), layout="constrained", squeeze=False)
    rng = np.random.default_rng(0)  # jitter of the strip only
    for ax, name in zip(axs[0], names):
        c = np.asarray(counts_by_map[name], dtype=float)
        ref = paper.get(name)
        lo, hi = float(c.min()), float(c.max())
        if ref is not None:
            lo, hi = min(lo, ref), max(hi, ref)
        width = max(1.0, math.ceil((hi - lo + 1) / 12))
        bins = np.arange(lo - width / 2, hi + width, width)
        counts, _, _ = ax.hist(c, bins=bins, color="#9ecae1", edgecolor=NODE_EDGE, label=f"ours ({len(c)} seeds)")
        top = max(1.0, float(np.max(counts)))
        ax.plot(c, -0.08 * top + 0.04 * top * rng.uniform(-1, 1, len(c)), "|", color=NODE_EDGE, ms=8)
        mean = float(c.mean())
        sd = float(c.std(ddof=1)) if len(c) > 1 else 0.0
        ax.axvline(mean, color="k", lw=1.5, label=f"our mean {mean:.1f} (sd {sd:.1f})")
        if ref is not None:
            ax.axvline(ref, color=ARROW_RED, lw=1.5, ls="--", label=f"paper {ref}")
        ax.axvspan(mean - sd, mean + sd, color="0.85", zorder=0, label=r"our mean $\pm$ sd")
        ax.set_ylim(-0.15 * top, 1.1 * top)
        ax.set_xlim(lo - 1.5 * width, hi + 1.5 * width)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_yticks([t for t in ax.get_yticks() if 0 <= t <= top])
        ax.set_xlabel("number of nodes")
        ax.set_ylabel("number of seeds")
        ax.set_title(f"{name}: nodes over {len(c)} sampler seeds")
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    return fig


# ---------------------------------------------------------------------------------------
# Fig. 7(c-e), 9(d-f): one closed-loop run
#
# =========================  ===============================================================
# function                   paper figure
# =========================  ===============================================================
# :func:`fig_trajectory`     Fig. 7(c), Fig. 9(d): trajectory, reference points, +x_t arrows
# :func:`fig_forces`         Fig. 7(d), Fig. 9(e): thruster forces with their bounds
# :func:`fig_speeds`         Fig. 7(e), Fig. 9(f): surge speed and yaw rate with their bounds
# :func:`fig_terminal_region`  terminal region Omega_alpha (eq. 10) and condition (12)
# :func:`fig_terminal_decay`   x^T P x and inputs under u = K x from the boundary of Omega_alpha
# =========================  ===============================================================

__all__ += [
    "PAPER_MPC_CPU_S",
    "fig_trajectory",
    "fig_forces",
    "fig_speeds",
    "fig_terminal_region",
    "fig_terminal_decay",
    "ellipse_projection",
]

#: Mean MPC CPU time per iteration reported by the paper (MATLAB, Intel i7 2.4 GHz):
#: Sec. V.A.1 ("t_CPU = 0.021 s", fully actuated) and Sec. V.B.1 ("t_CPU = 0.28 s", differential).
PAPER_MPC_CPU_S: dict[str, float] = {"fully-actuated": 0.021, "differential": 0.28}

TRAJ_GREEN = "#1a9641"
REF_ORANGE = "#ff8c00"
BOUND_DARK = "0.15"
R_BOUND_GREEN = "#2ca02c"
THRUSTER_COLORS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def _input_time(run: Any) -> np.ndarray:
    """Times (s) for a zero-order-hold step plot of the ``steps`` inputs: ``t_0 .. t_K``."""
    return np.asarray(run.t, dtype=float)[: run.steps + 1]


def _held(values: np.ndarray) -> np.ndarray:
    """Inputs held over ``[t_k, t_k+1)``, with the last value repeated for ``steps-post`` plots."""
    v = np.asarray(values, dtype=float)
    return np.concatenate([v, v[-1:]]) if len(v) else v


def fig_trajectory(
    mission: Any,
    run: Any,
    *,
    ax: Axes | None = None,
    ref_color: str = REF_PINK,
    panel: str = "",
    title: str | None = None,
    arrow_length: float | None = None,
    show_graph: bool = False,
    inset: bool = True,
    inset_half_width: float | None = None,
) -> Figure:
    """Fig. 7(c) / Fig. 9(d): the trajectory over the route, reference points and target frames.

    Parameters
    ----------
    mission : simulate.Mission
        Its map, graph and policy (``policy.route``, ``policy.route_refs()``, ``policy.rects``).
    run : simulate.Run
        The closed-loop run; ``run.X[:, :2]`` are the positions in m.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    ref_color : str, optional
        Colour of the reference points: pink in Fig. 7(c) (default), orange in Fig. 9(d)
        (:data:`REF_ORANGE`).
    panel : str, optional
        Panel letter prefix, e.g. ``"(c)"``.
    title : str, optional
        Axes title; default states the outcome and the simulated time.
    arrow_length : float, optional
        Length of the red ``+x_t`` arrows in m; default 5 % of the longer workspace side.
    show_graph : bool, optional
        Also draw every node of the graph, faintly.
    inset : bool, optional
        Add a magnified inset around the goal square (it is about 24 times smaller than a node).
    inset_half_width : float, optional
        Half width of the inset window in m; default 4 goal-square sides.

    Returns
    -------
    matplotlib.figure.Figure
        Map (obstacles grey), route rectangles (orange), trajectory (green), reference points,
        ``+x_t`` arrows (red), start (black circle), goal square (black outline) and goal point;
        axes in m, equal aspect.
    """
    m, pol = mission.map, mission.policy
    fig, ax = _new_map_axes(ax, m, size=6.6)

    refs, heads = pol.route_refs()
    xmin, ymin, xmax, ymax = m.bounds
    L = arrow_length if arrow_length is not None else 0.05 * max(xmax - xmin, ymax - ymin)

    def draw(a: Axes, lw_scale: float = 1.0, ms_scale: float = 1.0, length: float = L) -> None:
        draw_map(a, m)
        if show_graph:
            draw_rects(a, mission.graph.rects, facecolor="none", edgecolor="0.8", linewidth=0.4, zorder=1.5)
        body = [i for i in pol.route if i != pol.goal_id]
        draw_rects(
            a,
            pol.rects[body],
            facecolor=(0.96, 0.64, 0.35, 0.16),
            edgecolor=ROUTE_EDGE,
            linewidth=0.8 * lw_scale,
            zorder=2,
        )
        draw_rects(
            a,
            pol.rects[pol.goal_id],
            facecolor=(0.0, 0.0, 0.0, 0.06),
            edgecolor="k",
            linewidth=1.3 * lw_scale,
            zorder=4,
        )
        a.plot(run.X[:, 0], run.X[:, 1], "-", color=TRAJ_GREEN, lw=1.8 * lw_scale, zorder=5)
        a.plot(
            refs[:, 0],
            refs[:, 1],
            "o",
            color=ref_color,
            mec="k",
            mew=0.5,
            ms=4.5 * ms_scale,
            zorder=6,
            linestyle="none",
        )
        a.quiver(
            refs[:, 0],
            refs[:, 1],
            length * np.cos(heads),
            length * np.sin(heads),
            angles="xy",
            scale_units="xy",
            scale=1.0,
            color=ARROW_RED,
            width=0.005,
            headwidth=4,
            headlength=5,
            zorder=7,
        )
        a.plot(run.X[0, 0], run.X[0, 1], "o", color="k", ms=6, zorder=8, linestyle="none")
        a.plot(*pol.goal, "*", color="gold", mec="k", mew=0.6, ms=10 * ms_scale, zorder=8, linestyle="none")

    draw(ax)
    # legend proxies
    ax.plot([], [], "-", color=TRAJ_GREEN, lw=1.8, label="trajectory")
    ax.plot([], [], "o", color=ref_color, mec="k", mew=0.5, ms=5, linestyle="none", label="reference points")
    ax.plot([], [], linestyle="none", marker=r"$\rightarrow$", color=ARROW_RED, ms=12, label=r"target frame $+x_t$")
    ax.plot([], [], "s", color=(0.96, 0.64, 0.35, 0.5), mec=ROUTE_EDGE, ms=8, linestyle="none", label="route nodes")
    ax.plot(
        [],
        [],
        "s",
        color="white",
        mec="k",
        mew=1.3,
        ms=8,
        linestyle="none",
        label=f"goal square (side {pol.goal_side:.2f} m)",
    )
    ax.plot([], [], "*", color="gold", mec="k", ms=10, linestyle="none", label="goal point")
    ax.plot([], [], "o", color="k", ms=6, linestyle="none", label="start")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    if inset:
        hw = inset_half_width if inset_half_width is not None else 4.0 * pol.goal_side
        gx, gy = float(pol.goal[0]), float(pol.goal[1])
        axi = ax.inset_axes((1.10, 0.0, 0.42, 0.42))
        draw(axi, lw_scale=1.2, ms_scale=0.7, length=min(L, 0.3 * hw))
        axi.set_xlim(gx - hw, gx + hw)
        axi.set_ylim(gy - hw, gy + hw)
        axi.set_aspect("equal", adjustable="box")
        axi.tick_params(labelsize=7)
        axi.set_xlabel("")
        axi.set_ylabel("")
        axi.set_title("near the goal (magnified; x, y in m)", fontsize=8)
        ax.add_patch(
            Rectangle(
                (gx - hw, gy - hw), 2 * hw, 2 * hw, fill=False, edgecolor="0.3", linestyle=":", linewidth=1.0, zorder=9
            )
        )
    if title is None:
        outcome = "goal reached" if run.success else f"failed ({run.reason})"
        title = f"trajectory: {outcome} after {run.sim_time:.1f} s"
    ax.set_title(f"{panel} {title}".strip())
    return fig


def fig_forces(mission: Any, run: Any, *, which: str = "applied", panel: str = "", title: str | None = None) -> Figure:
    """Fig. 7(d) / Fig. 9(e): thruster forces ``F_j`` versus time with the thrust bounds.

    One stacked panel per thruster (shared time axis); the forces are drawn as held over each
    control interval (zero-order hold) and the vessel's bounds ``F_min``, ``F_max`` as dark
    dashed lines.

    Parameters
    ----------
    mission : simulate.Mission
        Its vessel (``thruster_names``, ``bounds.F_min``, ``bounds.F_max`` in N).
    run : simulate.Run
        The run; ``run.F_applied`` or ``run.F_cmd`` in N.
    which : {"applied", "cmd"}, optional
        Plot the forces applied to the plant (equal to the commanded ones in a noise-free run)
        or those computed by the MPC.
    panel : str, optional
        Panel letter prefix for the title, e.g. ``"(d)"``.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Axes ``t [s]`` and ``F_j [N]``.
    """
    if which not in ("applied", "cmd"):
        raise ValueError(f"which must be 'applied' or 'cmd', got {which!r}")
    v = mission.vessel
    b = v.bounds
    F = run.F_applied if which == "applied" else run.F_cmd
    t = _input_time(run)
    m = v.n_thrusters
    fig, axs = plt.subplots(m, 1, figsize=(8.8, 1.45 * m + 1.0), sharex=True, layout="constrained", squeeze=False)
    span = b.F_max - b.F_min
    for j, ax in enumerate(axs[:, 0]):
        name = v.thruster_names[j]
        ax.plot(
            t,
            _held(F[:, j]),
            drawstyle="steps-post",
            color=THRUSTER_COLORS[j % len(THRUSTER_COLORS)],
            lw=1.1,
            label=f"{name} ({which})",
        )
        for bound in (b.F_min, b.F_max):
            ax.axhline(bound, color=BOUND_DARK, ls="--", lw=1.1)
        ax.set_ylim(b.F_min - 0.12 * span, b.F_max + 0.12 * span)
        ax.set_ylabel(f"${name[0]}_{{{name[1:]}}}$ [N]" if name[1:].isdigit() else f"{name} [N]")
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("t [s]")
    axs[-1, 0].set_xlim(t[0], t[-1])
    for ax in axs[:, 0]:
        ax.plot([], [], color=BOUND_DARK, ls="--", label=f"bounds {b.F_min:g}, {b.F_max:g} N")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    if title is None:
        title = f"{'applied' if which == 'applied' else 'commanded'} thruster forces"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig


def fig_speeds(mission: Any, run: Any, *, panel: str = "", title: str | None = None, show_sway: bool = False) -> Figure:
    """Fig. 7(e) / Fig. 9(f): surge speed ``u`` and yaw rate ``r`` versus time with their bounds.

    Parameters
    ----------
    mission : simulate.Mission
        Its vessel's bounds (``u_min, u_max`` in m/s, ``r_min, r_max`` in rad/s).
    run : simulate.Run
        The run; ``run.X[:, 3]`` is ``u`` (m/s), ``run.X[:, 5]`` is ``r`` (rad/s).
    panel : str, optional
        Panel letter prefix for the title, e.g. ``"(e)"``.
    title : str, optional
        Figure title.
    show_sway : bool, optional
        Also draw the sway speed ``v`` (m/s) in the upper panel (not in the paper's figure).

    Returns
    -------
    matplotlib.figure.Figure
        Two stacked panels sharing ``t [s]``: ``u [m/s]`` with black dashed bounds and
        ``r [rad/s]`` with green dashed bounds, as in the paper.
    """
    b = mission.vessel.bounds
    t = np.asarray(run.t, dtype=float)
    fig, (au, ar) = plt.subplots(2, 1, figsize=(8.8, 4.6), sharex=True, layout="constrained")
    au.plot(t, run.X[:, 3], color="#1f77b4", lw=1.3, label="surge speed $u$")
    if show_sway:
        au.plot(t, run.X[:, 4], color="0.55", lw=1.0, label="sway speed $v$")
    for bound in (b.u_min, b.u_max):
        au.axhline(bound, color="k", ls="--", lw=1.1)
    au.plot([], [], color="k", ls="--", label=f"$u$ bounds\n{b.u_min:g}, {b.u_max:g} m/s")
    su = b.u_max - b.u_min
    au.set_ylim(b.u_min - 0.1 * su, b.u_max + 0.1 * su)
    au.set_ylabel("u [m/s]")
    au.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    au.grid(alpha=0.3)
    ar.plot(t, run.X[:, 5], color="#d62728", lw=1.3, label="yaw rate $r$")
    for bound in (b.r_min, b.r_max):
        ar.axhline(bound, color=R_BOUND_GREEN, ls="--", lw=1.1)
    ar.plot([], [], color=R_BOUND_GREEN, ls="--", label=f"$r$ bounds\n{b.r_min:g}, {b.r_max:g} rad/s")
    sr = b.r_max - b.r_min
    ar.set_ylim(b.r_min - 0.1 * sr, b.r_max + 0.1 * sr)
    ar.set_ylabel("r [rad/s]")
    ar.set_xlabel("t [s]")
    ar.set_xlim(t[0], t[-1])
    ar.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ar.grid(alpha=0.3)
    if title is None:
        title = "surge speed and yaw rate"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig


# ---------------------------------------------------------------------------------------
# terminal ingredients (notebook 03)

STATE_LABELS = (r"$x_e$ [m]", r"$y_e$ [m]", r"$\psi_e$ [rad]", r"$u$ [m/s]", r"$v$ [m/s]", r"$r$ [rad/s]")


def ellipse_projection(P: np.ndarray, level: float, idx: Sequence[int], n: int = 241) -> np.ndarray:
    """Boundary of the projection (shadow) of ``{x : x^T P x <= level}`` onto coordinates ``idx``.

    The projection of the ellipsoid onto a coordinate plane is the ellipse
    ``{z : z^T S^{-1} z <= level}`` with ``S = (P^{-1})[idx, idx]``.

    Parameters
    ----------
    P : (n, n) ndarray
        Symmetric positive definite matrix.
    level : float
        Level of the ellipsoid.
    idx : sequence of two int
        The two coordinates kept.
    n : int, optional
        Number of boundary points.

    Returns
    -------
    (n, 2) ndarray
        Closed boundary polyline in the units of the kept coordinates.
    """
    i = list(idx)
    S = np.linalg.inv(P)[np.ix_(i, i)]
    L = np.linalg.cholesky(S)
    th = np.linspace(0.0, 2 * np.pi, n)
    return math.sqrt(level) * (np.column_stack([np.cos(th), np.sin(th)]) @ L.T)


def fig_terminal_region(
    ti: Any,
    vessel: Any,
    *,
    n_rays: int = 2000,
    seed: int = 1,
    levels: np.ndarray | None = None,
    n_show: int = 40,
    extra_rays: np.ndarray | None = None,
    extra_label: str = "given ray",
) -> Figure:
    """The terminal region ``Omega_alpha`` (10) and the Chen–Allgöwer condition behind ``alpha``.

    Panels (a) and (b): projections (shadows) of ``Omega_alpha`` and ``Omega_alpha_1`` onto the
    ``(x_e, y_e)`` and ``(u, r)`` planes; (b) also shows the ``u`` and ``r`` bounds, the yaw-rate
    bound being the one that fixes ``alpha_1``.  Panel (c): along ``n_rays`` random rays
    ``x = sqrt(c) d`` (``d^T P d = 1``), the normalised condition value
    ``g(x) / (x^T P x)`` with ``g(x) = x^T P phi(x) - kappa x^T P x`` (1/s) versus the level
    ``c = x^T P x``: the maximum over the rays, ``n_show`` single rays, and the levels
    ``alpha`` and ``alpha_1``.  Condition (12) requires ``g <= 0`` on all of ``Omega_alpha``;
    for small ``c`` the value tends to ``-kappa`` (the linear part).

    Parameters
    ----------
    ti : terminal.TerminalIngredients
        ``K``, ``P``, ``kappa``, ``alpha_1``, ``alpha``.
    vessel : Vessel
        The vessel (nonlinear dynamics and bounds).
    n_rays : int, optional
        Number of random rays in panel (c).
    seed : int, optional
        Seed of the rays (use one different from the library's sample to see fresh rays).
    levels : (k,) array_like, optional
        Levels of panel (c); default logarithmic from ``alpha / 100`` to ``4 alpha_1``.
    n_show : int, optional
        Rays drawn individually in panel (c).
    extra_rays : (k, 6) ndarray, optional
        Further ray directions (any length; normalised to ``d^T P d = 1``) drawn in red in
        panel (c), e.g. the worst direction found by a local search.
    extra_label : str, optional
        Legend label of ``extra_rays``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .terminal import ca_condition

    P, a, a1, kap = ti.P, float(ti.alpha), float(ti.alpha_1), float(ti.kappa)
    b = vessel.bounds
    fig, axs = plt.subplots(1, 3, figsize=(14.5, 4.6), layout="constrained")
    for ax, idx, name in ((axs[0], (0, 1), "(a) position error"), (axs[1], (3, 5), "(b) surge speed and yaw rate")):
        for lev, color, lab, ls in (
            (a1, "#6a3d9a", r"$\Omega_{\alpha_1}$", "--"),
            (a, "#1f5fa8", r"$\Omega_\alpha$", "-"),
        ):
            e = ellipse_projection(P, lev, idx)
            ax.fill(e[:, 0], e[:, 1], color=color, alpha=0.12 if ls == "-" else 0.05)
            ax.plot(e[:, 0], e[:, 1], color=color, ls=ls, lw=1.6, label=f"{lab} (level {lev:.3g})")
        ax.set_xlabel(STATE_LABELS[idx[0]])
        ax.set_ylabel(STATE_LABELS[idx[1]])
        ax.set_title(f"{name}: projection")
        ax.grid(alpha=0.3)
        ax.set_aspect("equal", adjustable="datalim")
    # bounds in (u, r): the view is the shadow of Omega_alpha_1 with a margin; bounds inside it are drawn
    ax = axs[1]
    e1 = ellipse_projection(P, a1, (3, 5))
    ext_u = 1.3 * float(np.max(np.abs(e1[:, 0])))
    ext_r = 1.3 * float(np.max(np.abs(e1[:, 1])))
    for rb in (b.r_min, b.r_max):
        if abs(rb) < ext_r:
            ax.axhline(rb, color=R_BOUND_GREEN, ls="--", lw=1.2)
    if min(abs(b.r_min), abs(b.r_max)) < ext_r:
        ax.plot([], [], color=R_BOUND_GREEN, ls="--", label=f"$r$ bounds {b.r_min:g}, {b.r_max:g} rad/s")
    for ub in (b.u_min, b.u_max):
        if abs(ub) < ext_u:
            ax.axvline(ub, color="k", ls="--", lw=1.2)
    if min(abs(b.u_min), abs(b.u_max)) < ext_u:
        ax.plot([], [], color="k", ls="--", label=f"$u$ bounds {b.u_min:g}, {b.u_max:g} m/s")
    else:
        ax.text(
            0.02,
            0.02,
            f"$u$ bounds {b.u_min:g}, {b.u_max:g} m/s: outside the view",
            transform=ax.transAxes,
            fontsize=8,
            color="0.3",
            ha="left",
            va="bottom",
        )
    ax.set_xlim(-ext_u, ext_u)
    ax.set_ylim(-ext_r, ext_r)
    ax.set_aspect("auto")
    for ax in axs[:2]:
        ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    # (c) condition along rays
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n_rays, P.shape[0]))
    d = z / np.sqrt(np.einsum("ij,jk,ik->i", z, P, z))[:, None]
    lv = np.geomspace(a / 100, 4 * a1, 120) if levels is None else np.asarray(levels, dtype=float)
    A_K = ti.A + ti.B @ ti.K
    vals = np.empty((len(lv), n_rays))
    for k, c in enumerate(lv):
        vals[k] = ca_condition(vessel, ti.K, A_K, P, kap, math.sqrt(c) * d) / c
    ax = axs[2]
    for j in range(min(n_show, n_rays)):
        ax.plot(lv, vals[:, j], color="0.7", lw=0.6, zorder=1)
    ax.plot([], [], color="0.7", lw=0.6, label=f"{min(n_show, n_rays)} single rays")
    ax.plot(lv, vals.max(axis=1), color="k", lw=2.0, zorder=3, label=f"max over {n_rays} random rays")
    if extra_rays is not None:
        e = np.atleast_2d(np.asarray(extra_rays, dtype=float))
        e = e / np.sqrt(np.einsum("ij,jk,ik->i", e, P, e))[:, None]
        ev = np.array([ca_condition(vessel, ti.K, A_K, P, kap, math.sqrt(c) * e) / c for c in lv])
        for j in range(len(e)):
            ax.plot(lv, ev[:, j], color="#e6550d", lw=2.0, ls="-.", zorder=4, label=extra_label if j == 0 else None)
    ax.axhline(0.0, color=ARROW_RED, lw=1.2, zorder=2, label="condition limit 0")
    ax.axhline(-kap, color="0.4", ls=":", lw=1.2, label=rf"$-\kappa$ = {-kap:.3f} 1/s")
    ax.axvline(a, color="#1f5fa8", lw=1.4, label=rf"$\alpha$ = {a:.3g}")
    ax.axvline(a1, color="#6a3d9a", ls="--", lw=1.4, label=rf"$\alpha_1$ = {a1:.3g}")
    ax.set_xscale("log")
    ax.set_xlabel(r"level $c = \tilde x^\top P \tilde x$")
    ax.set_ylabel(r"$(\tilde x^\top P\varphi(\tilde x) - \kappa\, \tilde x^\top P \tilde x)\,/\,c$ [1/s]")
    ax.set_title("(c) Chen–Allgöwer condition along rays")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return fig


def fig_terminal_decay(t: np.ndarray, X: np.ndarray, F: np.ndarray, ti: Any, vessel: Any) -> Figure:
    """Invariance of ``Omega_alpha`` and the cost bound (12) under ``F = K x~`` (nonlinear vessel).

    Parameters
    ----------
    t : (n,) ndarray
        Times in s (uniform or not).
    X : (k, n, 6) ndarray
        ``k`` trajectories of the error state ``[x_e, y_e, psi_e, u, v, r]`` (m, m, rad, m/s,
        m/s, rad/s), started on the boundary of ``Omega_alpha``.
    F : (k, n, m) ndarray
        The forces ``K x~`` along them in N.
    ti : terminal.TerminalIngredients
        ``P``, ``Q``, ``R``, ``alpha``.
    vessel : Vessel
        For the thrust bounds and thruster names.

    Returns
    -------
    matplotlib.figure.Figure
        (a) ``x~^T P x~ / alpha`` versus time (log scale); (b) the range of each thruster force
        over the runs, with the bounds (or a note when they lie outside the view); (c) the cost accumulated over ``[0, t_end]``,
        ``J = int (x~^T Q x~ + F^T R F) dt`` (trapezoid rule), divided by ``x~_0^T P x~_0``:
        eq. (12) requires this ratio to be at most 1.
    """
    b = vessel.bounds
    V = np.einsum("knj,jl,knl->kn", X, ti.P, X)
    stage = np.einsum("knj,jl,knl->kn", X, ti.Q, X) + np.einsum("knj,jl,knl->kn", F, ti.R, F)
    J = np.sum(0.5 * (stage[:, 1:] + stage[:, :-1]) * np.diff(t)[None, :], axis=1)
    ratio = J / V[:, 0]
    fig, (av, af, aj) = plt.subplots(
        1, 3, figsize=(15, 4.2), layout="constrained", gridspec_kw={"width_ratios": [1.0, 1.0, 0.7]}
    )
    for k in range(len(X)):
        av.plot(t, V[k] / ti.alpha, color="#1f5fa8", lw=0.8, alpha=0.5)
    av.plot([], [], color="#1f5fa8", lw=0.8, label=f"{len(X)} runs from $\\partial\\Omega_\\alpha$")
    av.axhline(1.0, color=ARROW_RED, lw=1.0, label=r"boundary $\tilde x^\top P \tilde x = \alpha$")
    av.set_yscale("log")
    av.set_xlabel("t [s]")
    av.set_ylabel(r"$\tilde x^\top P \tilde x \,/\, \alpha$")
    av.set_title(r"(a) $\tilde x^\top P \tilde x$ under $F = K\tilde x$")
    av.set_xlim(t[0], t[-1])
    av.grid(alpha=0.3, which="both")
    av.legend(fontsize=8, loc="lower left")
    m = F.shape[2]
    for j in range(m):
        color = THRUSTER_COLORS[j % len(THRUSTER_COLORS)]
        lo, hi = F[:, :, j].min(axis=0), F[:, :, j].max(axis=0)
        af.fill_between(t, lo, hi, color=color, alpha=0.18, lw=0)
        af.plot(t, lo, color=color, lw=0.9)
        af.plot(t, hi, color=color, lw=0.9, label=f"{vessel.thruster_names[j]}: range over runs")
    fmax = float(np.max(np.abs(F)))
    view = max(1.25 * fmax, 1e-9)
    inside_view = [bd for bd in (b.F_min, b.F_max) if abs(bd) <= view]
    for bound in inside_view:
        af.axhline(bound, color=BOUND_DARK, ls="--", lw=1.1)
    if inside_view:
        af.plot([], [], color=BOUND_DARK, ls="--", label=f"bounds {b.F_min:g}, {b.F_max:g} N")
        view = max(view, 1.08 * max(abs(b.F_min), abs(b.F_max)))
    else:
        af.text(
            0.02,
            0.02,
            f"thrust bounds {b.F_min:g}, {b.F_max:g} N lie outside the view (max |F| = {fmax:.2f} N)",
            transform=af.transAxes,
            fontsize=8,
            color="0.2",
            ha="left",
            va="bottom",
        )
    af.set_ylim(-view, view)
    af.set_xlim(t[0], min(t[-1], 10.0))
    af.set_xlabel("t [s]")
    af.set_ylabel("F [N]")
    af.set_title(r"(b) thruster forces $F = K\tilde x$")
    af.grid(alpha=0.3)
    af.legend(fontsize=8, ncol=2, loc="upper right")
    aj.hist(ratio, bins=20, color="#9ecae1", edgecolor=NODE_EDGE)
    aj.yaxis.set_major_locator(MaxNLocator(integer=True))
    aj.axvline(1.0, color=ARROW_RED, lw=1.2, label="bound (12): 1")
    aj.set_xlim(min(0.0, float(ratio.min())), max(1.1, 1.05 * float(ratio.max())))
    aj.set_xlabel(r"$J_{[0,t_{end}]} \,/\, \tilde x_0^\top P \tilde x_0$")
    aj.set_ylabel("number of runs")
    aj.set_title(f"(c) cost bound (12), max {float(ratio.max()):.3f}")
    aj.legend(fontsize=8, loc="upper left")
    aj.grid(alpha=0.3)
    return fig


# ---------------------------------------------------------------------------------------
# Monte Carlo studies (notebooks 05 and 07): Fig. 8 and Fig. 10
#
# :func:`fig_mc_trajectories`    Fig. 8(a) / Fig. 10(a): successful runs, failures' end points
# :func:`fig_noisy_vs_nominal`   Fig. 8(b) / Fig. 10(b): one noisy run (red) vs the nominal run (dashed blue)
# :func:`fig_forces_cmd_applied` Fig. 8(c) / Fig. 10(c): commanded vs applied forces, saturation limits

__all__ += ["PAPER_SUCCESS", "FAILURE_MARKERS", "fig_mc_trajectories", "fig_noisy_vs_nominal", "fig_forces_cmd_applied"]

#: Monte Carlo outcomes reported by the paper as ``(successes, runs)`` under thrust noise of
#: SNR = 1 with 25 N saturation: Sec. V.A.2 (fully actuated, 8 failures in 1000 runs, 99.2 %)
#: and Sec. V.B.2 (differential, 29 failures in 1000 runs, 97.1 %).
PAPER_SUCCESS: dict[str, tuple[int, int]] = {"fully-actuated": (992, 1000), "differential": (971, 1000)}

#: Marker, colour and label of a failed run's end point, by :data:`simulate.OUTCOMES` reason.
FAILURE_MARKERS: dict[str, tuple[str, str, str]] = {
    "collision": ("X", "#d62728", "collision (in an obstacle)"),
    "left_workspace": ("^", "#9467bd", "left the workspace"),
    "timeout": ("s", "#ff7f0e", "timeout"),
    "solver": ("D", "k", "solver failure"),
}

NOMINAL_BLUE = "#1f5fa8"
NOISY_RED = "#d62728"
SAT_BLACK = "k"


def _draw_route_context(ax: Axes, mission: Any, lw_scale: float = 1.0) -> None:
    """Map, faint graph nodes, the route's rectangles (orange) and the goal square (black)."""
    pol = mission.policy
    draw_map(ax, mission.map)
    draw_rects(ax, mission.graph.rects, facecolor="none", edgecolor="0.82", linewidth=0.35 * lw_scale, zorder=1.5)
    body = [i for i in pol.route if i != pol.goal_id]
    draw_rects(
        ax,
        pol.rects[body],
        facecolor=(0.96, 0.64, 0.35, 0.16),
        edgecolor=ROUTE_EDGE,
        linewidth=0.8 * lw_scale,
        zorder=2,
    )
    draw_rects(
        ax, pol.rects[pol.goal_id], facecolor=(0.0, 0.0, 0.0, 0.06), edgecolor="k", linewidth=1.2 * lw_scale, zorder=4
    )


def _start_goal(ax: Axes, mission: Any, label: bool = True) -> None:
    sc, pol = mission.scenario, mission.policy
    ax.plot(
        sc.start[0], sc.start[1], "o", color="k", ms=6, zorder=9, linestyle="none", label="start" if label else None
    )
    ax.plot(
        *pol.goal,
        "*",
        color="gold",
        mec="k",
        mew=0.6,
        ms=11,
        zorder=9,
        linestyle="none",
        label=f"goal (square of side {pol.goal_side:.2f} m)" if label else None,
    )


def fig_mc_trajectories(
    mission: Any,
    paths: Mapping[int, np.ndarray],
    results: Sequence[Mapping[str, Any]],
    *,
    panel: str = "",
    title: str | None = None,
    color: str = TRAJ_GREEN,
    alpha: float | None = None,
    linewidth: float = 0.6,
    ax: Axes | None = None,
) -> Figure:
    """Fig. 8(a) / Fig. 10(a): every successful Monte Carlo trajectory; failures' end points by reason.

    Parameters
    ----------
    mission : simulate.Mission
        Its map, graph and policy (route rectangles, goal square) are drawn underneath.
    paths : mapping of int to (k, 2) ndarray
        Positions in m of each run, by seed (e.g. the decimated paths of a study's
        ``trajectories/seed_NNNNNN.npy``); the last row is where the run ended.
    results : sequence of dict
        ``results.csv`` rows (:func:`mpcgraph_lib.montecarlo.read_results`) with ``seed``,
        ``success`` and ``reason``; a row without a path is counted but not drawn.
    panel : str, optional
        Panel letter prefix, e.g. ``"(a)"``.
    title : str, optional
        Axes title; default states the number of successful runs.
    color : str, optional
        Colour of the successful trajectories.
    alpha : float, optional
        Opacity of each trajectory; default decreases with the number of runs (0.5 for a few,
        0.05 for a thousand), so that the density shows.
    linewidth : float, optional
        Line width of each trajectory in points.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Axes in m, equal aspect; the legend counts the successes and each failure reason.
    """
    from matplotlib.collections import LineCollection

    fig, ax = _new_map_axes(ax, mission.map, size=6.6)
    _draw_route_context(ax, mission)
    ok = [r for r in results if int(r["success"])]
    failed = [r for r in results if not int(r["success"])]
    segs = [np.asarray(paths[int(r["seed"])], dtype=float) for r in ok if int(r["seed"]) in paths]
    a = alpha if alpha is not None else float(min(0.5, max(0.05, 4.0 / max(1, len(segs)))))
    if segs:
        ax.add_collection(LineCollection(segs, colors=color, linewidths=linewidth, alpha=a, zorder=5))
    ax.plot([], [], "-", color=color, lw=1.5, label=f"{len(ok)} successful runs")
    by_reason: dict[str, list[np.ndarray]] = {}
    for r in failed:
        p = paths.get(int(r["seed"]))
        if p is not None and len(p):
            by_reason.setdefault(str(r["reason"]), []).append(np.asarray(p, dtype=float)[-1])
    n_reason: dict[str, int] = {}
    for r in failed:
        n_reason[str(r["reason"])] = n_reason.get(str(r["reason"]), 0) + 1
    for reason, n in sorted(n_reason.items()):
        marker, mcolor, text = FAILURE_MARKERS.get(reason, ("o", "0.3", reason))
        pts = np.array(by_reason.get(reason, np.zeros((0, 2)))).reshape(-1, 2)
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            marker,
            color=mcolor,
            mec="k",
            mew=0.5,
            ms=7,
            zorder=10,
            linestyle="none",
            label=f"end of failed run: {text} ({n})",
        )
    if not failed:
        ax.plot([], [], linestyle="none", label="failed runs: none")
    _start_goal(ax, mission)
    ax.plot([], [], "s", color=(0.96, 0.64, 0.35, 0.5), mec=ROUTE_EDGE, ms=8, linestyle="none", label="route nodes")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    if title is None:
        title = f"{len(ok)} of {len(results)} runs reach the goal"
    ax.set_title(f"{panel} {title}".strip())
    return fig


def fig_noisy_vs_nominal(
    mission: Any,
    noisy: Any,
    nominal: Any,
    *,
    panel: str = "",
    title: str | None = None,
    inset: bool = True,
    inset_half_width: float | None = None,
    ax: Axes | None = None,
) -> Figure:
    """Fig. 8(b) / Fig. 10(b): one noisy run (red) against the noise-free run (dashed blue).

    Parameters
    ----------
    mission : simulate.Mission
        Its map, graph and policy are drawn underneath.
    noisy : simulate.Run
        The run with thrust noise; ``noisy.X[:, :2]`` are positions in m.
    nominal : simulate.Run
        The noise-free run of the same mission.
    panel : str, optional
        Panel letter prefix, e.g. ``"(b)"``.
    title : str, optional
        Axes title; default states the largest distance of the noisy path from the noise-free
        path (the distance of each noisy position to the nearest noise-free position).
    inset : bool, optional
        Add a magnified inset around the noisy position farthest from the noise-free path (the
        noise is hard to see at map scale).
    inset_half_width : float, optional
        Half width of the inset window in m; default 4 % of the longer workspace side, at least
        three times that largest distance.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Axes in m, equal aspect.
    """
    fig, ax = _new_map_axes(ax, mission.map, size=6.6)
    from scipy.spatial import cKDTree

    n = min(len(noisy.X), len(nominal.X))
    gap, near = cKDTree(nominal.X[:, :2]).query(noisy.X[:, :2]) if n else (np.zeros(0), np.zeros(0, int))
    k = int(np.argmax(gap)) if n else 0
    dmax = float(gap[k]) if n else 0.0

    def draw(a: Axes, lw_scale: float = 1.0) -> None:
        _draw_route_context(a, mission, lw_scale)
        a.plot(nominal.X[:, 0], nominal.X[:, 1], "--", color=NOMINAL_BLUE, lw=1.6 * lw_scale, zorder=6)
        a.plot(noisy.X[:, 0], noisy.X[:, 1], "-", color=NOISY_RED, lw=1.1 * lw_scale, zorder=7)
        _start_goal(a, mission, label=False)

    draw(ax)
    snr = "" if noisy.snr is None else f", SNR = {noisy.snr:g}"
    ax.plot([], [], "-", color=NOISY_RED, lw=1.1, label=f"noisy run (seed {noisy.seed}{snr}): {noisy.reason}")
    ax.plot([], [], "--", color=NOMINAL_BLUE, lw=1.6, label=f"noise-free run: {nominal.reason}")
    _start_goal(ax, mission)
    ax.plot([], [], "s", color=(0.96, 0.64, 0.35, 0.5), mec=ROUTE_EDGE, ms=8, linestyle="none", label="route nodes")
    if inset and n:
        xmin, ymin, xmax, ymax = mission.map.bounds
        hw = inset_half_width if inset_half_width is not None else max(0.04 * max(xmax - xmin, ymax - ymin), 3 * dmax)
        j = int(near[k])
        cx = 0.5 * (noisy.X[k, 0] + nominal.X[j, 0])
        cy = 0.5 * (noisy.X[k, 1] + nominal.X[j, 1])
        axi = ax.inset_axes((1.10, 0.0, 0.42, 0.42))
        draw(axi, lw_scale=1.2)
        axi.plot(
            [noisy.X[k, 0], nominal.X[j, 0]],
            [noisy.X[k, 1], nominal.X[j, 1]],
            "o-",
            color="0.2",
            ms=3,
            lw=0.8,
            zorder=8,
        )
        axi.set_xlim(cx - hw, cx + hw)
        axi.set_ylim(cy - hw, cy + hw)
        axi.set_aspect("equal", adjustable="box")
        axi.tick_params(labelsize=7)
        axi.set_xlabel("")
        axi.set_ylabel("")
        axi.set_title(f"largest distance {dmax:.2f} m, at t = {float(noisy.t[k]):.1f} s (x, y in m)", fontsize=8)
        ax.add_patch(
            Rectangle(
                (cx - hw, cy - hw), 2 * hw, 2 * hw, fill=False, edgecolor="0.3", linestyle=":", linewidth=1.0, zorder=9
            )
        )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    if title is None:
        title = f"noisy vs noise-free run (largest distance between the paths {dmax:.2f} m)"
    ax.set_title(f"{panel} {title}".strip())
    return fig


def fig_forces_cmd_applied(
    mission: Any,
    run: Any,
    saturation: float,
    *,
    panel: str = "",
    title: str | None = None,
    show_mpc_bounds: bool = True,
) -> Figure:
    """Fig. 8(c) / Fig. 10(c): per thruster, the MPC's (commanded) and the applied forces versus time.

    Parameters
    ----------
    mission : simulate.Mission
        Its vessel (thruster names, MPC thrust bounds ``F_min``, ``F_max`` in N).
    run : simulate.Run
        A noisy run: ``run.F_cmd`` (computed by the MPC) and ``run.F_applied`` (noisy and
        saturated) in N, held over each sampling interval.
    saturation : float
        Actuator saturation in N, drawn as black dashed lines at ``+-saturation``.
    panel : str, optional
        Panel letter prefix, e.g. ``"(c)"``.
    title : str, optional
        Figure title.
    show_mpc_bounds : bool, optional
        Also draw the MPC's thrust bounds as thin grey dotted lines.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per thruster sharing ``t [s]``; ``F_j [N]``.
    """
    v = mission.vessel
    b = v.bounds
    t = _input_time(run)
    m = v.n_thrusters
    width = 8.8 if run.steps <= 800 else 11.5  # long runs: wider, so that the switching shows
    fig, axs = plt.subplots(m, 1, figsize=(width, 1.6 * m + 1.0), sharex=True, layout="constrained", squeeze=False)
    lim = 1.15 * max(saturation, float(np.max(np.abs(run.F_applied))) if run.steps else saturation)
    for j, ax in enumerate(axs[:, 0]):
        name = v.thruster_names[j]
        ax.plot(
            t,
            _held(run.F_applied[:, j]),
            drawstyle="steps-post",
            color=NOISY_RED,
            lw=0.6,
            alpha=0.75,
            label="applied (noisy, saturated)",
        )
        ax.plot(
            t, _held(run.F_cmd[:, j]), drawstyle="steps-post", color=NOMINAL_BLUE, lw=1.2, label="calculated by the MPC"
        )
        for s in (-saturation, saturation):
            ax.axhline(s, color=SAT_BLACK, ls="--", lw=1.1)
        ax.plot([], [], color=SAT_BLACK, ls="--", label=f"saturation $\\pm${saturation:g} N")
        if show_mpc_bounds:
            for bound in (b.F_min, b.F_max):
                ax.axhline(bound, color="0.5", ls=":", lw=0.9)
            ax.plot([], [], color="0.5", ls=":", label=f"MPC bounds {b.F_min:g}, {b.F_max:g} N")
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"${name[0]}_{{{name[1:]}}}$ [N]" if name[1:].isdigit() else f"{name} [N]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    axs[-1, 0].set_xlabel("t [s]")
    if run.steps:
        axs[-1, 0].set_xlim(t[0], t[-1])
    if title is None:
        title = f"calculated and applied thruster forces (seed {run.seed})"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig
