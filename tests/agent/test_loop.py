"""The loop's logic with a transport of our own (what a remote actor pool plugs in as), and
the learner's fused updates."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.agent import Learner, ReplayBuffer, TrainConfig, TrainControl
from lab.agent.actor import EpisodeEnd, Rollout
from lab.agent.loop import Counters, Loop, LoopHooks

from .agent_helpers import fixed_batch, random_episode


class ScriptedActing:
    """An `Acting` without envs: every collect returns `per_round` decisions and, every
    `episode_every` rounds, one random finished episode."""

    def __init__(self, num_actions=3, per_round=4, episode_every=2, seed=0):
        self.num_envs, self.per_round, self.every = per_round, per_round, episode_every
        self.rng = np.random.default_rng(seed)
        self.num_actions = num_actions
        self.rounds, self.published, self.temperatures = 0, [], []

    def publish(self, params, version):
        self.published.append(version)

    def collect(self, rng, temperature):
        self.rounds += 1
        self.temperatures.append(temperature)
        if self.rounds % self.every:
            return Rollout([], [], self.per_round)
        ep = random_episode(self.rng, 6, self.num_actions)
        return Rollout([ep], [EpisodeEnd(0, ep.score, ep.length, {"round": self.rounds})],
                       self.per_round)

    def close(self):
        pass


class Budget(LoopHooks):
    def __init__(self, decisions):
        self.decisions, self.ends = decisions, []

    def done(self, loop):
        return loop.counters.decisions >= self.decisions

    def progress(self, loop):
        return loop.counters.decisions / self.decisions

    def on_episode(self, loop, end, metrics):
        self.ends.append((end.info["round"], dict(metrics)))


def _loop(tiny_model, cfg, acting, hooks, records, control=None):
    learner = Learner(tiny_model, cfg)
    state = learner.init(jax.random.PRNGKey(0), jnp.zeros((1, 4)))
    replay = ReplayBuffer(3, cfg.unroll_steps, cfg.td_steps, 0.9, seed=0)
    return Loop(acting, learner, replay, state, cfg, hooks, control=control,
                log=records.append, counters=Counters())


@pytest.mark.slow
def test_loop_learns_from_any_acting_and_logs_the_first_update_at_once(tiny_model):
    cfg = TrainConfig(unroll_steps=3, td_steps=3, batch_size=8, replay_ratio=0.5,
                      warmup_env_steps=4, updates_per_call=2, log_every_updates=6,
                      temperature_schedule=((0.0, 1.0), (0.5, 0.25)))
    acting, hooks, records = ScriptedActing(), Budget(40), []
    loop = _loop(tiny_model, cfg, acting, hooks, records)
    loop.run()
    c = loop.counters
    assert c.decisions == 40 and c.episodes == 5
    # owed = 0.5 * (40 - 4) = 18 updates, in calls of U = 2 (the first after the first episode)
    assert c.updates == 18 and int(loop.state.step) == 18
    assert loop.learner.compiles == 1  # fixed shapes: update_many compiled once
    ups = [r for r in records if r["kind"] == "update"]
    assert ups[0]["updates"] == 2  # logged at the first update call, not after 6 updates
    assert [r["updates"] for r in ups[1:]] == [6, 12, 18]
    assert all(np.isfinite(r["loss"]) for r in ups)
    # every round of updates published the new parameters to the acting side
    assert acting.published[0] == 0 and acting.published[-1] == 18
    assert acting.temperatures[0] == 1.0 and acting.temperatures[-1] == 0.25
    # episode hooks get the mean metrics of the updates since the previous episode
    assert hooks.ends[0][1] == {} and "loss" in hooks.ends[-1][1]
    stats = loop.stats.snapshot()
    assert stats["decisions"] == 40 and stats["samples"] == 18 * 8
    assert stats["acting_s"] > 0 and stats["learning_s"] > 0


@pytest.mark.slow
def test_pretrain_on_given_episodes_then_the_replay_ratio_counts_from_there(tiny_model):
    cfg = TrainConfig(unroll_steps=3, td_steps=3, batch_size=8, replay_ratio=0.5,
                      warmup_env_steps=4, updates_per_call=2, log_every_updates=6)
    acting, hooks, records = ScriptedActing(), Budget(40), []
    loop = _loop(tiny_model, cfg, acting, hooks, records)
    rng = np.random.default_rng(1)
    demos = [random_episode(rng, 6, 3) for _ in range(3)]
    assert loop.pretrain(demos, 11) == 12  # whole calls of U = 2
    assert loop.replay.num_episodes == 3 and int(loop.state.step) == 12
    assert loop.counters.decisions == 0 and loop.backlog == 0
    assert records and records[0]["kind"] == "update" and np.isfinite(records[0]["loss"])
    loop.run()
    # self-play owes its own 0.5 * (40 - 4) = 18 updates on top of the 12
    assert loop.counters.updates == 30 and loop.counters.episodes == 5
    assert loop.replay.num_episodes == 8


@pytest.mark.slow
def test_loop_stops_from_the_control_and_drops_the_rest_of_the_round(tiny_model):
    cfg = TrainConfig(unroll_steps=3, td_steps=3, batch_size=8, replay_ratio=0.0)
    control = TrainControl()

    class StopAtFirst(Budget):
        def on_episode(self, loop, end, metrics):
            super().on_episode(loop, end, metrics)
            control.stop()

    class TwoAtOnce(ScriptedActing):
        def collect(self, rng, temperature):
            r = super().collect(rng, temperature)
            return Rollout(r.episodes * 2, r.ends * 2, r.decisions)

    hooks = StopAtFirst(1000)
    loop = _loop(tiny_model, cfg, TwoAtOnce(), hooks, [], control)
    loop.run()
    assert loop.stopped and loop.counters.episodes == 1 and len(hooks.ends) == 1
    assert loop.counters.decisions == 8


def test_update_many_equals_sequential_updates(tiny_model, tiny_train):
    learner = Learner(tiny_model, tiny_train)
    batches = [fixed_batch(seed=s)._replace(index=None) for s in range(3)]
    stacked = jax.tree_util.tree_map(lambda *xs: np.stack(xs), *batches)
    a = learner.init(jax.random.PRNGKey(0), batches[0].obs)
    b = learner.init(jax.random.PRNGKey(0), batches[0].obs)
    losses = []
    for batch in batches:
        a, m = learner.update(a, batch)
        losses.append(float(m["loss"]))
    b, mb = learner.update_many(b, stacked)
    np.testing.assert_allclose(np.asarray(mb["loss"]), losses, rtol=1e-5)
    assert mb["priorities"].shape == (3, 16)
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-4, atol=1e-6)
    b, _ = learner.update_many(b, stacked)
    assert learner.compiles == 2 and int(b.step) == 6  # one program each, no retrace


def test_the_schedule_is_an_argument_of_the_update_with_optaxs_values(tiny_model, tiny_train):
    """`learning_rate` on `schedule_args` gives optax's warm-up + cosine schedule bit for bit
    (as XLA computes it with the constants folded in: T = 950, where pi / T and
    pi * (1 / T) differ in f32); a learner on another schedule updates through the same
    compiled program, with that schedule (a zero rate leaves the parameters as they were)."""
    import dataclasses

    import optax

    from lab.agent.learner import learning_rate, params_copy, schedule_args

    cfg = dataclasses.replace(tiny_train, warmup_steps=5, decay_steps=955, end_lr_fraction=0.1)
    ref = optax.warmup_cosine_decay_schedule(0.0, cfg.learning_rate, 5, 955,
                                             cfg.learning_rate * 0.1)
    counts = np.arange(1000, dtype=np.int32)
    want = np.asarray(jax.jit(jax.vmap(ref))(counts))
    got = np.asarray(jax.jit(jax.vmap(learning_rate, (0, None)))(counts, schedule_args(cfg)))
    np.testing.assert_array_equal(got.view(np.int32), want.view(np.int32))
    learner = Learner(tiny_model, tiny_train)
    batch = fixed_batch()._replace(index=None)
    state, _ = learner.update(learner.init(jax.random.PRNGKey(0), batch.obs), batch)
    frozen = learner.with_schedule(dataclasses.replace(tiny_train, learning_rate=0.0,
                                                       decay_steps=77))
    before = params_copy(state.params)
    state, _ = frozen.update(state, batch)
    for x, y in zip(jax.tree_util.tree_leaves(before), jax.tree_util.tree_leaves(state.params)):
        np.testing.assert_array_equal(x, np.asarray(y))
    assert learner.compiles == frozen.compiles == 1
    with pytest.raises(ValueError, match="more than the schedule"):
        learner.with_schedule(dataclasses.replace(tiny_train, batch_size=8))


def test_sample_many_shapes_and_per_batch_weights():
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(3, 2, 2, 0.9, seed=0)
    for length in (3, 7, 11):
        buf.add(random_episode(rng, length, 3))
    b = buf.sample_many(4, 5)
    assert b.actions.shape == (4, 5, 2) and b.obs.shape == (4, 5, 4)
    assert b.index.shape == (4, 5, 2) and b.weights.shape == (4, 5)
    np.testing.assert_allclose(b.weights.max(axis=1), 1.0)
    buf.update_priorities(b.index, np.zeros((4, 5)))
    with pytest.raises(ValueError):
        buf.sample_many(0, 5)
