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


# ---------------------------------------------------------------------------------------
# temporary files of a compilation that was killed (issue 23)


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_the_sweep_removes_only_the_temporaries_of_dead_processes(tmp_path):
    import os

    from mpcgraph_lib.resources import sweep_stale_temporaries

    dead, alive = _dead_pid(), os.getpid()
    names = {
        f".rti_fa_0123456789abcdef_{dead}_17.c": False,  # removed
        f".rti_fa_0123456789abcdef_{dead}_17.so": False,
        f".plant_fedcba9876543210_{dead}_5.so": False,
        f".rti_fa_0123456789abcdef_{alive}_18.c": True,  # a live process is still compiling it
        "rti_fa_0123456789abcdef.so": True,  # the libraries
        f".rti_fa_0123456789abcdef_{dead}_17.c.bak": True,  # anything else
        "terminal_x_0123.json": True,
        f".notes_{dead}_1.c": True,
    }
    for n in names:
        (tmp_path / n).write_text("x")
    removed = sweep_stale_temporaries(tmp_path)
    assert sorted(p.name for p in removed) == sorted(n for n, keep in names.items() if not keep)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(n for n, keep in names.items() if keep)
    assert sweep_stale_temporaries(tmp_path / "missing") == []


def _start_run(tmp_path):
    import os
    import subprocess
    import sys
    import time

    cache = tmp_path / "cache"
    env = {**os.environ, "MPCGRAPH_CACHE": str(cache), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "mpcgraph_lib.cli", "run", "--scenario", "fully-actuated"]
    cmd += ["--out", str(tmp_path / "run"), "--no-rrd"]
    # a session of its own: a kill can take the run's compiler with it (killpg), as a killed job's is
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    t0 = time.monotonic()
    while time.monotonic() - t0 < 180 and proc.poll() is None:
        if cache.is_dir() and any(p.name.startswith(".") and p.suffix == ".c" for p in cache.iterdir()):
            return proc, cache
        time.sleep(0.005)
    proc.kill()
    raise AssertionError(f"no compilation seen: {proc.communicate()}")


def _temporaries(cache) -> list[str]:
    from mpcgraph_lib.resources import TEMPORARY_NAME

    return [p.name for p in cache.iterdir() if TEMPORARY_NAME.fullmatch(p.name)]


def test_a_run_terminated_while_compiling_leaves_no_temporary(tmp_path):
    import signal

    proc, cache = _start_run(tmp_path)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, (proc.returncode, stderr)
    assert stderr == "mpcgraph run: interrupted (SIGTERM)\n", stderr
    assert _temporaries(cache) == []


def test_the_temporaries_of_a_killed_run_are_swept_when_the_cache_is_next_opened(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    proc, cache = _start_run(tmp_path)
    # no handler runs: its temporaries stay.  The whole process group, the compiler too: a compiler
    # left running would write its output after the sweep below (seen in CI, 2026-12-21)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    left = _temporaries(cache)
    assert left
    libraries = sorted(p.name for p in cache.iterdir() if p.name not in left)
    env = {**os.environ, "MPCGRAPH_CACHE": str(cache)}
    subprocess.run(
        [sys.executable, "-c", "from mpcgraph_lib import resources; resources.cache_dir()"], env=env, check=True
    )
    assert _temporaries(cache) == [] and sorted(p.name for p in cache.iterdir()) == libraries
