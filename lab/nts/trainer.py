"""`train`: NTS on the `train` split, as a client of lab.agent's loop (`lab.agent.loop.Loop`).

NTS supplies what is NTS-specific and nothing else:
  the observation function (`NTSInputs`: env observation + info -> the network input, reward
  x reward_scale), the SLAM targets (`SlamTargetsFn`: info -> map, pose, frame side), the
  goal mask (`goal_mask`: reachable goal cells), the NTS loss, and per-episode hooks
  (`NTSHooks`: a JSON record with coverage and every loss term, the learning-curve PNG,
  ``last.npz`` and ``agent.ckpt``). Acting (N envs, one batched search per round), the replay,
  the updates, the pause gate, the temperature schedule and the update records are
  lab.agent's.

Out dir: ``metrics.jsonl``, ``curve.png``, ``last.npz`` (params, optimiser state, counters;
``resume=True`` continues from it, the replay restarts empty), ``agent.ckpt`` (params only,
the format of the shipped checkpoints), ``config.json``, ``summary.json``; with a warm start
also ``warm_start.ckpt`` (params after the updates on the demonstrations); ``tb/``: every
record as TensorBoard scalars (`lab.agent.tensorboard`; "episode/..." at the episode number,
"update/..." at the update count, "warm_start/..." at its updates) and the predicted map
against the truth every `MAP_IMAGE_EVERY` episodes (`lab.nts.map_images`).
"""

from __future__ import annotations

import dataclasses
import functools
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
    Learner,
    ReplayBuffer,
    TrainControl,
    TrainState,
)
from lab.agent.actor import Actor, EnvList, EpisodeEnd, LocalActing
from lab.agent.loop import Counters, Loop, LoopHooks
from lab.agent.tensorboard import TensorBoardLog
from lab.nts.checkpoints import check_params, load_nts, save_nts
from lab.nts.config import ConfigError, NTSConfig, make_config
from lab.nts.demos import demo_episodes
from lab.nts.envs import NTSInputs, SlamTargetsFn, goal_mask, make_env
from lab.nts.loss import make_nts_loss
from lab.nts.map_images import MAP_IMAGE_EVERY, MapImages
from lab.nts.model import build_model, init_params, train_config

MAX_UPDATES_PER_DECISION = 4  # catch-up pace once the first episodes are in the replay
LOG_EVERY_UPDATES = 20
DECISIONS_PER_EPISODE = 45  # typical on the train split (decisions end early at the goal)
REPLAY_CAPACITY = 200_000  # decisions
TEMPERATURE_SCHEDULE = ((0.0, 1.0), (0.5, 0.5), (0.75, 0.25))  # over the episode budget
PLOT_EVERY_S = 20.0  # the curve PNG costs ~1 s to draw: at most this often (and at the end)
# record kind -> the field TensorBoard plots it against (`lab.agent.tensorboard`)
TB_STEPS = {"episode": "episode", "update": "updates", "warm_start": "steps"}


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
        for key in ("obstacle_iou", "explored_iou"):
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


class NTSHooks(LoopHooks):
    """The episode/wall-time budget and the per-episode record, checkpoints, curve and map
    image (images(loop, episode), e.g. `MapImages`)."""

    def __init__(self, cfg: NTSConfig, out: Path, log: Callable[[dict], None],
                 records: list[dict], bar, budget_s: float,
                 images: Callable[[Loop, int], None] | None = None):
        self.cfg, self.out, self.log, self.records, self.bar = cfg, out, log, records, bar
        self.budget_s, self.images = budget_s, images
        self._ended = 0  # episodes ended this round (checkpoint + plot once per round)
        self._plotted = -np.inf
        self.last_info: dict | None = None

    def counters(self, loop: Loop) -> dict:
        c = loop.counters
        return {"episodes": c.episodes, "decisions": c.decisions, "updates": c.updates,
                "elapsed_s": loop.elapsed_s}

    def done(self, loop: Loop) -> bool:
        return loop.counters.episodes >= self.cfg.episodes or loop.elapsed_s > self.budget_s

    def progress(self, loop: Loop) -> float:
        return loop.counters.episodes / self.cfg.episodes

    def on_episode(self, loop: Loop, end: EpisodeEnd, metrics: dict) -> None:
        c, info = loop.counters, end.info
        self.last_info = info
        self.log({"kind": "episode", "episode": c.episodes, "scene": info["scene_name"],
                  "coverage_ratio": float(info["coverage_ratio"]),
                  "coverage_m2": float(info["coverage_m2"]), "tree_depth": end.tree_depth,
                  "decisions": c.decisions,
                  "updates": c.updates, "time_s": loop.elapsed_s,
                  "temperature": loop.temperature, **metrics})
        if self.images is not None:
            self.images(loop, c.episodes)
        self.bar.update(1)
        self.bar.set_postfix(cov=f"{info['coverage_ratio']:.3f}", upd=c.updates)
        self._ended += 1

    def on_round(self, loop: Loop) -> bool:
        if self._ended:
            self._ended = 0
            self.save(loop)
            if time.perf_counter() - self._plotted >= PLOT_EVERY_S:
                self.plot()
        return False

    def plot(self) -> None:
        plot_curve(self.records, self.out / "curve.png")
        self._plotted = time.perf_counter()

    def save(self, loop: Loop) -> None:
        counters = self.counters(loop)
        save_nts(self.out / "last.npz", loop.state.params, self.cfg, loop.state.opt_state,
                 counters)
        save_nts(self.out / "agent.ckpt", loop.state.params, self.cfg, counters=counters)


