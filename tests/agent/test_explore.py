"""Exploration: options repeat one legal random action for zeta-distributed durations,
random-policy episodes follow one random linear policy of the observation, greedy acting never
explores, and each finds the rare goal it is there for."""

import contextlib

import gymnasium as gym
import numpy as np
import pytest

from lab.agent import AgentError, SearchConfig
from lab.agent.explore import (
    ELITE_SIGMA,
    ELITES,
    NORM_SAMPLES,
    Explorer,
    Standardiser,
    draw,
    extended_epsilon,
    initial_state,
    zeta_durations,
)


def _step(state, rng, actions, num_actions, epsilon, legal=None, max_repeat=100):
    d = draw(rng, len(actions), num_actions, 2.0, max_repeat)
    return extended_epsilon(state, d, actions, epsilon, legal)


def _runs(row: np.ndarray) -> list[int]:
    """Lengths of runs of equal consecutive values."""
    cuts = np.flatnonzero(np.diff(row)) + 1
    return [len(r) for r in np.split(row, cuts)]


def test_epsilon_zero_keeps_the_search_actions():
    state, rng = initial_state(3), np.random.default_rng(0)
    acts = np.array([2, 0, 1])
    for _ in range(20):
        out, state = _step(state, rng, acts, 3, 0.0)
        np.testing.assert_array_equal(out, acts)


def test_zeta_durations_follow_a_power_law():
    d = zeta_durations(np.random.default_rng(0), 20_000, mu=2.0, max_repeat=100)
    assert d.min() >= 1 and d.max() <= 100
    p1 = 1.0 / np.sum(np.arange(1, 101, dtype=float) ** -2.0)  # ~0.61
    assert abs(np.mean(d == 1) - p1) < 0.02
    assert abs(np.mean(d == 2) - p1 / 4) < 0.02
    assert np.mean(d >= 10) > 0.04  # a heavy tail: long options happen


def test_options_repeat_one_action_for_several_steps():
    """With epsilon 1 the env always explores; a search action of -1 marks non-exploring
    steps (none here). Runs of one action last longer than per-step noise would give."""
    state, rng = initial_state(1), np.random.default_rng(1)
    taken = []
    for _ in range(3000):
        out, state = _step(state, rng, np.array([-1]), 4, 1.0)
        taken.append(int(out[0]))
    taken = np.array(taken)
    assert taken.min() >= 0  # never the search's action
    # independent uniform actions would give runs of mean 4/3; zeta(2) options give more
    assert np.mean(_runs(taken)) > 2.0


def test_random_actions_are_legal_and_illegal_options_end():
    state, rng = initial_state(2), np.random.default_rng(2)
    legal = np.array([[False, True, False, True], [True, False, False, False]])
    for _ in range(200):
        out, state = _step(state, rng, np.array([1, 0]), 4, 0.5, legal)
        assert legal[0, out[0]] and legal[1, out[1]]
    # an option running on action 3 stops as soon as 3 becomes illegal
    state = state._replace(action=np.array([3, 0]), remaining=np.array([50, 0]))
    only1 = np.array([[False, True, False, False], [True, False, False, False]])
    out, state = _step(state, rng, np.array([1, 0]), 4, 0.0, only1)
    assert out[0] == 1 and state.remaining[0] == 0


