"""The `lab` command: subcommands are registered by the packages that own them."""

from __future__ import annotations

import argparse
import importlib
import inspect
import sys

import lab
from lab.cli_errors import CLIError, check_output_file

# Output files a subcommand may take; each is checked before the subcommand's work starts.
OUTPUT_FILES = {"json_path": "--json", "plot": "--plot", "png": "--png"}

# (subcommand, module that defines `add_parser(subparsers)`); imported lazily so that
# `lab scenes list` does not pay for JAX.
_COMMANDS = [
    ("scenes", "lab.scenes.cli"),
    ("eval", "lab.evaluation.cli"),
    ("train", "lab.nts.cli"),
    ("serve", "lab.server.cli"),
    ("bench", "lab.bench.cli"),
    ("race", "lab.session.race_cli"),
    ("replay", "lab.session.replay_cli"),
    ("export", "lab.server.export_cli"),
]


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The full parser; given `argv`, only the named subcommand's module is imported (so that
    `lab scenes list` does not import JAX just to build `lab bench search`'s options)."""
    parser = argparse.ArgumentParser(
        prog="lab", description="NTS Lab: MCTS-based RL for active SLAM."
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {lab.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    wanted = argv[0] if argv and argv[0] in dict(_COMMANDS) else None
    for name, module in _COMMANDS:
        if (wanted is not None and name != wanted) or (argv and argv[0] == "--version"):
            continue
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith("lab"):
                continue  # that part of the lab is not built yet
            raise
        if "argv" in inspect.signature(mod.add_parser).parameters:
            mod.add_parser(sub, argv=argv[1:] if wanted else None)
        else:
            mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from lab.scenes import SceneError

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    args.argv = argv  # the command as given, for the JSON outputs that record it
    try:
        for attr, flag in OUTPUT_FILES.items():
            check_output_file(getattr(args, attr, None), flag)
        return int(args.func(args) or 0)
    except (CLIError, SceneError, FileNotFoundError, ValueError) as e:
        print(f"lab {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
