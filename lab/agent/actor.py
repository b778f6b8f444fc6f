"""The actor: params + N environments -> finished `Episode`s, one batched search per round.

`Actor.step` takes one decision in every env: the N network inputs are stacked, ONE jitted
search plans for all of them (each env with its own search key and action mask), then every
env steps. An env's reset seeds and search keys depend only on (seed, its env id), never on
N, so an actor over N envs gives the same episodes as N one-env actors with env ids 0..N-1
(`tests/agent/test_actor.py`); a remote actor pool gives its actors disjoint env ids.

Hooks (all per single env, no batch axis):
  obs_fn(obs) -> pytree of arrays fed to the network (default: the observation itself),
  targets_fn(info) -> dict name -> array stored per step as extra targets,
  mask_fn(info) -> bool [A] valid actions (the rest are passed to search as invalid).

Envs: a `gymnasium.vector.VectorEnv` (autoreset disabled; `make_vector_env`) or an `EnvList`
of plain envs stepped one after the other, whose infos are never batched (so they may hold
arrays of any shape, as the exploration env's do).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from lab.agent.episode_cap import episode_cap
from lab.agent.flat_tasks import FlatExplorer, imitate
from lab.agent.search import run_search
from lab.agent.spaces import default_obs_fn, zero_based
from lab.agent.tree import traced_depth
from lab.agent.types import AgentError, Episode, Params, SearchConfig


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


def _split(tree: Any, i: int) -> Any:
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[i], tree)


def _stack(items: list) -> Any:
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *items)


class EnvList:
    """N plain envs stepped in turn; per-env obs and infos stay separate (no batching)."""

    def __init__(self, envs: list[gym.Env]):
        if not envs:
            raise AgentError("EnvList needs at least one env")
        self.envs = list(envs)
        self.num_envs = len(self.envs)

    def reset(self, seeds: list[int | None]) -> tuple[list, list[dict]]:
        """Reset the envs whose seed is not None; -> (obs, infos) of those envs (None else)."""
        obs, infos = [None] * self.num_envs, [None] * self.num_envs
        for i, seed in enumerate(seeds):
            if seed is not None:
                obs[i], infos[i] = self.envs[i].reset(seed=int(seed))
        return obs, infos

    def step(self, actions: np.ndarray) -> tuple[list, np.ndarray, np.ndarray, np.ndarray, list]:
        out = [env.step(int(a)) for env, a in zip(self.envs, actions)]
        obs, rew, term, trunc, infos = zip(*out)
        return (list(obs), np.asarray(rew, np.float64), np.asarray(term, bool),
                np.asarray(trunc, bool), list(infos))

    def close(self) -> None:
        for env in self.envs:
            env.close()


class _VectorAdapter:
    """A gymnasium VectorEnv seen as an EnvList (batched obs and infos split per env)."""

    def __init__(self, envs: gym.vector.VectorEnv):
        self.vec = envs
        self.num_envs = envs.num_envs
        self._started = False

    def reset(self, seeds: list[int | None]) -> tuple[list, list[dict]]:
        mask = np.array([s is not None for s in seeds])
        if self._started:
            obs, info = self.vec.reset(seed=list(seeds), options={"reset_mask": mask})
        else:
            obs, info = self.vec.reset(seed=list(seeds))
            self._started = True
        n = self.num_envs
        return ([_split(obs, i) if mask[i] else None for i in range(n)],
                [split_info(info, i) if mask[i] else None for i in range(n)])

    def step(self, actions: np.ndarray):
        obs, rew, term, trunc, info = self.vec.step(actions)
        n = self.num_envs
        return ([_split(obs, i) for i in range(n)], np.asarray(rew, np.float64),
                np.asarray(term, bool), np.asarray(trunc, bool),
                [split_info(info, i) for i in range(n)])

    def close(self) -> None:
        self.vec.close()


class EpisodeEnd(NamedTuple):
    """How one env's episode ended: its env index in the actor, return, length, final info
    and the mean depth of its decisions' search trees."""

    env: int
    ret: float
    length: int
    info: dict
    tree_depth: float = 0.0


