"""Rerun recordings: written completely, and the run can be read back from them."""

from __future__ import annotations

import numpy as np
import pytest
from rrd_read import component_rows, entity_paths

from mpcgraph_lib import recording, scenarios, simulate


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    mission = simulate.prepare(scenarios.get_scenario("fully-actuated"))
    run = simulate.run_mission(mission, t_max=8.0)
    path = recording.to_rrd(run, mission, tmp_path_factory.mktemp("rrd") / "run.rrd")
    return mission, run, path


def test_recording_has_the_entity_tree(recorded):
    mission, run, path = recorded
    paths = entity_paths(path)
    expected = {
        "/description",
        "/world/obstacles",
        "/world/graph/rects",
        "/world/graph/edges",
        "/world/route",
        "/world/refs",
        "/world/goal",
        "/world/usv",
        "/world/usv/trail",
        "/world/mpc/prediction",
        "/world/mpc/rect",
        "/plots/states/u",
        "/plots/states/r",
        "/plots/solver/solve_ms",
    }
    expected |= {f"/plots/inputs/{n}_{kind}" for n in mission.vessel.thruster_names for kind in ("cmd", "applied")}
    assert expected <= paths
    assert not list(path.parent.glob(".*.tmp"))  # no temporary file left behind


def test_recording_holds_every_step_of_the_inputs(recorded):
    mission, run, path = recorded
    for j, name in enumerate(mission.vessel.thruster_names):
        steps, rows = component_rows(path, f"/plots/inputs/{name}_cmd", "Scalars:scalars", timeline="step")
        assert list(steps) == list(range(run.steps))
        np.testing.assert_allclose(np.concatenate(rows), run.F_cmd[:, j])


def test_recording_holds_the_trajectory(recorded):
    mission, run, path = recorded
    steps, rows = component_rows(path, "/world/usv/trail", "LineStrips2D:strips", timeline="step")
    assert len(steps) == len(run.X)
    last = np.asarray(rows[-1][0]).reshape(-1, 2)
    np.testing.assert_allclose(last[-1], run.X[-1, :2], rtol=0, atol=1e-4)


def test_recording_holds_the_rectangles(recorded):
    mission, run, path = recorded
    _, centers = component_rows(path, "/world/graph/rects", "Boxes2D:centers")
    _, halves = component_rows(path, "/world/graph/rects", "Boxes2D:half_sizes")
    c, h = np.asarray(centers[-1]).reshape(-1, 2), np.asarray(halves[-1]).reshape(-1, 2)
    np.testing.assert_allclose(np.column_stack([c - h, c + h]), mission.graph.rects, atol=1e-4)
    _, act = component_rows(path, "/world/mpc/rect", "Boxes2D:centers", timeline="step")
    assert len(act) == len(run.X)


def test_view_command_binds_to_loopback(tmp_path):
    cmd = recording.view_command(tmp_path / "x.rrd", web=True)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"
    assert "--serve-web" in cmd
