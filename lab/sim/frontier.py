"""Frontier detection (Yamauchi 1997) on the robot's own map."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

_FOUR = ndimage.generate_binary_structure(2, 1)
_EIGHT = ndimage.generate_binary_structure(2, 2)


def frontier_cells(obstacle: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Free (explored, not obstacle) cells with an unexplored 4-neighbour.

    Args:
      obstacle, explored: ``[H, W] bool``.
    Returns:
      ``[H, W] bool``.
    """
    free = explored & ~obstacle
    unknown = ~explored
    near_unknown = ndimage.binary_dilation(unknown, structure=_FOUR, border_value=0)
    return free & near_unknown


def frontier_regions(
    obstacle: np.ndarray, explored: np.ndarray, min_cells: int = 8
) -> tuple[np.ndarray, int]:
    """Frontier cells grouped into 8-connected regions, regions under `min_cells` dropped.

    Returns:
      (``[H, W] int32`` labels, 0 = none, 1..n regions), n.
    """
    labels, n = ndimage.label(frontier_cells(obstacle, explored), structure=_EIGHT)
    if n == 0:
        return labels.astype(np.int32), 0
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = sizes >= min_cells
    keep[0] = False
    remap = np.zeros(n + 1, np.int32)
    remap[keep] = np.arange(1, int(keep.sum()) + 1, dtype=np.int32)
    return remap[labels], int(keep.sum())


def closed_frontier_regions(
    obstacle: np.ndarray, explored: np.ndarray, min_cells: int
) -> tuple[np.ndarray, int]:
    """`frontier_regions` after closing the one-cell holes that the every-2nd-pixel point cloud
    leaves in far floor (each would be a frontier of its own): the frontier baseline's regions.

    Returns:
      (``[H, W] int32`` labels, 0 = none, 1..n regions), n.
    """
    closed = explored | ndimage.binary_closing(explored, structure=np.ones((3, 3), bool))
    return frontier_regions(obstacle & closed, closed, min_cells)
