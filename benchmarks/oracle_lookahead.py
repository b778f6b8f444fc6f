"""The search's one-step ceiling: NTS-10's prior proposes goals, the true simulator judges them.

At every decision the shipped network's prior ranks the reachable goal cells and its top K
(the goals the search considers, 8) are each tried in a copy of the episode's simulator; the
robot goes to the one whose decision covers the most new area (ties: the prior's order). A
search whose model predicted every considered goal's gain exactly, and looked one decision
ahead, would choose the same. In the same states the script asks the shipped search, the
prior alone and the model's own one-step Q (predicted reward + discount x value of each
considered goal) for their choice, counts how often each picks the goal the simulator ranks
best, and averages the rank correlation (Spearman) of that Q with the true gains.

    .venv/bin/python benchmarks/oracle_lookahead.py --split hard-val --episodes 20 \
        --json benchmarks/results/hard_oracle_lookahead.json

The JSON has the `lab eval` layout (``agents``: one result, its ``episodes``). ``--report``
averages one or more such JSONs per episode (one per training seed's prior) and pairs the
mean with every agent of `lab eval` JSONs of the same episodes:

    .venv/bin/python benchmarks/oracle_lookahead.py --report \
        benchmarks/results/hard_oracle_lookahead.json \
        --compare benchmarks/results/hard_prior_val.json benchmarks/results/hard_val_learned.json
"""

from __future__ import annotations

import argparse
import copy
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np
from seed_average import seed_average

from lab.evaluation.compare import describe, paired, row, table


def best(gains: np.ndarray) -> np.ndarray:
    """``[K] bool``: the goals whose gain equals the largest; gains [K]."""
    return gains >= gains.max() - 1e-9


def pick(gains: np.ndarray) -> int:
    """Index of the largest gain, the first (the prior's order) among equals; gains [K]."""
    return int(np.flatnonzero(best(gains))[0])


class OracleLookahead:
    """An agent for `run_episode`: the prior's top `k` goals, each tried in a copy of `env`
    (set it to the env the episodes run in before the first)."""

    name = "oracle"

    def __init__(self, k: int = 8, checkpoint: str | None = None):
        import jax

        from lab.nts.agent import make_agent
        from lab.nts.model import build_model
        from lab.nts.preprocess import preprocess

        self.env = None
        self.k = int(k)
        self.nts = make_agent(checkpoint)
        self.goals = self.nts.goals
        self.env_kwargs = self.nts.env_kwargs
        self._preprocess = preprocess
        model, params = build_model(self.nts.cfg), self.nts.params
        discount = model.config.discount

        def root(x):  # [1, S, S, C] -> prior logits [A], the hidden state
            out = model.initial_inference(params, x)
            return out.policy_logits[0], out.hidden

        def one_step_q(hidden, actions):  # [K] actions -> reward + discount x value [K]
            hidden = jax.tree_util.tree_map(
                lambda h: jax.numpy.repeat(h, actions.shape[0], axis=0), hidden)
            step = model.recurrent_inference(params, hidden, actions)
            return step.reward + discount * step.value

        self._root = jax.jit(root)
        self._one_step_q = jax.jit(one_step_q)
        self.counts = {"decisions": 0, "prior_best": 0, "search_best": 0, "model_best": 0,
                       "ties": 0}
        self.rank_correlations: list[float] = []  # per decision: the model's Q vs the gains

    def reset(self, obs: dict, info: dict, seed: int | None = None) -> None:
        self.nts.reset(obs, info, seed=seed)

    def act(self, obs: dict, info: dict):
        from lab.env.agent import Decision

        cfg = self.nts.cfg
        logits, hidden = self._root(self._preprocess(obs, info, cfg)[None])
        logits = np.asarray(logits)
        valid = np.asarray(info["valid_goals"], bool)
        if not valid.any():
            valid = np.ones_like(valid)
        order = np.argsort(-np.where(valid, logits, -np.inf), kind="stable")
        cands = order[: min(self.k, int(valid.sum()))]
        before = float(info["coverage_m2"])
        gains = np.array([self._gain(int(a), before) for a in cands])
        q = np.asarray(self._one_step_q(hidden, cands.astype(np.int32)))
        searched = int(self.nts.act(obs, info).action)  # what the shipped search would choose
        best_set = set(cands[best(gains)].tolist())
        c = self.counts
        c["decisions"] += 1
        c["prior_best"] += int(cands[0]) in best_set
        c["search_best"] += searched in best_set
        c["model_best"] += int(cands[int(np.argmax(q))]) in best_set
        c["ties"] += len(best_set) > 1
        if len(cands) > 2 and np.ptp(gains) > 0 and np.ptp(q) > 0:
            from scipy.stats import spearmanr

            self.rank_correlations.append(float(spearmanr(q, gains).statistic))
        return Decision(action=int(cands[pick(gains)]), extras={})

    def _gain(self, action: int, before: float) -> float:
        trial = copy.deepcopy(self.env)
        trial.step(action)
        return float(trial.sim.coverage_m2) - before


