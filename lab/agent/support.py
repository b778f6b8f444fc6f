"""Categorical supports for values and rewards: a squashing transform, then two-hot bins.

Two transforms (`ModelConfig.value_transform`):
  "symlog" (default): y = sign(x) log(1 + |x|) (DreamerV3), bins evenly spaced on
      [-bound, bound] in y, so the resolution is relative and small and large returns are
      learned alike. By default `auto_bound` sizes the bound to the task: symlog of 4x the
      largest discounted return its rewards can give (`lab.agent.fit` measures the rewards
      when support_bound is None), so the bins are spent on values the task can produce; a
      fixed bound of 12 covers |x| up to e^12 - 1 = 1.6e5 for any task.
  "h": h(x) = sign(x) (sqrt(|x| + 1) - 1) + eps x (MuZero appendix F) on the integer bins
      [-S, S] (the bound is ignored); |x| beyond ~S^2 is clipped.
Either way a scalar becomes a two-hot distribution over 2S+1 bins, and logits decode to
transform^-1(E[bin]).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

EPS = 1e-3
TRANSFORMS = ("symlog", "h")
HEADROOM = 4.0  # values up to 4x r_max / (1 - discount) fit in an auto bound


def auto_bound(reward_scale: float, discount: float) -> float:
    """symlog bound for rewards up to `reward_scale` under `discount`: ceil(symlog(4 r / (1 -
    discount))), at least 1 (discount 1 counts as a 10^4-step horizon). Rounded up to a whole
    unit so tasks of about the same scale share one support (|r| <= 1, discount 0.99: 6)."""
    horizon = 1.0 / max(1.0 - float(discount), 1e-4)
    return float(max(1.0, math.ceil(math.log1p(HEADROOM * abs(float(reward_scale)) * horizon))))


def h_transform(x: jax.Array, eps: float = EPS) -> jax.Array:
    """h(x) = sign(x) (sqrt(|x| + 1) - 1) + eps x."""
    return jnp.sign(x) * (jnp.sqrt(jnp.abs(x) + 1.0) - 1.0) + eps * x


def h_inverse(y: jax.Array, eps: float = EPS) -> jax.Array:
    """The exact inverse of `h_transform`."""
    root = (jnp.sqrt(1.0 + 4.0 * eps * (jnp.abs(y) + 1.0 + eps)) - 1.0) / (2.0 * eps)
    return jnp.sign(y) * (root**2 - 1.0)


def symlog(x: jax.Array) -> jax.Array:
    """sign(x) log(1 + |x|)."""
    return jnp.sign(x) * jnp.log1p(jnp.abs(x))


def symexp(y: jax.Array) -> jax.Array:
    """The exact inverse of `symlog`: sign(y) (e^|y| - 1)."""
    return jnp.sign(y) * jnp.expm1(jnp.abs(y))


def two_hot(x: jax.Array, support_size: int, bound: float | None = None) -> jax.Array:
    """Encode scalars on 2S+1 evenly spaced bins over [-bound, bound] (default bound = S, i.e.
    the integers -S..S); values outside are clipped. [...] -> [..., 2S+1]."""
    bound = float(support_size if bound is None else bound)
    # Position in bin units [0, 2S]: for the default bound this is x + S exactly.
    pos = (jnp.clip(x, -bound, bound) + bound) * (support_size / bound)
    low = jnp.floor(pos)
    frac = pos - low
    idx = low.astype(jnp.int32)
    n = 2 * support_size + 1
    lower = jax.nn.one_hot(idx, n) * (1.0 - frac)[..., None]
    upper = jax.nn.one_hot(jnp.minimum(idx + 1, n - 1), n) * frac[..., None]
    return lower + upper


def from_two_hot(probs: jax.Array, support_size: int, bound: float | None = None) -> jax.Array:
    """Expected bin value of a distribution over `two_hot`'s bins; [..., 2S+1] -> [...]."""
    bound = float(support_size if bound is None else bound)
    bins = jnp.linspace(-bound, bound, 2 * support_size + 1, dtype=probs.dtype)
    return jnp.sum(probs * bins, axis=-1)


def _check(transform: str) -> None:
    if transform not in TRANSFORMS:
        raise ValueError(f"unknown support transform {transform!r} (symlog, h)")


def scalar_to_support(
    x: jax.Array, support_size: int, transform: str = "h", bound: float | None = None
) -> jax.Array:
    """Target distribution for a raw scalar: two_hot(transform(x)); [...] -> [..., 2S+1].

    transform "h" uses the integer bins (bound ignored); "symlog" the bins on [-bound, bound].
    """
    _check(transform)
    if transform == "h":
        return two_hot(h_transform(x), support_size)
    return two_hot(symlog(x), support_size, bound)


def logits_to_scalar(
    logits: jax.Array, support_size: int, transform: str = "h", bound: float | None = None
) -> jax.Array:
    """Raw scalar predicted by support logits: transform^-1(E[softmax]); [..., 2S+1] -> [...]."""
    _check(transform)
    probs = jax.nn.softmax(logits, axis=-1)
    if transform == "h":
        return h_inverse(from_two_hot(probs, support_size))
    return symexp(from_two_hot(probs, support_size, bound))
