"""`fit`: train a MuZero model on any Gymnasium task through `lab.agent.loop.Loop`.

fit supplies the loop's hooks for a Gymnasium task: an env-step budget, the temperature
schedule over it, a training-return record every `log_every` env steps, greedy evaluation
every `eval_every` (best.npz, early stop at `solve_score`) and periodic checkpoints
(last.npz). Acting is `LocalActing` over `num_envs` vector envs unless `acting` is given.
Every record goes to metrics.jsonl and, as TensorBoard scalars at its env step, to tb/
(`lab.agent.tensorboard`): "train/..." for the training records, "eval/..." for the
evaluations, "update/..." for the loop's update records.

A probe of 1,000 random steps (`lab.agent.probe`) comes first: an auto `support_bound` (None)
is fixed from its largest reward (`MuZeroModel.adapt_support`), so the model's config holds it
from then on; and where it finds the task flat (every reward and return the same),
`flat_task_aids` is on and the config sets no consistency_weight, fit's own loss (no loss_fn
or learner given) adds the consistency loss (`lab.agent.flat_tasks`). The first metrics record
holds what it found.
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import jax
import numpy as np
from tqdm.auto import tqdm

from lab.agent.actor import Actor, EpisodeEnd, LocalActing, evaluate, make_vector_env
from lab.agent.checkpoint import load_checkpoint, save_checkpoint
from lab.agent.control import TrainControl
from lab.agent.episode_cap import episode_cap
from lab.agent.flat_tasks import flat_consistency
from lab.agent.learner import Learner
from lab.agent.loop import Acting, Counters, Loop, LoopHooks
from lab.agent.probe import random_probe
from lab.agent.replay import ReplayBuffer
from lab.agent.spaces import default_obs_fn, zero_based
from lab.agent.tensorboard import TensorBoardLog, record_group
from lab.agent.types import AgentError, LossFn, TrainConfig, TrainState, config_to_dict


class FitResult(NamedTuple):
    state: TrainState
    env_steps: int
    updates: int
    best_score: float
    solved_env_steps: int | None  # env steps when an evaluation first reached solve_score
    history: list  # evaluation records
    wall_time: float


class JsonLog:
    """Records as JSON lines in out/metrics.jsonl and TensorBoard scalars in out/tb (out
    None: neither), the on_metrics callback and the control's latest metrics."""

    def __init__(self, out: Path | None, on_metrics: Callable | None, control: TrainControl):
        self.on_metrics, self.control = on_metrics, control
        self.path = out / "metrics.jsonl" if out is not None else None
        self.tb = TensorBoardLog(out / "tb", group=fit_group) if out is not None else None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)

    def __call__(self, record: dict) -> None:
        if self.path is not None:
            with open(self.path, "a") as f:
                f.write(json.dumps(record) + "\n")
        if self.tb is not None:
            self.tb(record)
        self.control.report(metrics=record)
        if self.on_metrics is not None:
            self.on_metrics(record)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def fit_group(record: dict) -> str:
    """The TensorBoard group of a fit record: "eval", the loop's kind, else "train"."""
    return "eval" if "eval_mean" in record else record_group(record, "train")


class _EnvFacts(NamedTuple):
    obs_fn: Callable | None  # the given one, else `default_obs_fn` (None: the obs as given)
    cap: int | None  # `episode_cap` of the env


def _init_state(learner: Learner, env_fn, obs_fn, cfg: TrainConfig, resume,
                max_episode_steps: int | None) -> tuple[TrainState, dict, _EnvFacts]:
    """(state, saved counters, what one env tells about the task)."""
    env = env_fn()
    try:
        facts = _EnvFacts(obs_fn or default_obs_fn(env.observation_space),
                          episode_cap(env, max_episode_steps))
        obs, _ = env.reset(seed=cfg.seed)
    finally:
        env.close()
    example = jax.tree_util.tree_map(lambda x: np.asarray(x)[None],
                                     (facts.obs_fn or (lambda o: o))(obs))
    state = learner.init(jax.random.PRNGKey(cfg.seed), example)
    if resume is None:
        return state, {}, facts
    ckpt = load_checkpoint(resume, state.params, state.opt_state)
    updates = int(ckpt.counters.get("updates", 0))
    state = TrainState(
        jax.device_put(ckpt.params),
        jax.device_put(ckpt.opt_state),
        jax.numpy.asarray(updates, jax.numpy.int32),
    )
    return state, dict(ckpt.counters), facts


