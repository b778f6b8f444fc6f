"""The four NTS modules (haiku): representation, prediction, dynamics and the SLAM head.

Shapes (B batch, S input pixels, C input channels, h hidden size, c hidden channels,
A = G*G goal cells, V / W = 2 * value_support / reward_support + 1, R SLAM map size):
  Representation: obs [B, S, S, C] in [0, 1]        -> hidden [B, h, h, c] in [0, 1]
  Prediction:     hidden [B, h, h, c]                -> policy logits [B, A], value logits [B, V]
  Dynamics:       hidden [B, h, h, c], action [B]    -> next hidden [B, h, h, c], reward logits [B, W]
  SlamHead:       hidden [B, h, h, c]                -> map logits [B, R, R, 2], pose [B, 4],
                                                        position logits [B, R, R] or None
All kernels are 3x3 (the paper's choice). `lab.agent.MuZeroModel` min-max scales every
hidden state these modules return to [0, 1] and halves the gradient entering the dynamics. The map head's two channels are (obstacle,
explored) over the env's square map frame, row 0 = lowest y, like the env's obs map. The
pose is (x, y) normalised to the map frame's side in [0, 1], then (sin, cos) of the heading.
"""

from __future__ import annotations

import dataclasses

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from lab.nts.config import NTSConfig

K3 = (3, 3)


def action_planes(cfg: NTSConfig) -> np.ndarray:
    """The dynamics' action encoding for every goal cell: ``[A, h, h] float32`` in [0, 1].

    "spatial": cell (i, j) of the hidden grid holds the fraction of it that goal cell
    ``a = row * G + col`` covers (the goal grid and the hidden grid span the same square
    map frame), so *where* the goal lies is visible to the convolutions. "scalar": the
    paper's constant plane ``a / (A - 1)``.
    """
    g, h, a = cfg.goals, cfg.hidden_size, cfg.num_actions
    if cfg.action_encoding == "scalar":
        vals = np.arange(a, dtype=np.float32) / max(a - 1, 1)
        return np.broadcast_to(vals[:, None, None], (a, h, h)).astype(np.float32).copy()
    lo_g, hi_g = np.arange(g) / g, (np.arange(g) + 1) / g  # [G]
    lo_h, hi_h = np.arange(h) / h, (np.arange(h) + 1) / h  # [h]
    overlap = np.clip(
        np.minimum(hi_g[:, None], hi_h[None, :]) - np.maximum(lo_g[:, None], lo_h[None, :]),
        0.0, None,
    ) * h  # [G, h]: fraction of hidden cell i covered by goal row/col r
    planes = overlap[:, None, :, None] * overlap[None, :, None, :]  # [G, G, h, h]
    return planes.reshape(a, h, h).astype(np.float32)


class ResBlock(hk.Module):
    """conv-norm-relu-conv-norm + skip, 3x3, same channels."""

    def __init__(self, channels: int, name: str | None = None):
        super().__init__(name=name)
        self.channels = channels

    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        y = hk.Conv2D(self.channels, K3)(x)
        y = jax.nn.relu(hk.LayerNorm(-1, create_scale=True, create_offset=True)(y))
        y = hk.Conv2D(self.channels, K3)(y)
        y = hk.LayerNorm(-1, create_scale=True, create_offset=True)(y)
        return jax.nn.relu(x + y)


class _Tower(hk.Module):
    """Stride-2 3x3 convolutions from S x S down to h x h."""

    def __init__(self, channels: tuple[int, ...], name: str | None = None):
        super().__init__(name=name)
        self.channels = channels

    def __call__(self, x: jnp.ndarray) -> jnp.ndarray:
        for c in self.channels:
            x = jax.nn.relu(hk.Conv2D(c, K3, stride=2)(x))
        return x


