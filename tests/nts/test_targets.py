"""SLAM targets and input preprocessing, against hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest

from lab.nts.config import make_config
from lab.nts.preprocess import frontier, map_planes, preprocess
from lab.nts.targets import (
    SlamTargets,
    decode_pose,
    frame_index,
    map_target,
    occupancy,
    pose_target,
    resample,
)

from .nts_helpers import fake_obs_info


def test_resample_by_hand():
    # 8 x 8 grid at 0.5 m in a 4 m frame resampled to 2 x 2: each target cell = 16 fine cells
    mask = np.zeros((8, 8), bool)
    mask[:4, :4] = True  # lowest-y, lowest-x quarter
    mask[4:, 4:6] = True  # half of the top-right quarter
    idx = frame_index((8, 8), (0.0, 0.0), 0.5, (0.0, 0.0, 4.0), 2)
    out = resample(mask, idx)
    np.testing.assert_allclose(out, [[1.0, 0.0], [0.0, 0.5]])


def test_resample_with_an_offset_frame():
    # the grid sits in the upper half of a square frame twice its height (frame padding)
    mask = np.ones((4, 8), bool)
    idx = frame_index((4, 8), (0.0, 2.0), 0.5, (0.0, 0.0, 4.0), 2)
    np.testing.assert_allclose(resample(mask, idx), [[0.0, 0.0], [1.0, 1.0]])


def test_map_target_keeps_obstacles_inside_the_explored_area():
    gt = np.ones((8, 8), bool)
    explored = np.zeros((8, 8), bool)
    explored[:4] = True
    idx = frame_index((8, 8), (0.0, 0.0), 0.5, (0.0, 0.0, 4.0), 2)
    m = map_target(gt, explored, idx)
    np.testing.assert_allclose(m[..., 0], [[1, 1], [0, 0]])
    np.testing.assert_allclose(m[..., 1], [[1, 1], [0, 0]])


def test_pose_target_round_trip():
    frame = (-1.0, 2.0, 8.0)
    pose = np.array([3.0, 4.0, -2.5])
    t = pose_target(pose, frame)
    np.testing.assert_allclose(t, [0.5, 0.25, np.sin(-2.5), np.cos(-2.5)], atol=1e-6)
    np.testing.assert_allclose(decode_pose(t, frame), pose, atol=1e-5)


def test_occupancy_marks_a_5cm_wall_in_a_019m_cell():
    """A one-fine-cell (5 cm) wall fills ~27% of a 0.1875 m target cell (12 m frame at R = 64):
    the area fraction stays under 0.5, the occupancy target marks the cell."""
    fine = 240  # 12 m at 5 cm
    gt = np.zeros((fine, fine), bool)
    gt[:, 100] = True  # a 5 cm wall along y at x = 5.0-5.05 m
    explored = np.ones_like(gt)
    idx = frame_index(gt.shape, (0.0, 0.0), 0.05, (0.0, 0.0, 12.0), 64)
    col = int(5.025 / 12.0 * 64)  # the target column holding the wall
    assert resample(gt, idx)[:, col].max() < 0.5  # the old fraction target misses it
    m = map_target(gt, explored, idx)
    assert np.all(m[:, col, 0] == 1.0)
    assert m[..., 0].sum() == 64  # that column only
    assert set(np.unique(m)) <= {0.0, 1.0}
    unseen = map_target(gt, np.zeros_like(gt), idx)
    assert unseen.max() == 0.0  # an obstacle the robot never saw is no target


def test_occupancy_by_hand():
    mask = np.zeros((8, 8), bool)
    mask[0, 0] = True  # one fine cell of the lowest-y, lowest-x quarter
    mask[7, 7] = True
    idx = frame_index((8, 8), (0.0, 0.0), 0.5, (0.0, 0.0, 4.0), 2)
    np.testing.assert_allclose(occupancy(mask, idx), [[1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(occupancy(np.zeros((8, 8), bool), idx), 0.0)


def test_slam_targets_from_info():
    cfg = make_config("small")
    _, info = fake_obs_info(cfg)
    m8, pose = SlamTargets(cfg.map_size)(info, info["grid_origin"], info["resolution"])
    assert m8.shape == (64, 64, 2) and m8.dtype == np.uint8
    # explored rows/cols 20..80 of 120 fine cells -> 1/6..2/3 of the frame
    assert m8[32, 32, 1] == 255 and m8[5, 5, 1] == 0 and m8[60, 60, 1] == 0
    assert m8[..., 0].max() == 0  # the walls were never explored
    np.testing.assert_allclose(pose, pose_target(info["pose"], info["map_frame"]))


def test_frontier_by_hand():
    explored = np.zeros((5, 5), bool)
    explored[:, :3] = True
    obstacle = np.zeros((5, 5), bool)
    obstacle[0, 2] = True
    f = frontier(obstacle, explored)
    expect = np.zeros((5, 5), bool)
    expect[1:, 2] = True  # free explored cells next to the unknown columns
    np.testing.assert_array_equal(f, expect)


def test_map_planes_put_the_robot_where_it_is():
    obs_map = np.zeros((3, 40, 40), np.uint8)
    planes = map_planes(obs_map, np.array([1.0, 3.0, np.pi / 2]), (0.0, 0.0, 4.0), 32)
    assert planes.shape == (32, 32, 7)
    rows, cols = np.nonzero(planes[..., 4])
    assert abs(rows.mean() - 23.5) < 1.0 and abs(cols.mean() - 7.5) < 1.0  # y=3 -> row 24
    assert planes[0, 0, 5] == 255 and planes[0, 0, 6] == 128  # sin = 1, cos = 0


def test_preprocess_shapes():
    cfg = make_config("small")
    obs, info = fake_obs_info(cfg)
    x = preprocess(obs, info, cfg)
    assert x.shape == (64, 64, 10) and x.dtype == np.uint8
    with pytest.raises(ValueError, match="rgb"):
        preprocess({**obs, "rgb": obs["rgb"][..., 0]}, info, cfg)
