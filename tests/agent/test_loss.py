"""The MuZero loss falls on a fixed batch; a custom loss with an extra head and targets works."""

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from lab.agent import Learner, MuZeroModel, l2_penalty, muzero_loss_terms, weighted_mean
from lab.agent.model import scale_gradient

from .agent_helpers import fixed_batch, tiny_config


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


def test_consistency_loss_pulls_dynamics_towards_the_encoder(tiny_train):
    import dataclasses

    from lab.agent.loss import consistency_loss

    tiny_model = MuZeroModel(tiny_config())
    batch = _next_obs_batch()
    cfg = dataclasses.replace(tiny_train, consistency_weight=20.0)
    learner = Learner(tiny_model, cfg)
    state = learner.init(jax.random.PRNGKey(0), batch.obs)

    def mse(params):
        return float(jnp.mean(consistency_loss(tiny_model, params,
                                               tiny_model.unroll(params, batch), batch)))

    first = mse(state.params)
    for _ in range(60):
        state, m = learner.update(state, batch)
    assert float(m["consistency_loss"]) >= 0.0 and mse(state.params) < 0.75 * first
    # A squared error sees a change of scale (a cosine would not): same directions, twice the size.
    un = tiny_model.unroll(state.params, batch)
    doubled = un._replace(hidden=un.hidden * 2.0)
    assert not np.allclose(consistency_loss(tiny_model, state.params, un, batch),
                           consistency_loss(tiny_model, state.params, doubled, batch))
    # Without the weight the term is absent and nothing needs next_obs.
    plain = Learner(tiny_model, tiny_train)
    _, m = plain.update(plain.init(jax.random.PRNGKey(0), batch.obs), fixed_batch())
    assert "consistency_loss" not in m
