"""Checkpoint round trip and every kind of bad file, each leaving the caller's state intact."""

import json
import zipfile

import jax
import numpy as np
import pytest
from .agent_helpers import fixed_batch, tiny_config

from lab.agent import (
    CheckpointError,
    Learner,
    MuZeroModel,
    TrainConfig,
    load_checkpoint,
    save_checkpoint,
)


@pytest.fixture(scope="module")
def trained():
    model = MuZeroModel(tiny_config())
    learner = Learner(model, TrainConfig(unroll_steps=3, batch_size=16))
    batch = fixed_batch()
    state = learner.init(jax.random.PRNGKey(0), batch.obs)
    state, _ = learner.update(state, batch)
    return learner, jax.device_get(state)


def _leaves(tree):
    return [np.array(x) for x in jax.tree_util.tree_leaves(tree)]


def test_round_trip(tmp_path, trained):
    learner, state = trained
    path = save_checkpoint(
        tmp_path / "a.npz",
        state.params,
        state.opt_state,
        {"model": {"num_actions": 3}},
        {"env_steps": 42},
    )
    ck = load_checkpoint(path, state.params, state.opt_state)
    assert ck.config == {"model": {"num_actions": 3}} and ck.counters == {"env_steps": 42}
    for a, b in zip(
        _leaves(ck.params) + _leaves(ck.opt_state), _leaves(state.params) + _leaves(state.opt_state)
    ):
        np.testing.assert_array_equal(a, b)
    assert jax.tree_util.tree_structure(ck.opt_state) == jax.tree_util.tree_structure(
        state.opt_state
    )
    assert not list(tmp_path.glob("*.tmp"))
    # Loading without templates still gives haiku params.
    assert set(load_checkpoint(path).params) == set(state.params)


def _corrupt(kind, path, state, tmp_path):
    save_checkpoint(path, state.params, state.opt_state, {}, {})
    data = path.read_bytes()
    if kind == "missing":
        return tmp_path / "nope.npz"
    if kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "garbage":
        path.write_bytes(b"not a checkpoint at all" * 100)
    elif kind == "wrong_version":
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays["__meta__"]))
        meta["format_version"] = 999
        arrays["__meta__"] = np.array(json.dumps(meta))
        np.savez(path, **arrays)
    elif kind == "mismatched":
        other = MuZeroModel(tiny_config(latent_dim=12))
        p = other.init(jax.random.PRNGKey(0), np.zeros((1, 4), np.float32))
        save_checkpoint(path, p, state.opt_state, {}, {})
    elif kind == "no_meta":
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("x.npy", b"")
    return path


@pytest.mark.parametrize(
    "kind", ["missing", "truncated", "garbage", "wrong_version", "mismatched", "no_meta"]
)
def test_bad_files_raise_and_leave_state(kind, tmp_path, trained):
    _, state = trained
    before = _leaves(state.params)
    path = _corrupt(kind, tmp_path / "c.npz", state, tmp_path)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(path, state.params, state.opt_state)
    assert str(path) in str(e.value)
    for a, b in zip(before, _leaves(state.params)):
        np.testing.assert_array_equal(a, b)


def test_failed_save_keeps_old_file(tmp_path, trained):
    _, state = trained
    path = save_checkpoint(tmp_path / "k.npz", state.params, state.opt_state, {}, {"n": 1})
    with pytest.raises(CheckpointError):
        save_checkpoint(path, state.params, state.opt_state, {"bad": object()}, {})
    assert load_checkpoint(path).counters == {"n": 1}