class _Builder:
    """One env's episode in progress."""

    def __init__(self) -> None:
        self.obs, self.actions, self.rewards, self.policies = [], [], [], []
        self.values, self.legal, self.extras = [], [], []
        self.depths: list[int] = []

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


@functools.lru_cache(maxsize=32)
def _per_env_plan(model: Any, search: SearchConfig, config: Any) -> Callable:
    """jit(vmap(search of one env)): params, keys [N], obs [N, ...], invalid [N, A] bool,
    temperature, dirichlet -> (action [N], weights [N, A], root value [N], tree depth [N]).
    `config` (the model's) is part of the cache key: `MuZeroModel.adapt_support` replaces it.

    Each env gets its own key, so its search does not depend on the other envs (mctx draws
    the root noise of a batch from one key)."""

    def one(params, key, obs, invalid, temperature, dirichlet):
        obs1 = jax.tree_util.tree_map(lambda x: x[None], obs)
        root = model.root_fn(params, obs1)
        out = run_search(params, key, root, model.recurrent_fn, search, invalid[None],
                         temperature, dirichlet)
        depth = traced_depth(out.tree.parents[0], out.tree.node_visits[0])
        return out.action[0], out.weights[0], out.value[0], depth

    return jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0, None, None)))


class Actor:
    """Steps N envs with one batched search per round and returns finished episodes.

    Env i (0 <= i < N) has the env id ``env_offset + i``: its reset seeds come from a numpy
    Generator seeded with (seed, env id) and its search key each round is
    ``fold_in(rng, env id)``; so runs are reproducible, no two envs share a seed stream, and
    the episodes do not depend on how the envs are grouped into actors (except through
    ``flat_task_aids``, whose test of flat returns and whose elite random policies pool an
    actor's envs).

    flat_task_aids: explore and imitate while the returns are flat (`lab.agent.flat_tasks`).
    """

    def __init__(
        self,
        model: Any,
        envs: gym.vector.VectorEnv | EnvList,
        *,
        seed: int = 0,
        obs_fn: Callable | None = None,
        targets_fn: Callable | None = None,
        mask_fn: Callable | None = None,
        search: Any = None,
        record: bool = True,
        max_episode_steps: int | None = None,
        env_offset: int = 0,
        flat_task_aids: bool = False,
    ):
        self.model = model
        self.envs = envs if isinstance(envs, EnvList) else _VectorAdapter(envs)
        self.num_envs = self.envs.num_envs
        self.obs_fn = obs_fn or (lambda o: o)
        self.targets_fn = targets_fn
        self.mask_fn = mask_fn
        self.search = search or model.search
        self.record = record
        self.max_episode_steps = max_episode_steps  # cut (as truncation) if the env never ends
        self.env_ids = np.arange(env_offset, env_offset + self.num_envs, dtype=np.int32)
        self._seeds = [np.random.default_rng([int(seed), int(e)]) for e in self.env_ids]
        self.env_steps = 0
        self.episodes_done = 0
        self._plan = _per_env_plan(model, self.search, model.config)
        self._explorer = (FlatExplorer(model.config.num_actions, seed, self.env_ids)
                          if flat_task_aids else None)
        obs, infos = self.envs.reset([self._new_seed(i) for i in range(self.num_envs)])
        self._obs, self._infos = obs, infos
        self._builders = [_Builder() for _ in range(self.num_envs)]
        self._returns = np.zeros(self.num_envs)
        self.finished: list[EpisodeEnd] = []

    def _new_seed(self, i: int) -> int:
        return int(self._seeds[i].integers(0, 2**31 - 1))

    def _net_obs(self, obs: list) -> Any:
        return _stack([self.obs_fn(o) for o in obs])

    def _invalid(self) -> np.ndarray:
        if self.mask_fn is None:
            return np.zeros((self.num_envs, self.model.config.num_actions), bool)
        return ~np.stack([np.asarray(self.mask_fn(inf), bool) for inf in self._infos])

    def step(
        self,
        params: Params,
        rng: jax.Array,
        temperature: float = 1.0,
        dirichlet_fraction: float | None = None,
    ) -> list[Episode]:
        """One batched search + one step in every env; returns the episodes that ended
        (recorded actors) and sets `finished` to their `EpisodeEnd`s."""
        self.finished = []
        net_obs = self._net_obs(self._obs)
        invalid = self._invalid()
        if dirichlet_fraction is None:
            dirichlet_fraction = self.search.dirichlet_fraction
        keys = jax.vmap(lambda e: jax.random.fold_in(rng, e))(jnp.asarray(self.env_ids))
        action, weights, value, depth = self._plan(
            params, keys, net_obs, invalid, jnp.float32(temperature),
            jnp.float32(dirichlet_fraction),
        )
        actions, weights, values, depths = jax.device_get((action, weights, value, depth))
        if self._explorer is not None:
            actions = self._explorer(actions, invalid, temperature, net_obs)
        obs, reward, term, trunc, infos = self.envs.step(np.asarray(actions))
        self.env_steps += self.num_envs
        for i, b in enumerate(self._builders):
            if self.record:
                b.obs.append(_split(net_obs, i))
                b.actions.append(int(actions[i]))
                b.rewards.append(float(reward[i]))
                b.policies.append(weights[i])
                b.values.append(float(values[i]))
                if self.mask_fn is not None:
                    b.legal.append(~invalid[i])
                if self.targets_fn is not None:
                    b.extras.append(
                        {k: np.asarray(v) for k, v in self.targets_fn(self._infos[i]).items()}
                    )
            else:
                b.actions.append(0)  # only the length is kept
            b.depths.append(int(depths[i]))
            self._returns[i] += float(reward[i])
        if self.max_episode_steps:
            lengths = np.array([len(b.actions) for b in self._builders])
            trunc = trunc | (lengths >= self.max_episode_steps)
        done = term | trunc
        finished = self._finish(done, term, obs, infos, params) if done.any() else []
        if self._explorer is not None:
            self._explorer.observe([e.ret for e in self.finished],
                                   [e.env for e in self.finished])
            self._explorer.new_episodes(np.flatnonzero(done))
        if done.any():
            new_obs, new_infos = self.envs.reset(
                [self._new_seed(i) if d else None for i, d in enumerate(done)]
            )
            for i in np.flatnonzero(done):
                obs[i], infos[i] = new_obs[i], new_infos[i]
        self._obs, self._infos = obs, infos
        return finished

    def _finish(self, done, term, obs, infos, params) -> list[Episode]:
        boot = np.zeros(self.num_envs)
        final = self._net_obs(obs)
        if self.record and (done & ~term).any():
            boot = np.asarray(self.model.value(params, final))  # fixed [N] shape: one compile
        episodes = []
        for i in np.flatnonzero(done):
            b = self._builders[i]
            self.finished.append(
                EpisodeEnd(int(i), float(self._returns[i]), len(b.actions), infos[i],
                           float(np.mean(b.depths)) if b.depths else 0.0)
            )
            if self.record:
                extras = (
                    {k: np.asarray(v) for k, v in self.targets_fn(infos[i]).items()}
                    if self.targets_fn is not None
                    else {}
                )
                episode = b.finish(_split(final, i), extras, float(boot[i]), bool(term[i]))
                if (self._explorer is not None
                        and self._explorer.imitated(int(i), float(self._returns[i]))):
                    episode.policies[:] = imitate(episode.policies, episode.actions)
                episodes.append(episode)
            self._builders[i] = _Builder()
            self._returns[i] = 0.0
            self.episodes_done += 1
        return episodes

    def close(self) -> None:
        self.envs.close()


