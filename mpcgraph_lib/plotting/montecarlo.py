"""Figures of the Monte Carlo studies (notebooks 05 and 07): Fig. 8 and Fig. 10."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .maps import draw_map, map_figure
from .panels import OUTSIDE_WIDTH, add_inset, draw_route, draw_start_goal, outside_legend, panel_title, route_legend
from .runs import held, input_time
from .style import (
    NOISY_RED,
    NOMINAL_BLUE,
    SAT_BLACK,
    TRAJ_GREEN,
)

__all__ = [
    "PAPER_SUCCESS",
    "FAILURE_MARKERS",
    "fig_mc_trajectories",
    "fig_noisy_vs_nominal",
    "fig_forces_cmd_applied",
    "fig_success_vs_snr",
]

# ---------------------------------------------------------------------------------------
# Monte Carlo studies (notebooks 05 and 07): Fig. 8 and Fig. 10
#
# :func:`fig_mc_trajectories`    Fig. 8(a) / Fig. 10(a): successful runs, failures' end points
# :func:`fig_noisy_vs_nominal`   Fig. 8(b) / Fig. 10(b): one noisy run (red) vs the nominal run (dashed blue)
# :func:`fig_forces_cmd_applied` Fig. 8(c) / Fig. 10(c): commanded vs applied forces, saturation limits


#: Monte Carlo outcomes reported by the paper as ``(successes, runs)`` under thrust noise of
#: SNR = 1 with 25 N saturation: Sec. V.A.2 (fully actuated, 8 failures in 1000 runs, 99.2 %)
#: and Sec. V.B.2 (differential, 29 failures in 1000 runs, 97.1 %).
PAPER_SUCCESS: dict[str, tuple[int, int]] = {"fully-actuated": (992, 1000), "differential": (971, 1000)}

#: Marker, colour and label of a failed run's end point, by :data:`simulate.OUTCOMES` reason.
FAILURE_MARKERS: dict[str, tuple[str, str, str]] = {
    "collision": ("X", "#d62728", "collision (in an obstacle)"),
    "left_workspace": ("^", "#9467bd", "left the workspace"),
    "timeout": ("s", "#ff7f0e", "timeout"),
    "solver": ("D", "k", "solver failure"),
}


def _draw_context(ax: Axes, mission: Any, lw_scale: float = 1.0) -> None:
    """Map, faint graph nodes, the route and the start and goal markers (no legend entries)."""
    draw_map(ax, mission.map)
    draw_route(ax, mission.policy, mission.graph.rects, lw_scale=lw_scale)
    draw_start_goal(ax, mission.scenario.start, mission.policy.goal, zorder=9)


def _context_legend(ax: Axes, mission: Any) -> None:
    """Legend entries of :func:`_draw_context`, after the figure's own, and the legend itself."""
    goal = f"goal (square of side {mission.policy.goal_side:.2f} m)"
    draw_start_goal(ax, [np.nan, np.nan], [np.nan, np.nan], goal_label=goal, start_label="start")
    route_legend(ax)
    outside_legend(ax)


