"""Benchmark table: NMPC solve time and quality per solver path, graph building scaling, Monte Carlo throughput.

Every ratio compares configurations measured in the same process, one after the other; the
machine may be shared, so the load average before and after is recorded with the results.
Per solver path: per-step times of nominal closed-loop missions; at the states of a noisy run,
each path's plan cost against IPOPT's converged NLP started from the same guess (per-step
suboptimality and the same-problem speed-up); the time of the closed loop outside the solver;
Monte Carlo studies (success rates on the same seeds, projected 1000-run study times).  Prints
every target of issue 14 as met or missed and writes ``benchmarks/results.json``.  Run with
``python -m benchmarks [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.affinity import translate

from mpcgraph_lib import graph, maps, montecarlo, scenarios, simulate, studyfolder, studyrecording
from mpcgraph_lib.files import write_json_atomic, write_npy_atomic
from mpcgraph_lib.mpc import SOLVERS, NodeMPC

#: the real-time-iteration solver paths measured against IPOPT
RTI_PATHS = tuple(s for s in SOLVERS if s != "ipopt")
VESSELS = ("fully-actuated", "differential")


def configurations(base: scenarios.Scenario) -> list[tuple[str, dict]]:
    """The solver configurations compared on a scenario: the IPOPT baseline first, then every other
    solver with the scenario's settings, then the RTI with one SQP iteration more per sample."""
    confs = [("ipopt", {"solver": "ipopt"})]
    confs += [(s, {"solver": s}) for s in SOLVERS if s != "ipopt"]
    more = base.mpc.rti_iterations + 1
    confs.append((f"rti-{more}it", {"solver": "rti", "rti_iterations": more}))
    return confs


def nmpc_table(repeats: int) -> list[dict]:
    rows = []
    for name in ("fully-actuated", "differential"):
        base = scenarios.get_scenario(name)
        for solver, changes in configurations(base):
            sc = dataclasses.replace(base, mpc=dataclasses.replace(base.mpc, **changes))
            mission = simulate.prepare(sc)
            ms, cost, ok, steps, reasons, viol = [], [], True, 0, [], []
            for _ in range(repeats):
                run = simulate.run_mission(mission, record_predictions=False)
                ms.append(run.solve_ms)
                cost.append(simulate.closed_loop_cost(run, mission))
                ok &= run.success
                steps += run.steps
                reasons.append(run.reason)
                viol.append(sum(simulate.violations(run, mission).values()))
            allms = np.concatenate(ms)
            rows.append(
                {
                    "scenario": name,
                    "solver": solver,
                    "median_ms": float(np.median(allms)),
                    "p90_ms": float(np.percentile(allms, 90)),
                    "max_ms": float(np.max(allms)),
                    "steps": steps,
                    "cost": float(np.mean(cost)),
                    "success": bool(ok),
                    "violations": int(sum(viol)),
                    "sim_time_s": run.sim_time,
                }
            )
        ref = next(r for r in rows if r["scenario"] == name and r["solver"] == "ipopt")
        for r in rows:
            if r["scenario"] == name:
                r["speedup_vs_ipopt"] = ref["median_ms"] / r["median_ms"]
                r["cost_vs_ipopt"] = r["cost"] / ref["cost"]
    return rows


def with_solver(sc: scenarios.Scenario, solver: str, **changes) -> scenarios.Scenario:
    """The scenario with another NMPC solver (and other MPC settings)."""
    return dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, solver=solver, **changes))


class MeteredController(simulate.NodeMPCController):
    """The default controller, adding up the CPU time of its solves."""

    def __init__(self, mission: simulate.Mission) -> None:
        super().__init__(mission)
        self.solve_cpu_s = 0.0

    def control(self, x: np.ndarray, node: int):
        res = super().control(x, node)
        self.solve_cpu_s += res.solve_cpu_s
        return res


