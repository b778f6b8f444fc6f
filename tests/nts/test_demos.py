"""Frontier demonstrations in replay format (the "demos" warm start)."""

from __future__ import annotations

import numpy as np
import pytest

from lab.agent import ReplayBuffer
from lab.nts.config import make_config
from lab.nts.demos import demo_episodes, demo_policy, return_to_go
from lab.scenes import SMALL_SCENE

from .nts_helpers import TINY


def test_return_to_go_and_policy_target():
    np.testing.assert_allclose(return_to_go(np.array([1.0, 0.0, 2.0]), 0.5),
                               [1.5, 1.0, 2.0, 0.0])
    legal = np.array([True, False, True, True])
    p = demo_policy(1, legal, 0.1)  # an illegal demonstrated goal still gets its mass
    np.testing.assert_allclose(p.sum(), 1.0, rtol=1e-6)
    assert p.argmax() == 1 and p[0] == pytest.approx(0.025) and p[1] == pytest.approx(0.925)
    np.testing.assert_array_equal(demo_policy(2, legal, 0.0), [0, 0, 1, 0])


@pytest.mark.slow
def test_demo_episodes_are_replay_episodes_of_the_frontier_agent():
    cfg = make_config(TINY, frame_size=64)
    eps = demo_episodes(cfg, SMALL_SCENE, episodes=2, seed=3, max_steps=60)
    assert len(eps) == 2
    for ep in eps:
        t, a, s, r = ep.length, cfg.num_actions, cfg.input_size, cfg.map_size
        assert t >= 2 and ep.obs.shape == (t + 1, s, s, cfg.input_channels)
        assert ep.obs.dtype == np.uint8
        assert ep.policies.shape == (t, a) and ep.legal.shape == (t, a)
        np.testing.assert_allclose(ep.policies.sum(-1), 1.0, rtol=1e-5)
        np.testing.assert_array_equal(ep.policies.argmax(-1), ep.actions)
        assert ep.legal[np.arange(t), ep.actions].all()
        np.testing.assert_allclose(ep.values, return_to_go(ep.rewards, cfg.discount), rtol=1e-5)
        assert ep.rewards.sum() > 0  # the frontier agent uncovers area
        assert ep.extras["map"].shape == (t + 1, r, r, 2) and ep.extras["side"].shape == (t + 1,)
        assert ep.truncated and not ep.terminated
    replay = ReplayBuffer(cfg.num_actions, cfg.unroll_steps, cfg.td_steps, cfg.discount, seed=0)
    for ep in eps:
        replay.add(ep)
    batch = replay.sample(cfg.batch_size)
    assert batch.extras["map"].shape == (cfg.batch_size, cfg.unroll_steps + 1, r, r, 2)
