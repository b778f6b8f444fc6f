"""`lab serve`: the lab in the browser."""

from __future__ import annotations

import argparse
import signal
import sys
import time

from lab.cli_errors import CLIError
from lab.limits import MAX_GOALS, MAX_UPLOAD_MB


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="start the lab in the browser (viser)")
    p.add_argument(
        "--scene", default=None, help="scene name or file (default: the default bundled scene)"
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to bind (default 127.0.0.1, this machine only)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=8080,
        help="port (default 8080; a busy port moves to the next free one)",
    )
    p.add_argument(
        "--token",
        default=None,
        help="token every request must carry (?token=... in the URL); default: a random one "
        "when --host is not loopback, none on loopback",
    )
    p.add_argument("--checkpoint", default=None, help="NTS checkpoint (default: the shipped one)")
    p.add_argument("--goals", type=int, default=10, help="goal grid size G (G x G cells)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    p.add_argument(
        "--max-upload-mb",
        type=float,
        default=50.0,
        help="largest accepted upload in MB (default 50)",
    )
    p.add_argument("--train-actors", type=int, default=1,
                   help="self-play actors on Ray for the Train tab (default 1: in this process)")
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="Ray cluster for the Train tab's actors (default: a local runtime)")
    p.set_defaults(func=serve)


def serve(args: argparse.Namespace) -> int:
    from lab.session.xla import prefer_single_threaded_xla

    prefer_single_threaded_xla()  # before anything starts JAX: training must not starve acting
    from lab.server.launch import start
    from lab.server.security import check_token, is_loopback
    from lab.session import Session

    if not 0 <= args.port <= 65535:
        raise CLIError(f"--port must be in 0..65535, got {args.port}")
    if not 0 < args.max_upload_mb <= MAX_UPLOAD_MB:  # NaN fails both
        raise CLIError(f"--max-upload-mb must be in (0, {MAX_UPLOAD_MB:g}], "
                       f"got {args.max_upload_mb:g}")
    if not 1 <= args.goals <= MAX_GOALS:
        raise CLIError(f"--goals must be in [1, {MAX_GOALS}], got {args.goals}")
    if args.token is not None:
        try:
            check_token(args.token)
        except ValueError as e:
            raise CLIError(f"--token: {e}") from None
    if not 1 <= args.train_actors <= 1024:
        raise CLIError(f"--train-actors must be in [1, 1024], got {args.train_actors}")
    if args.ray_address is not None:
        from lab.agent.ray_runtime import RayStartError, preflight

        try:
            preflight(args.ray_address)
        except RayStartError as e:
            raise CLIError(str(e)) from None
    if not is_loopback(args.host):
        print(
            f"lab serve: warning: binding {args.host}: whoever can reach this machine and holds "
            "the token in the URL below can drive the lab",
            file=sys.stderr,
        )
    session = Session(
        args.scene,
        checkpoint=args.checkpoint,
        goals=args.goals,
        seed=args.seed,
        max_upload_bytes=int(args.max_upload_mb * 2**20),
    )
    if args.train_actors > 1 or args.ray_address is not None:
        session.train.defaults.update(actors=args.train_actors, ray_address=args.ray_address)
    if session.agent_note:
        print(f"lab serve: {session.agent_note}", file=sys.stderr)
    from lab.paths import lab_home

    ckpt_dir = lab_home() / "checkpoints"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    lab = start(
        session,
        host=args.host,
        port=args.port,
        token=args.token,
        train_configs=_train_configs(),
        checkpoint_path=str(ckpt_dir / "lab-agent.ckpt"),
    )
    # Ctrl+C must stop the lab even when it was started with SIGINT ignored (a disposition a
    # child inherits across exec, so Python then installs no KeyboardInterrupt handler); and
    # the URL is printed inside the try, so a Ctrl+C as soon as it shows still stops cleanly.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        print(
            f"NTS Lab is running at {lab.url}  (scene {session.scene.name}, "
            f"agent {session.agent_name}; Ctrl+C to stop)",
            flush=True,
        )
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
        lab.stop()
    return 0


def _train_configs() -> tuple[str, ...]:
    try:
        from lab import nts
    except ImportError:
        return ("small",)
    names = getattr(nts, "PRESETS", None) or getattr(nts, "CONFIGS", None)
    if isinstance(names, dict) and names:
        return tuple(names)
    if isinstance(names, (list, tuple)) and names:
        return tuple(str(n) for n in names)
    return ("small", "paper")
