"""What an agent leaves unexplored at the end of one episode, and what it was choosing then.

    .venv/bin/python benchmarks/nts_endgame.py --scene val-46 --seed 46 --agent nts --json OUT
    .venv/bin/python benchmarks/nts_endgame.py --scene val-46 --seed 46 --agent frontier
    .venv/bin/python benchmarks/nts_endgame.py --scene val-12 --seed 12 --agent nts --noise

One episode (1000 steps; `benchmarks/nts_eval.py` runs episode i of a split on its i-th scene
with seed i). Reports the coverage, the explorable cells never seen (their 8-connected regions,
largest first, in m^2), the goal cells the largest region spans, whether they were reachable at
the end, the weight the last decision gave each (and, for those its search expanded, their
prior, Q and visits beside the chosen goal's), the last 15 goals chosen, and how much of the
robot's path its planner cannot join to that region (on its own map, and with only the obstacle
cells on true obstacles: under `--noise`, what wall points mapped with a drifted pose cost).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np


def cut_off(sim, region: np.ndarray) -> dict:
    """Share of the cells the robot's centre passed through that its planner cannot join to
    `region` (``[H, W] bool``): on its own map, and on that map with only the obstacle cells
    that lie on true obstacles (what misplaced wall points on open floor cost)."""
    from scipy import ndimage

    from lab.sim import Planner

    def share(trav: np.ndarray) -> float:
        labels, _ = ndimage.label(trav, structure=ndimage.generate_binary_structure(2, 1))
        ids = np.unique(labels[region & trav])
        ids = ids[ids > 0]
        visited = sim.visited
        return round(1.0 - float(np.isin(labels[visited], ids).mean()), 3) if visited.any() else 0.0

    clean = Planner(sim.scene.shape, sim.scene.origin, sim.res)
    clean.add_obstacles(np.argwhere(sim.mapper.obstacle & sim.solid))
    clean.add_collisions(np.argwhere(sim.planner.collision))
    clean.add_visited(np.argwhere(sim.planner.forced))
    return {"robot_map": share(sim.planner.traversible), "true_obstacles_only": share(clean.traversible)}


def endgame(scene_ref: str, seed: int, agent_name: str, max_steps: int = 1000,
            noise: bool = False) -> dict:
    from lab.env import ExplorationEnv
    from lab.evaluation import make_agent
    from lab.evaluation.evaluate import _scene

    scene = _scene(scene_ref)
    agent = make_agent(agent_name, goals=10, seed=0)
    kwargs = dict(getattr(agent, "env_kwargs", None) or {})
    env = ExplorationEnv(max_steps=max_steps, noise=noise, pose_estimator=noise, **kwargs)
    obs, info = env.reset(seed=seed, options={"scene": scene})
    agent.reset(obs, info, seed=seed)
    goals, done = [], False
    while not done:
        decision = agent.act(obs, info)
        goals.append(int(decision.action))
        obs, _, term, trunc, info = env.step(decision.action)
        done = term or trunc
    sim = env.sim
    seen = (sim.truth if sim.truth is not None else sim.mapper).explored  # what coverage counts
    missing = (sim.explorable & ~seen).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(missing, connectivity=8)
    cell_m2 = scene.resolution ** 2
    areas = stats[1:, cv2.CC_STAT_AREA]
    out = {"scene": scene.name, "seed": seed, "agent": agent_name, "noise": noise,
           "coverage_ratio": round(float(info["coverage_ratio"]), 4),
           "decisions": len(goals), "last_goals": goals[-15:],
           "missing_m2": round(float(missing.sum()) * cell_m2, 3),
           "regions_m2": [round(float(a) * cell_m2, 3) for a in sorted(areas, reverse=True)[:8]]}
    if n > 1:
        largest = labels == 1 + int(np.argmax(areas))
        out["largest_region_cut_off"] = cut_off(sim, largest)
        rows, cols = np.nonzero(largest)
        ox, oy = scene.origin
        spans = sorted({env.frame.goal_of_xy(ox + (c + 0.5) * scene.resolution,
                                             oy + (r + 0.5) * scene.resolution)
                        for r, c in zip(rows, cols)})
        out["largest_region_goals"] = spans
        out["reachable"] = [bool(info["valid_goals"][g]) for g in spans]
        out["last_choice"] = goals[-1]
        if decision.weights is not None:
            w = np.asarray(decision.weights)
            out["last_weights"] = [round(float(w[g]), 4) for g in spans]
            out["last_choice_weight"] = round(float(w[goals[-1]]), 4)
        tree = decision.tree
        if tree is not None:  # the root's searched children among those goals and the choice
            kids = np.flatnonzero((tree.parent == 0) & (tree.visits > 0))
            out["last_root_children"] = {
                int(tree.action[k]): {"prior": round(float(tree.prior[k]), 4),
                                      "q": round(float(tree.q[k]), 3),
                                      "visits": int(tree.visits[k])}
                for k in kids if int(tree.action[k]) in {*spans, goals[-1]}}
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", required=True, help="e.g. val-46 or a scene name")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--agent", default="nts", choices=("nts", "frontier", "random"))
    p.add_argument("--max-steps", type=int, default=1000)
    p.add_argument("--noise", action="store_true",
                   help="ANS's noise with the scan-matching pose estimator (nts_eval.py's "
                        "--noise --pose-estimator)")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    out = endgame(args.scene, args.seed, args.agent, args.max_steps, args.noise)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
