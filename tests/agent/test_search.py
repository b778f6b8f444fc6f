"""Search: a bandit picks its best arm (both policies), masks hold, children read new states."""

import haiku as hk
import jax
import jax.numpy as jnp
import mctx
import numpy as np
import pytest

from lab.agent import ModelConfig, MuZeroModel, SearchConfig
from lab.agent.search import run_search
from lab.agent.support import scalar_to_support

ARMS = jnp.array([0.1, 0.9, 0.3, 0.5])


def _bandit_recurrent_fn(params, rng, action, embedding):
    del params, rng
    b = action.shape[0]
    reward = ARMS[action]
    return mctx.RecurrentFnOutput(
        reward=reward, discount=jnp.zeros(b), prior_logits=jnp.zeros((b, 4)), value=jnp.zeros(b)
    ), embedding


@pytest.mark.parametrize("policy", ["muzero", "gumbel"])
def test_bandit_best_arm(policy):
    root = mctx.RootFnOutput(
        prior_logits=jnp.zeros((2, 4)), value=jnp.zeros(2), embedding=jnp.zeros((2, 1))
    )
    out = run_search(
        None,
        jax.random.PRNGKey(0),
        root,
        _bandit_recurrent_fn,
        SearchConfig(policy=policy, num_simulations=32),
        temperature=0.0,
        dirichlet_fraction=0.0,
    )
    np.testing.assert_array_equal(np.asarray(out.action), [1, 1])
    assert int(np.argmax(out.weights[0])) == 1


class _ValueFromState(hk.Module):
    """prediction: uniform policy; the value is <hidden, ARMS> encoded on the support."""

    def __call__(self, h):
        v = h @ ARMS * 10.0
        return jnp.zeros((h.shape[0], 4)), jnp.log(scalar_to_support(v, 5) + 1e-9)


class _OneHotDynamics(hk.Module):
    """dynamics: the next hidden state is one_hot(action); reward 0."""

    def __call__(self, h, action):
        return jax.nn.one_hot(action, 4), jnp.log(
            scalar_to_support(jnp.zeros(h.shape[0]), 3) + 1e-9
        )


class _Zeros(hk.Module):
    def __call__(self, obs):
        return jnp.zeros((obs.shape[0], 4)) + hk.get_parameter("unused", (), init=jnp.zeros)


def _state_bandit(policy: str) -> MuZeroModel:
    cfg = ModelConfig(
        num_actions=4, value_transform="h", value_support=5, reward_support=3, discount=1.0
    )
    return MuZeroModel(
        cfg,
        SearchConfig(policy=policy, num_simulations=16),
        representation=_Zeros,
        prediction=_ValueFromState,
        dynamics=_OneHotDynamics,
    )


@pytest.mark.parametrize("policy", ["muzero", "gumbel"])
def test_children_predict_from_the_new_hidden_state(policy):
    """muax #10: prediction read the parent's embedding, so every child looked like the root
    and this bandit (values only in the child states) could not be solved."""
    model = _state_bandit(policy)
    obs = jnp.zeros((1, 2))
    params = model.init(jax.random.PRNGKey(0), obs)
    out = model.plan(params, jax.random.PRNGKey(1), obs, temperature=0.0, dirichlet_fraction=0.0)
    assert int(out.action[0]) == 1
    child = np.asarray(out.tree.children_index[0, 0])  # [A] node index of each root child
    visited = child >= 0
    raw = np.asarray(out.tree.raw_values[0])[child[visited]]  # each child's own prediction
    np.testing.assert_allclose(raw, (np.asarray(ARMS) * 10)[visited], atol=0.05)


def test_recurrent_inference_uses_next_state(tiny_model):
    obs = jnp.ones((2, 4))
    params = tiny_model.init(jax.random.PRNGKey(0), obs)
    # heads start at zero (every state predicts the same): perturb them to tell states apart
    leaves, tree = jax.tree_util.tree_flatten(params)
    keys = jax.random.split(jax.random.PRNGKey(3), len(leaves))
    params = jax.tree_util.tree_unflatten(
        tree, [x + 0.3 * jax.random.normal(k, x.shape) for x, k in zip(leaves, keys)])
    h = tiny_model.initial_inference(params, obs).hidden
    a = jnp.array([0, 2])
    out = tiny_model.recurrent_inference(params, h, a)
    nxt, _ = tiny_model.dynamics(params, h, a)
    expect_logits, _ = tiny_model.predict(params, nxt)
    np.testing.assert_allclose(out.policy_logits, expect_logits, rtol=1e-5)
    parent_logits, _ = tiny_model.predict(params, h)
    assert not np.allclose(out.policy_logits, parent_logits)


@pytest.mark.parametrize("policy", ["muzero", "gumbel"])
def test_invalid_actions_never_chosen(policy):
    root = mctx.RootFnOutput(
        prior_logits=jnp.zeros((3, 4)), value=jnp.zeros(3), embedding=jnp.zeros((3, 1))
    )
    invalid = np.zeros((3, 4), bool)
    invalid[:, 1] = True  # the best arm is forbidden
    invalid[2, 3] = True
    search = SearchConfig(policy=policy, num_simulations=32)
    fn = jax.jit(
        lambda rng, t, d: run_search(
            None, rng, root, _bandit_recurrent_fn, search, jnp.asarray(invalid), t, d
        )
    )
    for seed in range(3):
        out = fn(jax.random.PRNGKey(seed), 1.0, 0.25)
        assert not invalid[np.arange(3), np.asarray(out.action)].any()
        np.testing.assert_allclose(np.asarray(out.weights)[invalid], 0.0, atol=1e-6)
    greedy = fn(jax.random.PRNGKey(0), 0.0, 0.0)
    np.testing.assert_array_equal(np.asarray(greedy.action), [3, 3, 2])


def test_a_prior_bias_moves_the_root_and_only_the_root():
    """plan(prior_bias=...): the bias enters the root's prior logits (with one simulation and
    one considered arm, the prior alone decides); the children keep the model's own priors."""
    model = _state_bandit("gumbel")
    obs = jnp.zeros((1, 2))
    params = model.init(jax.random.PRNGKey(0), obs)
    one = SearchConfig(policy="gumbel", num_simulations=1, max_num_considered_actions=1)
    plain = model.plan(params, jax.random.PRNGKey(1), obs, temperature=0.0, search=one)
    bias = np.zeros((1, 4), np.float32)
    bias[0, 2] = 50.0  # arm 2 is not the best arm: only the bias can pick it
    biased = model.plan(params, jax.random.PRNGKey(1), obs, temperature=0.0, search=one,
                        prior_bias=bias)
    assert int(biased.action[0]) == 2 != int(plain.action[0])
    root = np.asarray(biased.tree.children_prior_logits[0, 0])
    below = np.asarray(biased.tree.children_prior_logits[0, 1])
    np.testing.assert_allclose(root - np.asarray(plain.tree.children_prior_logits[0, 0]),
                               bias[0], atol=1e-5)
    np.testing.assert_allclose(below, 0.0, atol=1e-6)  # the uniform prediction, unbiased
    full = model.plan(params, jax.random.PRNGKey(1), obs, temperature=0.0, prior_bias=bias)
    assert int(full.action[0]) == 2  # 16 simulations: a strong prior still steers the choice
