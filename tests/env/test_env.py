"""The Gymnasium env: the contract's spaces and info, check_env, seeding, vector envs."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import lab.env  # noqa: F401  (registers lab/Exploration-v0)
from lab.env import ENV_ID, EnvError, ExplorationEnv, make_vector_env
from lab.scenes import SMALL_SCENE, load_scene

SMALL = {"frame_size": 32, "map_size": 48, "max_steps": 60, "local_steps": 6}

INFO_KEYS = {
    "pose",
    "sensor_pose",
    "coverage_m2",
    "coverage_ratio",
    "steps",
    "curve",
    "path",
    "goal_cell",
    "goal_xy",
    "planned_path",
    "gt_obstacle",
    "gt_explorable",
    "map_obstacle",
    "map_explored",
    "map_visited",
    "valid_goals",
    "scene_name",
    "map_frame",
    "pose_noise",
    "pose_estimator",
    "odometry_pose",
}


@pytest.fixture(scope="module")
def scene():
    return load_scene(SMALL_SCENE)


@pytest.mark.parametrize("mode", ["goal", "motion"])
def test_check_env(scene, mode):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(ExplorationEnv(scenes=scene, mode=mode, render_mode="rgb_array", **SMALL))


def test_observation_and_info_contract(scene):
    env = gym.make(ENV_ID, scenes=scene, goals=4, frame_size=64, map_size=40)
    obs, info = env.reset(seed=3)
    assert obs["rgb"].shape == (64, 64, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (64, 64, 1) and obs["depth"].dtype == np.float32
    assert obs["pose"].shape == (3,) and obs["map"].shape == (3, 40, 40)
    assert set(np.unique(obs["map"])) <= {0, 1}
    assert INFO_KEYS <= set(info)
    u = env.unwrapped
    assert u.goals == 4 and env.action_space.n == 16 and u.scene is scene
    h, w = scene.shape
    for k in ("gt_obstacle", "gt_explorable", "map_obstacle", "map_explored", "map_visited"):
        assert info[k].shape == (h, w) and info[k].dtype == bool
    assert info["valid_goals"].shape == (16,) and info["valid_goals"].any()
    x0, y0, side = info["map_frame"]
    assert side == pytest.approx(max(h, w) * scene.resolution)
    obs, reward, terminated, truncated, info = env.step(int(np.flatnonzero(info["valid_goals"])[0]))
    assert not terminated and not truncated and reward >= 0
    assert 1 <= info["steps"] <= 25 and len(info["path"]) == info["steps"] + 1
    assert info["path"].shape[1] == 3 and info["planned_path"].shape[1] == 2
    # goal-cell helpers round-trip
    for a in range(16):
        cx, cy = u.cell_center(a)
        assert x0 < cx < x0 + side and y0 < cy < y0 + side
        assert u.goal_of_xy(cx, cy) == a


def test_reward_is_new_coverage(scene):
    env = ExplorationEnv(scenes=scene, **SMALL)
    _, info = env.reset(seed=0)
    before = info["coverage_m2"]
    _, reward, _, _, info = env.step(
        0 if info["valid_goals"][0] else int(np.argmax(info["valid_goals"]))
    )
    assert reward == pytest.approx(0.02 * (info["coverage_m2"] - before))
    assert info["coverage_ratio"] == pytest.approx(info["coverage_m2"] / scene.explorable_m2)


def test_episode_is_truncated_at_max_steps_and_curve_every_25(scene):
    env = ExplorationEnv(scenes=scene, frame_size=32, map_size=32, max_steps=100, mode="motion")
    env.reset(seed=0)
    for k in range(100):
        _, _, terminated, truncated, info = env.step(k % 3)
        assert not terminated and truncated == (k == 99)
    assert len(info["curve"]) == 4 and info["steps"] == 100
    with pytest.raises(EnvError, match="over"):
        env.step(0)


def test_step_motion_in_goal_mode_counts_steps(scene):
    env = ExplorationEnv(scenes=scene, **SMALL)
    env.reset(seed=1)
    _, _, _, _, info = env.unwrapped.step_motion(2)
    assert info["steps"] == 1
    _, _, _, _, info = env.step(5)
    assert info["steps"] > 1


def test_seeded_determinism_with_noise(scene):
    def run(seed):
        env = ExplorationEnv(scenes=scene, noise=True, **SMALL)
        obs, info = env.reset(seed=seed)
        out = [obs["pose"].copy()]
        for a in (3, 9, 12, 6):
            obs, r, _, _, info = env.step(a)
            out += [obs["pose"].copy(), obs["map"].copy(), np.float64(r), info["pose"].copy()]
        return out

    a, b, c = run(7), run(7), run(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_noise_makes_sensor_pose_drift(scene):
    env = ExplorationEnv(scenes=scene, noise=True, mode="motion", **{**SMALL, "max_steps": 40})
    env.reset(seed=0)
    for k in range(40):
        _, _, _, _, info = env.step([2, 0, 2, 1][k % 4])
    err = np.hypot(*(info["pose"][:2] - info["sensor_pose"][:2]))
    assert 0.0 < err < 1.0


def test_pose_estimator_keeps_the_robot_pose_near_the_truth(scene):
    """Random goals under noise: the refined pose the maps are built with stays closer to
    the truth than the odometry chain beside it; without the estimator they are one."""
    def run(pe):
        env = ExplorationEnv(scenes=scene, noise=True, pose_estimator=pe, frame_size=128,
                             map_size=48, max_steps=300)
        env.reset(seed=1)
        rng = np.random.default_rng(1)
        est, odo = [], []
        done = False
        while not done:
            _, _, term, trunc, info = env.step(int(rng.integers(100)))
            est.append(np.hypot(*(info["pose"][:2] - info["sensor_pose"][:2])))
            odo.append(np.hypot(*(info["pose"][:2] - info["odometry_pose"][:2])))
            done = term or trunc
        return float(np.mean(est)), float(np.mean(odo)), info

    est, odo, info = run(True)
    assert info["pose_estimator"] is True and info["pose_noise"] is True
    assert est < 0.6 * odo, (est, odo)
    est0, odo0, info0 = run(False)
    assert info0["pose_estimator"] is False
    assert est0 == odo0
    # "true", the bound a perfect estimator gives: the maps use the true pose, and the
    # odometry beside it drifts as before
    est1, odo1, info1 = run("true")
    assert info1["pose_estimator"] is True
    assert est1 == 0.0 and odo1 > 0.05, (est1, odo1)
    for bad in ("yes", np.zeros(3)):
        with pytest.raises(EnvError, match="pose_estimator"):
            ExplorationEnv(scenes=scene, noise=True, pose_estimator=bad)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs(scene, mode):
    v = make_vector_env(2, mode, scenes=[scene], **SMALL)
    try:
        obs, infos = v.reset(seed=0)
        assert obs["map"].shape == (2, 3, 48, 48)
        for _ in range(3):
            obs, rew, _term, _trunc, infos = v.step(v.action_space.sample())
        assert rew.shape == (2,) and infos["steps"].shape == (2,)
    finally:
        v.close()


def test_scene_choice_from_a_split_and_a_list(scene):
    env = ExplorationEnv(scenes="val", **SMALL)
    _, info = env.reset(seed=0)
    assert info["scene_name"]
    env = ExplorationEnv(scenes=[scene, SMALL_SCENE], **SMALL)
    _, info = env.reset(seed=0)
    assert info["scene_name"] == scene.name
    # split names in a list: each reset draws a split, then one of its scenes
    env = ExplorationEnv(scenes=["val", "hard-val"], **SMALL)
    names = [env.reset(seed=s)[1]["scene_name"] for s in range(8)]
    assert {n.rsplit("-", 1)[0] for n in names} == {"val", "hard-val"}, names
    _, info = env.reset(seed=0, options={"scene": scene, "start_pose": tuple(scene.start_poses[1])})
    assert np.allclose(info["pose"], scene.start_poses[1], atol=1e-6)


def test_bad_input_is_one_clear_error(scene):
    with pytest.raises(EnvError, match="mode"):
        ExplorationEnv(scenes=scene, mode="fly")
    with pytest.raises(EnvError, match="goals"):
        ExplorationEnv(scenes=scene, goals=0)
    with pytest.raises(EnvError, match="scenes"):
        ExplorationEnv(scenes=[])
    env = ExplorationEnv(scenes=scene, **SMALL)
    with pytest.raises(EnvError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(EnvError, match="goal action"):
        env.step(10_000)
    with pytest.raises(EnvError, match="motion action"):
        env.unwrapped.step_motion(7)
    with pytest.raises(EnvError, match="options"):
        env.reset(options={"bogus": 1})
    with pytest.raises(EnvError, match="obstacle"):
        env.reset(options={"start_pose": (scene.origin[0] + 0.01, scene.origin[1] + 0.01, 0.0)})
    _, info = env.reset(seed=0)  # still usable after the errors
    assert info["steps"] == 0
    assert math.isfinite(info["coverage_m2"])


def test_step_goal_on_a_given_obstacle_map():
    from lab.scenes import FREE, OBSTACLE, finalize_scene

    grid = np.full((64, 128), OBSTACLE, np.uint8)
    grid[2:62, 2:62] = FREE
    grid[2:62, 66:126] = FREE
    grid[22:42, 62:66] = FREE  # the only door, x in [3.1, 3.3)
    scene = finalize_scene("two-rooms", "test:two-rooms", grid, start_poses=[(2.0, 1.6, 0.0)])
    env = ExplorationEnv(scenes=scene, goals=4, frame_size=32, map_size=32, local_steps=60)
    _, info = env.reset(seed=0)
    u = env.unwrapped
    goal = u.goal_of_xy(5.0, 1.6)
    blocked = np.zeros(scene.shape, bool)
    blocked[20:44, 60:68] = True  # a "predicted" map that walls the door up
    _, _, _, _, info = u.step_goal(goal, obstacle_map=blocked)
    assert info["pose"][0] < 3.1  # never went through
    for _ in range(3):
        _, _, _, _, info = u.step_goal(goal)  # the sensor map lets it through
    assert info["pose"][0] > 3.3
    with pytest.raises(EnvError, match="shape"):
        u.step_goal(goal, obstacle_map=np.zeros((3, 3), bool))
    # frame maps come back onto the grid
    back = u.frame.to_grid(u.frame.resample([scene.grid != FREE], 256)[0], scene.shape)
    assert back.shape == scene.shape and (back.astype(bool) == (scene.grid != FREE)).mean() > 0.97


def test_step_goal_continues_odometry_from_a_corrected_pose(scene):
    """A pose estimator's output replaces the drifting sensor pose; the map follows it."""
    env = ExplorationEnv(scenes=scene, noise=True, **{**SMALL, "max_steps": 200, "local_steps": 1})
    _, info = env.reset(seed=0)
    assert info["pose_noise"] is True
    u = env.unwrapped
    for k in range(100):  # turning in place: the sensor's largest drift
        _, _, _, _, info = u.step_motion(k % 2)
    drift = np.hypot(*(info["sensor_pose"][:2] - info["pose"][:2]))
    assert drift > 0.1
    truth = np.asarray(info["pose"], np.float64)
    before = (u.sim.mapper.obstacle.copy(), u.sim.sensor_pose)
    for bad in ((1.0, 2.0), (np.nan, 0.0, 0.0), (1e9, 0.0, 0.0), "x"):
        with pytest.raises(EnvError, match="sensor_pose"):
            u.step_goal(0, sensor_pose=bad)
    assert np.array_equal(u.sim.mapper.obstacle, before[0]) and u.sim.sensor_pose == before[1]
    _, _, _, _, info = u.step_goal(0, sensor_pose=truth)
    # one step from the truth: only that step's sensor noise is left
    assert np.hypot(*(info["sensor_pose"][:2] - info["pose"][:2])) < 0.1 < drift
    _, info = ExplorationEnv(scenes=scene, **SMALL).reset(seed=0)
    assert info["pose_noise"] is False