def noisy_run(name: str, seed: int, snr: float) -> tuple[simulate.Mission, simulate.Run, dict]:
    """A noisy run with the scenario's default solver, and the time per step outside the solver
    (wall time, and CPU time of this thread)."""
    sc = scenarios.get_scenario(name)
    mission = simulate.prepare(sc)
    noise = simulate.ActuatorNoise.for_scenario(sc, snr)
    simulate.run_mission(mission, seed=seed, noise=noise, record_predictions=False, t_max=2.0)  # warm caches
    ctrl = MeteredController(mission)
    t0, c0 = time.perf_counter(), time.thread_time()
    run = simulate.run_mission(mission, seed=seed, noise=noise, record_predictions=False, controller=ctrl)
    wall_ms, cpu_ms = (time.perf_counter() - t0) * 1e3, (time.thread_time() - c0) * 1e3
    loop = {
        "solver": sc.mpc.solver,
        "seed": seed,
        "snr": snr,
        "steps": run.steps,
        "reason": run.reason,
        "wall_ms_per_step": wall_ms / run.steps,
        "solver_ms_per_step": float(np.sum(run.solve_ms)) / run.steps,
        "outside_ms_per_step": (wall_ms - float(np.sum(run.solve_ms))) / run.steps,
        "cpu_ms_per_step": cpu_ms / run.steps,
        "solver_cpu_ms_per_step": ctrl.solve_cpu_s * 1e3 / run.steps,
        "outside_cpu_ms_per_step": (cpu_ms - ctrl.solve_cpu_s * 1e3) / run.steps,
    }
    return mission, run, loop


def replay(
    mission: simulate.Mission, run: simulate.Run, path: str, ipopt: NodeMPC, stride: int = 2, states: int = 600
) -> dict:
    """At the first ``states`` states of ``run`` the path's plan (carrying its own warm start, as
    in a closed loop), and at every ``stride``-th of them IPOPT's converged NLP from the same
    starting guess: relative suboptimality of the plan's cost and the solve times of both."""
    sc = mission.scenario
    mpc = NodeMPC(mission.vessel, with_solver(sc, path).mpc, mission.terminal)
    ctrl = simulate.NodeMPCController(dataclasses.replace(mission, mpc=mpc))
    pol = mission.policy
    rel, t_path, t_ipopt, cpu_path, cpu_ipopt, skipped = [], [], [], [], [], 0
    for k, (x, node) in enumerate(zip(run.X[:states], run.node[:states])):
        before = ctrl.warm
        a = ctrl.control(x, int(node))
        if k % stride:
            continue
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        b = ipopt.solve(*args, goal_node=int(node) == pol.goal_id, warm=before)
        if not (a.success and b.success):
            skipped += 1
            continue
        J_a, J_b = mpc.objective(a.warm), ipopt.objective(b.warm)
        rel.append((J_a - J_b) / max(abs(J_b), 1e-9))
        t_path.append(a.solve_s * 1e3)
        t_ipopt.append(b.solve_s * 1e3)
        cpu_path.append(a.solve_cpu_s * 1e3)
        cpu_ipopt.append(b.solve_cpu_s * 1e3)
    rel_a = np.array(rel)
    return {
        "scenario": sc.name,
        "solver": path,
        "states": len(rel),
        "not_solved": skipped,
        "subopt_median": float(np.median(rel_a)),
        "subopt_p95": float(np.percentile(rel_a, 95)),
        "subopt_max": float(np.max(rel_a)),
        "path_ms_median": float(np.median(t_path)),
        "ipopt_ms_median": float(np.median(t_ipopt)),
        "speedup_same_problem": float(np.median(t_ipopt) / np.median(t_path)),
        "path_cpu_ms_median": float(np.median(cpu_path)),
        "path_cpu_ms_p90": float(np.percentile(cpu_path, 90)),
        "path_cpu_ms_max": float(np.max(cpu_path)),
        "ipopt_cpu_ms_median": float(np.median(cpu_ipopt)),
        "speedup_same_problem_cpu": float(np.median(cpu_ipopt) / np.median(cpu_path)),
    }


