"""The study analysis shared by notebooks 05 and 07: the re-drawn noise is the noise the run received."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpcgraph_lib import montecarlo, scenarios, simulate, study
from mpcgraph_lib.errors import ConfigError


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


def test_paired_outcomes_count_seed_by_seed():
    """Two studies compared on their common seeds: the four counts add up, and the exact McNemar
    p-value is 1 for identical studies and small when one setting wins every discordant seed."""
    rows = lambda ok: [{"seed": k, "success": s} for k, s in enumerate(ok)]  # noqa: E731
    a = rows([True] * 90 + [False] * 10)
    b = rows([True] * 80 + [False] * 10 + [True] * 5 + [False] * 5)
    p = study.paired_outcomes(a, b)
    assert (p.seeds, p.both, p.only_a, p.only_b, p.neither) == (100, 80, 10, 5, 5)
    assert 0.05 < p.p_value < 1.0
    assert study.paired_outcomes(a, a).p_value == 1.0 and study.paired_outcomes(a, a).only_a == 0
    c = rows([True] * 80 + [False] * 20)
    assert study.paired_outcomes(a, c).p_value < 0.01  # a wins all 10 discordant seeds
    assert study.paired_outcomes(a, c[:50]).seeds == 50  # only the common seeds
    with pytest.raises(ConfigError, match="share no noise seed"):
        study.paired_outcomes(a, [{"seed": 500, "success": True}])


def test_rate_text_matches_the_wilson_interval():
    lo, hi = montecarlo.wilson_interval(971, 1000)
    assert montecarlo.rate_text(971, 1000) == f"971/1000 = 97.1 % [{100 * lo:.1f}, {100 * hi:.1f}]"
