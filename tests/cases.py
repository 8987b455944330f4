"""What the tests cover: the built-in maps and vessels, and the graph seeds sampled on each map."""

from __future__ import annotations

BUILTIN_MAPS = ("four-obstacles", "pearl-harbor")
BUILTIN_VESSELS = ("fully-actuated", "differential")
GRAPH_SEEDS = (0, 3)
