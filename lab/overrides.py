"""The one ``--set section.field=value`` grammar of `lab train`, `lab eval` and the benchmarks.

A value is read as a Python literal where it parses as one (``3``, ``0.5``, ``True``,
``(16, 8)``, ``None``), else kept as a string (``gumbel``). Which sections and fields exist is
the caller's business: NTS has ``model``, ``search``, ``loss`` and ``train``
(`lab.nts.config`), the toolkit ``model``, ``search`` and ``train`` (`lab.agent.types`).
"""

from __future__ import annotations

import ast
import dataclasses
from collections.abc import Mapping
from typing import Any


class OverrideError(ValueError):
    """A ``--set`` item is malformed or names a setting that does not exist."""


def parse_sets(items: list[str]) -> dict[str, dict[str, Any]]:
    """``["search.max_considered=4", ...]`` -> ``{"search": {"max_considered": 4}}``."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        section, dot, field = key.partition(".")
        if not sep or not dot or not section or not field:
            raise OverrideError(f"--set expects SECTION.FIELD=VALUE, got {item!r}")
        try:
            parsed: Any = ast.literal_eval(value)
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            parsed = value
        out.setdefault(section, {})[field] = parsed
    return out


def flatten_sections(settings: dict[str, dict[str, Any]], section_of: Mapping[str, str],
                     label: str) -> dict[str, Any]:
    """`parse_sets`'s ``{section: {field: value}}`` -> ``{field: value}`` for a flat config
    whose fields each belong to one section (``section_of``: field -> section). OverrideError
    names an unknown section or setting (``label``: whose, e.g. "NTS"), or a field set under
    another section than its own."""
    sections = list(dict.fromkeys(section_of.values()))
    out: dict[str, Any] = {}
    for section, fields in settings.items():
        if section not in sections:
            raise OverrideError(f"unknown {label} section {section!r}; choose one of "
                                f"{', '.join(sections)}")
        for key, value in fields.items():
            own = section_of.get(key)
            if own is None:
                raise OverrideError(f"unknown {label} setting {section}.{key}")
            if own != section:
                raise OverrideError(f"{key} is a {own} setting: --set {own}.{key}=...")
            out[key] = value
    return out


def apply_sets(configs: dict[str, Any], settings: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``{section: dataclass instance}`` with `parse_sets`'s settings replaced (lists become
    tuples); OverrideError names an unknown section or field."""
    out = dict(configs)
    for section, fields in settings.items():
        if section not in out:
            raise OverrideError(f"unknown section {section!r}; choose one of "
                                f"{', '.join(sorted(configs))}")
        known = {f.name for f in dataclasses.fields(out[section])}
        unknown = sorted(set(fields) - known)
        if unknown:
            raise OverrideError(f"unknown setting {section}.{unknown[0]}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}
        out[section] = dataclasses.replace(out[section], **values)
    return out
