"""The paper's two scenarios as data: map, vessel, start, goal, graph seed and MPC settings.

``fully-actuated``
    Sec. V.A: CyberShip II with four thrusters on the four-obstacle arena.
``differential``
    Sec. V.B: the differential-thrust USV in Pearl Harbor (1:50 model scale), with our
    0.4 m rectangle margin (tuned against noise collisions, ``docs/decisions.md``).
``differential-paper``
    The same with the 2 cm rectangle margin of the fully actuated scenario: the paper states
    no tightening, so this is the paper's setting as far as it is known.

A scenario is one frozen dataclass; :func:`get_scenario` returns it by name and
:func:`custom_scenario` builds one for a user's map and vessel.

What must stay in the water is the scenario's ``footprint`` (:mod:`~mpcgraph_lib.footprint`):
the built-in scenarios keep the paper's setting, ``"centre"`` (the vessel's centre in the
rectangle with its margin); a custom scenario defaults to ``"hull"`` (the free water shrunk
by the hull's footprint radius, the hull polygon tested at every sample), whatever map it
names.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .errors import ConfigError
from .graphconfig import GraphOverrides
from .ocp import MPCConfig
from .sea import Sea
from .trajectory import TrajectoryConfig
from .vessels import Vessel

__all__ = [
    "Scenario",
    "SCENARIOS",
    "get_scenario",
    "custom_scenario",
    "with_replan_error",
    "mpc_weights",
    "SeedSpread",
    "median_graph_seed",
    "scenario_graph",
    "footprint_summary",
]


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a mission.

    Attributes
    ----------
    name : str
        Scenario name.
    map : str
        Built-in map name or GeoJSON path.
    vessel : str
        Built-in vessel name or TOML path.
    start : tuple of float
        Initial pose ``(x, y, psi)`` in m, m, rad; the vessel starts at rest.
    goal : tuple of float
        Goal point ``(x, y)`` in m.
    graph_seed : int
        Seed of the graph sampler (one graph for all runs of a study).
    graph : GraphOverrides
        Graph settings on top of the map's ``graph_defaults`` (a dictionary of
        :class:`~mpcgraph_lib.graph.GraphConfig` field names is converted).
    mpc : MPCConfig
        NMPC settings.
    t_max : float
        Time limit of a mission in s (timeout).
    plant_substeps : int
        RK4 sub-steps of the plant per control interval.
    saturation : float
        Thruster saturation of the noisy runs in N (paper: 25 N).
    noise_power : str
        How the thrust-noise power is measured: ``"pooled"`` over all thrusters or
        ``"per-thruster"`` (see :class:`~mpcgraph_lib.simulate.ActuatorNoise`).
    noise_hold : int
        Control intervals for which one noise draw is held (1: white at the sampling rate).
    trajectory : TrajectoryConfig
        Path, timing and recovery of the trajectory baseline (``--method trajectory``).
    footprint : str
        What must stay in the water (:mod:`~mpcgraph_lib.footprint`): ``"centre"`` (the
        paper's setting, the default here and of the built-in scenarios) or ``"hull"`` (the
        default of :func:`custom_scenario`).
    sea : Sea or None
        Ocean current and wind of the plant (:mod:`~mpcgraph_lib.sea`), unknown to the NMPC;
        ``None`` (the paper's setting): calm water.  A calm :class:`~mpcgraph_lib.sea.Sea`
        (no current, no wind) becomes ``None``.
    tracking : MPCConfig or None
        The trajectory baseline's own tracking NMPC settings (weights, horizon; its sampling
        time must be ``mpc.dt``), e.g. tuned for it (:mod:`~mpcgraph_lib.tuning`); ``None``:
        MPC-Graph's ``mpc``, as the baseline of notebook 10 has it.
    estimate : str
        What the NMPC knows of the sea (:mod:`~mpcgraph_lib.estimate`): ``"none"`` (the
        paper's setting, the default: unaware) or ``"current"`` (a current observer feeding
        the NMPC's prediction model).
    observer_tau : float
        Time constant in s of that observer (:class:`~mpcgraph_lib.estimate.CurrentObserver`),
        chosen by measurement for each built-in vessel (``docs/decisions.md``): 1 s, the
        default, for the fully actuated vessel; 10 s for the differential one, whose estimate
        the thrust noise otherwise swamps.  Without the estimate it acts on nothing and is no
        part of a study's identity.
    description : str
        Free text.
    """

    name: str
    map: str
    vessel: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    graph_seed: int = 0
    graph: GraphOverrides = field(default_factory=GraphOverrides)
    mpc: MPCConfig = field(default_factory=MPCConfig)
    t_max: float = 200.0
    plant_substeps: int = 10
    saturation: float = 25.0
    noise_power: str = "pooled"
    noise_hold: int = 1
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    footprint: str = "centre"
    sea: Sea | None = None
    tracking: MPCConfig | None = None
    estimate: str = "none"
    observer_tau: float = 1.0
    description: str = ""

    def __post_init__(self) -> None:
        from .footprint import check_footprint

        check_footprint(self.footprint)
        from .estimate import check_estimate, check_observer_tau

        if self.estimate != "none":
            check_estimate(self.estimate)
        check_observer_tau(self.observer_tau)
        if self.sea is not None and not isinstance(self.sea, Sea):
            raise ConfigError(f"sea must be a Sea or None, got {self.sea!r}", arguments=("sea",))
        if self.tracking is not None and not (isinstance(self.tracking, MPCConfig) and self.tracking.dt == self.mpc.dt):
            raise ConfigError(
                f"tracking must be None or an MPCConfig with the scenario's sampling time dt = {self.mpc.dt!r} s, "
                f"got {self.tracking!r}",
                arguments=("tracking",),
            )
        if self.sea is not None and self.sea.calm:  # calm water is the plant without a sea, bit for bit
            object.__setattr__(self, "sea", None)
        if isinstance(self.graph, dict):  # a dictionary of graph settings becomes typed overrides
            object.__setattr__(self, "graph", GraphOverrides.from_dict(self.graph))
        elif not isinstance(self.graph, GraphOverrides):
            raise ConfigError(f"graph must be GraphOverrides or a dict of graph settings, got {self.graph!r}")


