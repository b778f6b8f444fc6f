"""The NTS loss: lab.agent's MuZero terms + the SLAM head's map and pose terms.

  l = sum_k scale_k [ l_r + l_v + l_p + w_map * L_map(m^k, d_{t+k})
                      + w_pose * L_pose(l^k, e_{t+k}) ]
      + c ||theta||^2,
with scale_0 = 1 and scale_k = 1/K (lab.agent's `step_scale`), importance-weighted over the
batch. With ``slam_steps="root+one"`` (default) the SLAM terms' sum over k = 1..K is
estimated by one step per sample, k_b = 1 + (b mod K), weighted 1 (`slam_step_index`).
  L_map: per-cell BCE summed over the two channels, the obstacle channel's positive class
    weighted by ``obstacle_pos_weight`` (walls are a few percent of the map, so plain BCE
    learns "no obstacle"), + ``dice_weight`` x soft dice loss of the obstacle channel, which
    scores the overlap with the few wall cells and so cannot be won by predicting nothing.
  L_pose: cross-entropy of the head's position logit map against the true position spread
    bilinearly over its 4 nearest cell centres (so the soft-argmax of a perfect map is the
    exact position) + |sin/cos error|^2.
Extra per-step targets in ``batch.extras`` (`lab.nts.targets.SlamTargets`):
  "map":  [B, K+1, R, R, 2] uint8 (0 or 255) occupancy of obstacles-in-explored and explored;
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
from lab.nts.slam_metrics import batch_metrics


def weighted_bce(logits, target, pos_weight):
    """BCE with the positive class weighted by ``pos_weight`` [C] (per last-axis channel)."""
    log_p = jax.nn.log_sigmoid(logits)
    log_not_p = jax.nn.log_sigmoid(-logits)
    return -(pos_weight * target * log_p + (1.0 - target) * log_not_p)


def soft_dice_loss(logits, target, smooth: float = 1.0):
    """1 - soft dice over the last two axes: logits/target [..., R, R] -> [...].

    ``smooth`` keeps an empty target with an empty prediction at ~0 loss.
    """
    p = jax.nn.sigmoid(logits)
    inter = jnp.sum(p * target, axis=(-2, -1))
    total = jnp.sum(p, axis=(-2, -1)) + jnp.sum(target, axis=(-2, -1))
    return 1.0 - (2.0 * inter + smooth) / (total + smooth)


def map_loss(map_logits, map_t, obstacle_pos_weight: float = 1.0, dice_weight: float = 1.0):
    """Per-sample map loss [...] from logits/targets [..., R, R, 2] (targets in [0, 1])."""
    pos_w = jnp.asarray([obstacle_pos_weight, 1.0], jnp.float32)  # [2]: obstacle, explored
    bce = jnp.mean(jnp.sum(weighted_bce(map_logits, map_t, pos_w), axis=-1), axis=(-2, -1))
    return bce + dice_weight * soft_dice_loss(map_logits[..., 0], map_t[..., 0])


def bilinear_cells(xy, size: int):
    """Bilinear weights of positions on the R cell centres: xy [..., 2] in [0, 1] ->
    (wy [..., R], wx [..., R]); each sums to 1 (positions are clamped into the centres)."""
    u = jnp.clip(xy * size - 0.5, 0.0, size - 1.0)  # [..., 2] in cell-centre units
    idx = jnp.arange(size, dtype=jnp.float32)
    w = jnp.maximum(0.0, 1.0 - jnp.abs(u[..., None] - idx))  # [..., 2, R]
    return w[..., 1, :], w[..., 0, :]


def heatmap_ce(pos_logits, pose_t):
    """Cross-entropy [...] of position logits [..., R, R] against the bilinear true cell."""
    r = pos_logits.shape[-1]
    wy, wx = bilinear_cells(pose_t[..., :2], r)
    target = wy[..., :, None] * wx[..., None, :]  # [..., R, R]
    flat = pos_logits.reshape(pos_logits.shape[:-2] + (r * r,))
    log_p = jax.nn.log_softmax(flat, axis=-1).reshape(pos_logits.shape)
    return -jnp.sum(target * log_p, axis=(-2, -1))


def pose_loss(pose, pose_t, pos_logits):
    """Per-step pose loss [...] from pose/pose_t [..., 4] and the head's position logits
    [..., R, R]."""
    heading = jnp.sum(jnp.square(pose[..., 2:] - pose_t[..., 2:]), axis=-1)
    return heatmap_ce(pos_logits, pose_t) + heading


def slam_loss(head_out, map_t, pose_t, cfg: NTSConfig):
    """The SLAM terms per sample, any leading shape [...].

    Args:
      head_out: the SLAM head's (map logits [..., R, R, 2], pose [..., 4], position logits
        [..., R, R]).
      map_t: [..., R, R, 2] float targets in [0, 1]; pose_t: [..., 4].
    Returns:
      (map loss [...], pose loss [...]), unweighted.
    """
    map_logits, pose, pos_logits = head_out
    map_l = map_loss(map_logits, map_t, cfg.obstacle_pos_weight, cfg.dice_weight)
    return map_l, pose_loss(pose, pose_t, pos_logits)


def slam_terms(head_out, batch: Batch, cfg: NTSConfig):
    """Per-step map and pose losses, [B, K+1] each, plus the metrics of step 0
    (`lab.nts.slam_metrics.batch_metrics`: obstacle_iou, explored_iou, pose_error_m)."""
    map_t = jnp.asarray(batch.extras["map"], jnp.float32) / 255.0  # [B, K+1, R, R, 2]
    pose_t = jnp.asarray(batch.extras["pose"], jnp.float32)  # [B, K+1, 4]
    sides = jnp.asarray(batch.extras["side"], jnp.float32)  # [B, K+1]
    map_l, pose_l = slam_loss(head_out, map_t, pose_t, cfg)
    map_logits, pose = head_out[0], head_out[1]
    metrics = batch_metrics(map_logits[:, 0], pose[:, 0], map_t[:, 0], pose_t[:, 0], sides[:, 0])
    return map_l, pose_l, metrics


def slam_step_index(batch_size: int, unroll_steps: int, kind: str = "root+one") -> jnp.ndarray:
    """[B, J] int: the unrolled steps the SLAM loss decodes per row; "root+one": 0 and
    1 + (b mod K) (J = 2), "all": 0..K (J = K+1)."""
    b = jnp.arange(batch_size)
    if kind == "all":
        return jnp.broadcast_to(jnp.arange(unroll_steps + 1), (batch_size, unroll_steps + 1))
    return jnp.stack([jnp.zeros_like(b), 1 + b % unroll_steps], axis=1)


def _take_steps(x, idx):
    """x [B, K+1, ...], idx [B, J] -> [B, J, ...]."""
    return jax.vmap(lambda xb, ib: xb[ib])(x, idx)


def nts_loss(model, params, batch: Batch, cfg: NTSConfig, tcfg: TrainConfig):
    """(loss, aux): aux has every term, the SLAM metrics and "priorities" [B]."""
    un = model.unroll(params, batch, heads=False)  # the SLAM head decodes only idx's steps
    b, k1 = un.hidden.shape[:2]
    idx = slam_step_index(b, k1 - 1, cfg.slam_steps)  # [B, J]
    j = idx.shape[1]
    hidden = _take_steps(un.hidden, idx)  # [B, J, h, h, c]
    outs = model.apply_head(params, SLAM, hidden.reshape((b * j,) + hidden.shape[2:]))
    head_out = jax.tree_util.tree_map(lambda x: x.reshape((b, j) + x.shape[1:]), outs)
    slam_batch = batch._replace(extras={k: _take_steps(jnp.asarray(v), idx)
                                        for k, v in batch.extras.items()})
    mask = _take_steps(jnp.asarray(batch.state_mask, jnp.float32), idx)  # [B, J]
    # "all" weighs the steps as the MuZero terms do; "root+one"'s one step stands for their mean
    scale = step_scale(k1)[None, :] if cfg.slam_steps == "all" else 1.0
    terms = muzero_loss_terms(model, un, batch, tcfg)
    map_l, pose_l, metrics = slam_terms(head_out, slam_batch, cfg)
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
