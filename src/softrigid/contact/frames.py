"""Small 3-vector and pose helpers on floats (numpy's per-call cost is most of the time for
one 3-vector), and a free solid's turn about the plane normal."""

from __future__ import annotations

import math
import weakref

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def _jacobian(state, element: int) -> Array:
    """``state.element_jacobian(element)`` (read-only) as a writeable copy, made once per state
    and element, for the compiled kernels (which only read it): the fused evaluation passes
    them its own (writeable) buffers, and numba compiles a kernel again for a read-only array
    (another type), so that the kernels take one type from every caller."""
    known = _WRITEABLE.get(state)
    if known is None:
        known = _WRITEABLE[state] = {}
    jac = known.get(element)
    if jac is None:
        jac = known[element] = np.array(state.element_jacobian(element))
    return jac


_WRITEABLE = weakref.WeakKeyDictionary()  # KinematicState -> {element: writeable copy of its Jacobian}


def _at(p: Array) -> Array:
    g = np.eye(4)
    g[:3, 3] = p
    return g



def _norm(v) -> float:
    """``|v|`` of a (3,) vector (numpy's norm costs ~3 us a call at this size)."""
    v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
    return math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)


def _cross(a, b) -> Array:
    """``a x b`` of two (3,) vectors (numpy's cross costs ~10 us a call at this size)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _start(cols: slice) -> int:
    """The first column of a slice of ``x`` (0 for an empty one)."""
    return int(cols.start or 0)


def _local(g: Array, p: Array) -> Array:
    """``R^T (p - o)``: the point ``p`` (3,) in the frame of the pose ``g`` (4, 4) (on floats:
    numpy's per-call cost is most of the time for one 3-vector)."""
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z) = g[:3].tolist()
    d0, d1, d2 = p.tolist()
    d0, d1, d2 = d0 - x, d1 - y, d2 - z
    return np.array((r00 * d0 + r10 * d1 + r20 * d2, r01 * d0 + r11 * d1 + r21 * d2, r02 * d0 + r12 * d1 + r22 * d2))


def _world(g: Array, p: Array) -> Array:
    """``R p + o``: the point ``p`` (3,) given in the frame of the pose ``g`` (4, 4), in the
    palm frame (on floats, as :func:`_local`)."""
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z) = g[:3].tolist()
    p0, p1, p2 = p.tolist()
    return np.array((r00 * p0 + r01 * p1 + r02 * p2 + x, r10 * p0 + r11 * p1 + r12 * p2 + y,
                     r20 * p0 + r21 * p1 + r22 * p2 + z))


def _axis_rotation(axis: Array, angle: float) -> Array:
    """Rodrigues' rotation (3, 3) by ``angle`` (rad) about the unit ``axis`` (3,):
    ``I + sin [k]x + (1 - cos) [k]x^2``, ``[k]x^2 = k k^T - I``."""
    x, y, z = float(axis[0]), float(axis[1]), float(axis[2])
    s, c = math.sin(angle), 1.0 - math.cos(angle)
    return np.array([[1.0 + c * (x * x - 1.0), c * x * y - s * z, c * x * z + s * y],
                     [c * x * y + s * z, 1.0 + c * (y * y - 1.0), c * y * z - s * x],
                     [c * x * z - s * y, c * y * z + s * x, 1.0 + c * (z * z - 1.0)]])


