"""Baseline exploration agents behind `lab.env.ExplorationAgent`: random, nearest frontier
and utility frontier; `lab.baselines.ans` (imported on its own: it needs JAX) is ANS's
learned global policy."""

from lab.baselines.frontier_agent import FrontierAgent
from lab.baselines.random_agent import RandomAgent
from lab.baselines.utility_frontier import UtilityFrontierAgent

__all__ = ["FrontierAgent", "RandomAgent", "UtilityFrontierAgent"]
