"""Turn raw layers (grid, heights, colours) into a validated `Scene`.

Every scene the lab builds, whether generated, bundled or imported, ends here, so that the
invariants hold everywhere:

- the grid is ``[H, W] uint8`` of FREE / OBSTACLE / UNKNOWN, at most ``max_extent_m`` a side,
  and its outermost ring of cells is solid (free cells there become walls);
- unknown cells are solid for rendering and collision (full wall height) and never explorable,
  so that rays cannot leak through the holes of SLAM-built maps;
- ``explorable`` is the set of free cells whose centre a disk robot of radius ROBOT_RADIUS can
  occupy, 4-connected to the start poses, and it is at least 2 m^2.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import ndimage

from lab.scenes.scene import (
    DEFAULT_WALL_HEIGHT,
    FREE,
    OBSTACLE,
    RESOLUTION,
    ROBOT_RADIUS,
    UNKNOWN,
    Scene,
    SceneError,
)

if TYPE_CHECKING:
    import trimesh

MIN_EXPLORABLE_M2 = 2.0
MAX_EXTENT_M = 50.0
MAX_START_POSES = 16
START_CLEARANCE_M = 0.3  # preferred distance from a start pose to the nearest non-free cell

FLOOR_COLOR = (186, 168, 140)
WALL_COLOR = (214, 210, 200)
FURNITURE_COLOR = (120, 92, 64)
UNKNOWN_COLOR = (96, 96, 96)

_FOUR = ndimage.generate_binary_structure(2, 1)
_NAME_RE = re.compile(r"[^a-z0-9_-]+")


def safe_name(name: str) -> str:
    """A scene name usable as a file name: lower case ``[a-z0-9_-]``, no traversal."""
    if not isinstance(name, str):
        raise SceneError(f"scene name must be a string, got {type(name).__name__}")
    cleaned = _NAME_RE.sub("-", name.strip().lower()).strip("-_")
    cleaned = re.sub(r"-{2,}", "-", cleaned)[:64].strip("-_")
    if not cleaned:
        raise SceneError(f"scene name {name!r} has no usable characters (use a-z, 0-9, _ or -)")
    return cleaned


def check_resolution(resolution: Any) -> float:
    """A resolution in metres per cell, in (0, 1]; anything else is a SceneError."""
    try:
        res = float(resolution)
    except (TypeError, ValueError, OverflowError):
        raise SceneError(f"resolution must be a number of metres, got {resolution!r}") from None
    if not math.isfinite(res) or res <= 0 or res > 1.0:
        raise SceneError(f"resolution {resolution!r} m per cell is not in (0, 1]")
    return res


def traversable_mask(grid: np.ndarray, resolution: float = RESOLUTION,
                     radius: float = ROBOT_RADIUS) -> np.ndarray:
    """Free cells whose centre a disk robot of `radius` can occupy.

    A cell qualifies when every non-free cell's square lies farther than `radius` from its
    centre; with square cells that is, to within rounding, a centre-to-centre distance of more
    than ``radius / resolution + 0.5`` cells.

    Args:
      grid: ``[H, W]`` FREE / OBSTACLE / UNKNOWN.
    Returns:
      ``[H, W] bool``.
    """
    free = np.pad(grid == FREE, 1)  # outside the grid is solid
    dist = ndimage.distance_transform_edt(free)[1:-1, 1:-1]  # [H, W] cells to the nearest non-free
    return dist > radius / resolution + 0.5


def _check_grid(grid: Any) -> np.ndarray:
    arr = np.asarray(grid)
    if arr.ndim != 2 or arr.shape[0] < 3 or arr.shape[1] < 3:
        raise SceneError(f"occupancy grid must be 2-D and at least 3x3, got shape {arr.shape}")
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.integer)
                                 or np.issubdtype(arr.dtype, np.floating)):
        raise SceneError(f"occupancy grid must hold integers 0/1/2, got dtype {arr.dtype}")
    if not np.all(np.isin(arr, (FREE, OBSTACLE, UNKNOWN))):
        raise SceneError(
            "occupancy grid holds values other than 0 (free), 1 (obstacle), 2 (unknown)"
        )
    return arr.astype(np.uint8)


def _check_heights(heights: Any, grid: np.ndarray, wall_height: float) -> np.ndarray:
    if heights is None:
        h = np.where(grid == FREE, 0.0, wall_height).astype(np.float32)
    else:
        h = np.asarray(heights, dtype=np.float32)
        if h.shape != grid.shape:
            raise SceneError(f"heights shape {h.shape} does not match grid shape {grid.shape}")
        if not np.all(np.isfinite(h)):
            raise SceneError("heights contain NaN or infinite values")
        h = h.copy()
    obstacle = grid == OBSTACLE
    # An obstacle without a height is a wall; anything standing in the band is at least its bottom.
    h[obstacle & (h <= 0)] = wall_height
    h[obstacle] = np.clip(h[obstacle], 0.26, wall_height)
    h[grid == FREE] = 0.0
    h[grid == UNKNOWN] = wall_height
    return h


def _check_colors(colors: Any, grid: np.ndarray, heights: np.ndarray,
                  wall_height: float) -> np.ndarray:
    if colors is None:
        c = np.empty(grid.shape + (3,), np.uint8)
        c[:] = FLOOR_COLOR
        obstacle = grid == OBSTACLE
        c[obstacle & (heights >= wall_height - 1e-3)] = WALL_COLOR
        c[obstacle & (heights < wall_height - 1e-3)] = FURNITURE_COLOR
        c[grid == UNKNOWN] = UNKNOWN_COLOR
        return c
    c = np.asarray(colors)
    if c.shape != grid.shape + (3,):
        raise SceneError(f"colors shape {c.shape} does not match grid shape {grid.shape} + (3,)")
    if c.dtype != np.uint8:
        if not np.all(np.isfinite(c)) or c.min() < 0 or c.max() > 255:
            raise SceneError("colors must be RGB values in 0..255")
        c = c.astype(np.uint8)
    return c.copy()


def _heading_to_open(trav: np.ndarray, row: int, col: int, max_cells: int = 80) -> float:
    """The heading (of 16) with the longest traversable run from (row, col)."""
    h, w = trav.shape
    best, best_len = 0.0, -1
    steps = np.arange(1, max_cells + 1)
    for k in range(16):
        a = 2 * math.pi * k / 16
        rr = np.round(row + steps * math.sin(a)).astype(np.int64)
        cc = np.round(col + steps * math.cos(a)).astype(np.int64)
        inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        ok = np.zeros_like(inside)
        ok[inside] = trav[rr[inside], cc[inside]]
        run = int(np.argmin(ok)) if not ok.all() else max_cells
        if run > best_len:
            best, best_len = a, run
    return best


def _choose_start_poses(component: np.ndarray, dist: np.ndarray, origin: tuple[float, float],
                        resolution: float, count: int) -> np.ndarray:
    """Up to `count` poses spread over `component` by farthest-point sampling.

    Args:
      component: ``[H, W] bool`` one connected traversable region.
      dist: ``[H, W]`` cells to the nearest non-free cell.
    Returns:
      ``[N, 3] float32`` (x, y, heading).
    """
    roomy = component & (dist * resolution >= START_CLEARANCE_M + ROBOT_RADIUS)
    rows, cols = np.nonzero(roomy if roomy.sum() >= count else component)
    pts = np.stack([rows, cols], axis=1).astype(np.float64)  # [K, 2]
    first = int(np.argmax(dist[rows, cols]))
    chosen = [first]
    d2 = np.sum((pts - pts[first]) ** 2, axis=1)
    min_sep2 = (1.0 / resolution) ** 2  # keep poses at least 1 m apart
    while len(chosen) < count:
        nxt = int(np.argmax(d2))
        if d2[nxt] < min_sep2:
            break
        chosen.append(nxt)
        d2 = np.minimum(d2, np.sum((pts - pts[nxt]) ** 2, axis=1))
    poses = []
    for idx in chosen:
        r, c = int(rows[idx]), int(cols[idx])
        x = origin[0] + (c + 0.5) * resolution
        y = origin[1] + (r + 0.5) * resolution
        poses.append((x, y, _heading_to_open(component, r, c)))
    return np.asarray(poses, np.float32)


def _check_wall_height(wall_height: Any) -> float:
    """`wall_height` as a float, refused unless finite and in [0.5, 10] metres."""
    wall_height = float(wall_height)
    if not math.isfinite(wall_height) or not 0.5 <= wall_height <= 10.0:
        raise SceneError(f"wall height {wall_height} m is not in [0.5, 10]")
    return wall_height


def _check_extent(g: np.ndarray, res: float, max_extent_m: float) -> None:
    """Refuse a grid whose longer side is more than `max_extent_m` metres."""
    height_m, width_m = g.shape[0] * res, g.shape[1] * res
    if max(width_m, height_m) > max_extent_m + 1e-9:
        raise SceneError(f"scene is {width_m:.1f} m x {height_m:.1f} m, larger than the "
                         f"{max_extent_m:g} m x {max_extent_m:g} m limit")


def _check_origin(origin: Sequence[float]) -> tuple[float, float]:
    """The world (x, y) of the outer corner of cell (0, 0), refused unless finite."""
    ox, oy = (float(v) for v in origin)
    if not (math.isfinite(ox) and math.isfinite(oy)):
        raise SceneError(f"scene origin {tuple(origin)} is not finite")
    return ox, oy


def _close_border(g: np.ndarray) -> None:
    """Turn the free cells of the outermost rows and columns of `g` into obstacles, in place."""
    g[0, :][g[0, :] == FREE] = OBSTACLE
    g[-1, :][g[-1, :] == FREE] = OBSTACLE
    g[:, 0][g[:, 0] == FREE] = OBSTACLE
    g[:, -1][g[:, -1] == FREE] = OBSTACLE


def _traversable_regions(g: np.ndarray, res: float) -> np.ndarray:
    """``[H, W]`` labels of the 4-connected traversable regions (0: not traversable).

    Raises SceneError when there is no traversable cell at all.
    """
    trav = traversable_mask(g, res)
    labels, n = ndimage.label(trav, structure=_FOUR)
    if n == 0:
        raise SceneError("scene has no explorable space (no free area wide enough for the robot)")
    return labels


def _check_start_poses(start_poses: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """Given start poses as a non-empty ``[N, 3] float64`` array of finite values."""
    poses = np.asarray(start_poses, dtype=np.float64)
    if (poses.ndim != 2 or poses.shape[1] != 3 or len(poses) == 0
            or not np.all(np.isfinite(poses))):
        raise SceneError(f"start poses must be a non-empty [N, 3] array of finite "
                         f"(x, y, heading), got shape {poses.shape}")
    return poses


def _region_of_poses(poses: np.ndarray, labels: np.ndarray, origin: tuple[float, float],
                     res: float) -> np.ndarray:
    """The ``[H, W] bool`` region of `labels` that holds every start pose.

    Raises SceneError when a pose lies outside the scene, off the traversable space, or in a
    different region from the others.
    """
    ox, oy = origin
    cols = np.floor((poses[:, 0] - ox) / res).astype(np.int64)
    rows = np.floor((poses[:, 1] - oy) / res).astype(np.int64)
    inside = (rows >= 0) & (rows < labels.shape[0]) & (cols >= 0) & (cols < labels.shape[1])
    if not inside.all():
        raise SceneError(f"start pose {tuple(poses[~inside][0])} lies outside the scene")
    ids = labels[rows, cols]
    if (ids == 0).any():
        raise SceneError(f"start pose {tuple(np.round(poses[ids == 0][0], 3))} is not on "
                         f"free space the robot fits in")
    if len(set(ids.tolist())) > 1:
        raise SceneError("start poses lie in separate regions; every start pose must reach "
                         "every explorable cell")
    return labels == ids[0]


def _check_area(explorable: np.ndarray, res: float) -> None:
    """Refuse an explorable region smaller than MIN_EXPLORABLE_M2."""
    area = float(explorable.sum()) * res * res
    if area < MIN_EXPLORABLE_M2:
        raise SceneError(f"scene has only {area:.2f} m^2 of explorable space "
                         f"(at least {MIN_EXPLORABLE_M2:g} m^2 needed)")


def finalize_scene(
    name: str,
    source: str,
    grid: np.ndarray,
    heights: np.ndarray | None = None,
    colors: np.ndarray | None = None,
    origin: Sequence[float] = (0.0, 0.0),
    start_poses: np.ndarray | Sequence[Sequence[float]] | None = None,
    wall_height: float = DEFAULT_WALL_HEIGHT,
    mesh: "trimesh.Trimesh | trimesh.Scene | None" = None,
    max_extent_m: float = MAX_EXTENT_M,
    resolution: float = RESOLUTION,
) -> Scene:
    """Validate raw layers and compute the explorable area and start poses.

    Args:
      name: scene name; sanitised to ``[a-z0-9_-]``.
      source: provenance string, e.g. ``"generated:train:17"``.
      grid: ``[H, W]`` FREE / OBSTACLE / UNKNOWN (any integer dtype).
      heights: ``[H, W]`` metres, or None (free 0, obstacle and unknown `wall_height`).
      colors: ``[H, W, 3]`` uint8 RGB, or None (neutral floor, wall and furniture colours).
      origin: world (x, y) of the outer corner of cell (0, 0).
      start_poses: ``[N, 3]`` (x, y, heading), each on a traversable cell of one connected
        region; None chooses up to 16 spread over the largest region, facing open space.
      wall_height: metres, in (0.5, 10].
      mesh: the render mesh to keep (imported scenes), or None to build it from the grid.
      max_extent_m: largest allowed side in metres.
      resolution: metres per cell, in (0, 1].
    Raises:
      SceneError naming the first problem found.
    """
    res = check_resolution(resolution)
    wall_height = _check_wall_height(wall_height)
    g = _check_grid(grid)
    _check_extent(g, res, max_extent_m)
    ox, oy = _check_origin(origin)

    _close_border(g)
    h = _check_heights(heights, g, wall_height)
    c = _check_colors(colors, g, h, wall_height)

    labels = _traversable_regions(g, res)
    if start_poses is None:
        sizes = np.bincount(labels.ravel())[1:]
        explorable = labels == (int(np.argmax(sizes)) + 1)
    else:
        poses = _check_start_poses(start_poses)
        explorable = _region_of_poses(poses, labels, (ox, oy), res)
    _check_area(explorable, res)

    if start_poses is None:
        dist = ndimage.distance_transform_edt(g == FREE)
        poses_out = _choose_start_poses(explorable, dist, (ox, oy), res, MAX_START_POSES)
    else:
        poses_out = poses.astype(np.float32)
    poses_out[:, 2] = np.mod(poses_out[:, 2] + np.pi, 2 * np.pi) - np.pi  # (-pi, pi]

    for arr in (g, h, c, explorable, poses_out):
        arr.setflags(write=False)
    return Scene(
        name=safe_name(name),
        source=str(source),
        grid=g,
        origin=(ox, oy),
        resolution=res,
        heights=h,
        colors=c,
        explorable=explorable,
        start_poses=poses_out,
        wall_height=wall_height,
        mesh=mesh,
    )
