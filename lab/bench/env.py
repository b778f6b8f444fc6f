"""Simulator speed: low-level steps per second with rendering, mapping and planning."""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time
from typing import Any

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", default=None, help="scene (default: the bundled default scene)")
    parser.add_argument(
        "--agent",
        default="frontier",
        choices=("random", "frontier"),
        help="agent driving the env (its own time is not counted)",
    )
    parser.add_argument("--episodes", type=int, default=2, help="episodes per frame size")
    parser.add_argument("--steps", type=int, default=1000, help="low-level steps per episode")
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    parser.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    parser.add_argument(
        "--mesh-scene",
        default="mesh-loft",
        help="an imported-mesh scene whose embree render time is also measured ('' to skip)",
    )


def _pin_one_core() -> int | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return cpus[-1]


def _episodes(env, agent, episodes: int, seed: int) -> tuple[int, float, dict[str, float], int]:
    steps, t_env, recomputes = 0, 0.0, 0
    timing = {"render": 0.0, "mapping": 0.0, "planning": 0.0}
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        agent.reset(obs, info, seed=seed + ep)
        sim = env.sim
        for k in timing:
            sim.timing[k] = 0.0
        while True:
            action = agent.act(obs, info).action
            t0 = time.perf_counter()
            obs, _, _, truncated, info = env.step(action)
            t_env += time.perf_counter() - t0
            if truncated:
                break
        steps += sim.steps
        recomputes += sim.planner.recomputes
        for k in timing:
            timing[k] += sim.timing[k]
    return steps, t_env, timing, recomputes


def run(args: argparse.Namespace) -> dict[str, Any]:
    from lab.env import ExplorationEnv
    from lab.evaluation import make_agent
    from lab.scenes import DEFAULT_SCENE, load_scene

    core = None if args.all_cores else _pin_one_core()
    scene = load_scene(args.scene or DEFAULT_SCENE)
    out: dict[str, Any] = {
        "scene": scene.name,
        "explorable_m2": round(scene.explorable_m2, 2),
        "agent": args.agent,
        "episodes": args.episodes,
        "steps_per_episode": args.steps,
        "pinned_core": core,
    }
    for size in args.sizes:
        env = ExplorationEnv(scenes=scene, frame_size=size, max_steps=args.steps)
        agent = make_agent(args.agent, goals=env.goals, seed=0)
        _episodes(env, agent, 1, seed=1000)  # warm-up: numba caches, allocator
        steps, t_env, timing, recomputes = _episodes(env, agent, args.episodes, seed=0)
        out[f"steps_per_s_{size}"] = round(steps / t_env, 1)
        for k, v in timing.items():
            out[f"{k}_ms_per_step_{size}"] = round(1e3 * v / steps, 4)
        out[f"fmm_recomputes_per_step_{size}"] = round(recomputes / steps, 4)
        # a full frame (RGB + depth), as a decision step or motion mode renders it
        sim = env.sim
        rng = np.random.default_rng(0)
        poses = sim.scene.start_poses
        cam = sim.camera
        n = 200
        t0 = time.perf_counter()
        for i in range(n):
            p = poses[i % len(poses)]
            cam.render((p[0], p[1], p[2] + rng.uniform(-np.pi, np.pi)), rgb=True)
        out[f"render_ms_{size}"] = round(1e3 * (time.perf_counter() - t0) / n, 4)
        t0 = time.perf_counter()
        for i in range(n):
            p = poses[i % len(poses)]
            cam.render((p[0], p[1], p[2] + rng.uniform(-np.pi, np.pi)), rgb=False)
        out[f"render_depth_only_ms_{size}"] = round(1e3 * (time.perf_counter() - t0) / n, 4)
    if args.mesh_scene:
        from lab.sim import Camera

        mesh = load_scene(args.mesh_scene)
        for size in args.sizes:
            cam = Camera(mesh, size)
            poses = mesh.start_poses
            cam.render(tuple(poses[0]))  # builds the BVH
            n = 50
            t0 = time.perf_counter()
            for i in range(n):
                cam.render(tuple(poses[i % len(poses)]), rgb=True)
            out[f"mesh_render_ms_{size}"] = round(1e3 * (time.perf_counter() - t0) / n, 3)
        out["mesh_scene"] = mesh.name
    out["peak_memory_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    out["cpu_count"] = os.cpu_count()
    out["machine"] = platform.processor() or platform.machine()
    out["note"] = (
        "env.step time only (the agent's own time is excluded); steps include "
        "depth rendering, mapping and planning every step and RGB once per decision"
    )
    return out