SCENARIOS: dict[str, Scenario] = {
    "fully-actuated": Scenario(
        name="fully-actuated",
        map="four-obstacles",
        vessel="fully-actuated",
        start=(3.0, 3.0, float(np.pi / 4)),
        goal=(37.0, 37.0),
        graph_seed=11,
        # SPEED_ABS: SPEED's plans on this vessel for a quarter less time (docs/decisions.md)
        mpc=MPCConfig(horizon=20, dt=0.1, Q=(1.0, 1.0, 1.0, 0.1, 0.1, 0.1), terminal="lqr", qp_mode="speed_abs"),
        t_max=150.0,
        description="Paper Sec. V.A: fully actuated CyberShip II (4 thrusters) on the four-obstacle arena",
    ),
    "differential": Scenario(
        name="differential",
        map="pearl-harbor",
        vessel="differential",
        start=(118.0, 12.0, float(np.pi / 2)),
        goal=(170.0, 100.0),
        graph_seed=5,
        mpc=MPCConfig(
            horizon=40,
            dt=0.25,
            Q=(1.0, 1.0, 0.5, 0.1, 0.1, 0.1),
            terminal="lqr",
            terminal_scale=10.0,
            terminal_set=False,
            margin=(0.4, 0.01, 0.02),
        ),
        t_max=600.0,
        # the current observer's time constant: at 1 s the thrust noise swamps its estimate
        # (measured on tuning seeds, docs/decisions.md)
        observer_tau=10.0,
        # the baseline's reference speed: 1.2 m/s as in the arena (0.8 u_max there); at 2.4 m/s
        # the differential hull cannot follow the harbour's bends (see docs/decisions.md)
        trajectory=TrajectoryConfig(speed_fraction=0.4, replan_error=2.0),
        description="Paper Sec. V.B: differential-thrust USV (2 stern thrusters) in Pearl Harbor at 1:50",
    ),
}
SCENARIOS["differential-paper"] = replace(
    SCENARIOS["differential"],
    name="differential-paper",
    mpc=replace(SCENARIOS["differential"].mpc, margin=SCENARIOS["fully-actuated"].mpc.margin),
    description="Paper Sec. V.B with the fully actuated scenario's 2 cm rectangle margin (no tuned safety corridor)",
)


