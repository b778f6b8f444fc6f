"""`train`: NTS's actor/learner loop on the `train` split, built on lab.agent's pieces.

One env, one decision at a time: search (lab.agent's `plan`) -> env step -> record the step
(network input, action, search weights and value, valid goals, SLAM targets) -> as many
learner updates as the replay ratio owes (lab.agent's `Learner` with the NTS loss, windows
from lab.agent's `ReplayBuffer`). Episodes enter the replay when they end. After every
episode: a JSON-lines record (coverage, every loss term, map IoU, pose error), the
learning-curve PNG and an atomic checkpoint ``last.npz`` (params, optimiser state, counters)
that ``resume=True`` continues from (the replay restarts empty, as in lab.agent's `fit`).

Out dir: ``metrics.jsonl``, ``curve.png``, ``last.npz``, ``agent.ckpt`` (params only, the
format of the shipped checkpoints).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import numpy as np
from tqdm.auto import tqdm

from lab.agent import (
    CheckpointError,
    Episode,
    Learner,
    ReplayBuffer,
    TrainControl,
    TrainState,
)
from lab.nts.checkpoints import load_nts, save_nts
from lab.nts.config import NTSConfig, make_config
from lab.nts.loss import make_nts_loss
from lab.nts.model import build_model, init_params, train_config
from lab.nts.preprocess import preprocess
from lab.nts.targets import SlamTargets

MAX_UPDATES_PER_DECISION = 4  # catch-up pace once the first episode is in the replay
LOG_EVERY_UPDATES = 20
DECISIONS_PER_EPISODE = 45  # typical on the train split (decisions end early at the goal)


def _temperature(progress: float) -> float:
    """Acting temperature (gumbel noise scale) over the run: 1 -> 0.5 -> 0.25."""
    return 1.0 if progress < 0.5 else (0.5 if progress < 0.75 else 0.25)


class _EpisodeBuilder:
    def __init__(self) -> None:
        self.obs, self.actions, self.rewards, self.policies = [], [], [], []
        self.values, self.legal, self.maps, self.poses, self.sides = [], [], [], [], []

    def add_state(self, x: np.ndarray, targets: tuple[np.ndarray, np.ndarray], side: float):
        self.obs.append(x)
        self.maps.append(targets[0])
        self.poses.append(targets[1])
        self.sides.append(np.float32(side))

    def episode(self, bootstrap: float) -> Episode:
        return Episode(
            obs=np.stack(self.obs), actions=np.asarray(self.actions, np.int32),
            rewards=np.asarray(self.rewards, np.float32),
            policies=np.asarray(self.policies, np.float32),
            values=np.asarray(self.values + [bootstrap], np.float32),
            legal=np.asarray(self.legal, bool),
            extras={"map": np.stack(self.maps), "pose": np.stack(self.poses),
                    "side": np.asarray(self.sides, np.float32)},
            terminated=False, truncated=True)


def _scalars(metrics: dict) -> dict:
    return {k: float(v) for k, v in metrics.items() if np.ndim(v) == 0}


def plot_curve(records: list[dict], path: Path) -> None:
    """Coverage per training episode and the loss terms per update, one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = [r for r in records if r.get("kind") == "episode"]
    ups = [r for r in records if r.get("kind") == "update"]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    if eps:
        x = [r["episode"] for r in eps]
        axes[0].plot(x, [r["coverage_ratio"] for r in eps], "o-", label="coverage ratio")
        axes[0].set_ylim(0, 1.02)
    axes[0].set_xlabel("training episode")
    axes[0].set_title("coverage at episode end")
    if ups:
        x = [r["updates"] for r in ups]
        for key in ("loss", "value_loss", "reward_loss", "policy_loss", "map_loss", "pose_loss"):
            axes[1].plot(x, [r.get(key, np.nan) for r in ups], label=key)
        axes[1].set_yscale("log")
        axes[1].legend(fontsize=7)
        for key in ("map_iou", "map_iou_obstacle", "map_iou_explored"):
            axes[2].plot(x, [r.get(key, np.nan) for r in ups], label=key)
        ax2 = axes[2].twinx()
        ax2.plot(x, [r.get("pose_error_m", np.nan) for r in ups], "k:", label="pose error (m)")
        ax2.set_ylabel("pose error (m)")
        axes[2].legend(fontsize=7, loc="lower right")
    axes[1].set_xlabel("update")
    axes[1].set_title("NTS loss terms")
    axes[2].set_xlabel("update")
    axes[2].set_title("SLAM head: map IoU, pose error")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)


