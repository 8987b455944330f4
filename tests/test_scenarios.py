"""The built-in scenarios: the paper's settings stay selectable beside the tuned ones."""

from __future__ import annotations

import dataclasses

import pytest

from mpcgraph_lib import scenarios
from mpcgraph_lib.errors import ConfigError


def test_the_paper_margin_variant_differs_from_the_differential_scenario_only_in_the_margin():
    ours, paper = scenarios.get_scenario("differential"), scenarios.get_scenario("differential-paper")
    fa = scenarios.get_scenario("fully-actuated")
    assert paper.mpc.margin[0] == fa.mpc.margin[0] < ours.mpc.margin[0]  # 2 cm against the tuned 0.4 m
    assert paper.mpc.margin[1:] == ours.mpc.margin[1:]
    same = {"name", "description", "mpc"}
    for f in dataclasses.fields(scenarios.Scenario):
        if f.name not in same:
            assert getattr(paper, f.name) == getattr(ours, f.name), f.name
    assert dataclasses.replace(paper.mpc, margin=ours.mpc.margin) == ours.mpc
    assert paper.name == "differential-paper"


def test_an_unknown_scenario_names_the_choices():
    with pytest.raises(ConfigError, match="unknown scenario 'nope' .*differential-paper"):
        scenarios.get_scenario("nope")
