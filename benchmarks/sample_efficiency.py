"""Sample efficiency: coverage on the first `val` scenes after E training episodes, NTS-10 and ANS.

    for seed in 0 1; do
      for agent in nts ans ans-gaussian; do
        .venv/bin/python benchmarks/sample_efficiency.py run --agent $agent --seed $seed \
            --episodes 10 30 70 150 --out /tmp/sample-efficiency
      done
    done
    .venv/bin/python benchmarks/sample_efficiency.py run --agent nts-warm --seed 0 \
        --out /tmp/sample-efficiency
    .venv/bin/python benchmarks/sample_efficiency.py report /tmp/sample-efficiency \
        --json benchmarks/results/sample_efficiency.json \
        --plot docs/images/sample_efficiency.png

``run`` trains one agent from scratch with one seed on the `train` scenes (NTS-10: `lab
train`'s recipe without its demonstration warm start; ANS: `lab train --agent ans`'s PPO
recipe; ``ans-gaussian``: the same with ANS's Gaussian goal head), keeps the first parameters
handed over after the E-th training episode ended, for each E, and evaluates each on the
first ``--eval-episodes`` `val` scenes (1000 steps, episode i with seed i, as `lab eval`).
``nts-warm`` is the demonstration warm start alone: the recipe's frontier demonstrations and
its updates on them, before any self-play episode (E = 0). Each point records the episodes
the parameters had seen (ANS's 8 envs end their episodes together, so its points come in
eights), the updates, and the process's CPU minutes and wall minutes.

``report`` averages the seeds: per agent and E, coverage at step 1000 (the mean over the seeds
of each episode's coverage, with its standard error over the episodes), and the paired
difference behind the paper's claim, NTS-10 after 30 episodes against ANS after 70 (and
against ANS's longest run, where it went further, and the two after that many episodes), and
ANS's Gaussian head against its grid head at each E.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

AGENTS = ("nts", "ans", "ans-gaussian", "nts-warm")
HEADS = {"ans": "grid", "ans-gaussian": "gaussian"}


def _snapshots(episodes: list[int]):
    """on_metrics / on_params callbacks that keep, for each E, the first parameters handed over
    after the E-th episode ended, with the counters and the CPU and wall time then."""
    state = {"episodes": 0, "updates": 0, "t0": time.perf_counter(), "c0": time.process_time()}
    kept: dict[int, dict] = {}

    def on_metrics(record: dict) -> None:
        if record.get("kind") == "episode":
            state["episodes"] = max(state["episodes"], int(record["episode"]))
        if "updates" in record:
            state["updates"] = max(state["updates"], int(record["updates"]))

    def on_params(params) -> None:
        for e in episodes:
            if e not in kept and state["episodes"] >= e:
                kept[e] = {"params": params, "episodes_seen": state["episodes"],
                           "updates": state["updates"],
                           "cpu_min": (time.process_time() - state["c0"]) / 60.0,
                           "wall_min": (time.perf_counter() - state["t0"]) / 60.0}

    return kept, on_metrics, on_params


def _train_nts(seed: int, episodes: list[int], out: Path) -> tuple[dict, object]:
    from lab.nts import make_config, train
    from lab.nts.checkpoints import save_nts

    config = {"name": "small", "seed": seed, "warm_start_steps": 0}
    cfg = make_config(config, goals=10, episodes=max(episodes), max_minutes=10_000)
    kept, on_metrics, on_params = _snapshots(episodes)
    train(cfg, out, on_metrics=on_metrics, on_params=on_params)
    return kept, _save_snapshots(kept, out, "agent", lambda p, w: save_nts(p, w, cfg))


def _train_nts_warm(seed: int, out: Path) -> tuple[dict, object]:
    from lab.agent import TrainControl
    from lab.nts import make_config, train

    cfg = make_config({"name": "small", "seed": seed}, goals=10, max_minutes=10_000)
    control = TrainControl()
    t0, c0 = time.perf_counter(), time.process_time()
    info: dict = {}

    def on_metrics(record: dict) -> None:
        if record.get("kind") == "warm_start":  # its checkpoint is written: no self-play
            info.update(episodes_seen=0, demonstrations=int(record["episodes"]),
                        updates=int(record.get("steps", 0)),
                        cpu_min=(time.process_time() - c0) / 60.0,
                        wall_min=(time.perf_counter() - t0) / 60.0)
            control.stop()

    train(cfg, out, control=control, on_metrics=on_metrics)
    return {0: info}, {0: out / "warm_start.ckpt"}


def _train_ans(seed: int, episodes: list[int], out: Path, head: str) -> tuple[dict, object]:
    import dataclasses

    from lab.baselines.ans.checkpoint import save_ans
    from lab.baselines.ans.config import ANSConfig
    from lab.baselines.ans.trainer import train

    cfg = dataclasses.replace(ANSConfig(), head=head, seed=seed, episodes=max(episodes),
                              max_minutes=10_000.0)
    kept, on_metrics, on_params = _snapshots(episodes)
    train(cfg, out, on_metrics=on_metrics, on_params=on_params)
    return kept, _save_snapshots(kept, out, "ans", lambda p, w: save_ans(p, w, cfg))


def _save_snapshots(kept: dict, out: Path, prefix: str, save) -> dict[int, Path]:
    """Each kept snapshot's parameters to ``out/<prefix>_<E>.ckpt`` (and out of `kept`)."""
    paths = {}
    for e, snap in kept.items():
        paths[e] = out / f"{prefix}_{e}.ckpt"
        save(paths[e], snap.pop("params"))
    return paths


