"""`lab bench env|search|train|ui`: performance benchmarks that print (and optionally
write) JSON."""

from __future__ import annotations

import argparse
import importlib
import json
import sys

# Each module defines `add_arguments(parser)` and `run(args) -> dict`.
_BENCHES = {
    "env": "lab.bench.env",
    "search": "lab.bench.search",
    "train": "lab.bench.train",
    "ui": "lab.bench.ui",
}


def add_parser(sub: argparse._SubParsersAction, argv: list[str] | None = None) -> None:
    """Given `argv` (what follows `bench`), only the named benchmark's module is imported."""
    p = sub.add_parser("bench", help="performance benchmarks (JSON out)")
    bsub = p.add_subparsers(dest="bench", required=True)
    wanted = argv[0] if argv and argv[0] in _BENCHES else None
    for name, module in _BENCHES.items():
        if wanted is not None and name != wanted:
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith("lab"):
                continue
            raise
        bp = bsub.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0])
        bp.add_argument("--json", dest="json_path", default=None, help="also write the JSON here")
        mod.add_arguments(bp)
        bp.set_defaults(func=_runner(mod))


def _runner(mod):
    def run(args: argparse.Namespace) -> int:
        result = mod.run(args)
        text = json.dumps(result, indent=2)
        print(text)
        if args.json_path:
            with open(args.json_path, "w") as f:
                f.write(text + "\n")
        return 0

    return run


if __name__ == "__main__":
    sys.exit(0)
