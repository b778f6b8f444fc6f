"""The one training loop of the lab: act -> replay -> learn, shared by `fit` and `lab.nts.train`.

One round of `Loop.run`:
  pause gate -> ``acting.collect(key, temperature)`` (a `Rollout`: finished episodes and the
  decisions taken) -> episodes into the replay, one ``hooks.on_episode`` each -> the updates
  the replay ratio owes, U per jitted call (`Learner.update_many`), batches pre-sampled
  while the previous call computes -> ``acting.publish(params)`` -> an update record every
  ``log_every_updates`` updates (the first one at the first update; the mean metrics since
  the last one and the `Loop.pace`) -> ``hooks.on_round``.

Transport stays outside the loop: `acting` is anything with ``num_envs``,
``publish(params, version)``, ``collect(rng, temperature) -> Rollout`` and ``close()``.
`lab.agent.actor.LocalActing` steps an `Actor` in this thread; a pool of remote actors
implements the same four members (collect then returns what the actors sent since the
last call, publish ships the parameters to them).

Hooks (`LoopHooks`) hold what differs between clients: the budget (`done`), the progress
that drives the temperature schedule, per-episode work (logging, checkpoints, plots) and
per-round work (evaluation, periodic checkpoints).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Protocol

import jax
import numpy as np

from lab.agent.actor import EpisodeEnd, Rollout
from lab.agent.control import TrainControl
from lab.agent.learner import Learner, params_copy
from lab.agent.replay import ReplayBuffer
from lab.agent.types import Params, TrainConfig, TrainState


class Acting(Protocol):
    """The acting side as the loop sees it (local: `LocalActing`; remote: an actor pool)."""

    num_envs: int

    def publish(self, params: Params, version: int) -> None:
        """New parameters (valid until the next update: copy them if they must outlive it)."""

    def collect(self, rng: jax.Array, temperature: float) -> Rollout:
        """Experience since the last call (local: one decision in every env)."""

    def close(self) -> None: ...


class Counters:
    """decisions (env steps), updates and finished episodes, over the whole run (resumes too)."""

    def __init__(self, decisions: int = 0, updates: int = 0, episodes: int = 0):
        self.decisions, self.updates, self.episodes = int(decisions), int(updates), int(episodes)


class LoopStats:
    """Where the wall time goes: acting (collect), learning (sampling, updates, priorities),
    waiting (paused, or no experience yet); the rest is hooks and logging. A snapshot counts
    the phase in progress up to now, so differences of snapshots are exact over any window."""

    PHASES = ("acting", "learning", "waiting")

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.totals = dict.fromkeys(self.PHASES, 0.0)
        self.decisions = self.updates = self.samples = 0
        self._phase: str | None = None
        self._since = 0.0

    def begin(self, phase: str) -> None:
        self._phase, self._since = phase, time.perf_counter()

    def end(self, phase: str | None = None) -> None:
        """Close the phase in progress, booking it to `phase` if given (e.g. a collect that
        returned nothing counts as waiting)."""
        if self._phase is not None:
            self.totals[phase or self._phase] += time.perf_counter() - self._since
            self._phase = None

    def snapshot(self) -> dict:
        now = time.perf_counter()
        totals = dict(self.totals)
        if self._phase is not None:
            totals[self._phase] += now - self._since
        return {
            "wall_s": now - self.t0,
            **{f"{k}_s": v for k, v in totals.items()},
            "decisions": self.decisions,
            "updates": self.updates,
            "samples": self.samples,
        }


class LoopHooks:
    """What a client of `Loop` customises; every method gets the running loop."""

    def done(self, loop: Loop) -> bool:
        """True when the budget is spent (checked before every round)."""
        return False

    def progress(self, loop: Loop) -> float:
        """[0, 1]: drives the temperature schedule and the control's progress."""
        return 0.0

    def on_episode(self, loop: Loop, end: EpisodeEnd, metrics: dict) -> None:
        """An episode ended (already in the replay and counted). metrics: mean update
        metrics since the previous round that ended episodes (the latest if none since)."""

    def on_round(self, loop: Loop) -> bool:
        """After each round's acting and learning; return True to stop (e.g. solved)."""
        return False


