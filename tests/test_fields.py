"""Every config dataclass checks its fields when it is built: a bad value of any type is one
ConfigError line naming the field, never another exception; good values build."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lab.agent import ModelConfig, SearchConfig, TrainConfig
from lab.fields import ConfigError, check_fields
from lab.nts.config import PRESETS, NTSConfig

BASES = {
    "NTSConfig": PRESETS["small"],
    "ModelConfig": ModelConfig(num_actions=3),
    "SearchConfig": SearchConfig(),
    "TrainConfig": TrainConfig(),
}
NASTY = st.one_of(
    st.text(max_size=30),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e400, -1e400, 1e300, -1.0, -(10**9)]),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.none(),
    st.lists(st.integers(-(10**6), 10**6), max_size=12).map(tuple),
    st.tuples(st.floats(), st.text(max_size=3)),
)


@pytest.mark.parametrize("name", sorted(BASES))
@settings(max_examples=400, deadline=None)
@given(data=st.data())
def test_any_value_of_any_field_builds_or_is_one_config_error(name, data):
    base = BASES[name]
    field = data.draw(st.sampled_from([f.name for f in dataclasses.fields(base)]))
    value = data.draw(NASTY)
    try:
        built = dataclasses.replace(base, **{field: value})
    except ConfigError as e:
        text = str(e)
        assert field in text and "\n" not in text and len(text) < 300, text
        return
    assert getattr(built, field) == value or value != value  # NaN never equals itself


@pytest.mark.parametrize("name, field, value, message", [
    ("NTSConfig", "num_simulations", "abc", "num_simulations must be an integer"),
    ("NTSConfig", "num_simulations", 10**9, r"num_simulations = 1000000000 is outside \[1, "),
    ("NTSConfig", "learning_rate", math.nan, "learning_rate must be a finite number"),
    ("NTSConfig", "learning_rate", -1.0, "learning_rate = -1.0 is outside"),
    ("NTSConfig", "hidden_channels", 10**6, "hidden_channels = 1000000 is outside"),
    ("NTSConfig", "map_size", 4096, "map_size = 4096 is outside"),
    ("NTSConfig", "trajectories", 10**8, "trajectories = 100000000 is outside"),
    ("NTSConfig", "value_support", 10**7, "value_support = 10000000 is outside"),
    ("NTSConfig", "reward_scale", 0.0, "reward_scale = 0.0 is outside"),
    ("NTSConfig", "l2", math.nan, "l2 must be a finite number"),
    ("NTSConfig", "unroll_steps", 10**6, "unroll_steps = 1000000 is outside"),
    ("NTSConfig", "max_minutes", -5.0, "max_minutes = -5.0 is outside"),
    ("NTSConfig", "frame_size", 100_000, "frame_size = 100000 is outside"),
    ("NTSConfig", "noise", 1, "noise must be True or False"),
    ("TrainConfig", "learning_rate", math.inf, "learning_rate must be a finite number"),
    ("SearchConfig", "num_simulations", 1.5, "num_simulations must be an integer"),
    ("ModelConfig", "backbone", "transformer", "backbone must be one of mlp, resnet"),
])
def test_the_refusal_names_the_field_and_its_range(name, field, value, message):
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(BASES[name], **{field: value})


def test_presets_and_defaults_build():
    for base in BASES.values():
        assert dataclasses.replace(base) == base
    assert isinstance(PRESETS["paper"], NTSConfig)


def test_check_fields_by_hand():
    @dataclasses.dataclass(frozen=True)
    class C:
        n: int = 3
        x: float = 0.5
        mode: str = "a"
        sizes: tuple[int, ...] = (1, 2)
        flag: bool = False
        bound: float | None = None

    spec = {"n": (1, 10), "x": (0.0, 1.0), "mode": ("a", "b"), "sizes": (1, 8),
            "bound": (0.0, 5.0)}
    check_fields(C(), spec)
    check_fields(C(bound=2.0), spec)
    for bad, field in ((C(n=0), "n"), (C(n=True), "n"), (C(x=math.nan), "x"),
                       (C(mode="c"), "mode"), (C(sizes=(1, 9)), "sizes"), (C(sizes=()), "sizes"),
                       (C(flag="yes"), "flag"), (C(bound=-1.0), "bound")):
        with pytest.raises(ConfigError, match=rf"where: {field}"):
            check_fields(bad, spec, where="where")