def test_explorer_is_off_when_greedy_reproducible_and_per_env():
    search = SearchConfig(explore_epsilon=1.0)
    ex = Explorer(3, seed=5, env_ids=range(4))
    np.testing.assert_array_equal(ex(np.zeros(4, int), None, search, temperature=0.0), 0)
    a = [Explorer(3, 7, range(4))(np.full(4, -1), None, search, 1.0) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    assert (a[0] >= 0).all()
    # env 2 of a 4-env actor explores exactly like a 1-env actor whose env id is 2
    big, one = Explorer(3, 9, range(4)), Explorer(3, 9, [2])
    for _ in range(30):
        np.testing.assert_array_equal(
            big(np.zeros(4, int), None, search, 1.0)[2], one(np.zeros(1, int), None, search, 1.0)
        )
    invalid = np.array([[True, False, True]] * 4)
    out = Explorer(3, 8, range(4))(np.full(4, 1), invalid, search, 1.0)
    np.testing.assert_array_equal(out, 1)  # the only legal action


def _acrobot_successes(epsilon: float, max_repeat: int, episodes: int = 12) -> int:
    env = gym.make("Acrobot-v1")
    rng = np.random.default_rng(0)
    wins = 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        state, done, steps = initial_state(1), False, 0
        while not done:
            base = np.array([int(obs[4] > 0) * 2])  # a fixed, state-dependent greedy policy
            a, state = _step(state, rng, base, 3, epsilon, max_repeat=max_repeat)
            obs, _, term, trunc, _ = env.step(int(a[0]))
            done, steps = term or trunc, steps + 1
        wins += int(term)
    env.close()
    return wins


def test_repeated_actions_find_acrobots_goal_where_per_step_noise_does_not():
    """Fully random acting (epsilon 1): one action per step never swings Acrobot up in 500
    steps; zeta-distributed repeats do (the reason fit's default acting uses them)."""
    assert _acrobot_successes(1.0, max_repeat=1) == 0
    assert _acrobot_successes(1.0, max_repeat=100) >= 2


def test_annealed_options_fade_with_the_temperature():
    def started(temperature: float, anneal: bool) -> int:
        search = SearchConfig(explore_epsilon=0.5, explore_max_repeat=1, explore_anneal=anneal)
        ex = Explorer(3, seed=1, env_ids=range(64))
        n = 0
        for _ in range(20):  # one-step options: every random action is a fresh start
            n += int((ex(np.full(64, -1), None, search, temperature) >= 0).sum())
        return n

    full, half = started(0.5, False), started(0.5, True)
    assert 0.4 * 1280 < full < 0.6 * 1280  # epsilon 0.5 whatever the temperature
    assert 0.17 * 1280 < half < 0.33 * 1280  # 0.5 x 0.5
    assert started(1.0, True) == started(1.0, False)


def test_options_run_while_the_returns_are_flat_and_fade_with_the_reward_signal():
    """explore_when_flat: no options until every env has finished an episode; at the full rate
    while all recent returns are equal; fading as more of them beat the worst; none once half
    do, nor when greedy."""
    # one-step options at 0.2 while flat: every start is visible at once
    search = SearchConfig(explore_max_repeat=1, explore_when_flat=0.2,
                          explore_flat_policy="options")
    assert SearchConfig().explore_epsilon == 0.0 and SearchConfig().explore_when_flat == 1.0
    ex = Explorer(3, seed=2, env_ids=range(8))

    def explored(temperature: float = 1.0, rounds: int = 100) -> int:
        return sum(int((ex(np.full(8, -1), None, search, temperature) >= 0).sum())
                   for _ in range(rounds))

    assert explored() == 0 and ex.signal is None  # nothing finished yet
    ex.observe([-500.0] * 7)
    assert ex.signal is None and explored() == 0  # fewer episodes than envs
    ex.observe([-500.0])
    assert ex.signal == 0.0 and ex.flat_rate(search) == 0.2
    assert 0.15 * 800 < explored() < 0.25 * 800
    assert explored(temperature=0.0) == 0
    ex.observe([-500.0] * 10 + [-431.0] * 2)  # 2 of the last 20 reached the goal
    assert ex.signal == 0.1
    np.testing.assert_allclose(ex.flat_rate(search), 0.2 * (1 - 0.1 / 0.5))
    assert 0.11 * 800 < explored() < 0.21 * 800
    ex.observe([-300.0, -250.0, -280.0, -310.0, -290.0, -260.0, -270.0, -320.0])
    assert ex.signal == 0.5 and ex.flat_rate(search) == 0.0 and explored() == 0
    ex.observe([-500.0] * 20)  # the signal is lost: explore again at the full rate
    assert ex.signal == 0.0 and ex.flat_rate(search) == 0.2
    varied = Explorer(2, seed=0, env_ids=range(8))
    varied.observe([12.0, 30.0, 9.0, 17.0, 12.0, 44.0, 21.0, 15.0])  # CartPole-like
    assert varied.signal == 7 / 8 and varied.flat_rate(search) == 0.0
    varied.observe([500.0] * 20)  # solved: every episode at the cap is no lack of signal
    assert varied.signal == 1.0 and varied.flat_rate(search) == 0.0


@contextlib.contextmanager
def _tiny_mountaincar_actor(**search):
    """(actor, params): a 2-env MountainCar actor, 3-step episodes, a tiny untrained model."""
    import jax

    from lab.agent import ModelConfig, MuZeroModel
    from lab.agent.actor import Actor, make_vector_env

    model = MuZeroModel(ModelConfig(num_actions=3, latent_dim=8, hidden_sizes=(8,),
                                    value_support=5, reward_support=3),
                        SearchConfig(num_simulations=2, **search))
    envs = make_vector_env(lambda: gym.make("MountainCar-v0"), 2)
    try:
        actor = Actor(model, envs, seed=0, max_episode_steps=3)
        yield actor, model.init(jax.random.PRNGKey(0), np.zeros((1, 2), np.float32))
    finally:
        envs.close()


def test_the_actor_reports_finished_returns_to_its_explorer():
    import jax

    with _tiny_mountaincar_actor() as (actor, params):
        for t in range(3):
            actor.step(params, jax.random.PRNGKey(t))
        assert list(actor._explorer.returns) == [-3.0, -3.0] and actor._explorer.signal == 0.0


def _flat_explorer(num_envs: int, seed: int = 0, num_actions: int = 3) -> Explorer:
    """An explorer whose actor has seen only equal returns (no reward signal: rate 1)."""
    ex = Explorer(num_actions, seed, range(num_envs))
    ex.observe([-200.0] * num_envs)
    return ex


def test_random_policy_episodes_follow_one_linear_policy_of_the_observation():
    """A flat actor's new episodes are each played by one random linear policy: the same
    observation gets the same action all episode long, two envs' policies differ, the policy
    reads the observation, illegal actions are never taken, and greedy acting never explores."""
    search = SearchConfig()  # explore_when_flat=1.0, explore_flat_policy="linear"
    assert search.explore_flat_policy == "linear"
    rng = np.random.default_rng(0)
    x = rng.standard_normal((NORM_SAMPLES, 4))
    ex = _flat_explorer(2)
    for _ in range(NORM_SAMPLES // 2):  # freeze the standardisation on this distribution
        ex(np.full(2, -1), None, search, 1.0, obs=x[:2])
    probe = rng.standard_normal((200, 4))
    acts = np.array([ex(np.full(2, -1), None, search, 1.0, obs=np.stack([p, p])) for p in probe])
    assert (acts >= 0).all()  # never the search's action
    again = np.array([ex(np.full(2, -1), None, search, 1.0, obs=np.stack([p, p])) for p in probe])
    np.testing.assert_array_equal(acts, again)  # one policy per episode
    assert len(set(acts[:, 0])) > 1  # it depends on the observation
    assert (acts[:, 0] != acts[:, 1]).any()  # each env has its own
    w, b = ex.policies[0]
    z = (probe - ex.norm.mean) / ex.norm.std
    np.testing.assert_array_equal(acts[:, 0], np.argmax(z @ w.T + b, axis=1))
    invalid = np.array([[False, True, True], [True, True, False]])
    out = ex(np.full(2, -1), invalid, search, 1.0, obs=probe[:2])
    np.testing.assert_array_equal(out, [0, 2])
    np.testing.assert_array_equal(ex(np.array([1, 1]), None, search, 0.0, obs=probe[:2]), 1)
    # a new episode draws a new policy; once half the returns beat the worst, none
    ex.new_episodes([0])
    ex(np.full(2, -1), None, search, 1.0, obs=probe[:2])
    assert not np.array_equal(ex.policies[0][0], w)
    ex.observe([-150.0] * 20)
    ex.new_episodes([0, 1])
    np.testing.assert_array_equal(ex(np.array([1, 2]), None, search, 1.0, obs=probe[:2]), [1, 2])
    assert ex.policies == [None, None]
    with pytest.raises(AgentError, match="needs the observations"):
        _flat_explorer(1)(np.zeros(1, int), None, search, 1.0)


def test_the_standardiser_freezes_after_enough_rows():
    norm = Standardiser()
    rng = np.random.default_rng(1)
    first = rng.normal(5.0, 2.0, (NORM_SAMPLES, 3))
    norm(first[: NORM_SAMPLES // 2])
    assert norm.mean is None
    norm(first[NORM_SAMPLES // 2:])
    np.testing.assert_allclose(norm.mean, first.mean(0))
    norm(rng.normal(-50.0, 9.0, (500, 3)))  # later rows do not move it
    np.testing.assert_allclose(norm.mean, first.mean(0))
    np.testing.assert_allclose(norm(first).std(0), 1.0, rtol=1e-6)


def _mountaincar_goals(search: SearchConfig, episodes: int = 80) -> int:
    """Episodes of a flat explorer (rate 1) that reach MountainCar-v0's goal."""
    env = gym.make("MountainCar-v0")
    ex = _flat_explorer(1, seed=3)
    goals = 0
    try:
        for ep in range(episodes):
            obs, _ = env.reset(seed=ep)
            ex.new_episodes([0])
            done = False
            while not done:
                a = ex(np.zeros(1, int), None, search, 1.0, obs=np.asarray(obs)[None])
                obs, _, term, trunc, _ = env.step(int(a[0]))
                done = term or trunc
            goals += int(term)
    finally:
        env.close()
    return goals


def test_random_policies_reach_mountaincars_goal_where_options_rarely_do():
    """The reason for the default: a state-dependent random policy can pump the car's energy;
    a sequence of state-blind options seldom does."""
    linear = _mountaincar_goals(SearchConfig())
    options = _mountaincar_goals(SearchConfig(explore_flat_policy="options"))
    assert linear >= 8 and linear >= 3 * options, (linear, options)  # measured: 10 and 3 of 80


def test_the_actor_starts_a_new_policy_with_each_episode():
    import jax

    with _tiny_mountaincar_actor() as (actor, params):
        for t in range(6):  # two 3-step episodes per env: a signal after the first
            actor.step(params, jax.random.PRNGKey(t))
        first = [p[0].copy() for p in actor._explorer.policies]
        seen = []
        observe = actor._explorer.observe
        actor._explorer.observe = lambda r, envs=None: (seen.append(envs), observe(r, envs))
        for t in range(3):
            actor.step(params, jax.random.PRNGKey(10 + t))
        assert all(not np.array_equal(p[0], f) for p, f in zip(actor._explorer.policies, first))
        assert seen == [[], [], [0, 1]]  # which envs' episodes ended, for the elites


def test_random_policies_that_beat_the_worst_return_are_replayed_with_noise():
    search = SearchConfig()
    obs = np.random.default_rng(2).standard_normal((2, 5))
    ex = _flat_explorer(2, seed=4)
    ex.flat_rate = lambda search: 1.0  # every episode a random policy (the rate has its test)
    ex(np.zeros(2, int), None, search, 1.0, obs=obs)  # both envs start a random policy
    winner = ex.policies[1]
    ex.observe([-200.0, -180.0], envs=[0, 1])  # env 1's episode beat the worst (-200)
    assert len(ex.elites) == 1 and ex.elites[0][1] is winner
    replays = 0
    for _ in range(40):
        ex.new_episodes([0])
        ex(np.zeros(2, int), None, search, 1.0, obs=obs)
        gap = np.abs(ex.policies[0][0] - winner[0]).max()
        replays += gap < 4 * ELITE_SIGMA  # a noisy copy of the elite, not a fresh draw
        ex.observe([-200.0], envs=[0])  # timed out: not an elite; keeps the actor flat
    assert len(ex.elites) == 1
    assert 10 <= replays <= 30, replays  # about half of them
    for r in range(ELITES + 3):  # only the best ELITES are kept, best first
        ex.new_episodes([0])
        ex(np.zeros(2, int), None, search, 1.0, obs=obs)
        ex.observe([-190.0 + r], envs=[0])
    assert len(ex.elites) == ELITES
    rets = [e[0] for e in ex.elites]
    assert rets == sorted(rets, reverse=True) and rets[0] == -190.0 + ELITES + 2


def test_only_random_policy_episodes_that_beat_the_worst_are_imitated():
    search = SearchConfig()
    ex = _flat_explorer(2, seed=5)  # worst -200
    ex(np.zeros(2, int), None, search, 1.0, obs=np.zeros((2, 3)))  # both play random policies
    assert ex.imitated(1, -180.0) and not ex.imitated(0, -200.0)
    ex.policies[1] = None  # the agent's own episode: its targets stay the search's
    assert not ex.imitated(1, -180.0)


def _recorded_episodes(share: float, elite: bool) -> list:
    """The first two episodes (one per env) of a tiny actor whose every episode is a random
    policy's; elite: every return counts as beating the worst."""
    import jax

    with _tiny_mountaincar_actor(explore_imitate=share) as (actor, params):
        actor._explorer.flat_rate = lambda search: 1.0
        if elite:
            actor._explorer.worst = -10.0  # MountainCar's 3-step episodes return -3
        episodes = []
        for t in range(3):
            episodes += actor.step(params, jax.random.PRNGKey(t))
    return episodes


def test_an_elite_random_policy_episode_teaches_the_actions_it_took():
    search_only = _recorded_episodes(0.0, elite=True)
    half = _recorded_episodes(0.5, elite=True)
    not_elite = _recorded_episodes(0.5, elite=False)
    assert len(search_only) == len(half) == 2
    for s, h, n in zip(search_only, half, not_elite):
        np.testing.assert_array_equal(s.actions, h.actions)  # the same episode
        onehot = np.eye(3)[s.actions]
        np.testing.assert_allclose(h.policies, 0.5 * s.policies + 0.5 * onehot, rtol=1e-6)
        np.testing.assert_allclose(n.policies, s.policies)
        assert not np.allclose(s.policies, onehot)  # the test can tell the two apart
