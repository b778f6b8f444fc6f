"""`lab eval`: agents on the same episodes, one table, paired comparisons, JSON and a plot."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from lab.cli_errors import CLIError
from lab.limits import MAX_EPISODE_STEPS, MAX_EPISODES, MAX_GOALS
from lab.scenes.generator import SPLITS


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval", help="evaluate agents' coverage on the same episodes (table, JSON, plot)",
        description="Run each agent on the same episodes (episode i: the i-th scene, seed "
        "seed + i) and print one table with standard errors; --compare A B adds their paired "
        "difference. docs/results.md has the commands behind every published figure.")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--agent", default=None,
                     help="one agent: random, frontier, utility, nts (with --goals/--checkpoint), "
                     "nts10, nts4, ans (Active Neural SLAM's global policy) or an NTS or ANS "
                     "checkpoint file (default: frontier)")
    who.add_argument("--agents", nargs="+", default=None, metavar="AGENT",
                     help="several agents, each on the same episodes; an NTS agent may carry "
                     "its own search settings, e.g. nts10:stale_window=0 or "
                     "nts10:num_simulations=1,max_considered=1")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--split", default=None, choices=tuple(SPLITS),
                       help="the first --episodes scenes of a split (default: val; hard-*: "
                       "150-400 m^2 complexes that 1000 steps cannot finish)")
    where.add_argument("--scenes", nargs="+", default=None, metavar="SCENE",
                       help="split names, bundled or user scene names, or files that `lab "
                       "scenes import` accepts (--episodes episodes each)")
    p.add_argument("--episodes", type=int, default=5,
                   help="episodes per scene; for a split, that many of its scenes (default 5)")
    p.add_argument("--seed", type=int, default=0, help="episode i uses seed + i")
    p.add_argument("--goals", type=int, default=None, help="G of the G x G goal grid (default 10)")
    p.add_argument("--checkpoint", default=None, help="the NTS checkpoint for --agent nts")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="search.FIELD=VALUE",
                   help="NTS agents act with this search setting (policy, num_simulations, "
                   "max_considered, temperature, planner_map, stale_window, utility_prior); "
                   "repeatable")
    p.add_argument("--max-steps", type=int, default=1000, help="episode length (default 1000)")
    p.add_argument("--noise", action="store_true",
                   help="ANS's actuation and sensor noise; every agent refines its odometry "
                   "with its own pose estimator (see --pose-estimator)")
    add_pose_estimator_arguments(p)
    p.add_argument("--compare", nargs=2, action="append", default=[], metavar=("A", "B"),
                   help="the paired difference A - B (both among --agents); repeatable")
    p.add_argument("--json", dest="json_path", type=Path, default=None, help="write the JSON here")
    p.add_argument("--plot", type=Path, default=None, help="write the coverage-curve PNG here")
    p.set_defaults(func=run)


def add_pose_estimator_arguments(p: argparse.ArgumentParser) -> None:
    """``--pose-estimator none|scan|learned|true`` and ``--pose-net CKPT`` (resolved per agent
    with `pose_estimators`, built with `estimator_option`)."""
    p.add_argument("--pose-estimator", default=None, metavar="none|scan|learned|true",
                   help="with --noise, what refines every agent's odometry at every step "
                        "(default: each agent's own, NTS and ANS the learned frame-to-frame "
                        "estimator of lab.nts.pose_net, random, frontier and utility the scan "
                        "matcher of lab.sim.scanmatch): none (the raw odometry, an ablation), "
                        "scan, learned, or true (map with the true pose: the bound a perfect "
                        "estimator gives) for all agents")
    p.add_argument("--pose-net", default=None,
                   help="pose net checkpoint for the learned estimator (default: shipped)")


def check_pose_estimator(kind: str | None, noise: bool) -> None:
    """CLIError for an unknown ``--pose-estimator`` name, or any given without --noise."""
    from lab.evaluation.registry import POSE_ESTIMATORS

    if kind is not None and kind not in POSE_ESTIMATORS:
        raise CLIError(f"--pose-estimator: unknown pose estimator {kind!r}; choose one of "
                       f"{', '.join(POSE_ESTIMATORS)}")
    if kind is not None and not noise:
        raise CLIError("--pose-estimator only has a drifting pose to refine with --noise")


def pose_estimators(names: list[str], kind: str | None, noise: bool) -> dict[str, str | None]:
    """Per agent spec (``nts10:stale_window=0`` too), the pose estimator it acts with: None
    without noise (nothing drifts), else ``kind`` when given, else the agent's own
    (`lab.evaluation.registry.default_pose_estimator`)."""
    from lab.evaluation.registry import default_pose_estimator

    if not noise:
        return {spec: None for spec in names}
    return {spec: kind or default_pose_estimator(spec.partition(":")[0]) for spec in names}


def estimator_option(kind: str | None, path: str | Path | None = None):
    """The env's ``pose_estimator`` for a choice: None or "none" -> False (odometry alone),
    "scan" -> True (`lab.sim.scanmatch`), "true" -> "true" (the true pose), "learned" ->
    `lab.nts.pose_net.learned_estimator(path)`. The network is imported only for "learned"."""
    from lab.evaluation.registry import POSE_ESTIMATORS

    if kind is not None and kind not in POSE_ESTIMATORS:
        raise ValueError(f"unknown pose estimator {kind!r}; choose one of "
                         f"{', '.join(POSE_ESTIMATORS)}")
    if kind != "learned":
        if path is not None:
            raise ValueError("a pose net checkpoint needs --pose-estimator learned")
        return "true" if kind == "true" else kind == "scan"
    from lab.nts.pose_net import learned_estimator

    return learned_estimator(path)


def agent_spec(spec: str) -> tuple[str, dict]:
    """``"nts10:stale_window=0,max_considered=4"`` -> ("nts10", {"stale_window": 0,
    "max_considered": 4}); a plain name has no settings."""
    from lab.overrides import OverrideError, parse_sets

    name, sep, rest = spec.partition(":")
    if not sep:
        return spec, {}
    try:
        return name, parse_sets([f"search.{kv}" for kv in rest.split(",")]).get("search", {})
    except OverrideError as e:
        raise CLIError(f"agent {spec!r}: {e}") from None


def _check(args: argparse.Namespace) -> tuple[list[str], dict]:
    """The agent names and the search settings, or CLIError before any work."""
    from lab.overrides import OverrideError, parse_sets

    names = args.agents or [args.agent or "frontier"]
    if len(set(names)) != len(names):
        raise CLIError("--agents: each agent once")
    if not 1 <= args.episodes <= MAX_EPISODES:
        raise CLIError(f"--episodes must be in [1, {MAX_EPISODES}], got {args.episodes}")
    if not 1 <= args.max_steps <= MAX_EPISODE_STEPS:
        raise CLIError(f"--max-steps must be in [1, {MAX_EPISODE_STEPS}], got {args.max_steps}")
    check_pose_estimator(args.pose_estimator, args.noise)
    if args.pose_net is not None and not args.noise:
        raise CLIError("--pose-net: the learned pose estimator only runs with --noise")
    if args.goals is not None and not 1 <= args.goals <= MAX_GOALS:
        raise CLIError(f"--goals must be in [1, {MAX_GOALS}], got {args.goals}")
    for a, b in args.compare:
        missing = [n for n in (a, b) if n not in names]
        if missing:
            raise CLIError(f"--compare {a} {b}: {missing[0]} is not among the agents")
    try:
        sets = parse_sets(args.overrides)
    except OverrideError as e:
        raise CLIError(str(e)) from None
    if set(sets) - {"search"}:
        raise CLIError(f"--set {sorted(set(sets) - {'search'})[0]}.*: lab eval sets only "
                       "search.* (the agent's training settings are its checkpoint's)")
    return names, sets.get("search", {})


def run(args: argparse.Namespace) -> int:
    from lab.evaluation.compare import describe, paired, row, table
    from lab.evaluation.evaluate import evaluate
    from lab.evaluation.plot import plot_curves
    from lab.evaluation.registry import is_nts, make_agent

    names, search = _check(args)
    kinds = pose_estimators(names, args.pose_estimator, args.noise)
    if args.pose_net is not None and "learned" not in kinds.values():
        raise CLIError("--pose-net: no agent uses the learned pose estimator (NTS agents do "
                       "by default; or --pose-estimator learned)")
    # each estimator built once (the learned one reads its checkpoint here, before any episode)
    built = {k: estimator_option(k, args.pose_net if k == "learned" else None)
             for k in set(kinds.values())}
    scenes = args.scenes or [args.split or "val"]
    agents = {}
    for spec in names:
        name, own = agent_spec(spec)
        agents[spec] = make_agent(name, goals=args.goals, seed=args.seed,
                                  checkpoint=args.checkpoint,
                                  search={**search, **own} if is_nts(name) else own)
    results = {}
    for name, agent in agents.items():
        def progress(done: int, total: int, name: str = name) -> None:
            print(f"\r{name}: episode {done}/{total}", end="", file=sys.stderr, flush=True)

        # `none` is the raw odometry: no agent's own correction either (NTS's SLAM head)
        results[name] = evaluate(agent, scenes, episodes=args.episodes, seed=args.seed,
                                 max_steps=args.max_steps, progress=progress,
                                 env_kwargs={"noise": bool(args.noise),
                                             "pose_estimator": built[kinds[name]]},
                                 pose_correction=kinds[name] != "none")
        results[name]["pose_estimator"] = kinds[name]
        print(file=sys.stderr)
    rows = [{**row(n, r), "pose_estimator": kinds[n]} for n, r in results.items()]
    comparisons = [paired(a, results[a], b, results[b]) for a, b in args.compare]
    if len(names) == 1:
        for e in results[names[0]]["episodes"]:
            print(f"{e['scene']:>20s} seed {e['seed']:4d}: {e['coverage_m2']:7.2f} m^2  "
                  f"{e['coverage_ratio']:.3f}")
    print(table(rows, args.max_steps))
    for c in comparisons:
        print(describe(c))
    out = {"command": shlex.join(["lab", *getattr(args, "argv", [])]),
           "scenes": scenes, "episodes": args.episodes, "seed": args.seed,
           "max_steps": args.max_steps, "noise": bool(args.noise),
           "pose_estimator": args.pose_estimator, "pose_estimators": kinds, "search": search,
           "rows": rows, "comparisons": comparisons, "agents": results}
    if args.json_path:
        args.json_path.parent.mkdir(parents=True, exist_ok=True)
        args.json_path.write_text(json.dumps(out, indent=1) + "\n")
    if args.plot:
        plot_curves(list(results.values()), args.plot)
    return 0
