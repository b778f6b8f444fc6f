"""`lab replay list`: the recorded episodes under LAB_HOME/recordings."""

from __future__ import annotations

import argparse
import json
import time


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="recorded episodes")
    rs = p.add_subparsers(dest="replay_command", required=True)
    ls = rs.add_parser("list", help="list the recordings (newest first)")
    ls.add_argument("--json", action="store_true", help="print JSON rows instead of a table")
    ls.set_defaults(func=list_cmd)


def list_cmd(args: argparse.Namespace) -> int:
    from lab.session import SessionError
    from lab.session.recording import Recording, list_recordings, recordings_dir

    rows = []
    for row in list_recordings():
        try:
            info = Recording(row["path"]).summary()
            row = {**row, **{k: v for k, v in info.items() if k != "path"}, "ok": True}
        except SessionError as e:
            row = {**row, "ok": False, "error": str(e)}
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if not rows:
        print(f"no recordings in {recordings_dir()}")
        return 0
    for r in rows:
        when = time.strftime("%Y-%m-%d %H:%M", time.localtime(r["modified"]))
        if r["ok"]:
            print(f"{r['name']}  {when}  {r['scene']} seed {r['seed']} {r['agent']}: "
                  f"{r['decisions']} decisions, {r['steps']} steps, "
                  f"{100 * r['coverage_ratio']:.1f} %, {r['size_mb']:.2f} MB")  # fmt: skip
        else:
            print(f"{r['name']}  {when}  unreadable: {r['error']}")
    return 0
