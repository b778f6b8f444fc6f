"""The NTS evaluation table: NTS-10, NTS-4 (stale-goal mask on and off), frontier, random.

Usage (each agent can run in its own process; `--merge` joins their JSON into one table):
  .venv/bin/python benchmarks/nts_eval.py --agents nts10 frontier [--episodes 20] [--seed 0]
      [--noise] [--nts10 CKPT] [--nts4 CKPT] [--search KEY=VALUE ...] [--temperature T]
      [--planner-map sensor|predicted] [--clear-ratio R] [--json OUT.json]
      [--table OUT.md]
  .venv/bin/python benchmarks/nts_eval.py --merge a.json b.json ... --json all.json --table t.md

Every agent runs `lab.evaluation.evaluate` on the same scenes and seeds: the first
``--episodes`` scenes of the `val` split (``--split test``: of `test`, only to confirm on
held-out scenes what was chosen on `val`), episode i with seed ``seed + i``, 1000 steps. The
table gives mean and std of the coverage ratio at step 1000, `auc_ratio` (the coverage ratio
averaged over the episode's curve), and for NTS the SLAM head's obstacle IoU (over the
explored area), explored IoU, pose error (m; the sensor's beside it under noise), and the
median tree depth and simulations of its searches.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
AGENTS = ("nts10", "nts10-nostale", "nts4", "nts4-nostale", "frontier", "random")
KEYS = ("coverage_ratio", "auc_ratio", "obstacle_iou", "explored_iou", "pose_error_m",
        "sensor_pose_error_m", "odometry_pose_error_m", "tree_depth", "simulations")


def _agent(name: str, nts10: str | None, nts4: str | None, search: dict | None = None,
           stale_window: int = 4, temperature: float = 0.0, planner_map: str = "sensor"):
    from lab.evaluation import make_agent
    from lab.nts import make_agent as make_nts

    if name.startswith("nts"):
        goals = 10 if name.startswith("nts10") else 4
        stale = 0 if name.endswith("-nostale") else stale_window
        return make_nts(checkpoint=nts10 if goals == 10 else nts4, goals=goals,
                        stale_window=stale, search=search, temperature=temperature,
                        planner_map=planner_map)
    return make_agent(name, goals=10, seed=0)


def _row(name: str, result: dict) -> dict:
    row = {"agent": name, "episodes": len(result["episodes"])}
    for key in KEYS:
        m = result.get(f"mean_{key}")
        s = result.get(f"std_{key}")
        row[key] = None if m is None else float(m)
        row[f"{key}_std"] = None if s is None else float(s)
    row["wall_s"] = round(sum(e["wall_s"] for e in result["episodes"]), 1)
    return row


def _cell(row: dict, key: str, digits: int = 3) -> str:
    v = row.get(key)
    if v is None:
        return "-"
    s = row.get(f"{key}_std")
    return f"{v:.{digits}f}" + ("" if s is None else f" ± {s:.{digits}f}")


def table(rows: list[dict], title: str) -> str:
    head = ("| agent | episodes | coverage ratio @1000 | auc_ratio | obstacle IoU | explored IoU "
            "| pose error (m) | sensor pose error (m) | odometry pose error (m) | tree depth "
            "| simulations |")
    lines = [f"### {title}", "", head, "|---" * 11 + "|"]
    for r in rows:
        lines.append(
            f"| {r['agent']} | {r['episodes']} | {_cell(r, 'coverage_ratio')} "
            f"| {_cell(r, 'auc_ratio')} | {_cell(r, 'obstacle_iou')} | {_cell(r, 'explored_iou')} "
            f"| {_cell(r, 'pose_error_m', 2)} | {_cell(r, 'sensor_pose_error_m', 2)} "
            f"| {_cell(r, 'odometry_pose_error_m', 2)} "
            f"| {_cell(r, 'tree_depth', 1)} | {_cell(r, 'simulations', 0)} |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> dict:
    from lab.evaluation import evaluate

    suite = f"{args.split}, noise" if args.noise else args.split
    if args.noise and args.pose_estimator == "scan":
        suite += ", pose estimator"
    elif args.noise and args.pose_estimator:
        suite += f", {args.pose_estimator} pose estimator"
    if args.clear_ratio:
        suite += f", map clear ratio {args.clear_ratio}"
    from lab.evaluation.cli import estimator_option

    estimator = estimator_option(args.pose_estimator, args.pose_net)
    out: dict = {"commands": ["benchmarks/nts_eval.py " + " ".join(args.argv)],
                 "seed": args.seed, "episodes": args.episodes, "suites": {suite: {}}}
    for name in args.agents:
        t0 = time.perf_counter()
        agent = _agent(name, args.nts10, args.nts4, args.search, args.stale_window,
                       args.temperature, args.planner_map)
        result = evaluate(agent, args.split, episodes=args.episodes, seed=args.seed,
                          env_kwargs={"noise": bool(args.noise),
                                      "pose_estimator": estimator,
                                      "map_clear_ratio": args.clear_ratio})
        out["suites"][suite][name] = {"row": _row(name, result), "result": result}
        print(f"[{suite}] {name}: {result['mean_coverage_ratio']:.3f} "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    return out


def merge(paths: list[Path]) -> dict:
    """One result from several runs; they must share seed and episodes."""
    out: dict = {"commands": [], "suites": {}}
    for path in paths:
        part = json.loads(path.read_text())
        for key in ("seed", "episodes"):
            if out.setdefault(key, part[key]) != part[key]:
                raise SystemExit(f"{path}: {key} {part[key]} differs from {out[key]}")
        out["commands"] += part["commands"]
        for suite, agents in part["suites"].items():
            out["suites"].setdefault(suite, {}).update(agents)
    return out


def main(argv: list[str] | None = None) -> int:
    from lab.evaluation.cli import add_pose_estimator_arguments

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", nargs="*", default=[], choices=AGENTS)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split", default="val", choices=("val", "test"),
                   help="scenes to evaluate on; test only to confirm a choice made on val")
    p.add_argument("--noise", action="store_true", help="ANS's actuation and sensor noise")
    add_pose_estimator_arguments(p)
    p.add_argument("--stale-window", type=int, default=4,
                   help="NTS agents' stale-goal mask: the last N decisions (the -nostale names: 0)")
    p.add_argument("--temperature", type=float, default=0.0,
                   help="NTS search temperature (gumbel: the root's noise scale; 0 = greedy)")
    p.add_argument("--clear-ratio", type=int, default=0,
                   help="the robot map forgets an obstacle cell seen as floor in this many frames "
                        "per frame that saw it as obstacle (0: never, as ANS)")
    p.add_argument("--planner-map", default="sensor", choices=("sensor", "predicted"),
                   help="NTS agents plan paths on the robot's map or on the SLAM head's")
    p.add_argument("--nts10", default=None, help="NTS-10 checkpoint (default: the shipped one)")
    p.add_argument("--nts4", default=None, help="NTS-4 checkpoint (default: the shipped one)")
    p.add_argument("--search", nargs="*", default=[], metavar="KEY=VALUE",
                   help="NTS search settings replacing the checkpoint's, e.g. num_simulations=60")
    p.add_argument("--merge", nargs="*", type=Path, default=[],
                   help="JSON outputs of earlier runs to join into one table")
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--table", type=Path, default=None)
    args = p.parse_args(argv)
    args.argv = list(argv if argv is not None else sys.argv[1:])
    if not args.agents and not args.merge:
        p.error("give --agents or --merge")
    if any("=" not in kv for kv in args.search):
        p.error("--search takes KEY=VALUE pairs, e.g. num_simulations=60")
    args.search = {k: int(v) if v.isdigit() else v
                   for k, v in (kv.split("=", 1) for kv in args.search)}
    out = merge(args.merge) if args.merge else run(args)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    md = ["## NTS evaluation", "",
          "Commands (same scenes and seeds for every agent):", ""]
    md += [f"- `.venv/bin/python {c}`" for c in out["commands"]] + [""]
    order = {a: i for i, a in enumerate(AGENTS)}
    for suite, agents in out["suites"].items():
        rows = [agents[a]["row"] for a in sorted(agents, key=lambda a: order.get(a, 99))]
        md.append(table(rows, suite))
    text = "\n".join(md)
    if args.table is not None:
        args.table.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
