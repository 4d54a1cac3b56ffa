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
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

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
def _refine(tm, a, b, c, s):
    """Newton on ``D'(t) = 0`` from ``tm`` (steps clipped to 0.2 rad): near-double roots hide
    between grid points."""
    for _ in range(30):
        d1, d2 = _dd(tm, a, b, c, s)
        if d2 == 0.0:
            break
        dt = max(-0.2, min(0.2, d1 / d2))
        tm -= dt
        if abs(dt) < 1e-15:
            break
    return tm


@njit(cache=True)
def _root(lo, hi, flo, a, b, c, s):
    """A root of D' in [lo, hi] where D' changes sign: Newton steps kept inside the bracket, else bisection."""
    scale = abs(a) + abs(b) + 2.0 * (abs(c) + abs(s))
    t = 0.5 * (lo + hi)
    for _ in range(100):
        d1, d2 = _dd(t, a, b, c, s)
        if abs(d1) <= 1e-15 * scale:
            return t
        if (d1 < 0.0) == (flo < 0.0):
            lo, flo = t, d1
        else:
            hi = t
        nt = t - d1 / d2 if d2 != 0.0 else lo - 1.0
        if not (lo <= nt <= hi):
            nt = 0.5 * (lo + hi)
        if abs(nt - t) <= 1e-15 * (1.0 + abs(t)) or hi - lo <= 1e-15 * (1.0 + abs(t)):
            return nt
        t = nt
    return t


_T = np.arange(_GRID + 1) * (2.0 * math.pi / _GRID)
_TRIG = np.stack([np.sin(_T), np.cos(_T), np.sin(2 * _T), np.cos(2 * _T)])  # the grid's sines and cosines


@njit(cache=True)
def _edge_rim(v, p0, e, r, h, z, best, trig):
    """Candidates of one edge (line ``p0 + t e``, e unit) against the rim circle at height ``z``."""
    w0 = np.array([-p0[0], -p0[1], z - p0[2]])
    w0e = w0[0] * e[0] + w0[1] * e[1] + w0[2] * e[2]
    a = 2.0 * r * (w0[0] - w0e * e[0])
    b = 2.0 * r * (w0[1] - w0e * e[1])
    c = -0.5 * r * r * (e[0] * e[0] - e[1] * e[1])
    s = -r * r * e[0] * e[1]
    step = 2.0 * math.pi / _GRID
    f0 = -a * trig[0, 0] + b * trig[1, 0] - 2.0 * c * trig[2, 0] + 2.0 * s * trig[3, 0]
    tm, fm = 0.0, abs(f0)
    for k in range(1, _GRID + 1):
        f1 = -a * trig[0, k] + b * trig[1, k] - 2.0 * c * trig[2, k] + 2.0 * s * trig[3, k]
        if f0 == 0.0:
            _edge_rim_candidate(v, p0, e, r, h, z, (k - 1) * step, best)
        elif (f0 < 0.0) != (f1 < 0.0):
            _edge_rim_candidate(v, p0, e, r, h, z, _root((k - 1) * step, k * step, f0, a, b, c, s), best)
        if abs(f1) < fm:
            tm, fm = k * step, abs(f1)
        f0 = f1
    # near-double roots hide between grid points: Newton from the grid point of least |D'|
    # (a spurious candidate is harmless)
    tm = _refine(tm, a, b, c, s)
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
def _kernel(v, edges, normals, r, h, hint, near_a, near_b, reach, trig):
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
    for k in range(edges.shape[0]):  # edge-side: e x z
        d = v[edges[k, 1]] - v[edges[k, 0]]
        _consider(v, d[1], -d[0], 0.0, r, h, best)
    # edge-rim pairs, the costly candidates, only where they can be the maximiser: its edge
    # and rim points are |sd| apart, and |sd| <= gate = max(U, -best) with U >= the distance
    # (the nearest vertex's) and best <= sd
    upper = 1e300
    for i in range(v.shape[0]):
        rho = math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2)
        upper = min(upper, math.sqrt(max(rho - r, 0.0) ** 2 + max(abs(v[i, 2]) - h, 0.0) ** 2))
    gate = max(upper, -best[0]) * (1.0 + 1e-9) + 1e-15 * max(r, h)
    rims = np.empty(2)
    nrims = 0
    for z in (h, -h):
        if abs(near_b[2] - z) <= reach and math.sqrt(near_b[0] ** 2 + near_b[1] ** 2) >= r - reach:
            rims[nrims] = z
            nrims += 1
    for k in range(edges.shape[0]):
        if nrims == 0:
            break
        p0 = v[edges[k, 0]]
        p1 = v[edges[k, 1]]
        d = p1 - p0
        length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        if not length > 0.0:
            continue
        e = d / length
        t = ((near_a[0] - p0[0]) * e[0] + (near_a[1] - p0[1]) * e[1] + (near_a[2] - p0[2]) * e[2]) / length
        t = min(max(t, 0.0), 1.0)
        gap = math.sqrt((p0[0] + t * d[0] - near_a[0]) ** 2 + (p0[1] + t * d[1] - near_a[1]) ** 2
                        + (p0[2] + t * d[2] - near_a[2]) ** 2)
        if gap > reach:
            continue
        # radial range of the segment: [distance of the z axis to it, farther end]
        dxy2 = d[0] ** 2 + d[1] ** 2
        tc = 0.0 if dxy2 == 0.0 else min(max(-(p0[0] * d[0] + p0[1] * d[1]) / dxy2, 0.0), 1.0)
        rho_min = math.sqrt((p0[0] + tc * d[0]) ** 2 + (p0[1] + tc * d[1]) ** 2)
        rho_max = max(math.sqrt(p0[0] ** 2 + p0[1] ** 2), math.sqrt(p1[0] ** 2 + p1[1] ** 2))
        radial = max(rho_min - r, r - rho_max, 0.0)
        for j in range(nrims):
            z = rims[j]
            axial = 0.0 if (p0[2] - z) * (p1[2] - z) <= 0.0 else min(abs(p0[2] - z), abs(p1[2] - z))
            if max(radial, axial) > gate:  # a lower bound of the segment-circle distance
                continue
            _edge_rim(v, p0, e, r, h, z, best, trig)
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
                   big if near_a is None or near_b is None or not np.isfinite(reach) else float(reach), _TRIG)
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


