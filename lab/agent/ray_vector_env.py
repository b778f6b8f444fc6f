"""`RayVectorEnv`: a gymnasium `VectorEnv` whose N envs step in K Ray actor processes.

The N env thunks (zero-arg callables -> `gym.Env`) are split into K contiguous shares (actor
j holds envs ``[start_j, stop_j)``; the first ``N mod K`` shares are one env longer), and
each actor runs a `SyncVectorEnv` over its share with autoreset in the same step
(``AutoresetMode.SAME_STEP``). `reset` and `step` send to every actor at once, wait for all
of them and concatenate along axis 0:

- observations: any nesting of dicts and tuples of arrays, leaves ``[N, ...]``;
- rewards ``[N]`` float64, terminations and truncations ``[N]`` bool;
- infos by gymnasium's vector-info convention: ``info[k]`` ``[N, ...]`` with its mask
  ``info["_k"]`` ``[N]`` bool, nested dicts (``final_info``) merged the same way,
  ``final_obs`` an object array ``[N]``; a key only some actors report is filled with zeros
  (None in object arrays) and masked False for the others' envs.

So over the same thunks, seeds and actions it returns what one ``SyncVectorEnv(thunks,
autoreset_mode=SAME_STEP)`` returns: ``reset(seed=s)`` seeds env i with ``s + i`` wherever
it runs. ``options["reset_mask"]`` resets only the masked envs, as there.

Ray: `connect` starts or joins it as for `RayActing` (address None: a local loopback runtime
of ``K x actor_cpus`` CPUs; Ray already initialised: used as it is). Actors get `worker_env()`
(one XLA / OpenMP thread, CPU-only JAX, this process's niceness). The thunks are pickled to
them with cloudpickle: closures and partials are fine, open files and device buffers not.

Faults are one line: actors that do not start in ``startup_timeout_s`` or whose envs fail
to build raise `RayStartError`; an exception inside an env or a dead actor raises
`RayVectorEnvError` naming the actor and its envs. A dead actor is not restarted: the
episodes its envs were in cannot be rebuilt. `close()` kills the actors (and shuts Ray down
if this object started it); it is idempotent. Nothing here knows what the envs simulate.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import jax
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from lab.agent.ray_acting import WORKER_ENV, _cause, wait_started, worker_env
from lab.agent.ray_runtime import RayStartError, _one_line, connect
from lab.agent.types import AgentError

EnvFn = Callable[[], gym.Env]


class RayVectorEnvError(AgentError):
    """An env raised inside a Ray actor, or the actor died (one line naming the actor)."""


def shares(num_envs: int, num_actors: int) -> list[tuple[int, int]]:
    """[start, stop) of each actor's envs: K contiguous shares, sizes differing by at most 1."""
    if not 1 <= num_actors <= num_envs:
        raise AgentError(f"RayVectorEnv needs 1 <= actors <= envs, got {num_actors} actor(s) "
                         f"for {num_envs} env(s)")
    base, extra = divmod(num_envs, num_actors)
    bounds, start = [], 0
    for j in range(num_actors):
        stop = start + base + (j < extra)
        bounds.append((start, stop))
        start = stop
    return bounds


class EnvShare:
    """The body of one remote actor: a `SyncVectorEnv` (SAME_STEP) over its share."""

    def __init__(self, env_fns: Sequence[EnvFn]):
        for key, value in WORKER_ENV.items():  # runtime_env sets them too; kept if Ray did not
            os.environ.setdefault(key, value)
        # copy=False: the result is serialised on return anyway
        self.envs = gym.vector.SyncVectorEnv(list(env_fns), copy=False,
                                             autoreset_mode=AutoresetMode.SAME_STEP)

    def describe(self) -> dict:
        envs = self.envs
        return {"pid": os.getpid(), "observation_space": envs.single_observation_space,
                "action_space": envs.single_action_space, "metadata": envs.metadata,
                "render_mode": envs.render_mode}

    def reset(self, seed: list[int | None], options: dict | None) -> tuple[Any, dict]:
        return self.envs.reset(seed=seed, options=options)

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        return self.envs.step(actions)

    def close(self) -> None:
        self.envs.close()


