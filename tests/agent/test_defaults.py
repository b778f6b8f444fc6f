"""fit's defaults: documented in lab.agent's docstring exactly as the dataclasses set them,
scale-free supports, options opt-in, and old checkpoints keep their h(x) supports."""

import ast
import dataclasses
import re

import pytest

import lab.agent
from lab.agent import (
    AgentError,
    ModelConfig,
    SearchConfig,
    TrainConfig,
    config_from_dict,
    config_to_dict,
)

CLASSES = {"ModelConfig": ModelConfig, "SearchConfig": SearchConfig, "TrainConfig": TrainConfig}
# The settings that make the defaults work beyond CartPole: each must be documented.
MUST_DOCUMENT = {
    "ModelConfig": {
        "value_transform",
        "support_bound",
        "value_support",
        "reward_support",
        "discount",
    },
    "SearchConfig": {
        "policy",
        "num_simulations",
        "q_floor",
        "explore_epsilon",
        "explore_when_flat",
        "explore_flat_policy",
        "explore_imitate",
        "explore_mu",
        "explore_max_repeat",
    },
    "TrainConfig": {
        "td_steps",
        "unroll_steps",
        "replay_ratio",
        "reanalyse_fraction",
        "priority_alpha",
        "temperature_schedule",
        "value_weight",
        "consistency_weight",
        "consistency_when_flat",
    },
}


def documented_defaults(doc: str) -> dict[str, dict[str, object]]:
    """{class: {field: value}} from the docstring's "Defaults" block (until a blank line)."""
    start = doc.index("Defaults")
    block = doc[start:].split("\n\n", 1)[0].splitlines()[1:]
    out: dict[str, dict[str, object]] = {}
    current = None
    for line in block:
        for token in line.split():
            if token in CLASSES:
                current = token
                out.setdefault(current, {})
            elif "=" in token and current is not None:
                key, value = token.split("=", 1)
                out[current][key] = ast.literal_eval(value)
    return out


def test_docstring_lists_the_defaults_as_set():
    docs = documented_defaults(lab.agent.__doc__)
    for name, cls in CLASSES.items():
        defaults = {f.name: f.default for f in dataclasses.fields(cls)}
        assert MUST_DOCUMENT[name] <= set(docs.get(name, {})), (name, docs.get(name))
        for key, value in docs[name].items():
            assert key in defaults, f"{name}.{key} is documented but is not a field"
            assert defaults[key] == value, (
                f"{name}.{key}: documented {value!r}, is {defaults[key]!r}"
            )


def test_documented_defaults_parser_catches_a_wrong_value():
    doc = 'x\n\nDefaults:\n  ModelConfig discount=0.5 value_transform="h"\n\nmore'
    assert documented_defaults(doc) == {"ModelConfig": {"discount": 0.5, "value_transform": "h"}}
    defaults = {f.name: f.default for f in dataclasses.fields(ModelConfig)}
    assert defaults["discount"] != 0.5


def test_defaults_are_scale_free_and_options_are_opt_in():
    m = ModelConfig(num_actions=3)
    # the symlog bound is sized to the task (fit measures its rewards): 6 for |r| <= 1
    assert m.value_transform == "symlog" and m.support_bound is None
    assert m.bound() == 6.0 and m.bound(1e3) == 13.0
    assert 0.95 <= m.discount < 1.0
    # ez-greedy options are off by default (they cost CartPole, benchmarks/README.md) and
    # one switch away for tasks whose reward needs momentum
    assert SearchConfig().explore_epsilon == 0.0
    assert SearchConfig(explore_epsilon=0.2, explore_anneal=True).explore_epsilon == 0.2
    assert TrainConfig().replay_ratio == 1.0


def test_old_checkpoint_configs_keep_h_supports():
    """A config written before value_transform existed decodes with MuZero's h(x)."""
    d = config_to_dict(ModelConfig(num_actions=2), SearchConfig(), TrainConfig())
    del d["model"]["value_transform"]
    model, _, _ = config_from_dict(d)
    assert model.value_transform == "h"
    d = config_to_dict(ModelConfig(num_actions=2), SearchConfig())
    assert config_from_dict(d)[0].value_transform == "symlog"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"value_transform": "log"},
        {"support_bound": 0.0},
        {"value_support": 0},
    ],
)
def test_bad_model_support_settings_raise(kwargs):
    with pytest.raises(AgentError, match=re.escape(next(iter(kwargs)))):
        ModelConfig(num_actions=2, **kwargs)


@pytest.mark.parametrize("kwargs", [{"explore_epsilon": 1.5}, {"explore_max_repeat": 0},
                                    {"explore_flat_policy": "boltzmann"},
                                    {"explore_imitate": 1.5}])
def test_bad_exploration_settings_raise(kwargs):
    with pytest.raises(AgentError, match="explore"):
        SearchConfig(**kwargs)
