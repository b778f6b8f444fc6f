"""The NTS loss: lab.agent's MuZero terms + the SLAM head's map and pose terms.

  l = sum_k scale_k [ l_r + l_v + l_p + w_map * BCE(m^k, d_{t+k}) + w_pose * L_pose(l^k, e_{t+k}) ]
      + c ||theta||^2,
where the obstacle channel's BCE weights its positive class by ``obstacle_pos_weight`` and
L_pose is ``|l - e|^2`` on the normalised pose (``pose_loss="l2"``) or a Huber loss on the
position error in metres plus ``|sin/cos error|^2`` (``"huber_m"``).
with scale_0 = 1 and scale_k = 1/K (lab.agent's `step_scale`), importance-weighted over the
batch. Extra per-step targets in ``batch.extras``:
  "map":  [B, K+1, R, R, 2] uint8 (fractions x 255) obstacle-in-explored and explored maps;
  "pose": [B, K+1, 4] float32 normalised true pose (x, y, sin, cos);
  "side": [B, K+1] float32 map-frame side in metres (for the pose error in metres).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from lab.agent import Batch, TrainConfig, l2_penalty, muzero_loss_terms, weighted_mean
from lab.agent.loss import step_scale
from lab.nts.config import NTSConfig
from lab.nts.model import SLAM


def _iou(pred: jax.Array, target: jax.Array) -> jax.Array:
    """Batch IoU of two boolean maps [..., R, R]; 1 when both are empty."""
    inter = jnp.sum(pred & target)
    union = jnp.sum(pred | target)
    return jnp.where(union > 0, inter / jnp.maximum(union, 1), 1.0)


def weighted_bce(logits, target, pos_weight):
    """BCE with the positive class weighted by ``pos_weight`` [C] (per last-axis channel)."""
    log_p = jax.nn.log_sigmoid(logits)
    log_not_p = jax.nn.log_sigmoid(-logits)
    return -(pos_weight * target * log_p + (1.0 - target) * log_not_p)


def pose_loss(pose, pose_t, side, kind: str = "l2", huber_m: float = 1.0):
    """Per-step pose loss [...] from pose/pose_t [..., 4] and the frame side [...] in metres."""
    if kind == "l2":
        return jnp.sum(jnp.square(pose - pose_t), axis=-1)
    # Huber on the Euclidean position error in metres: gradient ~1 per metre whatever the
    # frame side (the normalised squared error's gradient is ~side^2 times smaller).
    d = (pose[..., :2] - pose_t[..., :2]) * side[..., None]
    err = jnp.sqrt(jnp.sum(jnp.square(d), axis=-1) + 1e-8)
    pos = jnp.where(err <= huber_m, 0.5 * jnp.square(err), huber_m * (err - 0.5 * huber_m))
    return pos + jnp.sum(jnp.square(pose[..., 2:] - pose_t[..., 2:]), axis=-1)


def slam_terms(map_logits, pose, batch: Batch, obstacle_pos_weight: float = 1.0,
               pose_kind: str = "l2", pose_huber_m: float = 1.0):
    """Per-step map BCE and pose loss, [B, K+1] each, plus unweighted metrics."""
    map_t = jnp.asarray(batch.extras["map"], jnp.float32) / 255.0  # [B, K+1, R, R, 2]
    pose_t = jnp.asarray(batch.extras["pose"], jnp.float32)  # [B, K+1, 4]
    sides = jnp.asarray(batch.extras["side"], jnp.float32)  # [B, K+1]
    pos_w = jnp.asarray([obstacle_pos_weight, 1.0], jnp.float32)  # [2]: obstacle, explored
    bce = weighted_bce(map_logits, map_t, pos_w)  # [B, K+1, R, R, 2]
    map_l = jnp.mean(jnp.sum(bce, axis=-1), axis=(-2, -1))  # [B, K+1]
    pose_l = pose_loss(pose, pose_t, sides, pose_kind, pose_huber_m)  # [B, K+1]
    pred0, true0 = map_logits[:, 0] > 0.0, map_t[:, 0] > 0.5  # [B, R, R, 2]
    side = sides[:, 0]  # [B]
    err_m = jnp.linalg.norm(pose[:, 0, :2] - pose_t[:, 0, :2], axis=-1) * side  # [B]
    metrics = {
        "map_iou_obstacle": _iou(pred0[..., 0], true0[..., 0]),
        "map_iou_explored": _iou(pred0[..., 1], true0[..., 1]),
        "pose_error_m": jnp.mean(err_m),
    }
    metrics["map_iou"] = 0.5 * (metrics["map_iou_obstacle"] + metrics["map_iou_explored"])
    return map_l, pose_l, metrics


def nts_loss(model, params, batch: Batch, cfg: NTSConfig, tcfg: TrainConfig):
    """(loss, aux): aux has every term, map IoU, pose error (m) and "priorities" [B]."""
    un = model.unroll(params, batch)
    terms = muzero_loss_terms(model, un, batch, tcfg)
    map_logits, pose = un.extras[SLAM]
    map_l, pose_l, metrics = slam_terms(map_logits, pose, batch, cfg.obstacle_pos_weight,
                                        cfg.pose_loss, cfg.pose_huber_m)
    mask = jnp.asarray(batch.state_mask, jnp.float32)  # [B, K+1]
    scale = step_scale(mask.shape[1])  # [K+1]
    map_l = jnp.sum(map_l * mask * scale, axis=1)  # [B]
    pose_l = jnp.sum(pose_l * mask * scale, axis=1)  # [B]
    total = terms.total + cfg.map_weight * map_l + cfg.pose_weight * pose_l
    l2 = l2_penalty(params)
    loss = weighted_mean(total, batch) + cfg.l2 * l2
    aux = {
        "loss": loss,
        "value_loss": jnp.mean(terms.value),
        "reward_loss": jnp.mean(terms.reward),
        "policy_loss": jnp.mean(terms.policy),
        "map_loss": jnp.mean(map_l),
        "pose_loss": jnp.mean(pose_l),
        "l2": l2,
        **metrics,
        "priorities": terms.priorities,
    }
    return loss, aux


def make_nts_loss(model, cfg: NTSConfig, tcfg: TrainConfig):
    """`loss_fn(params, batch) -> (loss, aux)` for `lab.agent.Learner`."""
    return lambda params, batch: nts_loss(model, params, batch, cfg, tcfg)
