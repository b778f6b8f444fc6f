"""The actor's hooks: obs_fn, targets_fn (extra per-step targets) and mask_fn (valid actions)."""

import gymnasium as gym
import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.agent import (
    Actor,
    Learner,
    ModelConfig,
    MuZeroModel,
    ReplayBuffer,
    SearchConfig,
    TrainConfig,
    fit,
    l2_penalty,
    muzero_loss_terms,
    weighted_mean,
)
from lab.agent.actor import make_vector_env


class Corridor(gym.Env):
    """Walk on 0..5; actions 0 left, 1 right, 2 stay (never valid). Truncated after 7 steps,
    terminated at cell 5. info: the position (an extra target) and the valid actions."""

    observation_space = gym.spaces.Dict({"x": gym.spaces.Box(0, 5, (1,), np.float32)})
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = int(self.np_random.integers(0, 3)), 0
        return self._obs(), self._info()

    def step(self, action):
        assert action != 2, "an invalid action reached the env"
        self.x = max(0, self.x + (1 if action == 1 else -1))
        self.t += 1
        return self._obs(), 1.0 * (self.x == 5), self.x == 5, self.t >= 7, self._info()

    def _obs(self):
        return {"x": np.array([self.x], np.float32)}

    def _info(self):
        return {"pos": float(self.x), "valid": np.array([self.x > 0, True, False])}


def _model():
    return MuZeroModel(
        ModelConfig(
            num_actions=3,
            latent_dim=8,
            hidden_sizes=(8,),
            value_support=3,
            reward_support=2,
            discount=0.9,
        ),
        SearchConfig(num_simulations=4),
        heads={"pos": lambda: hk.Linear(1, name="pos")},
    )


def _hooks():
    return dict(
        obs_fn=lambda o: {"x": o["x"] / 5.0},
        targets_fn=lambda info: {"pos": np.array([info["pos"]], np.float32)},
        mask_fn=lambda info: info["valid"],
    )


@pytest.mark.slow
def test_actor_records_targets_masks_and_bootstraps():
    model = _model()
    envs = make_vector_env(Corridor, 2)
    params = model.init(jax.random.PRNGKey(0), {"x": jnp.zeros((1, 1))})
    actor = Actor(model, envs, seed=3, **_hooks())
    episodes, rng = [], jax.random.PRNGKey(0)
    while len(episodes) < 6:
        rng, key = jax.random.split(rng)
        episodes += actor.step(params, key)
    for ep in episodes:
        t = ep.length
        pos = ep.extras["pos"][:, 0]
        assert pos.shape == (t + 1,)
        np.testing.assert_allclose(ep.obs["x"][:, 0] * 5.0, pos)  # targets aligned with obs
        assert ep.legal.shape == (t, 3) and not ep.legal[:, 2].any()
        np.testing.assert_array_equal(ep.legal[:, 0], pos[:-1] > 0)
        assert ep.legal[np.arange(t), ep.actions].all()  # the search respected the masks
        assert ep.terminated != ep.truncated
        if ep.terminated:
            assert ep.values[-1] == 0.0
        else:
            assert t == 7
    envs.close()
    buf = ReplayBuffer(3, 2, 2, 0.9)
    for ep in episodes:
        buf.add(ep)
    batch = buf.sample(8)
    assert batch.extras["pos"].shape == (8, 3, 1) and batch.obs["x"].shape == (8, 1)


@pytest.mark.slow
def test_fit_with_hooks_and_custom_loss():
    model = _model()
    cfg = TrainConfig(
        unroll_steps=2,
        td_steps=2,
        batch_size=8,
        num_envs=2,
        replay_ratio=0.5,
        warmup_env_steps=10,
        max_env_steps=80,
        eval_every=80,
        eval_episodes=2,
        log_every=20,
    )

    def loss_fn(params, b):
        un = model.unroll(params, b)
        terms = muzero_loss_terms(model, un, b, cfg)
        err = jnp.sum((un.extras["pos"] - b.extras["pos"]) ** 2, -1) * b.state_mask
        loss = weighted_mean(terms.total + err.sum(1), b) + 1e-4 * l2_penalty(params)
        return loss, {"pos_loss": jnp.mean(err), "priorities": terms.priorities}

    records = []
    r = fit(
        model,
        Corridor,
        cfg,
        learner=Learner(model, cfg, loss_fn),
        progress=False,
        on_metrics=records.append,
        **_hooks(),
    )
    assert r.env_steps == 80 and r.updates > 0 and len(r.history) == 1
    assert any("pos_loss" in rec for rec in records)


