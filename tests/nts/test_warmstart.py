"""The supervised SLAM warm start: baseline frames, a fit that lowers the SLAM loss, scores."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from lab.nts.config import make_config
from lab.nts.model import build_model, init_params
from lab.nts.warmstart import SlamFrames, collect_frames, evaluate_slam, warm_start_slam
from lab.scenes import SMALL_SCENE

from .test_slam import TINY_SLAM


@pytest.fixture(scope="module")
def setup():
    cfg = make_config(TINY_SLAM, frame_size=64)
    frames = collect_frames(cfg, SMALL_SCENE, episodes=1, seed=3, max_steps=60)
    return cfg, frames


def test_collect_frames_shapes(setup):
    cfg, f = setup
    n = len(f)
    assert n >= 4
    s, r = cfg.input_size, cfg.map_size
    assert f.obs.shape == (n, s, s, cfg.input_channels) and f.obs.dtype == np.uint8
    assert f.map.shape == (n, r, r, 2) and set(np.unique(f.map)) <= {0, 255}
    assert f.pose.shape == (n, 4) and f.side.shape == (n,) and np.all(f.side > 0)
    np.testing.assert_allclose(f.sensor_pose, f.pose, atol=1e-5)  # no noise: exact sensor
    acts = f.action
    assert np.any(acts >= 0) and np.any(acts == -1)  # frontier goals, random: none
    assert acts.max() < cfg.num_actions
    with pytest.raises(ValueError, match="drivers"):
        collect_frames(cfg, SMALL_SCENE, drivers=("oracle",))


@pytest.mark.slow
def test_warm_start_lowers_the_slam_loss(setup):
    cfg, frames = setup
    params = init_params(build_model(cfg), cfg, 0)
    before = jax.tree_util.tree_map(np.asarray, params)
    fitted, log = warm_start_slam(params, cfg, frames, steps=60, batch=8, learning_rate=3e-3,
                                  policy_weight=1.0, log_every=1)
    first, last = log[0], np.mean([r["loss"] for r in log[-5:]])
    assert last < 0.6 * first["loss"], (first["loss"], last)
    assert log[-1]["policy_loss"] < log[0]["policy_loss"]
    # the input params are untouched; dynamics get no gradient from the SLAM loss
    jax.tree_util.tree_map(np.testing.assert_array_equal, before,
                           jax.tree_util.tree_map(np.asarray, params))
    dyn = [k for k in fitted if k.startswith("dynamics")]
    assert dyn
    for k in dyn:
        jax.tree_util.tree_map(np.testing.assert_array_equal, fitted[k], params[k])
    assert not np.array_equal(fitted["representation_1/conv2_d"]["w"],
                              params["representation_1/conv2_d"]["w"])
    scores = evaluate_slam(fitted, cfg, frames)
    base = evaluate_slam(params, cfg, frames)
    assert scores["frames"] == len(frames)
    assert 0.0 <= scores["obstacle_iou"] <= 1.0 and 0.0 <= scores["explored_iou"] <= 1.0
    assert scores["pose_error_m"] < base["pose_error_m"]
    assert scores["sensor_pose_error_m"] == pytest.approx(0.0, abs=1e-4)


def test_bad_arguments(setup):
    cfg, frames = setup
    params = init_params(build_model(cfg), cfg, 0)
    with pytest.raises(ValueError, match="steps or seconds"):
        warm_start_slam(params, cfg, frames)
    with pytest.raises(ValueError, match="steps must be"):
        warm_start_slam(params, cfg, frames, steps=0)
    empty = SlamFrames(*(a[:0] for a in frames))
    with pytest.raises(ValueError, match="no frames"):
        warm_start_slam(params, cfg, empty, steps=1)
