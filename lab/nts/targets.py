"""SLAM-head targets and metrics: ground truth resampled into the square map frame.

Map target ``[R, R, 2]`` (row 0 = lowest y, like the env's obs map), occupancy in {0, 1}:
  channel 0: a cell is obstacle when ANY true obstacle fine cell inside the robot's explored
    area lies in it (max-pool: a 5 cm wall marks its 0.19 m cell; the former area fraction
    left every thin wall under the 0.5 threshold);
  channel 1: a cell is explored when any of its fine cells is explored (same max-pool, so
    every obstacle cell of channel 0 is also explored).
Pose target ``[4]``: (x - x0) / side, (y - y0) / side, sin(heading), cos(heading) of the
TRUE pose, where (x0, y0, side) is the env's map frame.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

MapFrame = tuple[float, float, float]  # (x0, y0, side_m)


class FrameIndex(NamedTuple):
    """Where each fine (5 cm) scene cell falls in an R x R map frame."""

    flat: np.ndarray  # [n] int64 target index row * R + col of each kept fine cell
    keep: np.ndarray  # [H, W] bool fine cells inside the frame
    cells_per_target: float  # fine cells per target cell (area normaliser)
    size: int


def frame_index(shape: tuple[int, int], origin: tuple[float, float], resolution: float,
                map_frame: MapFrame, size: int) -> FrameIndex:
    """Index fine cells ``[H, W]`` of a grid at ``origin``/``resolution`` into ``size^2`` cells."""
    h, w = shape
    x0, y0, side = (float(v) for v in map_frame)
    xs = origin[0] + (np.arange(w) + 0.5) * resolution
    ys = origin[1] + (np.arange(h) + 0.5) * resolution
    cols = np.floor((xs - x0) / side * size).astype(np.int64)  # [W]
    rows = np.floor((ys - y0) / side * size).astype(np.int64)  # [H]
    keep = ((rows >= 0) & (rows < size))[:, None] & ((cols >= 0) & (cols < size))[None, :]
    flat = (rows[:, None] * size + cols[None, :])[keep]
    cells = (side / size / resolution) ** 2
    return FrameIndex(flat, keep, max(cells, 1.0), size)


def resample(mask: np.ndarray, index: FrameIndex) -> np.ndarray:
    """Fraction of each target cell covered by ``mask`` ``[H, W] bool`` -> ``[R, R] float32``."""
    counts = np.bincount(index.flat, weights=mask[index.keep].astype(np.float64),
                         minlength=index.size * index.size)
    return (np.clip(counts / index.cells_per_target, 0.0, 1.0)
            .reshape(index.size, index.size).astype(np.float32))


def occupancy(mask: np.ndarray, index: FrameIndex) -> np.ndarray:
    """1 where ANY fine cell of ``mask`` ``[H, W] bool`` lies in a target cell ->
    ``[R, R] float32``."""
    hit = np.zeros(index.size * index.size, bool)
    hit[index.flat[mask[index.keep]]] = True
    return hit.reshape(index.size, index.size).astype(np.float32)


def map_target(gt_obstacle: np.ndarray, explored: np.ndarray, index: FrameIndex) -> np.ndarray:
    """``[H, W]`` bool ground-truth obstacles and explored area -> ``[R, R, 2] float32`` in
    {0, 1}."""
    obstacle = occupancy(gt_obstacle & explored, index)
    seen = occupancy(explored, index)
    return np.stack([obstacle, seen], axis=-1)


def pose_target(pose: np.ndarray, map_frame: MapFrame) -> np.ndarray:
    """True pose (x, y, heading) -> ``[4] float32`` normalised to the map frame."""
    x0, y0, side = (float(v) for v in map_frame)
    x, y, th = (float(v) for v in pose[:3])
    return np.array([(x - x0) / side, (y - y0) / side, np.sin(th), np.cos(th)], np.float32)


def decode_pose(pose4: np.ndarray, map_frame: MapFrame) -> np.ndarray:
    """Network pose ``[4]`` -> (x, y, heading) ``[3] float32`` in the scene frame."""
    x0, y0, side = (float(v) for v in map_frame)
    p = np.asarray(pose4, np.float64)
    return np.array([x0 + p[0] * side, y0 + p[1] * side, np.arctan2(p[2], p[3])], np.float32)


class SlamTargets:
    """Per-scene cache of the frame index; `__call__(info)` -> (map ``[R, R, 2] uint8``,
    pose ``[4]``)."""

    def __init__(self, size: int):
        self.size = size
        self._key = None
        self._index: FrameIndex | None = None

    def index(self, shape, origin, resolution, map_frame) -> FrameIndex:
        key = (tuple(shape), tuple(float(v) for v in origin), float(resolution),
               tuple(float(v) for v in map_frame))
        if key != self._key:
            self._index = frame_index(shape, origin, resolution, map_frame, self.size)
            self._key = key
        return self._index  # type: ignore[return-value]

    def __call__(self, info: dict, origin, resolution: float) -> tuple[np.ndarray, np.ndarray]:
        gt = np.asarray(info["gt_obstacle"], bool)
        explored = np.asarray(info["map_explored"], bool)
        idx = self.index(gt.shape, origin, resolution, info["map_frame"])
        m = map_target(gt, explored, idx)
        m8 = np.clip(np.rint(m * 255.0), 0, 255).astype(np.uint8)
        return m8, pose_target(np.asarray(info["pose"]), info["map_frame"])
