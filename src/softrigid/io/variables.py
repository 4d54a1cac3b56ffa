"""Design variables: any numeric field of a design file, named by its field path.

A field path is the one the error messages use: keys joined by dots, each key optionally
followed by list indices::

    materials.tpu_622.youngs_modulus     joints.medium.section.thickness
    links.phalanx.length                 joints.medium.rest_strain[0]
    fingers[0].tendon_offset[2]          fingers[*].tendon_offset    ([*]: every entry of a list)
    fingers[1].base_position[0]

Setting a number on a field that holds a list of numbers sets every entry
(``fingers[*].tendon_offset = 0.005`` gives every hole of every finger a 5 mm offset); index
the list (``tendon_offset[2]``) to set one entry.

A catalogue's print setting is a variable too: ``materials.<name>.infill`` is the setting
(for example % fill density) that gives that material's ``youngs_modulus`` through an infill
catalogue (:class:`~softrigid.design.catalogue.Catalogue`; the sample catalogue by default).

A :class:`DesignDocument` holds the raw tables of a design file; ``assign`` returns a new
document with values set, and ``gripper()`` validates it into a
:class:`~softrigid.model.Gripper`, so every value a variable takes is checked by the design
file's own rules and a refused value is named by its field.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from dataclasses import dataclass, field as dataclass_field
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence, Union

import numpy as np

from ..design.catalogue import SAMPLE_CATALOGUE, Catalogue
from ..errors import DesignError
from ..model import Gripper
from ..model.parts import UNIT_STRETCH
from ._fields import check_keys, dumps_toml, kind, require
from .design import parse_design, read_design_tables

__all__ = ["Variable", "DesignDocument", "parse_field", "format_field"]

_KEY = re.compile(r"([A-Za-z0-9_-]+)((?:\[(?:\d+|\*)\])*)$")
_INDEX = re.compile(r"\[(\d+|\*)\]")
STAR = "*"
Key = Union[str, int]


def parse_field(path: str) -> tuple[Key, ...]:
    """The keys of a field path: ``"fingers[*].tendon_offset[2]"`` -> ``("fingers", "*", "tendon_offset", 2)``.

    Raises:
        DesignError: naming the path, when it is not keys joined by dots with ``[i]``/``[*]`` indices.
    """
    if not isinstance(path, str) or not path.strip():
        raise DesignError("field", f"must be a field path such as \"materials.tpu_622.youngs_modulus\", got {path!r}")
    keys: list[Key] = []
    for part in path.split("."):
        m = _KEY.match(part)
        if m is None:
            raise DesignError(path, "is not a field path: keys joined by dots, each optionally followed by [index] "
                                    "or [*] (e.g. fingers[0].tendon_offset[2])")
        keys.append(m.group(1))
        keys.extend(STAR if i == STAR else int(i) for i in _INDEX.findall(m.group(2)))
    return tuple(keys)


def format_field(keys: Sequence[Key]) -> str:
    """The field path of a key sequence (the inverse of :func:`parse_field`)."""
    out = ""
    for k in keys:
        out += f"[{k}]" if isinstance(k, int) or k == STAR else (f".{k}" if out else k)
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _numeric_fields(node: Any, prefix: tuple = ()) -> Iterator[str]:
    """Every numeric field path of a document (for suggestions in error messages)."""
    if isinstance(node, Mapping):
        for k, v in node.items():
            yield from _numeric_fields(v, prefix + (k,))
    elif isinstance(node, list):
        if node and all(_is_number(x) for x in node):
            yield format_field(prefix)
        for i, v in enumerate(node):
            if not _is_number(v):
                yield from _numeric_fields(v, prefix + (i,))
    elif _is_number(node):
        yield format_field(prefix)


@dataclass(frozen=True)
class Variable:
    """One design variable: a numeric field and the values it may take.

    Attributes:
        field: the field path (see the module docstring); ``[*]`` allowed.
        low, high: the range (the field's units: SI, or the catalogue's setting for ``.infill``),
            with ``low < high``; or None when ``values`` is given.
        values: the list of values it takes, or None when a range is given.
        scale: ``"linear"`` or ``"log"`` (log needs ``low > 0``): how a range is sampled.
    """

    field: str
    low: Optional[float] = None
    high: Optional[float] = None
    values: Optional[tuple[float, ...]] = None
    scale: str = "linear"
    keys: tuple = dataclass_field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "keys", parse_field(self.field))
        has_range = self.low is not None or self.high is not None
        if has_range == (self.values is not None):
            raise DesignError(self.field, "give exactly one of a range [low, high] or a list of values")
        if self.scale not in ("linear", "log"):
            raise DesignError(f"{self.field}.scale", f"must be \"linear\" or \"log\", got {self.scale!r}")
        if self.values is not None:
            values = tuple(self.values)
            if not values or not all(_is_number(v) and math.isfinite(v) for v in values):
                raise DesignError(f"{self.field}.values", f"must be a non-empty list of finite numbers, got {values!r}")
            object.__setattr__(self, "values", tuple(float(v) for v in values))
            if self.scale == "log" and min(values) <= 0:
                raise DesignError(f"{self.field}.scale", "log needs positive values")
            return
        if not (_is_number(self.low) and _is_number(self.high) and math.isfinite(self.low) and math.isfinite(self.high)):
            raise DesignError(f"{self.field}.range", f"must be two finite numbers [low, high], got "
                                                     f"[{self.low!r}, {self.high!r}]")
        if not self.low < self.high:
            raise DesignError(f"{self.field}.range", f"needs low < high, got [{self.low:g}, {self.high:g}]")
        if self.scale == "log" and self.low <= 0:
            raise DesignError(f"{self.field}.scale", f"log needs a positive range, got low = {self.low:g}")
        object.__setattr__(self, "low", float(self.low))
        object.__setattr__(self, "high", float(self.high))

    @classmethod
    def from_table(cls, t: Any, path: str = "variables[0]") -> "Variable":
        """A variable from a table ``{field = "...", range = [lo, hi] | values = [...], scale = "log"}``."""
        check_keys(t, {"field", "range", "values", "scale"}, path)
        name = require(t, "field", path)
        if not isinstance(name, str):
            raise DesignError(f"{path}.field", f"must be a field path (text), got {kind(name)}")
        if "range" in t:
            r = t["range"]
            if not isinstance(r, list) or len(r) != 2:
                raise DesignError(f"{name}.range", f"must be [low, high], got {r!r}")
            values = t.get("values")
            return cls(name, r[0], r[1], None if values is None else tuple(values), t.get("scale", "linear"))
        values = t.get("values")
        if values is not None and not isinstance(values, list):
            raise DesignError(f"{name}.values", f"must be a list of numbers, got {kind(values)}")
        return cls(name, values=None if values is None else tuple(values), scale=t.get("scale", "linear"))

    @property
    def endpoints(self) -> tuple[float, ...]:
        """The extreme values the variable takes: (low, high), or every listed value."""
        return (self.low, self.high) if self.values is None else self.values

    def at(self, u: np.ndarray) -> np.ndarray:
        """Values at unit coordinates ``u`` in [0, 1] (any shape): a range mapped linearly or
        logarithmically; a list indexed by ``floor(u * n)`` (u = 1 gives the last value)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if self.values is not None:
            values = np.asarray(self.values)
            return values[np.minimum((u * len(values)).astype(int), len(values) - 1)]
        if self.scale == "log":
            return np.exp(np.log(self.low) + u * (np.log(self.high) - np.log(self.low)))
        return self.low + u * (self.high - self.low)

    def grid(self, n: int) -> np.ndarray:
        """(m,) grid values: the listed values, or ``n`` points spanning the range (ends included)."""
        if self.values is not None:
            return np.asarray(self.values)
        if n < 2:
            raise DesignError(self.field, f"a grid over a range needs at least 2 points per variable, got {n}")
        return (np.geomspace if self.scale == "log" else np.linspace)(self.low, self.high, n)


