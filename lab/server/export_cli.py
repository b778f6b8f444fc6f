"""`lab export RECORDING --out FILE.html [--viser DIR]`: one offline HTML file of an episode."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a recorded episode as one self-contained HTML file")
    p.add_argument("recording", type=Path, help="a recording (.npz), see `lab replay list`")
    p.add_argument("--out", type=Path, required=True, help="the HTML file to write")
    p.add_argument(
        "--viser",
        dest="viser_dir",
        type=Path,
        default=None,
        help="also write NAME.viser and viser's client folder here, for hosting",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lab.cli_errors import check_output_dir, check_output_file
    from lab.server.export import export_recording

    check_output_file(args.out, "--out")
    if args.viser_dir is not None:
        check_output_dir(args.viser_dir, "--viser")
    out = export_recording(args.recording, args.out, viser_dir=args.viser_dir)
    line = (
        f"wrote {out['html']} ({out['bytes'] / 2**20:.1f} MB, {out['seconds']:.0f} s of playback)"
    )
    if out["viser"]:
        line += (f" and {out['viser']} "
                 f"(open client/index.html?playbackPath=../{Path(out['viser']).name})")
    print(line)
    return 0
