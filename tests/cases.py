"""What the tests cover: the built-in maps and vessels, and the graph seeds sampled on each map."""

from __future__ import annotations

BUILTIN_MAPS = ("four-obstacles", "pearl-harbor")
BUILTIN_VESSELS = ("fully-actuated", "differential")
GRAPH_SEEDS = (0, 3)

#: Scenario fields added after the first study identity form (issue 23), with the value every
#: study had before each existed: ``montecarlo`` leaves them out of the identity at that value.
#: A new field goes here, so that every test of the old forms knows it.
ADDED_LATER = {"footprint": "centre", "sea": None, "tracking": None, "estimate": "none", "observer_tau": 1.0}


def repr_before_added_fields(sc) -> str:
    """``repr(sc)`` as the code before those fields wrote it (the fields at their old values left out)."""
    text = repr(sc)
    for name, value in ADDED_LATER.items():
        if getattr(sc, name) == value:
            text = text.replace(f"{name}={value!r}, ", "")
    if sc.estimate == "none":  # the observer's time constant acts on nothing without the observer
        text = text.replace(f"observer_tau={sc.observer_tau!r}, ", "")
    return text
