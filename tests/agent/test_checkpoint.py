"""Checkpoint round trip and every kind of bad file, each leaving the caller's state intact."""

import json
import zipfile

import jax
import numpy as np
import pytest

from lab.agent import (
    CheckpointError,
    Learner,
    MuZeroModel,
    TrainConfig,
    load_checkpoint,
    save_checkpoint,
)

from .agent_helpers import fixed_batch, tiny_config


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


# -- hostile files: refused from headers and metadata, typed, before allocating ---------------
def _rewrite(path, change):
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    meta, arrays = change(meta, arrays)
    arrays["__meta__"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def _shapes(meta, arrays):
    return dict(meta, shapes={k: [list(v.shape), v.dtype.str]
                              for k, v in arrays.items() if k != "__meta__"})


def _cast_params(dtype):
    def change(meta, arrays):
        arrays = {k: v.astype(dtype) if k.startswith("p/") else v for k, v in arrays.items()}
        return _shapes(meta, arrays), arrays
    return change


HOSTILE = {
    "float16 params": (_cast_params("float16"), "dtype float16"),
    "int64 params": (_cast_params("int64"), "not floating point"),
    "complex64 params": (_cast_params("complex64"), "not floating point"),
    "text leaf": (lambda m, a: (m, dict(a, **{"o/0": np.array("x")})), "inconsistent"),
    "pickled object": (lambda m, a: (m, dict(a, **{"o/0": np.array([{"a": 1}], dtype=object)})),
                       "unsupported dtype object"),
    "key without name": (lambda m, a: (m, dict(a, **{"p/odd": np.zeros(2, np.float32)})),
                         "unexpected array"),
    "extra array": (lambda m, a: (m, dict(a, **{"o/999": np.zeros(2)})), "inconsistent"),
    "leaf count text": (lambda m, a: (dict(m, num_opt_leaves="3"), a), "optimiser leaves"),
    "config not object": (lambda m, a: (dict(m, config=[1, 2]), a), "config is not an object"),
    "shapes not list": (lambda m, a: (dict(m, shapes={k: 5 for k in m["shapes"]}), a),
                        "inconsistent"),
}


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_hostile_checkpoints_are_refused(kind, tmp_path, trained):
    _, state = trained
    path = save_checkpoint(tmp_path / "h.npz", state.params, state.opt_state, {}, {})
    change, message = HOSTILE[kind]
    _rewrite(path, change)
    with pytest.raises(CheckpointError, match=message):
        load_checkpoint(path, state.params, state.opt_state)


def test_template_dtype_must_match(tmp_path, trained):
    _, state = trained
    path = save_checkpoint(tmp_path / "d.npz", state.params, state.opt_state, {}, {})
    as64 = jax.tree_util.tree_map(lambda x: np.asarray(x, np.float64), state.params)
    with pytest.raises(CheckpointError, match="dtype float32 does not match the model's float64"):
        load_checkpoint(path, as64)


def test_huge_member_and_bad_deflate_refused(tmp_path):
    from tests.fuzz import cases

    big = tmp_path / "big.npz"
    big.write_bytes(cases.ckpt_big_member(4.5))  # 4.5 GiB of zeros declared, ~5 MB on disk
    with pytest.raises(CheckpointError, match="MiB"):
        load_checkpoint(big)
    bad = tmp_path / "z.npz"
    bad.write_bytes(cases.corrupt_deflate(cases.SHIPPED.read_bytes()))
    with pytest.raises(CheckpointError, match="corrupt|unreadable"):
        load_checkpoint(bad)
    for text, message in (("[" * 3000 + "]" * 3000, "nested"),
                          ('{"format_version": ' + "1" * 5000 + "}", "unreadable metadata")):
        meta = tmp_path / "m.npz"
        meta.write_bytes(cases.ckpt_meta_text(text))
        with pytest.raises(CheckpointError, match=message):
            load_checkpoint(meta)
