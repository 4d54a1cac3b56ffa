"""Design fields as unknowns: a fit's or a synthesis's variables beyond the joint moduli.

A :class:`FreeField` is one numeric field of a design (named by its field path, e.g.
``joints.medium.rest_strain[2]``) with a start value and a range, searched in an internal
variable ``u`` (``log(value)`` on a log scale, else the value over the range's width); a
:class:`FieldSpace` pairs the fields with the function that builds the gripper for given
values (the design file's own rules: :class:`softrigid.io.variables.DesignDocument`, which this
layer does not import).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from ..errors import DesignError
from ..model import Gripper

__all__ = ["FreeField", "FieldSpace"]


@dataclass(frozen=True)
class FreeField:
    """One fitted field.

    Attributes:
        name: its field path (``materials.tpu_622.youngs_modulus``), for reports.
        start: the starting value (the design's own), field units (SI, or the catalogue setting).
        low, high: bounds, ``low <= start <= high``, ``low < high``.
        log: search ``log(value)`` (needs ``low > 0``) rather than the value.
        levels: the values it may finally take (a list of values, increasing, within the range; a
            synthesis rounds to them), or None: any value in the range.
    """

    name: str
    start: float
    low: float
    high: float
    log: bool = False
    levels: Optional[tuple[float, ...]] = None

    def __post_init__(self) -> None:
        for key in ("start", "low", "high"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise DesignError(self.name, f"{key} must be a finite number, got {v!r}")
        if not self.low < self.high:
            raise DesignError(self.name, f"needs a range low < high, got [{self.low:g}, {self.high:g}]")
        if not self.low <= self.start <= self.high:
            raise DesignError(self.name, f"the start value {self.start:g} lies outside its range "
                                         f"[{self.low:g}, {self.high:g}]")
        if self.log and self.low <= 0:
            raise DesignError(self.name, f"a log-scale fit needs a positive range, got low = {self.low:g}")
        if self.levels is not None:
            levels = tuple(sorted(float(v) for v in self.levels))
            if not levels or levels[0] < self.low or levels[-1] > self.high:
                raise DesignError(self.name, f"its values {list(levels)} must lie within [{self.low:g}, {self.high:g}]")
            object.__setattr__(self, "levels", levels)

    def neighbours(self, value: float) -> tuple[float, ...]:
        """The listed values next to ``value`` (below and above; one if it is a listed value or
        beyond the list), or ``(value,)`` for a field without levels."""
        if self.levels is None:
            return (float(value),)
        levels = np.asarray(self.levels)
        i = int(np.searchsorted(levels, value))
        out = {float(levels[min(i, len(levels) - 1)]), float(levels[max(i - 1, 0)])}
        return tuple(sorted(out))

    def to_u(self, value):
        """Internal variable(s) of value(s)."""
        v = np.asarray(value, dtype=float)
        return np.log(v) if self.log else (v - self.start) / (self.high - self.low)

    def from_u(self, u):
        """Value(s) of internal variable(s)."""
        u = np.asarray(u, dtype=float)
        return np.exp(u) if self.log else self.start + u * (self.high - self.low)


@dataclass(frozen=True, eq=False)
class FieldSpace:
    """The fitted fields and the gripper they give.

    Attributes:
        fields: the unknowns, in order.
        build: ``{field name: value}`` -> the validated :class:`~softrigid.model.Gripper`
            (raises :class:`~softrigid.errors.DesignError` for a value the design refuses).
    """

    fields: tuple[FreeField, ...]
    build: Callable[[Mapping[str, float]], Gripper]

    def __post_init__(self) -> None:
        if not self.fields:
            raise DesignError("fields", "name at least one field to fit")
        names = [f.name for f in self.fields]
        for n in names:
            if names.count(n) > 1:
                raise DesignError(n, "is named twice")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def values(self, u: np.ndarray) -> np.ndarray:
        """(n,) field values of internal variables ``u`` (n,)."""
        return np.array([float(f.from_u(x)) for f, x in zip(self.fields, u)])

    def to_u(self, values: Sequence[float]) -> np.ndarray:
        return np.array([float(f.to_u(v)) for f, v in zip(self.fields, values)])

    @property
    def start_u(self) -> np.ndarray:
        return self.to_u([f.start for f in self.fields])

    @property
    def bounds_u(self) -> tuple[np.ndarray, np.ndarray]:
        return self.to_u([f.low for f in self.fields]), self.to_u([f.high for f in self.fields])

    def gripper(self, values: Sequence[float]) -> Gripper:
        return self.build(dict(zip(self.names, (float(v) for v in values))))
