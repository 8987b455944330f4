"""Compiled CasADi functions called on numpy arrays: the same numbers as CasADi, bit for bit."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from mpcgraph_lib import codegen, scenarios, simulate


@pytest.fixture(scope="module", params=["fully-actuated", "differential"])
def mission(request):
    return simulate.prepare(scenarios.get_scenario(request.param))


def test_plant_and_rollout_match_casadi_bit_for_bit(mission):
    """The closed loop's plant and the warm start's roll-out, compiled and called through ctypes,
    return exactly what CasADi's own evaluation returns (so a run does not depend on whether a C
    compiler was found), in CasADi's shapes."""
    rng = np.random.default_rng(7)
    plant, rollout = mission.plant, codegen.NumpyFunction(mission.mpc.ocp.rollout)
    if not (plant.compiled and rollout.compiled):
        pytest.skip("no C compiler: the CasADi functions are called directly")
    m, N = mission.vessel.n_thrusters, mission.scenario.mpc.horizon
    for _ in range(200):
        x, F, U = rng.normal(size=6), 20 * rng.normal(size=m), 20 * rng.normal(size=(m, N))
        assert np.array_equal(plant(x, F), plant.f(x, F).full())
        assert np.array_equal(rollout(x, U), rollout.f(x, U).full()) and rollout(x, U).shape == (6, N)


def test_without_the_library_the_casadi_function_is_called(mission):
    """The fallback (no compiler) gives the same values; a pickled function is rebuilt."""
    x, F = np.r_[1.0, 2.0, 0.3, 0.2, 0.0, 0.05], np.linspace(-5, 5, mission.vessel.n_thrusters)
    fallback = codegen.NumpyFunction(mission.plant.f)
    fallback.compiled = False
    assert np.array_equal(fallback(x, F), mission.plant(x, F))
    again = pickle.loads(pickle.dumps(mission.plant))
    assert np.array_equal(again(x, F), mission.plant(x, F))


def test_outputs_are_copies(mission):
    """A result is not overwritten by the next call (the buffers are reused)."""
    x, F = np.zeros(6), np.ones(mission.vessel.n_thrusters)
    a = mission.plant(x, F)
    b = mission.plant(x, 2 * F)
    assert not np.array_equal(a, b) and np.array_equal(a, mission.plant(x, F))
