"""The MuZero loss falls on a fixed batch; a custom loss with an extra head and targets works."""

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from .agent_helpers import fixed_batch, tiny_config

from lab.agent import (
    Learner,
    MuZeroModel,
    l2_penalty,
    muzero_loss_terms,
    scale_gradient,
    weighted_mean,
)


def test_scale_gradient():
    g = jax.grad(lambda x: jnp.sum(scale_gradient(x, 0.5) * 3.0))(jnp.ones(2))
    np.testing.assert_allclose(g, [1.5, 1.5])


def test_unroll_shapes(tiny_model):
    batch = fixed_batch()
    params = tiny_model.init(jax.random.PRNGKey(0), batch.obs)
    un = tiny_model.unroll(params, batch)
    assert un.hidden.shape == (16, 4, 8) and un.policy_logits.shape == (16, 4, 3)
    assert un.value_logits.shape == (16, 4, 11) and un.reward_logits.shape == (16, 3, 7)


def test_loss_falls_on_fixed_batch(tiny_model, tiny_train):
    batch = fixed_batch()
    learner = Learner(tiny_model, tiny_train)
    state = learner.init(jax.random.PRNGKey(0), batch.obs)
    losses = []
    for _ in range(60):
        state, m = learner.update(state, batch)
        losses.append(float(m["loss"]))
    assert m["priorities"].shape == (16,)
    assert losses[-1] < 0.6 * losses[0]
    assert int(state.step) == 60


def test_custom_loss_with_extra_head_and_targets(tiny_train):
    model = MuZeroModel(tiny_config(), heads={"pose": lambda: hk.nets.MLP([16, 3], name="pose")})
    batch = fixed_batch(extras=True)
    assert batch.extras["pose_target"].shape == (16, 4, 3)

    def loss_fn(params, b):
        un = model.unroll(params, b)
        terms = muzero_loss_terms(model, un, b, tiny_train)
        err = jnp.sum((un.extras["pose"] - b.extras["pose_target"]) ** 2, -1)  # [B, K+1]
        pose = jnp.sum(err * b.state_mask, 1) / jnp.sum(b.state_mask, 1)
        loss = weighted_mean(terms.total + pose, b) + 1e-4 * l2_penalty(params)
        return loss, {"pose_loss": jnp.mean(pose), "priorities": terms.priorities}

    learner = Learner(model, tiny_train, loss_fn)
    state = learner.init(jax.random.PRNGKey(0), batch.obs)
    first = None
    for _ in range(60):
        state, m = learner.update(state, batch)
        first = first if first is not None else float(m["pose_loss"])
    assert "pose" in {k.split("/")[0].removeprefix("head_") for k in state.params} or any(
        "pose" in k for k in state.params
    )
    assert float(m["pose_loss"]) < 0.7 * first


def _next_obs_batch():
    """16 windows of 4 random episodes, carrying the observations ahead (extras["next_obs"])."""
    from lab.agent import ReplayBuffer

    from .agent_helpers import random_episode

    rng = np.random.default_rng(0)
    buf = ReplayBuffer(3, 3, 3, 0.9, seed=0, next_obs=True)
    for length in (2, 5, 9, 12):
        buf.add(random_episode(rng, length, 3))
    return buf.sample(16)


@pytest.mark.parametrize("projection_dim", [0, 8])
def test_consistency_loss_pulls_dynamics_towards_the_encoder(projection_dim, tiny_train):
    import dataclasses

    from lab.agent import consistency_loss

    tiny_model = MuZeroModel(tiny_config(projection_dim=projection_dim))
    batch = _next_obs_batch()
    cfg = dataclasses.replace(tiny_train, consistency_weight=2.0)
    learner = Learner(tiny_model, cfg)
    state = learner.init(jax.random.PRNGKey(0), batch.obs)
    first = float(jnp.mean(consistency_loss(tiny_model, state.params,
                                            tiny_model.unroll(state.params, batch), batch)))
    for _ in range(60):
        state, m = learner.update(state, batch)
    last = float(jnp.mean(consistency_loss(tiny_model, state.params,
                                           tiny_model.unroll(state.params, batch), batch)))
    assert "consistency_loss" in m and -1.0 <= last < first - 0.05
    # The projector and predictor exist only when asked for, and then the loss trains them.
    proj = {k: v for k, v in state.params.items() if "projection" in k}
    assert bool(proj) == bool(projection_dim)
    if projection_dim:
        grads = jax.grad(lambda p: jnp.mean(consistency_loss(
            tiny_model, p, tiny_model.unroll(p, batch), batch)))(state.params)
        assert any(float(jnp.abs(g).sum()) > 0 for k, v in grads.items() if "predictor" in k
                   for g in jax.tree_util.tree_leaves(v))
    # Without the weight the term is absent and nothing needs next_obs.
    plain = Learner(tiny_model, tiny_train)
    _, m = plain.update(plain.init(jax.random.PRNGKey(0), batch.obs), fixed_batch())
    assert "consistency_loss" not in m


def test_project_without_projection_is_a_clear_error(tiny_model):
    from lab.agent import AgentError

    batch = fixed_batch()
    params = tiny_model.init(jax.random.PRNGKey(0), batch.obs)
    with pytest.raises(AgentError, match="projection_dim"):
        tiny_model.project(params, tiny_model.represent(params, batch.obs))


def test_consistency_mse_falls_and_counts_every_feature(tiny_train):
    import dataclasses

    from lab.agent import AgentError, TrainConfig, consistency_loss

    model = MuZeroModel(tiny_config())
    batch = _next_obs_batch()
    cfg = dataclasses.replace(tiny_train, consistency_weight=20.0, consistency_metric="mse")
    learner = Learner(model, cfg)
    state = learner.init(jax.random.PRNGKey(0), batch.obs)

    def mse(params):
        return float(jnp.mean(consistency_loss(model, params, model.unroll(params, batch), batch,
                                               "mse")))

    first = mse(state.params)
    for _ in range(60):
        state, m = learner.update(state, batch)
    assert float(m["consistency_loss"]) >= 0.0 and mse(state.params) < 0.75 * first
    # Unlike the cosine, it sees a change of scale: the same directions at twice the size.
    un = model.unroll(state.params, batch)
    doubled = un._replace(hidden=un.hidden * 2.0)
    cos = consistency_loss(model, state.params, un, batch)
    assert np.allclose(cos, consistency_loss(model, state.params, doubled, batch), atol=1e-5)
    assert not np.allclose(mse(state.params),
                           float(jnp.mean(consistency_loss(model, state.params, doubled, batch,
                                                           "mse"))))
    with pytest.raises(AgentError, match="consistency_metric"):
        TrainConfig(consistency_metric="l1")
