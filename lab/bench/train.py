"""Training pace: NTS self-play + learning through lab.agent's loop, per minute and by share.

After warm-up (search and update compiled, and the updates owed for the decisions taken
before the first episodes ended caught up with) the loop runs for
``--seconds``; the figures are the differences of `LoopStats` over that window:
decisions_per_min, updates_per_min, samples_per_min (updates x batch), and the shares of
wall time spent acting, learning and waiting (the rest: hooks, checkpoints, logs).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

PACE_KEYS = ("decisions_per_min", "updates_per_min", "samples_per_min", "acting_share",
             "learning_share", "waiting_share")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default="small", choices=["small", "paper"])
    p.add_argument("--goals", type=int, default=10, choices=[4, 10])
    p.add_argument("--seconds", type=float, default=120.0, help="measured window after warm-up")
    p.add_argument("--num-envs", type=int, default=None, help="self-play envs (default: config)")
    p.add_argument("--max-steps", type=int, default=1000, help="low-level steps per episode")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="any other NTS setting, e.g. --set train.replay_ratio=1.0 (repeatable)")
    p.add_argument("--warmup-timeout-s", type=float, default=900.0,
                   help="give up if the first update has not happened by then")
    p.add_argument("--actors", type=int, nargs="+", default=None, metavar="N",
                   help="also measure self-play on N Ray actors (each N, learning on and off) "
                   "into by_actors")
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="run the --actors rows on this cluster (default: a local runtime)")


def _overrides(items: list[str]) -> dict[str, Any]:
    from lab.cli_errors import CLIError
    from lab.nts.config import ConfigError, flatten_sections
    from lab.overrides import OverrideError, parse_sets

    try:
        return flatten_sections(parse_sets(items))
    except (ConfigError, OverrideError) as e:
        raise CLIError(str(e)) from None


def _diff(a: dict, b: dict) -> dict:
    return {k: b[k] - a[k] for k in b}


def measure(cfg: Any, seconds: float, *, learning: bool = True, max_steps: int = 1000,
            warmup_timeout_s: float = 900.0, actors: int = 1,
            ray_address: str | None = None) -> dict:
    """One measured run of `cfg` (an NTSConfig) -> the pace row (see PACE_KEYS).

    learning=False sets the replay ratio to 0 (acting alone). The warm start is skipped: the
    pace is self-play's. The warm-up ends with the first update (learning) or the first
    decision round (acting alone). actors/ray_address: self-play
    on Ray (`lab.nts.trainer.make_loop`; ray_address "local" puts even one actor on Ray)."""
    import dataclasses

    from lab.agent import TrainControl
    from lab.nts.trainer import make_loop, pace

    if not learning:
        cfg = dataclasses.replace(cfg, replay_ratio=0.0)
    cfg = dataclasses.replace(cfg, episodes=1000, max_minutes=10_000.0, warm_start_steps=0)
    control = TrainControl()
    window: dict[str, Any] = {}
    finished = threading.Event()
    with tempfile.TemporaryDirectory(prefix="lab-bench-train-") as tmp:
        loop, hooks = make_loop(cfg, Path(tmp), control=control, log=lambda r: None,
                                records=[], max_steps=max_steps, actors=actors,
                                ray_address=ray_address)

        def watch() -> None:
            end = time.monotonic() + warmup_timeout_s
            u = loop.cfg.updates_per_call
            # warm: compiled, and past the catch-up on the first episodes' decisions
            warm = (lambda: loop.stats.updates > 0 and loop.backlog <= 2 * u) if learning else (
                lambda: loop.stats.decisions > 0)
            while not warm() and not finished.is_set():
                if time.monotonic() > end:
                    window["error"] = f"no {'update' if learning else 'decision'} within " \
                                      f"{warmup_timeout_s:.0f} s"
                    control.stop()
                    return
                time.sleep(0.05)
            if finished.is_set():
                return
            window["start"] = loop.stats.snapshot()
            window["busy0"] = getattr(loop.acting, "busy_s", None)
            if not finished.wait(seconds):
                window["end"] = loop.stats.snapshot()
                window["busy1"] = getattr(loop.acting, "busy_s", None)
            control.stop()

        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        try:
            loop.run()
        finally:
            finished.set()
            control.stop()
            watcher.join()
            hooks.bar.close()
            loop.acting.close()
    if "error" in window:
        raise RuntimeError(window["error"])
    if "end" not in window:
        raise RuntimeError("the training loop ended before the measured window did")
    row = pace(_diff(window["start"], window["end"]), learner_batch=cfg.batch_size)
    overlap = bool(getattr(loop.acting, "overlap", False))
    if overlap and window.get("busy1") is not None:
        # the envs stepped in a background thread meanwhile (acting_share is then the time
        # the learner waited for a round)
        row["background_acting_share"] = round(
            (window["busy1"] - window["busy0"]) / max(row["wall_s"], 1e-9), 4)
    row.update(learning=learning, overlap_acting=overlap, num_envs=loop.acting.num_envs,
               batch_size=cfg.batch_size, updates_per_call=loop.cfg.updates_per_call,
               compiles=loop.learner.compiles)
    return row


def run(args: argparse.Namespace) -> dict:
    import jax

    from lab.cli_errors import CLIError
    from lab.nts.config import ConfigError, make_config

    try:
        cfg = make_config({"name": args.config, **_overrides(args.set)}, goals=args.goals,
                          num_envs=args.num_envs)
    except ConfigError as e:
        raise CLIError(str(e)) from None
    if args.seconds <= 0:
        raise CLIError(f"--seconds must be > 0, got {args.seconds}")
    load_before = os.getloadavg()[0]
    if args.actors:
        by_actors = _by_actors(cfg, args)
        row = by_actors[0]["row"]
    else:
        row = measure(cfg, args.seconds, learning=True, max_steps=args.max_steps,
                      warmup_timeout_s=args.warmup_timeout_s)
    out = {
        **{k: round(float(row[k]), 4) for k in PACE_KEYS},
        "learning": True,
        "backend": jax.default_backend(),
        "device": str(jax.devices()[0]),
        "config": cfg.name,
        "goals": cfg.goals,
        "num_envs": row["num_envs"],
        "batch_size": row["batch_size"],
        "updates_per_call": row["updates_per_call"],
        "learner_compiles": row["compiles"],
        "overlap_acting": row["overlap_acting"],
        **({"background_acting_share": row["background_acting_share"]}
           if "background_acting_share" in row else {}),
        "seconds": round(float(row["wall_s"]), 2),
        "load_average": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        "cpu_count": os.cpu_count(),
    }
    if args.actors:  # the top-level figures are then those of the first by_actors row
        out["by_actors"] = [{k: v for k, v in r.items() if k != "row"} for r in by_actors]
    return out


def _by_actors(cfg: Any, args: argparse.Namespace) -> list[dict]:
    """Each N of --actors with learning on, then off, all on one Ray runtime (started here,
    unless --ray-address joins one) -> rows {actors, learning, decisions_per_min, ...}."""
    from lab.agent.ray_runtime import RayStartError, connect, preflight
    from lab.cli_errors import CLIError

    if any(not 1 <= n <= 64 for n in args.actors):
        raise CLIError(f"--actors must be in [1, 64], got {args.actors}")
    try:
        preflight(args.ray_address)
        owns = connect(args.ray_address, max(args.actors))
    except RayStartError as e:
        raise CLIError(str(e)) from None
    rows = []
    try:
        for n in args.actors:
            for learning in (True, False):
                row = measure(cfg, args.seconds, learning=learning, max_steps=args.max_steps,
                              warmup_timeout_s=args.warmup_timeout_s, actors=n,
                              ray_address=args.ray_address or "local")
                rows.append({"actors": n, "learning": learning, "transport": "ray",
                             "envs_per_actor": row["num_envs"] // n,
                             **{k: round(float(row[k]), 4) for k in PACE_KEYS},
                             "seconds": round(float(row["wall_s"]), 2),
                             "load_average": round(os.getloadavg()[0], 2), "row": row})
                print(json.dumps({k: v for k, v in rows[-1].items() if k != "row"}),
                      file=sys.stderr, flush=True)
    finally:
        if owns:
            import ray

            ray.shutdown()
    return rows