# Notebook 09's mission on a second real coastline: the fully actuated vessel from the outer harbour
# through the Narrows (5.5 m wide at 1:50) into Bedford Basin, on graph seed 0, which the paper's node
# generation alone leaves unconnected there (the repair phase, on by default, joins it).
SCENARIOS["halifax-fully-actuated"] = Scenario(
    name="halifax-fully-actuated",
    map="halifax-harbour",
    vessel="fully-actuated",
    start=(168.0, 116.0, float(3 * np.pi / 4)),
    goal=(90.0, 178.0),
    graph_seed=0,
    graph=GraphOverrides(),
    mpc=SCENARIOS["fully-actuated"].mpc,
    t_max=300.0,
    description="fully actuated CyberShip II through the Narrows of Halifax Harbour at 1:50",
)


def get_scenario(name: str) -> Scenario:
    """A built-in scenario.

    Parameters
    ----------
    name : str
        ``"fully-actuated"``, ``"differential"``, ``"differential-paper"`` or
        ``"halifax-fully-actuated"`` (notebook 09's mission in Halifax Harbour).

    Returns
    -------
    Scenario
    """
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ConfigError(f"unknown scenario {name!r} (choose from {', '.join(SCENARIOS)})") from None


def custom_scenario(
    map_name: str, vessel_name: str, start: tuple[float, float, float], goal: tuple[float, float], **overrides: Any
) -> Scenario:
    """A scenario for a user's map and vessel with default settings.

    Parameters
    ----------
    map_name : str
        Built-in map name or GeoJSON path.
    vessel_name : str
        Built-in vessel name or TOML path.
    start : (3,) tuple
        Initial pose ``(x, y, psi)`` in m, m, rad.
    goal : (2,) tuple
        Goal point ``(x, y)`` in m.
    **overrides
        Any other :class:`Scenario` field; ``footprint`` defaults to ``"hull"`` (the hull
        kept in the water, see :mod:`~mpcgraph_lib.footprint`), ``"centre"`` is the paper's
        setting.

    Returns
    -------
    Scenario
    """
    base = Scenario(
        name="custom", map=map_name, vessel=vessel_name, start=tuple(start), goal=tuple(goal), footprint="hull"
    )
    return replace(base, **overrides)


def with_replan_error(scenario: Scenario, replan_error: float | None) -> Scenario:
    """The scenario with the trajectory baseline's recovery threshold replaced.

    Parameters
    ----------
    scenario : Scenario
    replan_error : float or None
        Distance in m from the reference point beyond which the baseline plans again from the
        vessel's position; ``None``: never (no recovery).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        A threshold that is not a positive number of metres.
    """
    trajectory = replace(scenario.trajectory, replan_error=replan_error)
    trajectory.validate()
    return replace(scenario, trajectory=trajectory)


