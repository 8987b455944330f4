"""A real sea (issue 24): the plant in an ocean current and wind, the CLI options, the study identity."""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from cases import ADDED_LATER, repr_before_added_fields
from cli_checks import assert_user_error, run

from mpcgraph_lib import montecarlo, scenarios, sea, simulate, vessels
from mpcgraph_lib.codegen import NumpyFunction
from mpcgraph_lib.errors import ConfigError

VESSEL = vessels.load_vessel("fully-actuated")
DT, SUBSTEPS = 0.1, 10


@pytest.fixture(scope="module")
def plain_plant():
    return NumpyFunction(simulate.plant_function(VESSEL, DT, SUBSTEPS))


@pytest.fixture(scope="module")
def current_plant():
    """The plant in a current, without wind."""
    return NumpyFunction(sea.sea_plant_function(VESSEL, DT, SUBSTEPS, None))


def _short(sc: scenarios.Scenario, t_max: float = 1.0) -> scenarios.Scenario:
    return dataclasses.replace(sc, t_max=t_max)


@pytest.fixture(scope="module")
def calm_and_current_runs():
    """A short fully actuated mission in calm water, with a calm Sea, and in a current."""
    base = _short(scenarios.get_scenario("fully-actuated"), 2.0)
    calm = dataclasses.replace(base, sea=sea.Sea(current_direction=45.0, wind_direction=10.0))
    current = dataclasses.replace(base, sea=sea.Sea(current_speed=0.05, current_direction=90.0))
    out = {}
    for name, sc in (("base", base), ("calm", calm), ("current", current)):
        mission = simulate.prepare(sc)
        out[name] = (mission, simulate.run_mission(mission, seed=3))
    return out


def test_zero_current_and_wind_is_todays_plant_bit_for_bit(calm_and_current_runs, plain_plant, current_plant):
    """No current and no wind: the scenario has no sea, the mission the plant of before (no sea
    plant), and the run is the same, bit for bit.  The sea plant itself, fed zeros, agrees to
    rounding (CasADi builds another expression graph), which is why it is not used then."""
    (m_base, r_base), (m_calm, r_calm) = calm_and_current_runs["base"], calm_and_current_runs["calm"]
    assert m_calm.scenario.sea is None and m_calm.sea_plant is None and m_base.sea_plant is None
    assert r_calm.sea is None and r_base.sea is None
    assert np.array_equal(r_base.X, r_calm.X) and np.array_equal(r_base.F_applied, r_calm.F_applied)
    rng = np.random.default_rng(0)
    for _ in range(200):
        x, F = rng.normal(size=6) * [5, 5, 3, 1, 0.5, 0.5], rng.normal(size=4) * 10
        today = plain_plant(x, F).ravel()
        assert np.array_equal(m_calm.plant_step(x, F), today)
        np.testing.assert_allclose(current_plant(x, F, np.zeros(2), np.zeros(2)).ravel(), today, rtol=1e-13, atol=1e-13)


def test_a_run_in_a_current_logs_its_sea_and_differs(calm_and_current_runs):
    mission, r = calm_and_current_runs["current"]
    assert mission.sea_plant is not None
    assert r.sea.current.shape == (r.steps, 2) and r.sea.wind.shape == (r.steps, 2)
    np.testing.assert_allclose(r.sea.current, np.tile([0.0, 0.05], (r.steps, 1)), atol=1e-15)
    assert not np.any(r.sea.tau_wind) and not np.any(r.sea.wind)
    assert not np.array_equal(r.X, calm_and_current_runs["base"][1].X[: len(r.X)])


