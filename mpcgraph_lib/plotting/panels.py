"""Building blocks shared by the map panels: the route context, start and goal markers, the
legend outside the axes, the magnified inset, the panel title.

Each is drawn one way here, so Fig. 7, 8, 9 and 10 show the same things the same way.  All
coordinates are in m in the map's frame (x east, y north).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Rectangle

from .maps import draw_rects
from .style import ARROW_RED, GOAL_SQUARE_FACE, ROUTE_EDGE, ROUTE_FACE, translucent

__all__ = [
    "draw_route",
    "route_legend",
    "draw_targets",
    "targets_legend",
    "draw_start_goal",
    "outside_legend",
    "OUTSIDE_WIDTH",
    "add_inset",
    "panel_title",
]

#: Opacity of the route rectangles' fill in the run figures (Fig. 7c, 8, 9d, 10).
ROUTE_ALPHA = 0.16


def draw_route(
    ax: Axes,
    policy: Any,
    graph_rects: np.ndarray | None = None,
    *,
    lw_scale: float = 1.0,
    route_alpha: float = ROUTE_ALPHA,
    goal_face: Any = GOAL_SQUARE_FACE,
) -> None:
    """The route context: faint graph nodes, the route's rectangles (orange), the goal square.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes (a map panel).
    policy : Policy
        ``policy.route`` (node ids, goal square last) and ``policy.rects`` (m).
    graph_rects : (n, 4) ndarray, optional
        Every node of the graph in m, drawn faintly underneath; ``None`` draws none.
    lw_scale : float, optional
        Factor on every line width (an inset draws thicker lines).
    route_alpha : float, optional
        Opacity of the route rectangles' fill.
    goal_face : color, optional
        Fill of the goal square (default a light grey veil; Fig. 7b fills it green).
    """
    if graph_rects is not None:
        draw_rects(ax, graph_rects, facecolor="none", edgecolor="0.8", linewidth=0.4 * lw_scale, zorder=1.5)
    body = [i for i in policy.route if i != policy.goal_id]
    draw_rects(
        ax,
        policy.rects[body],
        facecolor=translucent(ROUTE_FACE, route_alpha),
        edgecolor=ROUTE_EDGE,
        linewidth=0.8 * lw_scale,
    )
    draw_rects(ax, policy.rects[policy.goal_id], facecolor=goal_face, edgecolor="k", linewidth=1.2 * lw_scale, zorder=4)


def route_legend(ax: Axes, alpha: float = 0.5) -> None:
    """Legend entry of the route rectangles (a swatch of their colours).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    alpha : float, optional
        Opacity of the swatch's fill (stronger than the fill itself, so it reads at legend size).
    """
    ax.plot(
        [], [], "s", color=translucent(ROUTE_FACE, alpha), mec=ROUTE_EDGE, ms=8, linestyle="none", label="route nodes"
    )


def draw_targets(ax: Axes, policy: Any, color: str, length: float, *, ms: float = 4.5, zorder: float = 6) -> None:
    """The route's reference points and their target frames' ``+x_t`` arrows (red).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    policy : Policy
        ``policy.route_refs()``: reference points in m and headings in rad.
    color : str
        Colour of the reference points.
    length : float
        Arrow length in m.
    ms : float, optional
        Marker size of the reference points in points.
    zorder : float, optional
        Drawing order of the points; the arrows lie one above.
    """
    refs, heads = policy.route_refs()
    ax.plot(refs[:, 0], refs[:, 1], "o", color=color, mec="k", mew=0.5, ms=ms, zorder=zorder, linestyle="none")
    ax.quiver(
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
        zorder=zorder + 1,
    )


def targets_legend(ax: Axes, color: str) -> None:
    """Legend entries of :func:`draw_targets`: the reference points and the ``+x_t`` arrows.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    color : str
        Colour of the reference points.
    """
    ax.plot([], [], "o", color=color, mec="k", mew=0.5, ms=5, linestyle="none", label="reference points")
    ax.plot([], [], linestyle="none", marker=r"$\rightarrow$", color=ARROW_RED, ms=12, label=r"target frame $+x_t$")


def draw_start_goal(
    ax: Axes,
    start: Any,
    goal: Any,
    *,
    goal_label: str | None = None,
    start_label: str | None = None,
    ms_scale: float = 1.0,
    zorder: float = 8,
) -> None:
    """The start (black circle) and the goal point (gold star).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    start, goal : (2,) array_like
        Positions in m.
    goal_label, start_label : str, optional
        Legend labels; ``None`` adds no legend entry.
    ms_scale : float, optional
        Factor on the star's marker size (smaller in an inset).
    zorder : float, optional
        Drawing order of both markers.
    """
    ax.plot(start[0], start[1], "o", color="k", ms=6, zorder=zorder, linestyle="none", label=start_label)
    ax.plot(
        goal[0],
        goal[1],
        "*",
        color="gold",
        mec="k",
        mew=0.6,
        ms=11 * ms_scale,
        zorder=zorder,
        linestyle="none",
        label=goal_label,
    )


#: Width in inches a map figure adds for :func:`outside_legend` and :func:`add_inset` beside the map.
OUTSIDE_WIDTH = 3.6


def outside_legend(ax: Axes) -> None:
    """The legend of ``ax`` to the right of the axes, top-aligned.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes whose labelled artists make the legend.
    """
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)


def add_inset(ax: Axes, centre: Any, half_width: float, draw: Callable[[Axes], None], title: str) -> Axes:
    """A magnified square window of a map panel, below its outside legend, marked on the panel.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The map panel.
    centre : (2,) array_like
        Centre of the window in m.
    half_width : float
        Half side of the window in m.
    draw : callable
        ``draw(inset_axes)`` draws the content (usually what the panel shows, with thicker lines).
    title : str
        Title of the inset.

    Returns
    -------
    matplotlib.axes.Axes
        The inset axes.
    """
    cx, cy, hw = float(centre[0]), float(centre[1]), float(half_width)
    axi = ax.inset_axes((1.10, 0.0, 0.42, 0.42))
    draw(axi)
    axi.set_xlim(cx - hw, cx + hw)
    axi.set_ylim(cy - hw, cy + hw)
    axi.set_aspect("equal", adjustable="box")
    axi.tick_params(labelsize=7)
    axi.set_xlabel("")
    axi.set_ylabel("")
    axi.set_title(title, fontsize=8)
    ax.add_patch(
        Rectangle(
            (cx - hw, cy - hw), 2 * hw, 2 * hw, fill=False, edgecolor="0.3", linestyle=":", linewidth=1.0, zorder=9
        )
    )
    return axi


def panel_title(ax: Axes, panel: str, title: str, **kw: Any) -> None:
    """Title ``"<panel> <title>"`` (the panel letter may be empty).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    panel : str
        Panel letter, e.g. ``"(c)"``, or ``""``.
    title : str
        The title.
    **kw
        :meth:`~matplotlib.axes.Axes.set_title` keywords.
    """
    ax.set_title(f"{panel} {title}".strip(), **kw)
