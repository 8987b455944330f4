"""Paper figures: one function per figure (panel), each returning a matplotlib Figure.

Every map panel is drawn in the map's local metric frame (x east, y north, in m) with
equal aspect.  The building blocks :func:`draw_map` and :func:`draw_rects` draw into a
given :class:`~matplotlib.axes.Axes`, so panels compose; the ``fig*`` functions return a
new :class:`~matplotlib.figure.Figure` (created with :mod:`matplotlib.pyplot`, so
``plt.show()`` works in a script and notebooks display it inline).

One module per family, everything re-exported here (``plotting.fig_route(...)``):

``style``       colour constants, :func:`savefig`
``frames``      Fig. 1: frames and thruster layouts
``maps``        :func:`draw_map`, :func:`draw_rects`, Fig. 9(a)
``panels``      shared parts of the map panels: route context, start and goal, legend, inset
``graphs``      node generation, edge cost, graph, route, node counts
``runs``        one closed-loop run: trajectory, forces, speeds
``terminal``    terminal region and decay (notebook 03)
``montecarlo``  Monte Carlo studies: Fig. 8 and Fig. 10, robustness curves

==============================  ===============================================================
function                        paper figure
==============================  ===============================================================
:func:`fig01_frames`           Fig. 1: inertial, body and target frames; thruster layouts
:func:`fig02_node_generation`   Fig. 2 (a)-(c): arena, square seed node, expansion 1 and 2
:func:`fig03_edge_cost`         Fig. 3: overlap, centres, ref and the terms of eq. (14)
:func:`fig_graph`               Fig. 7(a), Fig. 9(b): all nodes of the graph
:func:`fig_route`               Fig. 7(b), Fig. 9(c): route nodes, goal square, refs, frames
:func:`fig09a_map`              Fig. 9(a): the Pearl Harbor map (stands in for the satellite view)
:func:`fig_node_counts`         node counts over sampler seeds beside the paper's 114 / 255
:func:`fig_trajectory`          Fig. 7(c), Fig. 9(d): trajectory, reference points, +x_t arrows
:func:`fig_forces`              Fig. 7(d), Fig. 9(e): thruster forces with their bounds
:func:`fig_speeds`              Fig. 7(e), Fig. 9(f): surge speed and yaw rate with their bounds
:func:`fig_terminal_region`     terminal region Omega_alpha (eq. 10) and condition (12)
:func:`fig_terminal_decay`      x^T P x and inputs under u = K x from the boundary of Omega_alpha
:func:`fig_mc_trajectories`     Fig. 8(a) / Fig. 10(a): successful runs, failures' end points
:func:`fig_noisy_vs_nominal`    Fig. 8(b) / Fig. 10(b): one noisy run vs the nominal run
:func:`fig_forces_cmd_applied`  Fig. 8(c) / Fig. 10(c): commanded vs applied forces, saturation
:func:`fig_success_vs_snr`      robustness curves: success rate vs SNR (notebook 08)
==============================  ===============================================================

The paper's own numbers appear only as the named constants :data:`PAPER_NODE_COUNTS`,
:data:`PAPER_ROUTE_NODES`, :data:`PAPER_MPC_CPU_S` and :data:`PAPER_SUCCESS`; every other
number drawn is computed from the inputs.
"""

from . import frames, graphs, maps, montecarlo, panels, runs, style, terminal
from .frames import *  # noqa: F403
from .graphs import *  # noqa: F403
from .maps import *  # noqa: F403
from .montecarlo import *  # noqa: F403
from .panels import *  # noqa: F403
from .runs import *  # noqa: F403
from .style import *  # noqa: F403
from .terminal import *  # noqa: F403

__all__ = [
    *style.__all__,
    *maps.__all__,
    *frames.__all__,
    *panels.__all__,
    *graphs.__all__,
    *runs.__all__,
    *terminal.__all__,
    *montecarlo.__all__,
]