class _FitHooks(LoopHooks):
    """Env-step budget, train-return records, evaluation, best/last checkpoints."""

    def __init__(self, cfg: TrainConfig, saved: dict, evaluate_fn, save, log, bar, t0):
        self.cfg, self.evaluate_fn, self.save, self.log, self.bar, self.t0 = (
            cfg, evaluate_fn, save, log, bar, t0)
        self.evals = int(saved.get("evals", 0))
        self.best_score = float(saved.get("best_score", -np.inf))
        steps = int(saved.get("env_steps", 0))
        self.next_log, self.next_eval = steps + cfg.log_every, steps + cfg.eval_every
        self.next_ckpt = steps + cfg.checkpoint_every if cfg.checkpoint_every else None
        self.returns: list[float] = []
        self.depths: list[float] = []  # mean search-tree depth of each episode
        self.history: list[dict] = []
        self.solved: int | None = None
        self._shown = steps

    def done(self, loop: Loop) -> bool:
        return loop.counters.decisions >= self.cfg.max_env_steps

    def progress(self, loop: Loop) -> float:
        return loop.counters.decisions / self.cfg.max_env_steps

    def on_episode(self, loop: Loop, end: EpisodeEnd, metrics: dict) -> None:
        self.returns.append(end.ret)
        self.depths.append(end.tree_depth)

    def counters(self, loop: Loop) -> dict:
        c = loop.counters
        return {"env_steps": c.decisions, "updates": c.updates, "episodes": c.episodes,
                "evals": self.evals, "best_score": self.best_score}

    def on_round(self, loop: Loop) -> bool:
        cfg, c = self.cfg, loop.counters
        self.bar.update(c.decisions - self._shown)
        self._shown = c.decisions
        if c.decisions >= self.next_log:
            self.next_log += cfg.log_every
            recent = self.returns[-20:]
            rec = {
                "env_steps": c.decisions,
                "updates": c.updates,
                "time_s": time.perf_counter() - self.t0,
                "temperature": loop.temperature,
                "train_return": float(np.mean(recent)) if recent else None,
                "tree_depth": float(np.mean(self.depths[-20:])) if self.depths else None,
                **loop.latest_metrics(),
                **loop.pace(),
            }
            self.log(rec)
            self.bar.set_postfix(ret=rec["train_return"], best=self.best_score)
        if c.decisions >= self.next_eval:
            self.next_eval += cfg.eval_every
            returns = self.evaluate_fn(loop.state.params, 10**6 + 1000 * cfg.seed + self.evals)
            self.evals += 1
            score = float(np.mean(returns))
            rec = {
                "env_steps": c.decisions,
                "updates": c.updates,
                "time_s": time.perf_counter() - self.t0,
                "eval_mean": score,
                "eval_std": float(np.std(returns)),
                "eval_min": float(np.min(returns)),
            }
            self.history.append(rec)
            self.log(rec)
            if score > self.best_score:
                self.best_score = score
                self.save("best.npz", loop, self.counters(loop))
            if cfg.solve_score is not None and score >= cfg.solve_score:
                self.solved = c.decisions
                return True
        if self.next_ckpt is not None and c.decisions >= self.next_ckpt:
            self.next_ckpt += cfg.checkpoint_every
            self.save("last.npz", loop, self.counters(loop))
        return False


def _probe_task(model: Any, env_fn, cfg: TrainConfig, own_loss: bool, mask_fn,
                max_episode_steps: int | None) -> tuple[TrainConfig, dict | None]:
    """-> (cfg, what the probe found, or None without a probe). The auto bound and the flat
    task's consistency are fixed from one random probe, before anything is compiled or
    pickled; the consistency needs fit's own loss."""
    may_ground = own_loss and not cfg.consistency_weight and cfg.flat_task_aids
    if not (model.config.auto_support or may_ground):
        return cfg, None
    probe = random_probe(env_fn, seed=cfg.seed, mask_fn=mask_fn,
                         max_episode_steps=max_episode_steps)
    if model.config.auto_support:
        model.adapt_support(probe.scale)
    cfg = flat_consistency(cfg, probe) if may_ground else cfg
    return cfg, {"reward_scale": probe.scale, "support_bound": model.config.support_bound,
                 "returns_flat": probe.flat, "consistency_weight": cfg.consistency_weight}


def _saver(out: Path | None, meta: dict) -> Callable:
    """save(name, loop, counters): the loop's parameters and optimiser state into out/name."""
    def save(name: str, loop: Loop, counters: dict) -> None:
        if out is not None:
            save_checkpoint(out / name, jax.device_get(loop.state.params),
                            jax.device_get(loop.state.opt_state), meta, counters)

    return save


def _evaluate(model: Any, env_fn, episodes: int, hooks: dict, params, seed: int) -> list[float]:
    return evaluate(model, params, env_fn, episodes, seed=seed, **hooks)


def _replay(model: Any, cfg: TrainConfig, seed: int) -> ReplayBuffer:
    return ReplayBuffer(model.config.num_actions, cfg.unroll_steps, cfg.td_steps,
                        model.config.discount, cfg.buffer_capacity, cfg.priority_alpha,
                        cfg.priority_beta, seed=seed, next_obs=cfg.consistency_weight > 0)


def _default_acting(model: Any, env_fn, cfg: TrainConfig, seed: int, hooks: dict,
                    actors: int, ray_address: str | None) -> Acting:
    """`LocalActing` over cfg.num_envs vector envs, or `RayActing` for several actors or a
    cluster address; hooks: the Actor's obs_fn, targets_fn, mask_fn, max_episode_steps."""
    if actors > 1 or ray_address is not None:
        from lab.agent.ray_acting import ActorRecipe, RayActing

        recipe = ActorRecipe(model, functools.partial(make_vector_env, env_fn), seed=seed,
                             flat_task_aids=cfg.flat_task_aids, **hooks)
        return RayActing(recipe, actors, cfg.num_envs, address=ray_address)
    envs = make_vector_env(env_fn, cfg.num_envs, cfg.async_envs)
    return LocalActing(Actor(model, envs, seed=seed, flat_task_aids=cfg.flat_task_aids, **hooks))


