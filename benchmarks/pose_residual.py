"""Does the SLAM head's pose know anything the pose estimator does not?

    .venv/bin/python benchmarks/pose_residual.py --checkpoint static/checkpoints/nts10-noise.ckpt \
        --splits train val --episodes 20 --json benchmarks/pose_residual.json

An NTS checkpoint acts greedily under ANS noise with the scan-matching estimator (`lab eval
--noise --pose-estimator`'s env), episode i on the split's i-th scene with seed i. At every
decision it records the estimator's pose e (what the robot's maps and the network's pose plane
use), the head's decoded root pose h and the true pose t. Per split:

- the mean position errors |t - e| and |t - h|;
- ``correction_corr``: the correlation (x and y pooled) between the head's correction h - e and
  the estimator's residual t - e. Near 0: the head's pose adds nothing to the estimate it reads;
- ``best_shrink``: the a minimising sum |t - (e + a (h - e))|^2 (least squares), and the mean
  error of e + a (h - e) at that a, i.e. the most a calibrated blend of the two could give;
- ``offset_free_error_m``: |t - e| after subtracting each episode's mean residual, i.e. the
  part of the estimator's error that is not one constant offset of the whole map.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def collect(checkpoint: str, split: str, episodes: int) -> np.ndarray:
    """-> ``[D, 7]``: episode, estimator (x, y), head (x, y), truth (x, y) per decision."""
    from lab.env import ExplorationEnv
    from lab.evaluation.evaluate import expand_scenes
    from lab.nts import make_agent
    from lab.scenes import load_scene

    agent = make_agent(checkpoint=checkpoint, goals=10)
    scenes = [load_scene(r) for r in expand_scenes(split, episodes)]
    kwargs = dict(getattr(agent, "env_kwargs", None) or {})
    kwargs.update(goals=10, max_steps=1000, noise=True, pose_estimator=True)
    env = ExplorationEnv(scenes=scenes[0], **kwargs)
    rows = []
    for i, scene in enumerate(scenes):
        obs, info = env.reset(seed=i, options={"scene": scene})
        agent.reset(obs, info, seed=i)
        while True:
            d = agent.act(obs, info)
            rows.append([i, *np.asarray(info["sensor_pose"][:2], float),
                         *np.asarray(d.extras["predicted_pose"][:2], float),
                         *np.asarray(info["pose"][:2], float)])
            obs, _, terminated, truncated, info = env.step(d.action)
            if terminated or truncated:
                break
    return np.asarray(rows, np.float64)


def summarise(rows: np.ndarray) -> dict:
    ep, est, head, true = rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5:7]
    resid, corr = true - est, head - est
    shrink = float((corr * resid).sum() / max((corr * corr).sum(), 1e-12))
    offset = np.zeros_like(resid)
    for e in np.unique(ep):
        offset[ep == e] = resid[ep == e].mean(0)

    def err(d: np.ndarray) -> float:
        return round(float(np.hypot(d[:, 0], d[:, 1]).mean()), 4)

    return {
        "decisions": len(rows),
        "estimator_error_m": err(resid),
        "head_error_m": err(true - head),
        "head_correction_m": err(corr),
        "correction_corr": round(float(np.corrcoef(corr.ravel(), resid.ravel())[0, 1]), 4),
        "best_shrink": round(shrink, 4),
        "best_shrink_error_m": err(true - (est + shrink * corr)),
        "offset_free_error_m": err(resid - offset),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--splits", nargs="+", default=["train", "val"])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    out = {"command": "benchmarks/pose_residual.py " + " ".join(argv or sys.argv[1:]),
           "checkpoint": args.checkpoint, "episodes": args.episodes, "splits": {}}
    for split in args.splits:
        out["splits"][split] = summarise(collect(args.checkpoint, split, args.episodes))
        print(split, json.dumps(out["splits"][split]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