# ----------------------------------------------------------------------------- cylinder-cylinder
# Both in B's frame: A has centre ``c``, unit axis ``u``, radius ``ra``, half-length ``ha``;
# B is centred on the origin, axis z, radius ``rb``, half-length ``hb``.


@njit(cache=True)
def _h_cyl(n0, n1, n2, c, u, r, h):
    """Support function of a cylinder (centre c, axis u) along n."""
    nu = n0 * u[0] + n1 * u[1] + n2 * u[2]
    x0, x1, x2 = n1 * u[2] - n2 * u[1], n2 * u[0] - n0 * u[2], n0 * u[1] - n1 * u[0]
    perp = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)  # |n x u|: no cancellation near the axis
    return n0 * c[0] + n1 * c[1] + n2 * c[2] + r * perp + h * abs(nu)


@njit(cache=True)
def _consider2(n0, n1, n2, c, u, ra, ha, rb, hb, best):
    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if not norm > 1e-300:
        return
    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
    for s in (1.0, -1.0):
        m0, m1, m2 = s * n0, s * n1, s * n2
        f = -_h_cyl(m0, m1, m2, c, u, ra, ha) - (rb * math.sqrt(m0 * m0 + m1 * m1) + hb * abs(m2))
        if f > best[0]:
            best[0], best[1], best[2], best[3] = f, m0, m1, m2


@njit(cache=True)
def _basis(u):
    """Two unit vectors completing u to an orthonormal frame."""
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = a - (a[0] * u[0] + a[1] * u[1] + a[2] * u[2]) * u
    x = x / math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    y = np.array([u[1] * x[2] - u[2] * x[1], u[2] * x[0] - u[0] * x[2], u[0] * x[1] - u[1] * x[0]])
    return x, y


