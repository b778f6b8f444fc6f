"""Temporally-extended epsilon exploration ("ez-greedy", Dabney, Ostrovski & Barreto 2021).

With probability epsilon an env that is not already exploring starts an *option*: one uniformly
random legal action, repeated for n steps with n drawn from a zeta (power-law) distribution,
P(n) ~ n^-mu on 1..max_repeat. Per-step random actions cancel out, so in tasks whose reward
needs momentum (Acrobot, MountainCar) a per-step-random policy never reaches the goal; repeated
actions at every time scale do (measured: a uniform-random policy on Acrobot-v1 reaches the goal
in 0/30 episodes with one action per step, 16-18/30 when each action is held 4-8 steps).

The search's action is kept whenever no option runs, so the agent acts greedily on what it has
learned between bursts of consistent exploration. Greedy acting (temperature 0, as in
evaluation) never explores.

Options at `SearchConfig.explore_epsilon` run always; those at `explore_when_flat` only while
an actor's returns are *flat*: of its last FLAT_WINDOW finished episodes (at least one per env),
the share that returned more than the worst return it has ever seen (the reward signal) is
below 1/2, the rate falling linearly from explore_when_flat at no signal to 0 at 1/2. Acrobot
and MountainCar time out at their worst return until the goal is reached, so they explore until
the agent reaches it in half its episodes; CartPole's returns beat its first, short episodes,
so it never does (not even once every episode lasts the full 500 steps).
"""

from __future__ import annotations

import collections
from typing import NamedTuple

import numpy as np

FLAT_WINDOW = 20  # finished episodes an actor looks back on for a reward signal
SIGNAL_ENOUGH = 0.5  # share of them beating the worst return at which flat options stop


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

    def observe(self, returns) -> None:
        """Record the returns of episodes that just finished."""
        for r in returns:
            self.returns.append(float(r))
            self.worst = min(self.worst, float(r))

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

    def __call__(self, actions, invalid, search, temperature: float) -> np.ndarray:
        """actions [E] -> [E]; invalid: [E, A] bool (True = not allowed) or None; search: the
        SearchConfig (explore_epsilon, explore_when_flat by `flat_rate`, explore_mu,
        explore_max_repeat, explore_anneal: epsilon x temperature)."""
        epsilon = max(search.explore_epsilon, self.flat_rate(search))
        epsilon = epsilon if temperature > 0 else 0.0  # 0: greedy evaluation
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
