"""Robustness sweeps: one seeded Monte Carlo study per SNR value, readings of the noise model, the table.

The mission is the fully actuated scenario from a start 4 m from the goal (a 4 s mission, three
route nodes), so a sweep of a few runs per point takes seconds.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from mpcgraph_lib import robustness, scenarios
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.montecarlo import StudyConfig, read_results, run_many

_BASE = scenarios.get_scenario("fully-actuated")
NEAR = dataclasses.replace(
    _BASE,
    name="fa-near-goal",
    start=(33.0, 35.0, 0.0),
    t_max=15.0,
    mpc=dataclasses.replace(_BASE.mpc, terminal="scaled-q"),
)
RUNS = 3


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    return out, robustness.sweep(NEAR, [1.0, 0.003], RUNS, out, workers=1)


def test_a_sweep_is_one_study_per_snr_in_its_own_folder(swept):
    out, points = swept
    assert [p.snr for p in points] == [1.0, 0.003]
    for p in points:
        assert p.out == out / NEAR.name / "linear" / f"snr_{p.snr:g}"
        summary = json.loads((p.out / "summary.json").read_text())
        rows = read_results(p.out / "results.csv")
        assert [r["seed"] for r in rows] == list(range(RUNS))
        assert p.successes == summary["successes"] == sum(r["success"] for r in rows)
        assert p.runs == RUNS and summary["snr"] == p.snr and not summary["snr_db"]
        assert sum(p.reasons.values()) == RUNS
        assert p.wilson95[0] <= p.rate <= p.wilson95[1]


def test_the_rate_falls_when_the_noise_grows(swept):
    _, (weak, strong) = swept
    assert weak.rate == 1.0  # SNR 1 on a 4 s mission: every run arrives
    assert strong.rate < weak.rate


def test_a_point_that_exists_is_read_back_not_run_again(swept):
    out, points = swept
    before = (points[0].out / "results.csv").read_bytes()
    again = robustness.sweep(NEAR, [1.0], RUNS, out, workers=1)
    assert again[0] == points[0]
    # a rerun would change the timing column (solve_ms_median) of every row
    assert (points[0].out / "results.csv").read_bytes() == before


def test_a_point_is_the_same_study_as_a_monte_carlo_run_of_its_settings(swept):
    # notebook 10 reads notebook 08's MPC-Graph points back: a study of the same scenario, SNR
    # and seeds asked for through run_many resumes the sweep's folder (no run repeated)
    out, points = swept
    before = (points[0].out / "results.csv").read_bytes()
    summary = run_many(StudyConfig(NEAR, snr=1.0, method="mpc-graph"), RUNS, points[0].out, workers=1)
    assert summary["successes"] == points[0].successes and summary["method"] == "mpc-graph"
    assert (points[0].out / "results.csv").read_bytes() == before


def test_another_method_gets_its_own_folders(tmp_path):
    p = robustness.sweep(NEAR, [1.0], 1, tmp_path, workers=1, method="trajectory")[0]
    assert p.out == tmp_path / NEAR.name / "linear-trajectory" / "snr_1" and p.method == "trajectory"
    assert json.loads((p.out / "summary.json").read_text())["method"] == "trajectory"
    assert p.runs == 1 and sum(p.reasons.values()) == 1
    with pytest.raises(ConfigError, match="unknown method 'rrt'"):
        robustness.sweep(NEAR, [1.0], 1, tmp_path, workers=1, method="rrt")


def test_the_db_reading_of_minus_10_is_the_linear_reading_of_a_tenth(tmp_path):
    lin = robustness.sweep(NEAR, [0.1], 2, tmp_path, workers=1)[0]
    db = robustness.sweep(NEAR, [-10.0], 2, tmp_path, reading=robustness.READINGS["dB"], workers=1)[0]
    strip = lambda rows: [{k: v for k, v in r.items() if k != "solve_ms_median"} for r in rows]  # noqa: E731
    assert strip(read_results(lin.out / "results.csv")) == strip(read_results(db.out / "results.csv"))
    assert db.out.parent.name == "dB"


def test_readings_set_the_scenarios_noise_model():
    sc = robustness.READINGS["per-thruster"].scenario(NEAR)
    assert (sc.noise_power, sc.noise_hold) == ("per-thruster", 1)
    sc = robustness.READINGS["hold-5"].scenario(NEAR)
    assert (sc.noise_power, sc.noise_hold) == ("pooled", 5)
    assert dataclasses.replace(sc, noise_hold=1) == NEAR


def test_the_snr_table_has_one_row_per_snr(swept):
    _, points = swept
    other = [dataclasses.replace(points[0], scenario="x", snr=0.5)]
    text = robustness.snr_table({"near goal": points, "other": other})
    lines = text.splitlines()
    assert lines[0] == "| SNR | near goal | other |"
    snrs = [line.split("|")[1].strip() for line in lines[2:]]
    assert snrs == ["1", "0.5", "0.003"]
    weak = points[0]
    assert f"{weak.successes}/{weak.runs} = 100.0 %" in lines[2]
    assert lines[3].split("|")[2].strip() == ""  # no point of the first curve at SNR 0.5


def point(snr: float, successes: int, runs: int = 100) -> robustness.SweepPoint:
    return robustness.SweepPoint("x", "linear", snr, successes, runs, (0.0, 1.0), {}, Path("."))


def test_the_crossing_is_interpolated_in_log_snr():
    curve = [point(0.01, 0), point(1.0, 100), point(0.1, 80)]
    # 100 % at 1, 80 % at 0.1, 0 % at 0.01: 50 % lies 3/8 of the way from 0.1 to 0.01 in log SNR
    assert robustness.crossing_snr(curve, 0.5) == pytest.approx(10 ** (-1 - 3 / 8))
    assert robustness.crossing_snr(curve, 0.9) == pytest.approx(10**-0.5)
    assert robustness.crossing_snr(curve, 1.0) == pytest.approx(1.0)  # the last point at 100 %
    assert robustness.crossing_snr([point(1.0, 40), point(0.1, 0)], 0.5) == 1.0  # below already
    assert robustness.crossing_snr(curve[1:], 0.5) is None  # never below 50 % on the curve
