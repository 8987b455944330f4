"""The ``mpcgraph`` command: argument parsing and error reporting only.

Every user mistake ends in one line ``mpcgraph <cmd>: error: ...`` on stderr and exit code
2, never a traceback; a failure of the work itself exits 1; a mission that runs but does not
reach the goal is a result, not an error (exit 0, ``success: false``).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shlex
import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .errors import ConfigError, MpcGraphError
from .interrupts import Interrupted, signals_interrupt
from .studyfolder import RECORD_MODES

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (no usage dump) with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _point(n: int, optional_heading: bool = False) -> Callable[[str], tuple[float, ...]]:
    """An argparse type for ``X,Y`` (n = 2) or ``X,Y,PSI`` (n = 3; with ``optional_heading``,
    ``X,Y`` is accepted too and means ``PSI = 0``)."""
    names = ["X", "Y", "PSI"][:n]

    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        if optional_heading and len(parts) == n - 1:
            parts.append("0")
        if len(parts) != n:
            expected = "X,Y[,PSI] (2 or 3 numbers)" if optional_heading else f"{','.join(names)} ({n} numbers)"
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        try:
            vals = tuple(float(p) for p in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {','.join(names)} numbers, got {text!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"coordinates must be finite, got {text!r}")
        return vals

    parse.__name__ = "point"
    return parse


def _bounded(convert: Callable[[str], Any], ok: Callable[[Any], bool], expected: str) -> Callable[[str], Any]:
    """An argparse type: ``convert`` the text, then require ``ok``; errors say what was expected."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    parse.__name__ = expected
    return parse


_nonneg_int = _bounded(int, lambda v: v >= 0, "a non-negative integer")
_seed = _bounded(int, lambda v: 0 <= v <= 2**63 - 1, "an integer in [0, 2^63 - 1]")
_port = _bounded(int, lambda v: 1 <= v <= 65535, "a port number in [1, 65535]")
_finite_float = _bounded(float, math.isfinite, "a finite number")
_pos_int = _bounded(int, lambda v: v > 0, "a positive integer")
#: ``--workers`` of the commands that run studies.
_WORKERS_HELP = "local worker processes (default: all cores; 1: the runs in this process)"
_prob = _bounded(float, lambda v: 0 < v < 1, "a number in (0, 1)")
_pos_float = _bounded(float, lambda v: math.isfinite(v) and v > 0, "a positive finite number")
_nonneg_float = _bounded(float, lambda v: math.isfinite(v) and v >= 0, "a non-negative finite number")
# "off" (never re-plan) or metres; float("off") raises ValueError, so "off" is kept as itself
_replan_error = _bounded(
    lambda t: t if t == "off" else float(t),
    lambda v: v == "off" or (math.isfinite(v) and v > 0),
    "a positive number of metres or off",
)


def _numbers(n: int, names: str) -> Callable[[str], tuple[float, ...]]:
    """An argparse type: ``n`` finite numbers separated by commas (``names`` says which)."""
    return _bounded(
        lambda text: tuple(float(p) for p in text.split(",")),
        lambda vals: len(vals) == n and all(math.isfinite(v) for v in vals),
        f"{names} ({n} numbers)",
    )


def _sea_numbers(form: str, lo: int, hi: int, checks: tuple[tuple[str, str], ...]) -> Callable[[str], Any]:
    """An argparse type for a sea option: ``lo`` to ``hi`` finite comma-separated numbers, the i-th
    one ``>= 0`` or ``> 0`` as ``checks[i][0]`` says (``""``: any); ``form`` is what is expected."""

    def ok(vals: tuple[float, ...]) -> bool:
        if not lo <= len(vals) <= hi or not all(math.isfinite(v) for v in vals):
            return False
        return all(c != ">=0" or v >= 0 for v, (c, _) in zip(vals, checks)) and all(
            c != ">0" or v > 0 for v, (c, _) in zip(vals, checks)
        )

    rules = ", ".join(f"{name} {c[:-1]} {c[-1]}" for c, name in checks if c)
    return _bounded(lambda text: tuple(float(p) for p in text.split(",")), ok, f"{form} (finite numbers, {rules})")


