"""The acting agent: masking, decoding tree nodes, parameters and checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

from lab.agent import CheckpointError, TreeView
from lab.nts import NTSAgent, make_agent
from lab.nts.agent import bounded_correction
from lab.nts.config import ConfigError
from lab.sim.goal_utility import LAMBDA, goal_log_utility

from .nts_helpers import TINY, fake_obs_info


@pytest.fixture(scope="module")
def agent():
    return make_agent(config=TINY, goals=10, seed=0)


def test_act_returns_a_full_decision(agent):
    obs, info = fake_obs_info(agent.cfg)
    d = agent.act(obs, info)
    assert 0 <= d.action < 100
    assert d.weights.shape == (100,) and d.weights.dtype == np.float32
    assert np.isclose(d.weights.sum(), 1.0, atol=1e-4)
    assert isinstance(d.tree, TreeView) and d.tree.num_nodes == agent.cfg.num_simulations + 1
    pm = d.extras["predicted_map"]
    assert pm.shape == (2, 60, 60) and pm.dtype == np.float32  # the obs map's frame and size
    assert pm.min() >= 0.0 and pm.max() <= 1.0
    assert d.extras["predicted_pose"].shape == (3,)
    assert 0.0 <= d.extras["obstacle_iou"] <= 1.0 and 0.0 <= d.extras["explored_iou"] <= 1.0
    assert d.extras["pose_error_m"] >= 0.0
    assert "corrected_pose" not in d.extras  # no pose noise in this info


def test_masking_keeps_search_off_invalid_goals(agent):
    valid = np.zeros(100, bool)
    valid[[7, 42, 93]] = True
    obs, info = fake_obs_info(agent.cfg, valid=valid)
    for seed in range(3):
        agent.reset(obs, info, seed=seed)
        d = agent.act(obs, info)
        assert d.action in (7, 42, 93)
        assert np.all(d.weights[~valid] == 0.0)
        root_children = d.tree.action[(d.tree.parent == 0) & (d.tree.visits > 0)]
        assert set(root_children.tolist()) <= {7, 42, 93}


def test_decode_every_node_of_the_tree(agent):
    obs, info = fake_obs_info(agent.cfg)
    d = agent.act(obs, info)
    root = agent.decode(0)
    np.testing.assert_allclose(root["map"], d.extras["predicted_map"], atol=1e-6)
    np.testing.assert_allclose(root["pose"], d.extras["predicted_pose"], atol=1e-6)
    maps = []
    for node in range(d.tree.num_nodes):
        out = agent.decode(node)
        assert out["map"].shape == (2, 60, 60) and out["pose"].shape == (3,)
        maps.append(out["map"])
    assert any(not np.allclose(maps[0], m) for m in maps[1:])  # imagined states differ
    for bad in (-1, d.tree.num_nodes, 1.5, "0"):
        with pytest.raises(ValueError, match="node must be"):
            agent.decode(bad)


def test_decode_before_any_search(agent):
    fresh = NTSAgent(agent.cfg, agent.params)
    with pytest.raises(ValueError, match="no search tree"):
        fresh.decode(0)


def test_wrong_goal_count_is_rejected(agent):
    obs, info = fake_obs_info(agent.cfg, valid=np.ones(16, bool))
    with pytest.raises(ValueError, match="valid_goals"):
        agent.act(obs, info)


def test_predicted_planner_map_gives_the_planner_a_grid(agent):
    a = NTSAgent(agent.cfg, agent.params, planner_map="predicted")
    obs, info = fake_obs_info(a.cfg)
    d = a.act(obs, info)
    grid = d.extras["planner_obstacle"]
    assert grid.shape == info["gt_obstacle"].shape and grid.dtype == bool
    with pytest.raises(ConfigError):
        NTSAgent(agent.cfg, agent.params, planner_map="imagined")


def test_save_load_round_trip_and_set_params(agent, tmp_path):
    path = agent.save(tmp_path / "a.ckpt")
    other = make_agent(config=TINY, goals=10, seed=1)
    other.load(path)
    obs, info = fake_obs_info(agent.cfg)
    agent.reset(obs, info, seed=5)
    other.reset(obs, info, seed=5)
    assert agent.act(obs, info).action == other.act(obs, info).action
    again = make_agent(checkpoint=path, goals=10)
    assert again.cfg == agent.cfg
    with pytest.raises(CheckpointError, match="G=10"):
        make_agent(checkpoint=path, goals=4)
    with pytest.raises(CheckpointError):
        agent.set_params({"nope": {"w": np.zeros(3)}})


@pytest.mark.parametrize("damage", ["garbage", "truncated", "missing", "other_goals"])
def test_corrupt_checkpoint_gives_a_clear_error_and_keeps_the_agent(agent, tmp_path, damage):
    good = agent.save(tmp_path / "good.ckpt")
    bad = tmp_path / "bad.ckpt"
    if damage == "garbage":
        bad.write_bytes(b"definitely not a checkpoint")
    elif damage == "truncated":
        bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif damage == "other_goals":
        make_agent(config=TINY, goals=4).save(bad)
    before = agent.params
    with pytest.raises(CheckpointError) as e:
        agent.load(bad)
    msg = str(e.value)
    assert str(bad) in msg or "G=4" in msg
    assert agent.params is before
    with pytest.raises(CheckpointError):
        make_agent(checkpoint=bad, goals=10)


@pytest.mark.slow
def test_paper_config_acts():
    a = make_agent(config="paper", goals=10)
    assert a.cfg.num_simulations == 30 and a.cfg.policy == "muzero"
    obs, info = fake_obs_info(a.cfg)
    assert obs["rgb"].shape == (256, 256, 3)
    d = a.act(obs, info)
    assert 0 <= d.action < 100 and d.tree.num_nodes == 31
    assert d.extras["predicted_map"].shape == (2, 60, 60)


def test_pose_correction_under_noise(agent):
    """Under pose noise with no pose estimator in the env, the decision carries the bounded
    correction towards the SLAM head's pose; without noise, or with the env's own estimator,
    it does not."""
    obs, info = fake_obs_info(agent.cfg)
    noisy = dict(info, pose_noise=True, sensor_pose=np.array([2.3, 2.1, 0.2], np.float32))
    d = agent.act(obs, noisy)
    np.testing.assert_allclose(d.extras["corrected_pose"],
                               bounded_correction(obs["pose"], d.extras["predicted_pose"]))
    # the sensor's error is reported beside the head's
    assert d.extras["sensor_pose_error_m"] == pytest.approx(np.hypot(0.3, 0.4), rel=1e-5)
    assert "corrected_pose" not in agent.act(obs, info).extras
    assert "corrected_pose" not in agent.act(obs, dict(noisy, pose_estimator=True)).extras


def test_bounded_correction_by_hand():
    s = np.array([1.0, 1.0, 3.1])
    np.testing.assert_allclose(bounded_correction(s, [1.1, 1.0, 3.1]), [1.1, 1.0, 3.1], atol=1e-6)
    far = bounded_correction(s, [4.0, 5.0, -3.1], max_m=0.5, max_rad=0.1)
    np.testing.assert_allclose(far[:2], [1.3, 1.4], atol=1e-6)  # 0.5 m along (3, 4)
    # heading: 3.1 -> -3.1 is +0.083 rad across the wrap, within the 0.1 bound
    np.testing.assert_allclose(far[2], -3.1, atol=1e-5)
    np.testing.assert_allclose(bounded_correction(s, [1.0, 1.0, 2.0], max_rad=0.1)[2], 3.0,
                               atol=1e-6)


def test_the_stale_goal_mask_masks_goals_that_did_not_grow_the_map(agent):
    """A goal chosen in the last `stale_window` decisions that grew the robot's explored map
    by less than 0.25 m^2 is masked at the root; a goal whose decision grew it is not; the
    mask gives way when it would leave no goal; stale_window=0 turns it off."""
    obs, info = fake_obs_info(agent.cfg)
    a = NTSAgent(agent.cfg, agent.params, stale_window=2)
    a.reset(obs, info, seed=0)
    first = a.act(obs, info)
    assert first.extras["stale_goals"].size == 0
    second = a.act(obs, info)  # the same map: the first goal gained nothing
    assert second.extras["stale_goals"].tolist() == [first.action]
    assert second.action != first.action and second.weights[first.action] == 0.0
    third = a.act(obs, info)
    assert sorted(third.extras["stale_goals"].tolist()) == sorted({first.action, second.action})
    grown = {**obs, "map": obs["map"].copy()}
    grown["map"][1, 40:50, 10:40] = 1  # 300 cells of 0.01 m^2: 3 m^2 more explored
    fourth = a.act(grown, info)
    # the window holds the last two decisions: the second (no gain) and the third (grew it)
    assert fourth.extras["stale_goals"].tolist() == [second.action]
    # with two valid goals, both stale: the search still gets them
    valid = np.zeros(100, bool)
    valid[[first.action, second.action]] = True
    obs2, info2 = fake_obs_info(agent.cfg, valid=valid)
    b = NTSAgent(agent.cfg, agent.params, stale_window=4)
    b.reset(obs2, info2, seed=0)
    picks = [b.act(obs2, info2).action for _ in range(4)]
    assert set(picks) <= {first.action, second.action}
    off = NTSAgent(agent.cfg, agent.params, stale_window=0)
    off.reset(obs, info, seed=0)
    for _ in range(3):
        assert off.act(obs, info).extras["stale_goals"].size == 0


def test_the_utility_prior_steers_the_root_towards_the_goals_worth_most(agent):
    """utility_prior=w (1 by default) adds w * log(1 + utility) of every goal cell (the
    utility frontier's score on the robot's own map) to the root's prior logits; 0 leaves the
    search alone."""
    assert agent.utility_prior == 1.0
    obs, info = fake_obs_info(agent.cfg)
    info = {**info, "traversible": np.ones((120, 120), bool)}
    lu = goal_log_utility(obs, info, agent.goals, LAMBDA)
    best = int(np.argmax(lu))

    def act(w, i=info):
        agent.utility_prior = w
        agent.reset(obs, i, seed=0)  # the same key, and no stale goals
        d = agent.act(obs, i)
        return d, np.asarray(agent._tree.children_prior_logits[0, 0])

    try:
        plain, base = act(0.0)
        assert plain.action != best  # the untrained prior would go elsewhere
        steered, root = act(100.0)
        assert steered.action == best
        finite = np.isfinite(lu)
        shift = root - base - 100.0 * np.where(finite, lu, 0.0)  # mctx shifts logits by their max
        np.testing.assert_allclose(shift, shift[0], atol=0.05)
        # without the planner's map (an env that does not give one) the prior is left alone
        no_map = {k: v for k, v in info.items() if k != "traversible"}
        assert act(100.0, no_map)[0].action == act(0.0, no_map)[0].action == plain.action
    finally:
        agent.utility_prior = 1.0
    for bad in (-1.0, float("inf"), "much", None):
        with pytest.raises(ConfigError, match="utility_prior"):
            NTSAgent(agent.cfg, agent.params, utility_prior=bad)
