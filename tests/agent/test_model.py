"""Backbones, pytree observations, scaling, extra heads and the tree view."""

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.agent import AgentError, ModelConfig, MuZeroModel, SearchConfig, decode_node, tree_view


@pytest.mark.parametrize(
    "backbone,obs,hidden_shape",
    [
        ("mlp", {"a": jnp.ones((2, 3)), "b": jnp.ones((2, 2, 2))}, (2, 8)),
        ("resnet", jnp.ones((2, 8, 8, 3), jnp.uint8), (2, 8, 8, 8)),
        ("efficientzero", {"rgb": jnp.ones((2, 16, 16, 3))}, (2, 4, 4, 8)),
    ],
)
def test_backbones_shapes_and_scaling(backbone, obs, hidden_shape):
    cfg = ModelConfig(
        num_actions=5,
        backbone=backbone,
        latent_dim=8,
        hidden_sizes=(8,),
        channels=8,
        repr_blocks=1,
        dyn_blocks=1,
        pred_blocks=1,
        head_channels=2,
        head_hidden=8,
        action_channels=2,
        image_key="rgb" if isinstance(obs, dict) and backbone != "mlp" else None,
        value_support=4,
        reward_support=2,
    )
    model = MuZeroModel(cfg)
    params = model.init(jax.random.PRNGKey(0), obs)
    out = model.initial_inference(params, obs)
    assert out.hidden.shape == hidden_shape
    assert out.policy_logits.shape == (2, 5) and out.value.shape == (2,)
    rec = model.recurrent_inference(params, out.hidden, jnp.array([0, 4]))
    assert rec.hidden.shape == hidden_shape and rec.reward_logits.shape == (2, 5)
    for h in (out.hidden, rec.hidden):
        flat = np.asarray(h).reshape(2, -1)
        np.testing.assert_allclose(flat.min(1), 0.0, atol=1e-6)
        np.testing.assert_allclose(flat.max(1), 1.0, atol=1e-4)


def test_conv_backbone_rejects_vectors():
    model = MuZeroModel(ModelConfig(num_actions=2, backbone="resnet"))
    with pytest.raises(AgentError, match="images"):
        model.init(jax.random.PRNGKey(0), jnp.ones((1, 4)))


def test_bad_configs():
    with pytest.raises(AgentError):
        ModelConfig(num_actions=2, backbone="transformer")
    with pytest.raises(AgentError):
        SearchConfig(policy="alphazero")


def test_tree_view_consistency_and_decode_node():
    cfg = ModelConfig(
        num_actions=3,
        latent_dim=8,
        hidden_sizes=(8,),
        value_support=4,
        reward_support=2,
        discount=0.9,
    )
    model = MuZeroModel(
        cfg, SearchConfig(num_simulations=12), heads={"pose": lambda: hk.Linear(3, name="pose")}
    )
    obs = jnp.ones((2, 4))
    params = model.init(jax.random.PRNGKey(0), obs)
    out = model.plan(params, jax.random.PRNGKey(1), obs)
    view = tree_view(out.tree, batch_index=1)
    n = 13
    for field in ("parent", "action", "visits", "value", "q", "prior", "reward", "depth"):
        assert getattr(view, field).shape == (n,)
    assert view.parent[0] == -1 and view.action[0] == -1 and view.depth[0] == 0
    assert view.visits[0] == 13
    for node in range(n):
        kids = view.children(node)
        if len(kids):
            assert view.visits[kids].sum() == view.visits[node] - 1
        if node:
            p = view.parent[node]
            assert 0 <= p < node and view.depth[node] == view.depth[p] + 1
            np.testing.assert_allclose(
                view.q[node], view.reward[node] + 0.9 * view.value[node], rtol=1e-5
            )
    np.testing.assert_allclose(view.visits[1:].sum() >= 12, True)
    np.testing.assert_allclose(
        np.bincount(
            view.action[view.parent == 0], weights=view.visits[view.parent == 0], minlength=3
        ),
        np.asarray(out.tree.children_visits[1, 0]),
    )
    node = int(view.children(0)[0])
    pose = decode_node(model, params, out.tree, node, "pose", batch_index=1)
    expect = model.apply_head(params, "pose", out.tree.embeddings[1, node][None])[0]
    assert pose.shape == (3,)
    np.testing.assert_allclose(pose, expect, rtol=1e-5)
    with pytest.raises(AgentError):
        model.apply_head(params, "map", out.tree.embeddings[1, :1])


def test_adapt_support_fixes_an_auto_bound_and_recompiles():
    import gymnasium as gym

    from lab.agent.actor import Actor, _per_env_plan, make_vector_env
    from lab.agent.support import auto_bound

    model = MuZeroModel(ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,),
                                    support_bound=None), SearchConfig(num_simulations=4))
    assert model.config.support_bound is None and model.config.bound() == auto_bound(1.0, 0.99)
    obs = jnp.ones((2, 4))
    params = model.init(jax.random.PRNGKey(0), obs)
    before = model.value(params, obs)  # compiled with the unit-reward bound
    plan_before = model.plan(params, jax.random.PRNGKey(1), obs).value
    stale_actor_plan = _per_env_plan(model, model.search, model.config)
    assert model.adapt_support(1e3) == auto_bound(1e3, 0.99) == model.config.support_bound
    logits = model.initial_inference(params, obs).value_logits
    expected = model.to_scalar(logits, model.config.value_support)
    np.testing.assert_allclose(model.value(params, obs), expected, rtol=1e-5)
    assert not np.allclose(model.value(params, obs), before)
    assert not np.allclose(model.plan(params, jax.random.PRNGKey(1), obs).value, plan_before)
    envs = make_vector_env(lambda: gym.make("CartPole-v1"), 1)
    try:  # an actor built after the change compiles its own search
        assert Actor(model, envs, seed=0)._plan is not stale_actor_plan
    finally:
        envs.close()
    # a set bound, or the h transform, stays as it is
    fixed = MuZeroModel(ModelConfig(num_actions=2, support_bound=9.0))
    assert fixed.adapt_support(1e3) == 9.0
    h = MuZeroModel(ModelConfig(num_actions=2, value_transform="h", support_bound=None))
    h.adapt_support(1e3)
    assert h.config.support_bound is None
