"""NTS test helpers: tiny configs, a synthetic observation/info pair, a fixed batch."""

from __future__ import annotations

import numpy as np

from lab.agent import Batch

# `small` with a tiny batch so every test compiles and runs fast; the architecture is kept.
TINY = {"name": "small", "trajectories": 1, "samples_per_trajectory": 4, "unroll_steps": 2,
        "warm_start_steps": 0}
# `paper` architecture (16x16x64 hidden, 8 residual blocks, 128-px input) with batch 2 and K = 1.
PAPER_TINY = {"name": "paper", "trajectories": 1, "samples_per_trajectory": 2, "unroll_steps": 1,
              "warm_start_steps": 0}


def fake_obs_info(cfg, m: int = 60, valid=None, seed: int = 0):
    """A synthetic env observation + info in a 6 m square frame (scene grid 120 x 120 @ 5 cm)."""
    rng = np.random.default_rng(seed)
    s = cfg.frame_size
    obs_map = np.zeros((3, m, m), np.uint8)
    obs_map[1, 10:40, 10:40] = 1
    obs_map[0, 10, 10:40] = 1
    obs_map[2, 20:22, 20:22] = 1
    obs = {"rgb": rng.integers(0, 255, (s, s, 3), dtype=np.uint8),
           "depth": np.ones((s, s, 1), np.float32),
           "pose": np.array([2.0, 2.5, 0.3], np.float32), "map": obs_map}
    gt = np.zeros((120, 120), bool)
    gt[0, :] = gt[-1, :] = gt[:, 0] = gt[:, -1] = True
    explored = np.zeros((120, 120), bool)
    explored[20:80, 20:80] = True
    info = {"map_frame": (0.0, 0.0, 6.0), "grid_origin": (0.0, 0.0), "resolution": 0.05,
            "gt_obstacle": gt, "map_explored": explored,
            "pose": np.array([2.0, 2.5, 0.3], np.float32),
            "valid_goals": np.ones(cfg.num_actions, bool) if valid is None else valid}
    return obs, info


def fixed_batch(cfg, seed: int = 0) -> Batch:
    """A fixed, learnable batch: targets depend on the observation."""
    rng = np.random.default_rng(seed)
    b, k, a, r = cfg.batch_size, cfg.unroll_steps, cfg.num_actions, cfg.map_size
    obs = rng.integers(0, 255, (b, cfg.input_size, cfg.input_size, cfg.input_channels),
                       dtype=np.uint8)
    maps = np.zeros((b, k + 1, r, r, 2), np.uint8)
    maps[:, :, : r // 2, :, 1] = 255
    maps[:, :, : r // 4, : r // 4, 0] = 255
    policies = np.zeros((b, k + 1, a), np.float32)
    policies[..., 3] = 1.0
    return Batch(
        obs=obs, actions=rng.integers(0, a, (b, k)).astype(np.int32),
        rewards=np.full((b, k), 1.5, np.float32), values=np.full((b, k + 1), 3.0, np.float32),
        policies=policies, step_mask=np.ones((b, k + 1), np.float32),
        state_mask=np.ones((b, k + 1), np.float32), legal=np.ones((b, k + 1, a), bool),
        extras={"map": maps,
                "pose": np.tile(np.array([0.3, 0.6, 0.0, 1.0], np.float32), (b, k + 1, 1)),
                "side": np.full((b, k + 1), 8.0, np.float32)},
        weights=np.ones(b, np.float32), index=np.zeros((b, 2), np.int64))
