"""Everything Rerun: one recording per run, the entity tree and the blueprint, written to ``.rrd``.

Entity tree (x east, y north, metres; timelines ``step`` (sequence) and ``sim_time`` (duration, s))::

    description                   markdown: scenario, outcome, settings
    world/obstacles               obstacle outlines (static)
    world/graph/rects             every node rectangle (static)
    world/graph/edges             centre-to-centre segments of the overlap edges (static)
    world/route                   route rectangles and the polyline through the reference points (static)
    world/refs                    reference points and target-frame +x_t arrows (static)
    world/goal                    the goal square (static)
    world/usv                     hull outline at every step
    world/usv/trail               travelled path up to each step (thinned to ~200 points)
    world/mpc/prediction          predicted positions of each plan
    world/mpc/rect                the active rectangle
    world/plan                    the trajectory baseline's planned path, from each (re-)planning time
    plots/inputs/F{j}_cmd, F{j}_applied    thruster forces in N, with bounds
    plots/states/{u,v,r}          surge, sway (m/s) and yaw rate (rad/s), with bounds
    plots/solver/solve_ms         NMPC solve time per step in ms

A Monte Carlo study's ``study.rrd`` (:func:`study_rrd_bytes`, :func:`study_blueprint`) holds the
same static world once and every run under ``world/runs/<seed>``; see that function for its tree.

Time series are sent with the columnar API (``send_columns``), so a 1000-step run is written
in well under a second.  Nothing here ever spawns a viewer; :func:`view_command` builds the
command line for ``mpcgraph view``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "to_rrd",
    "run_rrd_bytes",
    "blueprint",
    "study_blueprint",
    "study_rrd_bytes",
    "OUTCOME_COLORS",
    "hull_outline",
    "view_command",
    "show",
]

_COLORS = {
    "obstacle": [110, 110, 110],
    "rect": [70, 130, 220, 90],
    "edge": [150, 150, 200],
    "route": [40, 170, 70],
    "ref": [230, 60, 160],
    "arrow": [220, 30, 30],
    "goal": [250, 170, 0],
    "usv": [20, 120, 20],
    "pred": [240, 120, 0],
    "active": [30, 60, 200],
    "plan": [200, 0, 200],
}


def hull_outline(length: float, beam: float) -> np.ndarray:
    """Closed outline of a pointed hull in the body frame (x forward).

    Parameters
    ----------
    length, beam : float
        Hull length and beam in m.

    Returns
    -------
    (6, 2) ndarray
        Outline vertices in m.
    """
    L, B = length / 2, beam / 2
    return np.array([[L, 0.0], [0.4 * L, B], [-L, B], [-L, -B], [0.4 * L, -B], [L, 0.0]])


def blueprint() -> Any:
    """The viewer layout: the 2-D world with the description, and the time series beside it."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="World", origin="/world"),
                rrb.TextDocumentView(name="Description", origin="/description"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="Thruster forces [N]", origin="/plots/inputs"),
                rrb.TimeSeriesView(name="Surge, sway [m/s], yaw rate [rad/s]", origin="/plots/states"),
                rrb.TimeSeriesView(name="NMPC solve time [ms]", origin="/plots/solver"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


def _closed(poly: Any) -> list[np.ndarray]:
    rings = [np.asarray(poly.exterior.coords)]
    rings += [np.asarray(r.coords) for r in poly.interiors]
    return rings


def _boxes(rects: np.ndarray) -> dict[str, np.ndarray]:
    r = np.asarray(rects, dtype=float).reshape(-1, 4)
    return {"mins": r[:, :2], "sizes": r[:, 2:] - r[:, :2]}


def to_rrd(
    run: Any,
    mission: Any,
    path: str | Path,
    description: str = "",
    recording_id: str | None = None,
    plans: list[tuple[float, Any]] | None = None,
) -> Path:
    """Write one run, with its map, graph and route, to a Rerun ``.rrd`` file.

    The file is written to a temporary name and renamed when complete (:func:`run_rrd_bytes`
    makes its content).

    Parameters
    ----------
    run : simulate.Run
        The closed-loop run (states in m, rad, m/s, rad/s; forces in N).
    mission : simulate.Mission
        Its map, graph, policy and vessel.
    path : str or pathlib.Path
        Destination ``.rrd`` file.
    description : str, optional
        Extra markdown for the ``description`` entity.
    recording_id : str, optional
        Recording id; default ``"<scenario>-seed<seed>"``.
    plans : list of (float, trajectory.Trajectory), optional
        The trajectory baseline's plans with the time in s each was made (``world/plan``).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    from .files import write_bytes_atomic

    return write_bytes_atomic(path, run_rrd_bytes(run, mission, description, recording_id, plans))


def run_rrd_bytes(
    run: Any,
    mission: Any,
    description: str = "",
    recording_id: str | None = None,
    plans: list[tuple[float, Any]] | None = None,
) -> bytes:
    """One run's recording (what :func:`to_rrd` writes) as the bytes of an ``.rrd`` file.

    A Monte Carlo worker sends these back to the process that owns the study folder, so a
    worker on another machine writes nothing of its own.

    Parameters
    ----------
    run : simulate.Run
        The closed-loop run (states in m, rad, m/s, rad/s; forces in N).
    mission : simulate.Mission
        Its map, graph, policy and vessel.
    description : str, optional
        Extra markdown for the ``description`` entity.
    recording_id : str, optional
        Recording id; default ``"<scenario>-seed<seed>"``.
    plans : list of (float, trajectory.Trajectory), optional
        The trajectory baseline's plans with the time in s each was made (``world/plan``).

    Returns
    -------
    bytes
        The ``.rrd`` content: the recording and its default blueprint (:func:`blueprint`).
    """
    import rerun as rr

    rid = recording_id or f"{mission.scenario.name}-seed{run.seed}"
    rec = rr.RecordingStream(application_id="mpcgraph", recording_id=rid)
    stream = rec.binary_stream()
    try:
        rec.send_blueprint(blueprint(), make_active=True, make_default=True)
        _log_static(rec, run, mission, description)
        _log_series(rec, run, mission)
        for t, tr in plans or []:
            k = int(round(t / mission.scenario.mpc.dt))
            rec.set_time("step", sequence=k)
            rec.set_time("sim_time", duration=t)
            xy = tr.xy[:: max(1, len(tr.xy) // 500)]
            rec.log("world/plan", rr.LineStrips2D([np.vstack([xy, tr.xy[-1:]])], colors=_COLORS["plan"], radii=0.04))
        data = stream.read(flush=True)
    finally:
        rec.disconnect()
    return data or b""


def _log_static(rec: Any, run: Any, mission: Any, description: str) -> None:
    import rerun as rr

    sc, pol, g, v = mission.scenario, mission.policy, mission.graph, mission.vessel
    text = (
        f"# MPC-Graph run: {sc.name}\n\n{sc.description}\n\n"
        f"* outcome: **{run.reason}** after {run.sim_time:.1f} s ({run.steps} steps), "
        f"recoveries {run.recoveries}\n* seed {run.seed}, SNR {run.snr}\n"
        f"* graph: {g.n_nodes} nodes, route {len(pol.route)} nodes\n"
        f"* NMPC: {mission.mpc.solver_name}, horizon {sc.mpc.horizon}, dt {sc.mpc.dt} s, "
        f"median solve {np.median(run.solve_ms) if run.steps else float('nan'):.2f} ms\n\n{description}"
    )
    rec.log("description", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
    _log_map(rec, mission.map, mission.graph, mission.policy)
    for name in v.thruster_names:
        rec.log(f"plots/inputs/{name}_cmd", rr.SeriesLines(names=f"{name} commanded"), static=True)
        rec.log(f"plots/inputs/{name}_applied", rr.SeriesLines(names=f"{name} applied"), static=True)
    for nm, group in (("F", "inputs"), ("u", "states"), ("r", "states")):
        for side in ("min", "max"):
            rec.log(
                f"plots/{group}/bounds/{nm}_{side}",
                rr.SeriesLines(names=f"{nm} {side}", colors=[0, 0, 0], widths=0.5),
                static=True,
            )


def _log_map(rec: Any, m: Any, g: Any, pol: Any) -> None:
    """The static world: obstacles and workspace (map ``m``), graph ``g``'s rectangles and edges, and
    policy ``pol``'s route, references and goal."""
    import rerun as rr

    strips = [ring for poly in m.obstacles.geoms for ring in _closed(poly)]
    strips.append(np.asarray(m.workspace.exterior.coords))
    rec.log("world/obstacles", rr.LineStrips2D(strips, colors=_COLORS["obstacle"], radii=0.05), static=True)
    rec.log(
        "world/graph/rects",
        rr.Boxes2D(**_boxes(g.rects), colors=_COLORS["rect"], radii=0.02, class_ids=np.arange(g.n_nodes)),
        static=True,
    )
    if len(g.edges):
        c = g.centers()
        rec.log(
            "world/graph/edges",
            rr.LineStrips2D(np.stack([c[g.edges[:, 0]], c[g.edges[:, 1]]], axis=1), colors=_COLORS["edge"], radii=0.01),
            static=True,
        )
    refs, heads = pol.route_refs()
    rec.log("world/route", rr.Boxes2D(**_boxes(pol.rects[pol.route]), colors=_COLORS["route"], radii=0.05), static=True)
    rec.log("world/route/path", rr.LineStrips2D([refs], colors=_COLORS["ref"], radii=0.03), static=True)
    scale = 0.05 * max(np.ptp(np.asarray(m.bounds).reshape(2, 2), axis=0))
    rec.log(
        "world/refs",
        rr.Points2D(refs, colors=_COLORS["ref"], radii=0.1 * scale / 2, labels=[str(i) for i in pol.route]),
        rr.Arrows2D(
            origins=refs, vectors=scale * np.column_stack([np.cos(heads), np.sin(heads)]), colors=_COLORS["arrow"]
        ),
        static=True,
    )
    rec.log("world/goal", rr.Boxes2D(**_boxes(pol.rects[pol.goal_id]), colors=_COLORS["goal"], radii=0.03), static=True)


def _log_series(rec: Any, run: Any, mission: Any) -> None:
    import rerun as rr

    v, pol = mission.vessel, mission.policy
    K = run.steps
    n_states = len(run.X)
    idx_s = [rr.TimeColumn("step", sequence=np.arange(n_states)), rr.TimeColumn("sim_time", duration=run.t)]
    idx_u = [rr.TimeColumn("step", sequence=np.arange(K)), rr.TimeColumn("sim_time", duration=run.t[:K])]
    hull = hull_outline(v.length, v.beam)
    c, s = np.cos(run.X[:, 2]), np.sin(run.X[:, 2])
    world = np.stack(
        [
            run.X[:, None, 0] + c[:, None] * hull[None, :, 0] - s[:, None] * hull[None, :, 1],
            run.X[:, None, 1] + s[:, None] * hull[None, :, 0] + c[:, None] * hull[None, :, 1],
        ],
        axis=-1,
    )
    rec.send_columns("world/usv", indexes=idx_s, columns=rr.LineStrips2D.columns(strips=list(world)))
    # travelled path up to each step, thinned to at most ~200 points per row
    trail = [np.vstack([run.X[: k + 1 : max(1, (k + 1) // 200), :2], run.X[k : k + 1, :2]]) for k in range(n_states)]
    rec.send_columns("world/usv/trail", indexes=idx_s, columns=rr.LineStrips2D.columns(strips=trail))
    active = pol.rects[run.node]
    rec.send_columns(
        "world/mpc/rect",
        indexes=idx_s,
        columns=rr.Boxes2D.columns(
            centers=(active[:, :2] + active[:, 2:]) / 2, half_sizes=(active[:, 2:] - active[:, :2]) / 2
        ),
    )
    if run.prediction is not None and K:
        rec.send_columns(
            "world/mpc/prediction", indexes=idx_u, columns=rr.LineStrips2D.columns(strips=list(run.prediction))
        )
    for j, name in enumerate(v.thruster_names):
        rec.send_columns(f"plots/inputs/{name}_cmd", indexes=idx_u, columns=rr.Scalars.columns(scalars=run.F_cmd[:, j]))
        rec.send_columns(
            f"plots/inputs/{name}_applied", indexes=idx_u, columns=rr.Scalars.columns(scalars=run.F_applied[:, j])
        )
    for j, nm in ((3, "u"), (4, "v"), (5, "r")):
        rec.send_columns(f"plots/states/{nm}", indexes=idx_s, columns=rr.Scalars.columns(scalars=run.X[:, j]))
    b = v.bounds
    for nm, lo, hi, group, idx, n in (
        ("F", b.F_min, b.F_max, "inputs", idx_u, K),
        ("u", b.u_min, b.u_max, "states", idx_s, n_states),
        ("r", b.r_min, b.r_max, "states", idx_s, n_states),
    ):
        for side, val in (("min", lo), ("max", hi)):
            rec.send_columns(
                f"plots/{group}/bounds/{nm}_{side}", indexes=idx, columns=rr.Scalars.columns(scalars=np.full(n, val))
            )
    rec.send_columns("plots/solver/solve_ms", indexes=idx_u, columns=rr.Scalars.columns(scalars=run.solve_ms))
    estimate = getattr(run, "current_estimate", None)
    if estimate is not None and K:  # the NMPC's current estimate, and the plant's current (map frame, m/s)
        for j, axis in enumerate("xy"):
            col = rr.Scalars.columns(scalars=estimate[:, j])
            rec.send_columns(f"plots/current/estimate_{axis}", indexes=idx_u, columns=col)
            if run.sea is not None:
                col = rr.Scalars.columns(scalars=run.sea.current[:K, j])
                rec.send_columns(f"plots/current/true_{axis}", indexes=idx_u, columns=col)


def view_command(path: str | Path, web: bool | None = None, port: int = 9090) -> list[str]:
    """Command line that opens ``path`` in the viewer shipped with the pinned rerun-sdk.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.rrd`` file.
    web : bool, optional
        Serve the web viewer instead of opening a window; default: when there is no display.
    port : int, optional
        Port of the web viewer (HTTP), bound to 127.0.0.1 only.

    Returns
    -------
    list of str
    """
    import rerun_cli

    exe = str(Path(rerun_cli.__file__).parent / "rerun")
    if web is None:
        web = not (
            sys.platform in ("darwin", "win32") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        )
    cmd = [exe, "--bind", "127.0.0.1"]
    if web:
        cmd += ["--serve-web", "--web-viewer-port", str(port)]
    return cmd + [str(path)]


# ---------------------------------------------------------------------------------------
# a whole Monte Carlo study

#: Colour of a study's run by its outcome (:data:`simulate.OUTCOMES`).
OUTCOME_COLORS = {
    "goal": [40, 160, 60],
    "collision": [220, 30, 30],
    "left_workspace": [240, 140, 0],
    "timeout": [120, 120, 120],
    "solver": [150, 40, 200],
}


def study_blueprint() -> Any:
    """The viewer layout of a study: every run on the map, the summary, and the study's plots.

    The map and the "runs ended" plot follow the ``sim_time`` timeline (press play: all runs
    move at once); the success rate, time to goal and effort are plotted against the ``run``
    timeline (runs finished, in seed order): select it in the time panel to see them.
    """
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="All runs", origin="/world"),
                rrb.TextDocumentView(name="Summary", origin="/description"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="Runs ended by sim_time, per outcome", origin="/plots/ended"),
                rrb.TimeSeriesView(
                    name="Success rate [%], 95 % Wilson interval (timeline run)", origin="/plots/success"
                ),
                rrb.TimeSeriesView(name="Time to goal [s] (timeline run)", origin="/plots/time_to_goal"),
                rrb.TimeSeriesView(name="Effort [N² s] (timeline run)", origin="/plots/effort"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
    )


def study_rrd_bytes(
    m: Any,
    graph: Any,
    policy: Any,
    runs: list[dict[str, Any]],
    wilson: np.ndarray,
    summary: str,
    recording_id: str,
) -> bytes:
    """A whole study as the bytes of one ``.rrd`` file: the map, graph and route once, every run as
    its own entity.

    Entity tree (x east, y north, m; timelines ``sim_time`` (duration, s) and ``run`` (sequence:
    runs finished, in seed order))::

        description                      markdown: the study's summary
        world/...                        obstacles, graph, route, references, goal (static)
        world/runs/<seed>                the vessel's position along the run (sim_time)
        world/runs/<seed>/path           the whole path, coloured by outcome (static)
        world/runs/<seed>/recoveries     where the run continued from another node (at their times)
        world/runs/<seed>/end            where a run that missed the goal ended, labelled with the reason
        plots/ended/<outcome>            runs ended with that outcome by each time (sim_time)
        plots/success/{rate,wilson_lo,wilson_hi}   success rate in % after each run (run)
        plots/time_to_goal, plots/effort           per run, in s and N² s (run)

    Parameters
    ----------
    m : maps.Map
        The study's map (coordinates in m).
    graph : graph.NeighborhoodGraph
        Its rectangles.
    policy : policy.Policy
        Its route to the goal.
    runs : list of dict
        One per run, in seed order: ``seed``, ``reason`` (an outcome), ``sim_time_s`` (s),
        ``effort_N2s`` (N² s), ``t`` ((k,) times in s of the path's points), ``xy`` ((k, 2)
        positions in m) and ``recoveries`` ((n, 3) rows ``[t, x, y]`` in s and m).
    wilson : (len(runs), 2) ndarray
        The 95 % Wilson interval (fractions) of the success rate after each run.
    summary : str
        Markdown for the ``description`` entity.
    recording_id : str
        The recording's id.

    Returns
    -------
    bytes
        The ``.rrd`` content with its default blueprint (:func:`study_blueprint`).
    """
    import rerun as rr

    rec = rr.RecordingStream(application_id="mpcgraph", recording_id=recording_id)
    stream = rec.binary_stream()
    try:
        rec.send_blueprint(study_blueprint(), make_active=True, make_default=True)
        rec.log("description", rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
        _log_map(rec, m, graph, policy)
        radius = 0.01 * max(np.ptp(np.asarray(m.bounds).reshape(2, 2), axis=0))
        for r in runs:
            base = f"world/runs/{r['seed']}"
            color = OUTCOME_COLORS.get(r["reason"], [0, 0, 0])
            xy, t = np.asarray(r["xy"], dtype=float), np.asarray(r["t"], dtype=float)
            rec.log(f"{base}/path", rr.LineStrips2D([xy], colors=[*color, 110], radii=radius / 4), static=True)
            rec.send_columns(
                base,
                indexes=[rr.TimeColumn("sim_time", duration=t)],
                columns=rr.Points2D.columns(
                    positions=xy, colors=np.tile(color, (len(t), 1)), radii=np.full(len(t), radius)
                ),
            )
            ev = np.asarray(r["recoveries"], dtype=float).reshape(-1, 3)
            if len(ev):
                rec.send_columns(
                    f"{base}/recoveries",
                    indexes=[rr.TimeColumn("sim_time", duration=ev[:, 0])],
                    columns=rr.Points2D.columns(positions=ev[:, 1:], radii=np.full(len(ev), 1.5 * radius)),
                )
            if r["reason"] != "goal":
                rec.set_time("sim_time", duration=float(r["sim_time_s"]))
                rec.log(
                    f"{base}/end",
                    rr.Points2D(xy[-1:], colors=color, radii=2.5 * radius, labels=f"{r['seed']}: {r['reason']}"),
                )
                rec.reset_time()
        _log_study_plots(rec, runs, np.asarray(wilson, dtype=float).reshape(-1, 2))
        data = stream.read(flush=True)
    finally:
        rec.disconnect()
    return data or b""


def _log_study_plots(rec: Any, runs: list[dict[str, Any]], bounds: np.ndarray) -> None:
    import rerun as rr

    n = len(runs)
    if not n:
        return
    ok = np.array([r["reason"] == "goal" for r in runs])
    idx = [rr.TimeColumn("run", sequence=np.arange(1, n + 1))]
    k = np.cumsum(ok)
    for name, values in (
        ("rate", 100 * k / np.arange(1, n + 1)),
        ("wilson_lo", 100 * bounds[:, 0]),
        ("wilson_hi", 100 * bounds[:, 1]),
    ):
        rec.log(f"plots/success/{name}", rr.SeriesLines(names=name), static=True)
        rec.send_columns(f"plots/success/{name}", indexes=idx, columns=rr.Scalars.columns(scalars=values))
    goal = np.flatnonzero(ok)
    if len(goal):
        rec.log("plots/time_to_goal", rr.SeriesPoints(names="time to goal", marker_sizes=2.0), static=True)
        rec.send_columns(
            "plots/time_to_goal",
            indexes=[rr.TimeColumn("run", sequence=goal + 1)],
            columns=rr.Scalars.columns(scalars=[float(runs[i]["sim_time_s"]) for i in goal]),
        )
    rec.log("plots/effort", rr.SeriesPoints(names="effort", marker_sizes=2.0), static=True)
    rec.send_columns(
        "plots/effort", indexes=idx, columns=rr.Scalars.columns(scalars=[float(r["effort_N2s"]) for r in runs])
    )
    ends = np.array([float(r["sim_time_s"]) for r in runs])
    reasons = np.array([r["reason"] for r in runs])
    for reason in sorted(set(reasons)):
        t_end = np.sort(ends[reasons == reason])
        rec.log(
            f"plots/ended/{reason}",
            rr.SeriesLines(names=reason, colors=OUTCOME_COLORS.get(reason, [0, 0, 0])),
            static=True,
        )
        rec.send_columns(
            f"plots/ended/{reason}",
            indexes=[rr.TimeColumn("sim_time", duration=np.concatenate([[0.0], t_end]))],
            columns=rr.Scalars.columns(scalars=np.arange(len(t_end) + 1, dtype=float)),
        )


# ---------------------------------------------------------------------------------------
# the viewer in a notebook


def _viewer_size(name: str, value: int | str) -> int | str:
    if value == "auto" or (isinstance(value, int) and not isinstance(value, bool) and 100 <= value <= 4000):
        return value
    from .errors import ConfigError

    raise ConfigError(f"{name} {value!r} is not 'auto' or a whole number of pixels in [100, 4000]", arguments=(name,))


def show(path: str | Path, width: int | str = "auto", height: int | str = 600) -> Any:
    """Rerun's notebook viewer (the widget of the pinned ``rerun-notebook``) showing ``path``.

    The widget is returned, so a notebook cell that ends with ``recording.show(rrd)`` shows the
    recording inline, laid out by :func:`blueprint` (which the file carries).  The recording's
    bytes go to the viewer over the kernel's widget channel once the page has loaded the widget;
    they are not written into the ``.ipynb``, which keeps only the widget's model (about 3 kB).
    The viewer's JavaScript and WebAssembly come from where ``RERUN_NOTEBOOK_ASSET`` says
    (read when ``rerun_notebook`` is first imported): by default Rerun's versioned copy for the
    pinned release, ``serve-local`` for a server the kernel starts on localhost (no internet).
    Nothing here starts a viewer process: without a browser (nbclient, nbval, CI) the widget is
    made and its data queued, and nothing is drawn.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.rrd`` file, e.g. one written by :func:`to_rrd`.
    width : int or "auto", optional
        Width of the viewer in CSS pixels, in [100, 4000]; ``"auto"`` (default): the cell's width.
    height : int or "auto", optional
        Height in CSS pixels, in [100, 4000] (default 600); ``"auto"``: 16:9 of the width.

    Returns
    -------
    rerun_notebook.Viewer
        The widget (an ``ipywidgets`` DOM widget).

    Raises
    ------
    ConfigError
        ``path`` is not an existing file, or a size is out of range.
    """
    from .errors import ConfigError

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"path {str(p)!r}: no such recording file", arguments=("path",))
    size = {"width": _viewer_size("width", width), "height": _viewer_size("height", height)}
    import rerun_notebook

    viewer = rerun_notebook.Viewer(**size)
    viewer.send_rrd(p.read_bytes())
    return viewer
