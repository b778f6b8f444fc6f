"""SLAM metrics against hand-computed values (numpy per frame, jax per batch)."""

from __future__ import annotations

import numpy as np
import pytest

from lab.nts.slam_metrics import (
    batch_metrics,
    explored_iou,
    frame_metrics,
    heading_error_deg,
    obstacle_iou,
    pose_error_m,
)


def _maps():
    """4 x 4 maps: explored = left 3 columns; true walls at column 0 (4 cells)."""
    explored = np.zeros((4, 4))
    explored[:, :3] = 1
    wall = np.zeros((4, 4))
    wall[:, 0] = 1
    return explored, wall


def test_obstacle_iou_counts_only_the_explored_area():
    explored, wall = _maps()
    pred = np.zeros((4, 4))
    pred[:2, 0] = 0.9  # 2 of the 4 wall cells
    pred[0, 1] = 0.7  # 1 false wall inside the explored area
    pred[:, 3] = 1.0  # 4 "walls" in unexplored cells: not scored
    assert obstacle_iou(pred, wall, explored) == pytest.approx(2 / 5)
    assert obstacle_iou(np.zeros((4, 4)), np.zeros((4, 4)), explored) == 1.0
    assert obstacle_iou(np.zeros((4, 4)), wall, explored) == 0.0


def test_explored_iou_and_threshold():
    explored, _ = _maps()
    pred = np.zeros((4, 4))
    pred[:, :2] = 0.8  # 8 of 12
    pred[0, 3] = 0.6  # 1 false
    pred[1, 3] = 0.4  # below 0.5: ignored
    assert explored_iou(pred, explored) == pytest.approx(8 / 13)
    assert explored_iou(pred, explored, threshold=0.3) == pytest.approx(8 / 14)


def test_pose_errors():
    assert pose_error_m(np.array([1.0, 2.0, 0.0]), np.array([4.0, 6.0, 3.0])) == pytest.approx(5.0)
    assert heading_error_deg(np.array([0, 0, np.radians(170)]),
                             np.array([0, 0, np.radians(-170)])) == pytest.approx(20.0)


def test_frame_metrics_side_by_side():
    explored, wall = _maps()
    pred = np.stack([wall, explored], -1)
    target = np.stack([wall, explored], -1)
    m = frame_metrics(pred, target, np.array([1.0, 1.0, 0.0]), np.array([1.3, 1.4, 0.0]),
                      sensor_pose=np.array([2.0, 1.0, 0.1]))
    assert m["obstacle_iou"] == 1.0 and m["explored_iou"] == 1.0
    assert m["pose_error_m"] == pytest.approx(0.5)
    assert m["sensor_pose_error_m"] == pytest.approx(np.hypot(0.7, 0.4))
    assert m["sensor_heading_error_deg"] == pytest.approx(np.degrees(0.1))
    assert "sensor_pose_error_m" not in frame_metrics(pred, target, np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="maps must both be"):
        frame_metrics(pred[..., :1], target, np.zeros(3), np.zeros(3))


def test_batch_metrics_match_the_frame_metrics():
    explored, wall = _maps()
    pred = np.zeros((4, 4))
    pred[:2, 0] = 0.9
    pred[0, 1] = 0.7
    pred[:, 3] = 1.0
    prob = np.stack([pred, explored * 0.9], -1)[None]  # [1, 4, 4, 2]
    logits = np.log(np.clip(prob, 1e-6, 1 - 1e-6) / np.clip(1 - prob, 1e-6, 1)).astype(np.float32)
    target = np.stack([wall, explored], -1)[None].astype(np.float32)
    pose = np.array([[0.5, 0.5, 0.0, 1.0]], np.float32)
    pose_t = np.array([[0.53, 0.54, 0.0, 1.0]], np.float32)  # 0.05 of a 10 m side
    m = batch_metrics(logits, pose, target, pose_t, np.array([10.0], np.float32))
    assert float(m["obstacle_iou"]) == pytest.approx(2 / 5)
    assert float(m["explored_iou"]) == pytest.approx(1.0)
    assert float(m["pose_error_m"]) == pytest.approx(0.5, rel=1e-4)
