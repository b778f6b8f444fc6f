"""PPO training of the ANS global policy on vectorised exploration envs.

`train(cfg, out)` runs ``cfg.num_envs`` `ExplorationEnv` copies (each wrapped in `ANSInputs`)
in one gymnasium ``SyncVectorEnv`` (autoreset in the same step), collects ``cfg.rollout``
decisions per env with the current policy, turns them into GAE advantages and returns
(`lab.baselines.ans.ppo.advantages`; an episode's end at ``max_steps`` counts as terminal,
since the task ends there) and makes one jitted PPO update over them, until the episode or
wall-time budget is spent. The reward is the env's, ANS's 0.02 x the coverage gained (m^2).

Writes to ``out``: ``metrics.jsonl`` (one ``{"kind": "update", ...}`` record per update with
every loss term, one ``{"kind": "episode", ...}`` per finished episode with its coverage),
``last.npz`` (parameters, Adam state and counters: ``resume=True`` continues from it),
``ans.ckpt`` (parameters and config, the shipped format: ``lab eval --agent OUT/ans.ckpt``),
``config.json`` and ``summary.json``.

``control`` (a `lab.agent.TrainControl`, or anything with its interface: baselines do not
import the toolkit) pauses, resumes and stops the run from another thread; ``on_metrics``
gets every record, ``on_params`` a host copy of the parameters after each update: the same
hooks as `lab.nts.train`, so the session's `Training` drives both.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from lab.baselines.ans.checkpoint import ANSCheckpointError, load_ans, save_ans
from lab.baselines.ans.config import ANSConfig, ConfigError
from lab.baselines.ans.features import ANSInputs
from lab.baselines.ans.network import init_params, make_network
from lab.baselines.ans.ppo import advantages, make_act, make_optimizer, make_update

SAVE_EVERY = 5  # updates between checkpoint writes (and always at the end)
# what may differ between a run and its --resume: the budget
BUDGET_FIELDS = ("episodes", "max_minutes")


EnvFn = Callable[[], gym.Env]
# env thunks -> one VectorEnv that autoresets in the same step (the trainer reads final_info)
Vectorise = Callable[[list[EnvFn]], gym.vector.VectorEnv]


def sync_vectorise(env_fns: list[EnvFn]) -> gym.vector.VectorEnv:
    """The default `Vectorise`: all envs in this process, one after another."""
    return gym.vector.SyncVectorEnv(env_fns, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def make_envs(cfg: ANSConfig, pose_estimator: Any = None,
              vectorise: Vectorise | None = None) -> gym.vector.VectorEnv:
    """``cfg.num_envs`` ANS-input envs on ``cfg.scenes``, vectorised by ``vectorise`` (default
    `sync_vectorise`: in this process; `lab train --actors K` passes one that steps them in K
    Ray processes); under ``cfg.noise`` the odometry is refined by ``pose_estimator``
    (`env_pose_estimator`). The thunks are picklable (cloudpickle) for such a vectoriser."""
    from lab.env import ExplorationEnv

    estimator = env_pose_estimator(cfg, pose_estimator)

    def one():
        return ANSInputs(ExplorationEnv(cfg.scenes, goals=cfg.goals, max_steps=cfg.max_steps,
                                        noise=cfg.noise, pose_estimator=estimator),
                         cfg.size, cfg.window)

    return (vectorise or sync_vectorise)([one] * cfg.num_envs)


def env_pose_estimator(cfg: ANSConfig, learned: Any = None) -> Any:
    """The env's ``pose_estimator`` for ``cfg``: False without noise or for "none", True (the
    scan matcher) for "scan", ``learned`` for "learned": the caller builds that one
    (`lab.nts.envs.env_pose_estimator("learned")`, as `lab train` does), since the network
    lives in lab.nts; ConfigError when it is missing."""
    if not cfg.noise or cfg.pose_estimator == "none":
        return False
    if cfg.pose_estimator == "scan":
        return True
    if learned is None:
        raise ConfigError("ans: training under noise with the learned pose estimator needs it "
                          "built by the caller (lab train --agent ans --noise does)")
    return learned


class Control(Protocol):
    """What the trainer asks of a control: `lab.agent.TrainControl`'s interface."""

    @property
    def paused(self) -> bool: ...

    @property
    def stopped(self) -> bool: ...

    def wait_if_paused(self, timeout: float | None = None) -> bool: ...

    def report(self, **fields: Any) -> None: ...


class _NoControl:
    """The control of a run nobody steers (`lab train`)."""

    paused = False
    stopped = False

    def wait_if_paused(self, timeout: float | None = None) -> bool:
        return True

    def report(self, **fields: Any) -> None:
        pass


def _gate(control: Control) -> bool:
    """Wait while paused; False once stopped."""
    control.wait_if_paused()
    while control.paused:  # a timed wait wakes up to see a stop
        control.wait_if_paused(timeout=0.5)
    return not control.stopped


