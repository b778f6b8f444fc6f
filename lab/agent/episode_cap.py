"""A length cap for episodes of envs that may never end on their own.

Gymnasium registers some tasks without a time limit (CliffWalking-v1: a fall off the cliff
sends the agent back to the start without ending the episode), and a hand-made env may have
none. There one episode can run for the whole budget, so the actor records no return and
the explorer sees no signal, and a greedy policy that walks into a wall never brings its
evaluation back. `fit` and `evaluate` therefore cut such episodes (as truncation, so the
value bootstraps) at `DEFAULT_EPISODE_CAP` steps unless they are given a cap; an env with
its own TimeLimit keeps its limit and gets no second one.
"""

from __future__ import annotations

import numbers

import gymnasium as gym

from lab.agent.types import AgentError

# Box2D's and most MuJoCo tasks' own limit; 5x classic control's longest (500).
DEFAULT_EPISODE_CAP = 1_000


def has_time_limit(env: gym.Env) -> bool:
    """True if a TimeLimit wrapper, or the env's spec, already ends its episodes."""
    e = env
    while isinstance(e, gym.Wrapper):
        if isinstance(e, gym.wrappers.TimeLimit):
            return True
        e = e.env
    spec = getattr(env, "spec", None)
    return spec is not None and spec.max_episode_steps is not None


def episode_cap(env: gym.Env, max_episode_steps: int | None = None) -> int | None:
    """The actor's cap for `env`'s episodes: None means no cap.

    max_episode_steps: None (auto): no cap where the env has its own time limit, else
    `DEFAULT_EPISODE_CAP`; 0: never cut; n > 0: cut at n steps.
    """
    if max_episode_steps is None:
        return None if has_time_limit(env) else DEFAULT_EPISODE_CAP
    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, numbers.Integral) \
            or max_episode_steps < 0:
        raise AgentError(f"max_episode_steps must be None or an integer >= 0, "
                         f"got {max_episode_steps!r}")
    return int(max_episode_steps) or None
