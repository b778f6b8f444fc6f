"""The flat-task aids: random-policy episodes follow one random linear policy of the
observation while an actor's returns are flat, elites are replayed with noise, their episodes
are imitated, the consistency loss is added only where the probe finds the task flat, greedy
acting never explores, and the aids find the rare goal they are there for."""

import contextlib

import gymnasium as gym
import numpy as np
import pytest

from lab.agent import AgentError, SearchConfig, TrainConfig
from lab.agent.flat_tasks import (
    CONSISTENCY_WEIGHT,
    ELITE_SIGMA,
    ELITES,
    NORM_SAMPLES,
    FlatExplorer,
    Standardiser,
    flat_consistency,
    imitate,
)
from lab.agent.probe import RandomProbe


def _flat_explorer(num_envs: int, seed: int = 0, num_actions: int = 3) -> FlatExplorer:
    """An explorer whose actor has seen only equal returns (no reward signal: rate 1)."""
    ex = FlatExplorer(num_actions, seed, range(num_envs))
    ex.observe([-200.0] * num_envs)
    return ex


def test_the_explorer_is_off_when_greedy_reproducible_and_per_env():
    obs = np.random.default_rng(0).standard_normal((4, 2))
    ex = _flat_explorer(4, seed=5)
    np.testing.assert_array_equal(ex(np.zeros(4, int), None, 0.0, obs), 0)
    a = [_flat_explorer(4, 7)(np.full(4, -1), None, 1.0, obs) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    assert (a[0] >= 0).all()
    # env 2 of a 4-env actor draws the policies a 1-env actor whose env id is 2 draws
    big, one = _flat_explorer(4, 9), FlatExplorer(3, 9, [2])
    one.observe([-200.0])
    for _ in range(6):
        big.new_episodes([0, 1, 2, 3])
        one.new_episodes([0])
        big(np.zeros(4, int), None, 1.0, obs)
        one(np.zeros(1, int), None, 1.0, obs[2:3])
        for a, b in zip(big.policies[2], one.policies[0]):
            np.testing.assert_array_equal(a, b)
    invalid = np.array([[True, False, True]] * 4)
    out = _flat_explorer(4, 8)(np.full(4, 1), invalid, 1.0, obs)
    np.testing.assert_array_equal(out, 1)  # the only legal action


def test_the_rate_follows_the_reward_signal():
    """No exploration until every env has finished an episode; the full rate while all recent
    returns are equal; fading as more of them beat the worst; none once half do."""
    ex = FlatExplorer(3, seed=2, env_ids=range(8))
    obs = np.zeros((8, 2))

    def started(rounds: int = 100, temperature: float = 1.0) -> int:
        n = 0
        for _ in range(rounds):
            ex.new_episodes(range(8))
            ex(np.full(8, -1), None, temperature, obs)
            n += sum(p is not None for p in ex.policies)
        return n

    assert ex.signal is None and ex.rate == 0.0 and started() == 0  # nothing finished yet
    ex.observe([-500.0] * 7)
    assert ex.signal is None and started() == 0  # fewer episodes than envs
    ex.observe([-500.0])
    assert ex.signal == 0.0 and ex.rate == 1.0 and started() == 800
    ex.observe([-500.0] * 10 + [-431.0] * 2)  # 2 of the last 20 reached the goal
    assert ex.signal == 0.1
    np.testing.assert_allclose(ex.rate, 1 - 0.1 / 0.5)
    assert 0.7 * 800 < started() < 0.9 * 800
    ex.observe([-300.0, -250.0, -280.0, -310.0, -290.0, -260.0, -270.0, -320.0])
    assert ex.signal == 0.5 and ex.rate == 0.0 and started() == 0
    ex.observe([-500.0] * 20)  # the signal is lost: explore again at the full rate
    assert ex.signal == 0.0 and ex.rate == 1.0
    varied = FlatExplorer(2, seed=0, env_ids=range(8))
    varied.observe([12.0, 30.0, 9.0, 17.0, 12.0, 44.0, 21.0, 15.0])  # CartPole-like
    assert varied.signal == 7 / 8 and varied.rate == 0.0
    varied.observe([500.0] * 20)  # solved: every episode at the cap is no lack of signal
    assert varied.signal == 1.0 and varied.rate == 0.0


@contextlib.contextmanager
def _tiny_mountaincar_actor(flat_task_aids: bool = True):
    """(actor, params): a 2-env MountainCar actor, 3-step episodes, a tiny untrained model."""
    import jax

    from lab.agent import ModelConfig, MuZeroModel
    from lab.agent.actor import Actor, make_vector_env

    model = MuZeroModel(ModelConfig(num_actions=3, latent_dim=8, hidden_sizes=(8,),
                                    value_support=5, reward_support=3),
                        SearchConfig(num_simulations=2))
    envs = make_vector_env(lambda: gym.make("MountainCar-v0"), 2)
    try:
        actor = Actor(model, envs, seed=0, max_episode_steps=3, flat_task_aids=flat_task_aids)
        yield actor, model.init(jax.random.PRNGKey(0), np.zeros((1, 2), np.float32))
    finally:
        envs.close()


def test_the_actor_reports_finished_returns_to_its_explorer():
    import jax

    with _tiny_mountaincar_actor() as (actor, params):
        for t in range(3):
            actor.step(params, jax.random.PRNGKey(t))
        assert list(actor._explorer.returns) == [-3.0, -3.0] and actor._explorer.signal == 0.0
    with _tiny_mountaincar_actor(flat_task_aids=False) as (actor, params):
        assert actor._explorer is None


def test_random_policy_episodes_follow_one_linear_policy_of_the_observation():
    """A flat actor's new episodes are each played by one random linear policy: the same
    observation gets the same action all episode long, two envs' policies differ, the policy
    reads the observation, illegal actions are never taken, and greedy acting never explores."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal((NORM_SAMPLES, 4))
    ex = _flat_explorer(2)
    for _ in range(NORM_SAMPLES // 2):  # freeze the standardisation on this distribution
        ex(np.full(2, -1), None, 1.0, obs=x[:2])
    probe = rng.standard_normal((200, 4))
    acts = np.array([ex(np.full(2, -1), None, 1.0, obs=np.stack([p, p])) for p in probe])
    assert (acts >= 0).all()  # never the search's action
    again = np.array([ex(np.full(2, -1), None, 1.0, obs=np.stack([p, p])) for p in probe])
    np.testing.assert_array_equal(acts, again)  # one policy per episode
    assert len(set(acts[:, 0])) > 1  # it depends on the observation
    assert (acts[:, 0] != acts[:, 1]).any()  # each env has its own
    w, b = ex.policies[0]
    z = (probe - ex.norm.mean) / ex.norm.std
    np.testing.assert_array_equal(acts[:, 0], np.argmax(z @ w.T + b, axis=1))
    invalid = np.array([[False, True, True], [True, True, False]])
    out = ex(np.full(2, -1), invalid, 1.0, obs=probe[:2])
    np.testing.assert_array_equal(out, [0, 2])
    np.testing.assert_array_equal(ex(np.array([1, 1]), None, 0.0, obs=probe[:2]), 1)
    # a new episode draws a new policy; once half the returns beat the worst, none
    ex.new_episodes([0])
    ex(np.full(2, -1), None, 1.0, obs=probe[:2])
    assert not np.array_equal(ex.policies[0][0], w)
    ex.observe([-150.0] * 20)
    ex.new_episodes([0, 1])
    np.testing.assert_array_equal(ex(np.array([1, 2]), None, 1.0, obs=probe[:2]), [1, 2])
    assert ex.policies == [None, None]
    with pytest.raises(AgentError, match="needs the observations"):
        _flat_explorer(1)(np.zeros(1, int), None, 1.0, None)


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


def _mountaincar_goals(random_policies: bool, episodes: int = 80) -> int:
    """Episodes that reach MountainCar-v0's goal, played by a flat explorer (rate 1) or by
    uniform per-step random actions."""
    env = gym.make("MountainCar-v0")
    ex = _flat_explorer(1, seed=3)
    rng = np.random.default_rng(3)
    goals = 0
    try:
        for ep in range(episodes):
            obs, _ = env.reset(seed=ep)
            ex.new_episodes([0])
            done = False
            while not done:
                a = (ex(np.zeros(1, int), None, 1.0, obs=np.asarray(obs)[None])[0]
                     if random_policies else rng.integers(3))
                obs, _, term, trunc, _ = env.step(int(a))
                done = term or trunc
            goals += int(term)
    finally:
        env.close()
    return goals


@pytest.mark.slow
def test_random_policies_reach_mountaincars_goal_where_random_actions_do_not():
    """The reason for the aid: a state-dependent random policy can pump the car's energy;
    state-blind random actions cancel out."""
    linear = _mountaincar_goals(True)
    per_step = _mountaincar_goals(False)
    assert linear >= 8 and per_step == 0, (linear, per_step)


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


@pytest.fixture
def always_random(monkeypatch):
    """Every new episode a random policy's (the rate has its own test)."""
    monkeypatch.setattr(FlatExplorer, "rate", property(lambda self: 1.0))


def test_random_policies_that_beat_the_worst_return_are_replayed_with_noise(always_random):
    obs = np.random.default_rng(2).standard_normal((2, 5))
    ex = _flat_explorer(2, seed=4)
    ex(np.zeros(2, int), None, 1.0, obs=obs)  # both envs start a random policy
    winner = ex.policies[1]
    ex.observe([-200.0, -180.0], envs=[0, 1])  # env 1's episode beat the worst (-200)
    assert len(ex.elites) == 1 and ex.elites[0][1] is winner
    replays = 0
    for _ in range(40):
        ex.new_episodes([0])
        ex(np.zeros(2, int), None, 1.0, obs=obs)
        gap = np.abs(ex.policies[0][0] - winner[0]).max()
        replays += gap < 4 * ELITE_SIGMA  # a noisy copy of the elite, not a fresh draw
        ex.observe([-200.0], envs=[0])  # timed out: not an elite; keeps the actor flat
    assert len(ex.elites) == 1
    assert 10 <= replays <= 30, replays  # about half of them
    for r in range(ELITES + 3):  # only the best ELITES are kept, best first
        ex.new_episodes([0])
        ex(np.zeros(2, int), None, 1.0, obs=obs)
        ex.observe([-190.0 + r], envs=[0])
    assert len(ex.elites) == ELITES
    rets = [e[0] for e in ex.elites]
    assert rets == sorted(rets, reverse=True) and rets[0] == -190.0 + ELITES + 2


def test_only_random_policy_episodes_that_beat_the_worst_are_imitated():
    ex = _flat_explorer(2, seed=5)  # worst -200
    ex(np.zeros(2, int), None, 1.0, obs=np.zeros((2, 3)))  # both play random policies
    assert ex.imitated(1, -180.0) and not ex.imitated(0, -200.0)
    ex.policies[1] = None  # the agent's own episode: its targets stay the search's
    assert not ex.imitated(1, -180.0)


def _recorded_episodes(elite: bool) -> list:
    """The first two episodes (one per env) of a tiny actor whose every episode is a random
    policy's; elite: every return counts as beating the worst."""
    import jax

    with _tiny_mountaincar_actor() as (actor, params):
        if elite:
            actor._explorer.worst = -10.0  # MountainCar's 3-step episodes return -3
        episodes = []
        for t in range(3):
            episodes += actor.step(params, jax.random.PRNGKey(t))
    return episodes


def test_an_elite_random_policy_episode_teaches_the_actions_it_took(always_random):
    elite, not_elite = _recorded_episodes(elite=True), _recorded_episodes(elite=False)
    assert len(elite) == len(not_elite) == 2
    for e, n in zip(elite, not_elite):
        np.testing.assert_array_equal(e.actions, n.actions)  # the same episode
        onehot = np.eye(3)[e.actions]
        np.testing.assert_array_equal(e.policies, onehot)
        assert not np.allclose(n.policies, onehot)  # the search's targets stay
    np.testing.assert_array_equal(imitate(np.full((2, 3), 1 / 3, np.float32), np.array([2, 0])),
                                  [[0, 0, 1], [1, 0, 0]])


def test_the_consistency_loss_is_added_only_to_a_flat_task_with_the_aids_on():
    flat = RandomProbe(1.0, (-500.0, -500.0), True)
    varied = RandomProbe(1.0, (12.0, 30.0), True)
    on = flat_consistency(TrainConfig(), flat)
    assert on.consistency_weight == CONSISTENCY_WEIGHT
    assert flat_consistency(TrainConfig(), varied) == TrainConfig()
    chosen = TrainConfig(consistency_weight=3.0)
    assert flat_consistency(chosen, flat) is chosen
    off = TrainConfig(flat_task_aids=False)
    assert flat_consistency(off, flat) is off
