"""ANS's PPO training with its envs in one process against K Ray actor processes: time per run.

    .venv/bin/python benchmarks/ans_actors.py --episodes 48 --actors 1 2 \
        --json benchmarks/results/ans_actors.json

For each K of ``--actors``: `lab.baselines.ans.train` of the default recipe (8 envs, 32
decisions each per rollout; ``--set section.field=value`` changes it) until ``--episodes``
episodes have ended, with no time limit, in a fresh process of its own so that each K pays
the same start (XLA compiles there; for K >= 2 Ray starts there). K = 1 steps the envs in a
``SyncVectorEnv`` in the learner's process, as `lab train --agent ans` does; K >= 2 in a
`lab.agent.ray_vector_env.RayVectorEnv` of K actors on a local loopback runtime, as `lab
train --agent ans --actors K` does. The runs go one after another (``--out``, default a
temporary folder).

Per K: wall seconds of the train call and the CPU seconds (user + system) of the learner's
process in it (the actors' own CPU is not in it), episodes per wall minute, the seconds
building the envs (with Ray's start and the actors' for K >= 2), and from metrics.jsonl the
summed ``rollout_s`` (acting: env steps and the policy's forward passes) and ``update_s``
(PPO), with their means per update after the first (whose first call compiles). ``speedup``
divides the first K's wall seconds by each K's. The JSON records the command, the settings,
the CPU count and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _child(actors: int, episodes: int, sets: list[str], seed: int, out: Path) -> dict:
    """One run in this process -> its row."""
    from lab.baselines.ans.config import config_from_sets
    from lab.baselines.ans.trainer import sync_vectorise, train
    from lab.overrides import parse_sets

    cfg = config_from_sets(parse_sets(sets), episodes=episodes, max_minutes=10_000.0, seed=seed)
    if actors > 1:
        import functools

        from lab.agent.ray_vector_env import RayVectorEnv

        vectorise = functools.partial(RayVectorEnv, num_actors=actors)
    else:
        vectorise = sync_vectorise
    built: dict[str, float] = {}

    def timed(env_fns):  # the envs' build (Ray's start for K >= 2) inside the train call
        t = time.perf_counter()
        envs = vectorise(env_fns)
        built["s"] = time.perf_counter() - t
        return envs

    t0, c0 = time.perf_counter(), _cpu_s()
    summary = train(cfg, out, vectorise=timed)
    wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    updates = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    updates = [r for r in updates if r["kind"] == "update"]
    later = updates[1:] or updates

    def mean(key: str) -> float:
        return round(sum(r[key] for r in later) / max(1, len(later)), 3)

    return {"actors": summary["actors"], "num_envs": cfg.num_envs, "wall_s": round(wall, 2),
            "learner_cpu_s": round(cpu, 2), "episodes": summary["episodes"],
            "updates": summary["updates"], "decisions": summary["decisions"],
            "episodes_per_min": round(60.0 * summary["episodes"] / wall, 2),
            "envs_build_s": round(built.get("s", 0.0), 2),
            "rollout_s": round(sum(r["rollout_s"] for r in updates), 2),
            "update_s": round(sum(r["update_s"] for r in updates), 2),
            "rollout_s_per_update": mean("rollout_s"), "update_s_per_update": mean("update_s")}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=48, help="episode budget per run (48)")
    p.add_argument("--actors", type=int, nargs="+", default=[1, 2],
                   help="K per run; 1: the envs in the learner's process (default: 1 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", dest="sets", action="append", default=[],
                   metavar="SECTION.FIELD=VALUE", help="an ANS setting (model, ppo, train)")
    p.add_argument("--out", type=Path, default=None, help="run folders (default: a temp dir)")
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    p.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="ans-actors-"))
    if args.child is not None:  # one run, its row on the last line of stdout
        row = _child(args.child, args.episodes, args.sets, args.seed, out)
        print(json.dumps(row), flush=True)
        return 0
    rows = []
    for k in args.actors:
        cmd = [sys.executable, __file__, "--child", str(k), "--episodes", str(args.episodes),
               "--seed", str(args.seed), "--out", str(out / f"actors-{k}")]
        cmd += [a for s in args.sets for a in ("--set", s)]
        done = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
        if done.returncode != 0:  # its traceback went to stderr
            print(f"the run with {k} actor(s) failed (exit {done.returncode})", file=sys.stderr)
            return 1
        rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(json.dumps(rows[-1]), flush=True)
    base = rows[0]["wall_s"]
    result = {"command": " ".join(["benchmarks/ans_actors.py", *sys.argv[1:]]),
              "episodes": args.episodes, "seed": args.seed, "settings": args.sets,
              "runs": rows, "speedup": {str(r["actors"]): round(base / r["wall_s"], 3)
                                        for r in rows},
              "cpu_count": os.cpu_count(), "load": round(os.getloadavg()[0], 2),
              "xla_flags": os.environ.get("XLA_FLAGS", "")}
    print(json.dumps({"speedup": result["speedup"]}))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
