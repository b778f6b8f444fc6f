"""`fit`: the actor/learner loop with replay, evaluation, checkpoints, logs and a control object.

Loop (one iteration): wait if paused -> one search+step in every env -> store finished
episodes -> as many learner updates as the replay ratio owes -> log / evaluate / checkpoint.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple

import gymnasium as gym
import jax
import numpy as np
from tqdm.auto import tqdm

from lab.agent.actor import Actor, evaluate, make_vector_env
from lab.agent.checkpoint import load_checkpoint, save_checkpoint
from lab.agent.control import TrainControl
from lab.agent.learner import Learner
from lab.agent.replay import ReplayBuffer
from lab.agent.types import LossFn, TrainConfig, TrainState, config_to_dict


class FitResult(NamedTuple):
    state: TrainState
    env_steps: int
    updates: int
    best_score: float
    solved_env_steps: int | None  # env steps when an evaluation first reached solve_score
    history: list  # evaluation records
    wall_time: float


class _Counters:
    def __init__(self, d: dict | None = None):
        d = d or {}
        self.env_steps = int(d.get("env_steps", 0))
        self.updates = int(d.get("updates", 0))
        self.episodes = int(d.get("episodes", 0))
        self.evals = int(d.get("evals", 0))
        self.best_score = float(d.get("best_score", -np.inf))

    def as_dict(self) -> dict:
        return {
            "env_steps": self.env_steps,
            "updates": self.updates,
            "episodes": self.episodes,
            "evals": self.evals,
            "best_score": self.best_score,
        }


def _scalars(metrics: dict) -> dict:
    return {k: float(v) for k, v in metrics.items() if np.ndim(v) == 0}


class _Log:
    """Metrics as JSON lines, plus the on_metrics callback and the control's status."""

    def __init__(self, path: Path | None, on_metrics: Callable | None, control: TrainControl):
        self.path, self.on_metrics, self.control = path, on_metrics, control
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, record: dict) -> None:
        if self.path is not None:
            with open(self.path, "a") as f:
                f.write(json.dumps(record) + "\n")
        self.control.report(metrics=record)
        if self.on_metrics is not None:
            self.on_metrics(record)


def _init_state(learner: Learner, env_fn, obs_fn, cfg: TrainConfig, resume) -> tuple:
    env = env_fn()
    try:
        obs, _ = env.reset(seed=cfg.seed)
    finally:
        env.close()
    example = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], (obs_fn or (lambda o: o))(obs))
    state = learner.init(jax.random.PRNGKey(cfg.seed), example)
    if resume is None:
        return state, _Counters()
    ckpt = load_checkpoint(resume, state.params, state.opt_state)
    counters = _Counters(ckpt.counters)
    state = TrainState(
        jax.device_put(ckpt.params),
        jax.device_put(ckpt.opt_state),
        jax.numpy.asarray(counters.updates, jax.numpy.int32),
    )
    return state, counters


