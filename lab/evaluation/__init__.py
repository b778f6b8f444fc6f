"""Evaluation: run agents for whole episodes and report ANS's coverage metric."""

from lab.evaluation.evaluate import evaluate, expand_scenes, run_episode
from lab.evaluation.plot import plot_curves
from lab.evaluation.registry import AGENTS, make_agent

__all__ = ["AGENTS", "evaluate", "expand_scenes", "make_agent", "plot_curves", "run_episode"]
