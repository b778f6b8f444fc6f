"""Envs that never end on their own get a cap; envs with a time limit keep theirs."""

import gymnasium as gym
import numpy as np
import pytest

import lab.agent.episode_cap as episode_cap_mod
from lab.agent import AgentError, ModelConfig, MuZeroModel, SearchConfig, TrainConfig, evaluate, fit
from lab.agent.episode_cap import DEFAULT_EPISODE_CAP, episode_cap


class Endless(gym.Env):
    """Reward 1 a step, never terminates; fails loudly (rather than hangs) past 200 steps."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        if self.t > 200:
            raise RuntimeError("episode ran past 200 steps: nothing cut it")
        return np.full(2, np.float32(self.t % 3 - 1)), 1.0, False, False, {}


def test_only_envs_without_a_time_limit_get_the_default_cap():
    assert episode_cap(gym.make("CartPole-v1")) is None  # its spec's 500 already ends it
    assert episode_cap(gym.make("CartPole-v1", max_episode_steps=30)) is None
    assert episode_cap(gym.make("CliffWalking-v1")) == DEFAULT_EPISODE_CAP  # registered with none
    assert episode_cap(Endless()) == DEFAULT_EPISODE_CAP
    assert episode_cap(Endless(), 7) == 7
    assert episode_cap(Endless(), 0) is None  # asked never to cut
    assert episode_cap(Endless(), np.int64(9)) == 9
    for bad in (-1, 2.5, float("nan"), True, "10"):
        with pytest.raises(AgentError, match="max_episode_steps"):
            episode_cap(Endless(), bad)


def _tiny():
    return MuZeroModel(ModelConfig(num_actions=2, latent_dim=8, hidden_sizes=(8,),
                                   value_support=5, reward_support=2, support_bound=5.0),
                       SearchConfig(num_simulations=2))


def test_fit_and_evaluate_cut_endless_episodes_at_the_default_cap(monkeypatch):
    monkeypatch.setattr(episode_cap_mod, "DEFAULT_EPISODE_CAP", 15)
    model = _tiny()
    returns: list[float] = []
    cfg = TrainConfig(unroll_steps=2, td_steps=3, batch_size=8, num_envs=2, warmup_env_steps=20,
                      max_env_steps=80, eval_every=40, eval_episodes=2, log_every=20)
    result = fit(model, Endless, cfg, progress=False,
                 on_metrics=lambda r: returns.append(r["train_return"])
                 if r.get("train_return") is not None else None)
    assert returns and set(returns) == {15.0}  # every training episode ends at the cap
    assert [h["eval_mean"] for h in result.history] == [15.0, 15.0]
    assert evaluate(model, result.state.params, Endless, 3) == [15.0] * 3
    assert evaluate(model, result.state.params, Endless, 2, max_episode_steps=4) == [4.0] * 2
