"""Fig. 1: the frames of the model and the thruster layouts, drawn from the vessel files.

The inertial frame {n} has x east and y north (m), the body frame {b} x forward and y to
port, both with the angle psi measured counter-clockwise from x (rad).  The target frame {t}
of a node sits at the node's reference point with the node's heading; the NMPC regulates
the error of the vessel's pose in {t} (:func:`mpcgraph_lib.vessels.error_state`).

A thruster column ``T[:, j] = [d_x, d_y, l]`` of the vessel file fixes the direction ``d``
of the force in {b} and its moment arm ``l = x d_y - y d_x`` (m): its *line of action*,
not a point on it.  Each force is drawn at the point of that line nearest the hull's
centre; a surge thruster (``|d_x| > |d_y|``) is moved along its line to the stern, where
propellers sit.  The arrow length is proportional to ``F_max``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .style import ARROW_RED, NODE_EDGE, REF_PINK, THRUSTER_COLORS, TRAJ_GREEN

__all__ = ["thruster_points", "fig01_frames"]


def thruster_points(vessel: Any) -> np.ndarray:
    """Where each thruster's force is drawn in the body frame.

    Parameters
    ----------
    vessel : Vessel
        Its thrust configuration ``T`` (3 x m: force direction in {b} and moment arm in m)
        and hull ``length`` (m).

    Returns
    -------
    (m, 2) ndarray
        Points ``[x, y]`` in m in {b} on each thruster's line of action: the point nearest
        the hull's centre, moved to ``x = -0.45 length`` for a surge thruster.
    """
    T = np.asarray(vessel.T, dtype=float)
    pts = []
    for dx, dy, arm in T.T:
        d = np.array([dx, dy]) / np.hypot(dx, dy)
        p = arm * np.array([d[1], -d[0]])  # nearest point to the centre: p x d = arm
        if abs(d[0]) > abs(d[1]):
            p = p + d * (-0.45 * vessel.length - p[0]) / d[0]
        pts.append(p)
    return np.array(pts)


def _hull(length: float, beam: float, psi: float = 0.0, at: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """Outline of a hull (m), pointed bow, rotated by psi (rad) and placed at ``at``."""
    L, B = length / 2, beam / 2
    xs = np.array([-L, 0.55 * L, L, 0.55 * L, -L, -L])
    ys = np.array([-B, -B, 0.0, B, B, -B])
    c, s = np.cos(psi), np.sin(psi)
    return np.column_stack([at[0] + c * xs - s * ys, at[1] + s * xs + c * ys])


def _fit(ax: Axes, pts: Any, pad: float) -> None:
    """Axis limits holding every point (m) with a margin ``pad`` (m): annotations do not autoscale."""
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def _axes_arrows(ax: Axes, at: Sequence[float], psi: float, size: float, color: str, label: str) -> np.ndarray:
    """The x and y axes of a frame at ``at`` (m) turned by psi (rad); returns the label positions."""
    tips = []
    for name, ang in ((f"$x_{label}$", psi), (f"$y_{label}$", psi + np.pi / 2)):
        d = size * np.array([np.cos(ang), np.sin(ang)])
        tips.append(np.asarray(at) + 1.12 * d)
        ax.annotate(
            "", xy=(at[0] + d[0], at[1] + d[1]), xytext=tuple(at), arrowprops=dict(arrowstyle="->", color=color)
        )
        ax.text(*tips[-1], name, color=color, ha="center", va="center", fontsize=9)
    return np.array(tips)


def _layout_panel(ax: Axes, vessel: Any) -> None:
    """One vessel in its body frame: hull, thruster forces and moment arms."""
    hull = _hull(vessel.length, vessel.beam)
    ax.fill(hull[:, 0], hull[:, 1], facecolor="0.9", edgecolor="0.3")
    shown = [hull, _axes_arrows(ax, (0.0, 0.0), 0.0, 0.45 * vessel.length, "k", "b")]
    T, pts = np.asarray(vessel.T, dtype=float), thruster_points(vessel)
    scale = 0.35 * vessel.length / float(np.max(np.abs(vessel.bounds.F_max)))
    for j, (p, name) in enumerate(zip(pts, vessel.thruster_names)):
        d = T[:2, j] / np.hypot(*T[:2, j]) * vessel.bounds.F_max * scale
        col = THRUSTER_COLORS[j % len(THRUSTER_COLORS)]
        ax.annotate("", xy=tuple(p + d), xytext=tuple(p), arrowprops=dict(arrowstyle="-|>", color=col, lw=1.6))
        ax.plot(*p, "o", color=col, ms=4)
        ax.text(*(p + 1.15 * d), f"{name}\nl = {T[2, j]:+.3f} m", color=col, fontsize=7, ha="center", va="center")
        shown.append(p + 1.15 * d)
    ax.set_title(
        f"{vessel.name}: {T.shape[1]} thrusters, F in [{vessel.bounds.F_min:g}, {vessel.bounds.F_max:g}] N", fontsize=9
    )
    ax.set_xlabel("$x_b$ [m]")
    ax.set_ylabel("$y_b$ [m]")
    ax.set_aspect("equal")
    _fit(ax, np.vstack(shown), 0.12 * vessel.length)


def _frames_panel(ax: Axes, vessel: Any, pose: Sequence[float], target: Sequence[float]) -> None:
    """{n}, {b} at the pose (x, y, psi) and {t} at the target (x, y, psi), with the position error."""
    size = 0.8 * vessel.length
    lo = np.minimum(pose[:2], target[:2]) - 1.5 * size
    hull = _hull(vessel.length, vessel.beam, pose[2], pose[:2])
    ax.fill(hull[:, 0], hull[:, 1], facecolor="0.9", edgecolor="0.3")
    shown = [
        lo,
        hull,
        _axes_arrows(ax, lo, 0.0, size, "k", "n"),
        _axes_arrows(ax, pose[:2], pose[2], size, NODE_EDGE, "b"),
        _axes_arrows(ax, target[:2], target[2], size, ARROW_RED, "t"),
    ]
    ax.plot(*target[:2], "o", color=REF_PINK, ms=5)
    ax.annotate("", xy=tuple(pose[:2]), xytext=tuple(target[:2]), arrowprops=dict(arrowstyle="->", color=TRAJ_GREEN))
    c, s = np.cos(target[2]), np.sin(target[2])
    e = np.array([[c, s], [-s, c]]) @ (np.asarray(pose[:2]) - np.asarray(target[:2]))
    dpsi = (pose[2] - target[2] + np.pi) % (2 * np.pi) - np.pi
    ax.set_title(
        f"{{n}}, {{b}} at ({pose[0]:g} m, {pose[1]:g} m, {pose[2]:.2f} rad), {{t}}\nerror in {{t}}: "
        f"[{e[0]:.2f} m, {e[1]:.2f} m, {dpsi:.2f} rad]",
        fontsize=9,
    )
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_aspect("equal")
    _fit(ax, np.vstack(shown), 0.3 * size)


def fig01_frames(vessels: Sequence[Any], pose: Sequence[float], target: Sequence[float]) -> Figure:
    """Fig. 1: inertial, body and target frames, and the thruster layout of each vessel.

    Parameters
    ----------
    vessels : sequence of Vessel
        Vessels whose layouts are drawn (from their ``T``, ``length``, ``beam``, bounds in N);
        the first one is drawn in the frames panel.
    pose : (3,) sequence of float
        Vessel pose ``[x, y, psi]`` in the inertial frame (m, m, rad).
    target : (3,) sequence of float
        Target frame ``[x, y, psi]``: a node's reference point (m) and heading (rad).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs = plt.subplots(
        1,
        1 + len(vessels),
        figsize=(4.6 * (1 + len(vessels)), 4.6),
        layout="constrained",
        width_ratios=[1.2] + [1] * len(vessels),
    )
    _frames_panel(axs[0], vessels[0], pose, target)
    for ax, v in zip(axs[1:], vessels):
        _layout_panel(ax, v)
    return fig
