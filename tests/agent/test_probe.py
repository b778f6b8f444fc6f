"""The random probe: the largest reward and whether a task's returns are flat."""

import gymnasium as gym
import numpy as np

from lab.agent.probe import RandomProbe, random_probe


class _Timeout(gym.Env):
    """-1 a step, cut at 10 steps: every random episode returns -10 (Acrobot's shape)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.full(1, self.t / 10, np.float32), -1.0, False, self.t >= 10, {}


class _Goal(_Timeout):
    """The same, but action 1 at step 3 reaches a goal worth 0: random play finds it."""

    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        if self.t == 3 and action == 1:
            return obs, 0.0, True, False, info
        return obs, r, term, trunc, info


def test_a_timeout_task_is_flat_and_cartpole_is_not():
    timeout = random_probe(_Timeout, steps=100)
    assert timeout.flat and timeout.returns == (-10.0,) * 10 and timeout.scale == 1.0
    cartpole = random_probe(lambda: gym.make("CartPole-v1"), steps=300)
    assert cartpole.constant_reward and len(set(cartpole.returns)) > 1 and not cartpole.flat


def test_a_reward_or_return_that_differs_is_not_flat():
    goal = random_probe(_Goal, steps=200, seed=1)
    assert not goal.flat and not goal.constant_reward
    # equal rewards but unequal returns, and no finished episode at all
    assert not RandomProbe(1.0, (-10.0, -9.0), True).flat
    assert RandomProbe(1.0, (), True).flat and RandomProbe(1.0, (-5.0,), True).flat
    assert not RandomProbe(1.0, (), False).flat


class _Endless(_Timeout):
    """+1 a step and no end of its own: the probe cuts it as fit does."""

    def step(self, action):
        obs, _, term, _, info = super().step(action)
        return obs, 1.0, term, False, info


def test_the_probe_cuts_endless_episodes_at_fits_cap():
    assert random_probe(_Endless, steps=30, max_episode_steps=7).returns == (7.0,) * 4
    assert random_probe(_Endless, steps=30, max_episode_steps=0).returns == ()


class _ActionReward(gym.Env):
    """Reward 10 x action; info["legal"] allows actions 0 and 1 only."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Discrete(3)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {"legal": np.array([True, True, False])}

    def step(self, action):
        info = {"legal": np.array([True, True, False])}
        return np.zeros(1, np.float32), 10.0 * action, False, False, info


def test_the_scale_is_the_largest_reward_of_random_legal_actions():
    assert random_probe(_ActionReward, steps=50).scale == 20.0
    assert random_probe(_ActionReward, steps=50, mask_fn=lambda info: info["legal"]).scale == 10.0
    assert random_probe(lambda: gym.make("CartPole-v1"), steps=50).scale == 1.0