@pytest.mark.parametrize("direction", [0.0, 30.0, 135.0, -100.0])
def test_moving_with_the_water_the_vessel_drifts_with_the_current(current_plant, direction):
    """Relative velocity 0 at the start (no transient): position after t = start + V_c t."""
    V_c = 0.08 * np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction))])
    psi = 0.7
    R = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    x = np.array([1.0, -2.0, psi, *(R.T @ V_c), 0.0])
    x0 = x.copy()
    for _ in range(600):  # 60 s, no thrust
        x = current_plant(x, np.zeros(4), V_c, np.zeros(2)).ravel()
    np.testing.assert_allclose(x[:2], x0[:2] + V_c * 60.0, atol=1e-10)
    assert abs(x[2] - psi) < 1e-12 and abs(x[5]) < 1e-12


def test_from_rest_the_vessel_is_carried_with_the_water_once_the_transient_has_decayed(current_plant):
    """At rest in a current: the water drags the vessel along; after the relative velocity's
    transient (tens of seconds for the CyberShip's weak damping) it moves with the water."""
    V_c = np.array([0.05 * math.cos(0.5), 0.05 * math.sin(0.5)])
    x = np.zeros(6)
    for _ in range(6000):  # 600 s
        x = current_plant(x, np.zeros(4), V_c, np.zeros(2)).ravel()
    p1 = x[:2].copy()
    for _ in range(1000):
        x = current_plant(x, np.zeros(4), V_c, np.zeros(2)).ravel()
    np.testing.assert_allclose(x[:2] - p1, V_c * 100.0, rtol=1e-6, atol=1e-8)
    c, s = math.cos(x[2]), math.sin(x[2])
    nu_r = x[3:5] - np.array([c * V_c[0] + s * V_c[1], -s * V_c[0] + c * V_c[1]])
    assert np.all(np.abs(nu_r) < 1e-6) and abs(x[5]) < 1e-6


def _load(direction_deg: float, psi: float = 0.0, speed: float = 1.2, u: float = 0.0, v: float = 0.0) -> np.ndarray:
    d = math.radians(direction_deg)
    wind = speed * np.array([math.cos(d), math.sin(d)])
    return np.array(sea.wind_load(VESSEL, np.array([0.0, 0.0, psi, u, v, 0.0]), wind, sea.Windage()))


