"""Fast-marching geodesic distance and ANS's short-term goal, as pure functions on arrays."""

from __future__ import annotations

import math
import sys

import numba
import numpy as np
import numpy.ma as ma
import skfmm

try:
    from skfmm.cfmm import cFastMarcher as _cFastMarcher
except ImportError:  # pragma: no cover - other scikit-fmm layouts
    _cFastMarcher = None

BIG = 1e6  # distance of masked or unreached cells
NARROW_MARGIN = 2.0  # cells; see `fmm_distance`
_MASK = 3  # scikit-fmm's flag for masked points
_DX = np.array([1.0, 1.0])
_FLOAT_MAX = sys.float_info.max
STEP_CELLS = 5  # ANS's short-term-goal radius (25 cm)


def fmm_distance(traversible: np.ndarray, goal: tuple[int, int], narrow: float = 0.0) -> np.ndarray:
    """Geodesic distance in cells from `goal` over traversible cells (scikit-fmm, order 2).

    With ``narrow > 0`` the march stops at distance `narrow` (the rest is BIG). It accepts cells
    in increasing distance, but scikit-fmm drops a cell whose *first* tentative value exceeds
    `narrow`, and a first tentative value is at most one cell above the final one, so values
    below ``narrow - NARROW_MARGIN`` equal the full computation's (tests check it).

    Args:
      traversible: ``[H, W] bool``.
      goal: (row, col), forced traversible.
    Returns:
      ``[H, W] float64``, 0 at the goal, BIG where masked or unreached.
    """
    phi = np.ones(traversible.shape, np.float64)
    phi[goal] = 0.0
    if _cFastMarcher is not None:
        # scikit-fmm's own kernel with the arguments `skfmm.distance` builds for a masked
        # array (checked equal in the tests); skips the per-call masked-array overhead.
        flag = np.where(traversible, 0, _MASK).astype(np.int64)
        flag[goal] = 0
        d = _cFastMarcher(
            phi, _DX, flag, None, np.zeros(phi.shape, np.int64), 0, 0, 2, float(narrow), 0
        )
        d[d == _FLOAT_MAX] = BIG
        d[flag == _MASK] = BIG
        return d
    mask = ~traversible
    mask[goal] = False
    d = skfmm.distance(ma.MaskedArray(phi, mask), dx=1, narrow=narrow)
    return np.ascontiguousarray(ma.filled(d, BIG), np.float64)


def fmm_distance_reference(
    traversible: np.ndarray, goal: tuple[int, int], narrow: float = 0.0
) -> np.ndarray:
    """`fmm_distance` through the public `skfmm.distance` API (for tests)."""
    phi = np.ones(traversible.shape, np.float64)
    phi[goal] = 0.0
    mask = ~traversible
    mask[goal] = False
    d = skfmm.distance(ma.MaskedArray(phi, mask), dx=1, narrow=narrow)
    return np.ascontiguousarray(ma.filled(d, BIG), np.float64)


@numba.njit(cache=True, nogil=True)
def _patch_scores(dist, traversible, r, c, step, sub, trav):
    """Fill the patch's distance decrease ``sub`` (ANS's masked, jump-filtered subset) and its
    traversible cells ``trav``; returns the patch's top-left cell."""
    H, W = dist.shape
    ri = int(math.floor(r))
    ci = int(math.floor(c))
    dr = r - ri
    dc = c - ci
    size = 2 * step + 1
    r0 = ri - step
    c0 = ci - step
    centre = dist[ri, ci] if (0 <= ri < H and 0 <= ci < W) else BIG
    for i in range(size):
        for j in range(size):
            a = r0 + i
            b = c0 + j
            inside = 0 <= a < H and 0 <= b < W
            trav[i, j] = traversible[a, b] if inside else False
            rr = math.sqrt((i + 0.5 - (step + dr)) ** 2 + (j + 0.5 - (step + dc)) ** 2)
            if rr <= step:  # ANS's get_mask / get_dist
                v = (dist[a, b] if inside else BIG) - centre
                dm = max(5.0, rr)
            else:
                v = BIG - centre
                dm = 1e-10
            if v / dm < -1.5:
                v = 1.0
            sub[i, j] = v
    return r0, c0


def short_term_goal(
    dist: np.ndarray, traversible: np.ndarray, r: float, c: float, step: int = STEP_CELLS
) -> tuple[float, float, bool]:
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
    size = 2 * step + 1
    sub = np.empty((size, size), np.float64)
    trav = np.empty((size, size), np.bool_)
    r0, c0 = _patch_scores(dist, traversible, float(r), float(c), step, sub, trav)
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
