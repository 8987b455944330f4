"""The built-in scenarios: the paper's settings stay selectable beside the tuned ones."""

from __future__ import annotations

import dataclasses

import pytest

from mpcgraph_lib import scenarios
from mpcgraph_lib.errors import ConfigError
from mpcgraph_lib.graph import GraphOverrides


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


@pytest.mark.parametrize("name", ["fully-actuated", "differential"])
def test_the_graph_seed_is_the_one_the_median_rule_picks(name):
    sc = scenarios.get_scenario(name)
    spread = scenarios.median_graph_seed(sc)
    assert spread.chosen == sc.graph_seed, f"the rule picks seed {spread.chosen}; update {name}'s graph_seed"
    connected = sorted(n for n, r in zip(spread.nodes, spread.route_nodes) if r is not None)
    assert spread.nodes[spread.seeds.index(spread.chosen)] == connected[(len(connected) - 1) // 2]
    assert spread.seeds == tuple(range(scenarios.SEED_CANDIDATES))


def test_scenario_graph_settings_are_typed_overrides_of_the_map():
    sc = scenarios.custom_scenario(
        "four-obstacles", "fully-actuated", (3.0, 3.0, 0.0), (37.0, 37.0), graph={"repair": False}
    )
    assert isinstance(sc.graph, GraphOverrides) and sc.graph.repair is False
    assert sc.graph.as_dict() == {"repair": False}  # the rest stays the map's or the default
    m, cfg = scenarios.graph_config(sc)
    assert cfg.repair is False and cfg.max_side == m.meta["graph_defaults"]["max_side"]
    assert scenarios.get_scenario("fully-actuated").graph == GraphOverrides()
    with pytest.raises(ConfigError, match="graph settings .* got \\{'max_sid': 4\\}"):
        scenarios.custom_scenario(
            "four-obstacles", "fully-actuated", (3.0, 3.0, 0.0), (37.0, 37.0), graph={"max_sid": 4}
        )
