"""Shared look of every figure: the colour constants and :func:`savefig`."""

from __future__ import annotations

from pathlib import Path

from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

__all__ = [
    "OBSTACLE_GREY",
    "LAND",
    "WATER",
    "NODE_EDGE",
    "NODE_FILL",
    "ROUTE_FACE",
    "ROUTE_EDGE",
    "GOAL_FACE",
    "GOAL_SQUARE_FACE",
    "REF_PINK",
    "ARROW_RED",
    "TRAJ_GREEN",
    "REF_ORANGE",
    "BOUND_DARK",
    "R_BOUND_GREEN",
    "THRUSTER_COLORS",
    "NOMINAL_BLUE",
    "NOISY_RED",
    "SAT_BLACK",
    "SURGE_BLUE",
    "YAW_RED",
    "OMEGA_BLUE",
    "OMEGA1_PURPLE",
    "WORST_ORANGE",
    "PARENT_FACE",
    "CHILD_FACE",
    "DIRECTION2_PURPLE",
    "translucent",
    "savefig",
]

OBSTACLE_GREY = "0.62"
LAND = "#d9c29a"
WATER = "#cfe3f3"
NODE_EDGE = "#1f5fa8"
NODE_FILL = "#9ecae1"
ROUTE_FACE = "#f4a259"
ROUTE_EDGE = "#b3541e"
GOAL_FACE = "#2a9d4b"
GOAL_SQUARE_FACE = (0.0, 0.0, 0.0, 0.06)
REF_PINK = "#e75480"
ARROW_RED = "#d62728"

TRAJ_GREEN = "#1a9641"
REF_ORANGE = "#ff8c00"
BOUND_DARK = "0.15"
R_BOUND_GREEN = "#2ca02c"
THRUSTER_COLORS = ("#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")

NOMINAL_BLUE = "#1f5fa8"
NOISY_RED = "#d62728"
SAT_BLACK = "k"

SURGE_BLUE = "#1f77b4"
YAW_RED = "#d62728"

OMEGA_BLUE = "#1f5fa8"
OMEGA1_PURPLE = "#6a3d9a"
WORST_ORANGE = "#e6550d"

PARENT_FACE = "#dbe9f6"
CHILD_FACE = "#fde5cf"
DIRECTION2_PURPLE = "#6a3d9a"


def translucent(color: str, alpha: float) -> tuple[float, float, float, float]:
    """A colour of this module as an RGBA tuple with the given opacity (fills, legend swatches).

    Parameters
    ----------
    color : str
        A matplotlib colour, e.g. :data:`ROUTE_FACE`.
    alpha : float
        Opacity in [0, 1].

    Returns
    -------
    tuple of float
        ``(r, g, b, alpha)``, each in [0, 1].
    """
    return to_rgba(color, alpha)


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