def _agent(kind: str, path: Path):
    if kind in HEADS:
        from lab.baselines.ans.agent import ANSAgent

        return ANSAgent(checkpoint=path)
    from lab.nts import make_agent

    return make_agent(checkpoint=path, goals=10)


def run(args: argparse.Namespace) -> int:
    from lab.evaluation.evaluate import evaluate

    out = args.out / f"{args.agent}_seed{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    if args.agent == "nts":
        kept, paths = _train_nts(args.seed, args.episodes, out)
    elif args.agent in HEADS:
        kept, paths = _train_ans(args.seed, args.episodes, out, HEADS[args.agent])
    else:
        kept, paths = _train_nts_warm(args.seed, out)
    points = []
    for e in sorted(paths):
        result = evaluate(_agent(args.agent, paths[e]), "val",
                          episodes=args.eval_episodes, seed=0, max_steps=1000)
        ratios = [ep["coverage_ratio"] for ep in result["episodes"]]
        points.append({"episodes": e, **kept[e], "coverage_ratio": ratios,
                       "auc_ratio": [ep["auc_ratio"] for ep in result["episodes"]],
                       "mean_coverage_ratio": result["mean_coverage_ratio"]})
        print(json.dumps({k: v for k, v in points[-1].items()
                          if k not in ("coverage_ratio", "auc_ratio")}), flush=True)
    (args.out / f"{args.agent}_seed{args.seed}.json").write_text(json.dumps(
        {"agent": args.agent, "seed": args.seed, "eval_episodes": args.eval_episodes,
         "points": points}, indent=1) + "\n")
    return 0


def _stat(values) -> dict:
    v = np.asarray(values, np.float64)
    se = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None
    return {"mean": round(float(v.mean()), 4), "se": None if se is None else round(se, 4)}


NAMES = {"nts": "NTS-10", "ans": "ANS", "ans-gaussian": "ANS (Gaussian head)"}


def _paired(per_episode: dict, a: str, a_e: int, b: str, b_e: int) -> dict | None:
    """Agent a after a_e episodes - agent b after b_e, paired on the same val episodes."""
    if (a, a_e) not in per_episode or (b, b_e) not in per_episode:
        return None
    stat = _stat(per_episode[(a, a_e)] - per_episode[(b, b_e)])
    verdict = ("ahead" if stat["mean"] > 2 * stat["se"] else
               "behind" if stat["mean"] < -2 * stat["se"] else "level")
    return {"pair": f"{NAMES[a]} after {a_e} episodes - {NAMES[b]} after {b_e}", **stat,
            "verdict": verdict, "holds": bool(stat["mean"] >= 0)}


