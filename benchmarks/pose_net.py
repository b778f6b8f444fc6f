"""Train the learned frame-to-frame pose estimator (`lab.nts.pose_net`) and measure it.

    .venv/bin/python benchmarks/pose_net.py --scenes 100 --first 100 --steps 10000 \
        --out lab/assets/checkpoints/pose_net.ckpt --json lab/assets/checkpoints/pose_net.json

Collects one noisy episode (1000 steps) on each of `--scenes` `train` scenes from index
`--first` (two in three driven by the frontier agent, one by the random agent; every matched
low-level step is a pair), holds out the pairs of the last tenth of the scenes, trains the MLP
on the rest and reports the per-axis RMS error (in sensor-noise stds) on the held-out pairs of
the odometry (no correction), of the hand-written argmax readout and of the net. Never on
`val` or `test`: `benchmarks/pose_estimator.py` measures the trained net there.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def _agent(seed: int):
    from lab.baselines import FrontierAgent, RandomAgent

    return RandomAgent(goals=10, seed=seed) if seed % 3 == 0 else FrontierAgent(goals=10,
                                                                               seed=seed)


def _collect(first: int, count: int, max_steps: int, cfg):
    from lab.nts import pose_net as pn
    from lab.scenes import split_scene

    scenes = [split_scene("train", first + i) for i in range(count)]
    return pn.collect(scenes, _agent, seed=first, max_steps=max_steps, cfg=cfg)


def collect(first: int, count: int, max_steps: int, cfg, workers: int):
    """`_collect` over `count` scenes from `first`, split into `workers` processes."""
    from lab.nts import pose_net as pn

    if workers <= 1 or count < 2:
        return _collect(first, count, max_steps, cfg)
    import concurrent.futures as cf
    import multiprocessing as mp

    bounds = np.linspace(first, first + count, min(workers, count) + 1).round().astype(int)
    with cf.ProcessPoolExecutor(len(bounds) - 1, mp_context=mp.get_context("spawn")) as ex:
        parts = list(ex.map(_collect, bounds[:-1].tolist(), np.diff(bounds).tolist(),
                            [max_steps] * len(bounds), [cfg] * len(bounds)))
    return pn.PoseData.concat(parts)


def main(argv: list[str] | None = None) -> int:
    from lab.nts import pose_net as pn
    from lab.sim.framematch import argmax_readout

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=100)
    p.add_argument("--first", type=int, default=100, help="first train scene index")
    p.add_argument("--steps", type=int, default=10000, help="training updates")
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--hidden", type=int, nargs="+", default=[256, 256])
    p.add_argument("--sigma", type=float, default=0.01, help="previous frame's point spread (m)")
    p.add_argument("--max-steps", type=int, default=1000, help="episode length")
    p.add_argument("--workers", type=int, default=2, help="collecting processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True, help="checkpoint to write")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if args.scenes < 2:
        p.error("--scenes must be at least 2 (one tenth is held out)")
    cfg = pn.PoseNetConfig(hidden=tuple(args.hidden), sigma=args.sigma)

    t0 = time.perf_counter()
    n_held = max(1, args.scenes // 10)
    train = collect(args.first, args.scenes - n_held, args.max_steps, cfg, args.workers)
    held = collect(args.first + args.scenes - n_held, n_held, args.max_steps, cfg, args.workers)
    collect_s = time.perf_counter() - t0
    print(f"{len(train)} training pairs, {len(held)} held out ({collect_s:.0f} s)",
          file=sys.stderr)
    t1 = time.perf_counter()
    params = pn.train(train, cfg, steps=args.steps, batch=args.batch, seed=args.seed,
                      log=lambda s: print(s, file=sys.stderr, flush=True))
    train_s = time.perf_counter() - t1
    err = pn.errors(params, cfg, held)
    readout = argmax_readout(cfg.span)
    am = np.array([readout(v, f) for v, f in zip(held.volumes, held.features)])
    for j, axis in enumerate(("turn", "forward", "left")):
        err[f"argmax_{axis}"] = float(np.sqrt(np.mean((held.targets[:, j] - am[:, j]) ** 2)))
    counters = {"pairs": len(train), "updates": args.steps, "first_scene": args.first,
                "scenes": args.scenes - n_held}
    pn.save(args.out, params, cfg, counters)
    out = {"command": "benchmarks/pose_net.py " + " ".join(sys.argv[1:] if argv is None else argv),
           "config": cfg.to_dict(), **counters, "held_out_pairs": len(held),
           "collect_s": round(collect_s, 1), "train_s": round(train_s, 1),
           "held_out_rms_std": {k: round(v, 4) for k, v in sorted(err.items())}}
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