@dataclass(frozen=True, eq=False)
class DesignDocument:
    """The raw tables of a design file, addressed by field paths.

    Attributes:
        tables: the parsed TOML (never mutated: ``assign`` copies).
        source: where it came from (a path or a built-in name), for messages.
        catalogue: the infill catalogue behind ``materials.<name>.infill`` variables.
    """

    tables: Mapping[str, Any]
    source: str = "<design>"
    catalogue: Catalogue = SAMPLE_CATALOGUE

    def __post_init__(self) -> None:
        object.__setattr__(self, "tables", _with_defaults(self.tables))

    @classmethod
    def load(cls, design: Union[str, Path], catalogue: Catalogue = SAMPLE_CATALOGUE) -> "DesignDocument":
        """The document of a design file, or of a built-in design by name."""
        tables, path = read_design_tables(design)
        return cls(tables, str(path), catalogue)

    # --- addressing -------------------------------------------------------------------
    def _missing(self, field: str, where: str) -> DesignError:
        known = sorted(set(_numeric_fields(self.tables)))
        close = difflib.get_close_matches(field, known, n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(close)}?" if close else f"; numeric fields here include {', '.join(known[:6])}"
        return DesignError(field, f"no such field in the design ({where}){hint}")

    def resolve(self, field: str) -> list[tuple[Key, ...]]:
        """The concrete key paths a field path names (``[*]`` expanded), each ending at a number
        or a list of numbers.

        Raises:
            DesignError: naming the field, when a key or index does not exist or the field is not numeric.
        """
        keys = parse_field(field)
        if self._infill(keys):
            keys = keys[:-1] + ("youngs_modulus",)
        out: list[tuple[Key, ...]] = []

        def walk(node: Any, done: tuple, rest: tuple) -> None:
            if not rest:
                if _is_number(node) or (isinstance(node, list) and node and all(_is_number(x) for x in node)):
                    out.append(done)
                    return
                raise DesignError(field, f"{format_field(done) or 'the design'} is {kind(node)}, not a number "
                                         "or a list of numbers")
            k, rest = rest[0], rest[1:]
            if isinstance(k, str) and k != STAR:
                if not isinstance(node, Mapping) or k not in node:
                    raise self._missing(field, f"{format_field(done + (k,))} is absent")
                walk(node[k], done + (k,), rest)
                return
            if not isinstance(node, list):
                raise DesignError(field, f"{format_field(done)} is {kind(node)}, not a list: it cannot be indexed")
            if k == STAR:
                for i, item in enumerate(node):
                    walk(item, done + (i,), rest)
            elif k < len(node):
                walk(node[k], done + (k,), rest)
            else:
                raise DesignError(field, f"index {k} is out of range: {format_field(done)} has {len(node)} entries")

        walk(self.tables, (), keys)
        return out

    @staticmethod
    def _infill(keys: tuple) -> bool:
        return len(keys) == 3 and keys[0] == "materials" and keys[2] == "infill"

    def get(self, field: str) -> list:
        """The current values of a field: one entry per concrete path (a number or a list); an
        ``.infill`` field gives the catalogue setting of the material's modulus."""
        values = []
        for path in self.resolve(field):
            node: Any = self.tables
            for k in path:
                node = node[k]
            values.append(node)
        if self._infill(parse_field(field)):
            return [float(self.catalogue.setting_for(v)) for v in values]
        return values

    def assign(self, assignments: Mapping[str, Any]) -> "DesignDocument":
        """A new document with ``{field path: value}`` set (a number, or a list for a list field).

        Raises:
            DesignError: naming the field, for a bad path or a value of the wrong kind (the value's
                range is checked by :meth:`gripper`).
        """
        tables = copy.deepcopy(dict(self.tables))
        for field, value in assignments.items():
            infill = self._infill(parse_field(field))
            if infill:
                if not _is_number(value):
                    raise DesignError(field, f"an infill setting must be a number, got {kind(value)}")
                value = float(self.catalogue.modulus(value))
            for path in self.resolve(field):
                parent: Any = tables
                for k in path[:-1]:
                    parent = parent[k]
                count = any(k in _COUNTS for k in path if isinstance(k, str))
                parent[path[-1]] = _value_like(parent[path[-1]], value, field, count)
        return DesignDocument(tables, self.source, self.catalogue)

    def dumps(self, header: str = "") -> str:
        """A design file (TOML text) of the tables, ``header`` as comments on top; the original's
        comments and layout are not kept, every value is (:meth:`load` reads it back equal)."""
        return dumps_toml(self.tables, header)

    def gripper(self) -> Gripper:
        """The validated gripper (raises the design file's own DesignError, naming the field)."""
        return parse_design(self.tables)

    def check(self, variables: Sequence[Variable]) -> None:
        """Refuse, by name, a variable whose path does not exist or whose extreme values the
        design rejects (each value tried alone, the others at the design's own values)."""
        for v in variables:
            self.resolve(v.field)
            for value in v.endpoints:
                try:
                    self.assign({v.field: value}).gripper()
                except DesignError as err:
                    raise DesignError(v.field, f"the value {value:g} is refused: {err}") from None


