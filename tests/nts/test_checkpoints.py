"""NTS checkpoints: stored configs are range-checked and parameters dtype-checked before a
model is built from them (a stored ``num_simulations: 1e9``, or float16/int64/complex64
parameters, would otherwise fail or exhaust memory at the next step)."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from lab.agent import CheckpointError
from lab.nts.checkpoints import (
    check_config_dict,
    check_params,
    load_nts,
    param_shapes,
    save_nts,
)
from lab.nts.config import PRESETS, RANGES


def _zeros(cfg, dtype=np.float32):
    return jax.tree_util.tree_map(lambda s: np.zeros(s.shape, dtype), param_shapes(cfg))


def test_presets_pass_the_ranges():
    for name, cfg in PRESETS.items():
        assert check_config_dict(cfg.to_dict(), name) == cfg


@pytest.mark.parametrize("key, value, message", [
    ("num_simulations", 1e9, "must be an integer"),
    ("num_simulations", 5000, r"outside \[1, 1000\]"),
    ("num_simulations", True, "must be an integer"),
    ("num_simulations", "16", "must be an integer"),
    ("hidden_channels", 10**6, "outside"),
    ("frame_size", 4096, "outside"),
    ("learning_rate", float("nan"), "finite number"),
    ("discount", 2.0, "outside"),
    ("repr_channels", [16, 10**5, 32], r"1-8 integers in \[1, 512\]"),
    ("repr_channels", list(range(1, 40)), "1-8 integers"),
    ("policy", ["gumbel"], "must be one of gumbel, muzero"),
    ("name", "x" * 1000, "short string"),
])
def test_out_of_range_settings_are_refused(key, value, message):
    d = dict(PRESETS["small"].to_dict(), **{key: value})
    with pytest.raises(CheckpointError, match=message):
        check_config_dict(d, "ckpt")


def test_every_range_names_a_field():
    assert set(RANGES) <= set(PRESETS["small"].to_dict())


@pytest.mark.parametrize("dtype", ["float16", "int64", "complex64", "float64"])
def test_params_of_another_dtype_are_refused(tiny_cfg, dtype):
    with pytest.raises(CheckpointError, match=f"dtype {dtype}"):
        check_params(_zeros(tiny_cfg, dtype), tiny_cfg)
    check_params(_zeros(tiny_cfg), tiny_cfg)


def test_load_refuses_a_stored_config_out_of_range(tiny_cfg, tmp_path):
    path = save_nts(tmp_path / "ok.ckpt", _zeros(tiny_cfg), tiny_cfg)
    cfg, _, _, _ = load_nts(path)
    assert cfg == tiny_cfg
    from tests.fuzz import cases

    meta, arrays = cases.read_ckpt(path)
    meta["config"]["nts"]["num_simulations"] = 1e9
    bad = tmp_path / "sims.ckpt"
    bad.write_bytes(cases.write_ckpt(meta, arrays))
    with pytest.raises(CheckpointError, match="num_simulations"):
        load_nts(bad)
    meta["config"]["nts"]["num_simulations"] = tiny_cfg.num_simulations
    half = tmp_path / "f16.ckpt"
    half.write_bytes(cases.write_ckpt(meta, {k: v.astype(np.float16) for k, v in arrays.items()}))
    with pytest.raises(CheckpointError, match="float16"):
        load_nts(half)