def same_start(mission: simulate.Mission, run: simulate.Run, states: int = 600) -> list[dict]:
    """At the states of ``run`` every other RTI path's plan from one and the same warm start (the
    one the default path carries in closed loop): how far the paths' plans differ when they start
    alike.  The replay lets each path carry its own warm start, so there the paths drift apart as
    any two closed loops do; here only the QP solvers differ."""
    sc, pol = mission.scenario, mission.policy
    ctrl = simulate.NodeMPCController(mission)
    others = {p: NodeMPC(mission.vessel, with_solver(sc, p).mpc, mission.terminal) for p in RTI_PATHS}
    others.pop(sc.mpc.solver, None)
    rel: dict[str, list] = {p: [] for p in others}
    du: dict[str, list] = {p: [] for p in others}
    for x, node in zip(run.X[:states], run.node[:states]):
        before = ctrl.warm
        a = ctrl.control(x, int(node))
        args = (x, pol.rects[node], pol.ref[node], float(pol.heading[node]))
        for path, mpc in others.items():
            b = mpc.solve(*args, goal_node=int(node) == pol.goal_id, warm=before)
            if a.success and b.success:
                J_a, J_b = mission.mpc.objective(a.warm), mpc.objective(b.warm)
                rel[path].append(abs(J_b - J_a) / max(abs(J_a), 1e-9))
                du[path].append(float(np.max(np.abs(a.U - b.U))))
    return [
        {
            "scenario": sc.name,
            "reference": sc.mpc.solver,
            "solver": path,
            "states": len(rel[path]),
            "rel_cost_diff_median": float(np.median(rel[path])),
            "rel_cost_diff_max": float(np.max(rel[path])),
            "max_dF_N_median": float(np.median(du[path])),
            "max_dF_N_max": float(np.max(du[path])),
        }
        for path in others
    ]


def quality_table(seed: int = 0, snr: float = 1.0, stride: int = 2, states: int = 600) -> dict:
    """Per-step suboptimality and same-problem speed-up of every RTI path, the paths from one warm
    start, and the loop overhead, on both vessels."""
    rows, loops, same = [], [], []
    for name in VESSELS:
        mission, run, loop = noisy_run(name, seed, snr)
        loops.append({"scenario": name, **loop})
        ipopt = NodeMPC(mission.vessel, with_solver(mission.scenario, "ipopt").mpc, mission.terminal)
        rows += [replay(mission, run, path, ipopt, stride, min(states, run.steps)) for path in RTI_PATHS]
        same += same_start(mission, run, min(states, run.steps))
    return {"per_step": rows, "loop": loops, "same_start": same}


def tiled_map(base: maps.Map, k: int) -> maps.Map:
    """The arena tiled k x k times: k^2 times the area and the obstacles."""
    x0, y0, x1, y1 = base.bounds
    W, H = x1 - x0, y1 - y0
    obst = [translate(p, i * W, j * H) for i in range(k) for j in range(k) for p in base.obstacles.geoms]
    ws = shapely.box(x0, y0, x0 + k * W, y0 + k * H)
    doc = {
        "type": "FeatureCollection",
        "name": f"{base.name}-x{k * k}",
        "graph_defaults": base.meta.get("graph_defaults", {}),
        "features": [{"type": "Feature", "properties": {"role": "workspace"}, "geometry": shapely.geometry.mapping(ws)}]
        + [
            {"type": "Feature", "properties": {"role": "obstacle"}, "geometry": shapely.geometry.mapping(p)}
            for p in obst
        ],
    }
    return maps.map_from_geojson(json.loads(json.dumps(doc)), name=doc["name"])


def graph_table(seeds: int) -> dict:
    out = {"maps": []}
    ph = maps.load_map("pearl-harbor")
    t = [graph.build_graph(ph, graph.config_for_map(ph), seed=s).stopping["wall_s"] for s in range(seeds)]
    out["pearl_harbor_s"] = float(np.median(t))
    base = maps.load_map("four-obstacles")
    ns, ts = [], []
    for k in (1, 2, 4):
        m = tiled_map(base, k)
        cfg = graph.config_for_map(m)
        for s in range(seeds):
            t0 = time.perf_counter()
            g = graph.build_graph(m, cfg, seed=s)
            ts.append(time.perf_counter() - t0)
            ns.append(g.n_nodes)
        out["maps"].append(
            {
                "map": m.name,
                "area_factor": k * k,
                "nodes": float(np.mean(ns[-seeds:])),
                "build_s": float(np.median(ts[-seeds:])),
            }
        )
    n = np.array([r["nodes"] for r in out["maps"]])
    tt = np.array([r["build_s"] for r in out["maps"]])
    out["fitted_exponent"] = float(np.polyfit(np.log(n), np.log(tt), 1)[0])
    out["nlogn_exponent_same_range"] = float(np.polyfit(np.log(n), np.log(n * np.log(n)), 1)[0])
    return out