class Representation(hk.Module):
    """obs [B, S, S, C] uint8 (see `lab.nts.preprocess`) -> hidden [B, h, h, c].

    With ``inputs="rgb+map"`` the egocentric RGB frame and the allocentric map planes go
    through separate towers (their pixels are unrelated) and meet at the hidden grid, which
    stays aligned with the map frame, hence with the goal grid.
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "representation"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, obs: jnp.ndarray) -> jnp.ndarray:
        cfg = self.cfg
        obs = obs.astype(jnp.float32) / 255.0  # the paper's [0, 1] rescaling
        feats = [_Tower(cfg.repr_channels, name="rgb_tower")(obs[..., :3])]
        if cfg.inputs == "rgb+map":
            feats.append(_Tower(cfg.repr_channels, name="map_tower")(obs[..., 3:]))
        x = jnp.concatenate(feats, axis=-1)
        x = jax.nn.relu(hk.Conv2D(cfg.hidden_channels, K3)(x))
        for i in range(cfg.repr_blocks):
            x = ResBlock(cfg.hidden_channels, name=f"block_{i}")(x)
        return x


def _flat_head(x: jnp.ndarray, channels: int, out: int, hidden: int | None, name: str,
               pooled: jnp.ndarray | None = None):
    """Spatial 3x3 conv keeping the resolution, then linear layers to ``out``.

    ``pooled`` [B, P] (pooled features) joins the flattened map before the linear layers:
    totals over the grid ("how much frontier is left") are then one linear map away.
    """
    with hk.experimental.name_scope(name):
        y = jax.nn.relu(hk.Conv2D(channels, K3)(x))
        y = hk.Flatten()(y)
        if pooled is not None:
            y = jnp.concatenate([y, pooled], axis=-1)
        if hidden:
            y = jax.nn.relu(hk.Linear(hidden)(y))
        return hk.Linear(out, w_init=hk.initializers.VarianceScaling(0.01))(y)


def _goal_pool(planes: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
    """Mean of x [B, h, h, c] over each goal cell's region (planes [A, h, h]) -> [B, A, c]."""
    w = planes / jnp.maximum(jnp.sum(planes, axis=(1, 2), keepdims=True), 1e-6)
    return jnp.einsum("aij,bijc->bac", w, x)


