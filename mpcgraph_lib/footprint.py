"""What of the vessel must stay in the water: its centre (the paper's setting) or its hull.

``"centre"``
    The paper's setting, kept by the built-in scenarios: the rectangles cover free water,
    the NMPC keeps the vessel's centre (the body origin) inside the active rectangle less
    its margin, and a run ends in ``collision`` / ``left_workspace`` when the centre does.
``"hull"``
    The default of every custom scenario: the free water is shrunk by the *footprint
    radius* (:func:`footprint_radius`, the disc about the body origin that holds the hull)
    before the rectangles are grown, so that every point of every rectangle lies at least
    that far from land; the repair phase's clearance need and the goal square use the same
    radius, and the outcome is tested with the hull polygon (:func:`hull_polygon`) at every
    sample (:class:`HullCheck`).

The hull's shape is :func:`mpcgraph_lib.recording.hull_outline` (the outline drawn in the
recordings), so what is drawn is what is tested.  Lengths in m; poses in the world frame
(x east, y north, heading ``psi`` in rad from x, counter-clockwise).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from .errors import check_choice
from .recording import hull_outline

__all__ = ["FOOTPRINTS", "check_footprint", "footprint_radius", "hull_polygon", "HullCheck"]

#: The footprint modes (``Scenario.footprint``, ``--footprint``).
FOOTPRINTS = ("centre", "hull")


def check_footprint(value: Any) -> str:
    """The footprint mode, checked.

    Parameters
    ----------
    value : object
        ``"centre"`` or ``"hull"``.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        Any other value (one line naming it).
    """
    return check_choice("footprint", value, FOOTPRINTS)


def footprint_radius(length: float, beam: float) -> float:
    """Radius in m of the smallest disc about the body origin that holds the hull outline.

    The outline (:func:`~mpcgraph_lib.recording.hull_outline`) has its bow at ``length / 2``
    and a square stern at ``(-length / 2, +-beam / 2)``, so the radius is
    ``hypot(length / 2, beam / 2)``: a little more than half the length (0.644 m for
    CyberShip II's 1.255 m x 0.29 m), so that the disc holds the polygon the outcome tests.

    Parameters
    ----------
    length, beam : float
        Hull length and beam in m.

    Returns
    -------
    float
    """
    return float(np.max(np.hypot(*hull_outline(length, beam).T)))


def hull_polygon(length: float, beam: float, x: float, y: float, psi: float) -> Any:
    """The hull outline at a pose, as a shapely polygon in the world frame.

    Parameters
    ----------
    length, beam : float
        Hull length and beam in m.
    x, y : float
        Position of the body origin in m.
    psi : float
        Heading in rad.

    Returns
    -------
    shapely.Polygon
    """
    body = hull_outline(length, beam)
    c, s = math.cos(psi), math.sin(psi)
    world = body @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return shapely.Polygon(world)


class HullCheck:
    """The outcome test of the hull: does the hull at a pose meet land or leave the workspace?

    Exact shapely tests on the map's prepared geometry; a shortcut skips them while the
    footprint disc lies inside a rectangle already checked to keep it clear of land.

    Parameters
    ----------
    map : Map
        The map (its geometry is prepared on load).
    length, beam : float
        Hull length and beam in m.
    """

    def __init__(self, map: Any, length: float, beam: float) -> None:
        self.map = map
        self.length, self.beam = float(length), float(beam)
        self.radius = footprint_radius(length, beam)

    def clear_rects(self, rects: np.ndarray) -> np.ndarray:
        """Whether each rectangle keeps the footprint disc of any centre inside it clear of land.

        Every point of the rectangle lies inside the workspace at least :attr:`radius` from
        its edge and at least that far from every obstacle.

        Parameters
        ----------
        rects : (n, 4) array
            ``[xmin, ymin, xmax, ymax]`` in m.

        Returns
        -------
        (n,) bool ndarray
        """
        m = self.map
        boxes = shapely.box(*np.asarray(rects, dtype=float).T)
        ok = shapely.covers(m.workspace, boxes) & ~shapely.dwithin(m.workspace.boundary, boxes, self.radius)
        if not m.obstacles.is_empty:
            ok &= ~shapely.dwithin(m.obstacles, boxes, self.radius)
        return np.asarray(ok)

    def outcome(self, x: float, y: float, psi: float) -> str | None:
        """``"collision"`` when the hull meets an obstacle, ``"left_workspace"`` when it leaves the workspace.

        Parameters
        ----------
        x, y : float
            Position of the body origin in m.
        psi : float
            Heading in rad.

        Returns
        -------
        str or None
            ``None`` when the whole hull is in free water.
        """
        hull = hull_polygon(self.length, self.beam, x, y, psi)
        if shapely.intersects(self.map.obstacles, hull):
            return "collision"
        if not shapely.covers(self.map.workspace, hull):
            return "left_workspace"
        return None
