"""ANS's eight map channels from a tiny hand-made map."""

import numpy as np
import pytest

from lab.baselines.ans.features import CHANNELS, ans_features, crop, goal_mask, pool_max


def _tiny():
    H, W, M = 20, 30, 16
    obstacle = np.zeros((H, W), bool)
    obstacle[10, 14] = True  # just left of the robot's cell (10, 15)
    explored = np.zeros((H, W), bool)
    explored[5:15, 10:20] = True
    visited = np.zeros((H, W), bool)
    visited[10, 15] = True
    frame_map = np.zeros((3, M, M), np.uint8)
    frame_map[1, :8, :] = 1  # explored: the frame's lower half (low y)
    frame_map[0, 15, 15] = 1  # an obstacle in the far corner
    info = {"map_obstacle": obstacle, "map_explored": explored, "map_visited": visited,
            "resolution": 0.05, "grid_origin": (0.0, 0.0), "map_frame": (0.0, 0.0, 1.6),
            "valid_goals": np.array([True, False, True, False])}
    # robot at cell (row 10, col 15): x = 15.5 * 0.05, y = 10.5 * 0.05, heading +x
    obs = {"map": frame_map, "pose": np.array([0.775, 0.525, 0.0], np.float32)}
    return obs, info


def test_shapes_and_channels():
    obs, info = _tiny()
    f = ans_features(obs, info, size=8, window=16)
    assert f.shape == (8, 8, 8) and f.dtype == np.uint8 and len(CHANNELS) == 8
    assert set(np.unique(f)) <= {0, 1}
    # local (window 16 cells pooled by 2): robot at the centre (4, 4), obstacle one cell left
    # -> pooled cell (4, 3); explored 10 x 10 cells around it; the heading tick runs to +x
    assert f[4, 3, 0] == 1 and f[:, :, 0].sum() == 1
    assert f[4, 4, 1] == 1 and f[0, 0, 1] == 0
    assert f[4, 4, 2] == 1 and f[4, 7, 2] == 1 and f[3, :, 2].sum() == 0
    assert f[4, 4, 3] == 1 and f[:, :, 3].sum() == 1
    # global: the frame map pooled 16 -> 8; the robot 3 x 3 at frame cell (2, 3)
    assert f[:4, :, 5].all() and not f[4:, :, 5].any()
    assert f[7, 7, 4] == 1 and f[:, :, 4].sum() == 1
    assert f[1:4, 2:5, 6].all() and f[:, :, 6].sum() == 9
    assert not f[:, :, 7].any()


def test_heading_tick_turns_with_the_pose():
    obs, info = _tiny()
    obs["pose"] = np.array([0.775, 0.525, np.pi / 2], np.float32)  # facing +y: rows grow
    f = ans_features(obs, info, size=8, window=16)
    assert f[7, 4, 2] == 1 and f[4, 7, 2] == 0


def test_helpers():
    a = np.arange(16).reshape(4, 4)
    assert pool_max(a, 2).tolist() == [[5, 7], [13, 15]]
    c = crop(np.ones((3, 3), int), 0, 0, 4)  # the map's corner at the crop's centre
    assert c.sum() == 4 and c[2:, 2:].all()
    with pytest.raises(ValueError):
        ans_features(*_tiny(), size=8, window=4)
    info = {"valid_goals": np.zeros(4, bool)}
    assert goal_mask(info).all()  # none known reachable: all of them
