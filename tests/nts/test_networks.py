"""Shapes of every NTS module under both configs; the action encoding; config errors."""

from __future__ import annotations

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.nts.config import ConfigError, make_config
from lab.nts.model import SLAM, build_model, example_obs, init_params
from lab.nts.networks import (
    Dynamics,
    Prediction,
    Representation,
    SlamHead,
    action_planes,
    depth_to_space,
    map_memory,
    space_to_depth,
)


@pytest.mark.parametrize("name", ["small", "paper"])
def test_module_shapes(name):
    cfg = make_config(name)
    b = 2

    def forward(obs, action):
        h = Representation(cfg)(obs)
        policy, value = Prediction(cfg)(h)
        nxt, reward = Dynamics(cfg)(h, action)
        map_logits, pose, pos_logits = SlamHead(cfg)(nxt)
        return h, policy, value, nxt, reward, map_logits, pose, pos_logits

    f = hk.without_apply_rng(hk.transform(forward))
    obs = jax.ShapeDtypeStruct((b, cfg.input_size, cfg.input_size, cfg.input_channels), jnp.uint8)
    act = jax.ShapeDtypeStruct((b,), jnp.int32)
    params = jax.eval_shape(f.init, jax.random.PRNGKey(0), obs, act)
    out = jax.eval_shape(f.apply, params, obs, act)
    h, a = cfg.hidden_size, cfg.num_actions
    c = cfg.hidden_channels + cfg.memory_channels
    assert cfg.memory_channels == 3 * (cfg.map_size // h) ** 2
    assert out[0].shape == (b, h, h, c)
    assert out[1].shape == (b, a)
    assert out[2].shape == (b, 2 * cfg.value_support + 1)
    assert out[3].shape == (b, h, h, c)
    assert out[4].shape == (b, 2 * cfg.reward_support + 1)
    assert out[5].shape == (b, cfg.map_size, cfg.map_size, 2)
    assert out[6].shape == (b, 4)
    assert out[7].shape == (b, cfg.map_size, cfg.map_size)  # the heatmap pose head's logits


def test_paper_config_matches_table_ii():
    cfg = make_config("paper")
    assert (cfg.frame_size, cfg.input_size) == (256, 128)
    assert (cfg.hidden_size, cfg.hidden_channels, cfg.dynamics_blocks) == (16, 64, 8)
    assert (cfg.num_simulations, cfg.unroll_steps, cfg.td_steps) == (30, 5, 10)
    assert (cfg.trajectories, cfg.samples_per_trajectory) == (4, 16)


def test_model_hidden_state_is_scaled_and_heads_decode(tiny_cfg):
    model = build_model(tiny_cfg)
    obs = np.random.default_rng(0).integers(0, 255, example_obs(tiny_cfg, 3).shape, dtype=np.uint8)
    params = init_params(model, tiny_cfg)  # the init program every tiny-config test shares

    @jax.jit
    def forward(params, obs):
        inf = model.initial_inference(params, obs)
        nxt = model.recurrent_inference(params, inf.hidden, jnp.array([0, 5, 99]))
        return inf.hidden, nxt.hidden, model.apply_head(params, SLAM, inf.hidden)

    hid, nxt, (map_logits, pose, _) = forward(params, obs)
    assert float(hid.min()) >= 0.0 and float(hid.max()) <= 1.0 + 1e-6
    assert float(nxt.max()) <= 1.0 + 1e-6 and float(nxt.min()) >= 0.0
    assert map_logits.shape == (3, tiny_cfg.map_size, tiny_cfg.map_size, 2)
    assert pose.shape == (3, 4)


@pytest.mark.parametrize("goals,hidden", [(10, 16), (4, 16), (10, 8)])
def test_spatial_action_plane_marks_the_goal_cell(goals, hidden):
    cfg = make_config("small", goals=goals, hidden_size=hidden,
                      repr_channels=(16,) * int(np.log2(64 // hidden)),
                      slam_channels=(8,) * int(np.log2(64 // hidden)))
    planes = action_planes(cfg)  # [A, h, h]
    assert planes.shape == (goals * goals, hidden, hidden)
    assert planes.min() >= 0.0 and planes.max() <= 1.0 + 1e-6
    # the planes tile the grid: every hidden cell is covered exactly once in total
    np.testing.assert_allclose(planes.sum(0), 1.0, atol=1e-5)
    # goal cell (row gi, col gj) lights up the matching corner of the hidden grid
    last = goals * goals - 1
    assert planes[0, 0, 0] > 0 and planes[0, -1, -1] == 0
    assert planes[last, -1, -1] > 0 and planes[last, 0, 0] == 0
    assert planes[goals - 1, 0, -1] > 0  # row 0, last column


@pytest.mark.parametrize("bad", [{"slam_steps": "some"}, {"policy": "ucb"}, {"goals": 1},
                                 {"nonsense": 3}, {"input_size": 48}])
def test_bad_config_is_rejected(bad):
    with pytest.raises(ConfigError):
        make_config("small", **bad)


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown NTS config"):
        make_config("huge")


def test_space_to_depth_round_trips():
    x = jnp.asarray(np.random.default_rng(0).random((2, 16, 16, 3)), jnp.float32)
    y = space_to_depth(x, 4)
    assert y.shape == (2, 4, 4, 48)
    np.testing.assert_array_equal(np.asarray(y[0, 1, 2, :3]), np.asarray(x[0, 4, 8]))
    np.testing.assert_array_equal(np.asarray(depth_to_space(y, 4)), np.asarray(x))


@pytest.mark.parametrize("name", ["small", "paper"])
def test_map_memory_carries_the_robots_map_at_map_resolution(name):
    """The hidden state's memory decodes back to the input's obstacle/explored/frontier
    planes, pooled to map_size; the untrained dynamics keep it, the head starts from it."""
    cfg = make_config(name)
    model = build_model(cfg)
    obs = np.zeros(example_obs(cfg, 1).shape, np.uint8)
    s = cfg.input_size
    obs[0, : s // 2, :, 3] = 255  # obstacle over the lower half of the frame
    obs[0, :, : s // 4, 4] = 255  # explored: the left quarter
    params = model.init(jax.random.PRNGKey(0), obs)
    h = model.represent(params, obs)
    mem = depth_to_space(h[..., cfg.hidden_channels:], cfg.map_size // cfg.hidden_size)
    r = cfg.map_size
    want = np.zeros((r, r, 3), np.float32)
    want[: r // 2, :, 0] = 1.0
    want[:, : r // 4, 1] = 1.0
    np.testing.assert_allclose(np.asarray(mem[0]), want, atol=1e-6)
    np.testing.assert_allclose(np.asarray(map_memory(jnp.asarray(obs, jnp.float32) / 255.0, cfg)),
                               np.asarray(h[..., cfg.hidden_channels:]), atol=1e-6)
    nxt, _ = model.dynamics(params, h, jnp.array([3]))
    np.testing.assert_allclose(np.asarray(nxt[..., cfg.hidden_channels:]),
                               np.asarray(h[..., cfg.hidden_channels:]), atol=1e-6)
    map_logits = np.asarray(model.apply_head(params, SLAM, h)[0][0])
    assert (map_logits[: r // 2, :, 0] > 0).mean() > 0.95  # the given obstacles
    assert (map_logits[r // 2:, :, 0] < 0).mean() > 0.95
    assert (map_logits[:, : r // 4, 1] > 0).mean() > 0.95
