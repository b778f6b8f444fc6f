"""benchmarks/classic_control.py takes any discrete Gymnasium task and says in one line why it
cannot run one; the toolkit benchmarks share the --set grammar; the DQN reference follows
its schedule."""

import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCH))

import cartpole  # noqa: E402
import classic_control  # noqa: E402
import pytest  # noqa: E402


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


def test_the_benchmarks_read_section_field_settings():
    o = cartpole.parse_overrides(
        ["train.td_steps=5", "search.policy=gumbel", "model.latent_dim=32"]
    )
    assert o == {"model": {"latent_dim": 32}, "search": {"policy": "gumbel"},
                 "train": {"td_steps": 5}}
    for bad in (["td_steps=5"], ["loss.td_steps=5"], ["train.td_steps"]):
        with pytest.raises(SystemExit):
            cartpole.parse_overrides(bad)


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