def _make_envs(cfg: NTSConfig, n: int, scenes: Any, max_steps: int) -> EnvList:
    """The self-play envs: `make_env` with the NTS observation function."""
    return EnvList([NTSInputs(make_env(cfg, scenes, max_steps), cfg) for _ in range(n)])


# NTSConfig fields that reach the learner through its schedule argument or not at all:
# runs that differ only in these update through the same compiled programs.
_RUN_FIELDS = frozenset({"episodes", "max_minutes", "num_envs", "overlap_acting", "replay_ratio",
                         "warmup_decisions", "warm_start_steps", "warm_start_episodes",
                         "learning_rate", "warmup_updates"})
_SHARED: dict[tuple, Learner] = {}  # one entry: a learner is the program, not the weights


def shared_learner(cfg: NTSConfig) -> Learner:
    """The learner for `cfg`, its compiled programs kept for the next run in this process
    whose settings differ at most in `_RUN_FIELDS` (the budget, the pace, the schedule).

    Its jitted updates hold the compiled programs (a minute of XLA on a small CPU, seconds
    to load from the persistent cache), so the page's Train, stopped and started again,
    updates at once."""
    est = int(cfg.replay_ratio * cfg.episodes * DECISIONS_PER_EPISODE) + 1  # lr schedule
    est += cfg.warm_start_steps
    tcfg = train_config(cfg, total_updates=est)
    key = tuple((f.name, getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
                if f.name not in _RUN_FIELDS)
    learner = _SHARED.get(key)
    if learner is None:
        model = build_model(cfg)
        learner = Learner(model, tcfg, loss_fn=make_nts_loss(model, cfg, tcfg))
        _SHARED.clear()
        _SHARED[key] = learner
    return learner.with_schedule(tcfg)


def make_loop(cfg: NTSConfig, out: Path, *, control: TrainControl, log: Callable[[dict], None],
              records: list[dict], on_params: Callable | None = None, resume: bool = False,
              scenes: Any = "train", max_steps: int = 1000, progress: bool = False,
              learner: Learner | None = None, actors: int = 1,
              ray_address: str | None = None, tb: TensorBoardLog | None = None,
              map_image_every: int = MAP_IMAGE_EVERY,
              params: Any = None) -> tuple[Loop, NTSHooks]:
    """The NTS training loop, ready to `run()` (the caller closes ``loop.acting``).

    actors >= 2 or a ray_address: self-play on Ray (`lab.agent.ray_acting`), `actors`
    processes of n envs each; else in this thread. tb: where the map images go, every
    `map_image_every` episodes (None or 0: none). params: the parameters to start from
    (cfg's model; CheckpointError otherwise), with a fresh optimiser; None: fresh ones."""
    learner = learner or shared_learner(cfg)
    model, tcfg = learner.model, learner.config
    if params is None:
        params = init_params(model, cfg, cfg.seed)
    else:
        check_params(params, cfg, "the parameters to start from")
        params = jax.device_put(params)
    state = learner.init_from_params(params)
    saved: dict = {"episodes": 0, "decisions": 0, "updates": 0, "elapsed_s": 0.0}
    if resume:
        last = out / "last.npz"
        saved_cfg, params, opt_state, ckpt = load_nts(last, opt_state_template=state.opt_state)
        # the budget (episodes, minutes) and the pace (num_envs) may change; nothing else
        same = dataclasses.replace(saved_cfg, episodes=cfg.episodes, max_minutes=cfg.max_minutes,
                                   num_envs=cfg.num_envs)
        if same != cfg:
            raise CheckpointError(f"{last} was trained with another config ({saved_cfg.name}, "
                                  f"G={saved_cfg.goals}); resume with the same settings")
        state = TrainState(jax.device_put(params), jax.device_put(opt_state),
                           jax.numpy.asarray(int(ckpt.get("updates", 0)), jax.numpy.int32))
        saved.update({k: ckpt[k] for k in saved if k in ckpt})
    counters = Counters(saved["decisions"], saved["updates"], saved["episodes"])
    n = max(1, min(cfg.num_envs, cfg.episodes - counters.episodes))
    seed = cfg.seed * 100_003 + counters.episodes
    if actors > 1 or ray_address is not None:
        from lab.agent.ray_acting import ActorRecipe, RayActing

        envs_fn = functools.partial(_make_envs, cfg, scenes=scenes, max_steps=max_steps)
        acting: Any = RayActing(ActorRecipe(model, envs_fn, seed=seed,
                                            targets_fn=SlamTargetsFn(cfg), mask_fn=goal_mask),
                                actors, n, address=ray_address)
    else:
        acting = LocalActing(Actor(model, _make_envs(cfg, n, scenes, max_steps), seed=seed,
                                   targets_fn=SlamTargetsFn(cfg), mask_fn=goal_mask),
                             overlap=cfg.overlap_acting)
    replay = ReplayBuffer(cfg.num_actions, cfg.unroll_steps, cfg.td_steps, cfg.discount,
                          capacity=REPLAY_CAPACITY, seed=cfg.seed + counters.episodes)
    bar = tqdm(total=cfg.episodes, initial=counters.episodes, disable=not progress,
               desc=f"train nts{cfg.goals}", unit="ep")
    images = MapImages(model, tb, map_image_every) if tb is not None and map_image_every else None
    hooks = NTSHooks(cfg, out, log, records, bar, 60.0 * cfg.max_minutes, images)
    loop = Loop(acting, learner, replay, state, loop_config(cfg, tcfg, acting.num_envs), hooks,
                control=control, counters=counters, log=log, on_params=on_params,
                rng=jax.random.PRNGKey(cfg.seed + 7919 * counters.episodes),
                t_offset=float(saved["elapsed_s"]))
    if cfg.warm_start_steps > 0 and not resume:  # after the loop is built: it uses the replay
        _demo_start(loop, cfg, out, scenes, max_steps, log)
    return loop, hooks


def _demo_start(loop: Loop, cfg: NTSConfig, out: Path, scenes: Any, max_steps: int,
                log: Callable[[dict], None]) -> None:
    """Demonstrations into the replay, then warm_start_steps updates on them (`Loop.pretrain`,
    inside the run's wall budget and its update records); one "warm_start" record and
    ``warm_start.ckpt`` (the parameters before self-play, to compare against the end)."""
    t0 = time.perf_counter()
    eps = demo_episodes(cfg, scenes, episodes=cfg.warm_start_episodes, seed=cfg.seed,
                        max_steps=max_steps)
    collect_s = time.perf_counter() - t0
    done = loop.pretrain(eps, cfg.warm_start_steps)
    save_nts(out / "warm_start.ckpt", loop.state.params, cfg, counters={"updates": done})
    log({"kind": "warm_start", "episodes": len(eps),
         "decisions": int(sum(e.length for e in eps)), "steps": done,
         "collect_s": collect_s, "wall_s": time.perf_counter() - t0, **loop.latest_metrics()})


def loop_config(cfg: NTSConfig, tcfg, num_envs: int):
    """The loop settings: updates per decision, warm-up, U = the updates one round owes."""
    per_round = max(1, int(round(cfg.replay_ratio * num_envs)))
    return dataclasses.replace(
        tcfg, replay_ratio=cfg.replay_ratio, warmup_env_steps=cfg.warmup_decisions,
        updates_per_call=per_round, max_updates_per_decision=MAX_UPDATES_PER_DECISION,
        log_every_updates=LOG_EVERY_UPDATES, num_envs=num_envs,
        temperature_schedule=TEMPERATURE_SCHEDULE)


class RunLog:
    """log(record): into `records`, metrics.jsonl (emptied unless resuming, whose records
    are read back for the curve), TensorBoard (``tb/``, `TB_STEPS`), the control and
    on_metrics."""

    def __init__(self, out: Path, control: TrainControl,
                 on_metrics: Callable[[dict], None] | None, resume: bool):
        self.path, self.control, self.on_metrics = out / "metrics.jsonl", control, on_metrics
        self.records: list[dict] = []
        if resume and self.path.exists():
            self.records = [json.loads(x) for x in self.path.read_text().splitlines() if x]
        elif not resume:
            self.path.write_text("")
        self.tb = TensorBoardLog(out / "tb", steps=TB_STEPS)

    def __call__(self, record: dict) -> None:
        self.records.append(record)
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")
        self.tb(record)
        self.control.report(metrics=record)
        if self.on_metrics is not None:
            self.on_metrics(record)


def check_interval(map_image_every: Any) -> None:
    """ConfigError unless the map image interval is an integer >= 0."""
    if isinstance(map_image_every, bool) or not isinstance(map_image_every, int) \
            or map_image_every < 0:
        raise ConfigError(f"map_image_every must be an integer >= 0, got {map_image_every!r}")


def _run(loop: Loop, hooks: NTSHooks, control: TrainControl) -> None:
    """Run the loop to its end; a stopped run keeps what it learnt."""
    try:
        loop.run()
        if loop.stopped:  # keep what was learnt; the cut episodes are not counted
            hooks.save(loop)
        hooks.plot()
    finally:
        hooks.bar.close()
        loop.acting.close()
        control.report(state="stopped" if loop.stopped else "finished")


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
    num_envs: int | None = None,
    actors: int = 1,
    ray_address: str | None = None,
    map_image_every: int = MAP_IMAGE_EVERY,
    params: Any = None,
) -> dict:
    """Train an NTS agent; blocking. Returns a summary dict (also written to summary.json).

    config: a preset name ("small" | "paper"), a dict {"name": preset, **overrides} or an
      NTSConfig; ``goals``/``episodes``/``max_minutes``/``num_envs`` override it.
    control: pause/resume/stop from another thread (checked before every decision round).
    on_metrics(record): every JSON record (the first "update" record comes with the first
      update); on_params(params): a host copy of the parameters after each round of updates.
    resume: continue from ``out_dir/last.npz`` (ConfigError/CheckpointError if unusable).
    scenes, max_steps: the env's (tests use short episodes; training uses the train split).
    actors, ray_address: self-play on Ray (`make_loop`); same records, checkpoints, control.
    map_image_every: episodes between two map images in ``out_dir/tb`` (0: none); every
      record also goes there as TensorBoard scalars (resumed runs add to it).
    params: start from these parameters (e.g. a checkpoint's, `load_nts`) with a fresh
      optimiser and schedule, instead of fresh ones (the warm start still runs unless
      ``warm_start_steps`` is 0).
    """
    check_interval(map_image_every)
    cfg = make_config(config, goals=goals, episodes=episodes, max_minutes=max_minutes,
                      num_envs=num_envs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    control = control or TrainControl()
    log = RunLog(out, control, on_metrics, resume)
    records = log.records
    try:
        loop, hooks = make_loop(cfg, out, control=control, log=log, records=records,
                                on_params=on_params, resume=resume, scenes=scenes,
                                max_steps=max_steps, progress=progress, actors=actors,
                                ray_address=ray_address, tb=log.tb,
                                map_image_every=map_image_every, params=params)
        (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1))
        _run(loop, hooks, control)
    finally:
        log.tb.close()
    counters = hooks.counters(loop)
    eps = [r for r in records if r.get("kind") == "episode"]
    summary = {"config": cfg.name, "goals": cfg.goals, "out_dir": str(out), **counters,
               "stopped": loop.stopped,
               "final_coverage_ratio": eps[-1]["coverage_ratio"] if eps else None,
               "mean_last5_coverage_ratio": (float(np.mean([r["coverage_ratio"] for r in eps[-5:]]))
                                             if eps else None),
               "pace": pace(loop.stats.snapshot(), learner_batch=cfg.batch_size)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def pace(stats: dict, learner_batch: int) -> dict:
    """Rates and time shares from a `LoopStats.snapshot()` (or the difference of two)."""
    wall = max(stats["wall_s"], 1e-9)
    minutes = wall / 60.0
    return {
        "wall_s": round(wall, 2),
        "decisions_per_min": stats["decisions"] / minutes,
        "updates_per_min": stats["updates"] / minutes,
        "samples_per_min": stats["updates"] * learner_batch / minutes,
        "acting_share": stats["acting_s"] / wall,
        "learning_share": stats["learning_s"] / wall,
        "waiting_share": stats["waiting_s"] / wall,
    }
