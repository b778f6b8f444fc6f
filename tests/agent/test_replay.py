import numpy as np
import pytest

from lab.agent import AgentError, Episode, ReplayBuffer
from lab.agent.replay import importance_weights, n_step_targets

from .agent_helpers import random_episode


def test_n_step_targets_by_hand_termination():
    r = np.array([1.0, 2.0, 3.0])
    v = np.array([10.0, 20.0, 30.0, 0.0])  # terminated: values[T] = 0
    z = n_step_targets(r, v, 0.5, 2, horizon=6)
    expect = [1 + 0.5 * 2 + 0.25 * 30, 2 + 0.5 * 3 + 0.0, 3 + 0.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(z, expect, rtol=1e-6)


def test_n_step_targets_by_hand_truncation_bootstraps():
    r = np.array([1.0, 2.0, 3.0])
    v = np.array([10.0, 20.0, 30.0, 40.0])  # truncated: values[T] = value of the final obs
    z = n_step_targets(r, v, 0.5, 2, horizon=5)
    expect = [1 + 1 + 0.25 * 30, 2 + 1.5 + 0.25 * 40, 3 + 0.5 * 40, 40.0, 40.0]
    np.testing.assert_allclose(z, expect, rtol=1e-6)


def _episode(terminated: bool) -> Episode:
    return Episode(
        obs=np.arange(4, dtype=np.float32)[:, None],
        actions=np.array([0, 1, 0]),
        rewards=np.array([1.0, 2.0, 3.0], np.float32),
        policies=np.full((3, 2), 0.5, np.float32),
        values=np.array([10.0, 20.0, 30.0, 40.0], np.float32),
        extras={"t": np.arange(4, dtype=np.float32)[:, None] * np.ones((4, 2))},
        terminated=terminated,
        truncated=not terminated,
    )


@pytest.mark.parametrize("terminated", [True, False])
def test_windows_past_the_end_are_absorbing(terminated):
    buf = ReplayBuffer(2, unroll_steps=4, td_steps=2, discount=0.5, seed=0)
    buf.add(_episode(terminated))
    batch = buf.sample(64)
    assert batch.actions.shape == (64, 4) and batch.values.shape == (64, 5)
    assert batch.policies.shape == (64, 5, 2) and batch.extras["t"].shape == (64, 5, 2)
    starts = batch.index[:, 1]
    assert set(starts.tolist()) == {0, 1, 2}  # any start, the last steps included
    tail = 0.0 if terminated else 40.0
    for b, t in enumerate(starts):
        j = np.arange(t, t + 5)
        np.testing.assert_array_equal(batch.step_mask[b], j < 3)
        np.testing.assert_array_equal(batch.state_mask[b], j <= 3)
        np.testing.assert_array_equal(batch.rewards[b][j[:4] >= 3], 0.0)
        np.testing.assert_allclose(batch.values[b][j >= 3], tail)
        np.testing.assert_allclose(batch.policies[b][j >= 3], 0.5)
        np.testing.assert_allclose(batch.extras["t"][b, :, 0], np.minimum(j, 3))  # aligned
        assert batch.obs[b, 0] == t


def test_short_episodes_kept_and_shapes_fixed():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(3, unroll_steps=5, td_steps=3, discount=0.9, seed=1)
    buf.add(random_episode(rng, 1, 3))
    buf.add(random_episode(rng, 2, 3, terminated=False))
    batch = buf.sample(8)
    assert batch.actions.shape == (8, 5) and batch.legal.shape == (8, 6, 3)
    assert batch.obs.shape == (8, 4) and batch.legal.all()


def test_priorities_and_importance_weights():
    probs = np.array([0.5, 0.25, 0.25])
    w = importance_weights(probs, total=4, beta=1.0)
    np.testing.assert_allclose(w, [0.5, 1.0, 1.0])  # (N P)^-1 / max
    buf = ReplayBuffer(2, unroll_steps=1, td_steps=1, discount=1.0, alpha=1.0, seed=0)
    ep = Episode(
        obs=np.zeros((3, 1), np.float32),
        actions=np.array([0, 0]),
        rewards=np.array([1.0, 1.0], np.float32),
        policies=np.full((2, 2), 0.5),
        values=np.array([2.0, 1.0, 0.0], np.float32),
        terminated=True,
    )
    uid = buf.add(ep)
    # z = [1 + 1, 1 + 0]; |v - z| = [0, 0]: priorities only the epsilon.
    buf.update_priorities(np.array([[uid, 0], [uid, 1]]), np.array([3.0, 1.0]))
    batch = buf.sample(4000)
    share = np.mean(batch.index[:, 1] == 0)
    assert 0.72 < share < 0.78  # P = 3/4
    w0 = batch.weights[batch.index[:, 1] == 0][0]
    w1 = batch.weights[batch.index[:, 1] == 1][0]
    np.testing.assert_allclose(w0 / w1, (0.75 / 0.25) ** -1, rtol=1e-5)


def test_reanalysis_recomputes_bootstrap_values():
    buf = ReplayBuffer(2, unroll_steps=1, td_steps=1, discount=0.5, seed=0)
    buf.add(_episode(terminated=True))
    batch = buf.sample(
        16, value_fn=lambda obs: np.full(obs.shape[0], 100.0), reanalyse_fraction=1.0
    )
    for b, t in enumerate(batch.index[:, 1]):
        z = [1 + 50, 2 + 50, 3 + 0, 0]  # the terminal bootstrap stays 0
        np.testing.assert_allclose(batch.values[b], [z[t], z[t + 1]])


def test_reanalysis_slots_go_to_distinct_positions_that_exist():
    """R x (K+1) slots, none spent on a clipped or repeated bootstrap position; the windows
    outside the first R then get fresh values too, and the value_fn shape never changes."""
    buf = ReplayBuffer(2, unroll_steps=2, td_steps=2, discount=1.0, seed=0)
    n = 6
    ep = Episode(obs=np.arange(n + 1, dtype=np.float32)[:, None], actions=np.zeros(n, int),
                 rewards=np.zeros(n, np.float32), policies=np.full((n, 2), 0.5, np.float32),
                 values=np.zeros(n + 1, np.float32), terminated=True)
    buf.add(ep)
    calls = []

    def value_fn(obs):
        calls.append(obs[:, 0].astype(int))
        return obs[:, 0] + 100.0  # value of observation i: 100 + i

    batch = buf.sample_many(2, 8, value_fn=value_fn, reanalyse_fraction=0.25)
    slots = 2 * 2 * 3  # R = 2 windows per batch x 2 batches x (K + 1)
    (seen,) = calls
    assert seen.shape == (slots,)
    exist = np.arange(2, n)  # bootstrap positions 2..5; 6 = T is the terminal 0
    distinct = np.unique(seen)
    assert set(distinct) <= set(exist)
    assert set(distinct) == set(exist)  # 4 positions exist, so all are refreshed ...
    assert np.all(np.isin(seen[len(distinct):], seen[:1]))  # ... and the rest repeat the first
    for b, t in enumerate(batch.index.reshape(-1, 2)[:, 1]):
        for j in range(3):
            i = min(t + j + 2, n)
            expect = 0.0 if i == n else 100.0 + i
            assert batch.values.reshape(-1, 3)[b, j] == expect


def test_bad_episode_rejected():
    buf = ReplayBuffer(2, 1, 1, 1.0)
    ep = _episode(True)
    ep.values = ep.values[:2]
    with pytest.raises(AgentError):
        buf.add(ep)
    with pytest.raises(AgentError):
        ReplayBuffer(2, 1, 1, 1.0).sample(4)


def test_capacity_evicts_oldest():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(3, 2, 2, 0.9, capacity=20)
    for _ in range(5):
        buf.add(random_episode(rng, 8, 3))
    assert buf.num_steps <= 20 and buf.num_episodes == 2


def test_next_obs_are_the_observations_ahead_clipped_at_the_end():
    rng = np.random.default_rng(5)
    buf = ReplayBuffer(2, unroll_steps=3, td_steps=2, discount=0.9, seed=0, next_obs=True)
    eps = {buf.add(random_episode(rng, n, 2)): n for n in (1, 4, 7)}
    batch = buf.sample(64)
    assert batch.extras["next_obs"].shape == (64, 3, 4)
    for b, (uid, t) in enumerate(batch.index):
        obs = buf._store[int(uid)].episode.obs
        ahead = np.minimum(np.arange(t + 1, t + 4), eps[int(uid)])
        np.testing.assert_array_equal(batch.extras["next_obs"][b], obs[ahead])
    plain = ReplayBuffer(2, 3, 2, 0.9, seed=0)
    plain.add(random_episode(rng, 4, 2))
    assert "next_obs" not in plain.sample(4).extras
