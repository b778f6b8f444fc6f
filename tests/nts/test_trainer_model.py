"""The NTS model's phase-decomposed transposed convolution is haiku's, exactly."""

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lab.nts.model import SLAM, build_model, init_params, phase_conv_transpose
from lab.nts.networks import SlamHead


@pytest.mark.parametrize("shape", [(2, 4, 4, 3, 5), (1, 8, 6, 8, 2)])
def test_phase_conv_transpose_matches_haiku(shape):
    b, h, w, cin, cout = shape
    ref = hk.without_apply_rng(hk.transform(lambda x: hk.Conv2DTranspose(cout, 3, stride=2)(x)))
    x = jax.random.normal(jax.random.PRNGKey(0), (b, h, w, cin))
    params = ref.init(jax.random.PRNGKey(1), x)
    (name,) = params
    kernel, bias = params[name]["w"], params[name]["b"]
    np.testing.assert_allclose(phase_conv_transpose(x, kernel) + bias, ref.apply(params, x),
                               atol=1e-5)
    def f(k, x):
        return jnp.sum(jnp.sin(phase_conv_transpose(x, k)))

    def g(k, x):
        return jnp.sum(jnp.sin(ref.apply({name: {"w": k, "b": bias * 0}}, x)))

    for got, want in zip(jax.grad(f, (0, 1))(kernel, x), jax.grad(g, (0, 1))(kernel, x)):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4)


def test_slam_head_in_the_model_is_unchanged(tiny_cfg):
    """Same parameter tree and the same outputs as the plain SlamHead module."""
    model = build_model(tiny_cfg)
    params = init_params(model, tiny_cfg, 0)
    plain = hk.without_apply_rng(hk.transform(lambda h: SlamHead(tiny_cfg, name="slam")(h)))
    h = jax.random.uniform(jax.random.PRNGKey(2), (2, tiny_cfg.hidden_size, tiny_cfg.hidden_size,
                                                   tiny_cfg.hidden_channels
                                                   + tiny_cfg.memory_channels))
    prefix = f"head_{SLAM}/"
    head_params = {k[len(prefix):]: v for k, v in params.items() if k.startswith(prefix)}
    want = plain.apply(head_params, h)
    got = model.apply_head(params, SLAM, h)
    assert len(want) == len(got)
    for a, b in zip(want, got):
        if a is None:
            assert b is None
        else:
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-5)


def test_reanalyse_fraction_reaches_the_learner_and_is_checked():
    from lab.nts.config import ConfigError, make_config
    from lab.nts.model import train_config

    assert train_config(make_config("small")).reanalyse_fraction == 0.375
    assert train_config(make_config("small", reanalyse_fraction=0.0)).reanalyse_fraction == 0.0
    with pytest.raises(ConfigError, match="reanalyse_fraction"):
        make_config("small", reanalyse_fraction=1.5)
