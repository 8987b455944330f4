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


def test_force_window_shows_the_moment_of_the_largest_deviation(mission):
    """Fig. (c)'s magnified window lies inside the run, is as long as asked, and holds the instant
    at which the noisy path is farthest from the noise-free one (Fig. (b)'s inset); a short run
    is shown whole."""
    noise = simulate.ActuatorNoise(1.0, mission.scenario.saturation)
    noisy = simulate.run_mission(mission, seed=3, noise=noise, record_predictions=False, t_max=12.0)
    nominal = simulate.run_mission(mission, record_predictions=False, t_max=12.0)
    assert study.force_window(noisy, nominal) is None  # 120 steps: readable whole
    gap, _ = simulate.path_deviation(noisy.X[: noisy.steps + 1, :2], nominal.X[:, :2])
    t_far = float(noisy.t[int(np.argmax(gap))])
    for width in (2.0, 5.0, 50.0):
        t0, t1 = study.force_window(noisy, nominal, width=width, long_run=10)
        assert noisy.t[0] <= t0 < t1 <= noisy.t[noisy.steps] + 1e-12
        assert t1 - t0 == pytest.approx(min(width, noisy.t[noisy.steps] - noisy.t[0]))
        assert t0 <= t_far <= t1