def _cartpole_episodes(asynchronous: bool) -> list:
    model = MuZeroModel(
        ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,), value_support=3,
                    reward_support=2),
        SearchConfig(num_simulations=4),
    )
    params = model.init(jax.random.PRNGKey(0), jnp.zeros((1, 4)))
    envs = make_vector_env(lambda: gym.make("CartPole-v1", max_episode_steps=30), 2, asynchronous)
    actor = Actor(model, envs, seed=5)
    episodes, rng = [], jax.random.PRNGKey(1)
    while len(episodes) < 3:
        rng, key = jax.random.split(rng)
        episodes += actor.step(params, key)
    envs.close()
    return episodes[:3]


@pytest.mark.slow
def test_async_vector_envs_act_like_sync_ones():
    sync, asyn = _cartpole_episodes(False), _cartpole_episodes(True)
    for a, b in zip(sync, asyn):
        np.testing.assert_array_equal(a.actions, b.actions)
        np.testing.assert_allclose(a.obs, b.obs)
        assert (a.terminated, a.truncated) == (b.terminated, b.truncated)


def _episodes_by_env(envs_per_actor: list[int], rounds: int) -> dict[int, list]:
    """Run actors over CartPole whose env ids together are 0..N-1, same seed and keys."""
    model = MuZeroModel(
        ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,), value_support=3,
                    reward_support=2),
        SearchConfig(policy="gumbel", num_simulations=4, max_num_considered_actions=2),
    )
    params = model.init(jax.random.PRNGKey(0), jnp.zeros((1, 4)))
    out: dict[int, list] = {}
    offset = 0
    for n in envs_per_actor:
        envs = make_vector_env(lambda: gym.make("CartPole-v1", max_episode_steps=12), n)
        actor = Actor(model, envs, seed=7, env_offset=offset)
        rng = jax.random.PRNGKey(3)
        for _ in range(rounds):
            rng, key = jax.random.split(rng)
            episodes = actor.step(params, key, temperature=1.0)
            for end, ep in zip(actor.finished, episodes):
                out.setdefault(offset + end.env, []).append(ep)
        envs.close()
        offset += n
    return out


@pytest.mark.slow
def test_batched_actor_gives_the_episodes_of_single_actors():
    batched = _episodes_by_env([3], rounds=30)
    single = _episodes_by_env([1, 1, 1], rounds=30)
    assert sorted(batched) == sorted(single) == [0, 1, 2]
    for env in range(3):
        assert len(batched[env]) == len(single[env]) >= 2
        for a, b in zip(batched[env], single[env]):
            np.testing.assert_array_equal(a.actions, b.actions)
            np.testing.assert_allclose(a.obs, b.obs)
            np.testing.assert_allclose(a.policies, b.policies, atol=1e-5)
            np.testing.assert_allclose(a.values, b.values, atol=1e-5)
    # and the envs differ from each other (distinct seed streams)
    assert not np.array_equal(batched[0][0].obs[0], batched[1][0].obs[0])


def _rollouts(overlap: bool, params_seq, keys) -> list:
    """Rollouts of a LocalActing over 2 CartPole envs: publish params_seq[i], collect keys[i]."""
    from lab.agent.actor import LocalActing

    model = MuZeroModel(
        ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,), value_support=3,
                    reward_support=2),
        SearchConfig(num_simulations=4),
    )
    envs = make_vector_env(lambda: gym.make("CartPole-v1", max_episode_steps=12), 2)
    acting = LocalActing(Actor(model, envs, seed=7), overlap=overlap)
    out = []
    try:
        for i, (p, k) in enumerate(zip(params_seq, keys)):
            acting.publish(p, i)
            r = acting.collect(k, 1.0)
            out.append([(ep.actions.copy(), ep.obs.copy()) for ep in r.episodes])
    finally:
        acting.close()
    return out


@pytest.mark.slow
def test_overlapped_local_acting_is_the_plain_one_a_round_late():
    model = MuZeroModel(
        ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,), value_support=3,
                    reward_support=2),
        SearchConfig(num_simulations=4),
    )
    a = model.init(jax.random.PRNGKey(0), jnp.zeros((1, 4)))
    b = model.init(jax.random.PRNGKey(1), jnp.zeros((1, 4)))
    keys = list(jax.random.split(jax.random.PRNGKey(3), 24))
    params = [a] * 12 + [b] * 12
    got = _rollouts(True, params, keys)
    # the first round runs at once (key folded); each later round ran in the background with
    # the key and the parameters of the call before
    want = _rollouts(False, [a] + params[:-1], [jax.random.fold_in(keys[0], 1)] + keys[:-1])
    assert sum(len(r) for r in got) >= 3  # episodes finished along the way
    for g, w in zip(got, want):
        assert len(g) == len(w)
        for (ga, go), (wa, wo) in zip(g, w):
            np.testing.assert_array_equal(ga, wa)
            np.testing.assert_allclose(go, wo)
    # and the lag matters: without it the rounds after the switch differ
    plain = _rollouts(False, params, keys)
    assert any(len(g) != len(p) or any(not np.array_equal(x[0], y[0]) for x, y in zip(g, p))
               for g, p in zip(got, plain))
