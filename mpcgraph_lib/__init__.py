"""mpcgraph: MPC-Graph motion planning and control of unmanned surface vehicles.

Topic modules (import them directly):

``vessels``    Fossen 3-DOF model and vessel files
``maps``       GeoJSON maps, validation, free-space queries
``graph``      the sparse neighborhood graph of rectangles (eqs. 13, 14)
``policy``     goal square, Dijkstra policy, route, target frames
``terminal``   LQR terminal cost and region (Chen–Allgöwer)
``ocp``        the NMPC problem: settings and transcription
``mpc``        the per-rectangle NMPC solver (CasADi)
``riccati``    the ``rti-riccati`` step in C (linearisation and a Riccati QP solver)
``codegen``    C code compiled once and cached
``simulate``   the closed loop, noise, recovery, outcome
``study``      the analysis of a Monte Carlo study (notebooks 05, 07)
``scenarios``  the paper's two scenarios
``reproduce``  the notebook suite
"""

__version__ = "0.1.0"