def _episodes(args: tuple) -> tuple[list[dict], dict]:
    split, indices, k, max_steps, checkpoint = args
    from lab.env import ExplorationEnv
    from lab.evaluation.evaluate import run_episode
    from lab.scenes import split_scene

    scenes = [split_scene(split, i) for i in indices]
    agent = OracleLookahead(k, checkpoint)
    env = agent.env = ExplorationEnv(scenes=scenes[0], goals=agent.goals, max_steps=max_steps,
                                     **agent.env_kwargs)
    records = []
    for i, scene in zip(indices, scenes):
        t0 = time.perf_counter()
        records.append(run_episode(env, agent, scene, i))
        print(f"{scene.name}: {records[-1]['coverage_ratio']:.3f} "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    return records, {**agent.counts, "goals": agent.goals,
                     "rank_correlations": agent.rank_correlations}


def counts_line(counts: dict) -> str:
    """How often each chooser picks the simulator's best goal, and the model's Q ranking."""
    n = max(counts["decisions"], 1)
    return (f"the simulator's best goal is the prior's first in {counts['prior_best'] / n:.0%} "
            f"of {n} decisions, the search's pick in {counts['search_best'] / n:.0%}, the "
            f"model's best one-step Q in {counts['model_best'] / n:.0%} (ties for the best in "
            f"{counts['ties'] / n:.0%}); its Q against the gains: Spearman "
            f"{counts['mean_rank_correlation']} ± {counts['rank_correlation_se']} over "
            f"{counts['ranked_decisions']} decisions")


def report(oracle_paths: list[Path], compare_paths: list[Path]) -> dict:
    """The oracle JSONs' per-episode mean, paired with every agent of the `lab eval` JSONs."""
    oracles = [json.loads(p.read_text())["agents"]["oracle"] for p in oracle_paths]
    mean = seed_average(oracles) if len(oracles) > 1 else oracles[0]
    name = "oracle" if len(oracles) == 1 else f"oracle ({len(oracles)} seeds' mean)"
    comparisons = [paired(name, mean, spec, result) for p in compare_paths
                   for spec, result in json.loads(p.read_text())["agents"].items()]
    return {"inputs": [str(p) for p in oracle_paths],
            "compare_inputs": [str(p) for p in compare_paths],
            "rows": [row(name, mean)], "comparisons": comparisons,
            "counts": [o["counts"] for o in oracles]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--report", nargs="+", type=Path, metavar="ORACLE_JSON",
                   help="run nothing: average these oracle JSONs and pair them (--compare)")
    p.add_argument("--compare", nargs="+", type=Path, default=[],
                   help="with --report: lab eval JSONs of the same episodes")
    p.add_argument("--split", default="hard-val")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--k", type=int, default=8, help="goals tried per decision")
    p.add_argument("--checkpoint", help="an NTS checkpoint (default: the shipped NTS-10)")
    p.add_argument("--max-steps", type=int, default=1000, help="shorter for quick checks")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    command = " ".join(["benchmarks/oracle_lookahead.py", *(argv or sys.argv[1:])])
    if args.report:
        out = {"command": command, **report(args.report, args.compare)}
        print(table(out["rows"], args.max_steps))
        for c in out["comparisons"]:
            print("-", describe(c))
        for path, counts in zip(args.report, out["counts"]):
            print(f"{path}: {counts_line(counts)}")
        if args.json:
            args.json.write_text(json.dumps(out, indent=1) + "\n")
        return 0
    shards = [(args.split, list(range(w, args.episodes, args.workers)), args.k,
               args.max_steps, args.checkpoint)
              for w in range(args.workers)]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        parts = pool.map(_episodes, shards)
    records = sorted((r for rs, _ in parts for r in rs), key=lambda r: r["seed"])
    rhos = [r for _, c in parts for r in c.pop("rank_correlations")]
    goals = [c.pop("goals") for _, c in parts][0]
    counts = {key: sum(c[key] for _, c in parts) for key in parts[0][1]}
    counts["mean_rank_correlation"] = round(float(np.mean(rhos)), 4) if rhos else None
    counts["rank_correlation_se"] = (round(float(np.std(rhos, ddof=1) / np.sqrt(len(rhos))), 4)
                                     if len(rhos) > 1 else None)
    counts["ranked_decisions"] = len(rhos)
    cov = np.array([r["coverage_ratio"] for r in records])
    result = {"agent": "oracle", "goals": goals, "max_steps": args.max_steps, "episodes": records,
              "mean_coverage_ratio": round(float(cov.mean()), 5), "counts": counts}
    out = {"command": command, "split": args.split, "episodes": args.episodes, "k": args.k,
           "max_steps": args.max_steps, "checkpoint": args.checkpoint or "shipped NTS-10",
           "agents": {"oracle": result}}
    print(table([row("oracle", result)], args.max_steps))
    print(counts_line(counts))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
