"""Figures of the terminal ingredients (notebook 03): the region Omega_alpha (eq. 10), condition (12), decay."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .style import (
    ARROW_RED,
    BOUND_DARK,
    NODE_EDGE,
    OMEGA1_PURPLE,
    OMEGA_BLUE,
    R_BOUND_GREEN,
    THRUSTER_COLORS,
    WORST_ORANGE,
)

__all__ = ["STATE_LABELS", "ellipse_projection", "fig_terminal_region", "fig_terminal_decay"]

# ---------------------------------------------------------------------------------------
# terminal ingredients (notebook 03)

STATE_LABELS = (r"$x_e$ [m]", r"$y_e$ [m]", r"$\psi_e$ [rad]", r"$u$ [m/s]", r"$v$ [m/s]", r"$r$ [rad/s]")


def ellipse_projection(P: np.ndarray, level: float, idx: Sequence[int], n: int = 241) -> np.ndarray:
    """Boundary of the projection (shadow) of ``{x : x^T P x <= level}`` onto coordinates ``idx``.

    The projection of the ellipsoid onto a coordinate plane is the ellipse
    ``{z : z^T S^{-1} z <= level}`` with ``S = (P^{-1})[idx, idx]``.

    Parameters
    ----------
    P : (n, n) ndarray
        Symmetric positive definite matrix.
    level : float
        Level of the ellipsoid.
    idx : sequence of two int
        The two coordinates kept.
    n : int, optional
        Number of boundary points.

    Returns
    -------
    (n, 2) ndarray
        Closed boundary polyline in the units of the kept coordinates.
    """
    i = list(idx)
    S = np.linalg.inv(P)[np.ix_(i, i)]
    L = np.linalg.cholesky(S)
    th = np.linspace(0.0, 2 * np.pi, n)
    return math.sqrt(level) * (np.column_stack([np.cos(th), np.sin(th)]) @ L.T)


def fig_terminal_region(
    ti: Any,
    vessel: Any,
    *,
    n_rays: int = 2000,
    seed: int = 1,
    levels: np.ndarray | None = None,
    n_show: int = 40,
    extra_rays: np.ndarray | None = None,
    extra_label: str = "given ray",
) -> Figure:
    """The terminal region ``Omega_alpha`` (10) and the Chen–Allgöwer condition behind ``alpha``.

    Panels (a) and (b): projections (shadows) of ``Omega_alpha`` and ``Omega_alpha_1`` onto the
    ``(x_e, y_e)`` and ``(u, r)`` planes; (b) also shows the ``u`` and ``r`` bounds, the yaw-rate
    bound being the one that fixes ``alpha_1``.  Panel (c): along ``n_rays`` random rays
    ``x = sqrt(c) d`` (``d^T P d = 1``), the normalised condition value
    ``g(x) / (x^T P x)`` with ``g(x) = x^T P phi(x) - kappa x^T P x`` (1/s) versus the level
    ``c = x^T P x``: the maximum over the rays, ``n_show`` single rays, and the levels
    ``alpha`` and ``alpha_1``.  Condition (12) requires ``g <= 0`` on all of ``Omega_alpha``;
    for small ``c`` the value tends to ``-kappa`` (the linear part).

    Parameters
    ----------
    ti : terminal.TerminalIngredients
        ``K``, ``P``, ``kappa``, ``alpha_1``, ``alpha``.
    vessel : Vessel
        The vessel (nonlinear dynamics and bounds).
    n_rays : int, optional
        Number of random rays in panel (c).
    seed : int, optional
        Seed of the rays (use one different from the library's sample to see fresh rays).
    levels : (k,) array_like, optional
        Levels of panel (c); default logarithmic from ``alpha / 100`` to ``4 alpha_1``.
    n_show : int, optional
        Rays drawn individually in panel (c).
    extra_rays : (k, 6) ndarray, optional
        Further ray directions (any length; normalised to ``d^T P d = 1``) drawn in red in
        panel (c), e.g. the worst direction found by a local search.
    extra_label : str, optional
        Legend label of ``extra_rays``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..terminal import condition_along_rays, ellipsoid_points, on_level

    a, a1, kap = float(ti.alpha), float(ti.alpha_1), float(ti.kappa)
    fig, axs = plt.subplots(1, 3, figsize=(14.5, 4.6), layout="constrained")
    for ax, idx, name in ((axs[0], (0, 1), "(a) position error"), (axs[1], (3, 5), "(b) surge speed and yaw rate")):
        _region_projection(ax, ti.P, a, a1, idx, name)
    _ur_bounds(axs[1], ti.P, a1, vessel.bounds)
    for ax in axs[:2]:
        ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    # (c) condition along rays
    lv = np.geomspace(a / 100, 4 * a1, 120) if levels is None else np.asarray(levels, dtype=float)
    vals = condition_along_rays(vessel, ti, ellipsoid_points(ti.P, n_rays, seed), lv)
    ax = axs[2]
    for j in range(min(n_show, n_rays)):
        ax.plot(lv, vals[:, j], color="0.7", lw=0.6, zorder=1)
    ax.plot([], [], color="0.7", lw=0.6, label=f"{min(n_show, n_rays)} single rays")
    ax.plot(lv, vals.max(axis=1), color="k", lw=2.0, zorder=3, label=f"max over {n_rays} random rays")
    if extra_rays is not None:
        ev = condition_along_rays(vessel, ti, on_level(ti.P, extra_rays), lv)
        for j in range(ev.shape[1]):
            ax.plot(lv, ev[:, j], color=WORST_ORANGE, lw=2.0, ls="-.", zorder=4, label=extra_label if j == 0 else None)
    ax.axhline(0.0, color=ARROW_RED, lw=1.2, zorder=2, label="condition limit 0")
    ax.axhline(-kap, color="0.4", ls=":", lw=1.2, label=rf"$-\kappa$ = {-kap:.3f} 1/s")
    ax.axvline(a, color=OMEGA_BLUE, lw=1.4, label=rf"$\alpha$ = {a:.3g}")
    ax.axvline(a1, color=OMEGA1_PURPLE, ls="--", lw=1.4, label=rf"$\alpha_1$ = {a1:.3g}")
    ax.set_xscale("log")
    ax.set_xlabel(r"level $c = \tilde x^\top P \tilde x$")
    ax.set_ylabel(r"$(\tilde x^\top P\varphi(\tilde x) - \kappa\, \tilde x^\top P \tilde x)\,/\,c$ [1/s]")
    ax.set_title("(c) Chen–Allgöwer condition along rays")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    return fig


def _region_projection(ax: Axes, P: np.ndarray, a: float, a1: float, idx: tuple[int, int], name: str) -> None:
    """Shadows of ``Omega_alpha`` and ``Omega_alpha_1`` on the coordinate plane ``idx``."""
    for lev, color, lab, ls in (
        (a1, OMEGA1_PURPLE, r"$\Omega_{\alpha_1}$", "--"),
        (a, OMEGA_BLUE, r"$\Omega_\alpha$", "-"),
    ):
        e = ellipse_projection(P, lev, idx)
        ax.fill(e[:, 0], e[:, 1], color=color, alpha=0.12 if ls == "-" else 0.05)
        ax.plot(e[:, 0], e[:, 1], color=color, ls=ls, lw=1.6, label=f"{lab} (level {lev:.3g})")
    ax.set_xlabel(STATE_LABELS[idx[0]])
    ax.set_ylabel(STATE_LABELS[idx[1]])
    ax.set_title(f"{name}: projection")
    ax.grid(alpha=0.3)
    ax.set_aspect("equal", adjustable="datalim")


def _ur_bounds(ax: Axes, P: np.ndarray, a1: float, b: Any) -> None:
    """The ``u`` and ``r`` bounds inside a view of the shadow of ``Omega_alpha_1`` (with a margin)."""
    e1 = ellipse_projection(P, a1, (3, 5))
    ext_u = 1.3 * float(np.max(np.abs(e1[:, 0])))
    ext_r = 1.3 * float(np.max(np.abs(e1[:, 1])))
    for rb in (b.r_min, b.r_max):
        if abs(rb) < ext_r:
            ax.axhline(rb, color=R_BOUND_GREEN, ls="--", lw=1.2)
    if min(abs(b.r_min), abs(b.r_max)) < ext_r:
        ax.plot([], [], color=R_BOUND_GREEN, ls="--", label=f"$r$ bounds {b.r_min:g}, {b.r_max:g} rad/s")
    for ub in (b.u_min, b.u_max):
        if abs(ub) < ext_u:
            ax.axvline(ub, color="k", ls="--", lw=1.2)
    if min(abs(b.u_min), abs(b.u_max)) < ext_u:
        ax.plot([], [], color="k", ls="--", label=f"$u$ bounds {b.u_min:g}, {b.u_max:g} m/s")
    else:
        ax.text(
            0.02,
            0.02,
            f"$u$ bounds {b.u_min:g}, {b.u_max:g} m/s: outside the view",
            transform=ax.transAxes,
            fontsize=8,
            color="0.3",
            ha="left",
            va="bottom",
        )
    ax.set_xlim(-ext_u, ext_u)
    ax.set_ylim(-ext_r, ext_r)
    ax.set_aspect("auto")


def fig_terminal_decay(t: np.ndarray, X: np.ndarray, F: np.ndarray, ti: Any, vessel: Any) -> Figure:
    """Invariance of ``Omega_alpha`` and the cost bound (12) under ``F = K x~`` (nonlinear vessel).

    Parameters
    ----------
    t, X, F : as in :func:`mpcgraph_lib.terminal.decay_and_cost`
        Times (s), ``k`` error-state trajectories started on the boundary of ``Omega_alpha``
        and their forces ``K x~`` (N).
    ti : terminal.TerminalIngredients
        ``P``, ``Q``, ``R``, ``alpha``.
    vessel : Vessel
        For the thrust bounds and thruster names.

    Returns
    -------
    matplotlib.figure.Figure
        (a) ``x~^T P x~ / alpha`` versus time (log scale); (b) the range of each thruster force
        over the runs, with the bounds (or a note when they lie outside the view); (c) the cost accumulated over ``[0, t_end]``,
        ``J = int (x~^T Q x~ + F^T R F) dt`` (trapezoid rule), divided by ``x~_0^T P x~_0``:
        eq. (12) requires this ratio to be at most 1.
    """
    from ..terminal import decay_and_cost

    b = vessel.bounds
    V, J = decay_and_cost(t, X, F, ti)
    ratio = J / V[:, 0]
    fig, (av, af, aj) = plt.subplots(
        1, 3, figsize=(15, 4.2), layout="constrained", gridspec_kw={"width_ratios": [1.0, 1.0, 0.7]}
    )
    for k in range(len(X)):
        av.plot(t, V[k] / ti.alpha, color=OMEGA_BLUE, lw=0.8, alpha=0.5)
    av.plot([], [], color=OMEGA_BLUE, lw=0.8, label=f"{len(X)} runs from $\\partial\\Omega_\\alpha$")
    av.axhline(1.0, color=ARROW_RED, lw=1.0, label=r"boundary $\tilde x^\top P \tilde x = \alpha$")
    av.set_yscale("log")
    av.set_xlabel("t [s]")
    av.set_ylabel(r"$\tilde x^\top P \tilde x \,/\, \alpha$")
    av.set_title(r"(a) $\tilde x^\top P \tilde x$ under $F = K\tilde x$")
    av.set_xlim(t[0], t[-1])
    av.grid(alpha=0.3, which="both")
    av.legend(fontsize=8, loc="lower left")
    m = F.shape[2]
    for j in range(m):
        color = THRUSTER_COLORS[j % len(THRUSTER_COLORS)]
        lo, hi = F[:, :, j].min(axis=0), F[:, :, j].max(axis=0)
        af.fill_between(t, lo, hi, color=color, alpha=0.18, lw=0)
        af.plot(t, lo, color=color, lw=0.9)
        af.plot(t, hi, color=color, lw=0.9, label=f"{vessel.thruster_names[j]}: range over runs")
    fmax = float(np.max(np.abs(F)))
    view = max(1.25 * fmax, 1e-9)
    inside_view = [bd for bd in (b.F_min, b.F_max) if abs(bd) <= view]
    for bound in inside_view:
        af.axhline(bound, color=BOUND_DARK, ls="--", lw=1.1)
    if inside_view:
        af.plot([], [], color=BOUND_DARK, ls="--", label=f"bounds {b.F_min:g}, {b.F_max:g} N")
        view = max(view, 1.08 * max(abs(b.F_min), abs(b.F_max)))
    else:
        af.text(
            0.02,
            0.02,
            f"thrust bounds {b.F_min:g}, {b.F_max:g} N lie outside the view (max |F| = {fmax:.2f} N)",
            transform=af.transAxes,
            fontsize=8,
            color="0.2",
            ha="left",
            va="bottom",
        )
    af.set_ylim(-view, view)
    af.set_xlim(t[0], min(t[-1], 10.0))
    af.set_xlabel("t [s]")
    af.set_ylabel("F [N]")
    af.set_title(r"(b) thruster forces $F = K\tilde x$")
    af.grid(alpha=0.3)
    af.legend(fontsize=8, ncol=2, loc="upper right")
    aj.hist(ratio, bins=20, color="#9ecae1", edgecolor=NODE_EDGE)
    aj.yaxis.set_major_locator(MaxNLocator(integer=True))
    aj.axvline(1.0, color=ARROW_RED, lw=1.2, label="bound (12): 1")
    aj.set_xlim(min(0.0, float(ratio.min())), max(1.1, 1.05 * float(ratio.max())))
    aj.set_xlabel(r"$J_{[0,t_{end}]} \,/\, \tilde x_0^\top P \tilde x_0$")
    aj.set_ylabel("number of runs")
    aj.set_title(f"(c) cost bound (12), max {float(ratio.max()):.3f}")
    aj.legend(fontsize=8, loc="upper left")
    aj.grid(alpha=0.3)
    return fig
