"""benchmarks/classic_control.py takes any discrete Gymnasium task and says in one line why it
cannot run one; benchmarks/explore_probe.py counts goals per episode."""

import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))

import classic_control  # noqa: E402
import explore_probe  # noqa: E402


def test_any_discrete_task_with_its_specs_threshold():
    assert classic_control.threshold("CartPole-v1") == 475.0
    assert classic_control.threshold("FrozenLake-v1") == 0.7  # from its Gymnasium spec
    assert classic_control.check_task("FrozenLake-v1") is None
    assert "not Discrete" in classic_control.check_task("Pendulum-v1")
    assert "NoSuchTask-v0" in classic_control.check_task("NoSuchTask-v0")


def test_a_bad_task_stops_the_benchmark_with_one_line(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["classic_control.py", "--tasks", "Pendulum-v1"])
    try:
        classic_control.main()
    except SystemExit as e:
        assert str(e).startswith("cannot run: Pendulum-v1") and "\n" not in str(e)
    else:
        raise AssertionError("no SystemExit")


def test_explore_probe_counts_one_outcome_per_episode():
    elites = explore_probe.explore.ELITES
    for scheme in explore_probe.SCHEMES:
        g = explore_probe.goals("MountainCar-v0", scheme, episodes=3, seed=0)
        assert len(g) == 3 and set(g) <= {0, 1}
    assert explore_probe.explore.ELITES == elites  # the "fresh" scheme turns them back on


def test_dqn_reference_follows_the_zoos_schedule_and_reports_each_evaluation():
    import dqn_reference

    hp = dqn_reference.HYPERPARAMS["Acrobot-v1"]
    assert dqn_reference._epsilon(0, hp) == 1.0
    assert abs(dqn_reference._epsilon(6_000, hp) - 0.55) < 1e-9  # halfway through 12% of 1e5
    assert abs(dqn_reference._epsilon(50_000, hp) - 0.1) < 1e-9
    # CartPole's first 128 updates come at step 1,024 (learning_starts 1,000, train_freq 256)
    run = dqn_reference.run_one("CartPole-v1", seed=0, budget=1_100, eval_every=550)
    assert [e["env_steps"] for e in run["evals"]] == [550, 1_100]
    assert run["best_eval_mean"] == max(e["eval_mean"] for e in run["evals"]) >= 8.0
    assert run["env_steps_to_solve"] is None


def test_greedy_probe_counts_every_decision_of_its_episodes():
    import jax
    import numpy as np

    import greedy_probe  # noqa: E402
    from lab.agent import ModelConfig, MuZeroModel, SearchConfig

    model = MuZeroModel(ModelConfig(num_actions=3), SearchConfig(num_simulations=4))
    params = model.init(jax.random.PRNGKey(0), np.zeros((1, 6), np.float32))
    returns, counts, finals = greedy_probe.greedy_episodes(model, params, 2, seed=0)
    assert len(returns) == 2 and counts.shape == (3,) and finals[0].shape == (6,)
    # Acrobot pays -1 per step but 0 on the step that reaches the goal.
    steps = -sum(returns)
    assert steps <= counts.sum() <= steps + 2
    # Another task (--task): CartPole pays +1 for every decision.
    model = MuZeroModel(ModelConfig(num_actions=2), SearchConfig(num_simulations=4))
    params = model.init(jax.random.PRNGKey(0), np.zeros((1, 4), np.float32))
    returns, counts, finals = greedy_probe.greedy_episodes(model, params, 2, seed=0,
                                                           task="CartPole-v1")
    assert counts.shape == (2,) and counts.sum() == sum(returns)
    # An episode that ended before the 500-step cap ended off the track or with the pole down.
    for ret, (x, _, theta, _) in zip(returns, finals):
        assert ret == 500 or abs(x) > 2.4 or abs(theta) > 0.2095
