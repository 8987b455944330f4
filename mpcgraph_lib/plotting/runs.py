"""Figures of one closed-loop run: Fig. 7(c-e), 9(d-f)."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from .maps import draw_map, draw_rects, map_figure
from .style import (
    ARROW_RED,
    BOUND_DARK,
    R_BOUND_GREEN,
    REF_PINK,
    ROUTE_EDGE,
    THRUSTER_COLORS,
    TRAJ_GREEN,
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
    fig, ax = map_figure(ax, m, size=6.6)

    refs, heads = pol.route_refs()
    xmin, ymin, xmax, ymax = m.bounds
    L = arrow_length if arrow_length is not None else 0.05 * max(xmax - xmin, ymax - ymin)

    def draw(a: Axes, lw_scale: float = 1.0, ms_scale: float = 1.0, length: float = L) -> None:
        draw_map(a, m)
        if show_graph:
            draw_rects(a, mission.graph.rects, facecolor="none", edgecolor="0.8", linewidth=0.4, zorder=1.5)
        body = [i for i in pol.route if i != pol.goal_id]
        draw_rects(
            a,
            pol.rects[body],
            facecolor=(0.96, 0.64, 0.35, 0.16),
            edgecolor=ROUTE_EDGE,
            linewidth=0.8 * lw_scale,
            zorder=2,
        )
        draw_rects(
            a,
            pol.rects[pol.goal_id],
            facecolor=(0.0, 0.0, 0.0, 0.06),
            edgecolor="k",
            linewidth=1.3 * lw_scale,
            zorder=4,
        )
        a.plot(run.X[:, 0], run.X[:, 1], "-", color=TRAJ_GREEN, lw=1.8 * lw_scale, zorder=5)
        a.plot(
            refs[:, 0],
            refs[:, 1],
            "o",
            color=ref_color,
            mec="k",
            mew=0.5,
            ms=4.5 * ms_scale,
            zorder=6,
            linestyle="none",
        )
        a.quiver(
            refs[:, 0],
            refs[:, 1],
            length * np.cos(heads),
            length * np.sin(heads),
            angles="xy",
            scale_units="xy",
            scale=1.0,
            color=ARROW_RED,
            width=0.005,
            headwidth=4,
            headlength=5,
            zorder=7,
        )
        a.plot(run.X[0, 0], run.X[0, 1], "o", color="k", ms=6, zorder=8, linestyle="none")
        a.plot(*pol.goal, "*", color="gold", mec="k", mew=0.6, ms=10 * ms_scale, zorder=8, linestyle="none")

    draw(ax)
    # legend proxies
    ax.plot([], [], "-", color=TRAJ_GREEN, lw=1.8, label="trajectory")
    ax.plot([], [], "o", color=ref_color, mec="k", mew=0.5, ms=5, linestyle="none", label="reference points")
    ax.plot([], [], linestyle="none", marker=r"$\rightarrow$", color=ARROW_RED, ms=12, label=r"target frame $+x_t$")
    ax.plot([], [], "s", color=(0.96, 0.64, 0.35, 0.5), mec=ROUTE_EDGE, ms=8, linestyle="none", label="route nodes")
    ax.plot(
        [],
        [],
        "s",
        color="white",
        mec="k",
        mew=1.3,
        ms=8,
        linestyle="none",
        label=f"goal square (side {pol.goal_side:.2f} m)",
    )
    ax.plot([], [], "*", color="gold", mec="k", ms=10, linestyle="none", label="goal point")
    ax.plot([], [], "o", color="k", ms=6, linestyle="none", label="start")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    if inset:
        hw = inset_half_width if inset_half_width is not None else 4.0 * pol.goal_side
        gx, gy = float(pol.goal[0]), float(pol.goal[1])
        axi = ax.inset_axes((1.10, 0.0, 0.42, 0.42))
        draw(axi, lw_scale=1.2, ms_scale=0.7, length=min(L, 0.3 * hw))
        axi.set_xlim(gx - hw, gx + hw)
        axi.set_ylim(gy - hw, gy + hw)
        axi.set_aspect("equal", adjustable="box")
        axi.tick_params(labelsize=7)
        axi.set_xlabel("")
        axi.set_ylabel("")
        axi.set_title("near the goal (magnified; x, y in m)", fontsize=8)
        ax.add_patch(
            Rectangle(
                (gx - hw, gy - hw), 2 * hw, 2 * hw, fill=False, edgecolor="0.3", linestyle=":", linewidth=1.0, zorder=9
            )
        )
    if title is None:
        outcome = "goal reached" if run.success else f"failed ({run.reason})"
        title = f"trajectory: {outcome} after {run.sim_time:.1f} s"
    ax.set_title(f"{panel} {title}".strip())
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
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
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
    au.plot(t, run.X[:, 3], color="#1f77b4", lw=1.3, label="surge speed $u$")
    if show_sway:
        au.plot(t, run.X[:, 4], color="0.55", lw=1.0, label="sway speed $v$")
    for bound in (b.u_min, b.u_max):
        au.axhline(bound, color="k", ls="--", lw=1.1)
    au.plot([], [], color="k", ls="--", label=f"$u$ bounds\n{b.u_min:g}, {b.u_max:g} m/s")
    su = b.u_max - b.u_min
    au.set_ylim(b.u_min - 0.1 * su, b.u_max + 0.1 * su)
    au.set_ylabel("u [m/s]")
    au.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    au.grid(alpha=0.3)
    ar.plot(t, run.X[:, 5], color="#d62728", lw=1.3, label="yaw rate $r$")
    for bound in (b.r_min, b.r_max):
        ar.axhline(bound, color=R_BOUND_GREEN, ls="--", lw=1.1)
    ar.plot([], [], color=R_BOUND_GREEN, ls="--", label=f"$r$ bounds\n{b.r_min:g}, {b.r_max:g} rad/s")
    sr = b.r_max - b.r_min
    ar.set_ylim(b.r_min - 0.1 * sr, b.r_max + 0.1 * sr)
    ar.set_ylabel("r [rad/s]")
    ar.set_xlabel("t [s]")
    ar.set_xlim(t[0], t[-1])
    ar.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    ar.grid(alpha=0.3)
    if title is None:
        title = "surge speed and yaw rate"
    fig.suptitle(f"{panel} {title}".strip(), fontsize=11)
    return fig
