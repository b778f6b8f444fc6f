"""Checking a config dataclass's fields when it is built: type, finiteness and range.

A config is refused with one ConfigError line naming the field and what it takes, before any
work starts, so that nonsense from a command line or a stored file (``"abc"``, NaN, ``1e999``,
``10**9`` simulations) never reaches an allocation or a JIT compile. The ranges allow what a
workstation or a GPU can run and refuse what no machine can. Leaf module: imports nothing
from `lab`.

    @dataclasses.dataclass(frozen=True)
    class Config:
        steps: int = 10
        def __post_init__(self):
            check_fields(self, {"steps": (1, 10_000)})
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

MAX_TEXT_CHARS = 64  # a free-text setting (a name, a key)
MAX_STAGES = 8  # entries of a tuple-of-integers setting


class ConfigError(ValueError):
    """A setting is unknown, of the wrong type or out of range; the message names it."""


def _kind(annotation: Any) -> tuple[str, bool]:
    """(kind, optional) of a field annotation: kind in int, float, bool, str, ints, floats."""
    if isinstance(annotation, str):  # `from __future__ import annotations`
        text = annotation.replace(" ", "")
        optional = text.endswith("|None") or text.startswith("Optional[")
        base = text.removesuffix("|None")
        for name in ("bool", "int", "float", "str"):
            if base == name:
                return name, optional
        if base.startswith("tuple[tuple[float"):
            return "pairs", optional
        if base.startswith("tuple[int"):
            return "ints", optional
        if base.startswith("tuple[float"):
            return "floats", optional
        return "any", optional
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _kind(args[0])[0], True
    for t, name in ((bool, "bool"), (int, "int"), (float, "float"), (str, "str")):
        if annotation is t:
            return name, False
    return "any", False


def _number(value: Any, integer: bool) -> bool:
    if isinstance(value, bool):
        return False
    if integer:
        return isinstance(value, int)
    return isinstance(value, (int, float)) and math.isfinite(value)


def _fmt(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_fields(obj: Any, spec: dict[str, Any], error: type[Exception] = ConfigError,
                 where: str = "") -> None:
    """Raise `error` naming the first field of dataclass `obj` whose value is not of its
    annotated type or outside ``spec[field]``: ``(lo, hi)`` for numbers (inclusive; a tuple
    of numbers checks each entry) or a tuple of the strings allowed. Strings without a spec
    are at most MAX_TEXT_CHARS long; fields typed Any are not checked."""
    prefix = f"{where}: " if where else ""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        kind, optional = _kind(f.type)
        if kind == "any" or (optional and value is None):
            continue
        rule = spec.get(f.name)
        name = f"{prefix}{f.name}"
        if kind == "bool":
            if not isinstance(value, bool):
                raise error(f"{name} must be True or False, got {_fmt(value)}")
        elif kind in ("int", "float"):
            if not _number(value, kind == "int"):
                what = "an integer" if kind == "int" else "a finite number"
                raise error(f"{name} must be {what}, got {_fmt(value)}")
            if rule is not None and not rule[0] <= value <= rule[1]:
                raise error(f"{name} = {_fmt(value)} is outside [{rule[0]:g}, {rule[1]:g}]")
        elif kind == "str":
            if isinstance(rule, tuple) and rule and all(isinstance(r, str) for r in rule):
                if value not in rule:
                    raise error(f"{name} must be one of {', '.join(rule)}, got {_fmt(value)}")
            elif not isinstance(value, str) or len(value) > MAX_TEXT_CHARS:
                raise error(f"{name} must be a short string, got {_fmt(value)}")
        elif kind in ("ints", "floats"):
            ok = (isinstance(value, tuple) and 1 <= len(value) <= MAX_STAGES
                  and all(_number(v, kind == "ints") for v in value)
                  and (rule is None or all(rule[0] <= v <= rule[1] for v in value)))
            if not ok:
                span = "" if rule is None else f" in [{rule[0]:g}, {rule[1]:g}]"
                raise error(f"{name} must be 1-{MAX_STAGES} "
                            f"{'integers' if kind == 'ints' else 'numbers'}{span}, "
                            f"got {_fmt(value)}")
        elif kind == "pairs":
            ok = (isinstance(value, tuple) and 1 <= len(value) <= MAX_STAGES
                  and all(isinstance(p, tuple) and len(p) == 2
                          and all(_number(v, False) for v in p) for p in value))
            if not ok:
                raise error(f"{name} must be 1-{MAX_STAGES} (number, number) pairs, "
                            f"got {_fmt(value)}")
