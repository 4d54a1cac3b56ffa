"""Reading TOML tables with errors that name their field: the helpers every file reader shares."""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path
from typing import Any, Callable, Mapping, TypeVar

import numpy as np
import tomli_w

from ..errors import DesignError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

T = TypeVar("T")


def join(path: str, key: str) -> str:
    """The field path of ``key`` in the table at ``path`` (``fingers[0]`` + ``name``)."""
    return f"{path}.{key}" if path else key


def kind(value: Any) -> str:
    """What a TOML value is, for people."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, str):
        return "text"
    if isinstance(value, (int, float)):
        return "a number"
    return f"a {type(value).__name__}"  # dates and times


def check_keys(table: Any, allowed: set[str], path: str) -> Mapping[str, Any]:
    """``table`` if it is a table with no key outside ``allowed``; else a DesignError naming the key."""
    if not isinstance(table, Mapping):
        raise DesignError(path, f"must be a table, got {kind(table)}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise DesignError(join(path, unknown[0]), f"unknown key; allowed here: {', '.join(sorted(allowed))}")
    return table


def require(table: Mapping[str, Any], key: str, path: str) -> Any:
    """``table[key]``, or a DesignError saying the field is required."""
    if key not in table:
        raise DesignError(join(path, key), "is required")
    return table[key]


def text(table: Mapping[str, Any], key: str, path: str, default: str = "") -> str:
    """An optional text field."""
    value = table.get(key, default)
    if not isinstance(value, str):
        raise DesignError(join(path, key), f"must be text, got {kind(value)}")
    return value


_ARRAY = re.compile(r"\[\n((?:[ ]+[^\n\[\]]*,\n)+)[ ]*\]")
"""An array written one entry a line, with no array inside (entries hold no bracket)."""


def dumps_toml(tables: Mapping[str, Any], header: str = "") -> str:
    """TOML text of ``tables`` (numpy numbers and tuples written as TOML numbers and arrays), with
    ``header`` as comment lines on top: the one writer of design, catalogue and result files.

    Raises:
        DesignError: for a non-finite number, which TOML files here never hold.
    """
    def plain(node: Any) -> Any:
        if isinstance(node, Mapping):
            return {k: plain(v) for k, v in node.items()}
        if isinstance(node, (list, tuple, np.ndarray)):
            return [plain(v) for v in node]
        if isinstance(node, np.generic):
            node = node.item()
        if isinstance(node, float) and not math.isfinite(node):
            raise DesignError("", f"a non-finite value {node!r} cannot be written to TOML")
        return node

    text = tomli_w.dumps(plain(tables))
    while True:  # tomli_w puts every array entry on its own line: arrays go back on one line, innermost first
        shorter = _ARRAY.sub(lambda m: "[" + ", ".join(x.strip()[:-1] for x in m.group(1).splitlines()) + "]", text)
        if shorter == text:
            break
        text = shorter
    return "".join(f"# {line}\n" for line in header.splitlines()) + text


def read_text(path: Path) -> str:
    """The UTF-8 text of a file; a DesignError naming the file when it is not text or cannot be read."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise DesignError("", f"{path} is not a text (UTF-8) file: {err.reason} at byte {err.start}") from None
    except OSError as err:
        raise DesignError("", f"cannot read {path}: {err.strerror or err}") from None


def read_toml(path: Path) -> dict:
    """The tables of a TOML file; a DesignError naming the file when it cannot be read or parsed."""
    text = read_text(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise DesignError("", f"{path} is not valid TOML: {err}") from None


def within(path: str, build: Callable[[], T]) -> T:
    """``build()``, its DesignError's field put inside ``path``."""
    try:
        return build()
    except DesignError as err:
        raise err.within(path) from None
