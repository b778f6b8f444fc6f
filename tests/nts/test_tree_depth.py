"""The shipped NTS-10 plans more than one decision ahead with the lab's search; search overrides."""

from __future__ import annotations

import pytest

from lab.nts import make_agent
from lab.nts.checkpoints import load_nts, shipped_checkpoint
from lab.nts.config import PRESETS, SEARCH_FIELDS, ConfigError, make_config, with_search


@pytest.mark.parametrize("which", ["small-preset", "shipped-nts10"])
def test_search_is_the_paper_budget_with_few_considered_actions(which):
    # the shipped NTS-10 acts with its checkpoint's search, the `small` preset's
    cfg = PRESETS["small"] if which == "small-preset" else load_nts(shipped_checkpoint(10))[0]
    search = {k: getattr(cfg, k) for k in SEARCH_FIELDS}
    assert search["num_simulations"] >= 30  # the paper's Table II
    # few considered goals, so sequential halving leaves simulations for depth
    assert search["policy"] == "gumbel" and search["max_considered"] <= 8


@pytest.mark.slow
def test_shipped_agent_tree_has_depth_on_a_fixed_val_decision():
    from lab.env.exploration import ExplorationEnv
    from lab.scenes import split_scene

    agent = make_agent(goals=10, seed=0)  # the checkpoint's own search
    env = ExplorationEnv(scenes=split_scene("val", 0), goals=10, max_steps=1000,
                         **agent.env_kwargs)
    obs, info = env.reset(seed=0)
    agent.reset(obs, info, seed=0)
    decision = agent.act(obs, info)
    env.close()
    assert decision.extras["simulations"] == agent.cfg.num_simulations >= 30
    assert decision.tree.num_nodes == agent.cfg.num_simulations + 1
    assert decision.extras["tree_depth"] >= 2
    assert int(decision.tree.depth[decision.tree.visits > 0].max()) == decision.extras["tree_depth"]


@pytest.mark.slow
def test_shipped_agent_imagines_the_map_growing_down_its_favourite_branch():
    """Walking down the most visited branch (the Tree tab's "Best child"), the decoded
    imagined map covers more explored cells at every depth than at the root."""
    from lab.env.exploration import ExplorationEnv
    from lab.scenes import split_scene

    agent = make_agent(goals=10, seed=0)
    env = ExplorationEnv(scenes=split_scene("val", 3), goals=10, max_steps=1000,
                         **agent.env_kwargs)
    obs, info = env.reset(seed=3)
    agent.reset(obs, info, seed=3)
    for _ in range(3):
        obs, *_, info = env.step(agent.act(obs, info).action)
    tree = agent.act(obs, info).tree
    env.close()
    node, explored = 0, []
    while True:
        explored.append(int((agent.decode(node)["map"][1] > 0.5).sum()))
        kids = list(tree.children(node))
        if not kids:
            break
        node = max(kids, key=lambda c: tree.visits[c])
    assert len(explored) >= 3, explored
    assert min(explored[1:]) > explored[0], explored
    assert explored[-1] > explored[0] * 1.02, explored


def test_with_search_replaces_only_search_settings():
    cfg = make_config("small", num_simulations=16, max_considered=16)
    out = with_search(cfg, {"num_simulations": 40, "max_considered": 2, "policy": "muzero"})
    assert (out.num_simulations, out.max_considered, out.policy) == (40, 2, "muzero")
    assert out.hidden_channels == cfg.hidden_channels and out.goals == cfg.goals
    assert with_search(cfg, None) is cfg and with_search(cfg, {}) is cfg


@pytest.mark.parametrize("bad, match", [
    ({"hidden_channels": 8}, "not search setting"),
    ({"num_simulations": 0}, "num_simulations"),
    ({"max_considered": 0}, "max_considered"),
    ({"policy": "alphazero"}, "policy"),
])
def test_with_search_refuses_bad_settings(bad, match):
    with pytest.raises(ConfigError, match=match):
        with_search(make_config("small"), bad)
