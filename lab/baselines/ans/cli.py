"""`lab train --agent ans`: the flags of `lab train` that ANS takes, and the run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lab.cli_errors import CLIError, check_output_dir


def run_train(args: argparse.Namespace, learned_estimator: Callable[[], Any],
              vectorise: Callable[[list], Any] | None = None) -> int:
    """Train ANS from `lab train`'s parsed flags (--goals, --episodes, --max-minutes, --seed,
    --noise, --pose-estimator, --set model|ppo|train.FIELD=V, --out, --resume, --actors,
    --ray-address); --config, NTS's, is refused. ``learned_estimator()`` builds the learned
    pose estimator's env factory (lab.nts's), called only when the run trains under noise
    with it. ``vectorise``: the caller's env thunks -> VectorEnv for ``--actors K`` or
    ``--ray-address`` (lab.nts builds it on Ray: baselines do not import the toolkit; K envs
    at least, one share each); None: the envs step in this process."""
    from lab.baselines.ans.checkpoint import ANSCheckpointError
    from lab.baselines.ans.config import ConfigError, config_from_sets
    from lab.baselines.ans.trainer import train
    from lab.overrides import OverrideError, parse_sets
    from lab.paths import lab_home

    if args.config != "small":
        raise CLIError("--config is an NTS option; lab train --agent ans does not take it")
    if (args.actors != 1 or args.ray_address is not None) and vectorise is None:
        raise CLIError("--actors / --ray-address: this caller gives no way to step the envs "
                       "elsewhere")
    if args.episodes is not None and not 1 <= args.episodes <= 100_000:
        raise CLIError(f"--episodes must be in [1, 100000], got {args.episodes}")
    if args.max_minutes is not None and not 0 <= args.max_minutes <= 10_000:
        raise CLIError(f"--max-minutes must be in [0, 10000], got {args.max_minutes}")
    out = Path(args.out or lab_home() / "runs" / f"ans{args.goals}")
    check_output_dir(out, "--out")
    if args.resume and not (out / "last.npz").is_file():
        raise CLIError(f"--resume: no checkpoint {out / 'last.npz'} to resume from")
    try:
        sets = parse_sets(args.overrides)
        flagged = {"goals", "episodes", "max_minutes", "seed", "noise", "pose_estimator"}
        taken = sorted(flagged & {f for fields in sets.values() for f in fields})
        if taken:
            raise CLIError(f"--set {taken[0]}: use its own option of lab train")
        cfg = config_from_sets(sets, goals=args.goals, episodes=args.episodes,
                               max_minutes=args.max_minutes, seed=args.seed,
                               noise=args.noise or None, pose_estimator=args.pose_estimator)
        if args.actors > cfg.num_envs:  # every actor steps a share of the envs
            raise CLIError(f"--actors {args.actors} needs at least {args.actors} envs, got "
                           f"train.num_envs={cfg.num_envs} (--set train.num_envs=N)")
        learned = (learned_estimator() if cfg.noise and cfg.pose_estimator == "learned"
                   else None)
        summary = train(cfg, out, resume=args.resume, progress=True, pose_estimator=learned,
                        vectorise=vectorise)
    except (ConfigError, ANSCheckpointError, OverrideError) as e:
        raise CLIError(str(e)) from None
    print(json.dumps(summary, indent=1))
    return 0
