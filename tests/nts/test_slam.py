"""The SLAM head alone fits a tiny synthetic batch (maps and poses from hidden states)."""

from __future__ import annotations

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from lab.nts.config import make_config
from lab.nts.loss import weighted_bce
from lab.nts.networks import SlamHead

from .nts_helpers import TINY


@pytest.mark.slow
def test_slam_head_fits_a_tiny_batch():
    cfg = make_config(TINY)
    rng = np.random.default_rng(0)
    b, h, c, r = 4, cfg.hidden_size, cfg.hidden_channels, cfg.map_size
    hidden = rng.random((b, h, h, c)).astype(np.float32)
    maps = np.zeros((b, r, r, 2), np.float32)
    for i in range(b):  # a different explored rectangle and wall per sample
        r0, c0 = rng.integers(0, r // 2, 2)
        maps[i, r0:r0 + r // 2, c0:c0 + r // 3, 1] = 1.0
        maps[i, r0, c0:c0 + r // 3, 0] = 1.0
    # the hidden state carries the maps at its own resolution (as a trained representation
    # would); the head must upsample them and read the pose off them
    hidden[..., :2] = maps.reshape(b, h, r // h, h, r // h, 2).mean(axis=(2, 4))
    poses = rng.random((b, 4)).astype(np.float32)

    net = hk.without_apply_rng(hk.transform(lambda x: SlamHead(cfg)(x)))
    params = net.init(jax.random.PRNGKey(0), hidden)
    opt = optax.adam(3e-3)
    opt_state = opt.init(params)

    def loss_fn(p):
        logits, pose = net.apply(p, hidden)
        pos_w = jnp.asarray([3.0, 1.0])  # obstacle_pos_weight=3: walls are ~2% of the map
        bce = jnp.mean(weighted_bce(logits, maps, pos_w))
        return bce + jnp.mean(jnp.sum((pose - poses) ** 2, -1)), (bce, logits, pose)

    @jax.jit
    def step(p, s):
        (loss, aux), g = jax.value_and_grad(loss_fn, has_aux=True)(p)
        u, s = opt.update(g, s)
        return optax.apply_updates(p, u), s, loss, aux

    first = None
    for _ in range(600):
        params, opt_state, loss, (_, logits, pose) = step(params, opt_state)
        first = float(loss) if first is None else first
    pred = np.asarray(logits) > 0
    truth = maps > 0.5
    iou_explored = (pred[..., 1] & truth[..., 1]).sum() / (pred[..., 1] | truth[..., 1]).sum()
    iou_obstacle = (pred[..., 0] & truth[..., 0]).sum() / (pred[..., 0] | truth[..., 0]).sum()
    assert float(loss) < 0.2 * first
    assert iou_explored > 0.8
    assert iou_obstacle > 0.5, iou_obstacle  # one-cell walls: ~2% of the map
    assert float(np.max(np.abs(np.asarray(pose) - poses))) < 0.1