@functools.lru_cache(maxsize=1)
def _remote_cls():
    import ray

    return ray.remote(EnvShare)


class RayVectorEnv(gym.vector.VectorEnv):
    """N envs in K Ray actors, with the results of one SAME_STEP `SyncVectorEnv` (module doc).

    env_fns: the N thunks; num_actors: K (1 <= K <= N); address: None (a new local loopback
    runtime), "auto" or "HOST:PORT" (join that cluster); actor_cpus: Ray CPUs per actor.
    """

    def __init__(self, env_fns: Sequence[EnvFn], num_actors: int, *,
                 address: str | None = None, actor_cpus: float = 1.0,
                 startup_timeout_s: float = 120.0):
        super().__init__()
        env_fns = list(env_fns)
        self.num_envs = len(env_fns)
        self.num_actors = int(num_actors)
        self.shares = shares(self.num_envs, self.num_actors)
        self._workers: list[Any] = []
        self._owns_runtime = connect(address, max(1, int(np.ceil(num_actors * actor_cpus))))
        import ray  # after connect: it sets Ray's loopback switch before Ray is imported

        self._ray = ray
        opts = {"num_cpus": actor_cpus, "max_restarts": 0,
                "runtime_env": {"env_vars": worker_env()}, "scheduling_strategy": "SPREAD"}
        try:
            self._workers = [_remote_cls().options(**opts).remote(env_fns[a:b])
                             for a, b in self.shares]
            self._describe(startup_timeout_s)
        except BaseException:
            self.close()
            raise
        # the last observation of each share: what a partial reset (reset_mask) keeps
        self._parts: list[Any] = [None] * self.num_actors

    def _describe(self, timeout_s: float) -> None:
        """Wait for every actor to build its envs; take the spaces and metadata from them."""
        infos = wait_started([w.describe.remote() for w in self._workers], "Ray env actor",
                             timeout_s)
        first = infos[0]
        for j, info in enumerate(infos):
            if (info["observation_space"], info["action_space"]) != (
                    first["observation_space"], first["action_space"]):
                raise RayStartError(f"Ray env actor {j}'s envs have other spaces than actor "
                                    "0's")
        self.pids = [info["pid"] for info in infos]
        self.single_observation_space = first["observation_space"]
        self.single_action_space = first["action_space"]
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**first["metadata"], "autoreset_mode": AutoresetMode.SAME_STEP}
        self.render_mode = first["render_mode"]

    # -- the VectorEnv interface ----------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Reset every env (or those of ``options["reset_mask"]`` [N] bool); seed: None,
        s (env i gets s + i) or N seeds."""
        self._check_open("reset")
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},) with a True, got {mask!r}")
            if any(part is None for part in self._parts):
                raise ValueError("reset every env once before a reset with a reset_mask")
        calls = {}
        for j, (a, b) in enumerate(self.shares):
            if mask is None:
                calls[j] = self._workers[j].reset.remote(seeds[a:b], options)
            elif mask[a:b].any():  # a share with nothing to reset keeps its observation
                calls[j] = self._workers[j].reset.remote(
                    seeds[a:b], {**options, "reset_mask": mask[a:b]})
        infos: list[dict] = [{} for _ in self.shares]
        for j, (obs, info) in self._gather(calls, "reset").items():
            self._parts[j], infos[j] = obs, info
        return _concat(self._parts), merge_infos(infos, self._sizes())

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One step of every env: actions [N, ...] (a batch of `action_space`)."""
        self._check_open("step")
        calls = {j: self._workers[j].step.remote(_slice(actions, a, b))
                 for j, (a, b) in enumerate(self.shares)}
        out = self._gather(calls, "step")
        parts = [out[j] for j in range(self.num_actors)]
        self._parts = [p[0] for p in parts]
        return (_concat(self._parts), *(np.concatenate([p[i] for p in parts]) for i in (1, 2, 3)),
                merge_infos([p[4] for p in parts], self._sizes()))

    def close_extras(self, **kwargs: Any) -> None:
        """Close the envs (briefly), kill the actors; shut Ray down if this object started it."""
        ray = getattr(self, "_ray", None)
        if ray is None:
            return
        workers, self._workers = self._workers, []
        with contextlib.suppress(Exception):  # a dead actor has nothing left to close
            ray.wait([w.close.remote() for w in workers], num_returns=len(workers), timeout=5)
        for w in workers:
            with contextlib.suppress(Exception):  # already gone
                ray.kill(w, no_restart=True)
        if self._owns_runtime and ray.is_initialized():
            ray.shutdown()

    # -- internals ------------------------------------------------------------------------
    def _check_open(self, what: str) -> None:
        if self.closed:
            raise RayVectorEnvError(f"RayVectorEnv.{what} after close()")

    def _sizes(self) -> list[int]:
        return [b - a for a, b in self.shares]

    def _gather(self, calls: dict[int, Any], what: str) -> dict[int, Any]:
        """ray.get of every call (all were sent already), a failure one line naming its actor."""
        ray = self._ray
        out = {}
        for j, ref in calls.items():
            a, b = self.shares[j]
            who = f"Ray env actor {j} (envs {a}..{b - 1})"
            try:
                out[j] = ray.get(ref)
            except (ray.exceptions.RayActorError, ray.exceptions.ActorUnavailableError):
                raise RayVectorEnvError(f"{who} died during {what}") from None
            except ray.exceptions.RayTaskError as e:
                raise RayVectorEnvError(f"{who} failed in {what}: {_one_line(_cause(e))}"
                                        ) from None
        return out


