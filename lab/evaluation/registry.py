"""Agents by name: "random", "frontier" and (lazily, from `lab.nts`) "nts"."""

from __future__ import annotations

from typing import Any

AGENTS = ("random", "frontier", "nts")


def make_agent(name: str, **kw: Any):
    """Build an `ExplorationAgent` by name.

    Args:
      name: "random", "frontier" or "nts".
      kw: ``goals`` (G, default 10), ``seed`` (random/frontier), ``checkpoint`` (nts; None
        = the shipped one). Unused keys are ignored.
    Raises:
      ValueError for an unknown name or an NTS checkpoint that cannot be loaded.
    """
    goals = int(kw.get("goals") or 10)
    if name == "random":
        from lab.baselines import RandomAgent

        return RandomAgent(goals=goals, seed=kw.get("seed", 0))
    if name == "frontier":
        from lab.baselines import FrontierAgent

        return FrontierAgent(goals=goals, seed=kw.get("seed", 0))
    if name == "nts":
        try:
            from lab import nts
        except ModuleNotFoundError as e:
            raise ValueError(f"the NTS agent is not available ({e})") from None
        from lab.agent import CheckpointError

        try:
            return nts.make_agent(checkpoint=kw.get("checkpoint"), goals=goals)
        except CheckpointError as e:  # one clear line on the CLI, not a traceback
            raise ValueError(f"cannot load the NTS agent: {e}") from None
    raise ValueError(f"unknown agent {name!r}; choose one of {', '.join(AGENTS)}")