def train(
    config: str | dict | NTSConfig = "small",
    out_dir: str | Path = "runs/nts",
    control: TrainControl | None = None,
    on_metrics: Callable[[dict], None] | None = None,
    on_params: Callable[[Any], None] | None = None,
    resume: bool = False,
    goals: int | None = None,
    episodes: int | None = None,
    progress: bool = False,
    max_minutes: float | None = None,
    scenes: Any = "train",
    max_steps: int = 1000,
) -> dict:
    """Train an NTS agent; blocking. Returns a summary dict (also the last JSON record).

    config: a preset name ("small" | "paper"), a dict {"name": preset, **overrides} or an
      NTSConfig; ``goals``/``episodes``/``max_minutes`` override it.
    control: pause/resume/stop from another thread (checked before every decision).
    on_metrics(record): every JSON record; on_params(params): after each round of updates.
    resume: continue from ``out_dir/last.npz`` (ConfigError/CheckpointError if unusable).
    scenes, max_steps: the env's (tests use short episodes; training uses the train split).
    """
    from lab.env import ExplorationEnv  # the env is heavy; only training needs it

    cfg = make_config(config, goals=goals, episodes=episodes, max_minutes=max_minutes)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    control = control or TrainControl()
    model = build_model(cfg)
    est_updates = int(cfg.replay_ratio * cfg.episodes * DECISIONS_PER_EPISODE) + 1  # lr schedule
    tcfg = train_config(cfg, total_updates=est_updates)
    learner = Learner(model, tcfg, loss_fn=make_nts_loss(model, cfg, tcfg))
    state = learner.init_from_params(init_params(model, cfg, cfg.seed))
    counters = {"episodes": 0, "decisions": 0, "updates": 0, "elapsed_s": 0.0}
    records: list[dict] = []
    metrics_path = out / "metrics.jsonl"
    if resume:
        last = out / "last.npz"
        saved_cfg, params, opt_state, saved = load_nts(last, opt_state_template=state.opt_state)
        # the budget (episodes, minutes) may grow on resume; everything else must match
        if dataclasses.replace(saved_cfg, episodes=cfg.episodes, max_minutes=cfg.max_minutes) != cfg:
            raise CheckpointError(f"{last} was trained with another config ({saved_cfg.name}, "
                                  f"G={saved_cfg.goals}); resume with the same settings")
        state = TrainState(jax.device_put(params), jax.device_put(opt_state),
                           jax.numpy.asarray(int(saved.get("updates", 0)), jax.numpy.int32))
        counters.update({k: saved[k] for k in counters if k in saved})
        if metrics_path.exists():
            records = [json.loads(line) for line in metrics_path.read_text().splitlines() if line]
    else:
        metrics_path.write_text("")
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1))

    buffer = ReplayBuffer(cfg.num_actions, cfg.unroll_steps, cfg.td_steps, cfg.discount,
                          capacity=200_000, seed=cfg.seed + counters["episodes"])
    env = ExplorationEnv(scenes, goals=cfg.goals, frame_size=cfg.frame_size, max_steps=max_steps)
    targets = SlamTargets(cfg.map_size)
    rng = jax.random.PRNGKey(cfg.seed + 7919 * counters["episodes"])
    t_start = time.perf_counter() - float(counters["elapsed_s"])
    budget_s = 60.0 * cfg.max_minutes
    run_decisions = 0  # this session's decisions (the replay restarts on resume)
    run_updates = 0
    update_metrics: list[dict] = []
    bar = tqdm(total=cfg.episodes, initial=counters["episodes"], disable=not progress,
               desc=f"train nts-{cfg.goals}", unit="ep")

    def log(record: dict) -> None:
        records.append(record)
        with open(metrics_path, "a") as f:
            f.write(json.dumps(record) + "\n")
        control.report(metrics=record)
        if on_metrics is not None:
            on_metrics(record)

    def do_updates(n: int) -> None:
        nonlocal state, run_updates
        for _ in range(n):
            batch = buffer.sample(cfg.batch_size)
            state, m = learner.update(state, batch._replace(index=None))
            prios = m.pop("priorities", None)
            if prios is not None:
                buffer.update_priorities(batch.index, np.asarray(prios))
            counters["updates"] += 1
            run_updates += 1
            update_metrics.append(_scalars(m))
            if counters["updates"] % LOG_EVERY_UPDATES == 0:
                recent = update_metrics[-LOG_EVERY_UPDATES:]
                mean = {k: float(np.mean([r[k] for r in recent])) for k in recent[0]}
                log({"kind": "update", "episode": counters["episodes"],
                     "updates": counters["updates"], "decisions": counters["decisions"],
                     "time_s": time.perf_counter() - t_start, **mean})
        if n and on_params is not None:
            on_params(state.params)

    stopped = False
    control.report(state="running", progress=counters["episodes"] / cfg.episodes,
                   env_steps=counters["decisions"], updates=counters["updates"])
    try:
        while counters["episodes"] < cfg.episodes and not stopped:
            if time.perf_counter() - t_start > budget_s:
                break
            ep_index = counters["episodes"]
            obs, info = env.reset(seed=cfg.seed * 100_003 + ep_index)
            side = float(info["map_frame"][2])
            builder = _EpisodeBuilder()
            temperature = _temperature(ep_index / cfg.episodes)
            ep_updates_start = len(update_metrics)
            while True:
                control.wait_if_paused()
                while control.paused:
                    control.wait_if_paused(timeout=0.5)
                if control.stopped:
                    stopped = True
                    break
                x = preprocess(obs, info, cfg)
                builder.add_state(x, targets(info, info["grid_origin"], info["resolution"]), side)
                legal = np.asarray(info["valid_goals"], bool)
                if not legal.any():
                    legal = np.ones_like(legal)
                rng, key = jax.random.split(rng)
                plan = model.plan(state.params, key, x[None], ~legal[None],
                                  temperature=temperature)
                action = int(np.asarray(plan.action)[0])
                obs, reward, terminated, truncated, info = env.step(action)
                builder.actions.append(action)
                builder.rewards.append(float(reward) * cfg.reward_scale)
                builder.policies.append(np.asarray(plan.weights)[0])
                builder.values.append(float(np.asarray(plan.value)[0]))
                builder.legal.append(legal)
                counters["decisions"] += 1
                run_decisions += 1
                if buffer.num_episodes:
                    owed = int(cfg.replay_ratio * max(0, run_decisions - cfg.warmup_decisions))
                    do_updates(min(max(owed - run_updates, 0), MAX_UPDATES_PER_DECISION))
                if terminated or truncated:
                    break
            if stopped:
                break
            x = preprocess(obs, info, cfg)
            builder.add_state(x, targets(info, info["grid_origin"], info["resolution"]), side)
            bootstrap = float(np.asarray(model.value(state.params, x[None]))[0])
            buffer.add(builder.episode(bootstrap))
            counters["episodes"] += 1
            counters["elapsed_s"] = time.perf_counter() - t_start
            ep_metrics = update_metrics[ep_updates_start:]
            mean = ({k: float(np.mean([r[k] for r in ep_metrics])) for k in ep_metrics[0]}
                    if ep_metrics else {})
            log({"kind": "episode", "episode": counters["episodes"], "scene": info["scene_name"],
                 "coverage_ratio": float(info["coverage_ratio"]),
                 "coverage_m2": float(info["coverage_m2"]), "decisions": counters["decisions"],
                 "updates": counters["updates"], "time_s": counters["elapsed_s"],
                 "temperature": temperature, **mean})
            save_nts(out / "last.npz", state.params, cfg, state.opt_state, dict(counters))
            save_nts(out / "agent.ckpt", state.params, cfg, counters=dict(counters))
            plot_curve(records, out / "curve.png")
            bar.update(1)
            bar.set_postfix(cov=f"{info['coverage_ratio']:.3f}", upd=counters["updates"])
            control.report(progress=counters["episodes"] / cfg.episodes,
                           env_steps=counters["decisions"], updates=counters["updates"])
        if stopped:  # keep what was learnt; the cut episode is not counted
            counters["elapsed_s"] = time.perf_counter() - t_start
            save_nts(out / "last.npz", state.params, cfg, state.opt_state, dict(counters))
            save_nts(out / "agent.ckpt", state.params, cfg, counters=dict(counters))
    finally:
        bar.close()
        env.close()
        control.report(state="stopped" if stopped else "finished")
    counters["elapsed_s"] = time.perf_counter() - t_start
    eps = [r for r in records if r.get("kind") == "episode"]
    summary = {"config": cfg.name, "goals": cfg.goals, "out_dir": str(out), **counters,
               "stopped": stopped, "final_coverage_ratio": eps[-1]["coverage_ratio"] if eps else None,
               "mean_last5_coverage_ratio": (float(np.mean([r["coverage_ratio"] for r in eps[-5:]]))
                                             if eps else None)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary
