"""Categorical supports: the h(x) value transform and two-hot encoding (MuZero appendix F)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

EPS = 1e-3


def h_transform(x: jax.Array, eps: float = EPS) -> jax.Array:
    """h(x) = sign(x) (sqrt(|x| + 1) - 1) + eps x."""
    return jnp.sign(x) * (jnp.sqrt(jnp.abs(x) + 1.0) - 1.0) + eps * x


def h_inverse(y: jax.Array, eps: float = EPS) -> jax.Array:
    """The exact inverse of `h_transform`."""
    root = (jnp.sqrt(1.0 + 4.0 * eps * (jnp.abs(y) + 1.0 + eps)) - 1.0) / (2.0 * eps)
    return jnp.sign(y) * (root**2 - 1.0)


def two_hot(x: jax.Array, support_size: int) -> jax.Array:
    """Encode scalars on the integer support [-S, S]; [...] -> [..., 2S+1]."""
    x = jnp.clip(x, -support_size, support_size)
    low = jnp.floor(x)
    frac = x - low
    idx = (low + support_size).astype(jnp.int32)
    n = 2 * support_size + 1
    lower = jax.nn.one_hot(idx, n) * (1.0 - frac)[..., None]
    upper = jax.nn.one_hot(jnp.minimum(idx + 1, n - 1), n) * frac[..., None]
    return lower + upper


def from_two_hot(probs: jax.Array, support_size: int) -> jax.Array:
    """Expected value of a distribution on [-S, S]; [..., 2S+1] -> [...]."""
    support = jnp.arange(-support_size, support_size + 1, dtype=probs.dtype)
    return jnp.sum(probs * support, axis=-1)


def scalar_to_support(x: jax.Array, support_size: int) -> jax.Array:
    """Target distribution for a raw scalar: two_hot(h(x)); [...] -> [..., 2S+1]."""
    return two_hot(h_transform(x), support_size)


def logits_to_scalar(logits: jax.Array, support_size: int) -> jax.Array:
    """Raw scalar predicted by support logits: h^-1(E[softmax]); [..., 2S+1] -> [...]."""
    return h_inverse(from_two_hot(jax.nn.softmax(logits, axis=-1), support_size))
