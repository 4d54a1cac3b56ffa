"""Compiled (numba) signed distance of two boxes in 3D (two finger boxes: phalanges, joint pieces).

:func:`box_signed_distance` is the distance of two posed boxes where they are apart (their
closest features: a corner of one against the other box, or an edge of each) and minus their
penetration depth where they overlap (the separating-axis test over the 15 axes of two boxes:
the least translation that separates two convex polytopes is along a facet normal of their
Minkowski difference, a face normal of either box or the cross product of an edge of each),
with its witness points and unit normal from a to b. The same function of the two poses at
every call: the gap of two finger boxes during a step follows them as they turn
(:func:`softrigid.contact._geometry_kernels.support_contact`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry.points import BOX, point_gap

_PARALLEL = 1e-9  # |a x b| below this: two edges parallel (their cross product is no axis)


@njit(cache=True)
def _corner(rot, org, half, k, out):
    """Corner ``k`` (0..7: bit i the sign along axis i) of a box (half sizes ``half``), world frame."""
    for i in range(3):
        out[i] = org[i]
    for j in range(3):
        s = half[j] if (k >> j) & 1 else -half[j]
        for i in range(3):
            out[i] += rot[i, j] * s


@njit(cache=True)
def _segments(p1, d1, p2, d2, c1, c2):
    """Closest points ``c1`` of the segment ``p1 + s d1`` and ``c2`` of ``p2 + t d2`` (s, t in
    [0, 1]; Ericson, Real-Time Collision Detection, 5.1.9); returns their squared distance.
    Parallel segments: a closest pair of them."""
    r0, r1, r2 = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    f = d2[0] * r0 + d2[1] * r1 + d2[2] * r2
    c = d1[0] * r0 + d1[1] * r1 + d1[2] * r2
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    dsq = 0.0
    for i in range(3):
        c1[i] = p1[i] + s * d1[i]
        c2[i] = p2[i] + t * d2[i]
        dsq += (c1[i] - c2[i]) ** 2
    return dsq


@njit(cache=True)
def _edge(rot, org, half, axis, k, start, step):
    """Edge ``k`` (0..3: bits the signs along the other two axes) of a box along its ``axis``:
    its start ``start`` (3,) and its vector ``step`` (3,), world frame."""
    for i in range(3):
        start[i] = org[i] - rot[i, axis] * half[axis]
        step[i] = 2.0 * rot[i, axis] * half[axis]
    bit = 0
    for j in range(3):
        if j == axis:
            continue
        s = half[j] if (k >> bit) & 1 else -half[j]
        bit += 1
        for i in range(3):
            start[i] += rot[i, j] * s


@njit(cache=True)
def _sat_gap(n, rot_a, half_a, rot_b, half_b, d):
    """The separating-axis gap ``min_b n.y - max_a n.x`` of two boxes along the unit ``n`` (3,)
    (``d`` (3,): b's centre less a's)."""
    g = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
    for j in range(3):
        g -= half_a[j] * abs(n[0] * rot_a[0, j] + n[1] * rot_a[1, j] + n[2] * rot_a[2, j])
        g -= half_b[j] * abs(n[0] * rot_b[0, j] + n[1] * rot_b[1, j] + n[2] * rot_b[2, j])
    return g


@njit(cache=True)
def box_support(rot, origin, half, n, hint, out):
    """The point ``out`` (3,) of a box (half sizes ``half`` (3,), pose ``rot`` (3, 3),
    ``origin`` (3,)) furthest along the unit ``n`` (3,); where that is an edge or a face
    (``n`` across it within 1e-9), its point nearest to ``hint`` (3,). World frame, m."""
    local = np.empty(3)
    for i in range(3):
        n_i = rot[0, i] * n[0] + rot[1, i] * n[1] + rot[2, i] * n[2]
        if abs(n_i) > 1e-9:
            local[i] = half[i] if n_i > 0.0 else -half[i]
        else:
            h = rot[0, i] * (hint[0] - origin[0]) + rot[1, i] * (hint[1] - origin[1]) + rot[2, i] * (hint[2] - origin[2])
            local[i] = min(max(h, -half[i]), half[i])
    for i in range(3):
        out[i] = rot[i, 0] * local[0] + rot[i, 1] * local[1] + rot[i, 2] * local[2] + origin[i]


@njit(cache=True)
def box_overlap_axis(rot_a, org_a, half_a, rot_b, org_b, half_b, out_n):
    """The separating axis of two boxes with the largest gap (:func:`_sat_gap`) over the 15
    axes (a's faces, b's faces, an edge of each crossed; each signed from a towards b): writes
    it to ``out_n`` (3,) and returns ``(gap, which)``: ``which`` 0..2 a's face axis, 3..5 b's,
    6 an edge cross product. Positive: the boxes are apart (a lower bound of their distance);
    else minus the penetration depth along ``out_n`` (exact for two boxes)."""
    d = np.empty(3)
    for i in range(3):
        d[i] = org_b[i] - org_a[i]
    n = np.empty(3)
    best, which = -1e300, -1
    for k in range(15):
        if k < 3:
            for i in range(3):
                n[i] = rot_a[i, k]
        elif k < 6:
            for i in range(3):
                n[i] = rot_b[i, k - 3]
        else:
            ia, ib = (k - 6) // 3, (k - 6) % 3
            n[0] = rot_a[1, ia] * rot_b[2, ib] - rot_a[2, ia] * rot_b[1, ib]
            n[1] = rot_a[2, ia] * rot_b[0, ib] - rot_a[0, ia] * rot_b[2, ib]
            n[2] = rot_a[0, ia] * rot_b[1, ib] - rot_a[1, ia] * rot_b[0, ib]
            size = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            if size < _PARALLEL:
                continue
            for i in range(3):
                n[i] /= size
        if n[0] * d[0] + n[1] * d[1] + n[2] * d[2] < 0.0:
            for i in range(3):
                n[i] = -n[i]
        g = _sat_gap(n, rot_a, half_a, rot_b, half_b, d)
        if g > best:
            best, which = g, (k if k < 6 else 6)
            for i in range(3):
                out_n[i] = n[i]
    return best, which


@njit(cache=True)
def box_distance(rot_a, org_a, half_a, rot_b, org_b, half_b, out_a, out_b, out_n):
    """The distance (m) of two boxes apart, their closest points ``out_a``, ``out_b`` (3,) and
    the unit ``out_n`` (3,) from a to b: the least over a's corners against b, b's corners
    against a and a's edges against b's (the closest points of two convex polytopes are on a
    corner of one, or on an edge of each). The normal is a face's where a corner is over it
    (exactly that face's axis), the edges' cross product where they cross, else along the
    points. Zero where they touch or overlap (not a depth: :func:`box_overlap_axis`). World
    frame."""
    best = 1e300
    p = np.empty(3)
    q = np.empty(3)
    n = np.empty(3)
    for k in range(8):
        _corner(rot_a, org_a, half_a, k, p)
        g = point_gap(BOX, half_b, rot_b, org_b, p, 0.0, q, n)
        if g < best:
            best = g
            for i in range(3):
                out_a[i], out_b[i], out_n[i] = p[i], q[i], n[i]
        _corner(rot_b, org_b, half_b, k, p)
        g = point_gap(BOX, half_a, rot_a, org_a, p, 0.0, q, n)
        if g < best:
            best = g
            for i in range(3):
                out_a[i], out_b[i], out_n[i] = q[i], p[i], -n[i]
    sa, da = np.empty(3), np.empty(3)
    sb, db = np.empty(3), np.empty(3)
    cross = np.empty(3)
    for ea in range(12):
        _edge(rot_a, org_a, half_a, ea // 4, ea % 4, sa, da)
        la = half_a[ea // 4]
        for eb in range(12):
            _edge(rot_b, org_b, half_b, eb // 4, eb % 4, sb, db)
            # the edges' middles apart by more than their half lengths and the best so far: no nearer
            mid = math.sqrt((sb[0] + 0.5 * db[0] - sa[0] - 0.5 * da[0]) ** 2 + (sb[1] + 0.5 * db[1] - sa[1] - 0.5 * da[1]) ** 2
                            + (sb[2] + 0.5 * db[2] - sa[2] - 0.5 * da[2]) ** 2)
            if mid - la - half_b[eb // 4] > best:
                continue
            dsq = _segments(sa, da, sb, db, p, q)
            if dsq < best * best:
                best = math.sqrt(dsq)
                cross[0] = da[1] * db[2] - da[2] * db[1]
                cross[1] = da[2] * db[0] - da[0] * db[2]
                cross[2] = da[0] * db[1] - da[1] * db[0]
                size = math.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
                along = cross[0] * (q[0] - p[0]) + cross[1] * (q[1] - p[1]) + cross[2] * (q[2] - p[2])
                crossing = size > _PARALLEL * math.sqrt((da[0] ** 2 + da[1] ** 2 + da[2] ** 2)
                                                        * (db[0] ** 2 + db[1] ** 2 + db[2] ** 2))
                for i in range(3):
                    out_a[i], out_b[i] = p[i], q[i]
                    if crossing and best > 0.0 and dsq - (along / size) ** 2 <= (1e-7 * best) ** 2:
                        out_n[i] = math.copysign(1.0, along) * cross[i] / size
                    elif best > 0.0:
                        out_n[i] = (q[i] - p[i]) / best
    return max(best, 0.0)


@njit(cache=True)
def box_signed_distance(rot_a, org_a, half_a, rot_b, org_b, half_b, out_a, out_b, out_n):
    """Signed distance (m) of two boxes (half sizes ``half_a``, ``half_b`` (3,), poses
    ``rot_a``, ``org_a``, ``rot_b``, ``org_b``): apart, their distance (:func:`box_distance`)
    with the unit ``out_n`` (3,) from a's closest point ``out_a`` to b's ``out_b``; touching or
    overlapping, minus the penetration depth (:func:`box_overlap_axis`) along its axis, b's
    deepest point ``out_b`` and ``out_a = out_b - gap out_n`` on a's face (b's face: a's
    deepest point and its translate on b's; two edges crossed: their closest points). Returns
    ``(gap, which)``: ``which`` -1 apart, else :func:`box_overlap_axis`'s. World frame, m."""
    sat, which = box_overlap_axis(rot_a, org_a, half_a, rot_b, org_b, half_b, out_n)
    if sat > 0.0:
        gap = box_distance(rot_a, org_a, half_a, rot_b, org_b, half_b, out_a, out_b, out_n)
        if gap > 0.0:
            return gap, -1
    minus = np.empty(3)
    for i in range(3):
        minus[i] = -out_n[i]
    centre = np.empty(3)
    for i in range(3):
        centre[i] = 0.5 * (org_a[i] + org_b[i])
    if which < 3:  # a's face: b's deepest point into it
        box_support(rot_b, org_b, half_b, minus, centre, out_b)
        for i in range(3):
            out_a[i] = out_b[i] - sat * out_n[i]
    elif which < 6:  # b's face: a's deepest point into it
        box_support(rot_a, org_a, half_a, out_n, centre, out_a)
        for i in range(3):
            out_b[i] = out_a[i] + sat * out_n[i]
    else:  # an edge of each: the closest points of the two support edges
        box_support(rot_a, org_a, half_a, out_n, centre, out_a)
        box_support(rot_b, org_b, half_b, minus, centre, out_b)
        ia, ib = -1, -1
        for j in range(3):  # each edge runs along the box axis across out_n
            if abs(out_n[0] * rot_a[0, j] + out_n[1] * rot_a[1, j] + out_n[2] * rot_a[2, j]) < 1e-9 and ia < 0:
                ia = j
            if abs(out_n[0] * rot_b[0, j] + out_n[1] * rot_b[1, j] + out_n[2] * rot_b[2, j]) < 1e-9 and ib < 0:
                ib = j
        if ia >= 0 and ib >= 0:
            sa, da, sb, db = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
            for i in range(3):
                da[i] = 2.0 * rot_a[i, ia] * half_a[ia]
                db[i] = 2.0 * rot_b[i, ib] * half_b[ib]
            # the support points' edges: from their ends along those axes
            la = rot_a[0, ia] * (out_a[0] - org_a[0]) + rot_a[1, ia] * (out_a[1] - org_a[1]) + \
                rot_a[2, ia] * (out_a[2] - org_a[2])
            lb = rot_b[0, ib] * (out_b[0] - org_b[0]) + rot_b[1, ib] * (out_b[1] - org_b[1]) + \
                rot_b[2, ib] * (out_b[2] - org_b[2])
            for i in range(3):
                sa[i] = out_a[i] - rot_a[i, ia] * (la + half_a[ia])
                sb[i] = out_b[i] - rot_b[i, ib] * (lb + half_b[ib])
            _segments(sa, da, sb, db, out_a, out_b)
    return sat, which
