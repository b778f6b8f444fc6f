"""Observation -> network input: one ``[S, S, C] uint8`` image per decision.

Channels (S = cfg.input_size):
  0-2  RGB frame resized to S x S (the network divides by 255: the paper's [0, 1] range);
  then, over the env's square map frame (row 0 = lowest y), the lab's departure from the
  paper's RGB-only input:
  3    obstacle (robot's own map), 4 explored, 5 visited,
  6    frontier (explored free cells next to unexplored ones, dilated to survive resizing),
  7    robot position (a disk), 8-9 (sin, cos) of the sensor heading as constant planes
       mapped from [-1, 1] to [0, 255].
Everything is derived from the observation the robot has (its sensor pose and its own map);
nothing comes from the ground truth. Stored as uint8 to keep replay small.
"""

from __future__ import annotations

import cv2
import numpy as np

from lab.nts.config import NTSConfig


def _resize(img: np.ndarray, size: int) -> np.ndarray:
    if img.shape[0] == size and img.shape[1] == size:
        return img
    interp = cv2.INTER_AREA if img.shape[0] > size else cv2.INTER_LINEAR
    return cv2.resize(img, (size, size), interpolation=interp)


def frontier(obstacle: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Free explored cells with an unexplored 4-neighbour; [M, M] bool -> [M, M] bool."""
    free = explored & ~obstacle
    unknown = ~explored
    near = np.zeros_like(unknown)
    near[1:, :] |= unknown[:-1, :]
    near[:-1, :] |= unknown[1:, :]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return free & near


def map_planes(obs_map: np.ndarray, pose: np.ndarray, map_frame, size: int) -> np.ndarray:
    """The map-derived planes: ``[3, M, M]`` uint8 map + sensor pose -> ``[S, S, 7]`` uint8."""
    m = obs_map.shape[-1]
    obstacle, explored, visited = (obs_map[i] > 0 for i in range(3))
    front = frontier(obstacle, explored)
    scale = max(m // size, 1)
    if scale > 1:  # keep thin frontiers visible after area averaging
        front = cv2.dilate(front.astype(np.uint8), np.ones((scale, scale), np.uint8)) > 0
    stack = np.stack([obstacle, explored, visited, front], axis=-1).astype(np.float32)
    planes = _resize(stack, size)  # [S, S, 4] fractions
    x0, y0, side = (float(v) for v in map_frame)
    col = (float(pose[0]) - x0) / side * size
    row = (float(pose[1]) - y0) / side * size
    rr, cc = np.mgrid[0:size, 0:size]
    radius = max(size / 32.0, 1.0)
    disk = ((rr + 0.5 - row) ** 2 + (cc + 0.5 - col) ** 2 <= radius**2).astype(np.float32)
    heading = float(pose[2])
    sin = np.full((size, size), (np.sin(heading) + 1.0) / 2.0, np.float32)
    cos = np.full((size, size), (np.cos(heading) + 1.0) / 2.0, np.float32)
    out = np.concatenate([planes, disk[..., None], sin[..., None], cos[..., None]], axis=-1)
    return np.clip(np.rint(out * 255.0), 0, 255).astype(np.uint8)


def preprocess(obs: dict, info: dict, cfg: NTSConfig) -> np.ndarray:
    """One env observation (+ its info, for the map frame) -> ``[S, S, C] uint8``."""
    rgb = np.asarray(obs["rgb"])
    if rgb.ndim != 3 or rgb.shape[-1] != 3:
        raise ValueError(f"obs['rgb'] must be [S, S, 3], got shape {rgb.shape}")
    rgb = _resize(rgb.astype(np.uint8), cfg.input_size)
    planes = map_planes(np.asarray(obs["map"]), np.asarray(obs["pose"]), info["map_frame"],
                        cfg.input_size)
    return np.ascontiguousarray(np.concatenate([rgb, planes], axis=-1))