class _Window:
    """Per-update metrics (device arrays, [U] per call) accumulated until someone reads them;
    nothing is fetched from the device before `means()`."""

    def __init__(self) -> None:
        self.parts: list[dict] = []

    def add(self, metrics: dict) -> None:
        self.parts.append(metrics)

    def means(self) -> dict:
        if not self.parts:
            return {}
        host = jax.device_get(self.parts)
        self.parts = []
        keys = host[0].keys()
        return {k: float(np.mean(np.concatenate([np.ravel(p[k]) for p in host]))) for k in keys}


class Loop:
    """The actor/learner loop over an `Acting`, a `Learner` and a `ReplayBuffer`.

    cfg (TrainConfig): batch_size, replay_ratio (updates per decision), warmup_env_steps
    (decisions of this run before the first update), updates_per_call (U),
    max_updates_per_decision (catch-up cap, 0 = none), log_every_updates (0 = no update
    records), reanalyse_fraction, temperature schedule, seed.
    log(record): where update records go (and what hooks use for theirs).
    on_params(params): a host copy of the parameters after each round of updates.
    """

    def __init__(
        self,
        acting: Acting,
        learner: Learner,
        replay: ReplayBuffer,
        state: TrainState,
        cfg: TrainConfig,
        hooks: LoopHooks,
        *,
        control: TrainControl | None = None,
        counters: Counters | None = None,
        log: Callable[[dict], None] | None = None,
        on_params: Callable[[Any], None] | None = None,
        rng: jax.Array | None = None,
        t_offset: float = 0.0,
    ):
        self.acting, self.learner, self.replay, self.state = acting, learner, replay, state
        self.cfg, self.hooks = cfg, hooks
        self.control = control or TrainControl()
        self.counters = counters or Counters()
        self.log = log or (lambda record: None)
        self.on_params = on_params
        self.rng = jax.random.PRNGKey(cfg.seed + 1) if rng is None else rng
        self.t_start = time.perf_counter() - t_offset  # time_s of records (resumes continue)
        self.stats = LoopStats()
        self.stopped = False
        self.temperature = 1.0
        self._start_decisions = self.counters.decisions
        self._start_updates = self.counters.updates
        self._log_window, self._episode_window = _Window(), _Window()
        self._latest: dict = {}

    # -- reading ------------------------------------------------------------------------------
    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.t_start

    def pace(self) -> dict:
        """replay_ratio: updates per decision since this run's self-play began (after any
        `pretrain`; absent before the first decision); samples_per_min: batch samples the
        learner drew per minute since the loop was built."""
        c, stats = self.counters, self.stats.snapshot()
        out = {"samples_per_min": stats["samples"] / max(stats["wall_s"], 1e-9) * 60.0}
        acted = c.decisions - self._start_decisions
        if acted > 0:
            out["replay_ratio"] = (c.updates - self._start_updates) / acted
        return out

    def latest_metrics(self) -> dict:
        """Mean metrics of the most recent jitted update call (floats; {} before any)."""
        if self._latest and not isinstance(next(iter(self._latest.values())), float):
            w = _Window()
            w.add(self._latest)
            self._latest = w.means()
        return dict(self._latest)

    # -- the loop -----------------------------------------------------------------------------
    def run(self) -> TrainState:
        """Run until hooks.done, hooks.on_round or the control says stop; -> the final state."""
        c = self.counters
        self.acting.publish(self.state.params, c.updates)
        self.control.report(state="running", env_steps=c.decisions, updates=c.updates,
                            progress=self.hooks.progress(self))
        while not self.hooks.done(self):
            if not self._gate():
                self.stopped = True
                break
            self.temperature = float(self.cfg.temperature(self.hooks.progress(self)))
            self.rng, key = jax.random.split(self.rng)
            self.stats.begin("acting")
            rollout = self.acting.collect(key, self.temperature)
            # a remote pool that had nothing yet kept the learner waiting
            self.stats.end(None if rollout.decisions or rollout.episodes else "waiting")
            c.decisions += rollout.decisions
            self.stats.decisions += rollout.decisions
            if self._take_episodes(rollout):
                self.stopped = True
                break
            n = self._owed(rollout.decisions)
            if n:
                self._learn(n)
            self.control.report(progress=min(1.0, self.hooks.progress(self)),
                                env_steps=c.decisions, updates=c.updates)
            if self.hooks.on_round(self):
                break
        return self.state

    def pretrain(self, episodes: list, updates: int, chunk: int = 20) -> int:
        """Add `episodes` (e.g. demonstrations) to the replay and run `updates` updates on
        it before any acting; the replay ratio then counts from here, so self-play does not
        owe these. Pause and stop are honoured between chunks. -> updates done."""
        for ep in episodes:
            self.replay.add(ep)
        c, u = self.counters, max(1, self.cfg.updates_per_call)
        start = c.updates
        chunk = max(u, chunk // u * u)
        while c.updates - start < updates and self.replay.num_episodes:
            if not self._gate():
                self.stopped = True
                break
            self._learn(min(chunk, -(-(updates - (c.updates - start)) // u) * u))
            self.control.report(updates=c.updates)
        self._start_updates = c.updates
        return c.updates - start

    def _gate(self) -> bool:
        """Wait while paused; False once stopped."""
        self.stats.begin("waiting")
        self.control.wait_if_paused()
        while self.control.paused:
            self.control.wait_if_paused(timeout=0.5)
        self.stats.end()
        return not self.control.stopped

    def _take_episodes(self, rollout: Rollout) -> bool:
        """Replay + hooks for each finished episode; True if the control stopped meanwhile
        (the rest of the round's episodes are dropped)."""
        if not rollout.ends:
            for ep in rollout.episodes:
                self.replay.add(ep)
            return False
        means = self._episode_window.means() or self.latest_metrics()
        episodes = list(rollout.episodes)
        for i, end in enumerate(rollout.ends):
            if i < len(episodes):
                self.replay.add(episodes[i])
            self.counters.episodes += 1
            self.hooks.on_episode(self, end, means)
            if self.control.stopped:
                return True
        for ep in episodes[len(rollout.ends):]:
            self.replay.add(ep)
        return False

    @property
    def backlog(self) -> int:
        """Updates the replay ratio owes beyond those done (large while catching up after
        the warm-up, below U per round in steady state)."""
        cfg, c = self.cfg, self.counters
        acted = c.decisions - self._start_decisions
        owed = self._start_updates + int(cfg.replay_ratio * max(0, acted - cfg.warmup_env_steps))
        return max(0, owed - c.updates)

    def _owed(self, decisions: int) -> int:
        """Updates owed now: a multiple of U (the remainder waits for the next round)."""
        cfg = self.cfg
        if not self.replay.num_episodes:
            return 0
        n = self.backlog
        if cfg.max_updates_per_decision:
            n = min(n, int(cfg.max_updates_per_decision * max(decisions, 1)))
        u = max(1, cfg.updates_per_call)
        return max(0, n // u * u)

    def _sample(self, u: int):
        cfg = self.cfg
        value_fn = None
        if cfg.reanalyse_fraction:
            params = self.state.params

            def value_fn(o):
                return self.learner.model.value(params, o)

        if u == 1:
            return self.replay.sample(cfg.batch_size, value_fn, cfg.reanalyse_fraction)
        return self.replay.sample_many(u, cfg.batch_size, value_fn, cfg.reanalyse_fraction)

    def _learn(self, n: int) -> None:
        """n updates in calls of U; the next calls' batches are sampled while one computes."""
        self.stats.begin("learning")
        c, u = self.counters, max(1, self.cfg.updates_per_call)
        step = self.learner.update if u == 1 else self.learner.update_many
        first = c.updates == self._start_updates  # this run's first update: log it at once
        batch = self._sample(u)
        for call in range(n // u):
            self.state, metrics = step(self.state, batch._replace(index=None))
            index = batch.index
            if call + 1 < n // u:
                batch = self._sample(u)  # overlaps the dispatched update
            prios = metrics.pop("priorities", None)
            if prios is not None:
                self.replay.update_priorities(index, np.asarray(prios))
            self._latest = metrics
            self._log_window.add(metrics)
            self._episode_window.add(metrics)
            before = c.updates
            c.updates += u
            self.stats.updates += u
            self.stats.samples += u * self.cfg.batch_size
            every = self.cfg.log_every_updates
            if every and (first or c.updates // every > before // every):
                first = False
                self.log({"kind": "update", "updates": c.updates, "decisions": c.decisions,
                          "env_steps": c.decisions, "episode": c.episodes,
                          "time_s": self.elapsed_s, **self._log_window.means(),
                          **self.pace()})
        jax.block_until_ready(self.state.step)
        self.acting.publish(self.state.params, c.updates)
        self.stats.end()
        if self.on_params is not None:
            self.on_params(params_copy(self.state.params))
