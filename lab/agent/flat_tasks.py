"""Aids for tasks that random play finds flat: exploration, imitation and a grounded model.

A task is *flat* for an agent while every episode returns the same, worst, return: Acrobot
and MountainCar pay -1 a step until a goal that random play seldom reaches, so every early
episode times out at the time limit's return. Then the value and reward targets carry
nothing, the search's policy targets stay near uniform, and per-step random actions cancel
out where the goal needs momentum. `fit` adds three aids there, behind one option
(`TrainConfig.flat_task_aids`, on by default; tasks whose returns vary, such as CartPole or
the exploration env, never trigger them):

1. **Random-policy episodes** (`FlatExplorer`; parameter-space noise in its simplest form,
   Plappert et al. 2018): while an actor's returns are flat, a new episode is, at a rate
   that falls from 1 at no reward signal to 0 once half of the last FLAT_WINDOW episodes beat
   the worst return, played by a random linear policy of the standardised observation z,
   a = argmax_legal(W z + b), W [A, D] and b [A] standard normal. A policy that reads the
   state can pump energy, which state-blind random actions cannot. A random policy whose
   episode beats the worst return becomes an *elite* (the best ELITES are kept); half of the
   later random-policy episodes replay an elite with Gaussian noise on its weights (a step
   of random search in policy space, as in Mania et al. 2018's ARS).
2. **Imitation** (`imitate`; self-imitation, Oh et al. 2018): in a random-policy episode that
   beat the worst return, each step's policy target becomes the action taken, so the agent
   follows the rare successes before its value has learnt them.
3. **Grounded dynamics** (`flat_consistency`): where fit's random probe finds the task flat,
   its loss adds EfficientZero's temporal consistency (mean squared error) at
   CONSISTENCY_WEIGHT, so the dynamics is shaped by the real successor states.

Greedy acting (temperature 0, as in evaluation) never explores. Figures: docs/results.md.
"""

from __future__ import annotations

import collections
import dataclasses

import jax
import numpy as np

from lab.agent.probe import RandomProbe
from lab.agent.types import AgentError, TrainConfig

NORM_SAMPLES = 1_000  # observations whose mean and std standardise the random policies' input
ELITES = 8  # random policies kept because their episode beat the worst return
ELITE_SIGMA = 0.5  # std of the noise added to an elite's weights when it is replayed
ELITE_SHARE = 0.5  # share of random-policy episodes that replay an elite, once there is one
FLAT_WINDOW = 20  # finished episodes an actor looks back on for a reward signal
SIGNAL_ENOUGH = 0.5  # share of them beating the worst return at which exploration stops
CONSISTENCY_WEIGHT = 20.0  # the grounded-dynamics loss weight on a flat task


def flat_consistency(cfg: TrainConfig, probe: RandomProbe) -> TrainConfig:
    """cfg with the consistency loss at CONSISTENCY_WEIGHT where the aids are on, the probe
    finds the task flat and cfg sets no consistency_weight of its own; else cfg unchanged."""
    if not cfg.flat_task_aids or cfg.consistency_weight or not probe.flat:
        return cfg
    return dataclasses.replace(cfg, consistency_weight=CONSISTENCY_WEIGHT)


def imitate(policies: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """policies [T, A], actions [T] -> [T, A]: each row's target moved onto the action taken."""
    return np.eye(policies.shape[1], dtype=policies.dtype)[actions]


def flat_obs(obs) -> np.ndarray:
    """[E, D] float64: a batched observation pytree [E, ...], each env's leaves concatenated."""
    leaves = jax.tree_util.tree_leaves(obs)
    return np.concatenate([np.asarray(x, np.float64).reshape(len(x), -1) for x in leaves], 1)


class Standardiser:
    """x [E, D] -> (x - mean) / std, with the mean and std of the rows seen until there are
    NORM_SAMPLES of them, then frozen (so a random policy keeps meaning the same policy)."""

    def __init__(self) -> None:
        self._seen: list[np.ndarray] = []
        self.mean: np.ndarray | None = None
        self.std: np.ndarray | None = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.mean is not None:
            return (x - self.mean) / self.std
        self._seen.append(x)
        seen = np.concatenate(self._seen)
        mean, std = seen.mean(0), seen.std(0) + 1e-8
        if len(seen) >= NORM_SAMPLES:
            self.mean, self.std, self._seen = mean, std, []
        return (x - mean) / std


class FlatExplorer:
    """One actor's random-policy exploration: a numpy Generator per env, seeded with (seed,
    env id), so an env's exploration does not depend on how envs are grouped into actors,
    except that `rate` reads the returns of all the actor's envs."""

    def __init__(self, num_actions: int, seed: int, env_ids) -> None:
        self.num_actions = num_actions
        self.rngs = [np.random.default_rng([int(seed), int(i), 0x5EED]) for i in env_ids]
        self.returns: collections.deque = collections.deque(maxlen=FLAT_WINDOW)
        self.worst = np.inf  # the lowest return any finished episode had
        e = len(self.rngs)
        self.policies: list = [None] * e  # env i's random policy (W [A, D], b [A]) or None
        self.norm = Standardiser()
        self.elites: list = []  # (return, policy) of random policies that beat the worst
        self._new = np.ones(e, bool)  # envs whose episode has not yet taken a step

    def new_episodes(self, envs) -> None:
        """The envs (indices) that just reset: their next step starts a new episode."""
        self._new[np.asarray(envs, int)] = True

    def observe(self, returns, envs=None) -> None:
        """Record the returns of episodes that just finished (envs: their env indices; a
        random policy whose episode beat the worst return seen becomes an elite)."""
        for k, r in enumerate(returns):
            if envs is not None and self.policies[envs[k]] is not None and r > self.worst:
                self.elites.append((float(r), self.policies[envs[k]]))
                self.elites.sort(key=lambda e: -e[0])
                del self.elites[ELITES:]
            self.returns.append(float(r))
            self.worst = min(self.worst, float(r))

    def imitated(self, env: int, ret: float) -> bool:
        """Whether env's episode, just finished with return ret, was played by a random policy
        and beat the worst return (call before `observe` records it)."""
        return self.policies[env] is not None and ret > self.worst

    @property
    def signal(self) -> float | None:
        """The share of the last FLAT_WINDOW finished episodes that returned more than the
        worst return seen; None until at least one per env (or FLAT_WINDOW) have finished."""
        n = len(self.returns)
        if n < min(len(self.rngs), FLAT_WINDOW):
            return None
        return sum(r > self.worst for r in self.returns) / n

    @property
    def rate(self) -> float:
        """The chance that a new episode is a random-policy one: 1 - signal / SIGNAL_ENOUGH,
        at least 0 (0 before a signal can be measured)."""
        s = self.signal
        return 0.0 if s is None else max(0.0, 1.0 - s / SIGNAL_ENOUGH)

    def __call__(self, actions, invalid, temperature: float, obs) -> np.ndarray:
        """actions [E] (the search's) -> [E]; invalid: [E, A] bool (True = not allowed) or
        None; obs: the batched network inputs [E, ...] the random policies read. Envs starting
        an episode play it by a random linear policy with probability `rate`."""
        if temperature <= 0:
            return np.asarray(actions)
        rate, x = self.rate, None  # x [E, D]: flattened once, when a policy needs it
        for i in np.flatnonzero(self._new):
            rng = self.rngs[i]
            self.policies[i] = None
            if rng.random() < rate:
                if obs is None:
                    raise AgentError("random-policy exploration needs the observations")
                x = flat_obs(obs) if x is None else x
                if self.elites and rng.random() < ELITE_SHARE:
                    w, b = self.elites[int(rng.integers(len(self.elites)))][1]
                    self.policies[i] = (w + ELITE_SIGMA * rng.standard_normal(w.shape),
                                        b + ELITE_SIGMA * rng.standard_normal(b.shape))
                else:
                    self.policies[i] = (rng.standard_normal((self.num_actions, x.shape[1])),
                                        rng.standard_normal(self.num_actions))
        self._new[:] = False
        playing = [i for i, p in enumerate(self.policies) if p is not None]
        if not playing:
            return np.asarray(actions)
        z = self.norm(flat_obs(obs) if x is None else x)
        out = np.array(actions, np.int32)
        for i in playing:
            w, b = self.policies[i]
            logits = w @ z[i] + b
            if invalid is not None:
                logits = np.where(invalid[i], -np.inf, logits)
            out[i] = int(np.argmax(logits))
        return out