def timed_study(sc: scenarios.Scenario, runs: int, workers: int) -> dict:
    """A Monte Carlo study at SNR 1 (seeds 0..runs-1) after a one-run warm-up of the compiled-code caches."""
    cfg = montecarlo.StudyConfig(sc, snr=1.0)
    with tempfile.TemporaryDirectory() as d:
        montecarlo.run_many(cfg, 1, Path(d) / "mc", workers=1, progress=False)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        s = montecarlo.run_many(cfg, runs, Path(d) / "mc", workers=workers, progress=False)
        wall = time.perf_counter() - t0
    return {
        "scenario": sc.name,
        "solver": sc.mpc.solver,
        "runs": runs,
        "workers": workers,
        "wall_s": wall,
        "runs_per_s": runs / wall,
        "successes": s["successes"],
        "rate": s["rate"],
        "wilson95": s["wilson95"],
    }


def mc_table(runs: int, diff_runs: int) -> dict:
    """Studies at SNR 1 on the same seeds: the fully actuated one with 1 and 2 local workers (worker
    start-up included) for the default path, and every RTI path on both vessels on all workers,
    for the success rates and the projected time of the two 1000-run studies."""
    fa, diff = (scenarios.get_scenario(n) for n in VESSELS)
    w = os.cpu_count() or 1
    res: dict = {"scaling": [timed_study(fa, runs, k) for k in (1, 2)], "studies": []}
    res["speedup_2_vs_1"] = res["scaling"][1]["runs_per_s"] / res["scaling"][0]["runs_per_s"]
    for path in RTI_PATHS:
        a = res["scaling"][1] if path == fa.mpc.solver and w == 2 else timed_study(with_solver(fa, path), runs, w)
        b = timed_study(with_solver(diff, path), diff_runs, w)
        res["studies"] += [a, b]
        res[f"projected_two_studies_s[{path}]"] = 1000 / a["runs_per_s"] + 1000 / b["runs_per_s"]
    return res


def recording_table(runs: int, diff_runs: int) -> dict:
    """Issue 22: what recording costs a study, in CPU time of one process (robust to the machine's
    load, unlike a study's wall time): each seed is run with ``record="none"`` and with
    ``record="all"`` one after the other (predictions kept and the full ``.rrd`` made), and
    ``study.rrd`` is built from those runs as :func:`run_many` builds it.  The fully actuated
    vessel at SNR 1 (the paper's noise) and the differential one at SNR 0.25 (a third fail).  Then
    the same seeds as whole studies, without and with recording (:func:`study_wall_times`)."""
    rows = []
    for name, snr, n in (("fully-actuated", 1.0, runs), ("differential", 0.25, diff_runs)):
        sc = scenarios.get_scenario(name)
        cfg = montecarlo.StudyConfig(sc, snr=snr)
        montecarlo.run_one_seed(sc, 0, snr)  # warm-up: the mission and the compiled code
        plain, recorded, sizes, done = [], [], [], {}
        with tempfile.TemporaryDirectory() as d:
            folder = studyfolder.StudyFolder(Path(d), False)
            folder.trajectories.mkdir()
            for seed in range(n):
                t0 = time.process_time()
                row = montecarlo.run_one_seed(sc, seed, snr, record="none")
                plain.append(time.process_time() - t0)
                t0 = time.process_time()
                rec = montecarlo.run_one_seed(sc, seed, snr, record="all")
                recorded.append(time.process_time() - t0)
                sizes.append(len(rec["rrd"]))
                write_npy_atomic(folder.trajectory_file(seed), row.pop("path"))
                studyrecording.save_run_recordings(folder, {**row, "rrd": None, "recovery_xy": rec["recovery_xy"]})
                done[seed] = row
            t0 = time.process_time()
            studyrecording.write_study_recording(folder, cfg, done)
            study_cpu = time.process_time() - t0
            study_mb = folder.recording.stat().st_size / 1e6
        extra = np.array(recorded) - np.array(plain)
        wall = study_wall_times(cfg, n)
        rows.append(
            {
                "scenario": name,
                "snr": snr,
                "runs": n,
                "failures": sum(not r["success"] for r in done.values()),
                "run_cpu_s_median": float(np.median(plain)),
                "recording_extra_cpu_s_median": float(np.median(extra)),
                "recording_extra_percent_median": float(100 * np.median(extra / np.array(plain))),
                "run_rrd_MB_median": float(np.median(sizes)) / 1e6,
                "study_rrd_cpu_s": study_cpu,
                "study_rrd_MB": study_mb,
                **wall,
            }
        )
    return {"rows": rows}


