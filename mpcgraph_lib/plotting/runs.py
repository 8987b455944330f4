"""Figures of one closed-loop run: Fig. 7(c-e), 9(d-f)."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .maps import draw_map, map_figure
from .panels import (
    OUTSIDE_WIDTH,
    add_inset,
    draw_route,
    draw_start_goal,
    draw_targets,
    outside_legend,
    panel_title,
    route_legend,
    targets_legend,
)
from .style import (
    BOUND_DARK,
    R_BOUND_GREEN,
    REF_PINK,
    SURGE_BLUE,
    THRUSTER_COLORS,
    TRAJ_GREEN,
    YAW_RED,
)

__all__ = ["PAPER_MPC_CPU_S", "fig_trajectory", "fig_forces", "fig_speeds"]

# ---------------------------------------------------------------------------------------
# Fig. 7(c-e), 9(d-f): one closed-loop run
#
# =========================  ===============================================================
# function                   paper figure
# =========================  ===============================================================
# :func:`fig_trajectory`     Fig. 7(c), Fig. 9(d): trajectory, reference points, +x_t arrows
# :func:`fig_forces`         Fig. 7(d), Fig. 9(e): thruster forces with their bounds
# :func:`fig_speeds`         Fig. 7(e), Fig. 9(f): surge speed and yaw rate with their bounds
# :func:`fig_terminal_region`  terminal region Omega_alpha (eq. 10) and condition (12)
# :func:`fig_terminal_decay`   x^T P x and inputs under u = K x from the boundary of Omega_alpha
# =========================  ===============================================================


#: Mean MPC CPU time per iteration reported by the paper (MATLAB, Intel i7 2.4 GHz):
#: Sec. V.A.1 ("t_CPU = 0.021 s", fully actuated) and Sec. V.B.1 ("t_CPU = 0.28 s", differential).
PAPER_MPC_CPU_S: dict[str, float] = {"fully-actuated": 0.021, "differential": 0.28}


def input_time(run: Any) -> np.ndarray:
    """Times (s) for a zero-order-hold step plot of the ``steps`` inputs: ``t_0 .. t_K``."""
    return np.asarray(run.t, dtype=float)[: run.steps + 1]


def held(values: np.ndarray) -> np.ndarray:
    """Inputs held over ``[t_k, t_k+1)``, with the last value repeated for ``steps-post`` plots."""
    v = np.asarray(values, dtype=float)
    return np.concatenate([v, v[-1:]]) if len(v) else v


def fig_trajectory(
    mission: Any,
    run: Any,
    *,
    ax: Axes | None = None,
    ref_color: str = REF_PINK,
    panel: str = "",
    title: str | None = None,
    arrow_length: float | None = None,
    show_graph: bool = False,
    inset: bool = True,
    inset_half_width: float | None = None,
) -> Figure:
    """Fig. 7(c) / Fig. 9(d): the trajectory over the route, reference points and target frames.

    Parameters
    ----------
    mission : simulate.Mission
        Its map, graph and policy (``policy.route``, ``policy.route_refs()``, ``policy.rects``).
    run : simulate.Run
        The closed-loop run; ``run.X[:, :2]`` are the positions in m.
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.
    ref_color : str, optional
        Colour of the reference points: pink in Fig. 7(c) (default), orange in Fig. 9(d)
        (:data:`REF_ORANGE`).
    panel : str, optional
        Panel letter prefix, e.g. ``"(c)"``.
    title : str, optional
        Axes title; default states the outcome and the simulated time.
    arrow_length : float, optional
        Length of the red ``+x_t`` arrows in m; default 5 % of the longer workspace side.
    show_graph : bool, optional
        Also draw every node of the graph, faintly.
    inset : bool, optional
        Add a magnified inset around the goal square (it is about 24 times smaller than a node).
    inset_half_width : float, optional
        Half width of the inset window in m; default 4 goal-square sides.

    Returns
    -------
    matplotlib.figure.Figure
        Map (obstacles grey), route rectangles (orange), trajectory (green), reference points,
        ``+x_t`` arrows (red), start (black circle), goal square (black outline) and goal point;
        axes in m, equal aspect.
    """
    m, pol = mission.map, mission.policy
    fig, ax = map_figure(ax, m, size=6.6, legend=OUTSIDE_WIDTH)
    xmin, ymin, xmax, ymax = m.bounds
    L = arrow_length if arrow_length is not None else 0.05 * max(xmax - xmin, ymax - ymin)

    def draw(a: Axes, lw_scale: float = 1.0, ms_scale: float = 1.0, length: float = L) -> None:
        draw_map(a, m)
        draw_route(a, pol, mission.graph.rects if show_graph else None, lw_scale=lw_scale)
        a.plot(run.X[:, 0], run.X[:, 1], "-", color=TRAJ_GREEN, lw=1.8 * lw_scale, zorder=5)
        draw_targets(a, pol, ref_color, length, ms=4.5 * ms_scale, zorder=6)
        draw_start_goal(a, run.X[0, :2], pol.goal, ms_scale=ms_scale)

    draw(ax)
    ax.plot([], [], "-", color=TRAJ_GREEN, lw=1.8, label="trajectory")
    targets_legend(ax, ref_color)
    route_legend(ax)
    ax.plot(
        [],
        [],
        "s",
        color="white",
        mec="k",
        mew=1.2,
        ms=8,
        linestyle="none",
        label=f"goal square (side {pol.goal_side:.2f} m)",
    )
    draw_start_goal(ax, [np.nan, np.nan], [np.nan, np.nan], goal_label="goal point", start_label="start")
    outside_legend(ax)
    if inset:
        hw = inset_half_width if inset_half_width is not None else 4.0 * pol.goal_side
        title_i = "near the goal (magnified; x, y in m)"
        add_inset(ax, pol.goal, hw, lambda a: draw(a, lw_scale=1.2, ms_scale=0.7, length=min(L, 0.3 * hw)), title_i)
    if title is None:
        outcome = "goal reached" if run.success else f"failed ({run.reason})"
        title = f"trajectory: {outcome} after {run.sim_time:.1f} s"
    panel_title(ax, panel, title)
    return fig


def fig_forces(mission: Any, run: Any, *, which: str = "applied", panel: str = "", title: str | None = None) -> Figure:
    """Fig. 7(d) / Fig. 9(e): thruster forces ``F_j`` versus time with the thrust bounds.

    One stacked panel per thruster (shared time axis); the forces are drawn as held over each
    control interval (zero-order hold) and the vessel's bounds ``F_min``, ``F_max`` as dark
    dashed lines.

    Parameters
    ----------
    mission : simulate.Mission
        Its vessel (``thruster_names``, ``bounds.F_min``, ``bounds.F_max`` in N).
    run : simulate.Run
        The run; ``run.F_applied`` or ``run.F_cmd`` in N.
    which : {"applied", "cmd"}, optional
        Plot the forces applied to the plant (equal to the commanded ones in a noise-free run)
        or those computed by the MPC.
    panel : str, optional
        Panel letter prefix for the title, e.g. ``"(d)"``.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Axes ``t [s]`` and ``F_j [N]``.
    """
    if which not in ("applied", "cmd"):
        raise ValueError(f"which must be 'applied' or 'cmd', got {which!r}")
    v = mission.vessel
    b = v.bounds
    F = run.F_applied if which == "applied" else run.F_cmd
    t = input_time(run)
    m = v.n_thrusters
    fig, axs = plt.subplots(m, 1, figsize=(8.8, 1.45 * m + 1.0), sharex=True, layout="constrained", squeeze=False)
    span = b.F_max - b.F_min
    for j, ax in enumerate(axs[:, 0]):
        name = v.thruster_names[j]
        ax.plot(
            t,
            held(F[:, j]),
            drawstyle="steps-post",
            color=THRUSTER_COLORS[j % len(THRUSTER_COLORS)],
            lw=1.1,
            label=f"{name} ({which})",
        )
        for bound in (b.F_min, b.F_max):
            ax.axhline(bound, color=BOUND_DARK, ls="--", lw=1.1)
        ax.set_ylim(b.F_min - 0.12 * span, b.F_max + 0.12 * span)
        ax.set_ylabel(f"${name[0]}_{{{name[1:]}}}$ [N]" if name[1:].isdigit() else f"{name} [N]")
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("t [s]")
    axs[-1, 0].set_xlim(t[0], t[-1])
    for ax in axs[:, 0]:
        ax.plot([], [], color=BOUND_DARK, ls="--", label=f"bounds {b.F_min:g}, {b.F_max:g} N")
        outside_legend(ax)
    if title is None:
        title = f"{'applied' if which == 'applied' else 'commanded'} thruster forces"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig


def fig_speeds(mission: Any, run: Any, *, panel: str = "", title: str | None = None, show_sway: bool = False) -> Figure:
    """Fig. 7(e) / Fig. 9(f): surge speed ``u`` and yaw rate ``r`` versus time with their bounds.

    Parameters
    ----------
    mission : simulate.Mission
        Its vessel's bounds (``u_min, u_max`` in m/s, ``r_min, r_max`` in rad/s).
    run : simulate.Run
        The run; ``run.X[:, 3]`` is ``u`` (m/s), ``run.X[:, 5]`` is ``r`` (rad/s).
    panel : str, optional
        Panel letter prefix for the title, e.g. ``"(e)"``.
    title : str, optional
        Figure title.
    show_sway : bool, optional
        Also draw the sway speed ``v`` (m/s) in the upper panel (not in the paper's figure).

    Returns
    -------
    matplotlib.figure.Figure
        Two stacked panels sharing ``t [s]``: ``u [m/s]`` with black dashed bounds and
        ``r [rad/s]`` with green dashed bounds, as in the paper.
    """
    b = mission.vessel.bounds
    t = np.asarray(run.t, dtype=float)
    fig, (au, ar) = plt.subplots(2, 1, figsize=(8.8, 4.6), sharex=True, layout="constrained")
    au.plot(t, run.X[:, 3], color=SURGE_BLUE, lw=1.3, label="surge speed $u$")
    if show_sway:
        au.plot(t, run.X[:, 4], color="0.55", lw=1.0, label="sway speed $v$")
    for bound in (b.u_min, b.u_max):
        au.axhline(bound, color="k", ls="--", lw=1.1)
    au.plot([], [], color="k", ls="--", label=f"$u$ bounds\n{b.u_min:g}, {b.u_max:g} m/s")
    su = b.u_max - b.u_min
    au.set_ylim(b.u_min - 0.1 * su, b.u_max + 0.1 * su)
    au.set_ylabel("u [m/s]")
    outside_legend(au)
    au.grid(alpha=0.3)
    ar.plot(t, run.X[:, 5], color=YAW_RED, lw=1.3, label="yaw rate $r$")
    for bound in (b.r_min, b.r_max):
        ar.axhline(bound, color=R_BOUND_GREEN, ls="--", lw=1.1)
    ar.plot([], [], color=R_BOUND_GREEN, ls="--", label=f"$r$ bounds\n{b.r_min:g}, {b.r_max:g} rad/s")
    sr = b.r_max - b.r_min
    ar.set_ylim(b.r_min - 0.1 * sr, b.r_max + 0.1 * sr)
    ar.set_ylabel("r [rad/s]")
    ar.set_xlabel("t [s]")
    ar.set_xlim(t[0], t[-1])
    outside_legend(ar)
    ar.grid(alpha=0.3)
    if title is None:
        title = "surge speed and yaw rate"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig
