"""Exploration while acting: ez-greedy options and random-policy episodes.

Options ("ez-greedy", Dabney, Ostrovski & Barreto 2021): with probability epsilon an env that
is not already exploring starts an *option*: one uniformly random legal action, repeated for n
steps with n drawn from a zeta (power-law) distribution, P(n) ~ n^-mu on 1..max_repeat.
Per-step random actions cancel out, so in tasks whose reward needs momentum (Acrobot,
MountainCar) a per-step-random policy never reaches the goal; repeated actions at every time
scale do (measured: a uniform-random policy on Acrobot-v1 reaches the goal in 0/30 episodes with
one action per step, 16-18/30 when each action is held 4-8 steps).

Random-policy episodes (parameter-space noise in its simplest form; Plappert et al. 2018, and
the per-episode consistency of Osband et al. 2016's deep exploration): the whole episode is
played by a random linear policy of the standardised observation z, a = argmax_legal(W z + b),
W [A, D] and b [A] standard normal, drawn at the episode's start. A policy that depends on the
state can pump energy, which no sequence of state-blind options does for long. A random
policy whose episode beats the worst return seen becomes an *elite* (the best ELITES are kept);
a share ELITE_SHARE (1/2) of the later random-policy episodes replay an elite with Gaussian
noise (ELITE_SIGMA) on its weights, a step of random search in policy space (as in Mania et
al. 2018's ARS), so one lucky policy gives many successes to learn from. Share of episodes
reaching the goal at the full rate, 3 seeds x 100 episodes (`benchmarks/explore_probe.py`):
MountainCar-v0 options 0-2%, fresh random policies 6-28%, with elites 16-24% in episodes 1-50
and 36-58% in 51-100; Acrobot-v1 options 14-36%, fresh 22-34%, with elites 36-58%.
z = (x - mean) / std with the mean and std of the first NORM_SAMPLES observations the random
policies see, then frozen. The actor makes a random-policy episode that beat the worst return
(`Explorer.imitated`) a demonstration: `SearchConfig.explore_imitate` of each step's policy
target moves onto the action taken (self-imitation, as in Oh et al. 2018).

The search's action is kept whenever neither explores, so the agent acts on what it has learned
between bursts of consistent exploration. Greedy acting (temperature 0, as in evaluation)
never explores.

Options at `SearchConfig.explore_epsilon` run always; exploration at `explore_when_flat` only
while an actor's returns are *flat*: of its last FLAT_WINDOW finished episodes (at least one
per env), the share that returned more than the worst return it has ever seen (the reward
signal) is below 1/2, the rate falling linearly from explore_when_flat at no signal to 0 at
1/2. It is the probability that a new episode is a random-policy episode
(`explore_flat_policy="linear"`, the default) or, with "options", the options' start rate.
Acrobot and MountainCar time out at their worst return until the goal is reached, so they
explore until the agent reaches it in half its episodes; CartPole's returns beat its first,
short episodes, so it never does (not even once every episode lasts the full 500 steps).
"""

from __future__ import annotations

import collections
from typing import NamedTuple

import jax
import numpy as np

from lab.agent.types import AgentError

NORM_SAMPLES = 1_000  # observations whose mean and std standardise the random policies' input
ELITES = 8  # random policies kept because their episode beat the worst return
ELITE_SIGMA = 0.5  # std of the noise added to an elite's weights when it is replayed
ELITE_SHARE = 0.5  # share of random-policy episodes that replay an elite, once there is one
FLAT_WINDOW = 20  # finished episodes an actor looks back on for a reward signal
SIGNAL_ENOUGH = 0.5  # share of them beating the worst return at which flat exploration stops


class ExploreState(NamedTuple):
    action: np.ndarray  # [E] int32 the action an option repeats
    remaining: np.ndarray  # [E] int32 steps left in the option (0: not exploring)


def initial_state(num_envs: int) -> ExploreState:
    return ExploreState(np.zeros(num_envs, np.int32), np.zeros(num_envs, np.int32))


def zeta_durations(
    rng: np.random.Generator, size: int, mu: float = 2.0, max_repeat: int = 100
) -> np.ndarray:
    """[size] int32 durations n in 1..max_repeat with P(n) proportional to n^-mu."""
    n = np.arange(1, max_repeat + 1, dtype=np.float64)
    p = n**-mu
    return rng.choice(max_repeat, size=size, p=p / p.sum()).astype(np.int32) + 1


def _random_legal(u: np.ndarray, legal: np.ndarray) -> np.ndarray:
    """The legal action with the largest uniform draw per row; u, legal [E, A] -> [E] (a row
    without a legal action gives 0)."""
    return np.argmax(np.where(legal, u + 1e-9, 0.0), axis=1).astype(np.int32)


class Draws(NamedTuple):
    """One step's random numbers: start [E] uniform, action [E, A] uniform, duration [E]."""

    start: np.ndarray
    action: np.ndarray
    duration: np.ndarray


def draw(
    rng: np.random.Generator, num_envs: int, num_actions: int, mu: float, max_repeat: int
) -> Draws:
    return Draws(
        rng.random(num_envs),
        rng.random((num_envs, num_actions)),
        zeta_durations(rng, num_envs, mu, max_repeat),
    )


def extended_epsilon(
    state: ExploreState,
    draws: Draws,
    actions: np.ndarray,
    epsilon: float,
    legal: np.ndarray | None = None,
) -> tuple[np.ndarray, ExploreState]:
    """The actions to take [E] and the next state (pure: the randomness comes in `draws`).

    actions: [E] the search's actions; legal: [E, A] bool or None (all legal). An option whose
    action became illegal ends; a new option starts with probability epsilon where none runs.
    """
    e, a = draws.action.shape
    legal = np.ones((e, a), bool) if legal is None else np.asarray(legal, bool)
    running = (state.remaining > 0) & legal[np.arange(e), state.action]
    start = ~running & (draws.start < epsilon)
    action = np.where(start, _random_legal(draws.action, legal), state.action).astype(np.int32)
    remaining = np.where(start, draws.duration, np.where(running, state.remaining, 0))
    out = np.where(remaining > 0, action, np.asarray(actions)).astype(np.int32)
    return out, ExploreState(action, np.maximum(remaining - 1, 0).astype(np.int32))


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


class Explorer:
    """One actor's `ExploreState` and a numpy Generator per env, seeded with (seed, env id),
    so an env's exploration does not depend on how envs are grouped into actors, except that
    `flat_rate` reads the returns of all the actor's envs."""

    def __init__(self, num_actions: int, seed: int, env_ids) -> None:
        self.num_actions = num_actions
        self.state = initial_state(len(env_ids))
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

    def flat_rate(self, search) -> float:
        """explore_when_flat x (1 - signal / SIGNAL_ENOUGH), at least 0 (0 before a signal
        can be measured)."""
        s = self.signal
        if s is None or search.explore_when_flat <= 0.0:
            return 0.0
        return search.explore_when_flat * max(0.0, 1.0 - s / SIGNAL_ENOUGH)

    def _random_policies(self, actions, invalid, rate: float, obs) -> np.ndarray:
        """Envs starting an episode play it by a random linear policy with probability rate;
        -> actions [E] with those envs' policy actions."""
        x = None  # [E, D], flattened once, when a policy needs it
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
            return actions
        z = self.norm(flat_obs(obs) if x is None else x)
        out = np.array(actions, np.int32)
        for i in playing:
            w, b = self.policies[i]
            logits = w @ z[i] + b
            if invalid is not None:
                logits = np.where(invalid[i], -np.inf, logits)
            out[i] = int(np.argmax(logits))
        return out

    def __call__(self, actions, invalid, search, temperature: float, obs=None) -> np.ndarray:
        """actions [E] -> [E]; invalid: [E, A] bool (True = not allowed) or None; obs: the
        batched network inputs [E, ...] (random policies read them); search: the SearchConfig
        (explore_epsilon, explore_when_flat by `flat_rate` and explore_flat_policy,
        explore_mu, explore_max_repeat, explore_anneal: epsilon x temperature)."""
        flat = self.flat_rate(search) if temperature > 0 else 0.0  # 0: greedy evaluation
        if search.explore_flat_policy == "linear":
            if search.explore_when_flat > 0.0 and temperature > 0:
                actions = self._random_policies(actions, invalid, flat, obs)
            flat = 0.0  # spent on whole episodes, not on options
        epsilon = max(search.explore_epsilon, flat)
        epsilon = epsilon if temperature > 0 else 0.0
        if search.explore_anneal:
            epsilon *= min(float(temperature), 1.0)
        if epsilon <= 0.0 and not self.state.remaining.any():
            return np.asarray(actions)
        per_env = [
            draw(r, 1, self.num_actions, search.explore_mu, search.explore_max_repeat)
            for r in self.rngs
        ]
        draws = Draws(*(np.concatenate(x) for x in zip(*per_env)))
        legal = None if invalid is None else ~np.asarray(invalid, bool)
        out, self.state = extended_epsilon(self.state, draws, np.asarray(actions), epsilon, legal)
        return out
