"""The NTS loss: every term finite, the total falls on a fixed batch, both configs train."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.agent import Learner
from lab.agent.loss import step_scale
from lab.nts.config import make_config
from lab.nts.loss import (
    bilinear_cells,
    make_nts_loss,
    map_loss,
    nts_loss,
    slam_step_index,
    slam_terms,
    soft_dice_loss,
)
from lab.nts.model import build_model, init_params, train_config
from lab.nts.networks import soft_argmax

from .nts_helpers import PAPER_TINY, TINY, fixed_batch

TERMS = ("loss", "value_loss", "reward_loss", "policy_loss", "map_loss", "pose_loss", "l2",
         "obstacle_iou", "explored_iou", "pose_error_m")


@pytest.mark.slow
def test_terms_finite_and_total_falls():
    cfg = make_config(TINY, warmup_updates=1)
    model = build_model(cfg)
    tcfg = train_config(cfg)
    learner = Learner(model, tcfg, loss_fn=make_nts_loss(model, cfg, tcfg))
    state = learner.init_from_params(init_params(model, cfg))
    batch = fixed_batch(cfg)
    losses = []
    for _ in range(12):
        state, m = learner.update(state, batch)
        for k in TERMS:
            assert np.isfinite(float(m[k])), k
        assert m["priorities"].shape == (cfg.batch_size,)
        losses.append(float(m["loss"]))
    assert losses[-1] < 0.7 * losses[0], losses


def _perfect(batch):
    """Map logits matching the batch's targets, its poses, and position logits = log of the
    bilinear target (the best the heatmap can do)."""
    target = np.asarray(batch.extras["map"], np.float32) / 255.0  # [B, K+1, R, R, 2]
    good = np.where(target > 0.5, 20.0, -20.0).astype(np.float32)
    pose = np.asarray(batch.extras["pose"]).copy()
    r = target.shape[2]
    wy, wx = bilinear_cells(jnp.asarray(pose[..., :2]), r)
    heat = np.log(np.asarray(wy)[..., :, None] * np.asarray(wx)[..., None, :] + 1e-12)
    return target, good, pose, heat.astype(np.float32)


def test_slam_terms_by_hand(tiny_cfg):
    """Perfect logits give ~0 map loss and IoU 1, flipped ones a large loss and IoU 0; the
    heatmap CE is least at the true cell; pose error in metres."""
    batch = fixed_batch(tiny_cfg)
    _, good, pose, heat = _perfect(batch)
    map_l, pose_l, m = slam_terms((good, pose, heat), batch, tiny_cfg)
    assert float(np.max(map_l)) < 1e-6
    assert float(m["obstacle_iou"]) == pytest.approx(1.0)
    assert float(m["explored_iou"]) == pytest.approx(1.0)
    assert float(m["pose_error_m"]) == pytest.approx(0.0, abs=1e-5)
    shifted = np.roll(heat, 3, axis=-1)  # the heatmap 3 cells off
    _, pose_far, _ = slam_terms((good, pose, shifted), batch, tiny_cfg)
    assert float(np.min(pose_far)) > float(np.max(pose_l)) + 1.0
    off = pose.copy()
    off[..., 0] += 0.1  # 0.1 of an 8 m side = 0.8 m
    map_l, _, m = slam_terms((-good, off, heat), batch, tiny_cfg)
    assert float(np.min(map_l)) > 5.0
    assert float(m["explored_iou"]) == pytest.approx(0.0)
    assert float(m["obstacle_iou"]) == pytest.approx(0.0)
    assert float(m["pose_error_m"]) == pytest.approx(0.8, rel=1e-5)


def test_soft_argmax_of_the_bilinear_target_is_the_position():
    xy = jnp.asarray([[0.3, 0.71], [0.02, 0.99], [0.5, 0.5]], jnp.float32)
    wy, wx = bilinear_cells(xy, 16)
    np.testing.assert_allclose(np.asarray(wy.sum(-1)), 1.0, atol=1e-6)
    heat = jnp.log(wy[:, :, None] * wx[:, None, :] + 1e-12)
    got = np.asarray(soft_argmax(heat))
    inside = np.clip(np.asarray(xy), 0.5 / 16, 1 - 0.5 / 16)  # clamped to the outer centres
    np.testing.assert_allclose(got, inside, atol=1e-5)


def test_dice_sees_the_rare_walls(tiny_cfg):
    """Predicting "no obstacle" everywhere costs the dice term ~1 (its BCE is small: walls are
    rare); the perfect map costs ~0; dice_weight scales that term alone."""
    batch = fixed_batch(tiny_cfg)
    target, good, _, _ = _perfect(batch)
    none = good.copy()
    none[..., 0] = -20.0
    t = jnp.asarray(target)
    np.testing.assert_allclose(np.asarray(soft_dice_loss(good[..., 0], t[..., 0])), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(soft_dice_loss(none[..., 0], t[..., 0])), 1.0, atol=5e-3)
    with_dice = map_loss(none, t, dice_weight=2.0)
    plain = map_loss(none, t, dice_weight=0.0)
    np.testing.assert_allclose(np.asarray(with_dice - plain), 2.0, atol=1e-2)


def test_obstacle_weight_scales_only_the_obstacle_positives(tiny_cfg):
    """obstacle_pos_weight scales only the obstacle channel's positive BCE term."""
    cfg = dataclasses.replace(tiny_cfg, dice_weight=0.0)
    batch = fixed_batch(cfg)
    target, good, pose, logits = _perfect(batch)
    zero = np.zeros_like(good)  # p = 0.5 everywhere: BCE log 2 per cell per channel
    map1, _, _ = slam_terms((zero, pose, logits), batch,
                            dataclasses.replace(cfg, obstacle_pos_weight=1.0))
    map3, _, _ = slam_terms((zero, pose, logits), batch,
                            dataclasses.replace(cfg, obstacle_pos_weight=3.0))
    frac = np.mean(target[..., 0], axis=(-2, -1))  # [B, K+1] mean obstacle target
    np.testing.assert_allclose(np.asarray(map3 - map1), 2.0 * np.log(2.0) * frac, rtol=1e-4,
                               atol=1e-6)


