"""Fast-marching geodesic distance and ANS's short-term goal, as pure functions on arrays."""

from __future__ import annotations

import math

import numpy as np
import numpy.ma as ma
import skfmm

BIG = 1e6  # distance of masked or unreached cells
STEP_CELLS = 5  # ANS's short-term-goal radius (25 cm)


def fmm_distance(traversible: np.ndarray, goal: tuple[int, int], narrow: float = 0.0
                 ) -> np.ndarray:
    """Geodesic distance in cells from `goal` over traversible cells (scikit-fmm, order 2).

    With ``narrow > 0`` only cells closer than `narrow` are computed (the rest are BIG); the
    march accepts cells in increasing distance, so those values equal the full computation's.

    Args:
      traversible: ``[H, W] bool``.
      goal: (row, col), forced traversible.
    Returns:
      ``[H, W] float64``, 0 at the goal, BIG where masked or unreached.
    """
    phi = np.ones(traversible.shape, np.float64)
    phi[goal] = 0.0
    mask = ~traversible
    mask[goal] = False
    d = skfmm.distance(ma.MaskedArray(phi, mask), dx=1, narrow=narrow)
    return np.ascontiguousarray(ma.filled(d, BIG), np.float64)


def _patch_masks(dr: float, dc: float, step: int) -> tuple[np.ndarray, np.ndarray]:
    """ANS's `get_mask` / `get_dist`: cells within `step` of the fractional position."""
    size = 2 * step + 1
    ii = np.arange(size)[:, None] + 0.5 - (step + dr)
    jj = np.arange(size)[None, :] + 0.5 - (step + dc)
    r = np.sqrt(ii**2 + jj**2)  # [size, size]
    mask = r <= step
    dist = np.where(mask, np.maximum(5.0, r), 1e-10)
    return mask, dist


def short_term_goal(dist: np.ndarray, traversible: np.ndarray, r: float, c: float,
                    step: int = STEP_CELLS) -> tuple[float, float, bool]:
    """The cell within `step` cells that most reduces the distance per unit of local path.

    ANS's `FMMPlanner.get_short_term_goal`: the decrease of the goal distance over the patch,
    divided by a local FMM distance from the robot (at least 4 cells), implausible jumps
    (decrease > 1.5 x the straight-line distance) discarded.

    Args:
      dist: ``[H, W]`` distance to the goal (BIG where unreachable).
      traversible: ``[H, W] bool``.
      r, c: robot position in (fractional) cell units.
    Returns:
      (row, col) of the short-term goal's centre in cell units, and ``replan`` (True when no
      cell in the patch gets closer to the goal).
    """
    H, W = dist.shape
    ri, ci = int(math.floor(r)), int(math.floor(c))
    mask, dmask = _patch_masks(r - ri, c - ci, step)
    size = 2 * step + 1
    sub = np.full((size, size), BIG)
    trav = np.zeros((size, size), bool)
    r0, c0 = ri - step, ci - step
    a0, a1 = max(r0, 0), min(r0 + size, H)
    b0, b1 = max(c0, 0), min(c0 + size, W)
    sub[a0 - r0:a1 - r0, b0 - c0:b1 - c0] = dist[a0:a1, b0:b1]
    trav[a0 - r0:a1 - r0, b0 - c0:b1 - c0] = traversible[a0:a1, b0:b1]
    sub = np.where(mask, sub, BIG)
    sub = sub - sub[step, step]
    sub[sub / dmask < -1.5] = 1.0
    local = fmm_distance(trav, (step, step))
    reached = local < BIG
    local = np.where(reached, local, (local[reached].max() + 1.0))
    local = np.maximum(local, 4.0)
    sub = sub / local
    sub[sub < -1.5] = 1.0
    k = int(np.argmin(sub))
    si, sj = divmod(k, size)
    replan = bool(sub[si, sj] > -1e-4)
    return r0 + si + 0.5, c0 + sj + 0.5, replan