# Over 80 lines only with its twenty keyword arguments and their docstring; the body is 40.
def fit(
    model: Any,
    env_fn: Callable[[], gym.Env],
    config: TrainConfig,
    *,
    loss_fn: LossFn | None = None,
    learner: Learner | None = None,
    eval_env_fn: Callable[[], gym.Env] | None = None,
    obs_fn: Callable | None = None,
    targets_fn: Callable | None = None,
    mask_fn: Callable | None = None,
    control: TrainControl | None = None,
    on_metrics: Callable[[dict], None] | None = None,
    on_params: Callable[[Any], None] | None = None,
    out_dir: str | Path | None = None,
    resume: str | Path | None = None,
    progress: bool = True,
    max_episode_steps: int | None = None,
    acting: Acting | None = None,
    actors: int = 1,
    ray_address: str | None = None,
) -> FitResult:
    """Train `model` on `env_fn()` environments, after a random probe (module docstring).

    out_dir: for best.npz, last.npz, metrics.jsonl and tb/ (TensorBoard; None: no files).
    env_fn: () -> a Gymnasium env with a Discrete(A) action space; with start=s, the search's
      index i steps it with s + i (`lab.agent.spaces.zero_based`).
    obs_fn: obs -> network input; None gives one-hot codes for a Discrete, MultiDiscrete,
      MultiBinary or Tuple-of-those observation space (`lab.agent.spaces`), else the obs.
    max_episode_steps: the cut (as truncation) for training and evaluation episodes; None:
      none where the env has its own time limit, else `DEFAULT_EPISODE_CAP` (1,000), since
      an env without one may never end (`lab.agent.episode_cap`); 0: never cut.
    resume: a checkpoint to continue from (params, optimiser state and counters; the replay
      restarts empty). Hooks: see `lab.agent.actor`. on_params(params) gets a host copy of
      the parameters after each round of updates; on_metrics(record) every logged record.
    acting: the experience source (default: `LocalActing` over `cfg.num_envs` vector envs).
    actors, ray_address: `actors` >= 2, or any `ray_address` ("auto" | "HOST:PORT"), acts
      on Ray (`lab.agent.ray_acting.RayActing`: `actors` processes of `cfg.num_envs` envs
      each; no address = a local loopback runtime); env_fn and the hooks must then pickle.
    """
    if actors < 1:
        raise AgentError(f"actors must be >= 1, got {actors}")
    # the search's indices start at 0, the env's may not (evaluate wraps its env_fn itself)
    env_fn = zero_based(env_fn)
    t0 = time.perf_counter()
    control = control or TrainControl()
    cfg, probe = _probe_task(model, env_fn, config, learner is None and loss_fn is None,
                             mask_fn, max_episode_steps)
    learner = learner or Learner(model, cfg, loss_fn)
    out = Path(out_dir) if out_dir is not None else None
    log = JsonLog(out, on_metrics, control)
    state, saved, facts = _init_state(learner, env_fn, obs_fn, cfg, resume, max_episode_steps)
    obs_fn, cap = facts.obs_fn, facts.cap
    counters = Counters(*(saved.get(k, 0) for k in ("env_steps", "updates", "episodes")))
    if probe is not None:
        log({"env_steps": counters.decisions, "updates": counters.updates, **probe})
    if acting is None:
        acting = _default_acting(model, env_fn, cfg, cfg.seed + counters.decisions,
                                 dict(obs_fn=obs_fn, targets_fn=targets_fn, mask_fn=mask_fn,
                                      max_episode_steps=cap), actors, ray_address)
    bar = tqdm(total=cfg.max_env_steps, initial=counters.decisions, disable=not progress,
               desc="fit", unit="step")
    save = _saver(out, config_to_dict(model.config, model.search, cfg))
    evaluate_fn = functools.partial(_evaluate, model, eval_env_fn or env_fn, cfg.eval_episodes,
                                    dict(obs_fn=obs_fn, mask_fn=mask_fn,
                                         max_episode_steps=max_episode_steps))
    hooks = _FitHooks(cfg, saved, evaluate_fn, save, log, bar, t0)
    loop = Loop(acting, learner, _replay(model, cfg, cfg.seed + counters.decisions), state, cfg,
                hooks, control=control, counters=counters, log=log, on_params=on_params,
                rng=jax.random.PRNGKey(cfg.seed + 1 + counters.decisions))
    try:
        loop.run()
        save("last.npz", loop, hooks.counters(loop))
    finally:
        bar.close()
        acting.close()
        log.close()
        final = "stopped" if control.stopped else "finished"
        control.report(state=final, env_steps=counters.decisions, updates=counters.updates)
    return FitResult(loop.state, counters.decisions, counters.updates, hooks.best_score,
                     hooks.solved, hooks.history, time.perf_counter() - t0)