def _learn(
    learner: Learner, state: TrainState, buffer: ReplayBuffer, n: int, cfg: TrainConfig
) -> tuple[TrainState, dict]:
    metrics: dict = {}
    value_fn = (lambda o: learner.model.value(state.params, o)) if cfg.reanalyse_fraction else None
    for _ in range(n):
        batch = buffer.sample(cfg.batch_size, value_fn, cfg.reanalyse_fraction)
        state, metrics = learner.update(state, batch._replace(index=None))
        prios = metrics.pop("priorities", None)
        if prios is not None:
            buffer.update_priorities(batch.index, np.asarray(prios))
    return state, metrics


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
) -> FitResult:
    """Train `model` on `env_fn()` environments.

    out_dir: where best.npz, last.npz and metrics.jsonl go (None: nothing written).
    resume: a checkpoint to continue from (params, optimiser state and counters; the replay
      restarts empty). Hooks: see `lab.agent.actor`. on_params(params) is called after each
      round of updates; on_metrics(record) with every logged record.
    """
    cfg = config
    t0 = time.perf_counter()
    control = control or TrainControl()
    learner = learner or Learner(model, cfg, loss_fn)
    out = Path(out_dir) if out_dir is not None else None
    log = _Log(out / "metrics.jsonl" if out else None, on_metrics, control)
    state, c = _init_state(learner, env_fn, obs_fn, cfg, resume)
    meta = config_to_dict(model.config, model.search, cfg)
    buffer = ReplayBuffer(
        model.config.num_actions,
        cfg.unroll_steps,
        cfg.td_steps,
        model.config.discount,
        cfg.buffer_capacity,
        cfg.priority_alpha,
        cfg.priority_beta,
        seed=cfg.seed + c.env_steps,
    )
    envs = make_vector_env(env_fn, cfg.num_envs, cfg.async_envs)
    actor = Actor(
        model,
        envs,
        seed=cfg.seed + c.env_steps,
        obs_fn=obs_fn,
        targets_fn=targets_fn,
        mask_fn=mask_fn,
        max_episode_steps=max_episode_steps,
    )
    rng = jax.random.PRNGKey(cfg.seed + 1 + c.env_steps)
    start_steps, start_updates = c.env_steps, c.updates
    next_log, next_eval = c.env_steps + cfg.log_every, c.env_steps + cfg.eval_every
    next_ckpt = c.env_steps + cfg.checkpoint_every if cfg.checkpoint_every else None
    history: list = []
    solved = None
    train_returns: list[float] = []
    metrics: dict = {}
    bar = tqdm(
        total=cfg.max_env_steps, initial=c.env_steps, disable=not progress, desc="fit", unit="step"
    )
    control.report(state="running", env_steps=c.env_steps, updates=c.updates)

    def save(name: str) -> None:
        if out is not None:
            save_checkpoint(
                out / name,
                jax.device_get(state.params),
                jax.device_get(state.opt_state),
                meta,
                c.as_dict(),
            )

    try:
        while c.env_steps < cfg.max_env_steps:
            control.wait_if_paused()
            while control.paused:
                control.wait_if_paused(timeout=0.5)
            if control.stopped:
                break
            rng, key = jax.random.split(rng)
            temperature = cfg.temperature(c.env_steps / cfg.max_env_steps)
            for ep in actor.step(state.params, key, temperature):
                buffer.add(ep)
            for _, ret, _ in actor.finished:
                train_returns.append(ret)
                c.episodes += 1
            c.env_steps += actor.num_envs
            bar.update(actor.num_envs)

            acted = c.env_steps - start_steps
            owed = start_updates + int(cfg.replay_ratio * max(0, acted - cfg.warmup_env_steps))
            if owed > c.updates and buffer.num_episodes:
                state, metrics = _learn(learner, state, buffer, owed - c.updates, cfg)
                c.updates = owed
                if on_params is not None:
                    on_params(state.params)

            progress_frac = min(1.0, c.env_steps / cfg.max_env_steps)
            control.report(progress=progress_frac, env_steps=c.env_steps, updates=c.updates)
            if c.env_steps >= next_log:
                next_log += cfg.log_every
                recent = train_returns[-20:]
                rec = {
                    "env_steps": c.env_steps,
                    "updates": c.updates,
                    "time_s": time.perf_counter() - t0,
                    "temperature": temperature,
                    "train_return": float(np.mean(recent)) if recent else None,
                    **_scalars(metrics),
                }
                log.write(rec)
                bar.set_postfix(ret=rec["train_return"], best=c.best_score)
            if c.env_steps >= next_eval:
                next_eval += cfg.eval_every
                returns = evaluate(
                    model,
                    state.params,
                    eval_env_fn or env_fn,
                    cfg.eval_episodes,
                    seed=10**6 + 1000 * cfg.seed + c.evals,
                    obs_fn=obs_fn,
                    mask_fn=mask_fn,
                    max_episode_steps=max_episode_steps,
                )
                c.evals += 1
                score = float(np.mean(returns))
                rec = {
                    "env_steps": c.env_steps,
                    "updates": c.updates,
                    "time_s": time.perf_counter() - t0,
                    "eval_mean": score,
                    "eval_std": float(np.std(returns)),
                    "eval_min": float(np.min(returns)),
                }
                history.append(rec)
                log.write(rec)
                if score > c.best_score:
                    c.best_score = score
                    save("best.npz")
                if cfg.solve_score is not None and score >= cfg.solve_score:
                    solved = c.env_steps
                    break
            if next_ckpt is not None and c.env_steps >= next_ckpt:
                next_ckpt += cfg.checkpoint_every
                save("last.npz")
        save("last.npz")
    finally:
        bar.close()
        envs.close()
        final = "stopped" if control.stopped else "finished"
        control.report(state=final, env_steps=c.env_steps, updates=c.updates)
    return FitResult(
        state, c.env_steps, c.updates, c.best_score, solved, history, time.perf_counter() - t0
    )
