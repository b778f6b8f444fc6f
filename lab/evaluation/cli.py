"""`lab eval`: coverage of an agent over scenes and seeds (JSON and a curve plot)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="evaluate an agent's coverage (JSON, coverage-curve plot)")
    p.add_argument("--agent", default="frontier", choices=("random", "frontier", "nts"))
    p.add_argument(
        "--scenes",
        nargs="+",
        default=["val"],
        metavar="SCENE",
        help="split names (train/val/test), bundled or user scene names, or files "
        "that `lab scenes import` accepts (default: val)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=5,
        help="episodes per scene; for a split, that many of its scenes (default 5)",
    )
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    p.add_argument("--goals", type=int, default=None, help="G of the G x G goal grid (default 10)")
    p.add_argument("--checkpoint", default=None, help="NTS checkpoint (default: the shipped one)")
    p.add_argument("--max-steps", type=int, default=1000, help="episode length (default 1000)")
    p.add_argument("--noise", action="store_true", help="ANS's actuation and sensor noise")
    add_pose_estimator_arguments(p)
    p.add_argument("--json", dest="json_path", type=Path, default=None, help="write the JSON here")
    p.add_argument("--plot", type=Path, default=None, help="write the coverage-curve PNG here")
    p.set_defaults(func=run)


POSE_ESTIMATORS = ("scan", "learned", "learned+scan", "true")


def add_pose_estimator_arguments(p: argparse.ArgumentParser) -> None:
    """``--pose-estimator [scan|learned|learned+scan|true]`` and ``--pose-net CKPT`` (read with
    `estimator_option`)."""
    p.add_argument("--pose-estimator", nargs="?", const="scan", default=None,
                   choices=POSE_ESTIMATORS,
                   help="with --noise: refine the odometry at every step, by scan matching "
                        "(scan, the default; lab.sim.scanmatch), the learned frame-to-frame "
                        "estimator (learned; lab.nts.pose_net), both in turn (learned+scan), or "
                        "the true pose (true: no robot's estimator, the bound a perfect one "
                        "gives)")
    p.add_argument("--pose-net", default=None,
                   help="pose net checkpoint for --pose-estimator learned (default: shipped)")


def estimator_option(kind: str | None, path: str | Path | None = None):
    """The env's ``pose_estimator`` for a CLI choice: None -> False (odometry alone), "scan"
    -> True (`lab.sim.scanmatch`), "true" -> "true" (the true pose), "learned" ->
    `lab.nts.pose_net.learned_estimator(path)`, "learned+scan" -> the learned estimate refined
    by scan matching (`lab.sim.framematch.FrameThenScan`). The network is imported only for the
    learned ones."""
    if kind is not None and kind not in POSE_ESTIMATORS:
        raise ValueError(f"unknown pose estimator {kind!r}; choose one of "
                         f"{', '.join(POSE_ESTIMATORS)}")
    if kind in (None, "scan", "true"):
        if path is not None:
            raise ValueError("a pose net checkpoint needs --pose-estimator learned")
        return "true" if kind == "true" else kind == "scan"
    from lab.nts.pose_net import learned_estimator
    from lab.sim.framematch import FrameThenScan

    make = learned_estimator(path)
    if kind == "learned+scan":
        return lambda: FrameThenScan(make())
    return make


def run(args: argparse.Namespace) -> int:
    from lab.evaluation.evaluate import EPISODE_KEYS, evaluate
    from lab.evaluation.plot import plot_curves
    from lab.evaluation.registry import make_agent

    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps must be at least 1, got {args.max_steps}")
    if args.pose_estimator and not args.noise:
        raise ValueError("--pose-estimator only has a drifting pose to refine with --noise")
    if args.goals is not None and args.goals < 1:
        raise ValueError(f"--goals must be at least 1, got {args.goals}")
    estimator = estimator_option(args.pose_estimator, args.pose_net)
    agent = make_agent(args.agent, goals=args.goals, seed=args.seed, checkpoint=args.checkpoint)

    def progress(done: int, total: int) -> None:
        print(f"\r{args.agent}: episode {done}/{total}", end="", file=sys.stderr, flush=True)

    result = evaluate(
        agent,
        args.scenes,
        episodes=args.episodes,
        seed=args.seed,
        max_steps=args.max_steps,
        env_kwargs={"noise": bool(args.noise), "pose_estimator": estimator},
        progress=progress,
    )
    print(file=sys.stderr)
    for e in result["episodes"]:
        print(
            f"{e['scene']:>20s} seed {e['seed']:4d}: {e['coverage_m2']:7.2f} m^2  "
            f"{e['coverage_ratio']:.3f}"
        )
    print(
        f"{result['agent']}: mean coverage {result['mean_coverage_ratio']:.3f} "
        f"(std {result['std_coverage_ratio']:.3f}), {result['mean_coverage_m2']:.2f} m^2 "
        f"(std {result['std_coverage_m2']:.2f}) over {len(result['episodes'])} episodes"
    )
    extra = [f"{key} {result[f'mean_{key}']:.3f}" for key in EPISODE_KEYS if f"mean_{key}" in result]
    if extra:
        print(f"{result['agent']}: mean " + ", ".join(extra))
    text = json.dumps(result, indent=2)
    if args.json_path:
        args.json_path.parent.mkdir(parents=True, exist_ok=True)
        args.json_path.write_text(text + "\n")
    if args.plot:
        plot_curves(result, args.plot)
    return 0
