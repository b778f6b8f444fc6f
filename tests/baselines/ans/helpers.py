"""A tiny ANS config the tests share: 4 x 4 goal cells, 8 x 8 map channels, a few units."""

from lab.baselines.ans.config import ANSConfig

TINY = dict(goals=4, size=8, window=16, channels=(4, 4, 4), hidden=8)


def tiny(**kw) -> ANSConfig:
    return ANSConfig(**{**TINY, "num_envs": 1, "rollout": 2, "max_steps": 50, "epochs": 1,
                        "minibatches": 1, **kw})
