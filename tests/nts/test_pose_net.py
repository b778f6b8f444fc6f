"""The learned frame-to-frame pose estimator: its targets, its training, its checkpoint."""

from __future__ import annotations

import numpy as np
import pytest

from lab.agent import CheckpointError, save_checkpoint
from lab.baselines import FrontierAgent, RandomAgent
from lab.evaluation import evaluate, make_agent
from lab.nts import pose_net as pn
from lab.scenes import split_scene
from lab.sim.framematch import FrameMatcher

CFG = pn.PoseNetConfig(hidden=(64, 64))


def _random(seed):
    return RandomAgent(goals=10, seed=seed)


@pytest.fixture(scope="module")
def data():
    scenes = [split_scene("train", i) for i in range(3)]
    return pn.collect(scenes, lambda s: FrontierAgent(goals=10, seed=s), seed=0,
                      max_steps=500, cfg=CFG)


def test_targets_are_the_sensor_error_in_noise_units(data):
    assert data.volumes.shape[1:] == (9, 9, 9) and data.features.shape[1] == 3
    assert len(data) == len(data.targets) > 1000
    # the noise model's own std is the unit: the sensor error's RMS is about 1 on each axis
    rms = np.sqrt(np.mean(data.targets.astype(np.float64) ** 2, axis=0))
    assert np.all((rms > 0.8) & (rms < 1.25)), rms
    assert 0.2 < data.features[:, 0].mean() < 0.8  # both turns and forward steps


def test_the_true_target_as_readout_gives_the_true_pose():
    """Reading back each step's target makes the estimate the truth: its sign, units and
    frame are the matcher's."""
    holder = []

    def factory():
        r = pn._Recorder(readout=lambda v, f: holder[-1]._target, span=8.0, min_points=1)
        holder.append(r)
        return r

    from lab.env import ExplorationEnv

    env = ExplorationEnv(noise=True, pose_estimator=factory, max_steps=200)
    obs, info = env.reset(seed=3, options={"scene": split_scene("train", 5)})
    holder[-1].sim, holder[-1]._prev_true = env.sim, env.sim.true_pose
    agent = _random(3)
    agent.reset(obs, info, seed=3)
    worst = odo = 0.0
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(agent.act(obs, info).action)
        worst = max(worst, float(np.hypot(*(info["sensor_pose"][:2] - info["pose"][:2]))))
        odo = max(odo, float(np.hypot(*(info["odometry_pose"][:2] - info["pose"][:2]))))
        done = term or trunc
    assert worst < 1e-3 and odo > 0.02, (worst, odo)


def test_training_beats_the_odometry_on_held_out_steps(data):
    train, held = data.split(0.8)
    params = pn.train(train, CFG, steps=1500, batch=128, seed=0)
    err = pn.errors(params, CFG, held)
    for axis in ("turn", "forward", "left"):
        assert err[f"net_{axis}"] < 0.9 * err[f"odometry_{axis}"], err


def test_checkpoint_round_trip_and_refusals(data, tmp_path):
    params = pn.train(data, CFG, steps=20, batch=32)
    path = pn.save(tmp_path / "pose.ckpt", params, CFG, {"pairs": len(data)})
    loaded, cfg = pn.load(path)
    assert cfg == CFG
    np.testing.assert_allclose(pn.predict(loaded, cfg, data.volumes[:5], data.features[:5]),
                               pn.predict(params, CFG, data.volumes[:5], data.features[:5]))
    est = pn.learned_estimator(path)()
    assert isinstance(est, FrameMatcher) and est.readout is not None and est.sigma == CFG.sigma

    other = tmp_path / "other.ckpt"
    save_checkpoint(other, params, (), {"kind": "nts"}, {})
    with pytest.raises(CheckpointError, match="not a pose net"):
        pn.load(other)
    bad = tmp_path / "bad.ckpt"
    save_checkpoint(bad, params, (), {"kind": "pose_net", **CFG.to_dict(), "hidden": [32]}, {})
    with pytest.raises(CheckpointError, match="do not match"):
        pn.load(bad)
    nan = jax_tree_nan(params)
    pn.save(tmp_path / "nan.ckpt", nan, CFG, {})
    with pytest.raises(CheckpointError, match="not finite"):
        pn.load(tmp_path / "nan.ckpt")
    broken = tmp_path / "broken.ckpt"
    broken.write_bytes(path.read_bytes()[:100])
    with pytest.raises(CheckpointError):
        pn.learned_estimator(broken)
    wild = tmp_path / "wild.ckpt"
    save_checkpoint(wild, params, (), {"kind": "pose_net", **CFG.to_dict(), "size": 99}, {})
    with pytest.raises(CheckpointError, match="out of range"):
        pn.load(wild)


def jax_tree_nan(params):
    out = {m: dict(d) for m, d in params.items()}
    first = min(out)
    out[first]["b"] = np.full_like(out[first]["b"], np.nan)
    return out


def test_shipped_pose_net_cuts_the_drift_on_a_val_episode():
    kw = {"episodes": 1, "seed": 0, "max_steps": 400,
          "env_kwargs": {"noise": True, "pose_estimator": pn.learned_estimator()}}
    res = evaluate(make_agent("frontier", goals=10), "val", **kw)
    assert res["mean_sensor_pose_error_m"] < 0.85 * res["mean_odometry_pose_error_m"], res


def test_eval_cli_takes_the_learned_estimator(tmp_path, capsys):
    from lab.cli import main

    out = tmp_path / "r.json"
    assert main(["eval", "--agent", "random", "--noise", "--pose-estimator", "learned",
                 "--episodes", "1", "--max-steps", "30", "--json", str(out)]) == 0
    assert "mean_odometry_pose_error_m" in out.read_text()
    capsys.readouterr()
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint")
    assert main(["eval", "--agent", "random", "--noise", "--pose-estimator", "learned",
                 "--pose-net", str(tmp_path / "junk.ckpt"), "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "junk.ckpt" in err[0], err
