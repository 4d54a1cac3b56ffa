"""Exact signed distance between a polytope (box, convex mesh, segment) and a cylinder.

GJK/EPA converge only linearly on curved shapes, and near contact (|gap| < 1e-6 m) coal's
box-cylinder distances are off by up to 1e-7 m whatever its tolerances. This module
makes them exact, from the support-function form of the signed distance of two convex
bodies, valid apart and overlapping alike:

    sd(A, B) = max over unit n of  f(n) = -h_A(n) - h_B(-n),

(``h`` the support functions; the maximiser is the contact normal from A to B). Every
``f(n)`` is a lower bound of ``sd``, so the maximum of ``f`` over a finite candidate set
that contains the maximiser is exact, and extra candidates are harmless. The maximiser is
a critical normal of one pair of features, a polytope face, edge or vertex against the
cylinder's end discs, side or rim circles:

* face normals; the axis (discs); ``e x z`` for each edge direction ``e`` (edge-side);
* the radial direction of each vertex (vertex-side); vertex to its nearest and farthest
  rim point (vertex-rim);
* edge-rim: the common normals of each edge's line and each rim circle, at the critical
  angles of their distance, the roots of a trigonometric polynomial of degree 2 (found by
  bracketing on a grid and safeguarded Newton steps).

Compiled with numba (cached on disk), about 10 us for a box.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GRID = 36  # angle samples bracketing the (at most 4) edge-rim critical angles


@njit(cache=True)
def _f(v, n0, n1, n2, r, h):
    """-h_A(n) - h_B(-n) for the polytope vertices ``v`` and the cylinder (r, h), in its frame."""
    top = -1e300
    for i in range(v.shape[0]):
        p = v[i, 0] * n0 + v[i, 1] * n1 + v[i, 2] * n2
        if p > top:
            top = p
    return -top - (r * math.sqrt(n0 * n0 + n1 * n1) + h * abs(n2))


@njit(cache=True)
def _consider(v, n0, n1, n2, r, h, best):
    """Evaluate the candidate ``n`` and ``-n`` (normalised); keep the best in ``best`` = [f, n0, n1, n2]."""
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not norm > 1e-300:
        return
    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
    for s in (1.0, -1.0):
        f = _f(v, s * n0, s * n1, s * n2, r, h)
        if f > best[0]:
            best[0], best[1], best[2], best[3] = f, s * n0, s * n1, s * n2


@njit(cache=True)
def _dd(t, a, b, c, s):
    """First and second derivatives of D(t) = const + a cos t + b sin t + c cos 2t + s sin 2t."""
    d1 = -a * math.sin(t) + b * math.cos(t) - 2.0 * c * math.sin(2.0 * t) + 2.0 * s * math.cos(2.0 * t)
    d2 = -a * math.cos(t) - b * math.sin(t) - 4.0 * c * math.cos(2.0 * t) - 4.0 * s * math.sin(2.0 * t)
    return d1, d2


@njit(cache=True)
def _root(lo, hi, flo, a, b, c, s):
    """A root of D' in [lo, hi] where D' changes sign: Newton steps kept inside the bracket, else bisection."""
    t = 0.5 * (lo + hi)
    for _ in range(60):
        d1, d2 = _dd(t, a, b, c, s)
        if d1 == 0.0:
            return t
        if (d1 < 0.0) == (flo < 0.0):
            lo, flo = t, d1
        else:
            hi = t
        step = d1 / d2 if d2 != 0.0 else 0.0
        nt = t - step
        if not (lo < nt < hi):
            nt = 0.5 * (lo + hi)
        if abs(nt - t) <= 1e-15 * (1.0 + abs(t)):
            return nt
        t = nt
    return t


@njit(cache=True)
def _edge_rim(v, p0, e, r, h, z, best):
    """Candidates of one edge (line ``p0 + t e``, e unit) against the rim circle at height ``z``."""
    w0 = np.array([-p0[0], -p0[1], z - p0[2]])
    w0e = w0[0] * e[0] + w0[1] * e[1] + w0[2] * e[2]
    a = 2.0 * r * (w0[0] - w0e * e[0])
    b = 2.0 * r * (w0[1] - w0e * e[1])
    c = -0.5 * r * r * (e[0] * e[0] - e[1] * e[1])
    s = -r * r * e[0] * e[1]
    step = 2.0 * math.pi / _GRID
    t0 = 0.0
    f0, _ = _dd(t0, a, b, c, s)
    for k in range(1, _GRID + 1):
        t1 = k * step
        f1, _ = _dd(t1, a, b, c, s)
        if f0 == 0.0:
            _edge_rim_candidate(v, p0, e, r, h, z, t0, best)
        elif (f0 < 0.0) != (f1 < 0.0):
            _edge_rim_candidate(v, p0, e, r, h, z, _root(t0, t1, f0, a, b, c, s), best)
        t0, f0 = t1, f1
    # near-double roots hide between grid points: Newton from the grid point of least |D'|
    # (a spurious candidate is harmless)
    tm, fm = 0.0, 1e300
    for k in range(_GRID):
        d1, _ = _dd(k * step, a, b, c, s)
        if abs(d1) < fm:
            tm, fm = k * step, abs(d1)
    for _ in range(30):
        d1, d2 = _dd(tm, a, b, c, s)
        if d2 == 0.0:
            break
        tm -= max(-0.2, min(0.2, d1 / d2))
    _edge_rim_candidate(v, p0, e, r, h, z, tm, best)


@njit(cache=True)
def _edge_rim_candidate(v, p0, e, r, h, z, t, best):
    ct, st = math.cos(t), math.sin(t)
    # the common normal e x tangent, well conditioned near contact (where circle - line is tiny)
    n0, n1, n2 = -e[2] * ct, -e[2] * st, e[0] * ct + e[1] * st
    if n0 * n0 + n1 * n1 + n2 * n2 > 1e-12:
        _consider(v, n0, n1, n2, r, h, best)
        return
    q0, q1, q2 = r * ct - p0[0], r * st - p0[1], z - p0[2]  # the edge is tangent to the rim here
    along = q0 * e[0] + q1 * e[1] + q2 * e[2]
    _consider(v, q0 - along * e[0], q1 - along * e[1], q2 - along * e[2], r, h, best)


@njit(cache=True)
def _kernel(v, edges, normals, r, h, hint, near_a, near_b, reach):
    best = np.array([-1e300, 0.0, 0.0, 1.0])
    eps = 1e-12 * max(r, h)
    for i in range(normals.shape[0]):
        _consider(v, normals[i, 0], normals[i, 1], normals[i, 2], r, h, best)
    _consider(v, 0.0, 0.0, 1.0, r, h, best)
    _consider(v, hint[0], hint[1], hint[2], r, h, best)
    for i in range(v.shape[0]):
        rho = math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2)
        if rho <= eps:
            continue
        u0, u1 = v[i, 0] / rho, v[i, 1] / rho
        _consider(v, u0, u1, 0.0, r, h, best)  # vertex-side
        for z in (h, -h):
            for sign in (1.0, -1.0):  # vertex to its nearest and farthest rim point
                _consider(v, sign * r * u0 - v[i, 0], sign * r * u1 - v[i, 1], z - v[i, 2], r, h, best)
    rims = np.empty(2)
    nrims = 0
    for z in (h, -h):
        if abs(near_b[2] - z) <= reach and math.sqrt(near_b[0] ** 2 + near_b[1] ** 2) >= r - reach:
            rims[nrims] = z
            nrims += 1
    for k in range(edges.shape[0]):
        p0 = v[edges[k, 0]]
        d = v[edges[k, 1]] - p0
        length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        if not length > 0.0:
            continue
        e = d / length
        _consider(v, e[1], -e[0], 0.0, r, h, best)  # edge-side: e x z
        if nrims == 0:
            continue
        t = ((near_a[0] - p0[0]) * e[0] + (near_a[1] - p0[1]) * e[1] + (near_a[2] - p0[2]) * e[2]) / length
        t = min(max(t, 0.0), 1.0)
        gap = math.sqrt((p0[0] + t * d[0] - near_a[0]) ** 2 + (p0[1] + t * d[1] - near_a[1]) ** 2
                        + (p0[2] + t * d[2] - near_a[2]) ** 2)
        if gap > reach:
            continue
        for j in range(nrims):
            _edge_rim(v, p0, e, r, h, rims[j], best)
    return best


def polytope_cylinder(vertices: np.ndarray, edges: np.ndarray, face_normals: np.ndarray,
                      radius: float, half_length: float, hint=None, near_a=None, near_b=None, reach: float = np.inf):
    """Signed distance from a polytope A to the cylinder B, both in B's frame (axis z, centred).

    ``vertices`` (V, 3), ``edges`` (E, 2) vertex indices, ``face_normals`` (F, 3) (may be
    empty for a segment); ``hint`` an approximate normal (also a candidate). Edge-rim pairs
    (the costly candidates) are limited to the edges within ``reach`` of ``near_a`` and the
    rims within ``reach`` of ``near_b`` (approximate witness points on A and B; default:
    all). Returns ``(gap, normal)``, the normal (3,) from A to B.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    big = 1e300
    best = _kernel(v, np.ascontiguousarray(edges, dtype=np.int64).reshape(-1, 2),
                   np.ascontiguousarray(face_normals, dtype=np.float64).reshape(-1, 3), float(radius), float(half_length),
                   np.zeros(3) if hint is None else np.asarray(hint, dtype=np.float64),
                   np.zeros(3) if near_a is None else np.asarray(near_a, dtype=np.float64),
                   np.array([0.0, 0.0, half_length]) if near_b is None else np.asarray(near_b, dtype=np.float64),
                   big if near_a is None or near_b is None or not np.isfinite(reach) else float(reach))
    return float(best[0]), best[1:].copy()


def cylinder_support(direction: np.ndarray, radius: float, half_length: float, tol: float):
    """The cylinder's unique support point along ``direction`` (its frame), or ``None`` if it is not unique."""
    rho = float(np.hypot(direction[0], direction[1]))
    if rho <= tol or abs(direction[2]) <= tol:
        return None
    return np.array([radius * direction[0] / rho, radius * direction[1] / rho, np.copysign(half_length, direction[2])])


def polytope_support(vertices: np.ndarray, direction: np.ndarray, tol: float):
    """The polytope's unique support vertex along ``direction``, or ``None`` if it is not unique."""
    proj = vertices @ direction
    top = proj.max()
    near = np.flatnonzero(proj >= top - tol)
    return vertices[near[0]] if len(near) == 1 else None