def fig_mc_trajectories(
    mission: Any,
    paths: Mapping[int, np.ndarray],
    results: Sequence[Mapping[str, Any]],
    *,
    panel: str = "",
    title: str | None = None,
    color: str = TRAJ_GREEN,
    alpha: float | None = None,
    linewidth: float = 0.6,
    ax: Axes | None = None,
) -> Figure:
    """Fig. 8(a) / Fig. 10(a): every successful Monte Carlo trajectory; failures' end points by reason.

    Parameters
    ----------
    mission : simulate.Mission
        Its map, graph and policy (route rectangles, goal square) are drawn underneath.
    paths : mapping of int to (k, 2) ndarray
        Positions in m of each run, by seed (e.g. the decimated paths of a study's
        ``trajectories/seed_NNNNNN.npy``); the last row is where the run ended.
    results : sequence of dict
        ``results.csv`` rows (:func:`mpcgraph_lib.montecarlo.read_results`) with ``seed``,
        ``success`` and ``reason``; a row without a path is counted but not drawn.
    panel : str, optional
        Panel letter prefix, e.g. ``"(a)"``.
    title : str, optional
        Axes title; default states the number of successful runs.
    color : str, optional
        Colour of the successful trajectories.
    alpha : float, optional
        Opacity of each trajectory; default decreases with the number of runs (0.5 for a few,
        0.05 for a thousand), so that the density shows.
    linewidth : float, optional
        Line width of each trajectory in points.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Axes in m, equal aspect; the legend counts the successes and each failure reason.
    """
    from matplotlib.collections import LineCollection

    fig, ax = map_figure(ax, mission.map, size=6.6, legend=OUTSIDE_WIDTH)
    _draw_context(ax, mission)
    ok = [r for r in results if int(r["success"])]
    failed = [r for r in results if not int(r["success"])]
    segs = [np.asarray(paths[int(r["seed"])], dtype=float) for r in ok if int(r["seed"]) in paths]
    a = alpha if alpha is not None else float(min(0.5, max(0.05, 4.0 / max(1, len(segs)))))
    if segs:
        ax.add_collection(LineCollection(segs, colors=color, linewidths=linewidth, alpha=a, zorder=5))
    ax.plot([], [], "-", color=color, lw=1.5, label=f"{len(ok)} successful runs")
    by_reason: dict[str, list[np.ndarray]] = {}
    for r in failed:
        p = paths.get(int(r["seed"]))
        if p is not None and len(p):
            by_reason.setdefault(str(r["reason"]), []).append(np.asarray(p, dtype=float)[-1])
    n_reason: dict[str, int] = {}
    for r in failed:
        n_reason[str(r["reason"])] = n_reason.get(str(r["reason"]), 0) + 1
    for reason, n in sorted(n_reason.items()):
        marker, mcolor, text = FAILURE_MARKERS.get(reason, ("o", "0.3", reason))
        pts = np.array(by_reason.get(reason, np.zeros((0, 2)))).reshape(-1, 2)
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            marker,
            color=mcolor,
            mec="k",
            mew=0.5,
            ms=7,
            zorder=10,
            linestyle="none",
            label=f"end of failed run: {text} ({n})",
        )
    if not failed:
        ax.plot([], [], linestyle="none", label="failed runs: none")
    _context_legend(ax, mission)
    panel_title(ax, panel, f"{len(ok)} of {len(results)} runs reach the goal" if title is None else title)
    return fig


