"""fit's defaults: documented in docs/toolkit.md exactly as the dataclasses set them, and
scale-free supports."""

import ast
import dataclasses
import re
from pathlib import Path

import pytest

from lab.agent import AgentError, ModelConfig, SearchConfig, TrainConfig

TOOLKIT_DOC = Path(__file__).resolve().parents[2] / "docs" / "toolkit.md"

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
        "dirichlet_fraction",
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
        "flat_task_aids",
    },
}


def documented_defaults(doc: str) -> dict[str, dict[str, object]]:
    """{class: {field: value}} from the "Defaults:" block (until a blank line)."""
    start = doc.index("Defaults:\n")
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


def test_the_toolkit_page_lists_the_defaults_as_set():
    docs = documented_defaults(TOOLKIT_DOC.read_text())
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


def test_defaults_are_scale_free():
    m = ModelConfig(num_actions=3)
    # the symlog bound is sized to the task (fit measures its rewards): 6 for |r| <= 1
    assert m.value_transform == "symlog" and m.support_bound is None
    assert m.bound() == 6.0 and m.bound(1e3) == 13.0
    assert 0.95 <= m.discount < 1.0
    assert TrainConfig().replay_ratio == 1.0 and TrainConfig().flat_task_aids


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
