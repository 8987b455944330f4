"""Thrust noise and saturation: the measured SNR, white Gaussian noise, the ±25 N limit, seeding.

``ActuatorNoise`` follows MATLAB ``awgn(F, snr, 'measured')``: at every step the noise power is
the measured power of the commanded vector divided by the SNR, then the sum is clipped.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.simulate import ActuatorNoise

DRAWS = 20000
#: A fixed command, small enough that even at -3 dB (noise 1.4x the signal's rms) no draw
#: comes near 25 N: the statistics are those of the noise, not of the clipping.
CMD = np.array([1.5, -2.0, 3.0, 0.5])


def draws(noise: ActuatorNoise, cmd: np.ndarray, n: int = DRAWS, seed: int = 1) -> np.ndarray:
    """Applied forces of ``n`` consecutive steps with one generator, as in a run."""
    rng = np.random.default_rng(seed)
    return np.array([noise.apply(cmd, rng) for _ in range(n)])


@pytest.mark.parametrize(
    "snr, snr_db, linear",
    [
        (1.0, False, 1.0),
        (4.0, False, 4.0),
        (4, False, 4.0),
        (6.0, True, 10**0.6),
        (0.0, True, 1.0),
        (-3.0, True, 10**-0.3),
    ],
)
def test_noise_power_matches_the_snr(snr, snr_db, linear):
    noise = ActuatorNoise(snr, 25.0, snr_db=snr_db)
    assert noise.snr_linear == pytest.approx(linear)
    F = draws(noise, CMD)
    assert np.all(np.abs(F) < 25.0), "the statistics below assume no clipping"
    w = F - CMD
    signal = float(np.mean(CMD**2))
    sigma = math.sqrt(signal / linear)
    # measured noise power / measured signal power = 1 / SNR (sd of the estimate ~0.5 %)
    assert np.mean(w**2) / signal == pytest.approx(1 / linear, rel=0.03)
    # the same power on every thruster (one sigma for the vector), zero mean
    assert np.var(w, axis=0) == pytest.approx(np.full(4, sigma**2), rel=0.05)
    assert np.all(np.abs(w.mean(axis=0)) < 0.04 * sigma)
    # uncorrelated across thrusters and white in time (sd of each coefficient ~0.007)
    rho = np.corrcoef(w.T)
    assert np.all(np.abs(rho[~np.eye(4, dtype=bool)]) < 0.04)
    lag1 = [np.corrcoef(w[:-1, i], w[1:, i])[0, 1] for i in range(4)]
    assert np.all(np.abs(lag1) < 0.04)
    # Gaussian: kurtosis 3 (sd ~0.035) and 68.3 % within one sigma
    z = w / sigma
    assert np.mean(z**4) == pytest.approx(3.0, abs=0.15)
    assert np.mean(np.abs(z) < 1) == pytest.approx(0.6827, abs=0.01)


def test_noise_scales_with_the_measured_command_power():
    noise = ActuatorNoise(1.0)
    a = draws(noise, CMD, n=200, seed=5) - CMD
    b = draws(noise, 3.0 * CMD, n=200, seed=5) - 3.0 * CMD
    np.testing.assert_allclose(b, 3.0 * a, rtol=1e-9, atol=1e-12)
    # a zero command has zero measured power: nothing is added
    assert np.array_equal(draws(noise, np.zeros(4), n=50), np.zeros((50, 4)))


@pytest.mark.parametrize("sat", [25.0, 10.0])
def test_saturation_is_respected_for_large_commands(sat):
    big = np.array([60.0, -60.0, 0.9 * sat, -5.0])
    noise = ActuatorNoise(1.0, sat)
    F = draws(noise, big, n=5000)
    assert np.all(np.abs(F) <= sat)
    assert np.any(F == sat) and np.any(F == -sat)  # the limit is reached, not a soft squash
    # the same noise without the limit exceeds it often: the clipping is what keeps F inside
    wide = draws(ActuatorNoise(1.0, 1e9), big, n=5000)
    assert np.mean(np.abs(wide) > sat) > 0.3
    np.testing.assert_array_equal(F, np.clip(wide, -sat, sat))


def test_per_thruster_power_follows_each_thrusters_command():
    noise = ActuatorNoise(2.0, 25.0, power="per-thruster")
    w = draws(noise, CMD) - CMD
    # each thruster's noise power is its own command power / SNR (not the vector's mean)
    assert np.var(w, axis=0) == pytest.approx(CMD**2 / 2.0, rel=0.05)
    np.testing.assert_allclose(noise.sigma(CMD), np.abs(CMD) / math.sqrt(2.0))
    # the pooled reading spreads the same total power evenly
    pooled = ActuatorNoise(2.0, 25.0)
    assert np.sum(pooled.sigma(CMD) ** 2) == pytest.approx(np.sum(noise.sigma(CMD) ** 2))
    # an idle thruster gets no noise per thruster, but does when the power is pooled
    idle = np.array([2.0, 0.0, 0.0, 0.0])
    assert np.all(draws(noise, idle, n=50)[:, 1:] == 0.0)
    assert np.all(draws(pooled, idle, n=50)[:, 1:] != 0.0)


@pytest.mark.parametrize("hold", [1, 5])
def test_a_held_draw_is_constant_over_hold_steps_and_fresh_after(hold):
    noise = ActuatorNoise(1.0, 25.0, hold=hold)
    step = noise.process(np.random.default_rng(3))
    w = np.array([step(CMD) for _ in range(hold * 4000)]) - CMD
    blocks = w.reshape(-1, hold, 4)
    assert np.all(blocks == blocks[:, :1, :])  # the same noise within a block
    first = blocks[:, 0, :]
    lag1 = [np.corrcoef(first[:-1, i], first[1:, i])[0, 1] for i in range(4)]
    assert np.all(np.abs(lag1) < 0.06)  # independent blocks
    assert np.mean(w**2) / np.mean(CMD**2) == pytest.approx(1.0, rel=0.06)  # the SNR is unchanged
    if hold == 1:  # one sample: the very draws of apply() with the same generator
        np.testing.assert_array_equal(w + CMD, draws(noise, CMD, n=4000, seed=3))


def test_a_held_draw_follows_the_current_command_power():
    step = ActuatorNoise(1.0, 1e9, hold=3).process(np.random.default_rng(0))
    a = step(CMD) - CMD
    b = step(2.0 * CMD) - 2.0 * CMD
    np.testing.assert_allclose(b, 2.0 * a)


def test_the_scenario_sets_the_noise_model():
    sc = dataclasses.replace(scenarios.get_scenario("differential"), noise_power="per-thruster", noise_hold=4)
    noise = ActuatorNoise.for_scenario(sc, 3.0, snr_db=True)
    assert (noise.snr, noise.snr_db, noise.saturation, noise.power, noise.hold) == (3.0, True, 25.0, "per-thruster", 4)
    default = ActuatorNoise.for_scenario(scenarios.get_scenario("fully-actuated"), 1.0)
    assert (default.power, default.hold) == ("pooled", 1)


@pytest.mark.parametrize("power", ["vector", "", None])
def test_bad_noise_power_is_rejected(power):
    with pytest.raises(ConfigError, match="power must be one of pooled, per-thruster"):
        ActuatorNoise(1.0, power=power)


@pytest.mark.parametrize("hold", [0, -2, 1.5, True, "3"])
def test_bad_hold_is_rejected(hold):
    with pytest.raises(ConfigError, match="hold must be a positive whole number"):
        ActuatorNoise(1.0, hold=hold)


@pytest.mark.parametrize("snr", [0, 0.0, -1.0, float("nan"), float("inf"), float("-inf")])
def test_bad_snr_is_rejected(snr):
    with pytest.raises(ConfigError, match="snr"):
        ActuatorNoise(snr)


@pytest.mark.parametrize("snr", [float("nan"), float("inf"), float("-inf")])
def test_bad_snr_in_db_is_rejected(snr):
    with pytest.raises(ConfigError, match="snr"):
        ActuatorNoise(snr, snr_db=True)


@pytest.mark.parametrize("sat", [0, 0.0, -25.0, float("nan"), float("inf")])
def test_bad_saturation_is_rejected(sat):
    with pytest.raises(ConfigError, match="saturation"):
        ActuatorNoise(1.0, sat)


# ---------------------------------------------------------------------------------------
# noisy runs of the (2 s) fully actuated scenario

SHORT = dataclasses.replace(scenarios.get_scenario("fully-actuated"), t_max=2.0)


@pytest.fixture(scope="module")
def runs():
    mission = simulate.prepare(SHORT)
    noise = ActuatorNoise(1.0, SHORT.saturation)
    out = {
        key: simulate.run_mission(mission, seed=seed, noise=noise, record_predictions=False)
        for key, seed in (("a", 7), ("a_again", 7), ("b", 8))
    }
    out["nominal"] = simulate.run_mission(mission, record_predictions=False)
    return mission, noise, out


def test_noisy_run_respects_saturation_and_thrust_bounds(runs):
    mission, noise, r = runs
    b = mission.vessel.bounds
    for key in ("a", "b"):
        run = r[key]
        assert run.steps == 20 and run.snr == 1.0
        assert np.all(np.isfinite(run.F_applied)) and np.all(np.abs(run.F_applied) <= SHORT.saturation)
        assert np.all((run.F_cmd >= b.F_min - 1e-6) & (run.F_cmd <= b.F_max + 1e-6))
        assert np.mean(run.F_applied != run.F_cmd) > 0.9  # the noise is there


def test_noisy_run_applies_sat_of_command_plus_seeded_noise(runs):
    """Replaying the noise of the run's seed on its logged commands gives its logged applied forces,
    and the plant moved under the applied forces (the MPC never saw the noise)."""
    mission, noise, r = runs
    run = r["a"]
    rng = np.random.default_rng(run.seed)
    replay = np.array([noise.apply(f, rng) for f in run.F_cmd])
    np.testing.assert_array_equal(replay, run.F_applied)
    for k in range(run.steps):
        np.testing.assert_allclose(mission.plant_step(run.X[k], run.F_applied[k]), run.X[k + 1], rtol=0, atol=1e-12)


def test_same_seed_same_run_other_seed_other_run(runs):
    _, _, r = runs
    a, again, b = r["a"], r["a_again"], r["b"]
    for name in ("t", "X", "node", "F_cmd", "F_applied", "mpc_ok", "slack"):
        assert np.array_equal(getattr(a, name), getattr(again, name)), name
    assert (a.reason, a.recoveries, a.outside_steps) == (again.reason, again.recoveries, again.outside_steps)
    assert not np.array_equal(a.F_applied, b.F_applied)
    assert not np.array_equal(a.X[1:], b.X[1:])
    assert np.array_equal(a.X[0], b.X[0])


def test_nominal_run_applies_the_command(runs):
    _, _, r = runs
    run = r["nominal"]
    assert run.snr is None
    assert np.array_equal(run.F_applied, run.F_cmd)