@pytest.mark.parametrize("psi", [0.0, 0.4, -2.0])
@pytest.mark.parametrize("relative", [20.0, 60.0, 110.0, 160.0])
def test_wind_force_and_moment_change_sign_with_the_wind_direction_as_the_model_says(psi, relative):
    """C_X = -c_x cos(gamma), C_Y = c_y sin(gamma), C_N = c_n sin(2 gamma) of the relative wind's
    angle: mirrored about the bow, Y and N change sign and X does not; reversed, X and Y change
    sign and N does not."""
    heading = math.degrees(psi)
    tau = _load(heading + relative, psi)
    mirror = _load(heading - relative, psi)
    reverse = _load(heading + relative + 180.0, psi)
    np.testing.assert_allclose(mirror, tau * [1, -1, -1], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(reverse, tau * [-1, -1, 1], rtol=1e-12, atol=1e-15)
    # the force goes with the wind: its body components have the wind's signs
    assert np.sign(tau[0]) == np.sign(math.cos(math.radians(relative)))
    assert tau[1] > 0
    # at rest N = -rho_a c_n A_L L u_rw v_rw = -1/2 rho_a c_n A_L L W^2 sin(2 relative): the end of
    # the hull facing the wind is pushed downwind, the hull turns beam-on (the stable attitude)
    assert np.sign(tau[2]) == -np.sign(math.sin(math.radians(2 * relative)))


def test_wind_load_magnitudes_and_relative_wind():
    w = sea.Windage()
    a_f, a_l, L = w.areas(VESSEL)
    assert (a_f, a_l, L) == pytest.approx((0.029, 0.1255, 1.255))
    q = 0.5 * sea.RHO_AIR * 1.2**2
    np.testing.assert_allclose(_load(90.0), [0.0, q * w.c_y * a_l, 0.0], atol=1e-15)  # beam wind
    np.testing.assert_allclose(_load(0.0), [q * w.c_x * a_f, 0.0, 0.0], atol=1e-15)  # from astern
    # moving with the wind at its speed: no relative wind, no load
    np.testing.assert_allclose(_load(0.0, u=1.2), 0.0, atol=1e-15)
    # quartering: the moment is -rho_a c_n A_L L u_rw v_rw
    tau = _load(45.0)
    u_rw = v_rw = -1.2 / math.sqrt(2)
    assert tau[2] == pytest.approx(-sea.RHO_AIR * w.c_n * a_l * L * u_rw * v_rw)


def test_the_wind_plant_pushes_the_vessel_downwind():
    windy = sea.Sea(wind_speed=1.2, wind_direction=90.0, gust_intensity=0.0)
    plant = sea.SeaPlant(VESSEL, windy, DT, SUBSTEPS)
    x = np.zeros(6)
    for _ in range(100):
        x = plant.function(x, np.zeros(4), np.zeros(2), np.array([0.0, 1.2])).ravel()
    assert x[1] > 0 and x[4] > 0 and abs(x[0]) < 1e-4 * x[1]  # x only through the sway-yaw coupling


def _fake_plant(s: sea.Sea, dt: float = 0.1) -> SimpleNamespace:
    return SimpleNamespace(sea=s, dt=dt, vessel=VESSEL)


def test_the_gauss_markov_current_is_seeded_and_has_its_stated_statistics():
    s = sea.Sea(
        current_speed=0.1,
        current_direction=30.0,
        current_speed_sigma=0.01,
        current_direction_sigma=5.0,
        current_speed_tau=4.0,
        current_direction_tau=8.0,
        wind_speed=1.0,
        gust_intensity=0.2,
        gust_tau=2.0,
    )

    def sample(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        r = sea.SeaRun(_fake_plant(s), seed)
        pairs = [r.advance() for _ in range(n)]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    c1, w1 = sample(7, 500)
    c2, w2 = sample(7, 500)
    c3, _ = sample(8, 500)
    assert np.array_equal(c1, c2) and np.array_equal(w1, w2) and not np.array_equal(c1, c3)
    n = 100_000  # 10 000 s: 2500 speed correlation times
    c, w = sample(11, n)
    speed = np.hypot(c[:, 0], c[:, 1])
    direction = np.degrees(np.arctan2(c[:, 1], c[:, 0]))
    gust = np.hypot(w[:, 0], w[:, 1])
    for x, mean, sigma, tau in ((speed, 0.1, 0.01, 4.0), (direction, 30.0, 5.0, 8.0), (gust, 1.0, 0.2, 2.0)):
        assert abs(np.mean(x) - mean) < 0.1 * sigma
        assert abs(np.std(x) / sigma - 1) < 0.06
        lag = int(round(tau / 0.1))
        e = x - np.mean(x)
        rho = float(np.mean(e[:-lag] * e[lag:]) / np.var(x))
        assert abs(rho - math.exp(-1)) < 0.06, rho


def test_gauss_markov_step_is_exact():
    assert sea.gauss_markov(2.0, 1.0, 5.0, 5.0, 0.0) == pytest.approx(2.0 / math.e)
    assert sea.gauss_markov(0.0, 3.0, 1.0, 1e9, 1.0) == pytest.approx(3.0)


def test_a_calm_sea_is_no_sea_and_bad_values_are_refused():
    assert scenarios.Scenario("s", "m", "v", (0, 0, 0), (1, 1), sea=sea.Sea()).sea is None
    assert sea.Sea(current_speed_sigma=0.01).calm is False
    for bad in ({"current_speed": -0.1}, {"current_direction": math.nan}, {"wind_speed": math.inf}, {"gust_tau": 0.0}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            sea.Sea(**bad)
    with pytest.raises(ConfigError, match="sea"):
        scenarios.Scenario("s", "m", "v", (0, 0, 0), (1, 1), sea={"current_speed": 1.0})
    assert sea.froude_speed(1.0) == pytest.approx(0.1195, abs=1e-4)


def test_a_study_without_a_sea_keeps_its_identity_and_a_current_is_another_study():
    sc = scenarios.get_scenario("fully-actuated")
    ident = montecarlo.StudyConfig(sc, snr=1.0).identity()
    before = {f.name for f in dataclasses.fields(sc)} - {"description", "map", "vessel", *ADDED_LATER}
    assert set(ident["scenario_settings"]) == before
    current = dataclasses.replace(sc, sea=sea.Sea(current_speed=0.05, current_direction=90.0))
    other = montecarlo.StudyConfig(current, snr=1.0).identity()
    assert other != ident and other["scenario_settings"]["sea"] == repr(current.sea)
    assert {k: v for k, v in other["scenario_settings"].items() if k != "sea"} == ident["scenario_settings"]
    faster = dataclasses.replace(sc, sea=sea.Sea(current_speed=0.06, current_direction=90.0))
    assert montecarlo.StudyConfig(faster, snr=1.0).identity() != other
    # the form before issue 23 (repr of the scenario, written before the sea existed) still matches
    old_repr = repr_before_added_fields(sc)
    first = {"scenario": sc.name, "scenario_repr": old_repr, "snr": 1.0, "snr_db": False, "seed_base": 0}
    assert montecarlo.StudyConfig(sc, snr=1.0).matches_first_form({**first, "method": "mpc-graph"})


def test_summaries_record_the_sea(calm_and_current_runs):
    from mpcgraph_lib.outputs import run_summary

    mission, r = calm_and_current_runs["current"]
    doc = json.loads(json.dumps(run_summary(r, mission)))
    assert doc["sea"]["current"]["speed_m_s"] == 0.05 and doc["sea"]["current"]["direction_deg"] == 90.0
    assert doc["sea"]["wind"]["speed_m_s"] == 0.0 and "1:70" in doc["sea"]["model_scale"]
    m_base, r_base = calm_and_current_runs["base"]
    assert json.loads(json.dumps(run_summary(r_base, m_base)))["sea"] is None
    row = {"success": True, "reason": "goal", "recoveries": 0, "slack_steps": 0, "solve_ms_median": 0.5}
    s = montecarlo.summarize([row], montecarlo.StudyConfig(mission.scenario, snr=1.0), 1.0, 1, None)
    assert json.loads(json.dumps(s))["sea"] == doc["sea"]
    s0 = montecarlo.summarize([row], montecarlo.StudyConfig(m_base.scenario, snr=1.0), 1.0, 1, None)
    assert s0["sea"] is None


BAD = [
    (["--current", "nan,90"], "--current", "'nan,90'"),
    (["--current", "-0.1,90"], "--current", "'-0.1,90'"),
    (["--current", "0.1"], "--current", "'0.1'"),
    (["--current", "0.1,90,3"], "--current", "'0.1,90,3'"),
    (["--current", "fast,90"], "--current", "'fast,90'"),
    (["--current", "0.1,90", "--current-var", "0.01"], "--current-var", "'0.01'"),
    (["--current", "0.1,90", "--current-var", "0.01,-5"], "--current-var", "'0.01,-5'"),
    (["--current", "0.1,90", "--current-var", "0.01,5,0"], "--current-var", "'0.01,5,0'"),
    (["--current-var", "0.01,5"], "--current-var", "--current"),
    (["--wind", "inf,0"], "--wind", "'inf,0'"),
    (["--wind", "-1,0"], "--wind", "'-1,0'"),
    (["--wind", "1,0,0.1,0"], "--wind", "'1,0,0.1,0'"),
    (["--wind", "1,0,0.1,2,5"], "--wind", "'1,0,0.1,2,5'"),
]


@pytest.mark.parametrize("cmd", ["run", "montecarlo"])
@pytest.mark.parametrize("extra, flag, value", BAD)
def test_bad_sea_values_are_one_line_errors_and_nothing_is_written(tmp_path, capsys, cmd, extra, flag, value):
    out = tmp_path / "out"
    argv = [cmd, "--scenario", "fully-actuated", *extra, "--out", str(out)] + (
        ["--runs", "2"] if cmd == "montecarlo" else []
    )
    assert_user_error(capsys, run(argv), flag, value)
    assert not out.exists()


def test_the_sea_options_build_the_scenarios_sea():
    from mpcgraph_lib.cli import _controlled_scenario, build_parser

    argv = ["run", "--scenario", "fully-actuated", "--current", "0.05,90", "--current-var", "0.01,5,30"]
    args = build_parser().parse_args([*argv, "--wind", "1.2,200,0.15"])
    s = _controlled_scenario(args, "mpc-graph").sea
    assert (s.current_speed, s.current_direction, s.current_speed_sigma, s.current_direction_sigma) == (
        0.05,
        90,
        0.01,
        5,
    )
    assert s.current_speed_tau == s.current_direction_tau == 30.0
    assert (s.wind_speed, s.wind_direction, s.gust_intensity, s.gust_tau) == (1.2, 200.0, 0.15, 2.0)
    plain = build_parser().parse_args(["montecarlo", "--scenario", "fully-actuated", "--out", "x", "--runs", "2"])
    assert _controlled_scenario(plain, "mpc-graph").sea is None
    calm = build_parser().parse_args(["run", "--scenario", "fully-actuated", "--current", "0,90"])
    assert _controlled_scenario(calm, "mpc-graph") == scenarios.get_scenario("fully-actuated")


def test_a_study_in_a_varying_current_passes_its_sea_to_the_workers_and_resumes(tmp_path, capsys):
    """The sea travels with the scenario to the workers (each run's sea seeded by its seed), is in
    summary.json, and a study with another current in the same folder is refused."""
    short = dataclasses.replace(scenarios.get_scenario("fully-actuated"), t_max=1.0)
    short = dataclasses.replace(short, mpc=dataclasses.replace(short.mpc, terminal="scaled-q"))
    varying = sea.Sea(current_speed=0.05, current_direction=90.0, current_speed_sigma=0.02, current_speed_tau=1.0)
    cfg = montecarlo.StudyConfig(dataclasses.replace(short, sea=varying), snr=1.0)
    out = tmp_path / "study"
    s = montecarlo.run_many(cfg, 2, out, workers=1, progress=False, record="none")
    assert s["runs"] == 2 and s["sea"]["current"]["speed_sigma_m_s"] == 0.02
    assert json.loads((out / "summary.json").read_text())["sea"] == s["sea"]
    # what the workers simulated: the runs of this process in the same sea, seed by seed
    mission = simulate.prepare(cfg.scenario)
    for seed in (0, 1):
        r = simulate.run_mission(mission, seed=seed, noise=simulate.ActuatorNoise.for_scenario(cfg.scenario, 1.0))
        path = np.load(out / "trajectories" / f"seed_{seed:06d}.npy")
        np.testing.assert_array_equal(path[-1], r.X[-1, :2].astype(np.float32))
    a, b = (simulate.run_mission(mission, seed=k).sea.current for k in (0, 1))
    assert not np.array_equal(a, b)  # another seed, another current
    assert montecarlo.run_many(cfg, 2, out, workers=1, progress=False, record="none")["runs"] == 2  # resumed
    other = montecarlo.StudyConfig(
        dataclasses.replace(short, sea=dataclasses.replace(varying, current_speed=0.06)), 1.0
    )
    with pytest.raises(ConfigError, match="other settings|different settings|settings"):
        montecarlo.run_many(other, 2, out, workers=1, progress=False, record="none")


def test_the_sea_is_described_in_one_line():
    text = sea.Sea(current_speed=0.05, current_direction=90.0, wind_speed=1.2, wind_direction=270.0).describe()
    assert "current 0.05 m/s to 90 deg" in text and "wind 1.2 m/s to 270 deg" in text and "\n" not in text
