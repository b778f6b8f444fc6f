"""The four NTS modules (haiku): representation, prediction, dynamics and the SLAM head.

Shapes (B batch, S input pixels, C input channels, h hidden size, c hidden channels,
A = G*G goal cells, V / W = 2 * value_support / reward_support + 1, R SLAM map size):
  Representation: obs [B, S, S, C] in [0, 1]        -> hidden [B, h, h, c] in [0, 1]
  Prediction:     hidden [B, h, h, c]                -> policy logits [B, A], value logits [B, V]
  Dynamics:       hidden [B, h, h, c], action [B]    -> next hidden [B, h, h, c],
                                                        reward logits [B, W]
  SlamHead:       hidden [B, h, h, c]                -> map logits [B, R, R, 2], pose [B, 4],
                                                        position logits [B, R, R] or None
The hidden state is [B, h, h, c + M]: c learnt channels, then M = ``cfg.memory_channels``
holding the robot's own map at the SLAM map's resolution (`map_memory`, the lab's departure
from the paper: every node of the tree then carries a full-resolution imagined map); only
the learnt part is min-max scaled (`scale_hidden`).
All kernels are 3x3 (the paper's choice). `lab.agent.MuZeroModel` min-max scales every
hidden state these modules return to [0, 1] and halves the gradient entering the dynamics.
The map head's two channels are (obstacle, explored) over the env's square map frame, row
0 = lowest y, like the env's obs map. The pose is (x, y) normalised to the map frame's side
in [0, 1], then (sin, cos) of the heading.
"""

from __future__ import annotations

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from lab.agent.networks import min_max_scale
from lab.nts.config import MEMORY_PLANES, NTSConfig

K3 = (3, 3)
K1 = (1, 1)