_current = _sea_numbers("SPEED,DIR", 2, 2, ((">=0", "SPEED"), ("", "DIR")))
_current_var = _sea_numbers(
    "SIGMA_SPEED,SIGMA_DIR[,TAU]", 2, 3, ((">=0", "SIGMA_SPEED"), (">=0", "SIGMA_DIR"), (">0", "TAU"))
)
_wind = _sea_numbers(
    "SPEED,DIR[,GUST[,GUST_TAU]]", 2, 4, ((">=0", "SPEED"), ("", "DIR"), (">=0", "GUST"), (">0", "GUST_TAU"))
)


def _print_json(doc: Any) -> None:
    from .files import to_jsonable

    print(json.dumps(to_jsonable(doc), indent=1))


def _check_out_file(path: str | None, force: bool) -> Path | None:
    from .files import check_out_file

    return None if path is None else check_out_file(path, force)


#: Library arguments whose command-line flag is not ``--`` + the name with dashes.
_FLAG_OF = {"seed_base": "--seed"}


def _flag_wording(exc: MpcGraphError) -> str:
    """The message of a library error with the arguments it names worded as flags."""
    msg = str(exc)
    for name in exc.arguments:
        flag = _FLAG_OF.get(name, "--" + name.replace("_", "-"))
        msg = re.sub(rf"\bset {name}\b", f"use {flag}", msg)
        if msg.startswith((name + " ", name + ":")):
            msg = flag + msg[len(name) :]
    return msg


# ---------------------------------------------------------------------------------------
# sub-commands


def _cmd_maps(args: argparse.Namespace) -> int:
    from .maps import builtin_maps, load_map

    for name in builtin_maps():
        m = load_map(name)
        x0, y0, x1, y1 = m.bounds
        print(
            f"{name:16s} {x1 - x0:g} m x {y1 - y0:g} m, {len(m.obstacles.geoms)} obstacles, "
            f"free water {m.free.area:.0f} m^2"
        )
    return 0


def _cmd_map_import(args: argparse.Namespace) -> int:
    from .files import write_text_atomic
    from .shoreline import import_shoreline, parse_scale

    out = _check_out_file(args.out, args.force)
    scale = parse_scale(args.scale)
    defaults = {k: v for k, v in (("delta", args.delta), ("max_side", args.max_side)) if v is not None}
    name = args.name or out.name.removesuffix(".geojson").removesuffix(".json")
    result = import_shoreline(args.bbox, scale, args.simplify, name=name, graph_defaults=defaults, centre=args.centre)
    write_text_atomic(out, result.to_geojson_text())
    print(result.summary())
    print(f"wrote {out}")
    return 0


def _cmd_vessel_show(args: argparse.Namespace) -> int:
    from .vessels import load_vessel

    v = load_vessel(args.name)
    if args.json:
        _print_json(v.to_dict())
        return 0
    b = v.bounds
    print(f"{v.name}: {v.description}")
    print(
        f"  mass {v.m:g} kg, I_z {v.I_z:g} kg m^2, x_g {v.x_g:g} m, {v.n_thrusters} thrusters "
        f"({', '.join(v.thruster_names)})"
    )
    print(f"  M = {v.M.tolist()}")
    print(f"  D_linear = {v.D_linear.tolist()}, D_quadratic = {v.D_quadratic.tolist()}")
    print(f"  T = {v.T.tolist()}")
    print(
        f"  bounds: F in [{b.F_min:g}, {b.F_max:g}] N, u in [{b.u_min:g}, {b.u_max:g}] m/s, "
        f"r in [{b.r_min:g}, {b.r_max:g}] rad/s"
    )
    return 0


def _build_graph_from_args(args: argparse.Namespace) -> tuple[Any, Any]:
    from .graph import build_graph, config_for_map
    from .maps import load_map

    m = load_map(args.map)
    cfg = config_for_map(m, pc=args.pc, alpha=args.alpha, repair=False if args.no_repair else None)
    points = [p for p in (getattr(args, "start", None), getattr(args, "goal", None)) if p is not None]
    return m, build_graph(m, cfg, seed=args.seed, points=points)


def _cmd_graph(args: argparse.Namespace) -> int:
    from .files import write_json_atomic

    out = _check_out_file(args.out, args.force)
    m, g = _build_graph_from_args(args)
    s, r = g.stopping, g.repair
    print(
        f"{m.name}: {g.n_nodes} nodes ({_graph_scale(g)}), {len(g.edges)} edges; stopped after {s.failures_in_a_row} "
        f"failures in a row (m* = {s.m_required}), {s.samples} samples, {s.wall_s:.3f} s"
    )
    if r is not None:
        print(
            f"repair phase: {r.nodes} nodes added (grid refined x{r.level}), {r.components_before} -> "
            f"{r.components_after} components in water at least {2 * r.radius_m:.3g} m wide, {r.wall_s:.3f} s"
        )
    if out is not None:
        write_json_atomic(out, g.to_dict())
        print(f"wrote {out}")
    return 0