def mpc_weights(vessel: Vessel, config: MPCConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal stage weights of the NMPC for a vessel.

    Parameters
    ----------
    vessel : Vessel
    config : MPCConfig, optional
        Default: the defaults of :class:`MPCConfig`.

    Returns
    -------
    Q : (6,) ndarray
    R : (m,) ndarray
    """
    return (config or MPCConfig()).weights(vessel)


#: Sampler seeds the scenario graph seed is chosen from (:func:`median_graph_seed`).
SEED_CANDIDATES = 20


@dataclass(frozen=True)
class SeedSpread:
    """Graphs of one scenario over sampler seeds, and the seed the median rule picks.

    Attributes
    ----------
    seeds : tuple of int
        Sampler seeds tried.
    nodes : tuple of int
        Node count of each seed's graph.
    route_nodes : tuple of int or None
        Route length from the scenario's start to its goal (goal square included); ``None``
        where they are not connected.
    components : tuple of int
        Connected components of each graph.
    chosen : int
        The seed with the median node count among the connected seeds (the lower median for
        an even number, ties to the smaller seed).
    """

    seeds: tuple[int, ...]
    nodes: tuple[int, ...]
    route_nodes: tuple[int | None, ...]
    components: tuple[int, ...]
    chosen: int


def median_graph_seed(scenario: Scenario, seeds: Any = None) -> SeedSpread:
    """The scenario's graph seed by a stated rule: the median node count over sampler seeds.

    One graph serves every run of a scenario, so which seed is a choice; this makes it a rule
    rather than a pick: build the graph for each seed, keep the seeds whose graph connects the
    start and the goal, and take the one with the median node count.

    Parameters
    ----------
    scenario : Scenario
        Map, graph settings, start and goal.
    seeds : iterable of int, optional
        Candidates (default ``0 .. SEED_CANDIDATES - 1``).

    Returns
    -------
    SeedSpread

    Raises
    ------
    ConfigError
        No candidate seed connects the start and the goal.
    """
    import networkx as nx

    from .errors import PlanningError
    from .policy import plan

    seeds = tuple(int(s) for s in (range(SEED_CANDIDATES) if seeds is None else seeds))
    nodes, routes, comps = [], [], []
    for seed in seeds:
        m, _, g = scenario_graph(scenario, seed)
        nodes.append(g.n_nodes)
        comps.append(nx.number_connected_components(g.to_networkx()))
        try:
            routes.append(len(plan(g, scenario.start[:2], scenario.goal, m).route))
        except PlanningError:
            routes.append(None)
    ok = sorted((n, s) for n, s, r in zip(nodes, seeds, routes) if r is not None)
    if not ok:
        raise ConfigError(f"no seed of {list(seeds)} connects the start and goal of scenario {scenario.name!r}")
    return SeedSpread(seeds, tuple(nodes), tuple(routes), tuple(comps), ok[(len(ok) - 1) // 2][1])


def graph_config(scenario: Scenario) -> tuple[Any, Any]:
    """The map and graph settings of a scenario, as its missions use them.

    The map's settings (:func:`~mpcgraph_lib.graph.config_for_map`) with the vessel and the
    scenario's ``graph`` overrides.  With the ``"centre"`` footprint (the paper's setting) the
    repair phase joins water the vessel fits: its beam, or the NMPC's rectangle margin (m) on
    both sides if wider.  With ``"hull"``, the free water is shrunk by the hull's footprint
    radius (``footprint_radius``, :func:`~mpcgraph_lib.footprint.footprint_radius`) before
    the rectangles are grown, and the repair's clearance need is that radius plus the NMPC's
    rectangle margin (the centre keeps the margin inside a rectangle; ``vessel_width`` is
    twice the margin, the beam when the margin is 0).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    m : Map
    config : GraphConfig
    """
    from .graph import config_for_map
    from .maps import load_map
    from .vessels import load_vessel

    m = load_map(scenario.map)
    v = load_vessel(scenario.vessel)
    need: dict[str, Any] = {"vessel_width": max(v.beam, 2 * scenario.mpc.margin[0])}
    if scenario.footprint == "hull":
        from .footprint import footprint_radius

        margin = scenario.mpc.margin[0]
        need = {
            "vessel_width": 2 * margin if margin > 0 else v.beam,
            "footprint_radius": footprint_radius(v.length, v.beam),
        }
    return m, config_for_map(m, vessel=v, **{**need, **scenario.graph.as_dict()})


def footprint_summary(scenario: Scenario, vessel: Vessel | None = None) -> dict[str, Any]:
    """The ``footprint`` section of a ``summary.json``: the mode and its radius.

    Parameters
    ----------
    scenario : Scenario
    vessel : Vessel, optional
        The scenario's vessel, if loaded already (else it is loaded).

    Returns
    -------
    dict
        ``{"mode": "centre" | "hull", "radius_m": float}``: the hull's footprint radius in m
        (the free water was shrunk by it), 0 for ``"centre"`` (only the centre is kept in it).
    """
    if scenario.footprint != "hull":
        return {"mode": scenario.footprint, "radius_m": 0.0}
    from .footprint import footprint_radius
    from .vessels import load_vessel

    v = vessel if vessel is not None else load_vessel(scenario.vessel)
    return {"mode": "hull", "radius_m": footprint_radius(v.length, v.beam)}


def scenario_graph(scenario: Scenario, seed: int | None = None) -> tuple[Any, Any, Any]:
    """The map, graph settings and graph of a scenario, built as its missions build them.

    Settings from :func:`graph_config`; the repair phase also covers the start and goal.

    Parameters
    ----------
    scenario : Scenario
        Map, vessel, graph settings, start (x, y in m, psi in rad) and goal (x, y in m).
    seed : int, optional
        Sampler seed (default: the scenario's ``graph_seed``).

    Returns
    -------
    m : Map
    config : GraphConfig
    graph : NeighborhoodGraph
    """
    from .graph import build_graph

    m, cfg = graph_config(scenario)
    seed = scenario.graph_seed if seed is None else seed
    return m, cfg, build_graph(m, cfg, seed=seed, points=(tuple(scenario.start[:2]), tuple(scenario.goal)))
