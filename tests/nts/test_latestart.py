"""Late-start self-play episodes (`lab.nts.latestart`)."""

import numpy as np
import pytest

from lab.env import ExplorationEnv
from lab.nts.latestart import LateStart
from lab.scenes import SMALL_SCENE, load_scene


@pytest.fixture(scope="module")
def scene():
    return load_scene(SMALL_SCENE)


def test_a_late_start_hands_over_after_a_frontier_prefix(scene):
    env = LateStart(ExplorationEnv(scenes=scene, frame_size=32, map_size=48, max_steps=300),
                    fraction=1.0, max_steps=200)
    obs, info = env.reset(seed=3)
    assert 100 <= info["steps"] == env.prefix_steps < 300
    assert info["coverage_ratio"] > 0.1 and len(info["curve"]) == info["steps"] // 25
    again, info2 = env.reset(seed=3)  # deterministic given the seed
    assert info2["steps"] == info["steps"]
    assert np.array_equal(again["map"], obs["map"])
    *_, truncated, info3 = env.step(0)
    assert info3["steps"] > info["steps"] and not truncated


def test_late_starts_come_at_the_asked_share(scene):
    env = LateStart(ExplorationEnv(scenes=scene, frame_size=32, map_size=48, max_steps=120),
                    fraction=0.5, max_steps=900)
    starts = []
    for seed in range(12):
        _, info = env.reset(seed=seed)
        starts.append(info["steps"])
        assert info["steps"] < 120  # never the whole budget
    tiny = LateStart(ExplorationEnv(scenes=scene, frame_size=32, map_size=48, max_steps=20),
                     fraction=1.0, max_steps=900)
    assert tiny.reset(seed=0)[1]["steps"] == 0  # no room for a prefix and a decision
    assert 2 <= sum(s > 0 for s in starts) <= 10
    plain = LateStart(ExplorationEnv(scenes=scene, frame_size=32, map_size=48, max_steps=120),
                      fraction=0.0, max_steps=900)
    assert plain.reset(seed=0)[1]["steps"] == 0


def test_the_trainer_wraps_its_self_play_envs_when_asked():
    from lab.nts.config import make_config
    from lab.nts.trainer import _make_envs

    cfg = make_config("small", late_start=0.5)
    envs = _make_envs(cfg, 2, scenes=SMALL_SCENE, max_steps=200)
    assert all(isinstance(e.env, LateStart) for e in envs.envs)
    plain = _make_envs(make_config("small"), 1, scenes=SMALL_SCENE, max_steps=200)
    assert not isinstance(plain.envs[0].env, LateStart)


def test_bad_late_start_settings_are_one_clear_error():
    from lab.nts.config import ConfigError, make_config

    with pytest.raises(ConfigError, match="late_start must be"):
        make_config("small", late_start=1.5)
    with pytest.raises(ConfigError, match="late_start_max_steps"):
        make_config("small", late_start=0.5, late_start_max_steps=50)