def fig_noisy_vs_nominal(
    mission: Any,
    noisy: Any,
    nominal: Any,
    *,
    panel: str = "",
    title: str | None = None,
    inset: bool = True,
    inset_half_width: float | None = None,
    ax: Axes | None = None,
) -> Figure:
    """Fig. 8(b) / Fig. 10(b): one noisy run (red) against the noise-free run (dashed blue).

    Parameters
    ----------
    mission : simulate.Mission
        Its map, graph and policy are drawn underneath.
    noisy : simulate.Run
        The run with thrust noise; ``noisy.X[:, :2]`` are positions in m.
    nominal : simulate.Run
        The noise-free run of the same mission.
    panel : str, optional
        Panel letter prefix, e.g. ``"(b)"``.
    title : str, optional
        Axes title; default states the largest distance of the noisy path from the noise-free
        path (the distance of each noisy position to the nearest noise-free position).
    inset : bool, optional
        Add a magnified inset around the noisy position farthest from the noise-free path (the
        noise is hard to see at map scale).
    inset_half_width : float, optional
        Half width of the inset window in m; default 4 % of the longer workspace side, at least
        three times that largest distance.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        Axes in m, equal aspect.
    """
    from ..simulate import path_deviation

    fig, ax = map_figure(ax, mission.map, size=6.6, legend=OUTSIDE_WIDTH)
    n = min(len(noisy.X), len(nominal.X))
    gap, near = path_deviation(noisy.X[:, :2], nominal.X[:, :2]) if n else (np.zeros(0), np.zeros(0, int))
    k = int(np.argmax(gap)) if n else 0
    dmax = float(gap[k]) if n else 0.0

    def draw(a: Axes, lw_scale: float = 1.0) -> None:
        _draw_context(a, mission, lw_scale)
        a.plot(nominal.X[:, 0], nominal.X[:, 1], "--", color=NOMINAL_BLUE, lw=1.6 * lw_scale, zorder=6)
        a.plot(noisy.X[:, 0], noisy.X[:, 1], "-", color=NOISY_RED, lw=1.1 * lw_scale, zorder=7)

    draw(ax)
    snr = "" if noisy.snr is None else f", SNR = {noisy.snr:g}"
    ax.plot([], [], "-", color=NOISY_RED, lw=1.1, label=f"noisy run (seed {noisy.seed}{snr}): {noisy.reason}")
    ax.plot([], [], "--", color=NOMINAL_BLUE, lw=1.6, label=f"noise-free run: {nominal.reason}")
    _context_legend(ax, mission)
    if inset and n:
        xmin, ymin, xmax, ymax = mission.map.bounds
        hw = inset_half_width if inset_half_width is not None else max(0.04 * max(xmax - xmin, ymax - ymin), 3 * dmax)
        pair = np.array([noisy.X[k, :2], nominal.X[int(near[k]), :2]])

        def draw_inset(a: Axes) -> None:
            draw(a, lw_scale=1.2)
            a.plot(pair[:, 0], pair[:, 1], "o-", color="0.2", ms=3, lw=0.8, zorder=8)

        where = f"largest distance {dmax:.2f} m, at t = {float(noisy.t[k]):.1f} s (x, y in m)"
        add_inset(ax, pair.mean(axis=0), hw, draw_inset, where)
    panel_title(
        ax,
        panel,
        f"noisy vs noise-free run (largest distance between the paths {dmax:.2f} m)" if title is None else title,
    )
    return fig


def fig_forces_cmd_applied(
    mission: Any,
    run: Any,
    saturation: float,
    *,
    panel: str = "",
    title: str | None = None,
    show_mpc_bounds: bool = True,
    window: tuple[float, float] | None = None,
) -> Figure:
    """Fig. 8(c) / Fig. 10(c): per thruster, the MPC's (commanded) and the applied forces versus time.

    Parameters
    ----------
    mission : simulate.Mission
        Its vessel (thruster names, MPC thrust bounds ``F_min``, ``F_max`` in N).
    run : simulate.Run
        A noisy run: ``run.F_cmd`` (computed by the MPC) and ``run.F_applied`` (noisy and
        saturated) in N, held over each sampling interval.
    saturation : float
        Actuator saturation in N, drawn as black dashed lines at ``+-saturation``.
    panel : str, optional
        Panel letter prefix, e.g. ``"(c)"``.
    title : str, optional
        Figure title.
    show_mpc_bounds : bool, optional
        Also draw the MPC's thrust bounds as thin grey dotted lines.
    window : (2,) tuple of float, optional
        A time window ``(t0, t1)`` in s shown magnified in a second column beside the whole run
        (and shaded in it), so that single sampling intervals stay readable on a long run.

    Returns
    -------
    matplotlib.figure.Figure
        One row per thruster sharing ``t [s]``; ``F_j [N]``; with ``window``, two columns
        (the whole run, the window).
    """
    v = mission.vessel
    b = v.bounds
    t = input_time(run)
    m = v.n_thrusters
    cols = 1 if window is None else 2
    width = (8.8 if run.steps <= 800 else 11.5) if window is None else 13.0
    fig, axs = plt.subplots(
        m,
        cols,
        figsize=(width, 1.6 * m + 1.0),
        sharex="col",
        layout="constrained",
        squeeze=False,
        gridspec_kw={"width_ratios": [2.0, 1.0]} if window is not None else None,
    )
    lim = 1.15 * max(saturation, float(np.max(np.abs(run.F_applied))) if run.steps else saturation)
    for j in range(m):
        name = v.thruster_names[j]
        for c, ax in enumerate(axs[j]):
            lw = 1.0 if c == 0 else 1.6  # the magnified window: thicker lines
            ax.plot(
                t,
                held(run.F_applied[:, j]),
                drawstyle="steps-post",
                color=NOISY_RED,
                lw=0.6 * lw,
                alpha=0.75,
                label="applied (noisy, saturated)",
            )
            ax.plot(
                t,
                held(run.F_cmd[:, j]),
                drawstyle="steps-post",
                color=NOMINAL_BLUE,
                lw=1.2 * lw,
                label="calculated by the MPC",
            )
            for s in (-saturation, saturation):
                ax.axhline(s, color=SAT_BLACK, ls="--", lw=1.1)
            ax.plot([], [], color=SAT_BLACK, ls="--", label=f"saturation $\\pm${saturation:g} N")
            if show_mpc_bounds:
                for bound in (b.F_min, b.F_max):
                    ax.axhline(bound, color="0.5", ls=":", lw=0.9)
                ax.plot([], [], color="0.5", ls=":", label=f"MPC bounds {b.F_min:g}, {b.F_max:g} N")
            ax.set_ylim(-lim, lim)
            ax.grid(alpha=0.3)
        axs[j, 0].set_ylabel(f"${name[0]}_{{{name[1:]}}}$ [N]" if name[1:].isdigit() else f"{name} [N]")
        if window is not None:
            axs[j, 0].axvspan(window[0], window[1], color="0.85", zorder=0)
        outside_legend(axs[j, -1])
    for c in range(cols):
        axs[-1, c].set_xlabel("t [s]")
    if run.steps:
        axs[-1, 0].set_xlim(t[0], t[-1])
    if window is not None:
        axs[-1, 1].set_xlim(*window)
        axs[0, 0].set_title("whole run (window shaded)", fontsize=9)
        axs[0, 1].set_title(f"window {window[0]:.0f}-{window[1]:.0f} s", fontsize=9)
    if title is None:
        title = f"calculated and applied thruster forces (seed {run.seed})"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig


