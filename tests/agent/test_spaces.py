"""Categorical observation spaces reach the network as one-hot codes."""

import gymnasium as gym
import jax
import numpy as np

from lab.agent import ModelConfig, MuZeroModel, SearchConfig, TrainConfig, evaluate, fit
from lab.agent.spaces import default_obs_fn, is_categorical, one_hot, zero_based


def test_discrete_and_tuple_observations_become_one_hot():
    code = one_hot(gym.spaces.Discrete(5), 3)
    np.testing.assert_array_equal(code, [0, 0, 0, 1, 0])
    assert code.dtype == np.float32
    blackjack = gym.spaces.Tuple((gym.spaces.Discrete(32), gym.spaces.Discrete(11),
                                  gym.spaces.Discrete(2)))
    code = default_obs_fn(blackjack)((14, 10, 0))
    assert code.shape == (45,) and code.sum() == 3 and code[14] == code[32 + 10] == code[43] == 1
    shifted = gym.spaces.Discrete(3, start=-1)  # CliffWalking-style ids need not start at 0
    np.testing.assert_array_equal(one_hot(shifted, -1), [1, 0, 0])


def test_quantities_pass_through_unchanged():
    assert default_obs_fn(gym.spaces.Box(-1.0, 1.0, (4,))) is None
    assert default_obs_fn(gym.spaces.Dict({"x": gym.spaces.Discrete(3)})) is None
    assert not is_categorical(gym.spaces.Tuple((gym.spaces.Box(0, 1, (2,)),)))


def _input_widths(obs_fn) -> set[int]:
    """The leading sizes of the 2-D weights after a short fit on FrozenLake (16 cells)."""
    model = MuZeroModel(ModelConfig(num_actions=4, latent_dim=8, hidden_sizes=(8,),
                                    value_support=5, reward_support=2),
                        SearchConfig(num_simulations=2))
    cfg = TrainConfig(unroll_steps=2, td_steps=3, batch_size=8, num_envs=2, warmup_env_steps=20,
                      max_env_steps=40, eval_every=10**9, log_every=20)
    result = fit(model, lambda: gym.make("FrozenLake-v1"), cfg, obs_fn=obs_fn, progress=False)
    if obs_fn is None:  # evaluate encodes the cells as fit did (a scalar would not fit the net)
        returns = evaluate(model, result.state.params, lambda: gym.make("FrozenLake-v1"), 2)
        assert len(returns) == 2
    return {x.shape[0] for x in jax.tree_util.tree_leaves(result.state.params) if x.ndim == 2}


def test_fit_and_evaluate_give_the_network_one_hot_cells_unless_told_otherwise():
    assert 16 in _input_widths(None)
    assert 16 not in _input_widths(lambda o: np.asarray([o], np.float32))


class _Shifted(gym.Env):
    """Actions -1, 0, 1 (Discrete(3, start=-1)); the reward is the action; 5 steps."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(3, start=-1)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        self.t += 1
        return np.full(2, 0.1 * self.t, np.float32), float(action), False, self.t >= 5, {}


def test_actions_of_a_space_that_does_not_start_at_0_are_shifted_into_it():
    env = zero_based(_Shifted)()
    env.reset(seed=0)
    assert env.action_space == gym.spaces.Discrete(3)
    assert [env.step(i)[1] for i in range(3)] == [-1.0, 0.0, 1.0]
    wrapped = zero_based(_Shifted)
    assert zero_based(wrapped) is wrapped  # wrapped once, however often fit passes it on
    model = MuZeroModel(ModelConfig(num_actions=3, latent_dim=8, hidden_sizes=(8,),
                                    value_support=5, reward_support=2),
                        SearchConfig(num_simulations=2))
    cfg = TrainConfig(unroll_steps=2, td_steps=3, batch_size=8, num_envs=2, warmup_env_steps=20,
                      max_env_steps=40, eval_every=20, eval_episodes=2, log_every=20)
    result = fit(model, _Shifted, cfg, progress=False)  # the env rejects an unshifted 2
    assert len(result.history) == 2
    returns = evaluate(model, result.state.params, _Shifted, 2)
    assert len(returns) == 2 and all(-5.0 <= r <= 5.0 for r in returns)
