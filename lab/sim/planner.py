"""ANS's FMM planner on the robot's own map, replanned every step, computed only when needed.

Traversible = NOT dilate(obstacle, robot footprint) AND NOT collision, OR visited: the cells the
robot's centre passed through (it fitted there; this includes the robot's own cell, which ANS's
start patch is for). The footprint is the exact configuration-space dilation for the 0.1 m disk
(see `footprint_offsets`), not ANS's one-cell disk, so that a planned path is drivable. The goal
distance is scikit-fmm's on the masked grid; each step the short-term goal within 5 cells is
chosen as ANS does and the 15 deg local policy turns or moves.

Why caching the distance field is exact (the decision equals replanning from scratch every
step). Fast marching accepts cells in increasing distance and computes each one from
already accepted, smaller axis neighbours (at most two cells away, for the second-order
stencil). The step's decision only reads the cells of the robot's patch that are closer to the
goal than the robot (the others can never be the short-term goal, and the ``replan`` test
only asks whether a closer cell exists); call them the seeds.

- Cells that became traversible (visited) can lower distances, but never below ``m``, the
  smallest old distance of their neighbours; every cell below ``m`` keeps its value. So the
  cache stays valid while the robot's distance is below the smallest such ``m`` since the
  last computation (also the narrow band's bound).
- Cells that became blocked (new obstacles, collisions) only raise distances, and a cell's
  value changes only if its domain of dependence (itself, its smaller axis neighbours within
  two cells, theirs, and so on) holds a blocked cell. Each step walks the seeds' domain of
  dependence in the cached field and recomputes only if it meets a cell blocked since the
  last computation.

The same argument makes a narrow band (stop marching past the robot's distance plus a margin,
see `fmm_distance`) and a crop to the cells that band can reach exact.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
from scipy import ndimage

from lab.scenes.scene import ROBOT_RADIUS
from lab.sim.fmm import BIG, NARROW_MARGIN, STEP_CELLS, fmm_distance, short_term_goal
from lab.sim.motion import FORWARD, TURN_LEFT, TURN_RIGHT

TURN_THRESHOLD = math.radians(15.0)
REACHED_CELLS = 5.0  # geodesic distance at which the goal counts as reached (25 cm)
_FOUR = ndimage.generate_binary_structure(2, 1)


def footprint_offsets(radius_cells: float) -> np.ndarray:
    """Cell offsets whose square lies within `radius_cells` of a cell centre.

    A robot centred in a cell overlaps an obstacle cell at offset (a, b) exactly when this
    holds, so dilating obstacles by these offsets is the exact configuration-space obstacle.

    Returns:
      ``[K, 2] int64`` (drow, dcol).
    """
    n = int(math.ceil(radius_cells + 0.5))
    out = []
    for a in range(-n, n + 1):
        for b in range(-n, n + 1):
            qa, qb = max(abs(a) - 0.5, 0.0), max(abs(b) - 0.5, 0.0)
            if qa * qa + qb * qb < radius_cells * radius_cells:
                out.append((a, b))
    return np.asarray(out, np.int64)


@numba.njit(cache=True, nogil=True)
def _block(cells, offsets, count, collision, forced, trav, collide, changed):
    """Add obstacle (collide=False, dilated) or collision (collide=True) cells.

    Returns: number of cells that became untraversible, written to ``changed``.
    """
    H, W = trav.shape
    n = 0
    for k in range(cells.shape[0]):
        i, j = cells[k, 0], cells[k, 1]
        if collide:
            if 0 <= i < H and 0 <= j < W and not collision[i, j]:
                collision[i, j] = True
                if trav[i, j] and not forced[i, j]:
                    trav[i, j] = False
                    if n < changed.shape[0]:
                        changed[n, 0] = i
                        changed[n, 1] = j
                    n += 1
            continue
        for o in range(offsets.shape[0]):
            a = i + offsets[o, 0]
            b = j + offsets[o, 1]
            if 0 <= a < H and 0 <= b < W:
                count[a, b] += 1
                if count[a, b] == 1 and trav[a, b] and not forced[a, b]:
                    trav[a, b] = False
                    if n < changed.shape[0]:
                        changed[n, 0] = a
                        changed[n, 1] = b
                    n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _force(cells, forced, trav, changed):
    """Force `cells` traversible; returns the number that changed."""
    H, W = trav.shape
    n = 0
    for k in range(cells.shape[0]):
        a = cells[k, 0]
        b = cells[k, 1]
        if 0 <= a < H and 0 <= b < W and not forced[a, b]:
            forced[a, b] = True
            if not trav[a, b]:
                trav[a, b] = True
                if n < changed.shape[0]:
                    changed[n, 0] = a
                    changed[n, 1] = b
                n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _min_near(dist, cells, n, radius):
    """Smallest distance within `radius` cells (Chebyshev) of the first `n` cells."""
    H, W = dist.shape
    m = np.inf
    for k in range(n):
        for da in range(-radius, radius + 1):
            for db in range(-radius, radius + 1):
                a = cells[k, 0] + da
                b = cells[k, 1] + db
                if 0 <= a < H and 0 <= b < W and dist[a, b] < m:
                    m = dist[a, b]
    return m


def nearest_in(
    mask: np.ndarray, target: tuple[float, float], region: tuple[int, int, int, int] | None = None
) -> tuple[int, int] | None:
    """The True cell of `mask` whose centre is nearest to `target` (fractional row, col).

    Args:
      mask: ``[H, W] bool``.
      region: (row0, row1, col0, col1) half-open window to search, or None for all.
    Returns:
      (row, col), or None when the window holds no True cell. Ties go to the first cell in
      row-major order.
    """
    r0 = c0 = 0
    if region is not None:
        r0, c0 = max(region[0], 0), max(region[2], 0)
        mask = mask[r0 : max(region[1], 0), c0 : max(region[3], 0)]
    rows, cols = np.nonzero(mask)
    if len(rows) == 0:
        return None
    rows, cols = rows + r0, cols + c0
    k = int(np.argmin((rows + 0.5 - target[0]) ** 2 + (cols + 0.5 - target[1]) ** 2))
    return int(rows[k]), int(cols[k])


@numba.njit(cache=True, nogil=True)
def _dependence_hits(dist, pending, stamp, cur, r0, c0, size, d_robot, stack):
    """Does the domain of dependence of the patch cells closer than `d_robot` hold a pending
    (blocked since the last computation) cell?

    Args:
      dist: ``[H, W]`` cached distances; pending: ``[H, W] bool``; stamp: ``[H, W] int32``
        visit marks (cells equal to `cur` are visited); stack: ``[H*W] int64`` scratch.
    """
    H, W = dist.shape
    top = 0
    for a in range(r0, r0 + size):
        for b in range(c0, c0 + size):
            if 0 <= a < H and 0 <= b < W and dist[a, b] <= d_robot and stamp[a, b] != cur:
                if pending[a, b]:
                    return True
                stamp[a, b] = cur
                stack[top] = a * W + b
                top += 1
    while top > 0:
        top -= 1
        a = stack[top] // W
        b = stack[top] % W
        v = dist[a, b]
        for k in range(8):
            step = 1 if k < 4 else 2
            d = k % 4
            da = step if d == 0 else (-step if d == 1 else 0)
            db = step if d == 2 else (-step if d == 3 else 0)
            y = a + da
            x = b + db
            if 0 <= y < H and 0 <= x < W and dist[y, x] < v and stamp[y, x] != cur:
                if pending[y, x]:
                    return True
                stamp[y, x] = cur
                stack[top] = y * W + x
                top += 1
    return False


@numba.njit(cache=True, nogil=True)
def _descend(dist, i, j, max_len):
    """``[n, 2] int64`` cells of the steepest 8-neighbour descent from (i, j)."""
    H, W = dist.shape
    out = np.empty((max_len + 1, 2), np.int64)
    out[0, 0] = i
    out[0, 1] = j
    n = 1
    for _ in range(max_len):
        if dist[i, j] <= 0.0:
            break
        best = dist[i, j]
        bi, bj = i, j
        for da in range(-1, 2):
            for db in range(-1, 2):
                a = i + da
                b = j + db
                if 0 <= a < H and 0 <= b < W and dist[a, b] < best:
                    best = dist[a, b]
                    bi, bj = a, b
        if bi == i and bj == j:
            break
        i, j = bi, bj
        out[n, 0] = i
        out[n, 1] = j
        n += 1
    return out[:n]


@dataclasses.dataclass(frozen=True)
class PlanStep:
    """One step of the planner.

    Attributes:
      action: 0 left, 1 right, 2 forward, or -1 when the goal is reached or given up.
      stg: short-term goal (x, y) in metres, or None.
      distance: geodesic distance robot -> goal in metres (inf when unreachable).
      reached: within REACHED_CELLS of the goal.
      replan: no cell near the robot gets closer to the goal (a blocked goal).
    """

    action: int
    stg: tuple[float, float] | None
    distance: float
    reached: bool
    replan: bool


class Planner:
    """The planner's state: traversible map, goal and cached distance field.

    Attributes:
      traversible, collision, forced: ``[H, W] bool``.
      goal: (row, col) or None.
      recomputes: number of FMM computations so far (for the benchmark).
    """

    def __init__(
        self,
        shape: tuple[int, int],
        origin: tuple[float, float],
        res: float,
        radius: float = ROBOT_RADIUS,
    ):
        self.shape = (int(shape[0]), int(shape[1]))
        self.origin = (float(origin[0]), float(origin[1]))
        self.res = float(res)
        self.offsets = footprint_offsets(radius / res)
        self.traversible = np.ones(self.shape, bool)
        self.collision = np.zeros(self.shape, bool)
        self.forced = np.zeros(self.shape, bool)
        self._count = np.zeros(self.shape, np.int32)
        self._changed = np.zeros((16384, 2), np.int64)
        self.goal: tuple[int, int] | None = None
        self.dist: np.ndarray | None = None  # [H, W] cells
        self._exact_below = -np.inf  # cached distances below this equal a fresh computation
        self._pending = np.zeros(self.shape, bool)  # blocked since the last computation
        self._pending_cells: list[np.ndarray] = []
        self._stamp = np.zeros(self.shape, np.int32)
        self._stamp_id = 0
        self._stack = np.zeros(self.shape[0] * self.shape[1], np.int64)
        self.recomputes = 0
        self.dependence_checks = 0
        self.version = 0  # bumped whenever `traversible` changes
        self._labels: np.ndarray | None = None
        self._labels_version = -1

    # -- map updates -------------------------------------------------------------------
    def cell_of(self, x: float, y: float) -> tuple[float, float]:
        """Fractional (row, col) of a metric point, clamped into the grid (a drifting sensor
        pose may leave it)."""
        r = (y - self.origin[1]) / self.res
        c = (x - self.origin[0]) / self.res
        h, w = self.shape
        return min(max(r, 0.0), h - 1e-6), min(max(c, 0.0), w - 1e-6)

    def add_obstacles(self, cells: np.ndarray) -> None:
        """Cells ``[n, 2]`` newly seen as obstacle (dilated by the robot footprint)."""
        self._block(cells, collision=False)

    def add_collisions(self, cells: np.ndarray) -> None:
        """Cells ``[n, 2]`` marked by a collision (not dilated, as ANS)."""
        self._block(cells, collision=True)

    def _block(self, cells: np.ndarray, collision: bool) -> None:
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        n = _block(
            cells, self.offsets, self._count, self.collision, self.forced, self.traversible,
            collision, self._changed,
        )
        self._apply(n, blocked=True)

    def add_visited(self, cells: np.ndarray) -> None:
        """Cells ``[n, 2]`` the robot's centre passed through become traversible."""
        self._apply(
            _force(
                np.asarray(cells, np.int64).reshape(-1, 2),
                self.forced,
                self.traversible,
                self._changed,
            ),
            blocked=False,
        )

    def unforce(self, cells: np.ndarray) -> None:
        """Cells ``[n, 2]`` lose the visited override: the robot's centre passed through them
        once, but it has just collided trying to enter them again (from a slightly different
        sub-cell position), so their collision or obstacle marks count again. Without this a
        robot pinned against a wall beside its own earlier path re-plans the same forward step
        for the rest of the episode."""
        cells = np.asarray(cells, np.int64).reshape(-1, 2)
        H, W = self.shape
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < H) & (cells[:, 1] >= 0) & (cells[:, 1] < W)
        cells = np.unique(cells[inside], axis=0)
        cells = cells[self.forced[cells[:, 0], cells[:, 1]]] if len(cells) else cells
        if not len(cells):
            return
        self.forced[cells[:, 0], cells[:, 1]] = False
        i, j = cells[:, 0], cells[:, 1]
        block = self.collision[i, j] | (self._count[i, j] > 0)
        cells = cells[block]
        self.traversible[cells[:, 0], cells[:, 1]] = False
        n = len(cells)
        if n > len(self._changed):
            self._changed = np.zeros((2 * n, 2), np.int64)
        self._changed[:n] = cells
        self._apply(n, blocked=True)

    def _apply(self, n: int, blocked: bool) -> None:
        if n:
            self.version += 1
        if n == 0 or self.dist is None:
            return
        if n > len(self._changed):  # overflowed the scratch: give up the cache
            self._exact_below = -np.inf
            self._changed = np.zeros((2 * n, 2), np.int64)
            return
        if blocked:
            cells = self._changed[:n].copy()
            self._pending[cells[:, 0], cells[:, 1]] = True
            self._pending_cells.append(cells)
            return
        m = _min_near(self.dist, self._changed, n, 1)
        self._exact_below = min(self._exact_below, m)

    def _clear_pending(self) -> None:
        for cells in self._pending_cells:
            self._pending[cells[:, 0], cells[:, 1]] = False
        self._pending_cells = []

    def _cache_valid(self, ri: int, ci: int) -> bool:
        """Whether the cached field gives this step's decision exactly (see the module doc)."""
        if self.dist is None or not self.dist[ri, ci] < self._exact_below:
            return False
        if not self._pending_cells:
            return True
        self.dependence_checks += 1
        self._stamp_id += 1
        if self._stamp_id >= 2**31 - 1:
            self._stamp[:] = 0
            self._stamp_id = 1
        hit = _dependence_hits(
            self.dist,
            self._pending,
            self._stamp,
            self._stamp_id,
            ri - STEP_CELLS,
            ci - STEP_CELLS,
            2 * STEP_CELLS + 1,
            float(self.dist[ri, ci]),
            self._stack,
        )
        return not hit

    # -- goals ---------------------------------------------------------------------------
    def reachable_component(self, r: float, c: float) -> np.ndarray:
        """``[H, W] bool`` traversible cells 4-connected to the robot's cell."""
        if self._labels_version != self.version:
            self._labels, _ = ndimage.label(self.traversible, structure=_FOUR)
            self._labels_version = self.version
        labels = self._labels
        lab = labels[int(r), int(c)]
        if lab == 0:
            return np.zeros(self.shape, bool)
        return labels == lab

    def nearest_reachable(
        self,
        target: tuple[float, float],
        r: float,
        c: float,
        region: tuple[int, int, int, int] | None = None,
        component: np.ndarray | None = None,
    ) -> tuple[int, int] | None:
        """The reachable cell nearest to `target` (row, col), preferring cells in `region`.

        Args:
          region: (row0, row1, col0, col1) half-open, or None.
        """
        comp = self.reachable_component(r, c) if component is None else component
        if region is not None:
            got = nearest_in(comp, target, region)
            if got is not None:
                return got
        return nearest_in(comp, target, None)

    def set_goal(self, goal: tuple[int, int]) -> None:
        """Plan to cell `goal` (row, col); the distance field is computed lazily."""
        self.goal = (int(goal[0]), int(goal[1]))
        self.dist = None
        self._exact_below = -np.inf
        self._clear_pending()

    def clear_goal(self) -> None:
        self.goal = None
        self.dist = None
        self._exact_below = -np.inf
        self._clear_pending()

    def _compute(self, ri: int, ci: int) -> float:
        """Distance field for the current goal, exact at least up to the robot's distance."""
        gr, gc = self.goal
        H, W = self.shape
        euclid = math.hypot(ri - gr, ci - gc)
        narrow = 1.5 * euclid + 20.0
        if self.dist is not None and self.dist[ri, ci] < BIG:
            narrow = max(narrow, float(self.dist[ri, ci]) + 20.0)  # distances only grow
        self._clear_pending()
        while True:
            self.recomputes += 1
            n = int(math.ceil(narrow)) + 3
            box = (min(gr + n + 1, H) - max(gr - n, 0)) * (min(gc + n + 1, W) - max(gc - n, 0))
            if narrow >= H + W or box > 0.6 * H * W:  # a band this wide is cheaper done once
                self.dist = fmm_distance(self.traversible, self.goal)
                self._exact_below = np.inf
                return float(self.dist[ri, ci])
            # FMM distances are never much below Euclidean: the band fits in this crop
            r0, r1 = max(gr - n, 0), min(gr + n + 1, H)
            c0, c1 = max(gc - n, 0), min(gc + n + 1, W)
            crop = np.ascontiguousarray(self.traversible[r0:r1, c0:c1])
            d = fmm_distance(crop, (gr - r0, gc - c0), narrow=narrow)
            dist = np.full(self.shape, BIG)
            dist[r0:r1, c0:c1] = d
            d_robot = dist[ri, ci]
            if d_robot < narrow - NARROW_MARGIN:
                self.dist = dist
                self._exact_below = narrow - NARROW_MARGIN
                return float(d_robot)
            narrow *= 2.0

    # -- acting ---------------------------------------------------------------------------
    def distance(self, x: float, y: float) -> float:
        """Geodesic distance in cells from (x, y) to the goal; inf if unreachable."""
        r, c = self.cell_of(x, y)
        ri, ci = int(math.floor(r)), int(math.floor(c))
        if not self._cache_valid(ri, ci):
            d = self._compute(ri, ci)
        else:
            d = float(self.dist[ri, ci])
        return d if d < BIG else math.inf

    def step(self, x: float, y: float, heading: float) -> PlanStep:
        """Plan from the sensor pose: short-term goal and local-policy action.

        The caller re-targets an unreachable goal (distance inf) before acting.
        """
        if self.goal is None:
            raise ValueError("planner has no goal")
        d = self.distance(x, y)
        if not math.isfinite(d):
            return PlanStep(-1, None, math.inf, False, True)
        if d < REACHED_CELLS:
            return PlanStep(-1, None, d * self.res, True, False)
        r, c = self.cell_of(x, y)
        sr, sc, replan = short_term_goal(self.dist, self.traversible, r, c)
        if replan:
            return PlanStep(-1, None, d * self.res, False, True)
        ang = math.atan2(sr - r, sc - c)
        err = (ang - heading + math.pi) % (2 * math.pi) - math.pi
        if err > TURN_THRESHOLD:
            action = TURN_LEFT
        elif err < -TURN_THRESHOLD:
            action = TURN_RIGHT
        else:
            action = FORWARD
        stg = (self.origin[0] + sc * self.res, self.origin[1] + sr * self.res)
        return PlanStep(action, stg, d * self.res, False, False)

    def path(self, x: float, y: float, max_len: int = 4000) -> np.ndarray:
        """Steepest descent on the distance field from (x, y) to the goal.

        Returns:
          ``[n, 2] float32`` metric points (cell centres), empty if unreachable.
        """
        if self.goal is None or not math.isfinite(self.distance(x, y)):
            return np.zeros((0, 2), np.float32)
        r, c = self.cell_of(x, y)
        pts = _descend(self.dist, int(r), int(c), max_len)
        arr = np.asarray(pts, np.float64)
        xs = self.origin[0] + (arr[:, 1] + 0.5) * self.res
        ys = self.origin[1] + (arr[:, 0] + 0.5) * self.res
        return np.stack([xs, ys], axis=1).astype(np.float32)
