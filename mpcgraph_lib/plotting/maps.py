"""Map panels: the building blocks :func:`draw_map` and :func:`draw_rects`, and Fig. 9(a).

Every map panel is drawn in the map's local metric frame (x east, y north, in m) with equal aspect.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from shapely.geometry import MultiPolygon, Polygon

from ..maps import Map
from .style import (
    LAND,
    NODE_EDGE,
    OBSTACLE_GREY,
    WATER,
)

__all__ = ["draw_map", "draw_rects", "map_figure", "fig09a_map"]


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


def map_figure(ax: Axes | None, m: Map, size: float = 6.0, legend: float = 0.0) -> tuple[Figure, Axes]:
    """The figure and axes of a map panel: ``ax`` and its figure, or a new figure sized to the map.

    Parameters
    ----------
    ax : matplotlib.axes.Axes or None
        Axes to draw into; ``None`` creates a figure.
    m : Map
        The map (its bounds in m set the figure's aspect).
    size : float, optional
        Width of the map in a new figure in inches.
    legend : float, optional
        Width in inches added to a new figure for a legend (and inset) outside the axes, so that
        the map keeps its size beside them.

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    if ax is not None:
        return ax.figure, ax
    xmin, ymin, xmax, ymax = m.bounds
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-12)
    fig, ax = plt.subplots(figsize=(size + legend, max(3.0, size * aspect * 0.95)), layout="constrained")
    return fig, ax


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
    fig, ax = map_figure(ax, m)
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