def test_masked_steps_do_not_count(tiny_cfg):
    cfg = tiny_cfg
    model = build_model(cfg)
    params = init_params(model, cfg)
    tcfg = train_config(cfg)
    loss = jax.jit(lambda p, b: nts_loss(model, p, b, cfg, tcfg)[1])
    batch = fixed_batch(cfg)
    a = loss(params, batch)
    assert float(a["map_loss"]) > 0.0 and float(a["pose_loss"]) > 0.0
    c = loss(params, batch._replace(state_mask=np.zeros_like(batch.state_mask)))
    assert float(c["map_loss"]) == 0.0 and float(c["pose_loss"]) == 0.0
    for k in ("value_loss", "reward_loss", "policy_loss"):
        assert float(a[k]) == pytest.approx(float(c[k]), rel=1e-5)


@pytest.mark.slow
def test_paper_config_trains_a_couple_of_updates():
    cfg = make_config(PAPER_TINY)
    model = build_model(cfg)
    tcfg = train_config(cfg)
    learner = Learner(model, tcfg, loss_fn=make_nts_loss(model, cfg, tcfg))
    state = learner.init_from_params(init_params(model, cfg))
    batch = fixed_batch(cfg)
    for _ in range(2):
        state, m = learner.update(state, batch)
    assert int(state.step) == 2
    assert all(np.isfinite(float(m[k])) for k in TERMS)


def test_slam_step_index_covers_every_imagined_step_equally():
    idx = np.asarray(slam_step_index(10, 5))
    assert idx.shape == (10, 2)
    assert (idx[:, 0] == 0).all()
    assert sorted(idx[:, 1].tolist()) == [1, 1, 2, 2, 3, 3, 4, 4, 5, 5]


def test_root_plus_one_slam_loss_is_the_root_and_the_sampled_step(tiny_cfg):
    """"root+one" = the per-step SLAM losses at step 0 and step 1 + (b mod K), weighted 1;
    "all" = every step, weighted like the MuZero terms (step k >= 1 by 1/K); both against
    the heads applied by `unroll` on the same parameters."""
    cfg_all = dataclasses.replace(tiny_cfg, slam_steps="all")
    cfg_one = dataclasses.replace(tiny_cfg, slam_steps="root+one")
    model = build_model(cfg_all)  # the parameters do not depend on slam_steps
    params = init_params(model, cfg_all)
    tcfg = train_config(cfg_all)
    batch = fixed_batch(cfg_all)
    # jitted, as training runs them (op by op, the net and the loss compile hundreds of kernels)
    per_step = jax.jit(lambda p, b: slam_terms(model.unroll(p, b).extras["slam"], b, cfg_all))
    map_l, pose_l, _ = per_step(params, batch)  # [B, K+1]
    mask = np.asarray(batch.state_mask, np.float32)
    b, k1 = mask.shape
    rows = np.arange(b)
    k = 1 + rows % (k1 - 1)
    want_map = np.mean(np.asarray(map_l)[:, 0] * mask[:, 0]
                       + np.asarray(map_l)[rows, k] * mask[rows, k])
    want_pose = np.mean(np.asarray(pose_l)[:, 0] * mask[:, 0]
                        + np.asarray(pose_l)[rows, k] * mask[rows, k])
    one = jax.jit(lambda p, b: nts_loss(model, p, b, cfg_one, tcfg)[1])(params, batch)
    every = jax.jit(lambda p, b: nts_loss(model, p, b, cfg_all, tcfg)[1])(params, batch)
    weights = mask * np.asarray(step_scale(k1))[None, :]  # "all": the MuZero terms' weights
    np.testing.assert_allclose(float(every["map_loss"]),
                               np.mean(np.sum(np.asarray(map_l) * weights, axis=1)), rtol=1e-4)
    np.testing.assert_allclose(float(every["pose_loss"]),
                               np.mean(np.sum(np.asarray(pose_l) * weights, axis=1)), rtol=1e-4)
    np.testing.assert_allclose(float(one["map_loss"]), want_map, rtol=1e-4)
    np.testing.assert_allclose(float(one["pose_loss"]), want_pose, rtol=1e-4)
    for key in ("value_loss", "reward_loss", "policy_loss", "obstacle_iou"):
        np.testing.assert_allclose(float(one[key]), float(every[key]), rtol=1e-5)