class Rollout(NamedTuple):
    """What acting produced since the loop last asked: finished (recorded) episodes, how
    each ended (same order), and the decisions taken in all envs."""

    episodes: list[Episode]
    ends: list[EpisodeEnd]
    decisions: int


class LocalActing:
    """The in-process transport of `lab.agent.loop.Loop`: one `Actor` stepped in this process,
    one round per `collect`.

    overlap=False: the round runs inside `collect`, with the newest published parameters.
    overlap=True: each `collect` returns the round that ran in a background thread since the
    previous call, and starts the next one with the parameters published by then (a device
    copy, as the learner's update donates its buffers), the given key and temperature. So the
    learner's updates, which release the GIL inside XLA, run while the envs step, as on Ray
    with one actor; acting lags the learner by one round of updates, deterministically.
    """

    def __init__(self, actor: Actor, dirichlet_fraction: float | None = None,
                 overlap: bool = False):
        self.actor = actor
        self.num_envs = actor.num_envs
        self.dirichlet_fraction = dirichlet_fraction
        self.overlap = bool(overlap)
        self._params: Params = None
        self.version = -1
        self._pool = None
        self._pending = None
        self.busy_s = 0.0  # wall time spent in rounds (in the background with overlap)

    def publish(self, params: Params, version: int) -> None:
        if self.overlap:
            params = jax.tree_util.tree_map(jnp.copy, params)
        self._params, self.version = params, int(version)

    def _round(self, params: Params, rng: jax.Array, temperature: float) -> Rollout:
        t0 = time.perf_counter()
        episodes = self.actor.step(params, rng, temperature, self.dirichlet_fraction)
        out = Rollout(episodes, list(self.actor.finished), self.actor.num_envs)
        self.busy_s += time.perf_counter() - t0
        return out

    def collect(self, rng: jax.Array, temperature: float) -> Rollout:
        if self._params is None:
            raise AgentError("LocalActing.collect before any publish(params)")
        if not self.overlap:
            return self._round(self._params, rng, temperature)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="lab-acting")
        if self._pending is None:  # the first round: nothing ran ahead yet
            rollout = self._round(self._params, jax.random.fold_in(rng, 1), temperature)
        else:
            rollout = self._pending.result()
        self._pending = self._pool.submit(self._round, self._params, rng, temperature)
        return rollout

    def close(self) -> None:
        if self._pending is not None:
            try:
                self._pending.result()  # the round in flight is dropped, not cut short
            except Exception:  # noqa: BLE001 - its error already reached collect or is moot
                pass
            self._pending = None
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self.actor.close()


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
    episodes, so short episodes are not over-represented. obs_fn None: as in `fit`, one-hot
    codes of a categorical observation space (`lab.agent.spaces`), else the obs as given.
    max_episode_steps: as in `fit` (None: `DEFAULT_EPISODE_CAP` where the env has no time
    limit of its own, so a policy that never finishes still comes back; 0: never cut).
    A Discrete(A, start=s) action space gets index i as s + i (`lab.agent.spaces.zero_based`).
    """
    num_envs = num_envs or min(episodes, 20)
    quota = [episodes // num_envs + (1 if i < episodes % num_envs else 0) for i in range(num_envs)]
    envs = make_vector_env(zero_based(env_fn), num_envs)
    obs_fn = obs_fn or default_obs_fn(envs.single_observation_space)
    rng = jax.random.PRNGKey(seed)
    try:
        cap = episode_cap(envs.envs[0], max_episode_steps)
        actor = Actor(
            model,
            envs,
            seed=seed,
            obs_fn=obs_fn,
            mask_fn=mask_fn,
            search=search,
            record=False,
            max_episode_steps=cap,
        )
        per_env: list[list[float]] = [[] for _ in range(num_envs)]
        while any(len(r) < q for r, q in zip(per_env, quota)):
            rng, key = jax.random.split(rng)
            actor.step(params, key, temperature=0.0, dirichlet_fraction=0.0)
            for end in actor.finished:
                if len(per_env[end.env]) < quota[end.env]:
                    per_env[end.env].append(end.ret)
        return [r for rs in per_env for r in rs]
    finally:
        envs.close()
