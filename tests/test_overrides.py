"""`lab.overrides`: the one ``--set section.field=value`` grammar, its parsing and the flat
configs' section check that NTS and ANS share."""

from __future__ import annotations

import pytest

from lab.overrides import OverrideError, flatten_sections, parse_sets

SECTION_OF = {"lr": "ppo", "clip": "ppo", "size": "model"}


def test_parse_reads_literals_and_keeps_words():
    assert parse_sets(["ppo.lr=1e-3", "model.channels=(4, 8)", "search.policy=gumbel"]) == {
        "ppo": {"lr": 1e-3}, "model": {"channels": (4, 8)}, "search": {"policy": "gumbel"}}
    with pytest.raises(OverrideError, match="SECTION.FIELD=VALUE"):
        parse_sets(["lr=3"])


def test_flatten_takes_each_field_under_its_own_section_only():
    assert flatten_sections({"ppo": {"lr": 0.1, "clip": 0.3}, "model": {"size": 8}},
                            SECTION_OF, "X") == {"lr": 0.1, "clip": 0.3, "size": 8}
    with pytest.raises(OverrideError, match=r"^unknown X section 'loss'; choose one of ppo, "
                                            r"model$"):
        flatten_sections({"loss": {"lr": 1}}, SECTION_OF, "X")
    with pytest.raises(OverrideError, match=r"^unknown X setting ppo\.bogus$"):
        flatten_sections({"ppo": {"bogus": 1}}, SECTION_OF, "X")
    with pytest.raises(OverrideError, match=r"^size is a model setting: --set model\.size=\.\.\.$"):
        flatten_sections({"ppo": {"size": 8}}, SECTION_OF, "X")
