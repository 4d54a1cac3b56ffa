"""Compiled (numba) kernels of the contact solver.

:func:`gauss_solve` is :func:`softrigid.mechanics.driver.gauss_solve` compiled: the Newton
systems of a grasp (~100 unknowns) are solved on one thread. LAPACK through numpy costs
about as much per call at this size when it runs on one thread, but OpenBLAS's threads
make each call wait for a free core on a loaded machine (17 ms instead of 0.1 ms per solve
measured on 2 shared cores), and their summation order depends on the thread count.

:func:`polish_line` is the loop of :func:`softrigid.analysis.contact._polish` (Newton steps
with central-difference slope and curvature on the point gap along the face), with the
point gaps of :func:`softrigid.geometry._points.point_gap`: the same numbers, without a
Python call per gap. ``tests/test_contact.py`` checks that both give the same point.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..geometry._points import point_gap
from ..mechanics import driver

gauss_solve = njit(cache=True)(driver.gauss_solve)

POINT_RADIUS = 1e-9  # the radius of the probe ball of contact._POINT (m)


@njit(cache=True)
def _line_gap(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, s, p, work_b, work_n):
    for i in range(3):
        v = local[i] + s * t_local[i]
        p[i] = min(max(v, -half[i]), half[i])
    w = np.empty(3)
    for i in range(3):
        w[i] = rot_a[i, 0] * p[0] + rot_a[i, 1] * p[1] + rot_a[i, 2] * p[2] + org_a[i]
    return point_gap(kind, dims, rot_b, org_b, w, POINT_RADIUS, work_b, work_n)


@njit(cache=True)
def polish_line(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, iterations, out):
    """The point ``out`` (3,, world) of the segment ``local + s t_local`` (clipped to the box
    ``half`` (3,), in a's frame ``rot_a``, ``org_a``) nearest to primitive b (m).

    Newton steps on ``s`` with central differences of step ``1e-5 max(half)``; stops where
    the gap no longer decreases measurably (quadratic in the step), as the interpreted one."""
    p = np.empty(3)
    wb = np.empty(3)
    wn = np.empty(3)
    s = 0.0
    h = 1e-5 * max(half[0], max(half[1], half[2]))
    for _ in range(iterations):
        g0 = _line_gap(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, s, p, wb, wn)
        gp = _line_gap(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, s + h, p, wb, wn)
        gm = _line_gap(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, s - h, p, wb, wn)
        slope, curve = (gp - gm) / (2 * h), (gp - 2 * g0 + gm) / h ** 2
        if curve <= 1e-12 or abs(slope) < 1e-14:
            break
        step = -slope / curve
        if abs(step) > h and _line_gap(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, s + step,
                                       p, wb, wn) >= g0:
            break
        s += step
        if abs(step) <= 1e-3 * h:
            break
    for i in range(3):
        v = local[i] + s * t_local[i]
        p[i] = min(max(v, -half[i]), half[i])
    for i in range(3):
        out[i] = rot_a[i, 0] * p[0] + rot_a[i, 1] * p[1] + rot_a[i, 2] * p[2] + org_a[i]
