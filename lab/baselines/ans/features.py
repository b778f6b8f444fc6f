"""ANS's map channels (Chaplot et al. 2020, the global policy's input) from the agent's own map.

Eight ``S x S`` channels, stacked last (``[S, S, 8] uint8``, 0/1):

  0-3 local: obstacle, explored, current position, visited, in a ``window x window`` crop of
      the robot's full-resolution maps (5 cm cells) centred on its own pose estimate,
      max-pooled to S x S. North up as the scene grid (row along +y, column along +x). The
      position channel marks the centre cell and a short tick towards the heading, since a
      crop centred on the robot would otherwise carry a constant there.
  4-7 global: the same four over the whole square map frame (the observation's ``map``,
      max-pooled to S x S), the robot's cell marked 3 x 3. The goal grid divides this frame,
      so goal cell ``gi * G + gj`` covers the global channels' block ``[gi*S/G, (gi+1)*S/G) x
      [gj*S/G, (gj+1)*S/G)``.

Only what the classical agents read: the observation's ``map`` and ``pose`` (the sensor
pose) and the info's ``map_obstacle``, ``map_explored``, ``map_visited``, ``grid_origin``,
``resolution`` and ``map_frame``. `ANSInputs` wraps an env so that its observation is these
channels, which a gymnasium vector env can batch whatever each scene's size.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

CHANNELS = ("local_obstacle", "local_explored", "local_position", "local_visited",
            "global_obstacle", "global_explored", "global_position", "global_visited")
_TICK = 3  # pooled cells of the local heading tick


def pool_max(a: np.ndarray, size: int) -> np.ndarray:
    """``[..., n, n]`` -> ``[..., size, size]`` by max over near-equal blocks (n >= size)."""
    n = a.shape[-1]
    if a.shape[-2] != n or n < size:
        raise ValueError(f"pool_max needs a square map of at least {size} cells, got {a.shape}")
    starts = (np.arange(size) * n) // size
    return np.maximum.reduceat(np.maximum.reduceat(a, starts, axis=-2), starts, axis=-1)


def crop(a: np.ndarray, r: int, c: int, window: int) -> np.ndarray:
    """The ``[window, window]`` crop of ``a [H, W]`` whose centre is cell (r, c); zero
    outside ``a``."""
    out = np.zeros((window, window), a.dtype)
    h, w = a.shape
    r0, c0 = r - window // 2, c - window // 2
    sr0, sc0 = max(r0, 0), max(c0, 0)
    sr1, sc1 = min(r0 + window, h), min(c0 + window, w)
    if sr1 > sr0 and sc1 > sc0:
        out[sr0 - r0:sr1 - r0, sc0 - c0:sc1 - c0] = a[sr0:sr1, sc0:sc1]
    return out


def ans_features(obs: dict, info: dict, size: int = 40, window: int = 160) -> np.ndarray:
    """The eight channels above: ``[size, size, 8] uint8``.

    Args:
      obs: the env's observation (``map [3, M, M] uint8``: obstacle, explored, visited;
        ``pose [3]``: the sensor pose x, y, heading).
      info: the env's info (full-resolution ``[H, W] bool`` maps and the grid's geometry).
      size: S; the observation's M must be at least S.
      window: local window side in scene cells (5 cm each), at least S.
    """
    if window < size:
        raise ValueError(f"window ({window}) must be at least size ({size})")
    x, y, th = (float(v) for v in np.asarray(obs["pose"], np.float64)[:3])
    out = np.zeros((size, size, 8), np.uint8)

    res = float(info["resolution"])
    ox, oy = info["grid_origin"]
    ri, ci = int(math.floor((y - oy) / res)), int(math.floor((x - ox) / res))
    for k, key in ((0, "map_obstacle"), (1, "map_explored"), (3, "map_visited")):
        out[:, :, k] = pool_max(crop(np.asarray(info[key], np.uint8), ri, ci, window), size)
    mid = size // 2
    for t in range(_TICK + 1):
        rr = mid + int(round(t * math.sin(th)))
        cc = mid + int(round(t * math.cos(th)))
        if 0 <= rr < size and 0 <= cc < size:
            out[rr, cc, 2] = 1

    maps = np.asarray(obs["map"], np.uint8)  # [3, M, M] obstacle, explored, visited
    pooled = pool_max(maps, size)
    out[:, :, 4], out[:, :, 5], out[:, :, 7] = pooled[0], pooled[1], pooled[2]
    x0, y0, side = (float(v) for v in info["map_frame"])
    gr = min(max(int(math.floor((y - y0) / side * size)), 0), size - 1)
    gc = min(max(int(math.floor((x - x0) / side * size)), 0), size - 1)
    out[max(gr - 1, 0):gr + 2, max(gc - 1, 0):gc + 2, 6] = 1
    return out


def goal_mask(info: dict) -> np.ndarray:
    """``[G*G] bool``: the reachable goal cells, or all of them when none is known reachable."""
    legal = np.asarray(info["valid_goals"], bool)
    return legal if legal.any() else np.ones_like(legal)


# the info entries `ANSInputs` keeps: fixed shapes, so a vector env batches them
KEPT_INFO = ("coverage_m2", "coverage_ratio", "steps", "scene_name", "end_reason")


class ANSInputs(gym.Wrapper):
    """An `ExplorationEnv` whose observation is ``{"maps": [S, S, 8] uint8, "mask": [G*G]
    bool}`` (`ans_features`, `goal_mask`); the reward is the env's own, ANS's 0.02 x the
    coverage gained in m^2; the info keeps only `KEPT_INFO`."""

    def __init__(self, env: gym.Env, size: int = 40, window: int = 160):
        super().__init__(env)
        self.size, self.window = int(size), int(window)
        a = int(env.action_space.n)
        self.observation_space = gym.spaces.Dict({
            "maps": gym.spaces.Box(0, 1, (self.size, self.size, 8), np.uint8),
            "mask": gym.spaces.MultiBinary(a),
        })

    def _convert(self, obs: dict, info: dict) -> tuple[dict, dict]:
        feats = {"maps": ans_features(obs, info, self.size, self.window),
                 "mask": goal_mask(info).astype(np.int8)}
        return feats, {k: info[k] for k in KEPT_INFO if k in info}

    def reset(self, **kwargs):
        return self._convert(*self.env.reset(**kwargs))

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        feats, kept = self._convert(obs, info)
        return feats, float(reward), terminated, truncated, kept