class _Log:
    """Records into metrics.jsonl (emptied unless resuming), a list, the control and
    on_metrics."""

    def __init__(self, path: Path, resume: bool, control: Control,
                 on_metrics: Callable[[dict], None] | None):
        self.path, self.control, self.on_metrics = path, control, on_metrics
        if not resume or not path.exists():
            path.write_text("")
        self.records: list[dict] = []

    def __call__(self, record: dict) -> None:
        self.records.append(record)
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")
        self.control.report(metrics=record)
        if self.on_metrics is not None:
            self.on_metrics(record)


def _finished(info: dict, done: np.ndarray) -> list[tuple[int, dict]]:
    """(env index, final info) of each env whose episode ended at this step."""
    final = info.get("final_info", {})
    out = []
    for i in np.flatnonzero(done):
        out.append((int(i), {k: (v[i].item() if hasattr(v[i], "item") else v[i])
                             for k, v in final.items() if not k.startswith("_")}))
    return out


# Kept whole past 80 lines: the rollout, the update and the budget check share the loop's
# state (params, key, observations, counters, the log), which helpers would pass back and forth.
def train(cfg: ANSConfig, out: str | Path, resume: bool = False, progress: bool = False, *,
          control: Control | None = None, on_metrics: Callable[[dict], None] | None = None,
          on_params: Callable[[Any], None] | None = None,
          pose_estimator: Any = None, vectorise: Vectorise | None = None) -> dict[str, Any]:
    """Train until ``cfg.episodes`` episodes have finished or ``cfg.max_minutes`` have passed
    (the update in progress completes) or ``control`` says stop; returns the summary written
    to summary.json (``"stopped"``: whether the control ended it).

    control: pause/resume/stop from another thread, checked before every decision step (a
      stop drops the rollout in progress; the checkpoints and the summary are written).
    on_metrics(record): every record of metrics.jsonl; on_params(params): a host copy of the
      parameters after each update.
    pose_estimator: under ``cfg.noise`` with the learned estimator, its env factory
      (`env_pose_estimator`).
    vectorise(env_fns) -> the VectorEnv the rollouts step (`make_envs`; default: all in this
      process); one with ``num_actors`` (`lab.agent.ray_vector_env.RayVectorEnv`) has that
      count recorded as ``"actors"`` in the summary (else 1). It is closed at the end.

    Raises:
      ConfigError when ``cfg`` needs the learned pose estimator and none is given;
      ANSCheckpointError when ``resume`` finds no usable ``out/last.npz`` or one trained
      with other settings than the budget.
    """
    from tqdm.auto import tqdm

    env_pose_estimator(cfg, pose_estimator)  # a missing estimator: refused before any write
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    net = make_network(cfg)
    optimizer = make_optimizer(cfg)
    params, opt_state, counters = _start(cfg, optimizer, out / "last.npz" if resume else None)
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1) + "\n")
    control = control or _NoControl()
    log = _Log(out / "metrics.jsonl", resume, control, on_metrics)
    act = make_act(cfg, net)
    update = make_update(cfg, net, optimizer)
    key = jax.random.fold_in(jax.random.PRNGKey(cfg.seed), counters["updates"])

    envs = make_envs(cfg, pose_estimator, vectorise)
    actors = int(getattr(envs, "num_actors", 1))  # env processes (RayVectorEnv's actors)
    N, T = cfg.num_envs, cfg.rollout
    obs, _ = envs.reset(seed=cfg.seed * 100_003 + counters["updates"] * N)
    t0 = time.perf_counter() - counters["elapsed_s"]
    budget_s = 60.0 * cfg.max_minutes
    bar = tqdm(total=cfg.episodes, initial=counters["episodes"], disable=not progress,
               desc=f"train ans{cfg.goals}", unit="ep")
    recent: list[float] = []
    stopped = False
    control.report(state="running", env_steps=counters["decisions"],
                   updates=counters["updates"], progress=_progress(cfg, counters))
    try:
        while counters["episodes"] < cfg.episodes and time.perf_counter() - t0 < budget_s:
            t_roll = time.perf_counter()
            buf = {k: [] for k in ("maps", "mask", "action", "logp", "value", "reward", "done")}
            for _ in range(T):
                if not _gate(control):
                    stopped = True
                    break
                key, k_act = jax.random.split(key)
                mask = obs["mask"].astype(bool)
                cell, action, logp, value = act(params, obs["maps"], mask, k_act, False)
                action = np.asarray(action)  # the head's raw action, what PPO's ratio is on
                nxt, reward, term, trunc, info = envs.step(np.asarray(cell))
                done = np.logical_or(term, trunc)
                for name, v in (("maps", obs["maps"]), ("mask", mask), ("action", action),
                                ("logp", np.asarray(logp)), ("value", np.asarray(value)),
                                ("reward", np.asarray(reward, np.float32)), ("done", done)):
                    buf[name].append(v)
                counters["decisions"] += N
                for i, fin in _finished(info, done):
                    counters["episodes"] += 1
                    recent = (recent + [float(fin.get("coverage_ratio", 0.0))])[-20:]
                    log({"kind": "episode", "episode": counters["episodes"],
                         "updates": counters["updates"], "env": i,
                         "scene": str(fin.get("scene_name", "")),
                         "coverage_m2": float(fin.get("coverage_m2", 0.0)),
                         "coverage_ratio": float(fin.get("coverage_ratio", 0.0)),
                         "steps": int(fin.get("steps", 0)),
                         "time_s": time.perf_counter() - t0})
                    bar.update(1)
                obs = nxt
            if stopped:  # the cut rollout is dropped: no update on part of one
                break
            key, k_act, k_upd = jax.random.split(key, 3)
            *_, last_value = act(params, obs["maps"], obs["mask"].astype(bool), k_act, False)
            rollout_s = time.perf_counter() - t_roll
            stack = {k: np.stack(v) for k, v in buf.items()}  # [T, N, ...]
            values = jnp.concatenate([stack["value"], np.asarray(last_value)[None]], 0)
            discounts = cfg.discount * (1.0 - stack["done"].astype(np.float32))
            adv, ret = advantages(jnp.asarray(stack["reward"]), jnp.asarray(discounts),
                                  values, cfg.gae_lambda)
            batch = {"maps": stack["maps"], "mask": stack["mask"], "action": stack["action"],
                     "logp": stack["logp"], "advantage": adv, "return": ret}
            batch = {k: jnp.reshape(jnp.asarray(v), (T * N,) + v.shape[2:])
                     for k, v in batch.items()}
            t_upd = time.perf_counter()
            params, opt_state, metrics = update(params, opt_state, batch, k_upd)
            metrics = {k: float(v) for k, v in metrics.items()}
            counters["updates"] += 1
            counters["elapsed_s"] = time.perf_counter() - t0
            log({"kind": "update", "updates": counters["updates"],
                 "episodes": counters["episodes"], "decisions": counters["decisions"],
                 "time_s": counters["elapsed_s"], **metrics,
                 "mean_reward": float(stack["reward"].mean()),
                 "mean_value": float(stack["value"].mean()),
                 "rollout_s": rollout_s, "update_s": time.perf_counter() - t_upd})
            bar.set_postfix(upd=counters["updates"], cov=f"{np.mean(recent):.3f}" if recent
                            else "-", ent=f"{metrics['entropy']:.2f}", refresh=False)
            control.report(progress=_progress(cfg, counters), env_steps=counters["decisions"],
                           updates=counters["updates"])
            if on_params is not None:
                on_params(jax.tree_util.tree_map(lambda x: np.array(x, copy=True), params))
            if counters["updates"] % SAVE_EVERY == 0:
                _save(out, params, opt_state, cfg, counters)
    finally:
        bar.close()
        envs.close()
    counters["elapsed_s"] = time.perf_counter() - t0
    _save(out, params, opt_state, cfg, counters)
    summary = _summary(cfg, out, counters, log.records, stopped, actors)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    control.report(state="stopped" if stopped else "finished")  # once everything is written
    return summary


