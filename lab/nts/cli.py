"""`lab train`: train an NTS agent on the `train` split (progress bar, JSON lines, PNG, checkpoints)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lab.cli_errors import CLIError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train an NTS agent on the train split",
        description="Train Neural Tree Search on the train split. Writes metrics.jsonl, "
        "curve.png, last.npz (resumable) and agent.ckpt (for --checkpoint) to --out.",
    )
    p.add_argument("--config", default="small", choices=["small", "paper"],
                   help="model/search/training preset (default: small)")
    p.add_argument("--goals", type=int, default=10, choices=[4, 10],
                   help="goal grid G (G x G goal cells; default 10)")
    p.add_argument("--episodes", type=int, default=30,
                   help="training episodes (default 30, the paper's budget)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="wall-time budget; stop after the episode that passes it")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: $LAB_HOME/runs/nts<G>-<config>)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.npz")
    p.add_argument("--warm-start", type=int, default=0, metavar="STEPS",
                   help="supervised SLAM-head + policy-prior updates on frontier/random "
                   "rollouts before self-play (the lab's departure from the paper; default 0)")
    p.add_argument("--warm-start-policy", type=float, default=1.0, metavar="W",
                   help="weight of the frontier-imitation prior in the warm start (default 1)")
    p.add_argument("--warm-start-mode", default="slam", choices=["slam", "demos"],
                   help="slam: SLAM head + prior on baseline frames; demos: the full NTS loss "
                   "on frontier demonstrations kept in the replay (default slam)")
    p.add_argument("--warm-start-episodes", type=int, default=10, metavar="N",
                   help="baseline rollouts for the warm start (default 10)")
    p.add_argument("--noise", action="store_true",
                   help="train under ANS's actuation and pose-sensor noise (the SLAM head "
                   "learns the true pose from the drifting sensor)")
    p.add_argument("--pose-estimator", action="store_true",
                   help="with --noise: the env's scan-matching pose estimator (lab.sim.scanmatch)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="any other NTS setting, e.g. --set obstacle_pos_weight=3 (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--actors", type=int, default=1,
                   help="self-play actor processes on Ray (default 1: in this process; "
                   ">= 2 without --ray-address starts a local loopback Ray runtime)")
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="join this Ray cluster for the actors (the learner stays here)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lab.agent import CheckpointError
    from lab.agent.ray_runtime import RayStartError
    from lab.nts.config import ConfigError, parse_overrides
    from lab.nts.trainer import train
    from lab.paths import lab_home

    if not 1 <= args.episodes <= 1000:
        raise CLIError(f"--episodes must be in [1, 1000], got {args.episodes}")
    if not 1 <= args.actors <= 1024:
        raise CLIError(f"--actors must be in [1, 1024], got {args.actors}")
    if args.ray_address is not None:
        from lab.agent.ray_runtime import RayStartError, preflight

        try:
            preflight(args.ray_address)  # seconds, before the model is built
        except RayStartError as e:
            raise CLIError(str(e)) from None
    out = args.out or lab_home() / "runs" / f"nts{args.goals}-{args.config}"
    if args.resume and not (Path(out) / "last.npz").is_file():
        raise CLIError(f"--resume: no checkpoint {Path(out) / 'last.npz'} to resume from")
    if args.pose_estimator and not args.noise:
        raise CLIError("--pose-estimator refines a noisy pose: add --noise")
    try:
        if not 0 <= args.warm_start <= 100_000 or args.warm_start_policy < 0:
            raise CLIError("--warm-start must be in [0, 100000] and --warm-start-policy >= 0")
        if not 1 <= args.warm_start_episodes <= 1000:
            raise CLIError(f"--warm-start-episodes must be in [1, 1000], got "
                           f"{args.warm_start_episodes}")
        flags = {"seed": args.seed, "warm_start_steps": args.warm_start,
                 "warm_start_policy_weight": args.warm_start_policy,
                 "warm_start_mode": args.warm_start_mode,
                 "warm_start_episodes": args.warm_start_episodes, "noise": bool(args.noise),
                 "pose_estimator": bool(args.pose_estimator)}
        overrides = parse_overrides(args.overrides)
        taken = sorted(set(overrides) & (set(flags) | {"name", "goals", "episodes",
                                                        "max_minutes"}))
        if taken:  # the flag would silently win
            raise CLIError(f"--set {taken[0]}: use its own option of lab train")
        config = {"name": args.config, **overrides, **flags}
        summary = train(config, out, resume=args.resume, goals=args.goals,
                        episodes=args.episodes, progress=True, max_minutes=args.max_minutes,
                        actors=args.actors, ray_address=args.ray_address)
    except (ConfigError, CheckpointError, RayStartError) as e:
        raise CLIError(str(e)) from None
    print(json.dumps(summary, indent=1))
    return 0
