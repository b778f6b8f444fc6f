"""How long a Train-tab run takes to its first update, cold and with a warm XLA cache.

    rm -rf /tmp/lab-first-update
    for run in cold warm; do
      env -u JAX_COMPILATION_CACHE_DIR LAB_HOME=/tmp/lab-first-update \
        .venv/bin/python benchmarks/first_update.py --json benchmarks/results/first_update_$run.json
    done

Starts `lab.session.Training` as the page does (the `small` recipe, the persistent compilation
cache under LAB_HOME), with a warm start of `--demonstrations` short frontier episodes so that
the time before the first update is the training step's compile, and stops it at its first
update; then starts it again in the same process (``--runs``), as a person pressing Train a
second time does. Reports the first run's ``first_update_s`` (start to first update, what the
Train tab shows as "compiling"), its longest and total XLA compile (JAX's own compile-time
events; a program loaded from the persistent cache counts its load), the same for each later
run (``later_runs``), and how many programs the cache held before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--demonstrations", type=int, default=1, help="warm-start episodes")
    p.add_argument("--max-steps", type=int, default=100, help="steps per demonstration")
    p.add_argument("--timeout-s", type=float, default=1800.0, help="give up after this long")
    p.add_argument("--runs", type=int, default=2,
                   help="trainings started one after another in this process (the page's Train "
                   "pressed again)")
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    args = p.parse_args()

    import jax
    from jax import monitoring

    from lab.session.training import Training
    from lab.session.xla import compilation_cache_dir

    compiles: list[float] = []
    monitoring.register_event_duration_secs_listener(
        lambda event, secs, **kw: compiles.append(secs) if event == COMPILE_EVENT else None)
    cache = compilation_cache_dir()
    before = len(list(cache.glob("*"))) if cache.is_dir() else 0
    load = os.getloadavg()[0]
    runs = []
    with tempfile.TemporaryDirectory(prefix="lab-first-update-") as tmp:
        training = Training(lambda params, cfg: None, lambda: None, lambda: Path(tmp), goals=10)
        for run in range(args.runs):  # later runs: the page's Train pressed again
            t_compiles = len(compiles)
            training.start({"name": "small", "warm_start_episodes": args.demonstrations},
                           out_dir=Path(tmp) / f"run{run}", scenes="train",
                           max_steps=args.max_steps)
            deadline = time.monotonic() + args.timeout_s
            while training.status()["phase"] == "compiling" and time.monotonic() < deadline:
                time.sleep(0.2)
            st = training.status()
            training.stop(timeout=600.0)
            if st["first_update_s"] is None:
                print(f"no first update: {st['state']} {st['error'] or ''}", file=sys.stderr)
                return 1
            runs.append({"first_update_s": round(st["first_update_s"], 1),
                         "longest_compile_s": round(max(compiles[t_compiles:], default=0.0), 1),
                         "total_compile_s": round(sum(compiles[t_compiles:]), 1)})
    out = {
        "command": " ".join(["benchmarks/first_update.py", *sys.argv[1:]]),
        "first_update_s": runs[0]["first_update_s"],
        "longest_compile_s": runs[0]["longest_compile_s"],
        "total_compile_s": runs[0]["total_compile_s"],
        "later_runs": runs[1:],
        "compiles": len(compiles),
        "cache_dir": str(cache),
        "cache_entries_before": before,
        "cache_entries_after": len(list(cache.glob("*"))) if cache.is_dir() else 0,
        "demonstrations": args.demonstrations,
        "max_steps": args.max_steps,
        "load_average": [round(load, 2), round(os.getloadavg()[0], 2)],
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
    }
    print(json.dumps(out, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
