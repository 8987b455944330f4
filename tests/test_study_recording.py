"""Study recordings (``record``): ``study.rrd`` holds every run, every failed run has its own
``runs/<seed>.rrd`` equal to what ``mpcgraph run`` writes, a resumed study records each seed once,
and one or two workers record the same.

The study is the paper's fully actuated scenario at SNR 0.05 (strong noise), seeds 0-5: seed 3
collides, the others reach the goal (checked, since the tests need both kinds).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from rrd_read import assert_same_run, component_rows, entity_paths

from mpcgraph_lib import scenarios
from mpcgraph_lib.cli import main
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.montecarlo import StudyConfig, read_results, run_many

SC = scenarios.get_scenario("fully-actuated")
SNR = 0.05
RUNS = 6


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "study-2w"
    summary = run_many(StudyConfig(SC, snr=SNR), RUNS, out, workers=2, progress=False)
    rows = read_results(out / "results.csv")
    failed = [r["seed"] for r in rows if not r["success"]]
    assert failed and len(failed) < RUNS, "the test needs runs that fail and runs that arrive"
    return out, summary, rows, failed


def test_study_rrd_names_every_run_and_marks_each_failure(study):
    out, summary, rows, failed = study
    paths = entity_paths(out / "study.rrd")
    for r in rows:
        s = r["seed"]
        assert {f"/world/runs/{s}", f"/world/runs/{s}/path"} <= paths
        assert (f"/world/runs/{s}/end" in paths) == (s in failed)
    # the map, graph and route are there once, with the study's plots
    assert {"/world/obstacles", "/world/graph/rects", "/world/route", "/plots/success/rate"} <= paths
    # each run's moving position follows its stored path on sim_time (2 Hz: every 5th 0.1 s step)
    for r in rows:
        t, pos = component_rows(out / "study.rrd", f"/world/runs/{r['seed']}", "Points2D:positions", "sim_time")
        stored = np.load(out / "trajectories" / f"seed_{r['seed']:06d}.npy")
        assert np.allclose(np.vstack(pos), stored)
        assert t[-1].total_seconds() == pytest.approx(r["sim_time_s"])  # where and when the run ended
    # the success rate after the last run is the study's
    _, rate = component_rows(out / "study.rrd", "/plots/success/rate", "Scalars:scalars", "run")
    assert float(np.ravel(rate[-1])[0]) == pytest.approx(100 * summary["rate"])
    # the summary panel lists every failure with its recording
    _, text = component_rows(out / "study.rrd", "/description", "TextDocument:text")
    for s in failed:
        assert f"runs/{s}.rrd" in str(text[0])


def test_each_failed_run_and_only_it_has_its_own_recording(study):
    out, _, _, failed = study
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(f"{s}.rrd" for s in failed)


def test_a_failed_runs_recording_is_what_mpcgraph_run_writes(study, tmp_path, capsys):
    out, _, _, failed = study
    seed = failed[0]
    run_dir = tmp_path / "run"
    argv = ["run", "--scenario", SC.name, "--snr", str(SNR), "--seed", str(seed), "--out", str(run_dir)]
    assert main(argv) == 0
    assert json.loads((run_dir / "summary.json").read_text())["success"] is False
    assert_same_run(out / "runs" / f"{seed}.rrd", run_dir / "run.rrd")


def test_one_and_two_workers_record_the_same(study, tmp_path):
    out2, *_ = study
    out1 = tmp_path / "study-1w"
    run_many(StudyConfig(SC, snr=SNR), RUNS, out1, workers=1, progress=False)
    assert sorted(p.name for p in (out1 / "runs").iterdir()) == sorted(p.name for p in (out2 / "runs").iterdir())
    for p in (out1 / "runs").iterdir():
        assert_same_run(p, out2 / "runs" / p.name)
    # study.rrd: the same entities and the same runs (it holds no timing value)
    assert entity_paths(out1 / "study.rrd") == entity_paths(out2 / "study.rrd")
    for s in range(RUNS):
        a = component_rows(out1 / "study.rrd", f"/world/runs/{s}", "Points2D:positions", "sim_time")
        b = component_rows(out2 / "study.rrd", f"/world/runs/{s}", "Points2D:positions", "sim_time")
        assert np.array_equal(a[0], b[0]) and all(np.array_equal(x, y) for x, y in zip(a[1], b[1], strict=True))


def test_a_study_resumed_records_the_runs_it_lacks_once(study, tmp_path, capsys):
    """A study run without recordings, then resumed with them: the failed runs are run again for
    their recordings (nothing else is run and results.csv does not change); resumed once more,
    nothing is recorded again."""
    out2, _, rows, failed = study
    out = tmp_path / "later"
    run_many(StudyConfig(SC, snr=SNR), RUNS, out, workers=2, progress=False, record="none")
    assert not (out / "runs").exists() and not (out / "study.rrd").exists()
    before = (out / "results.csv").read_text()
    s = run_many(StudyConfig(SC, snr=SNR), RUNS, out, workers=2, progress=False)
    assert (out / "results.csv").read_text() == before
    assert any(f"{len(failed)} finished runs lack their recording" in n for n in s["notes"])
    assert not any("ended otherwise" in n for n in s["notes"])
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(f"{s}.rrd" for s in failed)
    for seed in failed:
        assert_same_run(out / "runs" / f"{seed}.rrd", out2 / "runs" / f"{seed}.rrd")
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}
    again = run_many(StudyConfig(SC, snr=SNR), RUNS, out, workers=2, progress=False)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()} == stamps
    assert again["notes"] == s["notes"]  # nothing was run again
    # the study recording names each seed once
    runs = [p for p in entity_paths(out / "study.rrd") if p.count("/") == 3 and p.startswith("/world/runs/")]
    assert sorted(runs) == sorted(f"/world/runs/{r['seed']}" for r in rows)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--record", "some"], "invalid choice: 'some'"),
    ],
)
def test_cli_record_bad_value_is_one_line(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["montecarlo", "--scenario", SC.name, "--runs", "2", "--out", str(tmp_path / "x"), *argv])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and needle in err.splitlines()[-1] and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_run_many_record_bad_value_is_refused_before_touching_out(tmp_path):
    with pytest.raises(ConfigError, match="record must be one of none, failures, all, full, got 'everything'"):
        run_many(StudyConfig(SC, snr=SNR), 2, tmp_path / "x", record="everything")
    assert not (tmp_path / "x").exists()


def test_view_opens_a_study_or_one_of_its_runs(study, monkeypatch, capsys):
    """``view STUDY_DIR`` runs the viewer on study.rrd, ``--run SEED`` on runs/SEED.rrd; a run
    without a recording, or --run with a file, is a one-line error (exit 2)."""
    import subprocess

    out, _, rows, failed = study
    opened: list[list[str]] = []
    monkeypatch.setattr(subprocess, "call", lambda cmd: opened.append(cmd) or 0)
    assert main(["view", str(out), "--web"]) == 0
    assert opened[-1][-1] == str(out / "study.rrd")
    assert main(["view", str(out), "--run", str(failed[0]), "--web"]) == 0
    assert opened[-1][-1] == str(out / "runs" / f"{failed[0]}.rrd")
    arrived = next(r["seed"] for r in rows if r["success"])
    assert main(["view", str(out), "--run", str(arrived)]) == 2
    err = capsys.readouterr().err
    assert f"has no recording of run {arrived} (runs/{arrived}.rrd)" in err
    assert len(err.strip().splitlines()) == 1
    assert main(["view", str(out / "study.rrd"), "--run", "3"]) == 2
    assert "--run needs a study folder" in capsys.readouterr().err


def test_a_study_of_other_settings_discarded_with_force_loses_its_recordings(study, tmp_path):
    out = tmp_path / "forced"
    run_many(StudyConfig(SC, snr=SNR), 2, out, workers=1, progress=False, record="all")
    assert (out / "study.rrd").exists() and len(list((out / "runs").iterdir())) == 2
    other = StudyConfig(dataclasses.replace(SC, t_max=3.0), snr=SNR)
    run_many(other, 1, out, workers=1, progress=False, force=True, record="none")
    assert not (out / "study.rrd").exists() and not list((out / "runs").iterdir())


def test_the_notebooks_tables_link_every_failure_to_its_recording(study):
    """``study.failures_table`` (notebooks 05 and 07) and ``study.recordings_overview`` (08 and 10):
    each failed run with its outcome and a link that resolves to its recording."""
    import re

    from mpcgraph_lib.study import failures_table, recordings_overview

    out, _, rows, failed = study
    text = failures_table(out, relative_to=out.parent)
    assert text.startswith(f"**{len(failed)} of {len(rows)} runs missed the goal**")
    links = re.findall(r"\]\(([^)]+\.rrd)\)", text)
    assert (out.parent / links[0]).resolve() == (out / "study.rrd").resolve()
    assert sorted(links[1:]) == sorted(f"{out.name}/runs/{s}.rrd" for s in failed)
    assert all((out.parent / p).is_file() for p in links)
    for r in rows:
        assert (f"| {r['seed']} | {r['reason']} |" in text) == (not r["success"])
    overview = recordings_overview({"the study": out}, per_study=1, relative_to=out.parent)
    line = overview.splitlines()[-1]
    assert line.startswith(f"| the study | {len(rows)} | {len(failed)} | [study.rrd]({out.name}/study.rrd) |")
    assert f"[{failed[0]}]({out.name}/runs/{failed[0]}.rrd)" in line
