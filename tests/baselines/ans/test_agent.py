"""The ANS agent, with either goal head, acts in a short episode; a corrupt checkpoint is one
line and changes nothing."""

import jax
import numpy as np
import pytest

from lab.baselines.ans import ANSCheckpointError, load_ans, save_ans
from lab.baselines.ans.agent import ANSAgent
from lab.baselines.ans.network import init_params
from lab.env import ExplorationEnv

from .helpers import tiny


@pytest.fixture(scope="module", params=["grid", "gaussian"])
def agent(request):
    cfg = tiny(head=request.param)
    return ANSAgent(params=init_params(cfg, jax.random.PRNGKey(0)), cfg=cfg)


def test_acts_with_valid_goal_cells(agent):
    env = ExplorationEnv("studio", goals=4, max_steps=75)
    obs, info = env.reset(seed=0)
    agent.reset(obs, info, seed=0)
    done, n = False, 0
    while not done:
        valid = info["valid_goals"]
        d = agent.act(obs, info)
        assert 0 <= d.action < 16 and (valid[d.action] or not valid.any())
        assert np.isfinite(d.value)
        obs, _, term, trunc, info = env.step(d.action)
        done, n = term or trunc, n + 1
    assert n >= 3
    for k in (0, 9, 15):  # one reachable cell: the agent takes it, whatever its logits
        only = np.zeros(16, bool)
        only[k] = True
        assert agent.act(obs, dict(info, valid_goals=only)).action == k


def test_save_load_and_a_corrupt_file(agent, tmp_path):
    path = agent.save(tmp_path / "ans.ckpt")
    cfg, params, _, _ = load_ans(path)
    assert cfg == agent.cfg
    before = agent.params
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(path.read_bytes()[:200])  # truncated
    for broken in (bad, tmp_path / "missing.ckpt"):
        with pytest.raises(ANSCheckpointError) as e:
            agent.load(broken)
        assert "\n" not in str(e.value) and str(broken) in str(e.value)
        assert agent.params is before
    nan = jax.tree_util.tree_map(lambda x: np.full_like(x, np.nan), params)
    save_ans(tmp_path / "nan.ckpt", nan, cfg)
    with pytest.raises(ANSCheckpointError, match="NaN"):
        agent.load(tmp_path / "nan.ckpt")
    assert agent.params is before
    agent.load(path)  # a good one swaps in
    assert agent.params is not before


def test_registry_builds_it(tmp_path, agent):
    from lab.evaluation.registry import AGENTS, make_agent

    assert "ans" in AGENTS
    path = agent.save(tmp_path / "mine.ckpt")
    assert make_agent(str(path)).name == "ans"
    with pytest.raises(ValueError, match="does not search"):
        make_agent("ans", search={"num_simulations": 4})


def test_race_takes_it(tmp_path, agent):
    from lab.session.race import RACE_AGENTS, race_agent

    assert "ans" in RACE_AGENTS
    path = agent.save(tmp_path / "mine.ckpt")
    assert race_agent(str(path)).name == "ans"


def test_the_shipped_checkpoint_loads():
    from lab.baselines.ans.agent import shipped_checkpoint

    cfg, params, _, counters = load_ans(shipped_checkpoint())
    assert cfg.goals == 10 and cfg.scenes == "train" and counters["episodes"] > 0
