"""`RayActing`: the Ray transport of `lab.agent.loop.Loop` (self-play actors on Ray, one learner).

The loop sees the same four members as `LocalActing` (num_envs, publish, collect, close):

- publish(params, version): ``ray.put`` of a host copy once every `pull_every` updates; the
  reference travels with every chunk request, and an actor fetches it only when its version
  is newer than the one it holds (one copy per actor per published version).
- collect(rng, temperature): non-blocking. Each actor has `in_flight` chunk requests queued
  (so it never idles while the learner computes); collect waits at most `wait_s` for the
  first answer, takes every other answer that is ready, sends each answering actor a new
  request (with this round's temperature and a key folded from `rng`) and returns all of it
  as one `Rollout`. When the learner is slower than acting, the queue is the backpressure.
- A chunk is up to `chunk_rounds` decision rounds of the actor's envs, cut short when an
  episode ends or after `chunk_seconds`: finished episodes leave the actor at once, so an
  actor killed mid-chunk loses only its unfinished episodes.
- Faults: actors are created with ``max_restarts``; Ray restarts a dead actor in a fresh
  process, its lost chunk is resubmitted, and the restarted actor rebuilds its envs with
  reseeded streams (``restart`` folds into the seed). Replay and counters live in the
  learner's process, so nothing else is lost. More deaths than `max_restarts` for one actor
  raise `RayStartError`.
- Start-up: `connect` starts or joins Ray; every actor is pinged (it builds its envs and
  `Actor` there) within `startup_timeout_s`, else one `RayStartError` line.

The actors know nothing of the task: an `ActorRecipe` (model, envs_fn, hooks) is pickled
to them (cloudpickle: closures and partials are fine; it must not hold open files, locks or
device buffers). Actor `i` has env ids ``i * envs_per_actor + [0, envs_per_actor)``, so N
actors of E envs produce the episodes a local `Actor` over N x E envs would (same seeds).
Actors run JAX on the CPU with one XLA thread each (`WORKER_ENV`); the learner uses
whatever `jax.devices()` offers (a GPU when there is one).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from lab.agent.actor import Actor, Rollout
from lab.agent.ray_runtime import RayStartError, _one_line, connect
from lab.agent.types import AgentError, Params

# One XLA thread per actor and CPU-only JAX: N actors on N cores do not fight over them, and
# actors never grab the learner's GPU memory.
WORKER_ENV = {
    "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
    "JAX_PLATFORMS": "cpu",
    "OMP_NUM_THREADS": "1",
}


def worker_env() -> dict[str, str]:
    """WORKER_ENV, this process's niceness (Ray's default, 15, starves actors on a busy
    machine) and its persistent XLA cache if it has one (actors then load the compiled
    search instead of compiling it again)."""
    env = {**WORKER_ENV, "RAY_worker_niceness": str(os.nice(0))}
    cache = jax.config.jax_compilation_cache_dir
    if cache:
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache)
        env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = str(
            jax.config.jax_persistent_cache_min_compile_time_secs)
    return env


RESTART_SEED_STRIDE = 1_000_003  # restart r of an actor: seed + r * stride (fresh episodes)


@dataclasses.dataclass(frozen=True)
class ActorRecipe:
    """How an actor process builds its `Actor` (everything here is pickled to it).

    envs_fn(n) -> a `gymnasium.vector.VectorEnv` (autoreset disabled) or an `EnvList` of n
    envs; obs_fn / targets_fn / mask_fn / search / max_episode_steps / flat_task_aids: see
    `Actor`.
    """

    model: Any
    envs_fn: Callable[[int], Any]
    seed: int = 0
    obs_fn: Callable | None = None
    targets_fn: Callable | None = None
    mask_fn: Callable | None = None
    search: Any = None
    max_episode_steps: int | None = None
    dirichlet_fraction: float | None = None
    flat_task_aids: bool = False

    def build(self, num_envs: int, env_offset: int, restart: int = 0) -> Actor:
        return Actor(self.model, self.envs_fn(num_envs),
                     seed=self.seed + RESTART_SEED_STRIDE * int(restart), obs_fn=self.obs_fn,
                     targets_fn=self.targets_fn, mask_fn=self.mask_fn, search=self.search,
                     max_episode_steps=self.max_episode_steps, env_offset=env_offset,
                     flat_task_aids=self.flat_task_aids)


class ChunkWorker:
    """The body of one remote actor (a plain class: the Ray wrapper is made in `_remote_cls`).

    Its state (envs, episodes in progress, the parameters it holds) dies with its process; a
    restarted one starts from `recipe` again.
    """

    def __init__(self, recipe: ActorRecipe, num_envs: int, env_offset: int):
        for key, value in WORKER_ENV.items():  # runtime_env sets them too; kept if Ray did not
            os.environ.setdefault(key, value)
        self.recipe, self.num_envs, self.env_offset = recipe, int(num_envs), int(env_offset)
        self.actor: Actor | None = None
        self.restart = -1
        self.params: Params = None
        self.version = -1

    def start(self, restart: int) -> dict:
        """Build the envs and the actor (a restarted process does it again): -> where it runs."""
        if self.actor is None:
            self.actor = self.recipe.build(self.num_envs, self.env_offset, restart)
            self.restart = int(restart)
        import ray

        node = ray.get_runtime_context().get_node_id() if ray.is_initialized() else ""
        return {"pid": os.getpid(), "node_id": node, "env_offset": self.env_offset,
                "num_envs": self.num_envs, "restart": self.restart}

    def chunk(self, params_box: list, version: int, key_data: np.ndarray, temperature: float,
              restart: int, max_rounds: int, max_seconds: float) -> tuple[int, Rollout]:
        """Up to max_rounds decision rounds (fewer if an episode ends or max_seconds pass)
        on the parameters of `version` (params_box = [ObjectRef or params]) -> (pid, Rollout).
        restart: reseeds the envs when it changes (the driver's count of lost chunks)."""
        if self.actor is None:  # a fresh (or restarted) process
            self.start(restart)
        if version != self.version:
            params = params_box[0]
            if type(params).__name__ == "ObjectRef":  # fetch it once per version
                import ray

                params = ray.get(params)
            self.params, self.version = jax.device_put(params), int(version)
        key = jax.numpy.asarray(key_data, jax.numpy.uint32)  # a raw PRNG key
        actor = self.actor
        episodes, ends, decisions = [], [], 0
        t0 = time.perf_counter()
        for r in range(max(1, int(max_rounds))):
            episodes += actor.step(self.params, jax.random.fold_in(key, r), temperature,
                                   self.recipe.dirichlet_fraction)
            ends += [e._replace(env=e.env + self.env_offset) for e in actor.finished]
            decisions += actor.num_envs
            if ends or time.perf_counter() - t0 > max_seconds:
                break
        return os.getpid(), Rollout(episodes, ends, decisions)

    def close(self) -> None:
        if self.actor is not None:
            self.actor.close()


@functools.lru_cache(maxsize=1)
def _remote_cls():
    import ray

    return ray.remote(ChunkWorker)


class RayActing:
    """N remote actors of `envs_per_actor` envs each, feeding one learner (see module doc).

    address: None = a new local loopback runtime (num_cpus = num_actors x actor_cpus);
      "auto" | "HOST:PORT" = join that cluster. Ray already initialised: used as it is.
    pull_every: publish (and so pull) parameters every M updates (1 = every publish).
    actor_options(i) -> extra `ray.remote` options for actor i (e.g. resources); actors
      are spread over the nodes by default.
    """

    def __init__(
        self,
        recipe: ActorRecipe,
        num_actors: int,
        envs_per_actor: int,
        *,
        address: str | None = None,
        pull_every: int = 1,
        max_restarts: int = 3,
        in_flight: int = 2,
        chunk_rounds: int = 16,
        chunk_seconds: float = 1.0,
        wait_s: float = 0.2,
        startup_timeout_s: float = 120.0,
        actor_cpus: float = 1.0,
        actor_options: Callable[[int], dict] | None = None,
    ):
        if num_actors < 1 or envs_per_actor < 1:
            raise AgentError(f"RayActing needs >= 1 actor and env, got {num_actors} x "
                             f"{envs_per_actor}")
        if pull_every < 1 or in_flight < 1 or max_restarts < 0:
            raise AgentError("pull_every and in_flight must be >= 1, max_restarts >= 0")
        self.num_actors, self.envs_per_actor = int(num_actors), int(envs_per_actor)
        self.num_envs = self.num_actors * self.envs_per_actor
        self.pull_every, self.max_restarts, self.in_flight = pull_every, max_restarts, in_flight
        self.chunk_rounds, self.chunk_seconds, self.wait_s = chunk_rounds, chunk_seconds, wait_s
        self.restarts = [0] * self.num_actors  # new processes seen per actor
        self.lost_chunks = 0
        self._failures = [0] * self.num_actors  # lost chunks per actor (reseeds a restart)
        self._pids: list[int] = []
        self._pending: dict[Any, int] = {}  # chunk ref -> actor
        self._box: list | None = None
        self._sent = 0  # chunk requests so far: each gets its own search key
        self._version = self._put_version = -1
        self._closed = False
        self.owns_runtime = connect(address, max(1, int(np.ceil(num_actors * actor_cpus))))
        import ray  # after connect: it sets Ray's loopback switch before Ray is imported

        self._ray = ray
        try:
            self._workers = [self._spawn(recipe, i, actor_cpus, actor_options)
                             for i in range(self.num_actors)]
            self.workers_info = self._ping(startup_timeout_s)
            self._pids = [w["pid"] for w in self.workers_info]
        except BaseException:
            self.close()
            raise

    # -- start-up -----------------------------------------------------------------------------
    def _spawn(self, recipe, i, cpus, actor_options):
        opts = {"num_cpus": cpus, "max_restarts": self.max_restarts, "max_task_retries": 0,
                "runtime_env": {"env_vars": worker_env()}, "scheduling_strategy": "SPREAD"}
        if actor_options is not None:
            opts.update(actor_options(i))
        return _remote_cls().options(**opts).remote(recipe, self.envs_per_actor,
                                                    i * self.envs_per_actor)

    def _ping(self, timeout_s: float) -> list[dict]:
        return wait_started([w.start.remote(0) for w in self._workers], "Ray actor", timeout_s)

    # -- the Acting protocol ------------------------------------------------------------------
    def publish(self, params: Params, version: int) -> None:
        """ray.put once per `pull_every` updates (the first publish always)."""
        self._version = int(version)
        if self._box is None or version - self._put_version >= self.pull_every:
            self._box = [self._ray.put(jax.device_get(params))]
            self._put_version = int(version)

    def collect(self, rng: jax.Array, temperature: float) -> Rollout:
        """What arrived since the last call (waits at most wait_s for the first answer)."""
        if self._box is None:
            raise AgentError("RayActing.collect before any publish(params)")
        ray = self._ray
        for i in range(self.num_actors):  # top up each actor's queue (first call; restarts)
            while self._queued(i) < self.in_flight:
                self._submit(i, rng, temperature)
        refs = list(self._pending)
        ready, rest = ray.wait(refs, num_returns=1, timeout=self.wait_s)
        if ready and rest:
            ready += ray.wait(rest, num_returns=len(rest), timeout=0)[0]
        episodes, ends, decisions = [], [], 0
        for ref in ready:
            i = self._pending.pop(ref)
            try:
                pid, out = ray.get(ref)
            except (ray.exceptions.RayActorError, ray.exceptions.ActorUnavailableError):
                self._lost(i)
            except ray.exceptions.RayTaskError as e:
                raise AgentError(f"Ray actor {i} failed: {_one_line(_cause(e))}") from None
            else:
                if pid != self._pids[i]:  # Ray restarted this actor in a new process
                    self._pids[i] = pid
                    self.restarts[i] += 1
                episodes += out.episodes
                ends += out.ends
                decisions += out.decisions
            self._submit(i, rng, temperature)
        return Rollout(episodes, ends, decisions)

    def close(self) -> None:
        """Kill the actors; shut Ray down if this object started it."""
        if self._closed:
            return
        self._closed = True
        ray = getattr(self, "_ray", None)
        if ray is None:
            return
        for w in getattr(self, "_workers", []):
            with contextlib.suppress(Exception):  # already gone
                ray.kill(w, no_restart=True)
        self._pending.clear()
        if self.owns_runtime and ray.is_initialized():
            ray.shutdown()

    # -- internals ----------------------------------------------------------------------------
    def _queued(self, i: int) -> int:
        return sum(1 for a in self._pending.values() if a == i)

    def _submit(self, i: int, rng: jax.Array, temperature: float) -> None:
        key = jax.random.fold_in(rng, self._sent)
        self._sent += 1
        ref = self._workers[i].chunk.remote(
            self._box, self._put_version, np.asarray(jax.random.key_data(key)),
            float(temperature), self._failures[i], self.chunk_rounds, self.chunk_seconds)
        self._pending[ref] = i

    def _lost(self, i: int) -> None:
        """Actor i's chunk died with its process. Ray restarts it (the next chunk waits for
        that) until max_restarts; a death after the last restart is final."""
        self.lost_chunks += 1
        self._failures[i] += 1
        if self.restarts[i] >= self.max_restarts:
            raise RayStartError(f"Ray actor {i} died after {self.restarts[i]} restart(s) "
                                f"(max_restarts={self.max_restarts}); giving up")

    def info(self) -> dict:
        """Where the actors run and how often they were restarted (for reports)."""
        return {"transport": "ray", "actors": self.num_actors,
                "envs_per_actor": self.envs_per_actor, "restarts": sum(self.restarts),
                "lost_chunks": self.lost_chunks,
                "nodes": len({w["node_id"] for w in self.workers_info})}


def wait_started(refs: list, what: str, timeout_s: float) -> list:
    """``ray.get(refs)`` of each new actor's first call; RayStartError in one line when they
    have not answered within ``timeout_s`` (too few CPUs, the lab missing on a node) or one
    of them failed to build (``what`` names the kind of actor)."""
    import ray

    try:
        return ray.get(refs, timeout=timeout_s)
    except ray.exceptions.GetTimeoutError:
        total = ray.cluster_resources().get("CPU", 0)
        raise RayStartError(
            f"{len(refs)} {what}(s) did not start within {timeout_s:.0f} s "
            f"(cluster CPUs: {total:g}; each actor needs its CPUs and the lab installed)"
        ) from None
    except Exception as e:  # noqa: BLE001 - an actor's constructor failed: one line
        raise RayStartError(f"a {what} failed to start: {_one_line(_cause(e))}") from None


def _cause(e: BaseException) -> BaseException:
    """The user's exception inside a RayTaskError / ActorDiedError, when there is one."""
    inner = getattr(e, "cause", None)
    return inner if isinstance(inner, BaseException) else e