@njit(cache=True)
def _circle_line(cc, x, y, r, p0, e, cand, count):
    """Common normals of the circle (centre cc, in-plane unit x, y, radius r) and the line p0 + t e.

    Writes up to 6 candidate normals into ``cand`` from row ``count``; returns the new count.
    """
    w0 = cc - p0
    w0e = w0[0] * e[0] + w0[1] * e[1] + w0[2] * e[2]
    xe = x[0] * e[0] + x[1] * e[1] + x[2] * e[2]
    ye = y[0] * e[0] + y[1] * e[1] + y[2] * e[2]
    a = 2.0 * r * ((w0[0] * x[0] + w0[1] * x[1] + w0[2] * x[2]) - w0e * xe)
    b = 2.0 * r * ((w0[0] * y[0] + w0[1] * y[1] + w0[2] * y[2]) - w0e * ye)
    c = -0.5 * r * r * (xe * xe - ye * ye)
    s = -r * r * xe * ye
    step = 2.0 * math.pi / _GRID
    f0, _ = _dd(0.0, a, b, c, s)
    roots = np.empty(_GRID + 1)
    nroots = 0
    tm, fm = 0.0, abs(f0)
    for k in range(1, _GRID + 1):
        f1, _ = _dd(k * step, a, b, c, s)
        if (f0 < 0.0) != (f1 < 0.0) or f0 == 0.0:
            roots[nroots] = _root((k - 1) * step, k * step, f0, a, b, c, s)
            nroots += 1
        if abs(f1) < fm:
            tm, fm = k * step, abs(f1)
        f0 = f1
    tm = _refine(tm, a, b, c, s)
    roots[nroots] = tm
    nroots += 1
    for i in range(nroots):
        ct, st = math.cos(roots[i]), math.sin(roots[i])
        t = -st * x + ct * y  # tangent
        n = np.array([e[1] * t[2] - e[2] * t[1], e[2] * t[0] - e[0] * t[2], e[0] * t[1] - e[1] * t[0]])
        if n[0] ** 2 + n[1] ** 2 + n[2] ** 2 <= 1e-12:
            q = cc + r * (ct * x + st * y) - p0
            n = q - (q[0] * e[0] + q[1] * e[1] + q[2] * e[2]) * e
        cand[count] = n
        count += 1
    return count


@njit(cache=True)
def _circle_circle_h(t, c1, x1, y1, r1, c2, n2, x2, y2, r2, far):
    """(C1(t) - C2*) . C1'(t)/r1 with C2* the nearest (far: farthest) point of circle 2 to C1(t), and C2*."""
    ct, st = math.cos(t), math.sin(t)
    p = c1 + r1 * (ct * x1 + st * y1)
    w = p - c2
    w = w - (w[0] * n2[0] + w[1] * n2[1] + w[2] * n2[2]) * n2
    nw = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    if nw > 0.0:
        q = c2 + (-r2 if far else r2) * w / nw
    else:
        q = c2 + r2 * x2
    tan = -st * x1 + ct * y1
    d = p - q
    return d[0] * tan[0] + d[1] * tan[1] + d[2] * tan[2], p, q


