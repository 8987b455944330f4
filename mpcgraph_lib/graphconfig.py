"""Settings of the sparse neighborhood graph: :class:`GraphConfig`, the stopping rule's failure
run (eq. 13), and the settings a map (and a vessel) imply (:func:`config_for_map`,
:func:`derived_settings`).

All lengths are in m in the map's frame (x east, y north); areas in m^2.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from .errors import ConfigError
from .maps import Map

__all__ = [
    "GraphConfig",
    "GraphOverrides",
    "config_for_map",
    "clearance_radius",
    "check_graph_defaults",
    "derived_settings",
    "DerivedSettings",
    "required_failures",
]


def required_failures(pc: float, alpha: float) -> int:
    """Run of successive failures that stops sampling, eq. (13).

    Parameters
    ----------
    pc : float
        Confidence P_c in (0, 1).
    alpha : float
        Coverage fraction alpha in (0, 1).

    Returns
    -------
    int
        ``m* = ceil(ln(1 - pc) / ln(alpha) - 1)`` (at least 1).
    """
    for nm, v in (("pc", pc), ("alpha", alpha)):
        if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
            raise ConfigError(f"{nm} must lie strictly between 0 and 1, got {v!r}")
    m = math.log(1.0 - pc) / math.log(alpha) - 1.0
    return max(1, math.ceil(m - 1e-9))


@dataclass(frozen=True)
class GraphConfig:
    """Settings of graph generation.

    Attributes
    ----------
    pc : float
        Confidence P_c of the stopping rule (13).
    alpha : float
        Coverage fraction alpha of the stopping rule (13).
    delta : float or None
        Expansion step and grid cell side in m; ``None``: 1 % of the longer workspace side.
    max_side : float or None
        Longest side a node may have, in m; ``None``: ``max_side_frac`` of the longer side.
    max_side_frac : float
        Used when ``max_side`` is ``None``.
    min_side_cells : int
        Side of the smallest admissible seed square, in cells (odd; 1 = one cell).
    gamma : float
        Weight of the reciprocal overlap area in the edge cost (14), in m^3.
    clearance : float
        Obstacles are inflated by this distance in m before rasterising.
    max_samples : int
        Hard cap on counted samples (guards maps where coverage cannot converge).
    repair : bool
        Run the repair phase after the paper's sampling (see
        :mod:`~mpcgraph_lib.connectivity`): within each part of the water eroded by the
        clearance need, the graph's components are joined and required points covered.
        ``False``: the paper's method alone.
    vessel_width : float or None
        Width in m the vessel needs besides ``clearance`` on either side (its beam, or
        twice the NMPC's rectangle margin if that is larger); the clearance need is
        ``vessel_width / 2 + clearance + footprint_radius``.  ``None``: one expansion step
        ``delta``.
    footprint_radius : float
        Radius in m of the vessel's footprint (:mod:`~mpcgraph_lib.footprint`): the free
        water is shrunk by it before the rectangles are grown, so every point of every
        rectangle lies at least this far from land and the workspace's edge, and the repair
        phase's clearance need includes it.  0 (the default): the paper's setting, where
        only the vessel's centre is kept in the water.  Set from the vessel by a scenario
        whose ``footprint`` is ``"hull"``, not by a map's ``graph_defaults``.
    """

    pc: float = 0.99
    alpha: float = 0.97
    delta: float | None = None
    max_side: float | None = None
    max_side_frac: float = 0.2
    min_side_cells: int = 1
    gamma: float = 1.0
    clearance: float = 0.0
    max_samples: int = 2_000_000
    repair: bool = True
    vessel_width: float | None = None
    footprint_radius: float = 0.0

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first setting of a wrong type or out of range.

        Ranges (beyond them a graph is either meaningless or overflows): ``pc``, ``alpha`` in
        (0, 1); ``delta``, ``max_side`` (or ``None``) in [1e-6, 1e9] m; ``max_side_frac`` in
        (0, 1]; ``min_side_cells`` an odd integer in [1, 10001]; ``gamma`` in [0, 1e12] m^3;
        ``clearance`` and ``footprint_radius`` in [0, 1e9] m; ``max_samples`` an integer in
        [1, 1e9].
        """
        for nm in ("pc", "alpha"):
            _check_real(nm, getattr(self, nm), 0.0, 1.0, "", open_low=True, open_high=True)
        required_failures(self.pc, self.alpha)
        for nm in ("delta", "max_side"):
            if getattr(self, nm) is not None:
                _check_real(nm, getattr(self, nm), 1e-6, 1e9, " m")
        _check_real("max_side_frac", self.max_side_frac, 0.0, 1.0, "", open_low=True)
        _check_int("min_side_cells", self.min_side_cells, 1, 10_001)
        if self.min_side_cells % 2 != 1:
            raise ConfigError(f"min_side_cells must be an odd positive integer, got {self.min_side_cells!r}")
        _check_real("gamma", self.gamma, 0.0, 1e12, " m^3")
        _check_real("clearance", self.clearance, 0.0, 1e9, " m")
        _check_real("footprint_radius", self.footprint_radius, 0.0, 1e9, " m")
        _check_int("max_samples", self.max_samples, 1, 1_000_000_000)
        if not isinstance(self.repair, bool):
            raise ConfigError(f"repair must be true or false, got {self.repair!r}")
        if self.vessel_width is not None:
            _check_real("vessel_width", self.vessel_width, 1e-6, 1e9, " m")


def clearance_radius(config: GraphConfig, delta: float) -> float:
    """The vessel's clearance need r = vessel_width / 2 + clearance + footprint_radius in m (water is eroded by it).

    Parameters
    ----------
    config : GraphConfig
        The settings (``vessel_width``, ``clearance``, ``footprint_radius``).
    delta : float
        The resolved expansion step in m (the width when ``config.vessel_width`` is ``None``).

    Returns
    -------
    float
    """
    width = config.vessel_width if config.vessel_width is not None else delta
    return width / 2 + config.clearance + config.footprint_radius


@dataclass(frozen=True)
class GraphOverrides:
    """Graph settings a scenario sets on top of its map's ``graph_defaults``.

    Each field is a :class:`GraphConfig` field of the same name and unit; ``None`` (the
    default) leaves it to the map's ``graph_defaults`` or to :class:`GraphConfig`'s default
    (see :func:`config_for_map`).  A dictionary of the same keys is accepted by
    :meth:`from_dict`.

    Attributes
    ----------
    pc, alpha : float or None
        Confidence and coverage of the stopping rule (13).
    delta, max_side : float or None
        Expansion step and largest node side in m.
    max_side_frac : float or None
        Largest node side as a fraction of the longer workspace side.
    min_side_cells : int or None
        Smallest seed square side in cells.
    gamma : float or None
        Weight of the reciprocal overlap area in eq. (14), m^3.
    clearance : float or None
        Obstacle inflation in m.
    repair : bool or None
        Run the repair phase.
    vessel_width : float or None
        Width in m the vessel needs besides the clearance.
    """

    pc: float | None = None
    alpha: float | None = None
    delta: float | None = None
    max_side: float | None = None
    max_side_frac: float | None = None
    min_side_cells: int | None = None
    gamma: float | None = None
    clearance: float | None = None
    repair: bool | None = None
    vessel_width: float | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GraphOverrides:
        """Overrides from a dictionary of :class:`GraphConfig` field names; an unknown key is a one-line error.

        Parameters
        ----------
        d : dict
            Setting name to value (units as in :class:`GraphConfig`).

        Returns
        -------
        GraphOverrides
        """
        known = {f.name for f in fields(cls)}
        if not isinstance(d, dict) or not set(d) <= known:
            raise ConfigError(f"graph settings must be an object with keys from {sorted(known)}, got {d!r}")
        return cls(**d)

    def as_dict(self) -> dict[str, Any]:
        """The settings that are set (not ``None``), as keyword arguments of :func:`config_for_map`."""
        return {k: v for k, v in asdict(self).items() if v is not None}


def _check_real(
    name: str, v: Any, lo: float, hi: float, unit: str, open_low: bool = False, open_high: bool = False
) -> None:
    """A real number (not a bool) within ``lo .. hi`` (bounds open as asked), else a one-line error."""
    ok = isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
    ok = ok and (v > lo if open_low else v >= lo) and (v < hi if open_high else v <= hi)
    if not ok:
        interval = f"{'(' if open_low else '['}{lo:g}, {hi:g}{')' if open_high else ']'}"
        raise ConfigError(f"{name} must be a number in {interval}{unit}, got {v!r}")


def _check_int(name: str, v: Any, lo: int, hi: int) -> None:
    """An integer (not a bool) within ``lo .. hi``, else a one-line error."""
    if not (isinstance(v, numbers.Integral) and not isinstance(v, bool) and lo <= v <= hi):
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], got {v!r}")


