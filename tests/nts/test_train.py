"""`lab.nts.train` end to end on short episodes: files, resume, stop; and the `lab train` CLI."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from lab.agent import TrainControl
from lab.cli import main
from lab.nts import make_agent, train

from .nts_helpers import TINY

QUICK = {**TINY, "warmup_decisions": 0, "replay_ratio": 1.0, "warmup_updates": 1}
# The episode budget of this module's runs (another budget would update through the same
# compiled learner: `shared_learner`, the learning-rate schedule is an argument).
EPISODES = 4


@pytest.mark.slow
def test_train_writes_everything_and_resumes(tmp_path):
    seen = []
    out = tmp_path / "run"
    control, stop_at_two = _stop_at_episode(2)  # as a person stops a run

    def on_metrics(record):
        seen.append(record)
        stop_at_two(record)

    summary = train(QUICK, out, episodes=EPISODES, max_steps=60, num_envs=1, control=control,
                    on_metrics=on_metrics)
    assert summary["episodes"] == 2 and summary["updates"] >= 1 and summary["stopped"]
    for name in ("metrics.jsonl", "curve.png", "last.npz", "agent.ckpt", "config.json"):
        assert (out / name).is_file(), name
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    episodes = [r for r in records if r["kind"] == "episode"]
    assert [r["episode"] for r in episodes] == [1, 2]
    assert all(r["scene"].startswith("train-") for r in episodes)  # the train split
    assert 0.0 < episodes[-1]["coverage_ratio"] <= 1.0
    for key in ("loss", "value_loss", "reward_loss", "policy_loss", "map_loss", "pose_loss",
                "obstacle_iou", "explored_iou", "pose_error_m"):
        assert key in episodes[-1], key
    assert seen == records
    # the params-only checkpoint is a working agent
    agent = make_agent(checkpoint=out / "agent.ckpt", goals=10)
    assert agent.cfg.unroll_steps == 2
    # resume continues the counters up to the budget
    more = train(QUICK, out, episodes=EPISODES, max_steps=60, num_envs=1, resume=True)
    assert more["episodes"] == EPISODES and not more["stopped"]
    assert more["updates"] >= summary["updates"]  # replay restarts empty
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["episode"] for x in lines if '"kind": "episode"' in x] == [1, 2, 3, 4]


@pytest.mark.slow
def test_stop_from_another_thread(tmp_path):
    control = TrainControl()
    result = {}

    def on_metrics(record):
        if record["kind"] == "episode":
            control.stop()

    # two envs, as in `lab bench train`'s test: one compiled search serves both
    t = threading.Thread(target=lambda: result.update(
        train(QUICK, tmp_path / "run", episodes=EPISODES, max_steps=40, num_envs=2,
              control=control, on_metrics=on_metrics)))
    t.start()
    t.join(timeout=300)
    assert not t.is_alive()
    assert result["stopped"] and result["episodes"] == 1
    assert control.status()["state"] == "stopped"


def _stop_at_episode(n: int) -> tuple[TrainControl, object]:
    """A control and an on_metrics that stops the run once its n-th episode is recorded."""
    control = TrainControl()

    def on_metrics(record):
        if record["kind"] == "episode" and record["episode"] >= n:
            control.stop()

    return control, on_metrics


@pytest.mark.slow
def test_a_second_run_with_the_same_settings_reuses_the_compiled_learner(tmp_path):
    """The page's Train pressed again: the second run updates through the first's compiled
    program, and so does a run with another budget (the schedule is an argument)."""
    from lab.nts import make_config
    from lab.nts.trainer import shared_learner

    compiles, decays = [], []
    for run, episodes in (("a", EPISODES), ("b", EPISODES), ("c", EPISODES + 3)):
        control, on_metrics = _stop_at_episode(2)
        summary = train(QUICK, tmp_path / run, episodes=episodes, max_steps=30, num_envs=1,
                        control=control, on_metrics=on_metrics)
        assert summary["updates"] >= 1
        cfg = make_config(json.loads((tmp_path / run / "config.json").read_text()))
        learner = shared_learner(cfg)
        compiles.append(learner.compiles)
        decays.append(learner.config.decay_steps)
    assert compiles[0] >= 1 and compiles == [compiles[0]] * 3, compiles
    assert decays[0] == decays[1] < decays[2]  # each run on its own budget's schedule


def test_cli_rejects_bad_arguments(tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "none"), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint" in err and "Traceback" not in err
    assert main(["train", "--episodes", "0", "--out", str(tmp_path / "x")]) == 2
    assert main(["train", "--set", "loss.bogus=1", "--out", str(tmp_path / "y")]) == 2
    assert "unknown NTS setting loss.bogus" in capsys.readouterr().err
    assert main(["train", "--set", "discount=0.9", "--out", str(tmp_path / "y")]) == 2
    assert "SECTION.FIELD=VALUE" in capsys.readouterr().err
    assert main(["train", "--set", "train.discount=0.9", "--out", str(tmp_path / "y")]) == 2
    assert "discount is a loss setting: --set loss.discount" in capsys.readouterr().err
    assert main(["train", "--set", "novalue", "--out", str(tmp_path / "z")]) == 2
    assert "SECTION.FIELD=VALUE" in capsys.readouterr().err
    assert main(["train", "--set", "train.seed=3", "--out", str(tmp_path / "w")]) == 2
    assert "--set seed: use its own option" in capsys.readouterr().err
    assert main(["train", "--pose-estimator", "learned", "--out", str(tmp_path / "v")]) == 2
    assert "add --noise" in capsys.readouterr().err
    for bad in ("true", "magic"):  # the true pose is no estimator to train with
        assert main(["train", "--noise", "--pose-estimator", bad,
                     "--out", str(tmp_path / "u")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"unknown pose estimator {bad!r}; choose one of none, scan, " \
            "learned" in err[0], err
    assert not (tmp_path / "u").exists() and not (tmp_path / "v").exists()
    with pytest.raises(SystemExit):
        main(["train", "--goals", "7"])


@pytest.mark.slow
def test_demos_warm_start_trains_the_full_loss_then_self_play_goes_on(tmp_path):
    cfg = {**QUICK, "warm_start_steps": 4, "warm_start_episodes": 1}
    out = tmp_path / "run"
    control, on_metrics = _stop_at_episode(1)
    summary = train(cfg, out, episodes=EPISODES, max_steps=40, num_envs=1, control=control,
                    on_metrics=on_metrics)
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    kinds = [r["kind"] for r in records]
    warm = records[kinds.index("warm_start")]
    assert warm["steps"] == 4 and warm["decisions"] >= 2
    for key in ("value_loss", "reward_loss", "policy_loss", "map_loss", "obstacle_iou"):
        assert key in warm, key
    assert kinds.index("update") < kinds.index("warm_start") < kinds.index("episode")
    # self-play still owes its own updates (replay ratio 1) on top of the warm start's
    episode = records[kinds.index("episode")]
    assert summary["updates"] > 4 + 0 and summary["updates"] >= 4 + episode["decisions"] - 1
    assert summary["elapsed_s"] >= warm["wall_s"]
    warm_agent = make_agent(checkpoint=out / "warm_start.ckpt", goals=10)  # before self-play
    assert warm_agent.cfg.warm_start_steps == 4
    # a resumed run does not warm-start again
    control, on_metrics = _stop_at_episode(2)
    train(cfg, out, episodes=EPISODES, max_steps=40, num_envs=1, resume=True, control=control,
          on_metrics=on_metrics)
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["kind"] for r in records].count("warm_start") == 1
    with pytest.raises(Exception, match="warm_start_steps"):
        train({**cfg, "warm_start_steps": -1}, tmp_path / "bad", episodes=1, max_steps=40)


def test_training_under_noise_defaults_to_the_learned_estimator():
    from lab.cli import build_parser
    from lab.nts.cli import config_from_args
    from lab.nts.config import make_config

    def estimator(*flags):
        args = build_parser(["train"]).parse_args(["train", *flags])
        return make_config(config_from_args(args)).pose_estimator

    assert estimator("--noise") == "learned"  # as lab eval --noise gives NTS agents
    assert estimator("--noise", "--pose-estimator", "scan") == "scan"
    assert estimator("--noise", "--pose-estimator", "none") == "none"
    assert estimator() == "none"  # noise-free: nothing to refine
    assert make_config(TINY, noise=True).pose_estimator == "learned"
    noisy_scan = make_config(TINY, noise=True, pose_estimator="scan")
    assert make_config(noisy_scan, seed=3).pose_estimator == "scan"  # kept once chosen


def test_boolean_pose_estimator_configs_still_load():
    from lab.nts.checkpoints import load_nts
    from lab.nts.config import config_from_dict
    from lab.paths import CHECKPOINTS_DIR

    assert config_from_dict({"noise": True, "pose_estimator": True}).pose_estimator == "scan"
    assert config_from_dict({"noise": True, "pose_estimator": False}).pose_estimator == "none"
    for g in (4, 10):
        cfg, _, _, _ = load_nts(CHECKPOINTS_DIR / f"nts{g}.ckpt")
        assert cfg.goals == g and not cfg.noise and cfg.pose_estimator == "none"


def test_training_envs_follow_the_config_noise_and_target_the_true_pose():
    from lab.nts.config import ConfigError, make_config
    from lab.nts.envs import SlamTargetsFn, make_env
    from lab.nts.targets import pose_target
    from lab.scenes import SMALL_SCENE

    learned = make_env(make_config(TINY, frame_size=64, noise=True), SMALL_SCENE, 200)
    assert callable(learned.pose_estimator)  # the frame-to-frame net's factory
    assert learned.reset(seed=1)[1]["pose_estimator"]
    cfg = make_config(TINY, frame_size=64, noise=True, pose_estimator="scan")
    env = make_env(cfg, SMALL_SCENE, 200)
    obs, info = env.reset(seed=1)
    assert env.pose_estimator is True and info["pose_noise"] and info["pose_estimator"]
    for _ in range(3):
        obs, _, _, _, info = env.step(int(np.flatnonzero(info["valid_goals"])[-1]))
    assert np.hypot(*(info["sensor_pose"][:2] - info["pose"][:2])) > 1e-4  # the sensor drifts
    target = SlamTargetsFn(cfg)(info)["pose"]
    np.testing.assert_allclose(target, pose_target(info["pose"], info["map_frame"]), atol=1e-6)
    _, plain = make_env(make_config(TINY, frame_size=64), SMALL_SCENE, 200).reset(seed=1)
    assert not plain["pose_noise"] and not plain["pose_estimator"]
    with pytest.raises(ConfigError, match="pose_estimator needs noise"):
        make_config(TINY, pose_estimator="scan")


def test_a_run_can_start_from_given_parameters(tmp_path):
    """`train(params=...)`: the loop starts from those parameters (a fine-tune from a
    checkpoint); parameters of another model are refused before any env is built."""
    import jax

    from lab.agent import CheckpointError
    from lab.nts import make_config
    from lab.nts.checkpoints import param_shapes
    from lab.nts.model import init_params
    from lab.nts.trainer import make_loop, shared_learner

    cfg = make_config({**QUICK, "episodes": EPISODES})
    start = init_params(shared_learner(cfg).model, cfg, seed=5)
    loop, _ = make_loop(cfg, tmp_path, control=TrainControl(), log=lambda r: None, records=[],
                        max_steps=30, params=start)
    try:
        for got, want in zip(jax.tree_util.tree_leaves(loop.state.params),
                             jax.tree_util.tree_leaves(start), strict=True):
            np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    finally:
        loop.acting.close()
    other = make_config({**QUICK, "goals": 4})
    # the other model's shapes are what is refused (its init would compile for nothing)
    params = jax.tree_util.tree_map(lambda s: np.zeros(s.shape, s.dtype), param_shapes(other))
    with pytest.raises(CheckpointError, match="the parameters to start from"):
        train(QUICK, tmp_path / "b", episodes=EPISODES, max_steps=30, params=params)
    assert not (tmp_path / "b" / "config.json").exists()
