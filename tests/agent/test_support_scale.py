"""The symlog supports adapt to any return scale: with the default bound of 12, or with the
bound sized to the scale (support.auto_bound, as fit does from the task's rewards), targets of
scale 1e-2 .. 5e4 are represented, learned and decoded alike, where MuZero's h(x) on 20 bins
clips beyond ~400."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from lab.agent import ModelConfig
from lab.agent.loss import cross_entropy
from lab.agent.support import (
    auto_bound,
    logits_to_scalar,
    scalar_to_support,
    symexp,
    symlog,
    two_hot,
)

S, BOUND = ModelConfig.value_support, 12.0
SCALES = [1e-2, 1.0, 1e2, 1e4, 5e4]  # x 2 stays inside e^12 - 1 = 1.6e5


def bound_for(scale: float) -> float:
    """The auto bound of a task whose returns reach 2 x scale (discount 0.99: rewards 1/100)."""
    return auto_bound(2 * scale / 100, 0.99)


def test_symlog_inverse_and_bins():
    x = jnp.array([-1e5, -3.0, -1e-3, 0.0, 0.5, 7.0, 1.5e5])
    np.testing.assert_allclose(symexp(symlog(x)), x, rtol=1e-5, atol=1e-6)
    enc = two_hot(jnp.array([-BOUND, 0.0, BOUND, 2 * BOUND]), S, BOUND)
    assert enc.shape == (4, 2 * S + 1)
    assert enc[0, 0] == 1.0 and enc[1, S] == 1.0 and enc[2, -1] == 1.0 and enc[3, -1] == 1.0


@pytest.mark.parametrize("scale", SCALES)
def test_symlog_round_trip_at_every_scale(scale):
    x = scale * jnp.array([-1.7, -1.0, 0.3, 1.0, 1.6])
    logits = jnp.log(scalar_to_support(x, S, "symlog", BOUND) + 1e-12)
    np.testing.assert_allclose(logits_to_scalar(logits, S, "symlog", BOUND), x, rtol=1e-3)


def test_h_support_of_20_clips_large_returns():
    """Why the default changed: the old CartPole supports cannot hold a 1e4 return."""
    x = jnp.array([1e4])
    logits = jnp.log(scalar_to_support(x, 20) + 1e-12)
    assert float(logits_to_scalar(logits, 20)[0]) < 0.1 * 1e4


def _fit_relative_error(scale: float, transform: str, size: int, bound: float | None) -> float:
    """Fit a value head (one logit row per state) to targets scale * t (t in [0.5, 2]) with
    the MuZero value loss (cross-entropy to two-hot targets); relative RMSE after training."""
    rng = np.random.default_rng(0)
    feats = jnp.eye(32)
    t = jnp.asarray(0.5 + 1.5 * rng.random(32), jnp.float32)
    target = scale * t
    probs = scalar_to_support(target, size, transform, bound)
    params = {"w": jnp.zeros((32, 2 * size + 1)), "b": jnp.zeros(2 * size + 1)}
    opt = optax.adam(0.05)

    def loss(p):
        return jnp.mean(cross_entropy(probs, feats @ p["w"] + p["b"]))

    @jax.jit
    def step(p, s):
        g = jax.grad(loss)(p)
        u, s = opt.update(g, s)
        return optax.apply_updates(p, u), s

    state = opt.init(params)
    for _ in range(400):
        params, state = step(params, state)
    pred = logits_to_scalar(feats @ params["w"] + params["b"], size, transform, bound)
    return float(jnp.sqrt(jnp.mean((pred - target) ** 2)) / scale)


def test_value_learning_is_scale_invariant():
    """Same data, same optimiser, targets 1e-2 .. 5e4: every scale is learned to a few percent
    and the relative errors stay within a small factor of each other."""
    for bound in (lambda s: BOUND, bound_for):  # the default 12, and the auto bound
        errs = [_fit_relative_error(s, "symlog", S, bound(s)) for s in SCALES]
        assert max(errs) < 0.05, errs
        assert max(errs) < 10 * min(errs) + 1e-3, errs


def test_h_support_is_not_scale_invariant():
    """The contrast that makes the test above meaningful: h(x) on 20 bins fails at 1e4."""
    assert _fit_relative_error(1e4, "h", 20, None) > 0.5


def test_value_loss_gradient_is_bounded_at_any_scale():
    """Cross-entropy to two-hot targets: d loss / d logits = softmax - target, whose norm is at
    most sqrt(2) whatever the return scale (an MSE value loss would grow with scale^2)."""
    logits = jnp.zeros((1, 2 * S + 1))
    norms = []
    for scale in SCALES:
        probs = scalar_to_support(jnp.array([scale]), S, "symlog", bound_for(scale))
        g = jax.grad(lambda lg, p=probs: cross_entropy(p, lg).sum())(logits)
        norms.append(float(jnp.linalg.norm(g)))
    assert max(norms) <= np.sqrt(2) + 1e-6
    assert max(norms) / min(norms) < 1.5