def _graph_scale(g: Any) -> str:
    p = g.params
    return f"grid step {p.delta_resolved:.3g} m, largest node side {p.max_side_resolved:.3g} m"


def _cmd_route(args: argparse.Namespace) -> int:
    from .files import write_json_atomic
    from .policy import plan

    out = _check_out_file(args.out, args.force)
    m, g = _build_graph_from_args(args)
    pol = plan(g, args.start, args.goal, m)
    print(
        f"{m.name}: {g.n_nodes} nodes; route of {len(pol.route)} nodes (goal square {pol.goal_side:.3g} m): "
        f"{' -> '.join(str(i) for i in pol.route)}; cost {pol.cost_to_go[pol.route[0]]:.4g}"
    )
    if out is not None:
        write_json_atomic(out, pol.to_dict())
        print(f"wrote {out}")
    return 0


def _cmd_terminal(args: argparse.Namespace) -> int:
    import numpy as np

    from .scenarios import mpc_weights
    from .terminal import NoTerminalIngredients, terminal_ingredients
    from .vessels import load_vessel

    v = load_vessel(args.vessel)
    Q, R = mpc_weights(v)
    try:
        ti = terminal_ingredients(v, Q, R)
    except NoTerminalIngredients as exc:
        if args.json:
            _print_json({"exists": False, "vessel": v.name, "reason": str(exc)})
        else:
            print(f"no terminal ingredients: {exc}")
        return 0
    if args.json:
        _print_json({"vessel": v.name, **ti.to_dict()})
        return 0
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    print(f"{v.name}: terminal ingredients (continuous time, error state [x, y, psi, u, v, r])")
    print(f"K (F = K x) =\n{ti.K}")
    print(f"eig(A_K) = {np.round(ti.eig_AK, 4)}")
    print(f"kappa = {ti.kappa:.4g} 1/s  (< -lambda_max(A_K) = {-np.max(ti.eig_AK.real):.4g})")
    print(f"P =\n{ti.P}")
    print(f"alpha_1 = {ti.alpha_1:.4g}, alpha = {ti.alpha:.4g}")
    return 0


def _scenario_from_args(args: argparse.Namespace) -> Any:
    from .scenarios import custom_scenario, get_scenario

    if args.scenario is not None:
        if any(getattr(args, k) is not None for k in ("map", "vessel", "start", "goal")):
            raise ConfigError("give either --scenario or --map/--vessel/--start/--goal, not both")
        return get_scenario(args.scenario)
    missing = [f"--{k}" for k in ("map", "vessel", "start", "goal") if getattr(args, k) is None]
    if missing:
        raise ConfigError(f"without --scenario, {', '.join(missing)} must be given")
    return custom_scenario(args.map, args.vessel, args.start, args.goal)


def _with_solver(sc: Any, solver: str | None) -> Any:
    """The scenario with its NMPC solver replaced (``None`` keeps the scenario's)."""

    from .mpc import SOLVERS

    if solver is None:
        return sc
    if solver not in SOLVERS:
        raise ConfigError(f"unknown solver {solver!r} (choose from {', '.join(SOLVERS)})")
    return replace(sc, mpc=replace(sc.mpc, solver=solver))


def _controlled_scenario(args: argparse.Namespace, method: str) -> Any:
    """The scenario of ``run`` / ``montecarlo`` with ``--solver``, ``--no-repair``,
    ``--footprint``, ``--replan-error``, ``--estimate`` and the sea options applied."""
    sc = _with_solver(_scenario_from_args(args), args.solver)
    if args.footprint is not None:
        sc = replace(sc, footprint=args.footprint)
    if args.no_repair:
        sc = replace(sc, graph=replace(sc.graph, repair=False))
    if args.replan_error is not None:
        if method != "trajectory":
            raise ConfigError(f"--replan-error is a setting of --method trajectory, not of --method {method}")
        from .scenarios import with_replan_error

        sc = with_replan_error(sc, None if args.replan_error == "off" else args.replan_error)
    if args.estimate is not None:
        sc = replace(sc, estimate=args.estimate)
    return _with_sea(sc, args)


