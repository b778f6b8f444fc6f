"""Frontier cells and regions on a hand-made map."""

from __future__ import annotations

import numpy as np

from lab.sim import frontier_cells, frontier_regions


def test_frontier_cells_and_regions():
    explored = np.zeros((10, 12), bool)
    obstacle = np.zeros((10, 12), bool)
    explored[2:8, 2:6] = True  # a known patch
    obstacle[2:8, 2] = True  # its left edge is a wall
    f = frontier_cells(obstacle, explored)
    # free known cells next to unknown: top and bottom rows and the right column, not the wall
    expected = np.zeros_like(f)
    expected[2, 3:6] = expected[7, 3:6] = True
    expected[2:8, 5] = True
    assert np.array_equal(f, expected)
    labels, n = frontier_regions(obstacle, explored, min_cells=1)
    assert n == 1 and (labels > 0).sum() == expected.sum()
    explored[0, 10] = True  # a lone explored speck is a tiny region, dropped
    labels, n = frontier_regions(obstacle, explored, min_cells=3)
    assert n == 1 and labels[0, 10] == 0