_TUNABLE = (
    "pc",
    "alpha",
    "delta",
    "max_side",
    "max_side_frac",
    "min_side_cells",
    "gamma",
    "clearance",
    "repair",
    "vessel_width",
)


def _check_graph_default_keys(defaults: Any) -> None:
    if not isinstance(defaults, dict) or not set(defaults) <= set(_TUNABLE):
        raise ConfigError(f"graph_defaults must be an object with keys from {_TUNABLE}, got {defaults!r}")


def check_graph_defaults(defaults: Any) -> GraphConfig:
    """Validate a map file's ``graph_defaults`` on their own, as :func:`config_for_map` does.

    ``mpcgraph map import`` calls this before it writes a map, so that what it writes the map
    loader accepts, and what the loader refuses it refuses first with the same words.

    Parameters
    ----------
    defaults : dict
        Setting name (from :class:`GraphConfig`) to value, lengths in m.

    Returns
    -------
    GraphConfig
        The defaults over :class:`GraphConfig`'s own.

    Raises
    ------
    ConfigError
        An unknown key, or a value of a wrong type or out of :meth:`GraphConfig.validate`'s
        range; the error's :attr:`~mpcgraph_lib.errors.MpcGraphError.arguments` names the key.
    """
    _check_graph_default_keys(defaults)
    cfg = GraphConfig(**defaults)
    try:
        cfg.validate()
    except ConfigError as exc:
        named = tuple(k for k in defaults if str(exc).startswith(k + " "))
        raise ConfigError(str(exc), arguments=named) from None
    return cfg


