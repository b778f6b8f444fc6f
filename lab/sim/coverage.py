"""ANS's coverage metric: explored area that is also explorable."""

from __future__ import annotations

import numpy as np

from lab.scenes.scene import RESOLUTION

CELL_AREA = RESOLUTION**2  # 0.0025 m^2
REWARD_SCALE = 0.02  # reward per new m^2
CURVE_EVERY = 25  # low-level steps between coverage-curve samples


def coverage_m2(explored: np.ndarray, explorable: np.ndarray, res: float = RESOLUTION) -> float:
    """Cov = res^2 * sum(explored AND explorable), in m^2.

    Args:
      explored, explorable: ``[H, W] bool``.
    """
    return float(np.count_nonzero(explored & explorable)) * res * res


def coverage_ratio(explored: np.ndarray, explorable: np.ndarray) -> float:
    """%Cov = Cov / (res^2 * sum(explorable)), in [0, 1]."""
    total = np.count_nonzero(explorable)
    if total == 0:
        raise ValueError("coverage ratio is undefined for a scene with no explorable cells")
    return float(np.count_nonzero(explored & explorable)) / float(total)