def study_wall_times(cfg: montecarlo.StudyConfig, n: int, repeats: int = 2) -> dict:
    """The wall time of a whole study (2 workers, ``run_many`` as ``mpcgraph montecarlo`` calls it)
    with ``record="none"`` and with the default ``record="failures"`` on the same seeds, one after
    the other, ``repeats`` times in turn; each mode's fastest, and the extra of recording in s and %
    (``study.rrd`` written at the end included)."""
    times: dict[str, list[float]] = {"none": [], "failures": []}
    with tempfile.TemporaryDirectory() as d:
        for i in range(repeats):
            for mode in times:
                t0 = time.perf_counter()
                montecarlo.run_many(cfg, n, Path(d) / f"{mode}-{i}", workers=2, progress=False, record=mode)
                times[mode].append(time.perf_counter() - t0)
    plain, rec = min(times["none"]), min(times["failures"])
    return {
        "study_wall_s_record_none": plain,
        "study_wall_s_record_failures": rec,
        "study_wall_extra_percent": 100 * (rec - plain) / plain,
    }


#: issue 14's targets per vessel (medians on a 2-core machine): NMPC median per step in ms and
#: speed-up against a warm-started IPOPT solve of the same problem
#: issue 21: NMPC per sample (all its SQP iterations), CPU median, and speed-up over warm IPOPT
NMPC_TARGETS = {"fully-actuated": (0.25, 50.0), "differential": (0.40, 40.0)}


def _plan_qps(plan, *args) -> list[tuple]:
    """The arguments of every ``trajectory._solve_qp`` call that ``plan(*args)`` makes."""
    from unittest import mock

    from mpcgraph_lib import trajectory

    with mock.patch.object(trajectory, "_solve_qp", wraps=trajectory._solve_qp) as solve:
        plan(*args)
    return [c.args for c in solve.call_args_list]


def baseline_table(repeats: int) -> list[dict]:
    """The trajectory baseline's (re-)plan on each scenario's route, timed with its speed profile's
    passes in C (the default) and in Python (without a C compiler), and its QPs given to HiGHS as
    their nonzeros (the default) and as dense matrices, one after the other here: the baseline
    re-plans about 100 times in a noisy differential run."""
    from unittest import mock

    from mpcgraph_lib import policy, trajectory, vessels

    rows = []
    for name in VESSELS:
        sc = scenarios.get_scenario(name)
        m, _, g = scenarios.scenario_graph(sc)
        pol = policy.plan(g, sc.start[:2], sc.goal, m)
        v = vessels.load_vessel(sc.vessel)
        cfg = trajectory.TrajectoryConfig(box_margin=sc.mpc.margin[0])
        row: dict = {"scenario": name}
        passes = {"python": trajectory._speed_profile_py, "c": trajectory._speed_profile}
        for label, profile in passes.items():
            plans, alone = [], []
            with mock.patch.object(trajectory, "_speed_profile", profile):
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    tr = trajectory.plan_trajectory(pol.rects, pol.route, sc.start[:2], sc.goal, v, cfg, sc.start[2])
                    plans.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    profile(np.maximum(tr.speed, 1e-3) * 1.3, np.diff(tr.s), 0.0, 0.05, 0.03)
                    alone.append(time.perf_counter() - t0)
            row[f"plan_ms[{label}]"] = 1e3 * float(np.median(plans))
            row[f"profile_ms[{label}]"] = 1e3 * float(np.median(alone))
        row["samples"] = len(tr.t)
        row["plan_speedup"] = row["plan_ms[python]"] / row["plan_ms[c]"]
        # the plan's QPs (two passes), each solved as HiGHS is given it and as dense matrices
        qps = _plan_qps(trajectory.plan_trajectory, pol.rects, pol.route, sc.start[:2], sc.goal, v, cfg, sc.start[2])
        for label, dense in (("dense", True), ("nonzeros", False)):
            t0 = time.perf_counter()
            for _ in range(repeats):
                for qp in qps:
                    trajectory._solve_qp(*qp, dense=dense)
            row[f"qp_ms[{label}]"] = 1e3 * (time.perf_counter() - t0) / (repeats * len(qps))
        rows.append(row)
    return rows


