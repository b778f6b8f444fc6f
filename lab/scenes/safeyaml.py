"""YAML for map files: small, flat, and without aliases.

`yaml.safe_load` runs no code, but a 1 KB file of nested aliases ("billion laughs") expands to
gigabytes once anything walks it, a 3000-deep list exhausts the recursion limit and a
5000-digit integer raises ValueError. A map_server yaml needs none of that, so the loader
refuses anchors and aliases as it composes, bounds the nesting depth and scalar length, and
the text is capped before parsing.
"""

from __future__ import annotations

from typing import Any

import yaml

from lab import limits
from lab.scenes.scene import SceneError


class _Refused(Exception):
    """Raised inside the loader; turned into one SceneError by `load_yaml`."""


class MapLoader(yaml.SafeLoader):
    """SafeLoader without anchors/aliases, with a nesting and scalar-length bound."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            raise _Refused("uses a YAML alias (*name), which map files do not need")
        event = self.peek_event()
        if getattr(event, "anchor", None) is not None:
            raise _Refused("uses a YAML anchor (&name), which map files do not need")
        if isinstance(event, yaml.ScalarEvent) and len(event.value) > limits.MAX_YAML_SCALAR_CHARS:
            raise _Refused(f"holds a value longer than {limits.MAX_YAML_SCALAR_CHARS} characters")
        self._depth += 1
        if self._depth > limits.MAX_YAML_DEPTH:
            raise _Refused(f"nests deeper than {limits.MAX_YAML_DEPTH} levels")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def load_yaml(data: bytes | str, name: str) -> Any:
    """Parse a map yaml's bytes; SceneError (one line) on anything unreadable or refused."""
    if len(data) > limits.MAX_YAML_BYTES:
        raise SceneError(f"{name} is {len(data):,} bytes, larger than a map yaml "
                         f"({limits.MAX_YAML_BYTES:,} bytes at most)")
    try:
        text = data.decode("utf-8") if isinstance(data, (bytes, bytearray)) else str(data)
    except UnicodeDecodeError:
        raise SceneError(f"{name} is not UTF-8 text") from None
    loader = None
    try:
        loader = MapLoader(text)  # the reader already refuses control characters here
        return loader.get_single_data()
    except _Refused as e:
        raise SceneError(f"{name} {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise SceneError(f"{name} is not valid YAML{where}") from None
    except (ValueError, OverflowError, RecursionError, TypeError) as e:
        # constructors on odd scalars
        raise SceneError(
            f"{name} holds a value YAML cannot represent ({type(e).__name__})"
        ) from None
    finally:
        if loader is not None:
            loader.dispose()


def short(value: Any, limit: int = 60) -> str:
    """A bounded description of a loaded value for error messages (never a full repr)."""
    if isinstance(value, (dict, list, tuple, set)):
        return f"a {type(value).__name__} of {len(value)} items"
    text = repr(value) if isinstance(value, (str, int, float, bool, type(None))) and not (
        isinstance(value, int) and value.bit_length() > 200) else f"a {type(value).__name__}"
    return text if len(text) <= limit else text[:limit - 3] + "..."
