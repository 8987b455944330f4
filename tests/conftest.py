"""Shared fixtures of the test suite: built-in maps, graphs and vessels.

Fixtures only: plain helpers live in modules the tests import (cases.py: the maps, vessels
and seeds covered; mapdocs.py: GeoJSON documents; cli_checks.py, processes.py).

Everything expensive (loading Pearl Harbor, sampling graphs) is built once per session;
the fixtures hand out the same objects, which the tests treat as read-only.
"""

from __future__ import annotations

import os

# The arrays here are small (at most 10^5 x 6): BLAS threads only fight over the two shared
# cores (x @ K.T took 50 ms threaded vs 2 ms single-threaded).  Set before numpy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

from mpcgraph_lib import graph, maps, vessels  # noqa: E402

# A shared, slow machine: no per-example deadline, few examples by default, and the same
# examples on every run (a CI result must not depend on luck); HYPOTHESIS_PROFILE=thorough
# explores many more, freshly drawn.
settings.register_profile(
    "mpcgraph", deadline=None, max_examples=60, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("thorough", deadline=None, max_examples=1000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "mpcgraph"))


@pytest.fixture(scope="session")
def builtin_map():
    """Loader of built-in maps, cached for the session."""
    cache: dict[str, maps.Map] = {}

    def get(name: str) -> maps.Map:
        if name not in cache:
            cache[name] = maps.load_map(name)
        return cache[name]

    return get


@pytest.fixture(scope="session")
def built_graph(builtin_map):
    """Builder of ``(map, graph)`` for a built-in map and seed, cached for the session."""
    cache: dict[tuple[str, int], tuple[maps.Map, graph.NeighborhoodGraph]] = {}

    def get(name: str, seed: int) -> tuple[maps.Map, graph.NeighborhoodGraph]:
        if (name, seed) not in cache:
            m = builtin_map(name)
            cache[(name, seed)] = (m, graph.build_graph(m, graph.config_for_map(m), seed))
        return cache[(name, seed)]

    return get


@pytest.fixture(scope="session")
def vessel():
    """Loader of built-in vessels, cached for the session."""
    cache: dict[str, vessels.Vessel] = {}

    def get(name: str) -> vessels.Vessel:
        if name not in cache:
            cache[name] = vessels.load_vessel(name)
        return cache[name]

    return get