class Prediction(hk.Module):
    """hidden [B, h, h, c] -> (policy logits [B, A], value logits [B, V]).

    Policy logits = a linear layer over the flattened spatial head + a per-goal-cell term: a
    3x3 conv score map averaged over the region each goal cell covers (the spatial action
    encoding's planes), so "goals where the map looks like X" is learnt once for all cells.
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "prediction"):
        super().__init__(name=name)
        self.cfg = cfg
        self.planes = jnp.asarray(action_planes(dataclasses.replace(cfg, action_encoding="spatial")))

    def __call__(self, hidden: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        cfg = self.cfg
        v = 2 * cfg.value_support + 1
        mean = jnp.mean(hidden, axis=(1, 2))  # [B, c]
        policy = _flat_head(hidden, cfg.head_channels, cfg.num_actions, None, "policy")
        score = hk.Conv2D(1, K3, name="policy_spatial")(
            jax.nn.relu(hk.Conv2D(cfg.head_channels, K3, name="policy_spatial_in")(hidden)))
        policy = policy + _goal_pool(self.planes, score)[..., 0]  # [B, A]
        value = _flat_head(hidden, cfg.head_channels, v, 64, "value", pooled=mean)
        return policy, value


class Dynamics(hk.Module):
    """(hidden [B, h, h, c], action [B] int) -> (next hidden [B, h, h, c], reward logits [B, W]).

    The action enters as one extra plane (`action_planes`). The reward head also sees the
    input features averaged over the goal cell's region (always the spatial region, whatever
    the encoding) and the output features averaged over the grid.
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "dynamics"):
        super().__init__(name=name)
        self.cfg = cfg
        self.planes = jnp.asarray(action_planes(cfg))  # [A, h, h]
        self.regions = jnp.asarray(action_planes(dataclasses.replace(cfg, action_encoding="spatial")))

    def __call__(self, hidden: jnp.ndarray, action: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        cfg = self.cfg
        a = action.astype(jnp.int32)
        plane = self.planes[a][..., None]  # [B, h, h, 1]
        region = self.regions[a]  # [B, h, h]
        region = region / jnp.maximum(jnp.sum(region, axis=(1, 2), keepdims=True), 1e-6)
        at_goal = jnp.einsum("bij,bijc->bc", region, hidden)  # [B, c]
        x = jnp.concatenate([hidden, plane.astype(hidden.dtype)], axis=-1)
        x = jax.nn.relu(hk.Conv2D(cfg.hidden_channels, K3)(x))
        for i in range(cfg.dynamics_blocks):
            x = ResBlock(cfg.hidden_channels, name=f"block_{i}")(x)
        pooled = jnp.concatenate([at_goal, jnp.mean(x, axis=(1, 2))], axis=-1)
        reward = _flat_head(x, cfg.head_channels, 2 * cfg.reward_support + 1, 64, "reward",
                            pooled=pooled)
        return x, reward


def soft_argmax(logits: jnp.ndarray) -> jnp.ndarray:
    """Expected cell centre of a spatial softmax: logits [B, R, R] -> (x, y) [B, 2] in [0, 1].

    Column = x, row = y (row 0 = lowest y), both as fractions of the map frame's side.
    """
    b, r = logits.shape[0], logits.shape[1]
    p = jax.nn.softmax(logits.reshape(b, r * r), axis=-1).reshape(b, r, r)
    centres = (jnp.arange(r, dtype=p.dtype) + 0.5) / r  # [R]
    x = jnp.einsum("bij,j->b", p, centres)
    y = jnp.einsum("bij,i->b", p, centres)
    return jnp.stack([x, y], axis=-1)


class SlamHead(hk.Module):
    """hidden [B, h, h, c] -> (map logits [B, R, R, 2], pose [B, 4], position logits).

    Deconvolutions (stride-2 transposed 3x3 convs) up to the map resolution, a 3x3 conv to
    the two map channels, then the pose estimator:
      pose_head="heatmap": a logit map [B, R, R] over the map frame from its own deconvolutions;
        (x, y) is its soft-argmax, so the position is read where the features put the robot
        (the input's position plane), at any offset, sub-cell by interpolation; the heading
        (sin, cos) is linear in the grid-mean features (the heading planes are constant);
      pose_head="linear": stride-2 convolutions over the decoded map (and deconv features)
        and linear layers (the shipped checkpoints); its position logits are None.
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "slam"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, hidden: jnp.ndarray):
        cfg = self.cfg
        x, feats = hidden, []
        for c in cfg.slam_channels:
            x = jax.nn.relu(hk.Conv2DTranspose(c, K3, stride=2)(x))
            feats.append(x)
        map_logits = hk.Conv2D(2, K3, name="map_out")(x)  # [B, R, R, 2]
        if cfg.pose_head == "heatmap":
            # its own deconvolutions: sharing the map's, the position's sharp cross-entropy
            # starved the map of features (explored IoU 0 after 300 warm-start updates)
            y = hidden
            for i in range(len(cfg.slam_channels)):
                y = jax.nn.relu(hk.Conv2DTranspose(8, K3, stride=2, name=f"pos_up_{i}")(y))
            pos_logits = hk.Conv2D(1, K3, name="pos_out")(y)[..., 0]  # [B, R, R]
            g = jax.nn.relu(hk.Linear(64, name="heading_in")(jnp.mean(hidden, axis=(1, 2))))
            heading = hk.Linear(2, name="heading_out")(g)  # (sin, cos)
            return map_logits, jnp.concatenate([soft_argmax(pos_logits), heading], -1), pos_logits
        # Pose estimator on the decoded map (pooled to R/2) and the R/2 deconv features:
        # the same information as at R, at a quarter of the cost.
        b, r = map_logits.shape[0], map_logits.shape[1]
        pooled = jnp.mean(jax.nn.sigmoid(map_logits).reshape(b, r // 2, 2, r // 2, 2, 2), axis=(2, 4))
        y = jnp.concatenate([pooled, feats[-2] if len(feats) > 1 else hidden], axis=-1)
        for c in (16, 32):
            y = jax.nn.relu(hk.Conv2D(c, K3, stride=2)(y))
        y = hk.Flatten()(y)
        y = jax.nn.relu(hk.Linear(128)(y))
        pose = hk.Linear(4, name="pose_out")(y)  # (x, y, sin, cos)
        return map_logits, pose, None
