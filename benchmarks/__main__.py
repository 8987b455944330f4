"""Benchmark table: NMPC solve time and quality per solver, graph building scaling, Monte Carlo throughput.

Every ratio compares configurations measured in the same process, one after the other.
Writes ``benchmarks/results.json``.  Run with ``python -m benchmarks [--quick]``.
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

from mpcgraph_lib import graph, maps, montecarlo, scenarios, simulate
from mpcgraph_lib.files import write_json_atomic
from mpcgraph_lib.mpc import SOLVERS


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


def mc_table(runs: int, diff_runs: int) -> dict:
    """Runs per second of a fully actuated study with 1 and 2 local workers (worker start-up included),
    and of a differential study on all cores."""
    cfg = montecarlo.StudyConfig(scenarios.get_scenario("fully-actuated"), snr=1.0)
    with tempfile.TemporaryDirectory() as d:  # fill the compiled-code cache once
        montecarlo.run_many(cfg, 1, Path(d) / "mc", workers=1, progress=False)
    res: dict = {}
    for w in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            s = montecarlo.run_many(cfg, runs, Path(d) / "mc", workers=w, progress=False)
            wall = time.perf_counter() - t0
        res[w] = {"runs": runs, "wall_s": wall, "runs_per_s": runs / wall, "rate": s["rate"]}
    res["speedup_2_vs_1"] = res[2]["runs_per_s"] / res[1]["runs_per_s"]
    # the differential study on all workers, to project the time of the two 1000-run studies
    cfg_d = montecarlo.StudyConfig(scenarios.get_scenario("differential"), snr=1.0)
    w = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as d:
        montecarlo.run_many(cfg_d, 1, Path(d) / "mc", workers=1, progress=False)  # caches
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        montecarlo.run_many(cfg_d, diff_runs, Path(d) / "mc", workers=w, progress=False)
        wall = time.perf_counter() - t0
    res["differential"] = {"runs": diff_runs, "workers": w, "wall_s": wall, "runs_per_s": diff_runs / wall}
    res["projected_two_studies_s"] = 1000 / res[2]["runs_per_s"] + 1000 / res["differential"]["runs_per_s"]
    return res


TARGETS = (  # issue: performance targets (medians on a 2-core machine)
    ("fully-actuated NMPC median <= 0.5 ms", lambda r: _nmpc(r, "fully-actuated")["median_ms"], "<=", 0.5),
    ("fully-actuated speed-up vs IPOPT >= 10x", lambda r: _nmpc(r, "fully-actuated")["speedup_vs_ipopt"], ">=", 10.0),
    ("differential NMPC median <= 1 ms", lambda r: _nmpc(r, "differential")["median_ms"], "<=", 1.0),
    ("differential speed-up vs IPOPT >= 10x", lambda r: _nmpc(r, "differential")["speedup_vs_ipopt"], ">=", 10.0),
    (
        "fully-actuated closed-loop cost / IPOPT <= 1.05",
        lambda r: _nmpc(r, "fully-actuated")["cost_vs_ipopt"],
        "<=",
        1.05,
    ),
    ("differential closed-loop cost / IPOPT <= 1.05", lambda r: _nmpc(r, "differential")["cost_vs_ipopt"], "<=", 1.05),
    (
        "nominal runs: goal, zero violations (count of failing runs)",
        lambda r: sum((not x["success"]) or x["violations"] > 0 for x in r["nmpc"] if x["solver"] == "rti"),
        "<=",
        0,
    ),
    ("pearl-harbor graph <= 0.5 s", lambda r: r["graph"]["pearl_harbor_s"], "<=", 0.5),
    ("Monte Carlo 2 workers / 1 worker >= 1.8x", lambda r: r["montecarlo"]["speedup_2_vs_1"], ">=", 1.8),
    ("both 1000-run studies <= 600 s (projected)", lambda r: r["montecarlo"]["projected_two_studies_s"], "<=", 600.0),
)


def _nmpc(results: dict, scenario: str) -> dict:
    """The row of the default solver of a scenario."""
    default = scenarios.get_scenario(scenario).mpc.solver
    return next(x for x in results["nmpc"] if x["scenario"] == scenario and x["solver"] == default)


def check_targets(results: dict) -> list[dict]:
    rows = []
    for label, value, op, bound in TARGETS:
        v = float(value(results))
        met = v <= bound if op == "<=" else v >= bound
        rows.append({"target": label, "value": v, "bound": bound, "op": op, "met": bool(met)})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks")
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    results = {
        "machine": {"cpus": os.cpu_count()},
        "nmpc": nmpc_table(1 if args.quick else 2),
        "graph": graph_table(3 if args.quick else 5),
        "montecarlo": mc_table(12 if args.quick else 40, 4 if args.quick else 12),
    }
    results["targets"] = check_targets(results)
    print("\nNMPC per step (closed-loop nominal missions; ratios against warm-started IPOPT in this process)")
    print(
        f"{'scenario':16s} {'solver':8s} {'median ms':>9s} {'p90 ms':>8s} {'max ms':>8s} {'speed-up':>9s} "
        f"{'cost/IPOPT':>10s} {'goal':>5s} {'viol':>5s}"
    )
    for r in results["nmpc"]:
        print(
            f"{r['scenario']:16s} {r['solver']:8s} {r['median_ms']:9.3f} {r['p90_ms']:8.3f} {r['max_ms']:8.2f} "
            f"{r['speedup_vs_ipopt']:8.1f}x {r['cost_vs_ipopt']:10.3f} {str(r['success']):>5s} {r['violations']:5d}"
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
    print(
        f"\nMonte Carlo (fully-actuated, SNR 1): 1 worker {mc[1]['runs_per_s']:.2f} runs/s, "
        f"2 workers {mc[2]['runs_per_s']:.2f} runs/s, speed-up {mc['speedup_2_vs_1']:.2f}x"
    )
    print(
        f"Monte Carlo (differential, SNR 1, {mc['differential']['workers']} workers): "
        f"{mc['differential']['runs_per_s']:.2f} runs/s; two 1000-run studies projected at "
        f"{mc['projected_two_studies_s'] / 60:.1f} min"
    )
    print("\nTargets")
    for t in results["targets"]:
        print(f"  {'met ' if t['met'] else 'MISS'}  {t['target']:62s} {t['value']:10.3f}")
    write_json_atomic(Path(__file__).parent / "results.json", results)
    print("wrote benchmarks/results.json")


if __name__ == "__main__":
    main()
