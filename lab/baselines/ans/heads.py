"""The ANS global policy's two goal heads, each a distribution whose samples become goal cells.

  grid      a categorical over the G x G goal cells, the action space NTS chooses in; the
            unreachable cells are masked out.
  gaussian  ANS's own: a 2-D diagonal Gaussian (distrax) whose sample, squashed by a sigmoid,
            is a point of the global map frame (row, column fractions in (0, 1)); the point is
            decoded to the reachable goal cell whose centre is nearest, which is the cell
            holding it whenever that one is reachable.

A head's raw action is what PPO's ratio is taken on: the cell index for ``grid``, the
pre-sigmoid point ``[2]`` for ``gaussian``. The policy output ``out`` is the network's dict:
``{"logits": [B, G*G]}`` or ``{"mean": [B, 2], "log_std": [B, 2]}``.
"""

from __future__ import annotations

import distrax
import jax
import jax.numpy as jnp

HEADS = ("grid", "gaussian")


def _gaussian(out: dict) -> distrax.MultivariateNormalDiag:
    return distrax.MultivariateNormalDiag(out["mean"], jnp.exp(out["log_std"]))


def cell_centres(goals: int) -> jnp.ndarray:
    """``[G*G, 2]``: (row, column) of each goal cell's centre as fractions of the frame, in
    the env's order (cell ``gi * G + gj``)."""
    c = (jnp.arange(goals, dtype=jnp.float32) + 0.5) / goals
    gi, gj = jnp.meshgrid(c, c, indexing="ij")
    return jnp.stack([gi.ravel(), gj.ravel()], axis=-1)


def decode(raw: jnp.ndarray, mask: jnp.ndarray, goals: int) -> jnp.ndarray:
    """Pre-sigmoid points ``[B, 2]`` -> goal cells ``[B] int32``: the reachable (``mask [B,
    G*G]``) cell whose centre is nearest to ``sigmoid(raw)``."""
    point = jax.nn.sigmoid(raw)[:, None, :]  # [B, 1, 2]
    dist = jnp.sum(jnp.square(point - cell_centres(goals)[None]), axis=-1)  # [B, G*G]
    return jnp.argmin(jnp.where(mask, dist, jnp.inf), axis=-1).astype(jnp.int32)


def sample(head: str, out: dict, mask: jnp.ndarray, key: jax.Array, greedy: jnp.ndarray,
           goals: int) -> tuple[jnp.ndarray, jnp.ndarray]:
    """-> (raw action ``[B]`` int32 or ``[B, 2]``, goal cell ``[B]`` int32): drawn from the
    policy, or its mode when ``greedy``."""
    if head == "grid":
        logits = out["logits"]
        drawn = jax.random.categorical(key, logits, axis=-1)
        raw = jnp.where(greedy, jnp.argmax(logits, axis=-1), drawn).astype(jnp.int32)
        return raw, raw
    raw = jnp.where(greedy, out["mean"], _gaussian(out).sample(seed=key))
    return raw, decode(raw, mask, goals)


def log_prob(head: str, out: dict, raw: jnp.ndarray) -> jnp.ndarray:
    """``[B]``: the log-probability (log-density for ``gaussian``) of each raw action."""
    if head == "grid":
        logp = jax.nn.log_softmax(out["logits"], axis=-1)
        return jnp.take_along_axis(logp, raw[:, None].astype(jnp.int32), axis=-1)[:, 0]
    return _gaussian(out).log_prob(raw)


def entropy(head: str, out: dict, mask: jnp.ndarray) -> jnp.ndarray:
    """``[B]``: the policy's entropy; over the legal cells only for ``grid``."""
    if head == "grid":
        logp = jax.nn.log_softmax(out["logits"], axis=-1)
        return -jnp.sum(jnp.where(mask, jnp.exp(logp) * logp, 0.0), axis=-1)
    return _gaussian(out).entropy()
