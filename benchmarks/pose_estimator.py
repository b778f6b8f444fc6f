"""The pose estimators under ANS noise: their error beside the odometry's, and their cost.

    .venv/bin/python benchmarks/pose_estimator.py --episodes 6 --json benchmarks/pose_estimator.json
    .venv/bin/python benchmarks/pose_estimator.py --episodes 12 --set weight=100   # a tuning row
    .venv/bin/python benchmarks/pose_estimator.py --episodes 20 --estimators none scan learned \
        argmax --json OUT   # the learned frame-to-frame estimator beside the scan matcher

Frontier on the first --episodes `val` scenes (episode i with seed i, 1000 steps, `--noise`),
once per estimator: none (odometry alone), scan (`ExplorationEnv(pose_estimator=True)`,
`lab.sim.scanmatch`), learned (`lab.nts.pose_net`, the shipped net or `--pose-net`),
learned+scan (the learned estimate refined by scan matching, `FrameThenScan`), argmax
(the same frame-to-frame cost volume read by its best candidate, `lab.sim.framematch`). With
`--set FIELD=VALUE` the scan matcher's `ScanMatcher` fields are overridden (val only: never
tune on test). Each row: mean coverage, the robot's pose error (the estimate the maps use),
the odometry's alone, their ratio, and the wall time of the episodes.
"""

from __future__ import annotations

import argparse
import ast
import functools
import json
import sys
import time
from pathlib import Path

ESTIMATORS = ("none", "scan", "learned", "learned+scan", "argmax")


def _estimator(kind: str, pose_net: str | None):
    from lab.evaluation.cli import estimator_option
    from lab.sim.framematch import FrameMatcher, argmax_readout

    if kind == "argmax":
        return lambda: FrameMatcher(readout=argmax_readout(3.0))
    return estimator_option(None if kind == "none" else kind,
                            pose_net if kind.startswith("learned") else None)


def run(episodes: int, kind: str, overrides: dict, pose_net: str | None = None) -> dict:
    from lab.evaluation import evaluate, make_agent
    from lab.sim import simulator
    from lab.sim.scanmatch import ScanMatcher

    estimator = _estimator(kind, pose_net)
    simulator.ScanMatcher = functools.partial(ScanMatcher, **overrides)
    try:
        t0 = time.perf_counter()
        r = evaluate(make_agent("frontier", goals=10, seed=0), "val", episodes=episodes, seed=0,
                     env_kwargs={"noise": True, "pose_estimator": estimator})
        wall = time.perf_counter() - t0
    finally:
        simulator.ScanMatcher = ScanMatcher
    est = r["mean_sensor_pose_error_m"]
    odo = r.get("mean_odometry_pose_error_m", est)
    return {"pose_estimator": kind, "overrides": overrides if kind == "scan" else {},
            "coverage_ratio": r["mean_coverage_ratio"], "pose_error_m": round(est, 4),
            "odometry_pose_error_m": round(odo, 4), "error_ratio": round(est / odo, 3),
            "wall_s": round(wall, 1)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=V")
    p.add_argument("--estimators", nargs="+", default=["none", "scan"], choices=ESTIMATORS)
    p.add_argument("--pose-net", default=None, help="pose net checkpoint for learned")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args()
    overrides = {}
    for item in args.overrides:
        key, sep, value = item.partition("=")
        if not sep:
            p.error(f"bad --set {item!r}: expected FIELD=VALUE")
        overrides[key] = ast.literal_eval(value)
    rows = [run(args.episodes, k, overrides, args.pose_net) for k in args.estimators]
    for r in rows:
        print(json.dumps(r), file=sys.stderr)
    out = {"command": "benchmarks/pose_estimator.py " + " ".join(sys.argv[1:]),
           "episodes": args.episodes, "rows": rows}
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
