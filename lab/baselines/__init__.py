"""Baseline exploration agents behind `lab.env.ExplorationAgent`: random and frontier."""

from lab.baselines.frontier_agent import FrontierAgent
from lab.baselines.random_agent import RandomAgent

__all__ = ["FrontierAgent", "RandomAgent"]