def _with_sea(sc: Any, args: argparse.Namespace) -> Any:
    """The scenario with ``--current``, ``--current-var`` and ``--wind`` applied (none given: unchanged)."""
    from .sea import Sea

    if args.current is None and args.current_var is None and args.wind is None:
        return sc
    if args.current_var is not None and args.current is None:
        raise ConfigError(f"--current-var {','.join(f'{v:g}' for v in args.current_var)} needs --current SPEED,DIR")
    given: dict[str, float] = {}
    if args.current is not None:
        given.update(current_speed=args.current[0], current_direction=args.current[1])
    if args.current_var is not None:
        given.update(current_speed_sigma=args.current_var[0], current_direction_sigma=args.current_var[1])
        if len(args.current_var) > 2:
            given.update(current_speed_tau=args.current_var[2], current_direction_tau=args.current_var[2])
    if args.wind is not None:
        given.update(wind_speed=args.wind[0], wind_direction=args.wind[1])
        given.update(dict(zip(("gust_intensity", "gust_tau"), args.wind[2:])))
    return replace(sc, sea=replace(sc.sea or Sea(), **given))


def _method(method: str) -> str:
    """The ``--method`` value, checked (one-line error naming it)."""
    from .tracking import METHODS, check_method

    try:
        return check_method(method)
    except ConfigError:
        raise ConfigError(f"--method {method!r} is unknown (choose from {', '.join(METHODS)})") from None


def _cmd_run(args: argparse.Namespace) -> int:
    from .files import prepare_out_dir
    from .noise import ActuatorNoise
    from .outputs import write_run
    from .simulate import prepare
    from .tracking import check_method, prepare_baseline, run_method

    method = _method(args.method)
    sc = _controlled_scenario(args, method)
    noise = ActuatorNoise.for_scenario(sc, args.snr, args.snr_db) if args.snr is not None else None
    out = args.out or Path("runs") / f"{sc.name}-seed{args.seed}"
    prepare_out_dir(out, "summary.json", force=args.force, create=False)  # refuse before the slow part
    mission = prepare(sc)  # a bad start or goal fails here, before the NMPC is built
    out = prepare_out_dir(out, "summary.json", force=args.force)
    print(
        f"{sc.name}: {mission.graph.n_nodes} nodes ({_graph_scale(mission.graph)}), route of "
        f"{len(mission.policy.route)} nodes; NMPC {mission.mpc.solver_name}, horizon {sc.mpc.horizon}; method {method}",
        flush=True,
    )
    if sc.sea is not None:
        known = "estimated by the NMPC's current observer" if sc.estimate != "none" else "unknown to the NMPC"
        print(f"sea of the plant, {known}: {sc.sea.describe()}", flush=True)
    baseline = prepare_baseline(mission) if check_method(method) == "trajectory" else None
    if baseline is not None:
        print(
            f"planned path: {baseline.trajectory.length:.1f} m, {baseline.trajectory.duration:.1f} s "
            f"({baseline.plan_s:.2f} s to plan)",
            flush=True,
        )
    run, controller = run_method(mission, method, baseline, seed=args.seed, noise=noise)
    s = write_run(run, mission, out, rrd=not args.no_rrd, controller=controller)
    ms = s["mpc"]["solve_ms"]
    print(
        f"{'reached the goal' if s['success'] else 'FAILED: ' + s['reason']} after {s['sim_time_s']:.1f} s "
        f"({s['steps']} steps, {s['recoveries']} recoveries); NMPC solve median {ms['median']:.2f} ms, "
        f"p90 {ms['p90']:.2f} ms, max {ms['max']:.2f} ms; violations {s['violations']}"
    )
    print(f"wrote {out}/summary.json, trajectory.csv, graph.json, route.json{'' if args.no_rrd else ', run.rrd'}")
    return 0


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from .montecarlo import StudyConfig, run_many

    if args.workers is not None and args.scheduler is not None:
        raise ConfigError("give either --workers or --scheduler, not both")
    method = _method(args.method)
    sc = _controlled_scenario(args, method)
    cfg = StudyConfig(sc, snr=args.snr, snr_db=args.snr_db, seed_base=args.seed, method=method)
    s = run_many(
        cfg,
        args.runs,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.quiet,
        force=args.force,
        record=args.record,
    )
    lo, hi = s["wilson95"]
    print(
        f"{s['scenario']}: {s['successes']}/{s['runs']} reached the goal ({100 * s['rate']:.1f} %, "
        f"95 % Wilson interval {100 * lo:.1f}-{100 * hi:.1f} %); failures {s['reasons']}; "
        f"{s['wall_s']:.0f} s on {s['workers']} worker(s)"
    )
    wrote = ["results.csv", "summary.json"] + ([] if args.record == "none" else ["study.rrd"])
    wrote += ["runs/SEED.rrd"] if (Path(args.out) / "runs").is_dir() else []
    print(f"wrote {args.out}/{', '.join(wrote)}")
    if args.record != "none":
        print(f"watch it: mpcgraph view {shlex.quote(str(args.out))} [--run SEED]")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tuning import TuningSettings, tune

    method = _method(args.method)
    sc = _controlled_scenario(args, method)
    st = TuningSettings(args.snr, args.candidates, args.runs, args.eta, args.rounds, args.seed, args.workers)
    rec = tune(sc, method, args.out, st)
    b = rec["best"]
    print(
        f"{sc.name} {method}: best candidate {b['id']} ({b['successes']}/{b['runs']} at SNR {args.snr:g}, seeds from "
        f"{rec['seed_base']}): {', '.join(f'{k} {v:.4g}' if isinstance(v, float) else f'{k} {v}' for k, v in b['values'].items())}; "
        f"{rec['budget_runs']} runs in {rec['wall_s']:.0f} s"
    )
    print(f"wrote {args.out}/tuning.json")
    return 0


