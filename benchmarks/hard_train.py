"""NTS-10 trained for the `hard` complexes: does self-play on `hard-train` lift it on `hard-val`?

Two runs, each `lab train`'s recipe (small, G=10, 300 episodes' schedule) on other scenes:

    # fine-tune: the shipped NTS-10's parameters, a fresh optimiser, no warm start, hard-train
    .venv/bin/python benchmarks/hard_train.py --out /tmp/hard/s0 --minutes 30
    # mixed: fresh parameters, the warm start, train and hard-train mixed (each reset draws a
    # split, then a scene), two seeds beside each other on the 2 cores
    for s in 0 1; do
      .venv/bin/python benchmarks/hard_train.py --mixed --minutes 60 --seed $s \
          --out /tmp/mixed/s$s &
    done; wait

then `lab eval` of each checkpoint with and without its search (the commands in
docs/results.md), and `benchmarks/seed_average.py` over the seeds. Each run writes the usual
run folder (metrics.jsonl, agent.ckpt, ...) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mixed", action="store_true",
                   help="from fresh parameters with the warm start, on train + hard-train")
    args = p.parse_args()

    from lab.nts import shipped_checkpoint, train
    from lab.nts.checkpoints import load_nts

    if args.mixed:
        config, scenes, params = {"name": "small", "seed": args.seed}, ["train", "hard-train"], None
    else:
        _, params, _, _ = load_nts(shipped_checkpoint(10))
        config = {"name": "small", "seed": args.seed, "warm_start_steps": 0}
        scenes = "hard-train"
    summary = train(config, args.out, scenes=scenes, max_minutes=args.minutes, params=params)
    print(json.dumps({k: v for k, v in summary.items() if k != "pace"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