def fig_success_vs_snr(
    curves: Mapping[str, Sequence[Any]], paper: Mapping[str, tuple[int, int]] | None = None, title: str = ""
) -> Figure:
    """Robustness curves: success rate with its 95 % Wilson interval against the SNR.

    Parameters
    ----------
    curves : mapping
        Label -> points with attributes ``snr`` (linear power ratio), ``successes``, ``runs``
        and ``wilson95`` (:class:`~mpcgraph_lib.robustness.SweepPoint`).
    paper : mapping, optional
        Label -> the paper's ``(successes, runs)`` at SNR = 1, drawn as a black marker with its
        interval (:data:`PAPER_SUCCESS`).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        SNR on a logarithmic axis decreasing to the right (more noise), rate in %.
    """
    from ..montecarlo import wilson_interval

    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    markers = "osD^v"
    for i, (label, pts) in enumerate(curves.items()):
        pts = sorted(pts, key=lambda p: p.snr)
        x = np.array([p.snr for p in pts])
        rate = np.array([100 * p.successes / p.runs for p in pts])
        lo = np.array([100 * p.wilson95[0] for p in pts])
        hi = np.array([100 * p.wilson95[1] for p in pts])
        runs = sorted({p.runs for p in pts})
        n_txt = f"{runs[0]}" if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
        ax.errorbar(
            x,
            rate,
            yerr=[rate - lo, hi - rate],
            marker=markers[i % len(markers)],
            ms=5,
            capsize=3,
            lw=1.3,
            label=f"{label} ({n_txt} runs per point)",
        )
        if paper and label in paper:
            k, n = paper[label]
            plo, phi = wilson_interval(k, n)
            r = 100 * k / n
            ax.errorbar(
                [1.0],
                [r],
                yerr=[[r - 100 * plo], [100 * phi - r]],
                marker="*",
                ms=11,
                color=ax.lines[-1].get_color(),
                mec="k",
                capsize=3,
                linestyle="none",
                label=f"paper, {label}: {k}/{n}",
                zorder=5,
            )
    ax.axhline(50, color="0.5", ls=":", lw=1)
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("SNR (linear power ratio; noise power = command power / SNR)")
    ax.set_ylabel("runs reaching the goal [%]")
    ax.set_ylim(-3, 103)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig
