"""The actor: params + vectorised envs -> finished `Episode`s (it owns the envs and their seeds).

Hooks (all per single env, no batch axis):
  obs_fn(obs) -> pytree of arrays fed to the network (default: the observation itself),
  targets_fn(info) -> dict name -> array stored per step as extra targets,
  mask_fn(info) -> bool [A] valid actions (the rest are passed to search as invalid).
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import jax
import numpy as np

from lab.agent.types import Episode, Params


def make_vector_env(
    env_fn: Callable[[], gym.Env], num_envs: int, asynchronous: bool = False
) -> gym.vector.VectorEnv:
    """A vector env with autoreset disabled: the actor resets finished envs with fresh seeds."""
    fns = [env_fn] * num_envs
    mode = gym.vector.AutoresetMode.DISABLED
    if asynchronous:
        # "spawn": forking a process whose JAX threads are running can deadlock.
        return gym.vector.AsyncVectorEnv(fns, autoreset_mode=mode, context="spawn")
    return gym.vector.SyncVectorEnv(fns, autoreset_mode=mode)


def _split(tree: Any, i: int) -> Any:
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[i], tree)


def split_info(info: dict, i: int) -> dict:
    """The info dict of sub-env i from a vector env's batched info."""
    out = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get("_" + key)
        if mask is not None and not mask[i]:
            continue
        out[key] = split_info(value, i) if isinstance(value, dict) else value[i]
    return out


def _stack(items: list) -> Any:
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *items)


class _Builder:
    """One env's episode in progress."""

    def __init__(self) -> None:
        self.obs, self.actions, self.rewards, self.policies = [], [], [], []
        self.values, self.legal, self.extras = [], [], []

    def finish(self, final_obs, final_extras, bootstrap: float, terminated: bool) -> Episode:
        extras = {}
        if self.extras and self.extras[0]:
            extras = {
                k: np.stack([e[k] for e in self.extras + [final_extras]]) for k in self.extras[0]
            }
        return Episode(
            obs=_stack(self.obs + [final_obs]),
            actions=np.asarray(self.actions, np.int32),
            rewards=np.asarray(self.rewards, np.float32),
            policies=np.asarray(self.policies, np.float32),
            values=np.asarray(self.values + [0.0 if terminated else bootstrap], np.float32),
            legal=np.asarray(self.legal, bool) if self.legal else None,
            extras=extras,
            terminated=bool(terminated),
            truncated=not terminated,
        )


class Actor:
    """Steps `envs` with searches from the given params and returns finished episodes.

    Every reset uses a new seed drawn from a numpy Generator seeded with `seed`, so runs are
    reproducible and no two episodes share a seed.
    """

    def __init__(
        self,
        model: Any,
        envs: gym.vector.VectorEnv,
        *,
        seed: int = 0,
        obs_fn: Callable | None = None,
        targets_fn: Callable | None = None,
        mask_fn: Callable | None = None,
        search: Any = None,
        record: bool = True,
        max_episode_steps: int | None = None,
    ):
        self.model = model
        self.envs = envs
        self.num_envs = envs.num_envs
        self.obs_fn = obs_fn or (lambda o: o)
        self.targets_fn = targets_fn
        self.mask_fn = mask_fn
        self.search = search
        self.record = record
        self.max_episode_steps = max_episode_steps  # cut (as truncation) if the env never ends
        self._seeds = np.random.default_rng(seed)
        self.env_steps = 0
        self.episodes_done = 0
        obs, info = envs.reset(seed=[self._new_seed() for _ in range(self.num_envs)])
        self._obs = obs
        self._infos = [split_info(info, i) for i in range(self.num_envs)]
        self._builders = [_Builder() for _ in range(self.num_envs)]
        self._returns = np.zeros(self.num_envs)
        self.finished: list[tuple[int, float, int]] = []

    def _new_seed(self) -> int:
        return int(self._seeds.integers(0, 2**31 - 1))

    def _net_obs(self, obs: Any) -> Any:
        return _stack([self.obs_fn(_split(obs, i)) for i in range(self.num_envs)])

    def step(
        self,
        params: Params,
        rng: jax.Array,
        temperature: float = 1.0,
        dirichlet_fraction: float | None = None,
    ) -> list[Episode]:
        """One search + one step in every env; returns the episodes that ended (recorded
        actors) and sets `finished` to [(env index, return, length)] of those episodes."""
        self.finished: list[tuple[int, float, int]] = []
        net_obs = self._net_obs(self._obs)
        invalid = None
        if self.mask_fn is not None:
            invalid = ~np.stack([np.asarray(self.mask_fn(inf), bool) for inf in self._infos])
        out = self.model.plan(
            params,
            rng,
            net_obs,
            invalid,
            temperature=temperature,
            dirichlet_fraction=dirichlet_fraction,
            search=self.search,
        )
        actions = np.asarray(out.action)
        weights = np.asarray(out.weights)
        values = np.asarray(out.value)
        obs, reward, term, trunc, info = self.envs.step(actions)
        self.env_steps += self.num_envs
        infos = [split_info(info, i) for i in range(self.num_envs)]
        for i, b in enumerate(self._builders):
            if self.record:
                b.obs.append(_split(net_obs, i))
                b.actions.append(int(actions[i]))
                b.rewards.append(float(reward[i]))
                b.policies.append(weights[i])
                b.values.append(float(values[i]))
                if invalid is not None:
                    b.legal.append(~invalid[i])
                if self.targets_fn is not None:
                    b.extras.append(
                        {k: np.asarray(v) for k, v in self.targets_fn(self._infos[i]).items()}
                    )
            else:
                b.actions.append(0)  # only the length is kept
            self._returns[i] += float(reward[i])
        if self.max_episode_steps:
            lengths = np.array([len(b.actions) for b in self._builders])
            trunc = trunc | (lengths >= self.max_episode_steps)
        done = term | trunc
        finished = self._finish(done, term, obs, infos, params) if done.any() else []
        if done.any():
            obs, reset_info = self.envs.reset(
                seed=[self._new_seed() if d else None for d in done],
                options={"reset_mask": np.asarray(done, bool)},
            )
            for i in np.flatnonzero(done):
                infos[i] = split_info(reset_info, int(i))
        self._obs, self._infos = obs, infos
        return finished

    def _finish(self, done, term, obs, infos, params) -> list[Episode]:
        boot = np.zeros(self.num_envs)
        final = self._net_obs(obs)
        if self.record and (done & ~term).any():
            boot = np.asarray(self.model.value(params, final))  # fixed [E] shape: one compile
        episodes = []
        for i in np.flatnonzero(done):
            b = self._builders[i]
            self.finished.append((int(i), float(self._returns[i]), len(b.actions)))
            if self.record:
                extras = (
                    {k: np.asarray(v) for k, v in self.targets_fn(infos[i]).items()}
                    if self.targets_fn is not None
                    else {}
                )
                episodes.append(b.finish(_split(final, i), extras, float(boot[i]), bool(term[i])))
            self._builders[i] = _Builder()
            self._returns[i] = 0.0
            self.episodes_done += 1
        return episodes


def evaluate(
    model: Any,
    params: Params,
    env_fn: Callable[[], gym.Env],
    episodes: int,
    *,
    seed: int = 10_000,
    obs_fn: Callable | None = None,
    mask_fn: Callable | None = None,
    search: Any = None,
    num_envs: int | None = None,
    max_episode_steps: int | None = None,
) -> list[float]:
    """Greedy returns (temperature 0, no root noise) of `episodes` episodes on fresh seeds.

    Runs `num_envs` (default min(episodes, 20)) envs in parallel and keeps each env's first
    episodes, so short episodes are not over-represented.
    """
    num_envs = num_envs or min(episodes, 20)
    quota = [episodes // num_envs + (1 if i < episodes % num_envs else 0) for i in range(num_envs)]
    envs = make_vector_env(env_fn, num_envs)
    rng = jax.random.PRNGKey(seed)
    try:
        actor = Actor(
            model,
            envs,
            seed=seed,
            obs_fn=obs_fn,
            mask_fn=mask_fn,
            search=search,
            record=False,
            max_episode_steps=max_episode_steps,
        )
        per_env: list[list[float]] = [[] for _ in range(num_envs)]
        while any(len(r) < q for r, q in zip(per_env, quota)):
            rng, key = jax.random.split(rng)
            actor.step(params, key, temperature=0.0, dirichlet_fraction=0.0)
            for i, ret, _ in actor.finished:
                if len(per_env[i]) < quota[i]:
                    per_env[i].append(ret)
        return [r for rs in per_env for r in rs]
    finally:
        envs.close()
