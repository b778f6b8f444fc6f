"""The NTS evaluation table: NTS-4, NTS-10 (sensor and predicted planner maps), frontier, random.

Usage:
  .venv/bin/python benchmarks/nts_eval.py [--episodes 10] [--seed 0]
      [--ros-episodes 3] [--json benchmarks/nts_eval.json] [--table benchmarks/eval_table.md]

Every agent runs `lab.evaluation.evaluate` on the same scenes and seeds: the first
``--episodes`` scenes of the `val` split (seed + i for episode i) and ``--ros-episodes``
episodes on the imported ROS map tests/data/lse_arena.yaml. The table gives mean and std of
the coverage ratio and m^2 at step 1000, the mean coverage ratio at steps 250 and 500, and
for NTS the map IoU and pose error (m) of the SLAM head's decoding of each root state.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROS_MAP = ROOT / "tests" / "data" / "lse_arena.yaml"


def _agents(names: list[str], nts10: str | None, nts4: str | None):
    from lab.evaluation import make_agent
    from lab.nts import make_agent as make_nts

    for name in names:
        if name == "nts10":
            yield name, make_nts(checkpoint=nts10, goals=10)
        elif name == "nts10-predicted":
            yield name, make_nts(checkpoint=nts10, goals=10, planner_map="predicted")
        elif name == "nts10-nostale":
            yield name, make_nts(checkpoint=nts10, goals=10, stale_window=0)
        elif name == "nts4":
            yield name, make_nts(checkpoint=nts4, goals=4)
        else:
            yield name, make_agent(name, goals=10, seed=0)


def _at(curve: list[float], step: int) -> float:
    """Mean-curve value at `step` (the curve holds one value per 25 steps, from step 25)."""
    i = step // 25 - 1
    return float(curve[min(i, len(curve) - 1)]) if curve else float("nan")


def _row(name: str, result: dict, slam: dict) -> dict:
    ratios = [e["coverage_ratio"] for e in result["episodes"]]
    return {
        "agent": name,
        "episodes": len(ratios),
        "cov_ratio_mean": result["mean_coverage_ratio"],
        "cov_ratio_std": result["std_coverage_ratio"],
        "cov_m2_mean": result["mean_coverage_m2"],
        "cov_m2_std": result["std_coverage_m2"],
        "cov_ratio_250": _at(result["mean_curve_ratio"], 250),
        "cov_ratio_500": _at(result["mean_curve_ratio"], 500),
        "map_iou": slam.get("mean_map_iou"),
        "map_iou_obstacle": slam.get("mean_map_iou_obstacle"),
        "map_iou_explored": slam.get("mean_map_iou_explored"),
        "map_iou_std": slam.get("std_map_iou"),
        "pose_error_m": slam.get("mean_pose_error_m"),
        "pose_error_std": slam.get("std_pose_error_m"),
        "wall_s": round(sum(e["wall_s"] for e in result["episodes"]), 1),
    }


def _fmt(v, digits=3):
    return "-" if v is None else f"{v:.{digits}f}"


def table(rows: list[dict], title: str) -> str:
    header = ("| agent | episodes | coverage ratio @1000 (mean ± std) | m² @1000 (mean ± std) "
              "| ratio @250 | ratio @500 | map IoU (mean of the two) | IoU obstacle / explored "
              "| pose error (m) |")
    lines = [f"### {title}", "", header, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        iou = "-" if r["map_iou"] is None else f"{r['map_iou']:.3f} ± {r['map_iou_std']:.3f}"
        pe = "-" if r["pose_error_m"] is None else f"{r['pose_error_m']:.2f} ± {r['pose_error_std']:.2f}"
        lines.append(
            f"| {r['agent']} | {r['episodes']} | {r['cov_ratio_mean']:.3f} ± {r['cov_ratio_std']:.3f} "
            f"| {r['cov_m2_mean']:.2f} ± {r['cov_m2_std']:.2f} | {_fmt(r['cov_ratio_250'])} "
            f"| {_fmt(r['cov_ratio_500'])} | {iou} "
            f"| {_fmt(r.get('map_iou_obstacle'))} / {_fmt(r.get('map_iou_explored'))} | {pe} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--ros-episodes", type=int, default=3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--agents", nargs="*",
                   default=["nts10", "nts10-predicted", "nts4", "frontier", "random"])
    p.add_argument("--nts10", default=None, help="NTS-10 checkpoint (default: the shipped one)")
    p.add_argument("--nts4", default=None, help="NTS-4 checkpoint (default: the shipped one)")
    p.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "nts_eval.json")
    p.add_argument("--table", type=Path, default=ROOT / "benchmarks" / "eval_table.md")
    p.add_argument("--merge", nargs="*", type=Path, default=[],
                   help="earlier JSON outputs (same scenes and seeds) whose rows join the table")
    args = p.parse_args(argv)

    from lab.evaluation import evaluate

    suites = [("val", "val", args.episodes)]
    if args.ros_episodes:
        suites.append(("lse_arena (ROS map)", str(ROS_MAP), args.ros_episodes))
    out: dict = {"command": "benchmarks/nts_eval.py " + " ".join(argv or sys.argv[1:]),
                 "seed": args.seed, "suites": {}}
    for suite, scenes, n in suites:
        rows, raw = [], {}
        for name, agent in _agents(args.agents, args.nts10, args.nts4):
            t0 = time.perf_counter()
            if hasattr(agent, "slam_episodes"):
                agent.slam_episodes.clear()
            result = evaluate(agent, scenes, episodes=n, seed=args.seed)
            slam = agent.slam_summary() if hasattr(agent, "slam_summary") else {}
            rows.append(_row(name, result, slam))
            raw[name] = {**result, "slam": slam}
            print(f"[{suite}] {name}: {result['mean_coverage_ratio']:.3f} "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        out["suites"][suite] = {"rows": rows, "results": raw}
    for path in args.merge:  # e.g. the baselines, run once while NTS trained
        earlier = json.loads(path.read_text())
        if earlier.get("seed") != args.seed:
            raise SystemExit(f"{path} used seed {earlier.get('seed')}, not {args.seed}")
        out.setdefault("merged_commands", []).append(earlier["command"])
        for suite, data in earlier["suites"].items():
            mine = out["suites"].setdefault(suite, {"rows": [], "results": {}})
            for row in data["rows"]:
                if row["agent"] not in mine["results"]:
                    res = data["results"][row["agent"]]
                    mine["rows"].append(_row(row["agent"], res, res.get("slam", {})))
                    mine["results"][row["agent"]] = res
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    md = ["## NTS evaluation", "",
          f"Command: `.venv/bin/python {out['command']}` (same scenes and seeds for every agent).", ""]
    for cmd in out.get("merged_commands", []):
        md += [f"Rows merged from: `.venv/bin/python {cmd}`", ""]
    for suite in out["suites"]:
        md.append(table(out["suites"][suite]["rows"], suite))
    args.table.write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
