"""Tuning both methods on the same budget (``tuning``, issue 24): the search uses tuning seeds only,
spends exactly its budget on either method, is seeded, resumes, and its settings reach the runs."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from mpcgraph_lib import scenarios, simulate, tracking, tuning
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.montecarlo import StudyConfig, read_results

SC = scenarios.get_scenario("fully-actuated")
# two candidates a method (the scenario's own and one drawn: seed 2 draws a valid margin), 1 run
# each, then the better one on 2 seeds: 3 runs
TINY = tuning.TuningSettings(snr=0.5, n0=2, r0=1, eta=2, rounds=2, seed=2, workers=2)


@pytest.fixture(scope="module")
def searches(tmp_path_factory):
    root = tmp_path_factory.mktemp("tune")
    return {m: (tuning.tune(SC, m, root / m, TINY), root / m) for m in ("trajectory", "mpc-graph")}


def test_both_methods_spend_the_same_budget_and_every_run_is_counted(searches):
    assert tuning.budget(TINY) == 2 * 1 + 1 * (2 - 1)
    for method, (record, folder) in searches.items():
        on_disk = json.loads((folder / "tuning.json").read_text())
        assert on_disk == json.loads(json.dumps(record))  # the file is the returned record
        assert sum(c.get("runs", 0) for c in record["candidates"]) == record["budget_runs"] == tuning.budget(TINY)
        rounds = [c["rounds"] for c in record["candidates"]]
        assert sorted(rounds) == [1, 2], (method, rounds)  # one candidate went on to round 2
        best = record["best"]
        assert record["candidates"][best["id"]]["rounds"] == 2 and best["runs"] == 2
        assert len(record["round_wall_s"]) == TINY.rounds
        # what the search cost: its candidates' studies' wall time, each read from its summary
        for c in record["candidates"]:
            summary = json.loads((folder / f"cand_{c['id']:02d}" / "summary.json").read_text())
            assert c["wall_s"] == summary["wall_s"] > 0
        assert record["wall_s"] == pytest.approx(sum(c["wall_s"] for c in record["candidates"]))
        drawn = json.loads((folder / "cand_01" / "summary.json").read_text())  # the study names its settings
        if method == "trajectory":
            assert drawn["tracking"]["horizon"] == record["candidates"][1]["values"]["horizon"]
            assert drawn["trajectory"]["box_margin"] == pytest.approx(record["candidates"][1]["values"]["box_margin"])
        else:
            assert drawn["tracking"] is None


def test_the_tuning_uses_no_reported_seed(searches):
    """Every run of every candidate is on a seed from 20 000 on: the reported 0-999 and the
    held-out block from 10 000 stay untouched."""
    for _, (record, folder) in searches.items():
        assert record["seed_base"] == tuning.TUNING_SEED_BASE == 20_000
        for c in record["candidates"]:
            seeds = [r["seed"] for r in read_results(folder / f"cand_{c['id']:02d}" / "results.csv")]
            assert seeds and min(seeds) >= 20_000, (c["id"], seeds)
            assert c["seed_range"] == [min(seeds), max(seeds)]
            assert json.loads((folder / f"cand_{c['id']:02d}" / "study.json").read_text())["seed_base"] == 20_000


def test_the_best_has_the_most_successes_then_the_least_effort(searches):
    for _, (record, _) in searches.items():
        final = [c for c in record["candidates"] if c["rounds"] == TINY.rounds]
        assert [record["best"]["id"]] == [c["id"] for c in final]
        first = [c for c in record["candidates"] if c["rounds"] >= 1]
        # the one promoted out of round 1 had the best round-1 score among the others' round-1 runs
        assert all(c["successes"] <= record["best"]["successes"] for c in first)


def test_a_finished_search_is_read_back_without_running_again(searches):
    record, folder = searches["mpc-graph"]
    before = {p: p.read_bytes() for p in folder.glob("cand_*/results.csv")}
    again = tuning.tune(SC, "mpc-graph", folder, TINY)
    assert again["candidates"] == json.loads(json.dumps(record["candidates"]))
    assert again["wall_s"] == record["wall_s"]  # the cost is the search's, not the read-back's
    assert {p: p.read_bytes() for p in folder.glob("cand_*/results.csv")} == before  # no run added


@pytest.mark.parametrize("method", sorted(tuning.SPACES))
def test_candidates_are_seeded_start_with_the_scenario_and_stay_in_their_ranges(method):
    a = tuning.candidate_values(SC, method, replace(TINY, n0=20))
    assert a == tuning.candidate_values(SC, method, replace(TINY, n0=20))
    assert a != tuning.candidate_values(SC, method, replace(TINY, n0=20, seed=5))
    assert a[0] == tuning.candidate_values(SC, method, replace(TINY, n0=1))[0]
    for v in a[1:]:
        for k in tuning.SPACES[method]:
            assert k.low - 1e-12 <= v[k.name] <= k.high + 1e-12
    for v in a:  # the knobs land in the scenario and are read back from it
        sc = tuning.apply_values(SC, method, v)
        assert tuning.candidate_values(sc, method, replace(TINY, n0=1))[0] == pytest.approx(v)


def test_mpc_graph_candidate_zero_is_the_scenario_unchanged():
    v = tuning.candidate_values(SC, "mpc-graph", TINY)[0]
    assert tuning.apply_values(SC, "mpc-graph", v) == SC


def test_the_baselines_own_tracking_settings_reach_its_nmpc_and_the_run():
    sc = replace(SC, tracking=replace(SC.mpc, horizon=30, Q=(3.0, 3.0, 1.0, 0.1, 0.1, 0.1)))
    mission = simulate.prepare(sc)
    base = tracking.prepare_baseline(mission)
    assert base.mpc.config.horizon == 30 and mission.mpc.config.horizon == SC.mpc.horizon
    run, _ = tracking.run_method(mission, "trajectory", baseline=base)
    assert run.success and run.prediction.shape[1] == 31
    assert not np.allclose(
        run.X[: len(run.X) // 2], tracking.run_method(simulate.prepare(SC), "trajectory")[0].X[: len(run.X) // 2]
    )


def test_tracking_settings_must_keep_the_sampling_time_and_enter_the_study_identity():
    with pytest.raises(ConfigError, match=r"tracking must be None or an MPCConfig with the scenario's sampling time"):
        replace(SC, tracking=replace(SC.mpc, dt=0.2))
    old = StudyConfig(SC, snr=1.0).identity()["scenario_settings"]
    assert "tracking" not in old  # studies written before the field existed still resume
    new = StudyConfig(replace(SC, tracking=replace(SC.mpc, horizon=30)), snr=1.0).identity()["scenario_settings"]
    assert "tracking" in new and {k: v for k, v in new.items() if k != "tracking"} == old


def test_bad_search_settings_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"n0 must be a positive integer, got 0"):
        tuning.tune(SC, "mpc-graph", tmp_path / "a", replace(TINY, n0=0))
    with pytest.raises(ConfigError, match=r"unknown method 'pid'"):
        tuning.tune(SC, "pid", tmp_path / "b", TINY)


def test_a_candidate_the_planner_refuses_scores_nothing_and_the_budget_still_adds_up(searches, tmp_path):
    """Seed 6 draws a rectangle margin of 0.50 m, wider than half the arena's goal square: that
    candidate is refused in round 0 (the planner's own one-line reason is kept), not run."""
    settings = replace(TINY, seed=6)
    assert tuning.candidate_values(SC, "mpc-graph", settings)[1]["margin"] > 0.449
    record = tuning.tune(SC, "mpc-graph", tmp_path / "refused", settings)
    bad = record["candidates"][1]
    assert (
        bad["runs"] == 0
        and bad["successes"] == 0
        and "no wider than twice the NMPC's rectangle margin" in bad["refused"]
    )
    assert record["best"]["id"] == 0
    spent = sum(c["runs"] for c in record["candidates"]) + settings.r0 * sum(
        "refused" in c for c in record["candidates"]
    )
    assert spent == record["budget_runs"]


def test_the_tune_command_writes_the_record_and_names_the_best(tmp_path, capsys):
    from mpcgraph_lib.cli import main

    out = tmp_path / "search"
    args = ["tune", "--scenario", "fully-actuated", "--method", "trajectory", "--candidates", "1", "--runs", "1"]
    assert main([*args, "--rounds", "1", "--workers", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    record = json.loads((out / "tuning.json").read_text())
    assert f"best candidate {record['best']['id']}" in printed and "seeds from 20000" in printed
    assert record["method"] == "trajectory" and record["budget_runs"] == 1


@pytest.mark.parametrize(
    "bad, says",
    [
        (["--candidates", "0"], "argument --candidates: expected a positive integer, got '0'"),
        (["--method", "pid"], "--method 'pid' is unknown"),
        (["--snr", "-1"], "--snr must be a positive number, got -1.0"),
    ],
)
def test_the_tune_command_refuses_bad_values_in_one_line(tmp_path, capsys, bad, says):
    from mpcgraph_lib.cli import main

    out = tmp_path / "search"
    try:  # argparse's own errors exit, the library's are returned: both are exit code 2
        code = main(["tune", "--scenario", "fully-actuated", *bad, "--out", str(out)])
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and says in err[0], err
    assert not out.exists()
