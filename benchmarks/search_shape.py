"""Search shape of the shipped NTS agent: tree depth and search time per search setting.

For every setting ``policy:considered:simulations`` (``considered`` is ignored by muzero) and
seed s, the shipped checkpoint acts greedily with that search for one 1000-step episode on
``val-s`` (seed s). Per decision it records the depth of the tree (`lab.agent.tree_depth`)
and the wall time of `act`. Then every setting's jitted greedy `plan` is timed on the same
observation (the last decision of the first seed's episode) at batch 1 and batch 8 (the
observation 8 times), round-robin over the settings so that a shared machine's load
fluctuations hit them all alike; the tables give the median over the rounds.

    nice -n 5 .venv/bin/python benchmarks/search_shape.py --json benchmarks/search_shape.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import jax
import numpy as np

from lab.agent import tree_depth
from lab.env.exploration import ExplorationEnv
from lab.nts.agent import NTSAgent
from lab.nts.checkpoints import load_nts, shipped_checkpoint
from lab.nts.config import make_config
from lab.nts.preprocess import preprocess
from lab.scenes import split_scene

DEFAULT_SETTINGS = (
    "gumbel:16:16",
    "gumbel:16:30",
    "gumbel:8:30",
    "gumbel:4:30",
    "gumbel:4:50",
    "muzero:0:30",
)


def parse_setting(text: str) -> dict:
    """``"gumbel:4:30"`` -> {"policy": "gumbel", "max_considered": 4, "num_simulations": 30}."""
    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"setting {text!r} is not policy:considered:simulations")
    policy, considered, sims = parts
    out = {"policy": policy, "num_simulations": int(sims)}
    if policy == "gumbel":
        out["max_considered"] = int(considered)
    return out


def _plan_ms(agent: NTSAgent, x: np.ndarray, valid: np.ndarray, batch: int, seed: int) -> float:
    """ms of one jitted greedy `plan` on ``batch`` copies of ``x [S, S, C]``."""
    xb = np.repeat(x[None], batch, axis=0)
    invalid = np.repeat(~valid[None], batch, axis=0)
    t0 = time.perf_counter()
    jax.block_until_ready(agent._model.plan(agent.params, jax.random.PRNGKey(seed), xb, invalid,
                                            temperature=0.0, dirichlet_fraction=0.0).action)
    return 1000 * (time.perf_counter() - t0)


def time_settings(agents: dict[str, NTSAgent], x: np.ndarray, valid: np.ndarray,
                  rounds: int) -> dict[str, dict[str, float]]:
    """Round-robin timing: name -> {"plan_ms_b1", "plan_ms_b8"} (medians over ``rounds``)."""
    times: dict[str, dict[int, list]] = {name: {1: [], 8: []} for name in agents}
    for name, agent in agents.items():  # compile
        for batch in (1, 8):
            _plan_ms(agent, x, valid, batch, 0)
    for r in range(rounds):
        for name, agent in agents.items():
            for batch in (1, 8):
                times[name][batch].append(_plan_ms(agent, x, valid, batch, r))
    return {name: {f"plan_ms_b{b}": round(float(np.median(t[b])), 2) for b in (1, 8)}
            for name, t in times.items()}


def run(setting: dict, seed: int, checkpoint: Path, max_steps: int) -> tuple[dict, tuple]:
    """One episode -> (its record, (agent, last network input, last valid goals))."""
    cfg, params, _, _ = load_nts(checkpoint)
    cfg = make_config(cfg, **setting)
    agent = NTSAgent(cfg, params, temperature=0.0, seed=seed)
    env = ExplorationEnv(scenes=split_scene("val", seed), goals=cfg.goals, max_steps=max_steps,
                         **agent.env_kwargs)
    obs, info = env.reset(seed=seed)
    agent.reset(obs, info, seed=seed)
    depths, act_ms = [], []
    while True:
        t0 = time.perf_counter()
        decision = agent.act(obs, info)
        act_ms.append(1000 * (time.perf_counter() - t0))
        depths.append(tree_depth(agent._tree, 0))
        last_obs, last_info = obs, info
        obs, _, terminated, truncated, info = env.step(decision.action)
        if terminated or truncated:
            break
    env.close()
    x = preprocess(last_obs, last_info, cfg)
    valid = np.asarray(last_info["valid_goals"], bool)
    return {
        "setting": setting,
        "seed": seed,
        "scene": f"val-{seed}",
        "decisions": len(depths),
        "median_depth": float(np.median(depths)),
        "max_depth": int(max(depths)),
        "depths": depths,
        "coverage_ratio": round(float(info["coverage_ratio"]), 4),
        "act_ms_p50": round(float(np.median(act_ms[1:])), 2),  # the first act compiles
    }, (agent, x, valid)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--settings", nargs="+", default=list(DEFAULT_SETTINGS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--checkpoint", type=Path, default=shipped_checkpoint(10))
    p.add_argument("--max-steps", type=int, default=1000)
    p.add_argument("--rounds", type=int, default=30, help="timing rounds per setting")
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    rows, agents, probe = [], {}, None
    load = [os.getloadavg()[0]]
    for text in args.settings:
        for seed in args.seeds:
            row, (agent, x, valid) = run(parse_setting(text), seed, args.checkpoint,
                                         args.max_steps)
            row["name"] = text
            rows.append(row)
            agents.setdefault(text, agent)
            probe = probe or (x, valid)
            print(f"{text:14s} seed {seed}: median depth {row['median_depth']:.1f} "
                  f"(max {row['max_depth']}), {row['decisions']} decisions, "
                  f"coverage {row['coverage_ratio']:.3f}, act {row['act_ms_p50']:.1f} ms",
                  flush=True)
    load.append(os.getloadavg()[0])
    timing = time_settings(agents, *probe, rounds=args.rounds)
    load.append(os.getloadavg()[0])
    for text, t in timing.items():
        print(f"{text:14s} plan b1 {t['plan_ms_b1']:.1f} ms, b8 {t['plan_ms_b8']:.1f} ms "
              f"({t['plan_ms_b8'] / 8:.1f} ms per decision)", flush=True)
    print(f"load average (start, after episodes, after timing): {load}", flush=True)
    out = {"checkpoint": str(args.checkpoint), "load_average": load, "rows": rows,
           "timing": timing}
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
