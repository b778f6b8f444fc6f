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
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from lab.baselines.ans.checkpoint import ANSCheckpointError, load_ans, save_ans
from lab.baselines.ans.config import ANSConfig
from lab.baselines.ans.features import ANSInputs
from lab.baselines.ans.network import init_params, make_network
from lab.baselines.ans.ppo import advantages, make_act, make_optimizer, make_update

SAVE_EVERY = 5  # updates between checkpoint writes (and always at the end)
# what may differ between a run and its --resume: the budget
BUDGET_FIELDS = ("episodes", "max_minutes")


def make_envs(cfg: ANSConfig) -> gym.vector.VectorEnv:
    """``cfg.num_envs`` ANS-input envs on ``cfg.scenes`` in one process."""
    from lab.env import ExplorationEnv

    def one():
        return ANSInputs(ExplorationEnv(cfg.scenes, goals=cfg.goals, max_steps=cfg.max_steps),
                         cfg.size, cfg.window)

    return gym.vector.SyncVectorEnv([one] * cfg.num_envs,
                                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


class _Log:
    """Records into metrics.jsonl (emptied unless resuming) and a list."""

    def __init__(self, path: Path, resume: bool):
        self.path = path
        if not resume or not path.exists():
            path.write_text("")
        self.records: list[dict] = []

    def __call__(self, record: dict) -> None:
        self.records.append(record)
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")


def _finished(info: dict, done: np.ndarray) -> list[tuple[int, dict]]:
    """(env index, final info) of each env whose episode ended at this step."""
    final = info.get("final_info", {})
    out = []
    for i in np.flatnonzero(done):
        out.append((int(i), {k: (v[i].item() if hasattr(v[i], "item") else v[i])
                             for k, v in final.items() if not k.startswith("_")}))
    return out


def train(cfg: ANSConfig, out: str | Path, resume: bool = False, progress: bool = False
          ) -> dict[str, Any]:
    """Train until ``cfg.episodes`` episodes have finished or ``cfg.max_minutes`` have passed
    (the update in progress completes); returns the summary written to summary.json.

    Raises:
      ANSCheckpointError when ``resume`` finds no usable ``out/last.npz`` or one trained
      with other settings than the budget.
    """
    from tqdm.auto import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    net = make_network(cfg)
    optimizer = make_optimizer(cfg)
    params = init_params(cfg, jax.random.PRNGKey(cfg.seed))
    opt_state = optimizer.init(params)
    counters = {"updates": 0, "episodes": 0, "decisions": 0, "elapsed_s": 0.0}
    if resume:
        last = out / "last.npz"
        saved_cfg, params, opt_state, saved = load_ans(last, opt_state_template=opt_state)
        budget = {k: getattr(cfg, k) for k in BUDGET_FIELDS}
        if dataclasses.replace(saved_cfg, **budget) != cfg:
            raise ANSCheckpointError(f"{last} was trained with other settings; resume with "
                                     "the same ones (only --episodes and --max-minutes change)")
        counters.update({k: type(counters[k])(saved[k]) for k in counters if k in saved})
    (out / "config.json").write_text(json.dumps(cfg.to_dict(), indent=1) + "\n")
    log = _Log(out / "metrics.jsonl", resume)
    act = make_act(net)
    update = make_update(cfg, net, optimizer)
    key = jax.random.fold_in(jax.random.PRNGKey(cfg.seed), counters["updates"])

    envs = make_envs(cfg)
    N, T = cfg.num_envs, cfg.rollout
    obs, _ = envs.reset(seed=cfg.seed * 100_003 + counters["updates"] * N)
    t0 = time.perf_counter() - counters["elapsed_s"]
    budget_s = 60.0 * cfg.max_minutes
    bar = tqdm(total=cfg.episodes, initial=counters["episodes"], disable=not progress,
               desc=f"train ans{cfg.goals}", unit="ep")
    recent: list[float] = []
    try:
        while counters["episodes"] < cfg.episodes and time.perf_counter() - t0 < budget_s:
            t_roll = time.perf_counter()
            buf = {k: [] for k in ("maps", "mask", "action", "logp", "value", "reward", "done")}
            for _ in range(T):
                key, k_act = jax.random.split(key)
                mask = obs["mask"].astype(bool)
                action, logp, value = act(params, obs["maps"], mask, k_act, False)
                action = np.asarray(action)
                nxt, reward, term, trunc, info = envs.step(action)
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
            key, k_act, k_upd = jax.random.split(key, 3)
            _, _, last_value = act(params, obs["maps"], obs["mask"].astype(bool), k_act, False)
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
            if counters["updates"] % SAVE_EVERY == 0:
                _save(out, params, opt_state, cfg, counters)
    finally:
        bar.close()
        envs.close()
    counters["elapsed_s"] = time.perf_counter() - t0
    _save(out, params, opt_state, cfg, counters)
    episodes = [r for r in log.records if r["kind"] == "episode"]
    summary = {"agent": "ans", "updates": counters["updates"],
               "episodes": counters["episodes"], "decisions": counters["decisions"],
               "wall_s": round(counters["elapsed_s"], 1),
               "last20_coverage_ratio": (round(float(np.mean([e["coverage_ratio"]
                                                              for e in episodes[-20:]])), 4)
                                         if episodes else None),
               "checkpoint": str(out / "ans.ckpt"), "config": cfg.to_dict()}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def _save(out: Path, params: Any, opt_state: Any, cfg: ANSConfig, counters: dict) -> None:
    save_ans(out / "last.npz", params, cfg, opt_state, counters)
    save_ans(out / "ans.ckpt", params, cfg, counters=counters)
