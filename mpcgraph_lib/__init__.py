"""mpcgraph: MPC-Graph motion planning and control of unmanned surface vehicles.

Topic modules (import them directly):

``vessels``    Fossen 3-DOF model and vessel files
``maps``       GeoJSON maps, validation, free-space queries
``graph``      the sparse neighborhood graph of rectangles (eqs. 13, 14)
``graphconfig`` the graph's settings, the stopping rule, settings derived from a map
``cellgrid``   the cell grid rectangles live on (rasterising, growing, overlaps)
``connectivity`` the repair phase joining the graph's components; the narrowest gap
``policy``     goal square, Dijkstra policy, route, target frames
``terminal``   LQR terminal cost and region (Chen–Allgöwer)
``ocp``        the NMPC problem: settings and transcription
``mpc``        the per-rectangle NMPC solver (CasADi)
``hpipm``      the ``sqp-hpipm`` step in C (linearisation, SQP iterations, HPIPM's QP solver)
``codegen``    C code compiled once and cached
``interrupts`` SIGTERM and SIGHUP handled as Ctrl-C (one line, exit 128 + signum)
``simulate``   the closed loop, noise, recovery, outcome
``sea``        ocean current and wind of the plant (issue 24)
``study``      the analysis of a Monte Carlo study (notebooks 05, 07)
``scenarios``  the paper's two scenarios
``reproduce``  the notebook suite

The public API is also importable from the package itself (loaded on first use, so
``import mpcgraph_lib`` stays cheap)::

    import mpcgraph_lib as mg

    m = mg.load_map("four-obstacles")
    g = mg.build_graph(m, mg.config_for_map(m), seed=3)
    route = mg.plan(g, start=(3, 3), goal=(37, 37), m=m)
    mission = mg.prepare(mg.get_scenario("fully-actuated"))
    run = mg.run_mission(mission, seed=1, noise=mg.ActuatorNoise(snr=1.0))
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_API: dict[str, str] = {
    "load_map": "maps",
    "Map": "maps",
    "load_vessel": "vessels",
    "Vessel": "vessels",
    "build_graph": "graph",
    "config_for_map": "graph",
    "GraphConfig": "graph",
    "NeighborhoodGraph": "graph",
    "plan": "policy",
    "Policy": "policy",
    "terminal_ingredients": "terminal",
    "TerminalIngredients": "terminal",
    "MPCConfig": "ocp",
    "NodeMPC": "mpc",
    "Scenario": "scenarios",
    "get_scenario": "scenarios",
    "custom_scenario": "scenarios",
    "ActuatorNoise": "noise",
    "Sea": "sea",
    "Mission": "simulate",
    "Run": "simulate",
    "prepare": "simulate",
    "run_mission": "simulate",
    "StudyConfig": "montecarlo",
    "run_many": "montecarlo",
    "read_results": "montecarlo",
    "write_run": "outputs",
    "prepare_out_dir": "files",
    "MpcGraphError": "errors",
}

__all__ = [*_API, "__version__"]


def __getattr__(name: str) -> Any:
    """The public API, imported from its module on first use (PEP 562)."""
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'mpcgraph_lib' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])
