"""The ANS global policy's network (haiku): a small conv trunk, a goal head and a value.

ANS's global policy is a conv net over its eight map channels with a 2-D goal as output. The
config's ``head`` picks the goal head (`lab.baselines.ans.heads`):

``gaussian``, ANS's own: the mean of a 2-D Gaussian over the global map frame from the dense
features below, and a learned log standard deviation shared by every state (ANS's ``AddBias``).

``grid``: a categorical over the env's G x G goal cells (the action space NTS chooses in),
from two heads added together:

  spatial: the trunk's S/2 x S/2 features average-pooled onto the G x G grid and a 1 x 1
      conv: one logit per goal cell from the features over that cell (the global channels are
      aligned with the goal grid, see `lab.baselines.ans.features`);
  dense: two strided convs, flattened, a dense layer of ``hidden`` units, then G*G logits
      (and the value), which see the whole map and the local window.

Strided convolutions instead of pooling layers: pooling's gradient is slow on XLA's CPU
backend, where the lab trains.

Unreachable goal cells (``mask`` False) get logit `MASKED`.
"""

from __future__ import annotations

from typing import Any

import haiku as hk
import jax
import jax.numpy as jnp

from lab.baselines.ans.config import ANSConfig
from lab.jit_init import jit_init

MASKED = -1e9


class ANSNet(hk.Module):
    """``(maps [B, S, S, 8], mask [B, G*G] bool) -> (policy, value [B])``, policy ``{"logits":
    [B, G*G]}`` (grid) or ``{"mean": [B, 2], "log_std": [B, 2]}`` (gaussian)."""

    def __init__(self, cfg: ANSConfig, name: str = "ans_net"):
        super().__init__(name=name)
        self.cfg = cfg

    def __call__(self, maps: jnp.ndarray, mask: jnp.ndarray) -> tuple[dict, jnp.ndarray]:
        cfg = self.cfg
        G = cfg.goals
        c1, c2, c3 = cfg.channels
        x = maps.astype(jnp.float32)  # [B, S, S, 8] in {0, 1}
        x = jax.nn.relu(hk.Conv2D(c1, 4, stride=2, name="conv1")(x))  # [B, S/2, S/2, c1]
        x = jax.nn.relu(hk.Conv2D(c2, 3, name="conv2")(x))
        x = jax.nn.relu(hk.Conv2D(c2, 3, name="conv3")(x))  # [B, S/2, S/2, c2]

        # haiku draws the inits in the order modules are made: the grid head is made where it
        # always was, so a seed gives the grid network the same initial parameters
        if cfg.head == "grid":
            B, n = x.shape[0], x.shape[1] // G
            # mean over each goal cell's block (a reshape, not avg_pool: pooling's gradient
            # is slow on XLA's CPU backend)
            g = x.reshape(B, G, n, G, n, c2).mean(axis=(2, 4))  # [B, G, G, c2]
            g = jax.nn.relu(hk.Conv2D(c2, 3, name="goal_conv")(g))
            spatial = hk.Conv2D(1, 1, name="goal_logit")(g).reshape(B, G * G)

        y = jax.nn.relu(hk.Conv2D(c3, 3, stride=2, name="conv4")(x))  # [B, S/4, S/4, c3]
        y = jax.nn.relu(hk.Conv2D(c3, 3, stride=2, name="conv5")(y))  # [B, S/8, S/8, c3]
        y = jax.nn.relu(hk.Linear(cfg.hidden, name="dense")(y.reshape(y.shape[0], -1)))
        if cfg.head == "grid":
            logits = spatial + hk.Linear(G * G, w_init=jnp.zeros, name="policy")(y)
            policy = {"logits": jnp.where(mask.astype(bool), logits, MASKED)}
        else:
            mean = hk.Linear(2, w_init=jnp.zeros, name="goal_mean")(y)
            log_std = hk.get_parameter("goal_log_std", (2,), init=jnp.zeros)
            policy = {"mean": mean, "log_std": jnp.broadcast_to(log_std, mean.shape)}
        value = hk.Linear(1, name="value")(y)[:, 0]
        return policy, value


def make_network(cfg: ANSConfig) -> hk.Transformed:
    """``net.init(key, maps, mask) -> params``; ``net.apply(params, None, maps, mask) ->
    (policy, value [B])`` as `ANSNet`."""

    def forward(maps, mask):
        return ANSNet(cfg)(maps, mask)

    return hk.transform(forward)


def example_inputs(cfg: ANSConfig, batch: int = 1) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Zero maps ``[batch, S, S, 8] uint8`` and an all-True mask ``[batch, G*G]``."""
    return (jnp.zeros((batch, cfg.size, cfg.size, cfg.channels_in), jnp.uint8),
            jnp.ones((batch, cfg.goals * cfg.goals), bool))


def init_params(cfg: ANSConfig, key: jax.Array) -> Any:
    return jit_init(make_network(cfg).init)(key, *example_inputs(cfg))