def space_to_depth(x: jnp.ndarray, s: int) -> jnp.ndarray:
    """[B, H, W, C] -> [B, H/s, W/s, s*s*C]: each s x s patch becomes one cell's channels."""
    b, hh, ww, c = x.shape
    x = x.reshape(b, hh // s, s, ww // s, s, c).transpose(0, 1, 3, 2, 4, 5)
    return x.reshape(b, hh // s, ww // s, s * s * c)


def depth_to_space(x: jnp.ndarray, s: int) -> jnp.ndarray:
    """The inverse of `space_to_depth`: [B, h, w, s*s*C] -> [B, h*s, w*s, C]."""
    b, hh, ww, d = x.shape
    c = d // (s * s)
    x = x.reshape(b, hh, ww, s, s, c).transpose(0, 1, 3, 2, 4, 5)
    return x.reshape(b, hh * s, ww * s, c)


def map_memory(obs: jnp.ndarray, cfg: NTSConfig) -> jnp.ndarray:
    """Network input [B, S, S, C] in [0, 1] -> map memory [B, h, h, M] in [0, 1].

    The obstacle, explored and frontier planes, average-pooled from the input size to the
    SLAM map's R x R, then folded into the hidden grid (R/h x R/h map cells per hidden cell).
    """
    planes = obs[..., list(MEMORY_PLANES)]  # [B, S, S, 3]
    b, r, p = planes.shape[0], cfg.map_size, cfg.input_size // cfg.map_size
    if p > 1:
        planes = planes.reshape(b, r, p, r, p, len(MEMORY_PLANES)).mean(axis=(2, 4))
    return space_to_depth(planes, cfg.map_size // cfg.hidden_size)


def split_hidden(hidden: jnp.ndarray, cfg: NTSConfig) -> tuple[jnp.ndarray, jnp.ndarray]:
    """hidden [B, h, h, c + M] -> (learnt [B, h, h, c], memory [B, h, h, M])."""
    return hidden[..., :cfg.hidden_channels], hidden[..., cfg.hidden_channels:]


def scale_hidden(hidden: jnp.ndarray, channels: int) -> jnp.ndarray:
    """Min-max scale each sample's first ``channels`` channels to [0, 1] (MuZero's scaling);
    the map memory after them is already a fraction in [0, 1] and keeps its meaning."""
    latent = min_max_scale(hidden[..., :channels])
    return jnp.concatenate([latent, jnp.clip(hidden[..., channels:], 0.0, 1.0)], axis=-1)


def action_planes(cfg: NTSConfig) -> np.ndarray:
    """The dynamics' action encoding for every goal cell: ``[A, h, h] float32`` in [0, 1].

    Cell (i, j) of the hidden grid holds the fraction of it that goal cell
    ``a = row * G + col`` covers (the goal grid and the hidden grid span the same square map
    frame), so *where* the goal lies is visible to the convolutions; the paper's constant
    plane ``a / (A - 1)`` hides it behind a number.
    """
    g, h, a = cfg.goals, cfg.hidden_size, cfg.num_actions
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
    """obs [B, S, S, C] uint8 (see `lab.nts.preprocess`) -> hidden [B, h, h, c + M].

    The egocentric RGB frame and the allocentric map planes go through separate towers
    (their pixels are unrelated) and meet at the hidden grid, which stays aligned with the
    map frame, hence with the goal grid. The map memory is appended after the learnt channels.
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "representation"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, obs: jnp.ndarray) -> jnp.ndarray:
        cfg = self.cfg
        obs = obs.astype(jnp.float32) / 255.0  # the paper's [0, 1] rescaling
        x = jnp.concatenate([_Tower(cfg.repr_channels, name="rgb_tower")(obs[..., :3]),
                             _Tower(cfg.repr_channels, name="map_tower")(obs[..., 3:])], axis=-1)
        x = jax.nn.relu(hk.Conv2D(cfg.hidden_channels, K3)(x))
        for i in range(cfg.repr_blocks):
            x = ResBlock(cfg.hidden_channels, name=f"block_{i}")(x)
        return jnp.concatenate([x, map_memory(obs, cfg)], axis=-1)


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
        self.planes = jnp.asarray(action_planes(cfg))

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
    input features averaged over the goal cell's region and the output features averaged
    over the grid. The map memory enters through a 1x1 convolution to c channels and leaves
    as itself plus a learnt 1x1 residual of the next state (zero at initialisation: an
    untrained model imagines an unchanged map).
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "dynamics"):
        super().__init__(name=name)
        self.cfg = cfg
        self.planes = jnp.asarray(action_planes(cfg))  # [A, h, h]

    def __call__(self, hidden: jnp.ndarray, action: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        cfg = self.cfg
        a = action.astype(jnp.int32)
        plane = self.planes[a][..., None]  # [B, h, h, 1]
        region = self.planes[a]  # [B, h, h]
        region = region / jnp.maximum(jnp.sum(region, axis=(1, 2), keepdims=True), 1e-6)
        at_goal = jnp.einsum("bij,bijc->bc", region, hidden)  # [B, c (+ M)]
        latent, memory = split_hidden(hidden, cfg)
        memory_in = jax.nn.relu(hk.Conv2D(cfg.hidden_channels, K1, name="memory_in")(memory))
        x = jnp.concatenate([latent, memory_in, plane.astype(hidden.dtype)], axis=-1)
        x = jax.nn.relu(hk.Conv2D(cfg.hidden_channels, K3)(x))
        for i in range(cfg.dynamics_blocks):
            x = ResBlock(cfg.hidden_channels, name=f"block_{i}")(x)
        pooled = jnp.concatenate([at_goal, jnp.mean(x, axis=(1, 2))], axis=-1)
        reward = _flat_head(x, cfg.head_channels, 2 * cfg.reward_support + 1, 64, "reward",
                            pooled=pooled)
        delta = hk.Conv2D(cfg.memory_channels, K1, w_init=jnp.zeros, name="memory_update")(x)
        return jnp.concatenate([x, jnp.clip(memory + delta, 0.0, 1.0)], axis=-1), reward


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
    """hidden [B, h, h, c + M] -> (map logits [B, R, R, 2], pose [B, 4], position logits
    [B, R, R]).

    Map: the memory's (obstacle, explored) planes through a per-channel gain and bias, plus a
    3x3 conv over deconvolved features (stride-2 transposed 3x3 convs up to R) and the
    memory: the head starts from the robot's own map (gain 20, bias -1: a cell is marked once
    5% of it is) and learns the correction.
    Pose, from the learnt channels only: a logit map [B, R, R] over the map frame from its own
    deconvolutions; (x, y) is its soft-argmax, so the position is read where the features put
    the robot (the input's position plane), at any offset, sub-cell by interpolation; the
    heading (sin, cos) is linear in the grid-mean features (the heading planes are constant).
    """

    def __init__(self, cfg: NTSConfig, name: str | None = "slam"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, hidden: jnp.ndarray):
        cfg = self.cfg
        latent, memory = split_hidden(hidden, cfg)
        x = latent
        for c in cfg.slam_channels:
            x = jax.nn.relu(hk.Conv2DTranspose(c, K3, stride=2)(x))
        img = depth_to_space(memory, cfg.map_size // cfg.hidden_size)  # [B, R, R, 3]
        gain = hk.get_parameter("memory_gain", (2,), init=hk.initializers.Constant(20.0))
        bias = hk.get_parameter("memory_bias", (2,), init=hk.initializers.Constant(-1.0))
        map_logits = (hk.Conv2D(2, K3, name="map_out")(jnp.concatenate([x, img], -1))
                      + img[..., :2] * gain + bias)
        # its own deconvolutions: sharing the map's, the position's sharp cross-entropy
        # starves the map of features
        y = latent
        for i in range(len(cfg.slam_channels)):
            y = jax.nn.relu(hk.Conv2DTranspose(8, K3, stride=2, name=f"pos_up_{i}")(y))
        pos_logits = hk.Conv2D(1, K3, name="pos_out")(y)[..., 0]  # [B, R, R]
        g = jax.nn.relu(hk.Linear(64, name="heading_in")(jnp.mean(latent, axis=(1, 2))))
        heading = hk.Linear(2, name="heading_out")(g)  # (sin, cos)
        return map_logits, jnp.concatenate([soft_argmax(pos_logits), heading], -1), pos_logits
