"""The SLAM loss trains the representation + SLAM head to map a tiny synthetic room.

Input: the robot's own map planes of a room (`lab.nts.preprocess.map_planes`: 1-cell walls,
an interior wall with a door, the robot's position disk and heading planes); targets: the
occupancy map and the true pose. A small config (32-px input, 32 x 32 map) keeps it fast.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from lab.nts.config import make_config
from lab.nts.loss import slam_loss
from lab.nts.model import SLAM, build_model, init_params
from lab.nts.preprocess import map_planes
from lab.nts.slam_metrics import batch_metrics

SIDE = 6.0  # metres: 32 cells of 0.19 m
TINY_SLAM = {"name": "small", "input_size": 32, "hidden_size": 8, "repr_channels": (16, 32),
             "map_size": 32, "slam_channels": (16, 8), "trajectories": 1,
             "samples_per_trajectory": 4, "unroll_steps": 1, "warm_start_steps": 0}


def synthetic_room(rng: np.random.Generator, r: int = 32):
    """One room: (obs map [3, r, r] uint8, occupancy target [r, r, 2], pose [3], pose4 [4])."""
    top, left = rng.integers(2, 8, 2)
    h, w = rng.integers(16, r - 2 - max(top, left), 2)
    walls = np.zeros((r, r), bool)
    walls[top, left:left + w] = walls[top + h - 1, left:left + w] = True
    walls[top:top + h, left] = walls[top:top + h, left + w - 1] = True
    split = left + int(rng.integers(w // 3, 2 * w // 3))
    walls[top:top + h, split] = True
    door = top + int(rng.integers(2, h - 5))
    walls[door:door + 3, split] = False
    explored = np.zeros((r, r), bool)
    explored[top:top + h, left:left + w] = True
    obs_map = np.stack([walls, explored, np.zeros_like(walls)]).astype(np.uint8)
    target = np.stack([walls, explored], -1).astype(np.float32)
    row, col = top + 2 + rng.random() * (h - 4), left + 2 + rng.random() * (w - 4)
    th = rng.uniform(-np.pi, np.pi)
    pose = np.array([col / r * SIDE, row / r * SIDE, th], np.float32)
    pose4 = np.array([col / r, row / r, np.sin(th), np.cos(th)], np.float32)
    return obs_map, target, pose, pose4


@pytest.mark.slow
def test_slam_loss_maps_a_tiny_synthetic_room():
    cfg = make_config(TINY_SLAM)
    rng = np.random.default_rng(0)
    rooms = [synthetic_room(rng, cfg.map_size) for _ in range(4)]
    s = cfg.input_size
    obs = np.stack([np.concatenate([np.zeros((s, s, 3), np.uint8),
                                    map_planes(m, p, (0.0, 0.0, SIDE), s)], -1)
                    for m, _, p, _ in rooms])
    map_t = np.stack([t for _, t, _, _ in rooms])
    pose_t = np.stack([p4 for _, _, _, p4 in rooms])
    side = np.full(len(rooms), SIDE, np.float32)
    model = build_model(cfg)
    params = init_params(model, cfg, 0)
    opt = optax.adam(3e-3)
    opt_state = opt.init(params)

    def loss_fn(p):
        head = model.apply_head(p, SLAM, model.represent(p, obs))
        map_l, pose_l = slam_loss(head, map_t, pose_t, cfg)
        return jnp.mean(map_l + pose_l), batch_metrics(head[0], head[1], map_t, pose_t, side)

    @jax.jit
    def step(p, st):
        (loss, m), g = jax.value_and_grad(loss_fn, has_aux=True)(p)
        u, st = opt.update(g, st)
        return optax.apply_updates(p, u), st, loss, m

    losses = []
    for _ in range(300):
        params, opt_state, loss, m = step(params, opt_state)
        losses.append(float(loss))
    assert losses[-1] < 0.3 * losses[0], (losses[0], losses[-1])
    assert float(m["obstacle_iou"]) > 0.8, m
    assert float(m["explored_iou"]) > 0.9, m
    assert float(m["pose_error_m"]) < 0.25, m
