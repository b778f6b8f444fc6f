"""`lab scenes list | import | show`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(sub: "argparse._SubParsersAction") -> None:
    p = sub.add_parser("scenes", help="list, import and preview scenes")
    ssub = p.add_subparsers(dest="scenes_command", required=True)

    ls = ssub.add_parser("list", help="bundled and user scenes")
    ls.add_argument("--json", action="store_true", help="print a JSON list")
    ls.set_defaults(func=_list)

    imp = ssub.add_parser("import", help="import a floor plan, ROS map, mesh or zip into LAB_HOME")
    imp.add_argument("path", type=Path)
    imp.add_argument("--name", default=None, help="scene name (default: the file's stem)")
    imp.add_argument("--resolution", type=float, default=None,
                     help="metres per pixel of a floor plan (default 0.05) or ROS map "
                          "(default: its yaml)")
    imp.add_argument("--y-up", action="store_true", help="the mesh's up axis is +y (default +z)")
    imp.add_argument("--force", action="store_true", help="overwrite a user scene of that name")
    imp.add_argument("--max-extent", type=float, default=50.0, metavar="M",
                     help="largest allowed side in metres (default 50)")
    imp.add_argument("--json", action="store_true", help="print the new scene as JSON")
    imp.set_defaults(func=_import)

    show = ssub.add_parser("show", help="summary and top-down preview of a scene")
    show.add_argument("name", help="bundled or user scene name, generated name (train-3) or file")
    show.add_argument("--out", type=Path, default=None, help="write the preview PNG here")
    show.add_argument("--scale", type=int, default=2, help="pixels per cell in the PNG (default 2)")
    show.add_argument("--json", action="store_true", help="print the summary as JSON")
    show.set_defaults(func=_show)


def _list(args: argparse.Namespace) -> int:
    from lab.scenes import list_scenes

    scenes = list_scenes()
    if args.json:
        print(json.dumps(scenes, indent=2))
        return 0
    for s in scenes:
        area = "?" if s.get("explorable_m2") is None else f"{s['explorable_m2']:7.1f} m^2"
        ext = s.get("extent_m") or ["?", "?"]
        mark = " (default)" if s.get("default") else ""
        err = f"  [{s['error']}]" if s.get("error") else ""
        print(f"{s['name']:<20} {s['origin']:<8} {area:>11}  {ext[0]} x {ext[1]} m  "
              f"{s['source']}{mark}{err}")
    return 0


def _import(args: argparse.Namespace) -> int:
    from lab.scenes import import_scene, scene_summary

    scene = import_scene(args.path, name=args.name, resolution=args.resolution, y_up=args.y_up,
                         save=True, force=args.force, max_extent_m=args.max_extent)
    summary = scene_summary(scene)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"imported {scene.name}: {summary['explorable_m2']:.1f} m^2 explorable, "
              f"{summary['extent_m'][0]} x {summary['extent_m'][1]} m, from {scene.source}")
    return 0


def _show(args: argparse.Namespace) -> int:
    from lab.scenes import SceneError, load_scene, preview_image, scene_summary

    scene = load_scene(args.name)
    summary = scene_summary(scene)
    if args.out is not None:
        import cv2

        from lab.scenes.storage import write_atomic

        img = preview_image(scene, scale=args.scale)
        ok, png = cv2.imencode(".png", img[..., ::-1])
        if not ok:  # pragma: no cover
            raise ValueError("could not encode the preview PNG")
        try:
            write_atomic(args.out, png.tobytes())
        except OSError as e:
            raise SceneError(f"cannot write {args.out}: {e.strerror or e}") from None
        summary["preview"] = str(args.out)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for k, v in summary.items():
            print(f"{k:>14}: {v}")
    sys.stdout.flush()
    return 0
