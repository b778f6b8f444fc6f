"""The mutable state of one live episode: env, latest observation, trajectory, last decision.

Only touched under the owner's lock (a `Session`, or one lane of a `Race`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from lab.session.agents import agent_name, planner_obstacle
from lab.session.errors import SessionError
from lab.session.validators import as_int, shown
from lab.session.views import as_path, as_pose


@dataclasses.dataclass
class LastDecision:
    """The last decision: what the agent chose, what was done, and the reward."""

    decision: Any  # lab.env.Decision
    agent_action: int
    action: int
    hand_picked: bool
    reward: float


class Episode:
    """One episode: ``trajectory`` pieces ``[n, 3]`` join into the true poses so far."""

    def __init__(self, env: Any, scene: Any, seed: int, obs: dict, info: dict):
        self.env = env
        self.scene = scene
        self.seed = seed
        self.obs = obs
        self.info = info
        self.done = False
        self.decisions = 0
        self.last: LastDecision | None = None
        self.trajectory: list[np.ndarray] = [as_pose(info["pose"])[None]]

    def advance(self, obs: dict, info: dict, reward: float, done: bool) -> None:
        self.obs, self.info = obs, info
        self.done = bool(done)
        poses = as_path(info.get("path"), 3)[1:]  # the env's path starts with the pose we had
        if poses.shape[0] == 0:
            poses = as_pose(info["pose"])[None]
        self.trajectory.append(poses)

    @property
    def steps(self) -> int:
        return int(self.info.get("steps", 0))

    def close(self) -> None:
        try:
            self.env.close()
        except Exception:
            pass


def take_decision(ep: Episode, agent: Any, goals: int, goal: int | None = None) -> dict:
    """One decision on ``ep``: ``agent`` searches, then the robot drives to its goal cell (or
    to the hand-picked ``goal``, already validated). Returns the `Session.step` summary.

    An agent that hands the planner its own obstacle map (NTS with ``planner_map="predicted"``)
    is planned on it, as `lab eval` does. SessionError (nothing changed) if the agent's goal is
    outside the grid or the episode is over.
    """
    if ep.done:
        raise SessionError("the episode is over: reset to start another")
    t0 = time.perf_counter()
    decision = agent.act(ep.obs, ep.info)
    t1 = time.perf_counter()
    try:
        agent_action = as_int(decision.action, "the agent's goal")
    except SessionError:
        raise SessionError(f"agent {agent_name(agent)!r} chose {shown(decision.action)}, "
                           "not a goal cell") from None
    if not 0 <= agent_action < goals**2:
        raise SessionError(
            f"agent {agent_name(agent)!r} chose goal {agent_action}, outside [0, {goals**2})"
        )
    action = agent_action if goal is None else goal
    obstacle = planner_obstacle(decision)
    if obstacle is None:
        obs, reward, terminated, truncated, info = ep.env.step(action)
    else:
        obs, reward, terminated, truncated, info = ep.env.unwrapped.step_goal(
            action, obstacle_map=obstacle
        )
    t2 = time.perf_counter()
    ep.advance(obs, info, reward, terminated or truncated)
    ep.decisions += 1
    ep.last = LastDecision(decision, agent_action, action, goal is not None, float(reward))
    return {
        "action": action,
        "agent_action": agent_action,
        "hand_picked": goal is not None,
        "reward": float(reward),
        "coverage_m2": float(info.get("coverage_m2", 0.0)),
        "coverage_ratio": float(info.get("coverage_ratio", 0.0)),
        "done": ep.done,
        "act_ms": 1e3 * (t1 - t0),
        "env_ms": 1e3 * (t2 - t1),
    }
