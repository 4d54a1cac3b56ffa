"""Signed distance of a point to a posed primitive, compiled (numba, cached on disk).

The same closed forms as :mod:`.proximity` (``_point_box``, ``_point_cylinder``,
``_point_capsule`` and the sphere-sphere case), as scalar loops that other compiled
kernels call in their inner loops (the contact polish along a phalanx face calls it a
dozen times per contact and evaluation). ``tests/test_geometry.py`` checks that both
give the same numbers.

A primitive is ``kind`` (:data:`SPHERE`, :data:`BOX`, :data:`CYLINDER`, :data:`CAPSULE`)
and ``dims`` (3,): the radius (sphere); the half sizes (box); the radius and the half
length along the local z (cylinder, capsule). Poses are a rotation ``rot`` (3, 3) and an
origin (3,) (world from shape frame), in m.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

from .shapes import Box, Capsule, Cylinder, Sphere

SPHERE, BOX, CYLINDER, CAPSULE = 0, 1, 2, 3


def primitive(shape) -> tuple[int, np.ndarray]:
    """``(kind, dims (3,))`` of a sphere, box, cylinder or capsule; ``(-1, zeros)`` otherwise.

    The same ``dims`` array for equal shapes (kept for the last 256): read it, do not
    write it."""
    if isinstance(shape, (Sphere, Box, Cylinder, Capsule)):
        return _primitive(shape)
    return -1, np.zeros(3)


@lru_cache(maxsize=256)
def _primitive(shape) -> tuple[int, np.ndarray]:
    if isinstance(shape, Sphere):
        return SPHERE, np.array([shape.radius, 0.0, 0.0])
    if isinstance(shape, Box):
        return BOX, np.asarray(shape.half, dtype=float).copy()
    if isinstance(shape, Cylinder):
        return CYLINDER, np.array([shape.radius, shape.length / 2, 0.0])
    return CAPSULE, np.array([shape.radius, shape.length / 2, 0.0])


@njit(cache=True)
def point_gap(kind, dims, rot, origin, c, radius, point_b, normal):
    """Signed distance (m) of a ball of ``radius`` centred at ``c`` (3,) to the primitive.

    Writes b's closest surface point ``point_b`` (3,) and the unit ``normal`` (3,) from
    the ball to b (minus b's outward normal), world frame; the ball's own witness point
    is ``c + radius * normal``. As :func:`softrigid.geometry.distance` of
    ``Sphere(radius)`` and the primitive.
    """
    p = np.empty(3)
    for i in range(3):
        p[i] = rot[0, i] * (c[0] - origin[0]) + rot[1, i] * (c[1] - origin[1]) + rot[2, i] * (c[2] - origin[2])
    q = np.empty(3)
    n = np.zeros(3)  # b's outward normal, local frame
    if kind == SPHERE:
        d0, d1, d2 = origin[0] - c[0], origin[1] - c[1], origin[2] - c[2]
        dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dn > 0.0:
            normal[0], normal[1], normal[2] = d0 / dn, d1 / dn, d2 / dn
        else:
            normal[0], normal[1], normal[2] = 1.0, 0.0, 0.0
        for i in range(3):
            point_b[i] = origin[i] - dims[0] * normal[i]
        return dn - radius - dims[0]
    if kind == BOX:
        dsq = 0.0
        for i in range(3):
            q[i] = min(max(p[i], -dims[i]), dims[i])
            dsq += (p[i] - q[i]) ** 2
        sd = math.sqrt(dsq)
        if sd > 0.0:
            for i in range(3):
                n[i] = (p[i] - q[i]) / sd
        else:  # inside (or on the surface): the nearest face
            best = 0
            for i in range(1, 3):
                if dims[i] - abs(p[i]) < dims[best] - abs(p[best]):
                    best = i
            s = 1.0 if p[best] >= 0.0 else -1.0
            for i in range(3):
                q[i] = p[i]
            q[best] = s * dims[best]
            n[best] = s
            sd = -(dims[best] - abs(p[best]))
    elif kind == CYLINDER:
        r, h = dims[0], dims[1]
        rho = math.hypot(p[0], p[1])
        if rho > 0.0:
            ux, uy = p[0] / rho, p[1] / rho
        else:
            ux, uy = 1.0, 0.0
        dr, dz = rho - r, abs(p[2]) - h
        sz = 1.0 if p[2] >= 0.0 else -1.0
        if dr <= 0.0 and dz <= 0.0:  # inside: the nearer of the side and the end face
            if -dr < -dz:
                q[0], q[1], q[2] = r * ux, r * uy, p[2]
                n[0], n[1] = ux, uy
                sd = dr
            else:
                q[0], q[1], q[2] = p[0], p[1], sz * h
                n[2] = sz
                sd = dz
        else:
            rq = min(rho, r)
            q[0], q[1], q[2] = rq * ux, rq * uy, sz * min(abs(p[2]), h)
            sd = math.sqrt((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 + (p[2] - q[2]) ** 2)
            for i in range(3):
                n[i] = (p[i] - q[i]) / sd
    else:  # CAPSULE
        r, h = dims[0], dims[1]
        z = min(max(p[2], -h), h)
        dn = math.sqrt(p[0] * p[0] + p[1] * p[1] + (p[2] - z) ** 2)
        if dn > 0.0:
            n[0], n[1], n[2] = p[0] / dn, p[1] / dn, (p[2] - z) / dn
        else:
            n[0] = 1.0
        q[0], q[1], q[2] = r * n[0], r * n[1], z + r * n[2]
        sd = dn - r
    for i in range(3):
        point_b[i] = rot[i, 0] * q[0] + rot[i, 1] * q[1] + rot[i, 2] * q[2] + origin[i]
        normal[i] = -(rot[i, 0] * n[0] + rot[i, 1] * n[1] + rot[i, 2] * n[2])
    return sd - radius


@njit(cache=True)
def _support_along(kind, dims, rot, origin, n):
    """``max over x in the primitive of n . x`` (world frame), ``n`` (3,) a unit vector."""
    u0 = rot[0, 0] * n[0] + rot[1, 0] * n[1] + rot[2, 0] * n[2]  # n in the shape frame
    u1 = rot[0, 1] * n[0] + rot[1, 1] * n[1] + rot[2, 1] * n[2]
    u2 = rot[0, 2] * n[0] + rot[1, 2] * n[1] + rot[2, 2] * n[2]
    h = n[0] * origin[0] + n[1] * origin[1] + n[2] * origin[2]
    if kind == SPHERE:
        return h + dims[0]
    if kind == BOX:
        return h + dims[0] * abs(u0) + dims[1] * abs(u1) + dims[2] * abs(u2)
    if kind == CYLINDER:
        return h + dims[0] * math.hypot(u0, u1) + dims[1] * abs(u2)
    return h + dims[0] + dims[1] * abs(u2)  # CAPSULE


@njit(cache=True)
def separation(kind_a, dims_a, rot_a, origin_a, kind_b, dims_b, rot_b, origin_b):
    """A lower bound (m) of the signed distance of two primitives: the largest separation
    ``-h_A(n) - h_B(-n)`` over the axes tried (the centres' direction and both frames'
    axes, each way; the support-function form of the signed distance, see
    :mod:`._cylinder`). Cheap culling of far pairs; exact only where an axis tried is
    the contact normal."""
    best = -1e300
    n = np.empty(3)
    d0, d1, d2 = origin_b[0] - origin_a[0], origin_b[1] - origin_a[1], origin_b[2] - origin_a[2]
    dn = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    for axis in range(7):
        if axis == 0:
            if dn <= 0.0:
                continue
            n[0], n[1], n[2] = d0 / dn, d1 / dn, d2 / dn
        elif axis <= 3:
            for i in range(3):
                n[i] = rot_a[i, axis - 1]
        else:
            for i in range(3):
                n[i] = rot_b[i, axis - 4]
        for sign in (1.0, -1.0):
            for i in range(3):
                n[i] *= sign
            top_a = _support_along(kind_a, dims_a, rot_a, origin_a, n)
            for i in range(3):
                n[i] = -n[i]
            top_b = _support_along(kind_b, dims_b, rot_b, origin_b, n)  # h_B(-n)
            for i in range(3):
                n[i] = -n[i]
            f = -top_a - top_b
            if f > best:
                best = f
            for i in range(3):
                n[i] *= sign  # back to the axis
    return best