def report(args: argparse.Namespace) -> int:
    runs = [json.loads(p.read_text()) for p in sorted(args.dir.glob("*_seed*.json"))]
    if not runs:
        print(f"no runs in {args.dir}", file=sys.stderr)
        return 2
    rows, per_episode = [], {}
    for agent in AGENTS:
        mine = [r for r in runs if r["agent"] == agent]
        for e in sorted({p["episodes"] for r in mine for p in r["points"]}):
            pts = [p for r in mine for p in r["points"] if p["episodes"] == e]
            cover = np.mean([p["coverage_ratio"] for p in pts], axis=0)  # over the seeds
            per_episode[(agent, e)] = cover
            rows.append({"agent": agent, "episodes": e, "seeds": len(pts),
                         "episodes_seen": [p["episodes_seen"] for p in pts],
                         "updates": [p["updates"] for p in pts],
                         "cpu_min": round(float(np.mean([p["cpu_min"] for p in pts])), 1),
                         "wall_min": round(float(np.mean([p["wall_min"] for p in pts])), 1),
                         "coverage_ratio": _stat(cover),
                         "per_seed": [p["mean_coverage_ratio"] for p in pts],
                         "auc_ratio": _stat(np.mean([p["auc_ratio"] for p in pts], axis=0))})
    claim = _paired(per_episode, "nts", 30, "ans", 70)
    # and against ANS's longest run, where it went past the paper's 70 episodes
    longest = max((e for a, e in per_episode if a == "ans"), default=0)
    beyond = _paired(per_episode, "nts", 30, "ans", longest) if longest > 70 else None
    # and the two on ANS's longest budget, where NTS-10 went as far
    level = _paired(per_episode, "nts", longest, "ans", longest) if longest > 70 else None
    # ANS's two goal heads at each budget both reached
    heads = [h for e in sorted(e for a, e in per_episode if a == "ans-gaussian")
             if (h := _paired(per_episode, "ans-gaussian", e, "ans", e))]
    for r in rows:
        c = r["coverage_ratio"]
        print(f"{r['agent']:9s} E={r['episodes']:4d} seen {r['episodes_seen']} "
              f"{r['cpu_min']:6.1f} CPU min  coverage {c['mean']:.3f} ± {c['se'] or 0.0:.3f}  "
              f"seeds {r['per_seed']}")
    for c in (claim, beyond, level, *heads):
        if c:
            print(f"{c['pair']}: {c['mean']:+.3f} ± {c['se']:.3f} ({c['verdict']})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "claim": claim, "beyond": beyond,
                                         "same_budget": level, "heads": heads,
                                         "command": " ".join(sys.argv)},
                                        indent=1) + "\n")
    if args.plot:
        _plot(rows, args.plot)
    return 0


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for agent, label in (("nts", "NTS-10 (from scratch)"), ("ans", "ANS (PPO)"),
                         ("ans-gaussian", "ANS, Gaussian goal head (PPO)")):
        mine = [r for r in rows if r["agent"] == agent]
        if not mine:
            continue
        x = [float(np.mean(r["episodes_seen"])) for r in mine]
        y = [r["coverage_ratio"]["mean"] for r in mine]
        se = [r["coverage_ratio"]["se"] or 0.0 for r in mine]
        ax.errorbar(x, y, yerr=se, marker="o", capsize=3, label=label)
    for r in rows:
        if r["agent"] == "nts-warm":
            ax.axhline(r["coverage_ratio"]["mean"], ls="--", c="gray",
                       label="NTS-10, demonstration warm start alone")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("coverage ratio at step 1000 (val)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="train one agent with one seed and evaluate its snapshots")
    r.add_argument("--agent", choices=AGENTS, required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--episodes", type=int, nargs="+", default=[10, 30, 70],
                   help="training episodes E at which to evaluate (default 10 30 70)")
    r.add_argument("--eval-episodes", type=int, default=20, help="val scenes (default 20)")
    r.add_argument("--out", type=Path, required=True, help="runs and their JSON go here")
    r.set_defaults(func=run)
    s = sub.add_parser("report", help="average the seeds: table, JSON, PNG")
    s.add_argument("dir", type=Path)
    s.add_argument("--json", type=Path, default=None)
    s.add_argument("--plot", type=Path, default=None)
    s.set_defaults(func=report)
    args = p.parse_args()
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
