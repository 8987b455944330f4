"""The study analysis shared by notebooks 05 and 07: the re-drawn noise is the noise the run received."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate, study


@pytest.fixture(scope="module")
def mission():
    return simulate.prepare(scenarios.get_scenario("fully-actuated"))


@pytest.mark.parametrize(("power", "hold"), [("pooled", 1), ("per-thruster", 3)])
def test_noise_samples_replay_the_applied_forces(mission, power, hold):
    """sat(F_cmd + w) with the samples re-drawn from the run's seed is the logged F_applied, bit for
    bit, for every noise model; held draws repeat for ``hold`` steps."""
    noise = simulate.ActuatorNoise(1.0, mission.scenario.saturation, power=power, hold=hold)
    run = simulate.run_mission(mission, seed=4, noise=noise, record_predictions=False, t_max=1.5)
    stats = study.noise_statistics(run, noise)
    assert stats.replayed
    z = stats.W / np.array([noise.sigma(F) for F in run.F_cmd])  # the unit draws
    assert all(np.allclose(z[k], z[k - k % hold], rtol=1e-12, atol=0) for k in range(len(z)))
    assert not np.array_equal(z[0], z[hold])
    assert 0.0 <= stats.clipped <= 1.0 and stats.ratio_post <= stats.ratio_pre + 1e-12


def test_a_different_seed_does_not_replay(mission):
    noise = simulate.ActuatorNoise(1.0, mission.scenario.saturation)
    run = simulate.run_mission(mission, seed=4, noise=noise, record_predictions=False, t_max=1.0)
    assert not study.noise_statistics(dataclasses.replace(run, seed=5), noise).replayed
