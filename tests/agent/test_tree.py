"""Tree depth: exact on chains and stars, per batch row, ignores nodes never created."""

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import mctx
import numpy as np
import pytest

from lab.agent import SearchConfig, tree_depth, tree_view
from lab.agent.search import run_search
from lab.agent.tree import node_depths


def _search(num_actions: int, sims: int, policy: str = "muzero", max_depth=None, batch=2):
    root = mctx.RootFnOutput(
        prior_logits=jnp.zeros((batch, num_actions)), value=jnp.zeros(batch),
        embedding=jnp.zeros((batch, 1)),
    )

    def recurrent(params, rng, action, embedding):  # a flat model: every node looks alike
        b = action.shape[0]
        return mctx.RecurrentFnOutput(
            reward=jnp.zeros(b), discount=jnp.ones(b),
            prior_logits=jnp.zeros((b, num_actions)), value=jnp.zeros(b),
        ), embedding

    search = SearchConfig(policy=policy, num_simulations=sims, max_depth=max_depth,
                          max_num_considered_actions=num_actions)
    return run_search(None, jax.random.PRNGKey(0), root, recurrent, search,
                      temperature=0.0, dirichlet_fraction=0.0).tree


def test_one_action_gives_a_chain_as_deep_as_the_simulations():
    tree = _search(num_actions=1, sims=6)
    assert tree_depth(tree, 0) == 6
    assert tree_depth(tree, 1) == 6


def test_gumbel_with_as_many_considered_actions_as_simulations_is_a_star():
    tree = _search(num_actions=8, sims=8, policy="gumbel")
    assert tree_depth(tree) == 1


def test_max_depth_caps_the_depth_and_uncreated_nodes_do_not_count():
    tree = _search(num_actions=1, sims=6, max_depth=2)
    assert tree_depth(tree) == 2
    visits = np.asarray(tree.node_visits[0])
    assert (visits[1:] == 0).any()  # slots the search never filled


def test_depth_agrees_with_the_tree_view():
    tree = _search(num_actions=3, sims=20)
    for b in range(2):
        view = tree_view(tree, b)
        assert tree_depth(tree, b) == int(view.depth[view.visits > 0].max())


def test_depth_reads_its_own_batch_row():
    parents = np.array([[-1, 0, 1, 2], [-1, 0, 0, 0]])
    tree = SimpleNamespace(parents=parents, node_visits=np.ones((2, 4), np.int32))
    assert tree_depth(tree, 0) == 3
    assert tree_depth(tree, 1) == 1
    np.testing.assert_array_equal(node_depths(parents[0]), [0, 1, 2, 3])


def test_unvisited_slots_are_ignored():
    tree = SimpleNamespace(parents=np.array([[-1, 0, 1, -1]]),
                           node_visits=np.array([[3, 2, 0, 0]]))
    assert tree_depth(tree) == 1


@pytest.mark.parametrize("bad", [2, -3])
def test_bad_batch_index_raises(bad):
    tree = SimpleNamespace(parents=np.array([[-1, 0]]), node_visits=np.ones((1, 2)))
    with pytest.raises(IndexError):
        tree_depth(tree, bad)


@pytest.mark.parametrize("kw", [dict(num_actions=1, sims=6), dict(num_actions=3, sims=20),
                                dict(num_actions=1, sims=6, max_depth=2),
                                dict(num_actions=8, sims=8, policy="gumbel")])
def test_the_traced_depth_self_play_records_is_tree_depth(kw):
    from lab.agent.tree import traced_depth

    tree = _search(**kw)
    depth = jax.jit(jax.vmap(traced_depth))(tree.parents, tree.node_visits)
    assert [int(d) for d in depth] == [tree_depth(tree, b) for b in range(2)]
