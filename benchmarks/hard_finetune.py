"""Fine-tuning the shipped NTS-10 on `hard-train`: does self-play on the large complexes lift
it on `hard-val`?

    .venv/bin/python benchmarks/hard_finetune.py --out /tmp/hard/s0 --minutes 30
    C=/tmp/hard/s0/agent.ckpt
    lab eval --agents $C "$C:num_simulations=1,max_considered=1" utility --split hard-val \
        --episodes 20 --compare $C utility --compare $C "$C:num_simulations=1,max_considered=1" \
        --json benchmarks/results/hard_finetune_val.json

The run is `lab train`'s recipe (small, G=10, 300 episodes' schedule) started from the shipped
NTS-10's parameters with a fresh optimiser, on `hard-train` scenes, without the demonstration
warm start (the network is already trained), for ``--minutes`` of wall time. It writes the
usual run folder (metrics.jsonl, agent.ckpt, ...) to ``--out``.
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
    args = p.parse_args()

    from lab.nts import shipped_checkpoint, train
    from lab.nts.checkpoints import load_nts

    _, params, _, _ = load_nts(shipped_checkpoint(10))
    config = {"name": "small", "seed": args.seed, "warm_start_steps": 0}
    summary = train(config, args.out, scenes="hard-train", max_minutes=args.minutes,
                    params=params)
    print(json.dumps({k: v for k, v in summary.items() if k != "pace"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