@njit(cache=True)
def _circle_circle(c1, n1, r1, c2, n2, r2, cand, count):
    """Common normals of two circles at the critical points of their distance (1D on circle 1)."""
    x1, y1 = _basis(n1)
    x2, y2 = _basis(n2)
    grid = 2 * _GRID
    step = 2.0 * math.pi / grid
    for far in (False, True):
        t0 = 0.0
        h0, _, _ = _circle_circle_h(t0, c1, x1, y1, r1, c2, n2, x2, y2, r2, far)
        for k in range(1, grid + 1):
            t1 = k * step
            h1, _, _ = _circle_circle_h(t1, c1, x1, y1, r1, c2, n2, x2, y2, r2, far)
            if (h0 < 0.0) != (h1 < 0.0) or h0 == 0.0:
                lo, hi, flo = t0, t1, h0  # Illinois regula falsi
                fhi = h1
                side = 0
                t = lo
                for _ in range(100):
                    t = (lo * fhi - hi * flo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
                    ft, _, _ = _circle_circle_h(t, c1, x1, y1, r1, c2, n2, x2, y2, r2, far)
                    if ft == 0.0 or hi - lo < 1e-15:
                        break
                    if (ft < 0.0) == (flo < 0.0):
                        lo, flo = t, ft
                        if side == -1:
                            fhi *= 0.5
                        side = -1
                    else:
                        hi, fhi = t, ft
                        if side == 1:
                            flo *= 0.5
                        side = 1
                _, p, q = _circle_circle_h(t, c1, x1, y1, r1, c2, n2, x2, y2, r2, far)
                ct, st = math.cos(t), math.sin(t)
                t1v = -st * x1 + ct * y1
                w = q - c2
                t2v = np.array([n2[1] * w[2] - n2[2] * w[1], n2[2] * w[0] - n2[0] * w[2], n2[0] * w[1] - n2[1] * w[0]])
                n = np.array([t1v[1] * t2v[2] - t1v[2] * t2v[1], t1v[2] * t2v[0] - t1v[0] * t2v[2],
                              t1v[0] * t2v[1] - t1v[1] * t2v[0]])
                nn = math.sqrt(n[0] ** 2 + n[1] ** 2 + n[2] ** 2)
                tt = math.sqrt(t2v[0] ** 2 + t2v[1] ** 2 + t2v[2] ** 2)
                cand[count] = n if nn > 1e-6 * max(tt, 1e-300) else q - p
                count += 1
            t0, h0 = t1, h1
    return count


@njit(cache=True)
def _cylinder_kernel(c, u, ra, ha, rb, hb, hint):
    best = np.array([-1e300, 0.0, 0.0, 1.0])
    z = np.array([0.0, 0.0, 1.0])
    _consider2(u[0], u[1], u[2], c, u, ra, ha, rb, hb, best)  # discs of A
    _consider2(0.0, 0.0, 1.0, c, u, ra, ha, rb, hb, best)  # discs of B
    _consider2(hint[0], hint[1], hint[2], c, u, ra, ha, rb, hb, best)
    cross = np.array([u[1], -u[0], 0.0])  # u x z: side-side
    if cross[0] ** 2 + cross[1] ** 2 > 1e-24:
        _consider2(cross[0], cross[1], cross[2], c, u, ra, ha, rb, hb, best)
    # parallel axes: the direction between them
    _consider2(c[0], c[1], 0.0, c, u, ra, ha, rb, hb, best)
    w = c - (c[0] * u[0] + c[1] * u[1] + c[2] * u[2]) * u
    _consider2(-w[0], -w[1], -w[2], c, u, ra, ha, rb, hb, best)
    cand = np.zeros((4 * (_GRID + 2) + 8 * (2 * _GRID + 1), 3))
    count = 0
    xa, ya = _basis(u)
    xb, yb = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    origin = np.zeros(3)
    for sa in (1.0, -1.0):  # rims of A against the side (axis) of B
        count = _circle_line(c + sa * ha * u, xa, ya, ra, origin, z, cand, count)
    for sb in (1.0, -1.0):  # rims of B against the side (axis) of A
        count = _circle_line(sb * hb * z, xb, yb, rb, c, u, cand, count)
    for sa in (1.0, -1.0):  # rim-rim
        for sb in (1.0, -1.0):
            count = _circle_circle(c + sa * ha * u, u, ra, sb * hb * z, z, rb, cand, count)
    for i in range(count):
        _consider2(cand[i, 0], cand[i, 1], cand[i, 2], c, u, ra, ha, rb, hb, best)
    return best


def cylinder_cylinder(centre, axis, radius_a, half_a, radius_b, half_b, hint=None):
    """Signed distance from cylinder A (``centre``, unit ``axis`` in B's frame) to cylinder B (axis z, centred).

    Returns ``(gap, normal)``, the normal from A to B in B's frame.
    """
    best = _cylinder_kernel(np.asarray(centre, dtype=np.float64), np.asarray(axis, dtype=np.float64),
                            float(radius_a), float(half_a), float(radius_b), float(half_b),
                            np.zeros(3) if hint is None else np.asarray(hint, dtype=np.float64))
    return float(best[0]), best[1:].copy()
