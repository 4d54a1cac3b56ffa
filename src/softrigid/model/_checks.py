"""Field checks shared by the immutable design descriptions."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import DesignError


def positive(field: str, value: float, unit: str = "") -> float:
    value = finite(field, value, unit)
    if value <= 0.0:
        raise DesignError(field, f"must be positive, got {value:g}{unit}")
    return value


def non_negative(field: str, value: float, unit: str = "") -> float:
    value = finite(field, value, unit)
    if value < 0.0:
        raise DesignError(field, f"must not be negative, got {value:g}{unit}")
    return value


def finite(field: str, value: float, unit: str = "") -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise DesignError(field, f"must be a number{(' in ' + unit.strip()) if unit else ''}, got {value!r}") from None
    if not math.isfinite(value):
        raise DesignError(field, f"must be finite, got {value}")
    return value


def vector(field: str, value: Sequence[float], size: int) -> tuple[float, ...]:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DesignError(field, f"must be a list of {size} numbers, got {value!r}") from None
    if a.shape != (size,):
        raise DesignError(field, f"must be a list of {size} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DesignError(field, f"must be finite, got {a.tolist()}")
    return tuple(float(x) for x in a)
