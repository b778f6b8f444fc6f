"""The ANS network's shapes and mask, for both goal heads."""

import jax
import jax.numpy as jnp
import numpy as np

from lab.baselines.ans.network import MASKED, example_inputs, init_params, make_network

from .helpers import tiny


def test_output_shapes_and_mask():
    cfg = tiny()
    net = make_network(cfg)
    params = init_params(cfg, jax.random.PRNGKey(0))
    maps = jnp.asarray(np.random.default_rng(0).integers(0, 2, (3, 8, 8, 8)), jnp.uint8)
    mask = jnp.ones((3, 16), bool).at[1, 5].set(False)
    out, value = net.apply(params, None, maps, mask)
    logits = out["logits"]
    assert logits.shape == (3, 16) and value.shape == (3,)
    assert logits[1, 5] == MASKED and bool(jnp.all(jnp.isfinite(value)))
    assert bool(jnp.all(logits[0] > MASKED))
    m, k = example_inputs(cfg, batch=2)
    assert m.shape == (2, 8, 8, 8) and k.shape == (2, 16)


def test_the_shipped_size_fits_ten_goals():
    from lab.baselines.ans.config import ANSConfig

    cfg = ANSConfig()
    shapes = jax.eval_shape(make_network(cfg).apply,
                            jax.eval_shape(lambda: init_params(cfg, jax.random.PRNGKey(0))),
                            None, *example_inputs(cfg, 2))
    assert shapes[0]["logits"].shape == (2, 100) and shapes[1].shape == (2,)


def test_the_gaussian_head_gives_a_mean_and_a_shared_std():
    cfg = tiny(head="gaussian")
    params = init_params(cfg, jax.random.PRNGKey(0))
    maps = jnp.asarray(np.random.default_rng(0).integers(0, 2, (3, 8, 8, 8)), jnp.uint8)
    out, value = make_network(cfg).apply(params, None, maps, jnp.ones((3, 16), bool))
    assert out["mean"].shape == out["log_std"].shape == (3, 2) and value.shape == (3,)
    assert not {"ans_net/goal_logit", "ans_net/policy"} & set(params)
    assert params["ans_net"]["goal_log_std"].shape == (2,)
