"""The one small interface every exploration agent implements (random, frontier, NTS)."""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import numpy as np


@dataclasses.dataclass
class Decision:
    """What an agent decided for one high-level step.

    Attributes:
      action: goal cell index in ``[0, G*G)`` (row-major over the goal grid).
      weights: ``[G*G] float32`` action weights (search visit distribution), or None.
      value: the agent's value estimate, or None.
      tree: a plain-array view of the search tree (``lab.agent.TreeView``), or None.
      extras: anything else worth showing (e.g. the predicted map ``[2, M, M]``).
    """

    action: int
    weights: np.ndarray | None = None
    value: float | None = None
    tree: Any = None
    extras: dict[str, Any] = dataclasses.field(default_factory=dict)


class ExplorationAgent(Protocol):
    """Chooses goal cells for `ExplorationEnv` in goal mode."""

    name: str

    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None:
        """Called after every ``env.reset``."""

    def act(self, obs: dict, info: dict) -> Decision:
        """Choose the next goal cell from the latest observation and info."""
