"""Counterfactual goals: tried in copies, the episode untouched, their rewards the real ones."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from lab.nts.config import make_config
from lab.nts.counterfactual import Counterfactuals
from lab.nts.envs import SlamTargetsFn, make_env
from lab.nts.loss import counterfactual_loss, nts_loss
from lab.nts.model import build_model, init_params, train_config
from lab.scenes import SMALL_SCENE

from .nts_helpers import TINY, fixed_batch


def _env(trials: int):
    return make_env(make_config(TINY, frame_size=64, counterfactuals=trials), SMALL_SCENE, 120)


def test_trials_leave_the_episode_untouched_and_report_the_goals_real_rewards():
    tried, plain = _env(3), _env(0)
    assert isinstance(tried, Counterfactuals) and not isinstance(plain, Counterfactuals)
    _, info = tried.reset(seed=4)
    _, plain_info = plain.reset(seed=4)
    for _ in range(3):
        cf = info["counterfactual"]
        assert cf["mask"].all() and np.asarray(info["valid_goals"])[cf["actions"]].all()
        a = int(cf["actions"][1])
        _, r, _, done, info = tried.step(a)
        _, r_plain, _, _, plain_info = plain.step(a)
        # the trial of this goal gained what stepping the episode itself with it gains
        assert cf["rewards"][1] == pytest.approx(r * 10.0)  # x reward_scale
        assert r == r_plain and info["coverage_m2"] == plain_info["coverage_m2"]
        np.testing.assert_array_equal(info["pose"], plain_info["pose"])
    rewards = SlamTargetsFn(make_config(TINY))(info)
    assert {"cf_actions", "cf_rewards", "cf_mask"} <= set(rewards)
    assert "cf_actions" not in SlamTargetsFn(make_config(TINY))(plain_info)


def test_the_last_state_of_an_episode_tries_nothing_and_the_goals_follow_the_seed():
    env = _env(2)
    _, first = env.reset(seed=1)
    _, again = env.reset(seed=1)
    np.testing.assert_array_equal(first["counterfactual"]["actions"],
                                  again["counterfactual"]["actions"])
    done, info = False, again
    while not done:
        _, _, term, trunc, info = env.step(int(info["counterfactual"]["actions"][0]))
        done = term or trunc
    assert not info["counterfactual"]["mask"].any()
    with pytest.raises(ValueError, match="trials"):
        Counterfactuals(env.env, 0)


def test_the_loss_trains_the_reward_of_the_tried_goals_and_ignores_masked_ones():
    cfg = make_config(TINY)
    model = build_model(cfg)
    params = init_params(model, cfg)
    batch = fixed_batch(cfg)
    b, k1, m = cfg.batch_size, cfg.unroll_steps + 1, 3
    rng = np.random.default_rng(0)
    actions = rng.integers(0, cfg.num_actions, (b, k1, m)).astype(np.int32)
    rewards = np.full((b, k1, m), 2.0, np.float32)
    mask = np.ones((b, k1, m), bool)
    mask[0] = False  # row 0 tried nothing
    batch = batch._replace(extras={**batch.extras, "cf_actions": actions,
                                   "cf_rewards": rewards, "cf_mask": mask})

    def loss(p):
        hidden = model.represent(p, batch.obs)
        return counterfactual_loss(model, p, hidden, batch)

    per_row = np.asarray(loss(params))
    assert per_row.shape == (b,) and per_row[0] == 0.0 and (per_row[1:] > 0).all()

    def predicted(p):  # the model's reward for the tried goals of row 1
        hidden = model.represent(p, batch.obs)[1:2].repeat(m, 0)
        _, logits = model.dynamics(p, hidden, actions[1, 0])
        return np.asarray(model.to_scalar(logits, cfg.reward_support))

    before = predicted(params)
    grad = jax.jit(jax.grad(lambda p: loss(p).sum()))
    for _ in range(30):
        params = jax.tree_util.tree_map(lambda x, g: x - 0.05 * g, params, grad(params))
    after = predicted(params)
    assert np.all(np.abs(after - 2.0) < np.abs(before - 2.0))
    assert float(np.asarray(loss(params))[1:].mean()) < 0.5 * float(per_row[1:].mean())


def test_the_nts_loss_adds_the_term_only_where_goals_were_tried():
    cfg = make_config(TINY)
    model = build_model(cfg)
    params = init_params(model, cfg)
    tcfg = train_config(cfg)
    plain = fixed_batch(cfg)
    b, k1 = cfg.batch_size, cfg.unroll_steps + 1
    tried = plain._replace(extras={
        **plain.extras, "cf_actions": np.zeros((b, k1, 2), np.int32),
        "cf_rewards": np.full((b, k1, 2), 3.0, np.float32), "cf_mask": np.ones((b, k1, 2), bool)})
    loss_plain, aux_plain = nts_loss(model, params, plain, cfg, tcfg)
    loss_tried, aux = nts_loss(model, params, tried, cfg, tcfg)
    assert "counterfactual_loss" not in aux_plain and float(aux["counterfactual_loss"]) > 0
    heavier = make_config(TINY, counterfactual_weight=2.0)
    loss_heavier, _ = nts_loss(model, params, tried, heavier, tcfg)
    np.testing.assert_allclose(float(loss_tried) - float(loss_plain),
                               float(aux["counterfactual_loss"]), rtol=1e-4)
    np.testing.assert_allclose(float(loss_heavier) - float(loss_plain),
                               2.0 * float(aux["counterfactual_loss"]), rtol=1e-4)