#: The port of the gRPC server that ``rerun --serve-web`` starts beside the page (its default).
_RERUN_GRPC_PORT = 9876


def _cmd_view(args: argparse.Namespace) -> int:
    import subprocess

    from .recording import view_command

    p = _recording_to_view(args.file, args.run)
    cmd = view_command(p, web=True if args.web else None, port=args.port)
    if "--serve-web" in cmd:
        # the page alone opens Rerun's welcome screen: its ?url= names the gRPC server that holds the
        # recording (rerun's default port, 9876, bound to 127.0.0.1 like the page)
        url = f"http://127.0.0.1:{args.port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{_RERUN_GRPC_PORT}%2Fproxy"
        print(f"serving the web viewer on 127.0.0.1 only: open {url} (Ctrl-C stops it)", flush=True)
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt as exc:
        if isinstance(exc, Interrupted):  # SIGTERM / SIGHUP: reported as for every command
            raise
        return 0


def _recording_to_view(file: str, run: int | None) -> Path:
    """The ``.rrd`` that ``view FILE`` or ``view STUDY_DIR [--run SEED]`` opens, or a one-line error."""
    from .studyfolder import StudyFolder

    p = Path(file)
    if p.is_dir():
        folder = StudyFolder(p, False)
        if not folder.study.is_file():
            raise ConfigError(f"not a .rrd recording nor a study folder (no study.json): {file!r}")
        q = folder.recording if run is None else folder.run_recording(run)
        if not q.is_file():
            what = "study.rrd" if run is None else f"recording of run {run} (runs/{run}.rrd)"
            how = "failures or all" if run is None else "all (failures records only the runs that miss the goal)"
            raise ConfigError(f"study {file!r} has no {what}: run the study with --record {how}")
        return q
    if run is not None:
        raise ConfigError(f"--run needs a study folder, got the file {file!r}")
    if not p.is_file():
        raise ConfigError(f"recording not found: {file!r}")
    if p.suffix != ".rrd":
        raise ConfigError(f"expected a .rrd recording, got {file!r}")
    return p


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import NotebookOutputsMissing, notebook_paths, run_notebooks

    if not notebook_paths():
        raise ConfigError("no notebooks found (run from a clone of the repository)")
    only = None if args.only is None else [n.strip() for n in args.only.split(",")]
    try:
        times = run_notebooks(fast=args.fast, studies=args.fast or args.studies or only is not None, only=only)
    except NotebookOutputsMissing as exc:  # a failure of the work (exit 1), not of the input
        print(f"mpcgraph reproduce: error: {exc}", file=sys.stderr)
        return 1
    print(f"ran {len(times)} notebooks in {sum(t for _, t in times):.0f} s")
    return 0


# ---------------------------------------------------------------------------------------


