"""`lab.jit_init`: an init compiled at XLA's optimisation level 1 gives haiku's values, bit for
bit (the eager init's and the default-level jit's)."""

from __future__ import annotations

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from lab.jit_init import jit_init


def _same(a, b) -> bool:
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y))
                                      for x, y in zip(la, lb))


def test_a_conv_net_initialises_to_the_eager_values():
    def forward(x):
        y = jax.nn.relu(hk.Conv2D(16, 3, stride=2)(x))
        y = hk.Conv2DTranspose(8, 3, stride=2)(y)
        y = hk.LayerNorm(-1, create_scale=True, create_offset=True)(y)
        y = hk.Linear(32, w_init=hk.initializers.VarianceScaling(2.0, "fan_in", "normal"))(
            hk.Flatten()(y))
        return hk.nets.MLP([24, 5])(y)

    f = hk.transform(forward)
    key, x = jax.random.PRNGKey(7), jnp.zeros((1, 8, 8, 3))
    fast = jit_init(f.init)(key, x)
    assert _same(fast, f.init(key, x))
    assert _same(fast, jax.jit(f.init)(key, x))


def test_the_toolkit_and_ans_inits_are_hakus_eager_ones():
    from lab.agent import ModelConfig, MuZeroModel, SearchConfig
    from lab.baselines.ans.config import ANSConfig
    from lab.baselines.ans.network import example_inputs, init_params, make_network

    model = MuZeroModel(ModelConfig(num_actions=3), SearchConfig())
    key, obs = jax.random.PRNGKey(3), jnp.zeros((1, 4))
    assert _same(model.init(key, obs), model._net.init(key, obs))
    cfg = ANSConfig()
    assert _same(init_params(cfg, key), make_network(cfg).init(key, *example_inputs(cfg)))


def test_inside_a_trace_it_is_the_plain_init():
    f = hk.transform(lambda x: hk.Linear(3)(x))
    key, x = jax.random.PRNGKey(0), jnp.zeros((2, 4))
    shapes = jax.eval_shape(jit_init(f.init), key, x)
    assert shapes["linear"]["w"].shape == (4, 3)
    inside = jax.jit(lambda k: jit_init(f.init)(k, x))(key)
    assert _same(inside, f.init(key, x))