def _row(rows: list[dict], scenario: str, solver: str) -> dict:
    return next(x for x in rows if x["scenario"] == scenario and x["solver"] == solver)


def targets(results: dict) -> list[tuple[str, float | None, str, float]]:
    """``(label, measured value, op, bound)`` of every target of issue 21 (and issue 14's before it),
    per SQP path, and the earlier graph and worker-scaling targets; ``None`` where the benchmark
    cannot measure it."""
    out = []
    q, mc = results["quality"], results["montecarlo"]
    for path in RTI_PATHS:
        for name, (ms, speedup) in NMPC_TARGETS.items():
            step = _row(q["per_step"], name, path)
            out += [
                (f"{name} NMPC median <= {ms} ms (CPU time) [{path}]", step["path_cpu_ms_median"], "<=", ms),
                (
                    f"{name} speed-up vs warm IPOPT >= {speedup:g}x (CPU time) [{path}]",
                    step["speedup_same_problem_cpu"],
                    ">=",
                    speedup,
                ),
                (f"{name} per-step suboptimality median <= 1 % [{path}]", 100 * step["subopt_median"], "<=", 1.0),
                (f"{name} per-step suboptimality p95 <= 5 % [{path}]", 100 * step["subopt_p95"], "<=", 5.0),
            ]
        failing = sum((not r["success"]) or r["violations"] > 0 for r in results["nmpc"] if r["solver"] == path)
        out.append((f"nominal runs: goal, zero violations (failing runs) [{path}]", failing, "<=", 0))
        out.append(
            (
                f"both 1000-run studies <= 480 s together (projected) [{path}]",
                mc[f"projected_two_studies_s[{path}]"],
                "<=",
                480.0,
            )
        )
    default = scenarios.get_scenario("differential").mpc.solver
    for path in RTI_PATHS:
        if path != default:
            drop = (
                _row(mc["studies"], "differential", default)["rate"] - _row(mc["studies"], "differential", path)["rate"]
            )
            out.append((f"differential SNR-1 success rate drop vs {default} (same seeds) [{path}]", drop, "<=", 0.0))
    for loop in q["loop"]:
        label = f"{loop['scenario']} loop outside the solver <= 0.1 ms per step (CPU time)"
        out.append((label, loop["outside_cpu_ms_per_step"], "<=", 0.1))
    out.append(("whole make from a fresh clone <= 20 min (not measured here: time `make`)", None, "<=", 20.0))
    out.append(("pearl-harbor graph <= 0.5 s", results["graph"]["pearl_harbor_s"], "<=", 0.5))
    out.append(("Monte Carlo 2 workers / 1 worker >= 1.8x", mc["speedup_2_vs_1"], ">=", 1.8))
    return out


def check_targets(results: dict) -> list[dict]:
    rows = []
    for label, value, op, bound in targets(results):
        met = None if value is None else bool(value <= bound if op == "<=" else value >= bound)
        rows.append({"target": label, "value": value, "bound": bound, "op": op, "met": met})
    return rows


def print_recording(results: dict) -> None:
    if "recording" in results:
        print("\nStudy recordings (issue 22): CPU time of a run without and with its full recording, same seeds")
        for r in results["recording"]["rows"]:
            print(
                f"  {r['scenario']:16s} SNR {r['snr']:<5g} {r['runs']:3d} runs ({r['failures']:2d} failed): run "
                f"{r['run_cpu_s_median']:.2f} s, recording +{r['recording_extra_cpu_s_median']:.3f} s "
                f"(+{r['recording_extra_percent_median']:.1f} %), run.rrd {r['run_rrd_MB_median']:.2f} MB; "
                f"study.rrd of these runs {r['study_rrd_cpu_s']:.2f} s, {r['study_rrd_MB']:.2f} MB"
            )
            if "study_wall_s_record_none" in r:
                print(
                    f"  {'':16s} the whole study, 2 workers, wall (fastest of 2): --record none "
                    f"{r['study_wall_s_record_none']:.1f} s, --record failures {r['study_wall_s_record_failures']:.1f} s "
                    f"({r['study_wall_extra_percent']:+.1f} %)"
                )