def _graph_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", required=True, help="built-in map name (see 'mpcgraph maps') or a GeoJSON file")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the graph sampler (default 0)")
    p.add_argument("--pc", type=_prob, default=None, help="confidence P_c of the stopping rule (13)")
    p.add_argument("--alpha", type=_prob, default=None, help="coverage fraction alpha of the stopping rule (13)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.add_argument("--no-repair", action="store_true", help=_NO_REPAIR_HELP)


_NO_REPAIR_HELP = "the paper's method alone: no repair phase joining the graph's components after sampling"


def _scenario_options(p: argparse.ArgumentParser) -> None:
    """The scenario of ``run`` and ``montecarlo``: a built-in one, or a map, vessel, start and goal."""
    p.add_argument(
        "--scenario",
        default=None,
        help="built-in scenario: fully-actuated, differential, differential-paper or halifax-fully-actuated",
    )
    p.add_argument("--map", default=None, help="map name or GeoJSON file (with --vessel, --start, --goal)")
    p.add_argument("--vessel", default=None, help="vessel name or TOML file")
    p.add_argument(
        "--start", type=_point(3, optional_heading=True), default=None, help="start pose X,Y[,PSI] in m, m, rad (PSI 0)"
    )
    p.add_argument("--goal", type=_point(2), default=None, help="goal X,Y in m")
    p.add_argument("--footprint", choices=("centre", "hull"), default=None, help=_FOOTPRINT_HELP)


_FOOTPRINT_HELP = (
    "what must stay in the water: hull (the free water shrunk by the hull's footprint radius, the hull tested "
    "at every sample; default with --map/--vessel) or centre (the paper's setting; default of the built-in "
    "scenarios); written into summary.json"
)


def _snr_db_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--snr-db",
        action="store_true",
        help="read --snr in dB (MATLAB awgn convention): 0 dB is an SNR of 1, negative allowed, |SNR| <= 300 dB",
    )


def _control_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--solver", default=None, help=_SOLVER_HELP)
    p.add_argument("--method", default="mpc-graph", help=_METHOD_HELP)
    p.add_argument("--replan-error", type=_replan_error, default=None, metavar="M|off", help=_REPLAN_HELP)
    p.add_argument("--no-repair", action="store_true", help=_NO_REPAIR_HELP)
    p.add_argument("--current", type=_current, default=None, metavar="SPEED,DIR", help=_CURRENT_HELP)
    p.add_argument(
        "--current-var", type=_current_var, default=None, metavar="SIGMA_SPEED,SIGMA_DIR[,TAU]", help=_VAR_HELP
    )
    p.add_argument("--wind", type=_wind, default=None, metavar="SPEED,DIR[,GUST[,GUST_TAU]]", help=_WIND_HELP)
    # the values of estimate.ESTIMATES (not imported here: building the parser stays light)
    p.add_argument("--estimate", choices=("none", "current"), default=None, help=_ESTIMATE_HELP)


_ESTIMATE_HELP = (
    "what the NMPC knows of the sea: none (default, the paper's setting: unaware) or current (a current "
    "observer feeding the prediction model of either method's NMPC); written into summary.json"
)


_CURRENT_HELP = (
    "ocean current of the plant (unknown to the NMPC): SPEED in model m/s (1:70 Froude scale: 1 m/s real is "
    "0.12 m/s), DIR in degrees counter-clockwise from the map's x axis, the direction the water flows to; "
    "written into summary.json"
)
_VAR_HELP = (
    "slowly varying part of the current (first-order Gauss-Markov, seeded by the run's seed): standard "
    "deviations of the speed (m/s) and direction (deg), correlation time TAU in s (default 60)"
)
_WIND_HELP = (
    "wind of the plant: mean SPEED in model m/s, DIR in degrees counter-clockwise from the map's x axis, "
    "the direction the wind blows to; GUST: gust standard deviation over the mean (default 0.1), GUST_TAU "
    "its correlation time in s (default 2)"
)


