"""The random baseline: a uniformly random reachable goal cell per decision."""

from __future__ import annotations

import numpy as np

from lab.env.agent import Decision


class RandomAgent:
    """Uniform over ``info["valid_goals"]`` (all cells when none is valid)."""

    name = "random"

    def __init__(self, goals: int = 10, seed: int | None = 0):
        self.goals = int(goals)
        self._seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, obs: dict, info: dict) -> Decision:
        valid = np.asarray(info.get("valid_goals", np.ones(self.goals**2, bool)), bool)
        if valid.shape != (self.goals**2,):
            raise ValueError(
                f"valid_goals has shape {valid.shape}, expected ({self.goals**2},) "
                f"for a {self.goals}x{self.goals} goal grid"
            )
        choices = np.flatnonzero(valid) if valid.any() else np.arange(self.goals**2)
        action = int(self.rng.choice(choices))
        weights = np.zeros(self.goals**2, np.float32)
        weights[choices] = 1.0 / len(choices)
        return Decision(action=action, weights=weights)