def _with_defaults(tables: Mapping[str, Any]) -> dict:
    """A copy of the tables with the optional numeric fields a designer varies written out at their
    defaults, so that field paths reach them: a soft joint's ``rest_strain`` (``[k; p]``, the
    straight unstretched joint ``[0, 0, 0, 1, 0, 0]``), a finger's ``base_position`` and ``base_rpy`` (zeros) and the ``gravity``."""
    out = copy.deepcopy(dict(tables))
    out.setdefault("gravity", [0.0, -9.81, 0.0])
    joints = out.get("joints")
    if isinstance(joints, Mapping):
        for t in joints.values():
            if isinstance(t, dict) and t.get("type", "soft") == "soft":
                t.setdefault("rest_strain", list(UNIT_STRETCH))
    fingers = out.get("fingers")
    if isinstance(fingers, list):
        for t in fingers:
            if isinstance(t, dict):
                t.setdefault("base_position", [0.0, 0.0, 0.0])
                t.setdefault("base_rpy", [0.0, 0.0, 0.0])
    return out


_COUNTS = {"pieces", "order", "substeps", "tendon_anchor"}
"""Fields that count (whole numbers); every other numeric field is a real number."""


def _value_like(old: Any, value: Any, field: str, count: bool) -> Any:
    """``value`` shaped as the field it replaces: for a list of numbers, a list of the same length,
    or a number copied into every entry; for a number, a number or a list (the design's rules
    then say whether the field takes one)."""
    if isinstance(old, list):
        if _is_number(value) or isinstance(value, (np.floating, np.integer)):
            return [_number_like(value, field, count) for _ in old]
        value = list(np.asarray(value, dtype=float).ravel()) if not isinstance(value, list) else value
        if len(value) != len(old):
            raise DesignError(field, f"needs {len(old)} values (the field's length), got {len(value)}")
        return [_number_like(v, field, count) for v in value]
    if isinstance(value, (list, tuple, np.ndarray)):  # a number becomes a list (e.g. one offset per hole)
        return [_number_like(v, field, count) for v in np.asarray(value, dtype=float).ravel()]
    return _number_like(value, field, count)


def _number_like(value: Any, field: str, count: bool) -> Union[int, float]:
    if not (_is_number(value) or isinstance(value, (np.floating, np.integer))) or not math.isfinite(float(value)):
        raise DesignError(field, f"must be a finite number, got {value!r}")
    if count:
        if float(value) != round(float(value)):
            raise DesignError(field, f"is a whole number (a count), got {float(value):g}")
        return int(round(float(value)))
    return float(value)
