"""Time of Session.step() plus pushing its updates to a live lab page, idle and while training.

Decisions are taken ``--interval`` seconds apart (like the page's Run), so a running trainer
works in the gaps and each timed step meets it wherever it is. Per decision: ``env_ms``
(the env's own up-to-25 low-level steps), ``act_ms`` (the agent's search), ``push_ms``
(LabApp.refresh with every image and figure forced, i.e. the full server-side update path
of a real ViserServer), ``total_ms`` = step + push and ``overhead_ms`` = total - env.
Targets: idle overhead <= 150 ms (p50); total while training <= 2x idle total (p50).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

TARGET_OVERHEAD_MS = 150.0
TARGET_TRAIN_RATIO = 2.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default=None, help="scene (default: the default bundled scene)")
    p.add_argument(
        "--decisions", type=int, default=20, help="decisions timed per phase (default 20)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--checkpoint",
        default=None,
        help="NTS checkpoint (default: the shipped one, else an untrained --train-config agent)",
    )
    p.add_argument("--train-config", default="small", help="config trained during the second phase")
    p.add_argument(
        "--warmup-s", type=float, default=300.0, help="longest wait for the trainer's first update"
    )
    p.add_argument("--no-train", action="store_true", help="skip the phase with training running")
    p.add_argument(
        "--interval",
        type=float,
        default=0.25,
        help="seconds between decisions, as the page's Run at 4/s (the trainer works in the gaps)",
    )


def _stats(rows: list[dict], key: str) -> dict:
    v = np.array([r[key] for r in rows], np.float64)
    return {
        "p50": round(float(np.median(v)), 2),
        "mean": round(float(v.mean()), 2),
        "p90": round(float(np.percentile(v, 90)), 2),
        "max": round(float(v.max()), 2),
    }


def _phase(session, app, n: int, interval: float) -> list[dict]:
    rows = []
    for _ in range(n):
        time.sleep(interval)
        if session.summary()["done"]:
            session.reset()
        t0 = time.perf_counter()
        result = session.step()
        t1 = time.perf_counter()
        app.refresh(images=True)
        t2 = time.perf_counter()
        step_ms, push_ms = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
        rows.append(
            {
                "step_ms": step_ms,
                "env_ms": result["env_ms"],
                "act_ms": result["act_ms"],
                "push_ms": push_ms,
                "total_ms": step_ms + push_ms,
                "overhead_ms": step_ms + push_ms - result["env_ms"],
            }
        )
    return rows


def _summary(rows: list[dict]) -> dict:
    return {
        k: _stats(rows, k)
        for k in ("total_ms", "env_ms", "act_ms", "push_ms", "overhead_ms", "step_ms")
    }


def _agent(args: argparse.Namespace):
    """The NTS agent both phases act with: the checkpoint / shipped one, else an untrained
    one of the training config (same network cost; its weights do not matter for timing)."""
    from lab.session.agents import default_agent

    agent, note = default_agent(10, args.checkpoint)
    if not note:
        return agent, "checkpoint" if args.checkpoint else "shipped"
    try:
        from lab.nts import make_agent
    except ImportError:
        return agent, f"fallback ({note})"
    return make_agent(config=args.train_config, goals=10), f"untrained {args.train_config} ({note})"


def _wait_for_updates(session, warmup_s: float) -> dict:
    """Wait up to `warmup_s` for the trainer's first parameter update (or for it to stop
    running); the trainer's status after the wait."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < warmup_s:
        st = session.train.status()
        if st["param_rounds"] > 0 or st["state"] not in ("running", "paused"):
            break
        time.sleep(0.5)
    return session.train.status()


def _training_phase(session, app, args: argparse.Namespace, idle: list[dict]) -> dict:
    """The second phase: the same decisions timed while `args.train_config` trains.

    Returns the keys `run` adds to its result; only ``training`` (why it was skipped) when
    the trainer cannot start.
    """
    import tempfile

    from lab.session import SessionError

    with tempfile.TemporaryDirectory() as out:
        try:
            # self-play from the start: the phase measures stepping beside updates
            session.train.start({"name": args.train_config, "warm_start_steps": 0},
                                out_dir=out)
        except SessionError as e:
            return {"training": {"skipped": str(e)}}
        st = _wait_for_updates(session, args.warmup_s)
        # warm: updates are running, not just the first episode's acting
        warm = st["param_rounds"] > 0
        # Untimed: takes in the first trained parameters (an agent switch and its
        # compile if the acting agent is of another config).
        if session.summary()["done"]:
            session.reset()
        session.step()
        app.refresh(images=True)
        training = _phase(session, app, args.decisions, args.interval)
        st_after = session.train.status()
        try:
            session.train.stop()
        except SessionError:
            pass
    ratio = _stats(training, "total_ms")["p50"] / max(_stats(idle, "total_ms")["p50"], 1e-9)
    return {
        "training": {
            "config": args.train_config,
            "trainer_warm_before_timing": warm,
            "trainer_state": st_after["state"],
            "trainer_error": st_after["error"],
            "param_rounds_during_timing": st_after["param_rounds"] - st["param_rounds"],
            **_summary(training),
        },
        "train_over_idle_total_p50": round(ratio, 2),
        "target_train_ratio": TARGET_TRAIN_RATIO,
        "training_ok": ratio <= TARGET_TRAIN_RATIO,
    }


def run(args: argparse.Namespace) -> dict:
    from lab.session.xla import prefer_single_threaded_xla

    single_thread = prefer_single_threaded_xla()  # as `lab serve` runs
    from lab.server.launch import start
    from lab.session import Session

    agent, weights = _agent(args)
    session = Session(args.scene, agent=agent, seed=args.seed)
    # The same guarded start as `lab serve` (origin and token checks, streamed upload limit):
    # the bench's server is reachable while it runs, so it refuses strangers too.
    try:
        lab_server = start(session, "127.0.0.1", 0)
    except BaseException:
        session.close()
        raise
    # The page's own throttle is bypassed: refresh(images=True) pushes every image each time.
    app = lab_server.app
    app.close()  # unsubscribe: the bench pushes explicitly, once per decision
    try:
        session.step()  # warm-up (JIT compile of the agent's search, first renders)
        app.refresh(images=True)
        idle = _phase(session, app, args.decisions, args.interval)
        result = {
            "scene": session.scene.name,
            "agent": session.agent_name,
            "agent_weights": weights,
            "xla_single_thread": single_thread,
            "decisions": args.decisions,
            "interval_s": args.interval,
            "idle": _summary(idle),
            "target_overhead_ms": TARGET_OVERHEAD_MS,
            "idle_overhead_ok": _stats(idle, "overhead_ms")["p50"] <= TARGET_OVERHEAD_MS,
        }
        if not args.no_train:
            result.update(_training_phase(session, app, args, idle))
        return result
    finally:
        session.close()
        lab_server.stop()
