"""Graph figures: node generation (Fig. 2), edge cost (Fig. 3), graph and route (Fig. 7(a-b), 9(b-c)), node counts."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

from ..graph import (
    Expansion,
    GraphConfig,
    GridReady,
    NeighborhoodGraph,
    Sample,
    SeedSquare,
    edge_cost,
    node_generation,
)
from ..maps import Map
from .maps import draw_map, draw_rects, map_figure
from .panels import (
    OUTSIDE_WIDTH,
    draw_route,
    draw_start_goal,
    draw_targets,
    outside_legend,
    panel_title,
    route_legend,
    targets_legend,
)
from .style import (
    ARROW_RED,
    CHILD_FACE,
    DIRECTION2_PURPLE,
    GOAL_FACE,
    NODE_EDGE,
    NODE_FILL,
    PARENT_FACE,
    REF_PINK,
    ROUTE_EDGE,
    translucent,
)

__all__ = [
    "PAPER_NODE_COUNTS",
    "PAPER_ROUTE_NODES",
    "NodeGenerationSteps",
    "node_generation_steps",
    "fig02_node_generation",
    "fig03_edge_cost",
    "fig_graph",
    "fig_route",
    "fig_node_counts",
]

#: Node counts reported by the paper: Sec. V.A.1 / Fig. 7(a) ("a total of 114 nodes") on the
#: four-obstacle map and Sec. V.B.1 / Fig. 9(b) ("255 nodes") on Pearl Harbor.
PAPER_NODE_COUNTS: dict[str, int] = {"four-obstacles": 114, "pearl-harbor": 255}
#: Route lengths reported by the paper: Sec. V.A.1 / Fig. 7(b) (14 nodes) and Sec. V.B.1 /
#: Fig. 9(c) (21 nodes), goal square included.
PAPER_ROUTE_NODES: dict[str, int] = {"four-obstacles": 14, "pearl-harbor": 21}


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
        Position of the sample among the sampler's draws for this seed (0 = first draw).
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
    """Seed square and expanded rectangle of one node, as :func:`mpcgraph_lib.graph.build_graph` grows it.

    The steps are those of :func:`mpcgraph_lib.graph.node_generation` for ``seed``, so the node
    shown is a node of ``build_graph(m, config, seed)``.

    Parameters
    ----------
    m : Map
        The map.
    config : GraphConfig, optional
        Graph settings (default :class:`GraphConfig`).
    seed : int, optional
        Sampler seed.
    pick : {"visible", "first"}, optional
        ``"first"``: node 0 of the graph.  ``"visible"``: the first node whose expansion grows
        the square by at least ``min_growth_cells`` cells along *both* directions, so that
        Fig. 2(c) shows both steps; if none is found within ``max_draws`` samples, the one with
        the largest growth.
    min_growth_cells : int, optional
        Growth required per direction for ``pick="visible"``, in cells.
    max_draws : int, optional
        Samples (draws, redrawn ones included) examined for ``pick="visible"``.

    Returns
    -------
    NodeGenerationSteps
    """

    if pick not in ("visible", "first"):
        raise ValueError(f"pick must be 'visible' or 'first', got {pick!r}")
    best: tuple[int, NodeGenerationSteps] | None = None
    delta, draws, sample, square = (0.0, 0.0), 0, None, None
    for step in node_generation(m, config, seed):
        if isinstance(step, GridReady):
            delta = (step.grid.dx, step.grid.dy)
        elif isinstance(step, Sample):
            if draws >= max_draws:
                break
            sample, draws = (step, draws), draws + 1
        elif isinstance(step, SeedSquare):
            square = step
        elif isinstance(step, Expansion) and step.direction == 2 and sample is not None and square is not None:
            first_axis = 1 - step.axis
            steps = NodeGenerationSteps(
                q_rand=np.array(sample[0].point),
                cell=sample[0].cell,
                square=square.rect,
                rect=step.rect,
                first_axis=first_axis,
                sample_index=sample[1],
                delta=delta,
            )
            sq, c = square.cells, step.cells
            growth = min((c[2] - c[0]) - (sq[2] - sq[0]), (c[3] - c[1]) - (sq[3] - sq[1]))
            if pick == "first" or growth >= min_growth_cells:
                return steps
            if best is None or growth > best[0]:
                best = (growth, steps)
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
    draw_rects(ax, st.square, facecolor=NODE_FILL, edgecolor=NODE_EDGE, linewidth=1.4, alpha=0.8, zorder=3)
    ax.plot(*st.q_rand, marker="x", color=ARROW_RED, ms=8, mew=2, zorder=5, linestyle="none", label=r"$q_{rand}$")
    side = st.square[2] - st.square[0]
    ax.set_title(f"(b) square node around $q_{{rand}}$ (side {side:.2f} m)")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    # (c) expansion along directions 1 and 2
    ax = axs[2]
    draw_rects(ax, st.rect, facecolor=NODE_FILL, edgecolor=NODE_EDGE, linewidth=1.4, alpha=0.8, zorder=3)
    draw_rects(ax, st.square, facecolor="none", edgecolor="k", linewidth=1.0, linestyle="--", zorder=4)
    ax.plot(*st.q_rand, marker="x", color=ARROW_RED, ms=8, mew=2, zorder=5, linestyle="none")
    sq, rc = st.square, st.rect
    scx, scy = (sq[0] + sq[2]) / 2, (sq[1] + sq[3]) / 2
    tol = 1e-9
    for number, axis in (("1", st.first_axis), ("2", 1 - st.first_axis)):
        color = ARROW_RED if number == "1" else DIRECTION2_PURPLE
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


def _draw_edge_terms(
    ax: Axes, ri: np.ndarray, rj: np.ndarray, o: np.ndarray, ref: np.ndarray, ci: np.ndarray, cj: np.ndarray
) -> None:
    """Both rectangles, their overlap and its centre, the nodes' centres and the two distance segments (m)."""
    draw_rects(ax, ri, facecolor=PARENT_FACE, edgecolor=NODE_EDGE, linewidth=1.6, zorder=2)
    draw_rects(ax, rj, facecolor=CHILD_FACE, edgecolor=ROUTE_EDGE, linewidth=1.6, alpha=0.85, zorder=2)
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


