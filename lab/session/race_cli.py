"""`lab race`: two agents on the same scene and seeds, side by side, headless."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lab.evaluation.cli import add_pose_estimator_arguments


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("race", help="race two agents on one scene (coverage at the end and at "
                       "the middle, auc_ratio: a winner on each)")
    p.add_argument(
        "--agents",
        nargs=2,
        required=True,
        metavar=("A", "B"),
        help="nts10, nts4, ans, utility, frontier, random or a checkpoint file, twice",
    )
    p.add_argument("--scene", default=None, help="scene name or file (default: the default scene)")
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i (default 0)")
    p.add_argument("--episodes", type=int, default=1, help="races to run (default 1)")
    p.add_argument("--mode", choices=("decision", "step"), default="step",
                   help="lockstep by decision or by env step (default step)")  # fmt: skip
    p.add_argument("--max-steps", type=int, default=1000, help="episode length (default 1000)")
    p.add_argument("--noise", action="store_true",
                   help="ANS's actuation and sensor noise; each agent refines its odometry "
                   "with its own pose estimator (see --pose-estimator)")
    add_pose_estimator_arguments(p)
    p.add_argument("--json", dest="json_path", type=Path, default=None, help="write the JSON here")
    p.add_argument("--plot", type=Path, default=None, help="write the coverage curves PNG here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lab.cli_errors import CLIError
    from lab.evaluation.cli import check_pose_estimator, estimator_option
    from lab.limits import MAX_EPISODE_STEPS, MAX_EPISODES
    from lab.session.race import Race, race_agent

    if not 1 <= args.episodes <= MAX_EPISODES:
        raise CLIError(f"--episodes must be in [1, {MAX_EPISODES}], got {args.episodes}")
    if not 1 <= args.max_steps <= MAX_EPISODE_STEPS:
        raise CLIError(f"--max-steps must be in [1, {MAX_EPISODE_STEPS}], got {args.max_steps}")
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    check_pose_estimator(args.pose_estimator, args.noise)
    if args.pose_net is not None and not args.noise:
        raise CLIError("--pose-net: the learned pose estimator only runs with --noise")
    scene = _scene(args.scene)
    agents = [race_agent(a, args.seed) for a in args.agents]  # load once, reset per race
    kinds = [lane_estimator(agent, args.pose_estimator) if args.noise else None
             for agent in agents]
    if args.pose_net is not None and "learned" not in kinds:
        raise CLIError("--pose-net: neither agent uses the learned pose estimator")
    lanes = [{"noise": True, "pose_estimator": estimator_option(
        k, args.pose_net if k == "learned" else None)} if k else {} for k in kinds]
    per_agent: list[list[dict]] = [[], []]
    for i in range(args.episodes):
        race = Race(agents, scene, args.seed + i, mode=args.mode,
                    env_kwargs={"max_steps": args.max_steps}, lane_env_kwargs=lanes)
        try:
            verdict = race.run_to_end()
        finally:
            race.close()
        for k, r in enumerate(verdict["agents"]):
            per_agent[k].append(dict(r, seed=args.seed + i, pose_estimator=kinds[k]))
        print(f"race {i + 1}/{args.episodes} (seed {args.seed + i}): {verdict['text']}",
              file=sys.stderr)  # fmt: skip
    result = summarise(per_agent, scene, args)
    print(summary_line(result))
    if args.json_path:
        args.json_path.parent.mkdir(parents=True, exist_ok=True)
        args.json_path.write_text(json.dumps(result, indent=2) + "\n")
    if args.plot:
        from lab.evaluation.plot import plot_curves

        plot_curves(
            [
                {
                    "agent": f"{a['label']} {a['name']}",
                    "mean_coverage_ratio": a["coverage_ratio"],
                    "episodes": [
                        {"curve": e["curve"], "explorable_m2": scene.explorable_m2}
                        for e in a["episodes"]
                    ],
                }
                for a in result["agents"]
            ],
            args.plot,
        )
    return 0


def summarise(per_agent: list[list[dict]], scene, args: argparse.Namespace) -> dict:
    """Per agent: name, label, coverage_ratio (at the end), mid_coverage_ratio (at mid_step)
    and auc_ratio (means over the races), pose_estimator (None without noise; under noise
    also the pose errors at the end, pose_error_m and odometry_pose_error_m), curve (the mean
    m^2 curve), episodes; each count's winner and the race's (`lab.session.race.judge` on the
    means)."""
    import numpy as np

    from lab.session.race import judge

    agents = []
    for runs in per_agent:
        n = min(len(r["curve"]) for r in runs)
        curve = np.mean([r["curve"][:n] for r in runs], axis=0) if n else np.zeros(0)
        agents.append({
            "name": runs[0]["name"],
            "label": runs[0]["label"],
            "coverage_ratio": float(np.mean([r["coverage_ratio"] for r in runs])),
            "coverage_m2": float(np.mean([r["coverage_m2"] for r in runs])),
            "mid_step": runs[0]["mid_step"],
            "mid_coverage_ratio": float(np.mean([r["mid_coverage_ratio"] for r in runs])),
            "auc_ratio": float(np.mean([r["auc_ratio"] for r in runs])),
            "pose_estimator": runs[0].get("pose_estimator"),
            **({k: float(np.mean([r[k] for r in runs]))
                for k in ("pose_error_m", "odometry_pose_error_m")} if "pose_error_m" in runs[0]
               else {}),
            "curve": [round(float(v), 4) for v in curve],
            "episodes": runs,
        })  # fmt: skip
    return {
        "scene": scene.name,
        "seed": args.seed,
        "episodes": args.episodes,
        "mode": args.mode,
        "max_steps": args.max_steps,
        "noise": bool(getattr(args, "noise", False)),
        "agents": agents,
        **judge(agents),
    }


def summary_line(result: dict) -> str:
    """``frontier 99.1 % at step 1000, 80.2 % at step 500, auc_ratio 0.704 vs nts10 ...:
    step 1000 frontier, step 500 nts10, auc_ratio nts10; winner nts10 (2 of 3)``."""
    end, mid = result["max_steps"], result["agents"][0]["mid_step"]
    sides = " vs ".join(
        f"{a['name']} {100 * a['coverage_ratio']:.1f} % at step {end}, "
        f"{100 * a['mid_coverage_ratio']:.1f} % at step {mid}, auc_ratio {a['auc_ratio']:.3f}"
        for a in result["agents"]
    )
    w = result["winners"]
    counts = f"step {end} {w['end']}, step {mid} {w['mid']}, auc_ratio {w['auc_ratio']}"
    final = ("winner: a tie" if result["winner"] == "tie"
             else f"winner {result['winner']} ({max(result['wins'])} of 3)")
    return f"{sides}: {counts}; {final}"


def lane_estimator(agent, kind: str | None) -> str:
    """The pose estimator a racer refines its noisy odometry with: ``kind`` when given, else
    its own (`lab.evaluation.registry`: the learned one for NTS and ANS, the scan matcher for
    the classical agents)."""
    from lab.evaluation.registry import CLASSICAL_POSE_ESTIMATOR, NTS_POSE_ESTIMATOR
    from lab.session.agents import Trainable, agent_name

    if kind is not None:
        return kind
    learned = isinstance(agent, Trainable) or agent_name(agent) == "ans"
    return NTS_POSE_ESTIMATOR if learned else CLASSICAL_POSE_ESTIMATOR


def _scene(ref):
    from lab.scenes import DEFAULT_SCENE, load_scene

    return load_scene(DEFAULT_SCENE if ref is None else ref)
