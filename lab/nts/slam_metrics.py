"""SLAM-head metrics: obstacle IoU over the explored area, explored IoU, pose error in metres.

Pure functions. The numpy ones score one decoded frame (`lab eval`, the agent's per-decision
log); `batch_metrics` is the same in jax over a training batch (the loss's aux, the trainer's
logs). Maps are ``[R, R]`` over the env's square map frame; predictions are probabilities
(or logits with ``threshold=0``), targets are occupancy in {0, 1} (`lab.nts.targets`).

  obstacle IoU = |P & T| / |P | T| with P = predicted obstacle cells inside the TRUE explored
    area, T = true obstacle cells (already inside it): what the robot cannot have seen is not
    scored, so the head is not asked to hallucinate unseen walls;
  explored IoU = IoU of predicted and true explored cells;
  pose error = Euclidean (x, y) distance in metres.
An IoU whose union is empty is 1 (nothing to find, nothing falsely found).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else float(np.count_nonzero(a & b) / union)


def obstacle_iou(pred: np.ndarray, target: np.ndarray, explored: np.ndarray,
                 threshold: float = 0.5) -> float:
    """IoU of predicted obstacles ``[R, R]`` (inside ``explored`` ``[R, R]``) and true ones."""
    seen = np.asarray(explored) > 0.5
    return _iou((np.asarray(pred) > threshold) & seen, (np.asarray(target) > 0.5) & seen)


def explored_iou(pred: np.ndarray, target: np.ndarray, threshold: float = 0.5) -> float:
    """IoU of predicted and true explored cells, ``[R, R]`` each."""
    return _iou(np.asarray(pred) > threshold, np.asarray(target) > 0.5)


def pose_error_m(pred_pose: np.ndarray, true_pose: np.ndarray) -> float:
    """Euclidean position error in metres between two (x, y, ...) poses."""
    return float(np.hypot(float(pred_pose[0]) - float(true_pose[0]),
                          float(pred_pose[1]) - float(true_pose[1])))


def heading_error_deg(pred_pose: np.ndarray, true_pose: np.ndarray) -> float:
    """Absolute wrapped heading difference in degrees between two (x, y, heading) poses."""
    d = (float(pred_pose[2]) - float(true_pose[2]) + np.pi) % (2 * np.pi) - np.pi
    return float(abs(np.degrees(d)))


def frame_metrics(pred_map: np.ndarray, target_map: np.ndarray, pred_pose: np.ndarray,
                  true_pose: np.ndarray, sensor_pose: np.ndarray | None = None) -> dict:
    """One decoded frame against the truth.

    Args:
      pred_map: ``[R, R, 2]`` predicted (obstacle, explored) probabilities.
      target_map: ``[R, R, 2]`` true occupancy (`lab.nts.targets.map_target`).
      pred_pose, true_pose, sensor_pose: (x, y, heading) in the scene frame; with
        ``sensor_pose`` the robot's own (odometry) pose error is reported beside the head's.
    Returns:
      {"obstacle_iou", "explored_iou", "pose_error_m", "heading_error_deg"
       [, "sensor_pose_error_m", "sensor_heading_error_deg"]}.
    """
    pred_map, target_map = np.asarray(pred_map), np.asarray(target_map)
    if pred_map.shape != target_map.shape or pred_map.ndim != 3 or pred_map.shape[-1] != 2:
        raise ValueError(
            f"maps must both be [R, R, 2], got {pred_map.shape} and {target_map.shape}"
        )
    out = {
        "obstacle_iou": obstacle_iou(pred_map[..., 0], target_map[..., 0], target_map[..., 1]),
        "explored_iou": explored_iou(pred_map[..., 1], target_map[..., 1]),
        "pose_error_m": pose_error_m(pred_pose, true_pose),
        "heading_error_deg": heading_error_deg(pred_pose, true_pose),
    }
    if sensor_pose is not None:
        out["sensor_pose_error_m"] = pose_error_m(sensor_pose, true_pose)
        out["sensor_heading_error_deg"] = heading_error_deg(sensor_pose, true_pose)
    return out


def _batch_iou(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
    """IoU pooled over every cell of a batch of boolean maps; 1 when both are empty."""
    inter, union = jnp.sum(a & b), jnp.sum(a | b)
    return jnp.where(union > 0, inter / jnp.maximum(union, 1), 1.0)


def batch_metrics(map_logits: jnp.ndarray, pose: jnp.ndarray, map_t: jnp.ndarray,
                  pose_t: jnp.ndarray, side: jnp.ndarray) -> dict:
    """The same metrics over a batch, in jax (jit-able), pooled over the batch.

    Args:
      map_logits: ``[B, R, R, 2]`` map logits; pose: ``[B, 4]`` normalised (x, y, sin, cos).
      map_t: ``[B, R, R, 2]`` targets in [0, 1]; pose_t: ``[B, 4]``; side: ``[B]`` metres.
    Returns:
      {"obstacle_iou", "explored_iou", "pose_error_m"} scalars.
    """
    pred, true = map_logits > 0.0, map_t > 0.5
    seen = true[..., 1]
    err = jnp.linalg.norm(pose[..., :2] - pose_t[..., :2], axis=-1) * side  # [B]
    return {
        "obstacle_iou": _batch_iou(pred[..., 0] & seen, true[..., 0] & seen),
        "explored_iou": _batch_iou(pred[..., 1], true[..., 1]),
        "pose_error_m": jnp.mean(err),
    }