def _map_parser(sub: argparse._SubParsersAction) -> None:
    """The ``mpcgraph map`` sub-commands (``map import``)."""
    sp = sub.add_parser("map", help="make maps")
    msub = sp.add_subparsers(dest="mcmd", required=True, parser_class=_Parser, metavar="import")
    mi = msub.add_parser("import", help="build a map of a coastline from the GSHHG shoreline (extra 'maps')")
    mi.add_argument(
        "--bbox", type=_numbers(4, "LON_MIN,LAT_MIN,LON_MAX,LAT_MAX"), required=True, help="box in degrees (WGS84)"
    )
    mi.add_argument("--scale", default="1:50", help="model scale 1:N (default 1:50)")
    mi.add_argument("--out", required=True, help="output GeoJSON file")
    mi.add_argument(
        "--centre", type=_numbers(2, "LON,LAT"), default=None, help="projection centre LON,LAT (default: the box's)"
    )
    mi.add_argument(
        "--simplify", type=_nonneg_float, default=10.0, help="simplification tolerance in real metres (default 10)"
    )
    mi.add_argument("--name", default=None, help="map name (default: the file name)")
    mi.add_argument("--delta", type=_pos_float, default=None, help="graph_defaults: expansion step in model m")
    mi.add_argument("--max-side", type=_pos_float, default=None, help="graph_defaults: largest node side in model m")
    mi.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    mi.set_defaults(func=_cmd_map_import)


