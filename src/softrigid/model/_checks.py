"""Field checks shared by the immutable design descriptions.

Numbers must be real numbers (not booleans, not strings), finite and, where a bound is
given, of a magnitude the model computes with in double precision (lengths between
``MIN_LENGTH`` and ``MAX_LENGTH``, moduli up to ``MAX_MODULUS``, ...): beyond those the
derived quantities (areas, second moments, stiffnesses) overflow or underflow.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Optional, Sequence

import numpy as np

from ..errors import DesignError

MIN_LENGTH = 1e-9
"""Smallest length of a part (m): 1 nm."""
MAX_LENGTH = 1e3
"""Largest length, size or position (m): 1 km."""
MIN_MODULUS, MAX_MODULUS = 1.0, 1e13
"""Range of Young's and shear moduli (Pa)."""
MAX_DENSITY = 1e5
"""Largest density (kg/m^3); osmium is 2.3e4."""
MAX_MASS = 1e4
"""Largest link mass (kg)."""
MIN_SPRING, MAX_SPRING = 1e-9, 1e9
"""Range of revolute spring rates (N*m/rad)."""
MAX_ACCELERATION = 1e4
"""Largest gravity component (m/s^2), about 1000 g."""
MAX_STRAIN = 1e6
"""Largest rest strain component (1/m for curvatures, - for stretch and shear)."""
MAX_ANGLE = 1e3
"""Largest rest angle of a revolute joint (rad)."""
MAX_ORIENTATION = 2 * math.pi
"""Largest magnitude of a base roll, pitch or yaw (rad): larger values are most often degrees."""
MAX_WHOLE = {"pieces": 100, "substeps": 1000, "order": 20}
"""Largest counts of the strain models (constant-strain pieces, quadrature sub-intervals,
polynomial degree): the joint variables and the dense stiffness grow with them."""


def kind_of(value: Any) -> str:
    """What a value is, for people: ``a list``, ``a table``, ``a boolean``, ``text``, ``a number``."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, dict) or hasattr(value, "keys"):
        return "a table"
    if isinstance(value, str):
        return "text"
    if isinstance(value, numbers.Number):
        return "a number"
    return f"a {type(value).__name__}"


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def name(field: str, value: Any, what: str = "a name") -> str:
    """A name (a non-empty string): the key of a material, joint, link or finger."""
    if not isinstance(value, str):
        raise DesignError(field, f"must be {what}, got {kind_of(value)} ({_short(value)})")
    if not value.strip():
        raise DesignError(field, f"must be {what}, got an empty string")
    return value


def text(field: str, value: Any) -> str:
    """Free text (a description)."""
    if not isinstance(value, str):
        raise DesignError(field, f"must be text, got {kind_of(value)} ({_short(value)})")
    return value


def _is_real(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Real):
        return True
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"


def finite(field: str, value: float, unit: str = "", bound: Optional[float] = None) -> float:
    """A finite real number; with ``bound``, of magnitude at most ``bound``."""
    if not _is_real(value):
        raise DesignError(field, f"must be a number{(' in ' + unit.strip()) if unit else ''}, got "
                                 f"{kind_of(value)} ({_short(value)})")
    try:
        value = float(value)
    except OverflowError:
        raise DesignError(field, f"is too large: {_short(value)}") from None
    if not math.isfinite(value):
        raise DesignError(field, f"must be finite, got {value}")
    if bound is not None and abs(value) > bound:
        raise DesignError(field, f"{value:g}{unit} is out of range: its magnitude must be at most {bound:g}{unit}")
    return value


def positive(field: str, value: float, unit: str = "", lower: Optional[float] = None,
             upper: Optional[float] = None) -> float:
    """A positive finite number; with bounds, within ``[lower, upper]``."""
    value = finite(field, value, unit)
    if value <= 0.0:
        raise DesignError(field, f"must be positive, got {value:g}{unit}")
    if lower is not None and value < lower:
        raise DesignError(field, f"{value:g}{unit} is too small: must be at least {lower:g}{unit}")
    if upper is not None and value > upper:
        raise DesignError(field, f"{value:g}{unit} is too large: must be at most {upper:g}{unit}")
    return value


def length(field: str, value: float) -> float:
    """A length or size of a part (m), in ``[MIN_LENGTH, MAX_LENGTH]``."""
    return positive(field, value, " m", MIN_LENGTH, MAX_LENGTH)


def non_negative(field: str, value: float, unit: str = "", upper: Optional[float] = None) -> float:
    value = finite(field, value, unit)
    if value < 0.0:
        raise DesignError(field, f"must not be negative, got {value:g}{unit}")
    if upper is not None and value > upper:
        raise DesignError(field, f"{value:g}{unit} is too large: must be at most {upper:g}{unit}")
    return value


def whole(field: str, value: Any, lower: int, upper: Optional[int] = None) -> int:
    """A whole number (not a boolean, not a float) in ``[lower, upper]``."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok or value < lower or (upper is not None and value > upper):
        limits = f">= {lower}" if upper is None else f">= {lower} (at most {upper})"
        raise DesignError(field, f"must be a whole number {limits}, got {_short(value)}")
    return int(value)


def vector(field: str, value: Sequence[float], size: int, bound: Optional[float] = None,
           unit: str = "") -> tuple[float, ...]:
    """``size`` finite numbers (a list); with ``bound``, each of magnitude at most ``bound``."""
    if isinstance(value, (str, bytes)) or isinstance(value, dict) or hasattr(value, "keys"):
        raise DesignError(field, f"must be a list of {size} numbers, got {kind_of(value)} ({_short(value)})")
    try:
        items = list(value)
    except TypeError:
        raise DesignError(field, f"must be a list of {size} numbers, got {kind_of(value)} ({_short(value)})") from None
    if len(items) != size:
        raise DesignError(field, f"must be a list of {size} numbers, got a list of {len(items)}")
    return tuple(finite(f"{field}[{i}]", x, unit, bound) for i, x in enumerate(items))


def matrix(field: str, value: Any, shape: tuple[int, int], bound: Optional[float] = None) -> np.ndarray:
    """A finite ``shape`` matrix given as a list of rows."""
    if isinstance(value, (str, bytes)) or isinstance(value, dict) or hasattr(value, "keys"):
        raise DesignError(field, f"must be a {shape[0]}x{shape[1]} matrix (a list of rows), got {kind_of(value)}")
    try:
        items = list(value)
    except TypeError:
        raise DesignError(field, f"must be a {shape[0]}x{shape[1]} matrix (a list of rows), got {kind_of(value)}") from None
    if len(items) != shape[0]:
        raise DesignError(field, f"must be a {shape[0]}x{shape[1]} matrix (a list of rows), got {len(items)} rows")
    return np.array([vector(f"{field}[{i}]", r, shape[1], bound) for i, r in enumerate(items)], dtype=float)