def merge_infos(infos: Sequence[dict], sizes: Sequence[int]) -> dict:
    """Vector infos of consecutive shares (sizes[j] envs each) -> one over all their envs.

    A data key ``k`` goes with its mask ``_k`` (a ``_k`` without a ``k`` is data); a share
    that lacks ``k`` gets zeros (None for object arrays) and mask False; a share whose ``k``
    has no mask counts as reporting it for all its envs; dict values merge recursively.
    """
    keys: list[str] = []
    for d in infos:
        keys += [k for k in d if k not in keys and not (k.startswith("_") and k[1:] in d)]
    out: dict[str, Any] = {}
    for k in keys:
        values = [d.get(k) for d in infos]
        if any(isinstance(v, dict) for v in values):
            out[k] = merge_infos([v if isinstance(v, dict) else {} for v in values], sizes)
        else:
            template = next(np.asarray(v) for v in values if v is not None)
            out[k] = np.concatenate([_filler(template, n) if v is None else np.asarray(v)
                                     for v, n in zip(values, sizes)])
        out[f"_{k}"] = np.concatenate([
            np.asarray(d[f"_{k}"], np.bool_) if f"_{k}" in d
            else np.full(n, k in d, np.bool_) for d, n in zip(infos, sizes)])
    return out


def _filler(template: np.ndarray, n: int) -> np.ndarray:
    """What gymnasium puts where an env reported nothing: zeros, or None in object arrays."""
    if template.dtype == object:
        return np.full(n, None, dtype=object)
    return np.zeros((n, *template.shape[1:]), template.dtype)


def _concat(parts: Sequence[Any]) -> Any:
    """Batches (pytrees of arrays, leaves [n_j, ...]) -> one, along axis 0."""
    return jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs]),
                                  *parts)


def _slice(batch: Any, a: int, b: int) -> Any:
    """Envs [a, b) of a batch (a pytree of arrays)."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[a:b], batch)