def _tune_parser(sub: Any) -> None:
    """The ``tune`` subcommand's options."""
    sp = sub.add_parser("tune", help="tune a method's free settings by successive halving on seeds from 20000")
    _scenario_options(sp)
    sp.add_argument("--candidates", type=_pos_int, default=9, help="candidates of round 0, the untuned first (9)")
    sp.add_argument("--runs", type=_pos_int, default=12, help="runs per candidate in round 0 (12)")
    sp.add_argument("--eta", type=_pos_int, default=3, help="each round keeps the best 1/ETA on ETA times the runs (3)")
    sp.add_argument("--rounds", type=_pos_int, default=2, help="rounds (2)")
    sp.add_argument("--snr", type=_finite_float, default=0.5, help="thrust noise SNR of the tuning runs (0.5)")
    sp.add_argument("--seed", type=_seed, default=0, help="seed of the candidates' Latin hypercube (0)")
    sp.add_argument("--workers", type=_pos_int, default=None, help=_WORKERS_HELP)
    sp.add_argument("--out", required=True, help="folder of the search (one study per candidate, tuning.json)")
    _control_options(sp)
    sp.set_defaults(func=_cmd_tune)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``mpcgraph`` command."""
    p = _Parser(prog="mpcgraph", description="MPC-Graph: NMPC over a sparse neighborhood graph for USVs")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    sp = sub.add_parser("maps", help="list the built-in maps")
    sp.set_defaults(func=_cmd_maps)

    _map_parser(sub)

    sp = sub.add_parser("vessel", help="vessel models")
    vsub = sp.add_subparsers(dest="vcmd", required=True, parser_class=_Parser, metavar="show")
    vs = vsub.add_parser("show", help="print a vessel's parameters")
    vs.add_argument("name", help="built-in vessel name or a TOML file")
    vs.add_argument("--json", action="store_true", help="print JSON")
    vs.set_defaults(func=_cmd_vessel_show)

    sp = sub.add_parser("graph", help="build the sparse neighborhood graph of a map")
    _graph_options(sp)
    sp.add_argument("--out", default=None, help="write graph.json here")
    sp.set_defaults(func=_cmd_graph)

    sp = sub.add_parser("route", help="plan the Dijkstra policy and route from start to goal")
    _graph_options(sp)
    sp.add_argument("--start", type=_point(2), required=True, help="start X,Y in m")
    sp.add_argument("--goal", type=_point(2), required=True, help="goal X,Y in m")
    sp.add_argument("--out", default=None, help="write route.json here")
    sp.set_defaults(func=_cmd_route)

    sp = sub.add_parser("terminal", help="LQR terminal cost and region of a vessel")
    sp.add_argument("--vessel", required=True, help="built-in vessel name or a TOML file")
    sp.add_argument("--json", action="store_true", help="print JSON")
    sp.set_defaults(func=_cmd_terminal)

    sp = sub.add_parser("run", help="simulate one mission in closed loop and write its results")
    _scenario_options(sp)
    sp.add_argument("--seed", type=_seed, default=0, help="seed of the actuator noise (default 0)")
    sp.add_argument(
        "--snr", type=_finite_float, default=None, help="thrust noise SNR (linear power ratio); default: no noise"
    )
    _snr_db_option(sp)
    sp.add_argument("--out", default=None, help="output folder (default runs/SCENARIO-seedN)")
    sp.add_argument("--force", action="store_true", help="overwrite results already in --out")
    sp.add_argument("--no-rrd", action="store_true", help="do not write the Rerun recording")
    _control_options(sp)
    sp.set_defaults(func=_cmd_run)

    sp = sub.add_parser("montecarlo", help="many noisy runs on one graph (local pool or Dask cluster)")
    _scenario_options(sp)
    sp.add_argument(
        "--runs", type=_pos_int, required=True, help="number of runs (at most 100000, MAX_RUNS of montecarlo)"
    )
    sp.add_argument("--workers", type=_pos_int, default=None, help=_WORKERS_HELP)
    sp.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    sp.add_argument("--snr", type=_finite_float, default=1.0, help="thrust noise SNR, linear (default 1, the paper's)")
    _snr_db_option(sp)
    sp.add_argument("--seed", type=_seed, default=0, help="run i uses noise seed SEED + i (default 0)")
    sp.add_argument("--out", required=True, help="output folder; a stopped study there is resumed")
    sp.add_argument("--force", action="store_true", help="discard a study with other settings in --out")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument(
        "--record",
        choices=RECORD_MODES,
        default="failures",
        help="Rerun recordings: study.rrd and runs/SEED.rrd of every failed run (failures, the default), "
        "of every run (all), also study.rrd at every sample (full), or nothing (none)",
    )
    _control_options(sp)
    sp.set_defaults(func=_cmd_montecarlo)

    _tune_parser(sub)

    sp = sub.add_parser("view", help="open a .rrd recording, or a study's, in the Rerun viewer")
    sp.add_argument("file", help="the .rrd file, or a study folder (its study.rrd)")
    sp.add_argument("--run", type=_seed, default=None, help="with a study folder: that run's recording (runs/SEED.rrd)")
    sp.add_argument("--web", action="store_true", help="serve the web viewer (127.0.0.1 only) instead of a window")
    sp.add_argument("--port", type=_port, default=9090, help="web viewer port (default 9090)")
    sp.set_defaults(func=_cmd_view)

    sp = sub.add_parser("reproduce", help="run the numbered notebooks: every figure and number of the paper")
    sp.add_argument("--fast", action="store_true", help="short mode (fewer seeds and runs)")
    sp.add_argument(
        "--studies", action="store_true", help="also the extended studies (robustness curves, trajectory baseline)"
    )
    sp.add_argument("--only", default=None, help="comma-separated notebook numbers to run, e.g. 05,11 (in order)")
    sp.set_defaults(func=_cmd_reproduce)
    return p


_POINT_OPTIONS = ("--start", "--goal", "--bbox", "--centre", "--current", "--current-var", "--wind")
_REPLAN_HELP = (
    "with --method trajectory: plan again from the vessel's position when it is farther than M metres from "
    "its reference point, or off (never); default: the scenario's"
)
_METHOD_HELP = (
    "mpc-graph (default: one NMPC per rectangle of the route) or trajectory (the baseline: a smooth "
    "path through the route's rectangles, tracked by an NMPC with the same settings); written into summary.json"
)
_SOLVER_HELP = (
    "NMPC solver: sqp-hpipm (default: Gauss-Newton SQP compiled to C, each QP by HPIPM called directly; "
    "one iteration per sample, up to 4 after a node switch; needs a C compiler), rti (the same iterations, "
    "QP by CasADi's HPIPM plugin, several times slower) or ipopt (the full NLP to convergence, 20-50 times "
    "slower); written into summary.json"
)


def _join_negative_points(argv: list[str]) -> list[str]:
    """Turn ``--start -5,3`` into ``--start=-5,3`` (argparse takes ``-5,3`` for an option)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in _POINT_OPTIONS and i + 1 < len(argv) and argv[i + 1][:1] == "-" and argv[i + 1][1:2] in "0123456789.":
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``mpcgraph`` command line.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0 success, 1 failure of the work, 2 bad input.
    """
    parser = build_parser()
    args = parser.parse_args(_join_negative_points(list(sys.argv[1:] if argv is None else argv)))
    prog = f"mpcgraph {args.cmd}"
    try:
        with signals_interrupt():
            return int(args.func(args) or 0)
    except MpcGraphError as exc:
        print(f"{prog}: error: {_flag_wording(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a result that could not be written (full disk, file-size limit)
        print(f"{prog}: error: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP during a study
        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"{prog}: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
