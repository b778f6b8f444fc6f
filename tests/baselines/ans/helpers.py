"""A tiny ANS config the tests share (4 x 4 goal cells, 8 x 8 map channels, a few units), and a
PPO update on it."""

from lab.baselines.ans.config import ANSConfig

TINY = dict(goals=4, size=8, window=16, channels=(4, 4, 4), hidden=8)


def tiny(**kw) -> ANSConfig:
    return ANSConfig(**{**TINY, "num_envs": 1, "rollout": 2, "max_steps": 50, "epochs": 1,
                        "minibatches": 1, **kw})


def ppo_case(head: str = "grid", batch: int = 16):
    """A tiny config for PPO steps with its network, parameters (seed 1), Adam state and
    update, and ``batch`` random maps with every goal reachable:
    ``(cfg, net, params, opt_state, update, maps, mask)``."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from lab.baselines.ans.network import init_params, make_network
    from lab.baselines.ans.ppo import make_optimizer, make_update

    cfg = tiny(head=head, lr=3e-3, epochs=2, minibatches=2, ent_coef=0.0)
    net = make_network(cfg)
    params = init_params(cfg, jax.random.PRNGKey(1))
    opt = make_optimizer(cfg)
    maps = jnp.asarray(np.random.default_rng(0).integers(0, 2, (batch, 8, 8, 8)), jnp.uint8)
    return (cfg, net, params, opt.init(params), make_update(cfg, net, opt), maps,
            jnp.ones((batch, 16), bool))
