"""`lab train`: train an NTS agent (or, with ``--agent ans``, the ANS global policy) on the
`train` split (progress bar, JSON lines, PNG, checkpoints)."""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

from lab.cli_errors import CLIError, check_output_dir


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train an NTS agent (or ANS's global policy) on the train split",
        description="Train Neural Tree Search on the train split; with no flags, the shipped "
        "recipe (--agent ans: Active Neural SLAM's global policy by PPO instead, writing "
        "metrics.jsonl, ans.ckpt and last.npz). Writes metrics.jsonl, curve.png, last.npz "
        "(resumable), agent.ckpt (for --checkpoint) and TensorBoard events (tb/: tensorboard "
        "--logdir OUT) to --out. "
        "docs/training.md lists the settings.",
    )
    p.add_argument("--agent", default="nts", choices=["nts", "ans"],
                   help="nts (default): Neural Tree Search; ans: Active Neural SLAM's global "
                   "policy by PPO (lab.baselines.ans; docs/training.md)")
    p.add_argument("--config", default="small", choices=["small", "paper"],
                   help="preset (default: small, the shipped recipe)")
    p.add_argument("--goals", type=int, default=10, choices=[4, 10],
                   help="goal grid G (G x G goal cells; default 10)")
    p.add_argument("--episodes", type=int, default=None,
                   help="self-play episodes (default: the preset's, 300 for small)")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="wall-time budget, warm start included; stop after the episode that "
                   "passes it (default: the preset's, 30 for small)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    p.add_argument("--noise", action="store_true",
                   help="train under ANS's actuation and pose-sensor noise (the SLAM head "
                   "learns the true pose from the drifting sensor)")
    p.add_argument("--pose-estimator", default=None, metavar="none|scan|learned",
                   help="with --noise, what refines the odometry at every step: learned (the "
                   "default: the frame-to-frame estimator of lab.nts.pose_net, NTS's own, as "
                   "lab eval --noise gives NTS agents), scan (the scan matcher of "
                   "lab.sim.scanmatch) or none (the raw odometry)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.FIELD=VALUE",
                   help="any other setting, e.g. --set train.warm_start_steps=0 or --set "
                   "loss.discount=0.97 (sections: model, search, loss, train; repeatable)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: $LAB_HOME/runs/nts<G>-<config>)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.npz")
    p.add_argument("--actors", type=int, default=1,
                   help="self-play actor processes on Ray (default 1: in this process; "
                   ">= 2 without --ray-address starts a local loopback Ray runtime; --agent "
                   "ans: processes stepping its envs, at most train.num_envs)")
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="join this Ray cluster for the actors (the learner stays here)")
    p.set_defaults(func=run)


# Settings with a flag of their own: --set would silently lose to the flag.
FLAGGED = {"goals", "episodes", "max_minutes", "seed", "noise", "pose_estimator"}


def config_from_args(args: argparse.Namespace) -> dict:
    """The train config dict (`lab.nts.make_config`) from the flags and ``--set`` items."""
    from lab.nts.config import flatten_sections
    from lab.overrides import parse_sets

    overrides = flatten_sections(parse_sets(args.overrides))
    taken = sorted(set(overrides) & FLAGGED)
    if taken:
        raise CLIError(f"--set {taken[0]}: use its own option of lab train")
    config = {"name": args.config, **overrides, "seed": args.seed, "noise": bool(args.noise)}
    if args.pose_estimator is not None:  # else noise brings NTS's own (make_config)
        config["pose_estimator"] = args.pose_estimator
    return config


def run(args: argparse.Namespace) -> int:
    from lab.agent import CheckpointError
    from lab.agent.ray_runtime import RayStartError
    from lab.nts.config import ConfigError
    from lab.nts.trainer import train
    from lab.overrides import OverrideError
    from lab.paths import lab_home

    if args.pose_estimator is not None:
        from lab.nts.config import TRAIN_POSE_ESTIMATORS

        if args.pose_estimator not in TRAIN_POSE_ESTIMATORS:
            raise CLIError(f"--pose-estimator: unknown pose estimator {args.pose_estimator!r}; "
                           f"choose one of {', '.join(TRAIN_POSE_ESTIMATORS)}")
        if not args.noise:
            raise CLIError("--pose-estimator refines a noisy pose: add --noise")
    if not 1 <= args.actors <= 1024:
        raise CLIError(f"--actors must be in [1, 1024], got {args.actors}")
    if args.ray_address is not None:
        from lab.agent.ray_runtime import preflight

        try:
            preflight(args.ray_address)  # seconds, before the model is built
        except RayStartError as e:
            raise CLIError(str(e)) from None
    if getattr(args, "agent", "nts") == "ans":
        return _run_ans(args)
    if args.episodes is not None and not 1 <= args.episodes <= 1000:
        raise CLIError(f"--episodes must be in [1, 1000], got {args.episodes}")
    out = args.out or lab_home() / "runs" / f"nts{args.goals}-{args.config}"
    check_output_dir(out, "--out")
    if args.resume and not (Path(out) / "last.npz").is_file():
        raise CLIError(f"--resume: no checkpoint {Path(out) / 'last.npz'} to resume from")
    try:
        config = config_from_args(args)
        summary = train(config, out, resume=args.resume, goals=args.goals,
                        episodes=args.episodes, progress=True, max_minutes=args.max_minutes,
                        actors=args.actors, ray_address=args.ray_address)
    except (ConfigError, CheckpointError, RayStartError, OverrideError) as e:
        raise CLIError(str(e)) from None
    print(json.dumps(summary, indent=1))
    return 0


def _run_ans(args: argparse.Namespace) -> int:
    """`lab train --agent ans`: lab.baselines.ans's run with what it may not import itself,
    NTS's learned pose estimator and, for --actors K > 1 or --ray-address, its envs stepped
    in K Ray actor processes (`lab.agent.ray_vector_env`; K x 1 CPU on a local loopback
    runtime without an address), the PPO learner staying in this one."""
    from lab.agent.ray_runtime import RayStartError
    from lab.agent.ray_vector_env import RayVectorEnv, RayVectorEnvError
    from lab.baselines.ans.cli import run_train
    from lab.nts.envs import env_pose_estimator

    vectorise = None
    if args.actors > 1 or args.ray_address is not None:
        vectorise = functools.partial(RayVectorEnv, num_actors=args.actors,
                                      address=args.ray_address)
    try:
        return run_train(args, lambda: env_pose_estimator("learned"), vectorise)
    except (RayStartError, RayVectorEnvError) as e:
        raise CLIError(str(e)) from None