def print_results(results: dict) -> None:
    print("\nNMPC per step (closed-loop nominal missions; ratios against warm-started IPOPT in this process)")
    print(
        f"{'scenario':16s} {'solver':12s} {'median ms':>9s} {'p90 ms':>8s} {'max ms':>8s} {'speed-up':>9s} "
        f"{'cost/IPOPT':>10s} {'goal':>5s} {'viol':>5s}"
    )
    for r in results["nmpc"]:
        print(
            f"{r['scenario']:16s} {r['solver']:12s} {r['median_ms']:9.3f} {r['p90_ms']:8.3f} {r['max_ms']:8.2f} "
            f"{r['speedup_vs_ipopt']:8.1f}x {r['cost_vs_ipopt']:10.3f} {str(r['success']):>5s} {r['violations']:5d}"
        )
    q = results["quality"]
    print("\nAt the states of a noisy run (SNR 1, seed 0): the plan against IPOPT converged from the same guess")
    print("(relative suboptimality of the plan's cost; solve times per step as CPU time and as wall time)")
    print(
        f"{'scenario':16s} {'solver':12s} {'states':>6s} {'subopt median':>13s} {'p95':>8s} {'max':>8s} "
        f"{'CPU ms':>7s} {'p90':>7s} {'max':>7s} {'IPOPT':>7s} {'speed-up':>8s} {'wall ms':>8s} {'IPOPT':>7s} "
        f"{'speed-up':>8s}"
    )
    for r in q["per_step"]:
        print(
            f"{r['scenario']:16s} {r['solver']:12s} {r['states']:6d} {100 * r['subopt_median']:12.3f}% "
            f"{100 * r['subopt_p95']:7.2f}% {100 * r['subopt_max']:7.1f}% {r['path_cpu_ms_median']:7.3f} "
            f"{r['path_cpu_ms_p90']:7.3f} {r['path_cpu_ms_max']:7.2f} {r['ipopt_cpu_ms_median']:7.2f} "
            f"{r['speedup_same_problem_cpu']:7.1f}x {r['path_ms_median']:8.3f} {r['ipopt_ms_median']:7.2f} "
            f"{r['speedup_same_problem']:7.1f}x"
        )
    for r in q.get("same_start", []):
        print(
            f"  from {r['reference']}'s warm start at {r['states']} states, {r['scenario']} {r['solver']}: plan cost "
            f"differs by {r['rel_cost_diff_median']:.1e} (median), {r['rel_cost_diff_max']:.1e} (max) relative; "
            f"largest force difference {r['max_dF_N_median']:.1e} N (median), {r['max_dF_N_max']:.1e} N (max)"
        )
    for r in q["loop"]:
        print(
            f"  loop outside the solver, {r['scenario']} ({r['solver']}, {r['steps']} steps, {r['reason']}): "
            f"CPU {r['outside_cpu_ms_per_step']:.3f} ms per step (solver {r['solver_cpu_ms_per_step']:.3f} ms), "
            f"wall {r['outside_ms_per_step']:.3f} ms (solver {r['solver_ms_per_step']:.3f} ms)"
        )
    g = results["graph"]
    print(f"\nGraph building: pearl-harbor {g['pearl_harbor_s'] * 1e3:.0f} ms (median)")
    for r in g["maps"]:
        print(f"  {r['map']:24s} area x{r['area_factor']:<3d} {r['nodes']:7.0f} nodes {r['build_s'] * 1e3:8.0f} ms")
    print(
        f"  fitted exponent of time vs nodes: {g['fitted_exponent']:.2f} (n log n over this range: "
        f"{g['nlogn_exponent_same_range']:.2f})"
    )
    mc = results["montecarlo"]
    one, two = mc["scaling"]
    print(
        f"\nMonte Carlo (fully-actuated, SNR 1): 1 worker {one['runs_per_s']:.2f} runs/s, "
        f"2 workers {two['runs_per_s']:.2f} runs/s, speed-up {mc['speedup_2_vs_1']:.2f}x"
    )
    for r in mc["studies"]:
        lo, hi = r["wilson95"]
        print(
            f"  {r['scenario']:16s} {r['solver']:12s} {r['runs']:4d} runs, {r['workers']} workers: "
            f"{r['runs_per_s']:.2f} runs/s, success {r['successes']}/{r['runs']} (95 % {lo:.3f}-{hi:.3f})"
        )
    for path in RTI_PATHS:
        print(f"  two 1000-run studies with {path}: projected {mc[f'projected_two_studies_s[{path}]'] / 60:.1f} min")
    print("\nTrajectory baseline: one plan of the route (speed profile's passes in C against Python, this process)")
    for r in results["baseline"]:
        print(
            f"  {r['scenario']:16s} {r['samples']:6d} samples: plan {r['plan_ms[c]']:7.1f} ms "
            f"(Python passes {r['plan_ms[python]']:7.1f} ms, {r['plan_speedup']:.2f}x); "
            f"the passes alone {r['profile_ms[c]']:.2f} ms against {r['profile_ms[python]']:.2f} ms; "
            f"its HiGHS QP {r['qp_ms[nonzeros]']:.1f} ms (as dense matrices {r['qp_ms[dense]']:.1f} ms)"
        )
    print_recording(results)
    print("\nTargets (issue 14)")
    for t in results["targets"]:
        flag = "n/a " if t["met"] is None else "met " if t["met"] else "MISS"
        value = "-" if t["value"] is None else f"{t['value']:10.3f}"
        print(f"  {flag}  {t['target']:78s} {value:>10s}")
    load = results["machine"]
    print(f"load average (1 min) before {load['load_before'][0]:.2f}, after {load['load_after'][0]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and runs")
    ap.add_argument("--runs", type=int, default=None, help="runs of each fully actuated study (default 40, quick 12)")
    ap.add_argument(
        "--diff-runs", type=int, default=None, help="runs of each differential study (default 100, quick 20)"
    )
    ap.add_argument(
        "--states", type=int, default=None, help="states of the noisy run replayed (default 600, quick 200)"
    )
    ap.add_argument(
        "--only", default=None, help="comma-separated sections to measure again, the others kept from results.json"
    )
    args = ap.parse_args()
    runs = args.runs or (12 if args.quick else 40)
    diff_runs = args.diff_runs or (20 if args.quick else 100)
    states = args.states or (200 if args.quick else 600)
    out = Path(__file__).parent / "results.json"
    results: dict = json.loads(out.read_text()) if args.only and out.exists() else {}
    earlier = {"earlier_sections": results["machine"]} if "machine" in results else {}
    results["machine"] = {"cpus": os.cpu_count(), "load_before": list(os.getloadavg()), **earlier}
    sections = {
        "nmpc": lambda: nmpc_table(1 if args.quick else 2),
        "quality": lambda: quality_table(stride=4 if args.quick else 2, states=states),
        "graph": lambda: graph_table(3 if args.quick else 5),
        "montecarlo": lambda: mc_table(runs, diff_runs),
        "recording": lambda: recording_table(runs // 2, diff_runs // 5),
        "baseline": lambda: baseline_table(3 if args.quick else 9),
    }
    only = args.only.split(",") if args.only else list(sections)
    unknown = sorted(set(only) - set(sections))
    if unknown:
        ap.error(f"--only: unknown sections {', '.join(unknown)} (choose from {', '.join(sections)})")
    for key in only:
        results[key] = sections[key]()
        write_json_atomic(out, results)  # what is measured so far, should a later section fail
    results["machine"]["load_after"] = list(os.getloadavg())
    missing = [k for k in sections if k not in results]
    if missing:  # --only on a results.json without them: no targets, only what was measured
        print(f"sections never measured: {', '.join(missing)} (run without --only for the targets)")
        print_recording(results)
    else:
        results["targets"] = check_targets(results)
        print_results(results)
    write_json_atomic(out, results)
    print("wrote benchmarks/results.json")


if __name__ == "__main__":
    main()