def _start(cfg: ANSConfig, optimizer: Any, last: Path | None) -> tuple[Any, Any, dict]:
    """(params, opt_state, counters): fresh from ``cfg.seed``, or read from ``last`` (a
    resume), which must have been trained with ``cfg`` up to its budget."""
    params = init_params(cfg, jax.random.PRNGKey(cfg.seed))
    opt_state = optimizer.init(params)
    counters = {"updates": 0, "episodes": 0, "decisions": 0, "elapsed_s": 0.0}
    if last is not None:
        saved_cfg, params, opt_state, saved = load_ans(last, opt_state_template=opt_state)
        budget = {k: getattr(cfg, k) for k in BUDGET_FIELDS}
        if dataclasses.replace(saved_cfg, **budget) != cfg:
            raise ANSCheckpointError(f"{last} was trained with other settings; resume with "
                                     "the same ones (only --episodes and --max-minutes change)")
        counters.update({k: type(counters[k])(saved[k]) for k in counters if k in saved})
    return params, opt_state, counters


def _summary(cfg: ANSConfig, out: Path, counters: dict, records: list[dict], stopped: bool,
             actors: int) -> dict[str, Any]:
    """summary.json's content: the counters, how the run ended, the last 20 episodes'
    coverage, the checkpoint and the config."""
    episodes = [r for r in records if r["kind"] == "episode"]
    last20 = (round(float(np.mean([e["coverage_ratio"] for e in episodes[-20:]])), 4)
              if episodes else None)
    return {"agent": "ans", "updates": counters["updates"], "episodes": counters["episodes"],
            "decisions": counters["decisions"], "stopped": stopped, "actors": actors,
            "wall_s": round(counters["elapsed_s"], 1), "last20_coverage_ratio": last20,
            "checkpoint": str(out / "ans.ckpt"), "config": cfg.to_dict()}


def _progress(cfg: ANSConfig, counters: dict) -> float:
    return min(1.0, counters["episodes"] / cfg.episodes)


def _save(out: Path, params: Any, opt_state: Any, cfg: ANSConfig, counters: dict) -> None:
    save_ans(out / "last.npz", params, cfg, opt_state, counters)
    save_ans(out / "ans.ckpt", params, cfg, counters=counters)