def _label_edge_terms(ax: Axes, ri: np.ndarray, rj: np.ndarray, o: np.ndarray, info: str) -> None:
    """The table of the cost's terms beside the axes, and the labels of the overlap and the nodes."""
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
    _draw_edge_terms(ax, ri, rj, o, ref, ci, cj)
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
    _label_edge_terms(ax, ri, rj, o, info)
    lo = np.minimum(ri[:2], rj[:2])
    hi = np.maximum(ri[2:], rj[2:])
    pad = 0.1 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - 1.6 * pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    outside_legend(ax)
    ax.set_title(r"edge cost (14): $d_i + d_{i+1} + \gamma / A_i$" + f" = {cost:.3f} m", fontsize=11)
    return fig


# ---------------------------------------------------------------------------------------
# Fig. 7(a-b), 9(b-c): graph and route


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
    fig, ax = map_figure(ax, m)
    draw_map(ax, m)
    draw_rects(ax, graph.rects, facecolor=translucent(NODE_EDGE, 0.10), edgecolor=NODE_EDGE, linewidth=0.6)
    panel_title(
        ax, panel, f"{graph.n_nodes} nodes generated ({len(graph.edges)} overlap edges)" if title is None else title
    )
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
    fig, ax = map_figure(ax, m, legend=OUTSIDE_WIDTH)
    draw_map(ax, m)
    draw_route(ax, policy, graph.rects, route_alpha=0.28, goal_face=GOAL_FACE)
    xmin, ymin, xmax, ymax = m.bounds
    L = arrow_length if arrow_length is not None else 0.04 * max(xmax - xmin, ymax - ymin)
    draw_targets(ax, policy, ref_color, L, ms=5)
    targets_legend(ax, ref_color)
    goal = f"goal (square of side {policy.goal_side:.2f} m)"
    draw_start_goal(ax, policy.start, policy.goal, goal_label=goal, start_label="start")
    route_legend(ax, 0.6)
    outside_legend(ax)
    panel_title(ax, panel, f"route of {len(policy.route)} nodes (goal square included)" if title is None else title)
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
        counts, _, _ = ax.hist(c, bins=bins, color=NODE_FILL, edgecolor=NODE_EDGE, label=f"ours ({len(c)} seeds)")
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