def config_for_map(m: Map, vessel: Any = None, **overrides: Any) -> GraphConfig:
    """The graph settings for a map: defaults, then the map's ``graph_defaults``, then overrides.

    A map file may carry a top-level ``graph_defaults`` object (e.g. ``{"delta": 1.0,
    "max_side": 40.0}`` in m) with settings suited to its scale; ``None`` overrides are
    ignored, so command-line options can be passed straight through.

    Parameters
    ----------
    m : Map
        The map.
    vessel : Vessel, optional
        The vessel: its beam (m) is the ``vessel_width`` unless the map or an override
        sets one; for a map without ``graph_defaults`` for ``delta`` and ``max_side`` (and
        no override of them), both come from :func:`derived_settings`.
    **overrides
        Any :class:`GraphConfig` field.

    Returns
    -------
    GraphConfig
    """
    fields: dict[str, Any] = {}
    defaults = m.meta.get("graph_defaults", {})
    try:
        _check_graph_default_keys(defaults)
    except ConfigError as exc:
        raise ConfigError(f"map {m.name!r}: {exc}") from None
    if vessel is not None:
        fields["vessel_width"] = float(vessel.beam)
        given = {k for k, v in overrides.items() if v is not None} | set(defaults)
        if not {"delta", "max_side"} & given:
            d = derived_settings(m, vessel)
            fields.update(delta=d.delta, max_side=d.max_side)
    fields.update(defaults)
    for k, v in overrides.items():
        if k not in GraphConfig.__dataclass_fields__:
            raise ConfigError(f"unknown graph setting {k!r}")
        if v is not None:
            fields[k] = v
    cfg = GraphConfig(**fields)
    try:
        cfg.validate()
    except ConfigError as exc:
        from_file = [k for k in defaults if overrides.get(k) is None]
        if any(str(exc).startswith(k + " ") for k in from_file):
            raise ConfigError(f"map {m.name!r}: graph_defaults: {exc}") from None
        raise
    return cfg


@dataclass(frozen=True)
class DerivedSettings:
    """Grid step and largest node side derived from a map and a vessel.

    Attributes
    ----------
    delta : float
        Expansion step in m.
    max_side : float
        Largest node side in m.
    narrowest_passage_m : float
        Width in m of the narrowest passage that splits the water into two large parts
        (at least ``(4 L)^2`` each, L the vessel length); the extent when none does.
    """

    delta: float
    max_side: float
    narrowest_passage_m: float


def derived_settings(m: Map, vessel: Any) -> DerivedSettings:
    """The grid step and largest node side for a map without ``graph_defaults``.

    ``delta`` is a third of the narrowest passage between large parts of the water (so that
    it is at least three cells wide on the sampling grid), at most 1 % of the longer
    workspace side and at least half the vessel's beam; ``max_side`` is 20 % of the longer
    side but at least four vessel lengths and four cells.  The narrowest passage comes from
    the distance transform of the water on a 500-cell raster: the least distance to land at
    which the water first falls apart into two parts of at least ``(4 L)^2``, doubled.

    Parameters
    ----------
    m : Map
        The map (m).
    vessel : Vessel
        The vessel (``length`` and ``beam`` in m).

    Returns
    -------
    DerivedSettings
    """
    from scipy import ndimage

    xmin, ymin, xmax, ymax = m.bounds
    extent = max(xmax - xmin, ymax - ymin)
    h = extent / 500
    xs = xmin + (np.arange(max(2, math.ceil((xmax - xmin) / h))) + 0.5) * h
    ys = ymin + (np.arange(max(2, math.ceil((ymax - ymin) / h))) + 0.5) * h
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    dist = ndimage.distance_transform_edt(np.pad(m.is_free(X, Y), 1), sampling=h)[1:-1, 1:-1]
    big = (4 * vessel.length) ** 2 / h**2  # cells
    narrowest = extent
    for t in np.geomspace(h, max(float(dist.max()), 2 * h), 40):
        lab, n = ndimage.label(dist >= t)
        sizes = np.bincount(lab.ravel())[1:]
        if np.count_nonzero(sizes >= big) > 1:
            narrowest = 2 * float(t)
            break
    delta = max(min(0.01 * extent, narrowest / 3), vessel.beam / 2)
    max_side = max(0.2 * extent, 4 * vessel.length, 4 * delta)
    return DerivedSettings(float(delta), float(max_side), narrowest)
