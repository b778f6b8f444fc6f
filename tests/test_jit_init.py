"""`lab.jit_init`: an init compiled at XLA's optimisation level 1 gives the default level's
values, bit for bit; inside a trace it is the plain init."""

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


def test_a_conv_net_initialises_to_the_default_levels_values():
    def forward(x):
        y = jax.nn.relu(hk.Conv2D(8, 3, stride=2)(x))
        return hk.Linear(5, w_init=hk.initializers.VarianceScaling(2.0, "fan_in", "normal"))(
            hk.Flatten()(y))

    f = hk.transform(forward)
    key, x = jax.random.PRNGKey(7), jnp.zeros((1, 8, 8, 3))
    assert _same(jit_init(f.init)(key, x), jax.jit(f.init)(key, x))


def test_the_toolkit_and_ans_inits_are_the_default_levels():
    from lab.agent import ModelConfig, MuZeroModel, SearchConfig
    from lab.baselines.ans.config import ANSConfig
    from lab.baselines.ans.network import example_inputs, init_params, make_network

    model = MuZeroModel(ModelConfig(num_actions=3), SearchConfig())
    key, obs = jax.random.PRNGKey(3), jnp.zeros((1, 4))
    assert _same(model.init(key, obs), jax.jit(model._net.init)(key, obs))
    cfg = ANSConfig()
    assert _same(init_params(cfg, key),
                 jax.jit(make_network(cfg).init)(key, *example_inputs(cfg)))


def test_inside_a_trace_it_is_the_plain_init():
    f = hk.transform(lambda x: hk.Linear(3)(x))
    key, x = jax.random.PRNGKey(0), jnp.zeros((2, 4))
    shapes = jax.eval_shape(jit_init(f.init), key, x)
    assert shapes["linear"]["w"].shape == (4, 3)
    inside = jax.jit(lambda k: jit_init(f.init)(k, x))(key)
    assert _same(inside, jax.jit(f.init)(key, x))
