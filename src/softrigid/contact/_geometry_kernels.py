"""Compiled (numba) geometry of contact pairs: one contact's measure and the bodies' boxes.

:func:`polish_line` is the loop of :func:`softrigid.contact.pairs._polish` (Newton steps
with central-difference slope and curvature on the point gap along the face), with the
point gaps of :func:`softrigid.geometry.point_gap`: the same numbers, without a Python
call per gap. :func:`box_contact` is one contact of a box (a phalanx, a joint piece) and a
primitive: that polish, the point gap and :func:`face_normal` in one call
(``pairs._contact``); :func:`face_contact` the same from a line contact's face point.
:func:`smooth_on_face` is a smooth solid on a box's face (an object on the palm),
:func:`roll_geometry` the rolling geometry of a contact on a box's face.
:func:`support_contact` is two boxes' contact (two finger boxes, a finger's box on a box object:
``pairs._support_contact``): their signed distance (:mod:`._box_kernels`) or, near it, their gap
along the normal kept from detection (:func:`box_support`, :func:`box_face_normal`).
:func:`sphere_bounds` and :func:`separations` are the culling of contact detection over all
its pairs in one call each, :func:`joint_pieces` and :func:`link_boxes` the boxes of a
finger's joint pieces and phalanges at a state in one call each.
"""

from __future__ import annotations

import math

import numpy as np
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

from ..geometry.points import BOX, CAPSULE, CYLINDER, SPHERE, point_gap, separation
from ..mechanics.kernels import mul44, section_into
from ._box_kernels import box_signed_distance, box_support

POINT_RADIUS = 1e-9  # the radius of the probe ball of pairs._POINT (m)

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


@njit(cache=True)
def face_normal(rot_a, org_a, half, point, normal, out):
    """The normal ``out`` (3,) of a contact at ``point`` (3,) of box a (half sizes ``half``
    (3,), m; pose ``rot_a`` (3, 3), ``org_a`` (3,)) with the unit ``normal`` (3,) from a:
    inside a face of a (on it, not on its edges across the gripper plane's axes) that
    face's outward normal, else ``normal``. The face is the one of a's axis most along
    ``normal`` (the first such axis on a tie); its edges are checked along the axes other
    than it and a's z (the width: a line contact's ends sit on those edges). World frame."""
    best, top, sign = 0, -1.0, 0.0
    for i in range(3):
        n_i = rot_a[0, i] * normal[0] + rot_a[1, i] * normal[1] + rot_a[2, i] * normal[2]
        if abs(n_i) > top:
            best, top, sign = i, abs(n_i), n_i
    inside = True
    for j in range(3):
        local_j = (rot_a[0, j] * (point[0] - org_a[0]) + rot_a[1, j] * (point[1] - org_a[1])
                   + rot_a[2, j] * (point[2] - org_a[2]))
        if j == best:
            inside = inside and abs(local_j) >= half[j] * (1 - 1e-9)
        elif j != 2:
            inside = inside and abs(local_j) < half[j] * (1 - 1e-9)
    s = 1.0 if sign > 0.0 else (-1.0 if sign < 0.0 else 0.0)
    for i in range(3):
        out[i] = s * rot_a[i, best] if inside else normal[i]
    return inside


@njit(cache=True)
def box_contact(kind, dims, rot_b, org_b, rot_a, org_a, half, point, normal, iterations, out_a, out_b, out_n):
    """Gap (m) of a contact of box a (half sizes ``half`` (3,), pose ``rot_a`` (3, 3),
    ``org_a`` (3,)) against primitive b (``kind``, ``dims``, pose ``rot_b``, ``org_b``; see
    :mod:`softrigid.geometry.points`), from a start ``point`` (3,) on a's face and the
    pair's unit ``normal`` (3,) from a to b: :func:`polish_line` along that face across
    the direction ``z x normal`` (``iterations`` Newton steps; none where ``normal`` is
    along a's z), the probe ball's gap there, and :func:`face_normal` of b's normal.

    Writes a's point ``out_a`` (3,), b's closest point ``out_b`` (3,) and the contact's
    normal ``out_n`` (3,), world frame, m. :func:`softrigid.contact.pairs._contact` of a
    box and a primitive."""
    t0 = rot_a[1, 2] * normal[2] - rot_a[2, 2] * normal[1]  # z x normal, z = a's local z
    t1 = rot_a[2, 2] * normal[0] - rot_a[0, 2] * normal[2]
    t2 = rot_a[0, 2] * normal[1] - rot_a[1, 2] * normal[0]
    t_local = np.empty(3)
    local = np.empty(3)
    for i in range(3):
        t_local[i] = rot_a[0, i] * t0 + rot_a[1, i] * t1 + rot_a[2, i] * t2
        local[i] = (rot_a[0, i] * (point[0] - org_a[0]) + rot_a[1, i] * (point[1] - org_a[1])
                    + rot_a[2, i] * (point[2] - org_a[2]))
    size = math.sqrt(t_local[0] * t_local[0] + t_local[1] * t_local[1] + t_local[2] * t_local[2])
    if size < 1e-9:
        for i in range(3):
            out_a[i] = point[i]
    else:
        for i in range(3):
            t_local[i] /= size
        polish_line(kind, dims, rot_b, org_b, rot_a, org_a, half, t_local, local, iterations, out_a)
    edge = np.empty(3)
    gap = point_gap(kind, dims, rot_b, org_b, out_a, POINT_RADIUS, out_b, edge)
    face_normal(rot_a, org_a, half, out_a, edge, out_n)
    return gap




@njit(cache=True)
def box_face_normal(rot_a, rot_b, normal, out):
    """The outward normal ``out`` (3,) of a face of box a (rotation ``rot_a``), or minus one
    of box b's (``rot_b``), within 10 mrad of the unit ``normal`` (3,) from a to b (the first
    of a's +axes, a's -axes, b's -axes, b's +axes); else (no face, or one of each: two
    faces flat on each other) ``normal``."""
    found_a, found_b = -1, -1
    for k in range(12):
        rot = rot_a if k < 6 else rot_b
        i = k % 3
        sign = 1.0 if (k < 3 or k >= 9) else -1.0
        if sign * (rot[0, i] * normal[0] + rot[1, i] * normal[1] + rot[2, i] * normal[2]) > 1.0 - 5e-5:
            if k < 6 and found_a < 0:
                found_a = k
            elif k >= 6 and found_b < 0:
                found_b = k
    if (found_a >= 0) == (found_b >= 0):
        for i in range(3):
            out[i] = normal[i]
        return
    k = found_a if found_a >= 0 else found_b
    rot = rot_a if k < 6 else rot_b
    sign = 1.0 if (k < 3 or k >= 9) else -1.0
    for i in range(3):
        out[i] = sign * rot[i, k % 3]


@njit(cache=True)
def _support_gap(rot_a, org_a, half_a, rot_b, org_b, half_b, normal, hint, out_a, out_b, out_n):
    """The separating-axis gap ``min_b n.y - max_a n.x`` (m) of two boxes along the unit
    ``normal`` (3,) from a to b (copied to ``out_n``), between a's support point nearest
    ``hint`` (3,) and b's nearest to it, each found twice (a's face, where b's corner is on
    it: the point facing that corner), written to ``out_a``, ``out_b`` (3,)."""
    minus = np.empty(3)
    for i in range(3):
        out_n[i] = normal[i]
        minus[i] = -normal[i]
    box_support(rot_a, org_a, half_a, out_n, hint, out_a)
    box_support(rot_b, org_b, half_b, minus, out_a, out_b)
    box_support(rot_a, org_a, half_a, out_n, out_b, out_a)
    box_support(rot_b, org_b, half_b, minus, out_a, out_b)
    return out_n[0] * (out_b[0] - out_a[0]) + out_n[1] * (out_b[1] - out_a[1]) + out_n[2] * (out_b[2] - out_a[2])


KEPT_GAP = 1e-6
"""m: two finger boxes' gap along the normal kept from detection stands while it is within this
of their signed distance (plus :data:`KEPT_DEPTH` times
their penetration depth): two
corners or edges pressed on each other, where any direction of their normal cones holds and
the one they met along stays put (mirror-symmetric fingertips need it; near touching, the
closest points' direction is no normal). Past it the kept normal has turned off the contact
within the step (a phantom contact of bodies apart, or a corner pressed through a face turned
away) and the signed distance is the gap. Converged contacts overlap by their compliance's
``c lambda_n``, 1e-9 m/N (1e-7 m at 100 N): a micrometre leaves them to the kept normal."""

KEPT_DEPTH = 10.0
"""Overlapping, the kept normal's gap stands while it is within this factor of the penetration
depth (:data:`KEPT_GAP`): corners pressed along a direction of their normal cones are deeper
along it than along the nearer face, by 1 / cos of the angle between (up to 84 degrees: two
fingertips' corners pressed in a Newton iterate). A face turned away within the step puts the
kept normal's gap far below (0.6 mm for 30 mrad over 20 mm, against a depth of nanometres)."""


KEPT_THROUGH = 1e-4
"""m: two finger boxes overlapping by more than this are a Newton iterate passing them through
each other (a converged contact overlaps by nanometres): their least translation, out of the
fingers' plane or through the far side, is no contact's normal there; the kept one is."""


@njit(cache=True)
def support_contact(rot_a, org_a, half_a, rot_b, org_b, half_b, normal, hint, out_a, out_b, out_n):
    """Gap (m) of two boxes (half sizes ``half_a``, ``half_b`` (3,), poses ``rot_a``, ``org_a``,
    ``rot_b``, ``org_b``), a's and b's points ``out_a``, ``out_b`` (3,) and the unit normal
    ``out_n`` (3,) from a to b, at any poses (recomputed at each evaluation of a step:
    :func:`softrigid.contact.pairs._support_contact`). The separating-axis gap along the unit ``normal`` (3,) kept from detection
    (:func:`_kept_contact`), the support points nearest ``hint`` (3,) (an end of a line
    contact across the width), where it is within :data:`KEPT_GAP` (and :data:`KEPT_DEPTH`
    times the depth) of their signed distance (:func:`._box_kernels.box_signed_distance`; it
    is never above it), or overlapping by more than :data:`KEPT_THROUGH`; else that distance
    (apart) or minus the penetration depth, along its own normal, which turns with the boxes.
    World frame, m."""
    exact = np.empty(3)
    distance, _ = box_signed_distance(rot_a, org_a, half_a, rot_b, org_b, half_b, out_a, out_b, exact)
    gap = _kept_contact(rot_a, org_a, half_a, rot_b, org_b, half_b, normal, hint, out_a, out_b, out_n)
    if distance - gap <= KEPT_GAP + (KEPT_DEPTH - 1.0) * max(-distance, 0.0):
        return gap
    if distance < -KEPT_THROUGH:  # a trial step's boxes passing through each other: the normal they met along
        return gap
    return _support_gap(rot_a, org_a, half_a, rot_b, org_b, half_b, exact, hint, out_a, out_b, out_n)


@njit(cache=True)
def _kept_contact(rot_a, org_a, half_a, rot_b, org_b, half_b, normal, hint, out_a, out_b, out_n):
    """Gap (m) of two boxes along the unit ``normal`` (3,) from a to b (made a face's where
    within 10 mrad of one: :func:`box_face_normal`, written to ``out_n``): the separating-axis
    gap ``min_b n.y - max_a n.x`` between a's support point nearest ``hint`` (3,) and b's
    nearest to it (:func:`_support_gap`), written to ``out_a``, ``out_b`` (3,). A lower bound
    of their signed distance, equal to it where ``normal`` is the closest points' (a corner
    on a face, two corners along their line)."""
    box_face_normal(rot_a, rot_b, normal, out_n)
    return _support_gap(rot_a, org_a, half_a, rot_b, org_b, half_b, out_n, hint, out_a, out_b, out_n)


@njit(cache=True)
def sphere_bounds(pairs, ends, centres, radii, kinds, dims, rots, origins, limit, keep):
    """Culling of body pairs by their bounding spheres against primitive solids: for each
    pair ``pairs[k]`` (an index into ``ends`` (P, 2), the two bodies' indices), ``keep[k]``
    is False where the distance of one body's sphere centre (``centres`` (B, 3), m) to the
    other body, a primitive solid (``kinds`` (B,) its kind, -1 for any other body; ``dims``
    (B, 3), ``rots`` (B, 3, 3), ``origins`` (B, 3): see :mod:`softrigid.geometry.points`),
    less that sphere's radius (``radii`` (B,), m), exceeds ``limit`` (m): a lower bound of
    the pair's gap (the distance to a convex set is 1-Lipschitz). The b side is tested
    first, as ``ContactProblem._bound`` was called."""
    work_b = np.empty(3)
    work_n = np.empty(3)
    for k in range(pairs.shape[0]):
        i, j = ends[pairs[k], 0], ends[pairs[k], 1]
        keep[k] = True
        if kinds[j] >= 0 and point_gap(kinds[j], dims[j], rots[j], origins[j], centres[i], 0.0, work_b,
                                       work_n) - radii[i] > limit:
            keep[k] = False
        elif kinds[i] >= 0 and point_gap(kinds[i], dims[i], rots[i], origins[i], centres[j], 0.0, work_b,
                                         work_n) - radii[j] > limit:
            keep[k] = False


@njit(cache=True)
def separations(pairs, ends, kinds, dims, rots, origins, out):
    """:func:`softrigid.geometry.points.separation` (a lower bound of the gap, m) of the
    body pairs ``ends[pairs[k]]`` (``ends`` (P, 2) body indices) into ``out[k]``; -inf
    where a body is not a primitive (``kinds`` -1). The bodies at their poses: ``kinds``
    (B,), ``dims`` (B, 3), ``rots`` (B, 3, 3), ``origins`` (B, 3) (world, m)."""
    for k in range(pairs.shape[0]):
        i, j = ends[pairs[k], 0], ends[pairs[k], 1]
        if kinds[i] < 0 or kinds[j] < 0:
            out[k] = -np.inf
        else:
            out[k] = separation(kinds[i], dims[i], rots[i], origins[i], kinds[j], dims[j], rots[j], origins[j])


@njit(cache=True)
def face_contact(kind, dims, rot_b, org_b, rot_a, org_a, half, face_point, face_axis, side, iterations, out_a, out_b,
                 out_n):
    """One end (``side`` -1 / +1 along a's z) of a line contact of box a on primitive b,
    from its point ``face_point`` (3,) on a face of a, carried by a (a's frame, m) and that
    face's outward normal ``face_axis`` (3,) (a unit axis of a's frame): the point moved to
    that end of a's width, then :func:`box_contact` (``iterations`` Newton steps). Writes
    ``out_a``, ``out_b``, ``out_n`` (3,) as :func:`box_contact` (world, m) and returns its
    gap (m) and whether a's point is still inside that face along its length (not rolled
    onto an edge: the face's axis in the plane other than ``face_axis``'s, within
    ``1e-9`` of its half size). ``ContactProblem``'s contact of a candidate with a face
    point (``PosedGeometry._measure``)."""
    start = np.empty(3)
    normal = np.empty(3)
    point = np.empty(3)
    for i in range(3):
        start[i] = rot_a[i, 0] * face_point[0] + rot_a[i, 1] * face_point[1] + rot_a[i, 2] * face_point[2] + org_a[i]
        normal[i] = rot_a[i, 0] * face_axis[0] + rot_a[i, 1] * face_axis[1] + rot_a[i, 2] * face_axis[2]
    along = (rot_a[0, 2] * (start[0] - org_a[0]) + rot_a[1, 2] * (start[1] - org_a[1])
             + rot_a[2, 2] * (start[2] - org_a[2]))
    end = side * half[2]
    for i in range(3):
        point[i] = start[i] - along * rot_a[i, 2] + end * rot_a[i, 2]
    gap = box_contact(kind, dims, rot_b, org_b, rot_a, org_a, half, point, normal, iterations, out_a, out_b, out_n)
    axis = 0 if abs(face_axis[0]) != 1.0 else 1
    d = (rot_a[0, axis] * (out_a[0] - org_a[0]) + rot_a[1, axis] * (out_a[1] - org_a[1])
         + rot_a[2, axis] * (out_a[2] - org_a[2]))
    return gap, abs(d) < half[axis] * (1 - 1e-9)




@njit(cache=True)
def _turned(normal, cand_normal):
    """Whether a contact's ``normal`` (3,) turned by more than 60 degrees from the candidate's
    (the bodies passed through each other in a trial step)."""
    return normal[0] * cand_normal[0] + normal[1] * cand_normal[1] + normal[2] * cand_normal[2] < 0.5


@njit(cache=True)
def _smooth_at(kind, dims, rot, org, point):
    """``contact._smooth_at`` of a primitive (``kind``, ``dims``; pose ``rot``, ``org``) at its
    surface ``point`` (3,): a cylinder on its side only (not on an end face or its rim)."""
    if kind != CYLINDER:
        return True
    height = rot[0, 2] * (point[0] - org[0]) + rot[1, 2] * (point[1] - org[1]) + rot[2, 2] * (point[2] - org[2])
    return abs(height) < dims[1] * (1.0 - 1e-9)




@njit(cache=True)
def smooth_on_face(kind, radius, length, rot_a, org_a, rot_b, org_b, half, normal, side, out_a, out_b, out_n):
    """``contact._smooth_on_face``'s arithmetic: the contact of a smooth solid a (``kind``
    SPHERE, CAPSULE or CYLINDER, of ``radius`` and ``length`` m, pose ``rot_a``, ``org_a``)
    with the face of box b (``rot_b``, ``org_b``, half sizes ``half``) that faces it, from the
    contact's ``normal`` (3,) at detection; ``side`` 0, or -1 / +1 an end of a line contact
    along a's axis. Writes a's point, b's point and the normal (from a to b) to ``out_a``,
    ``out_b``, ``out_n`` (3,) and returns ``(found, gap)``: ``found`` False where there is
    no such contact (a's point projects off the face: an edge of the box is nearest)."""
    local = np.empty(3)
    for k in range(3):
        local[k] = rot_b[0, k] * normal[0] + rot_b[1, k] * normal[1] + rot_b[2, k] * normal[2]
    i = 0
    for k in range(1, 3):  # the first of the largest
        if abs(local[k]) > abs(local[i]):
            i = k
    if abs(local[i]) < 0.9:
        return False, 0.0
    flip = -1.0 if local[i] > 0.0 else 1.0
    f0, f1, f2 = flip * rot_b[0, i], flip * rot_b[1, i], flip * rot_b[2, i]  # the face's outward normal
    d0, d1, d2 = -f0, -f1, -f2  # a's support direction: towards the box
    a0, a1, a2 = rot_a[0, 2], rot_a[1, 2], rot_a[2, 2]
    c0, c1, c2 = org_a[0], org_a[1], org_a[2]
    o0, o1, o2 = org_b[0], org_b[1], org_b[2]
    along = a0 * d0 + a1 * d1 + a2 * d2
    if kind == SPHERE:
        c0, c1, c2 = c0 + radius * d0, c1 + radius * d1, c2 + radius * d2
    else:
        if side == 0 and abs(along) > 1e-12:  # an end (a cylinder's rim, a capsule's end sphere) is nearest
            e = 0.5 * length * math.copysign(1.0, along)
            c0, c1, c2 = c0 + e * a0, c1 + e * a1, c2 + e * a2
        if kind == CYLINDER:
            r0, r1, r2 = d0 - along * a0, d1 - along * a1, d2 - along * a2
        else:
            r0, r1, r2 = d0, d1, d2
        size = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if size > 1e-12:
            c0, c1, c2 = c0 + radius * r0 / size, c1 + radius * r1 / size, c2 + radius * r2 / size
        if side != 0:  # the line contact's end: the support line where it leaves the face on that side
            lo, hi = -0.5 * length, 0.5 * length
            for k in range(3):
                if k == i:
                    continue
                u0, u1, u2 = rot_b[0, k], rot_b[1, k], rot_b[2, k]
                rel0 = u0 * (c0 - o0) + u1 * (c1 - o1) + u2 * (c2 - o2)
                ax = u0 * a0 + u1 * a1 + u2 * a2
                if abs(ax) > 1e-12:
                    s0, s1 = (-half[k] - rel0) / ax, (half[k] - rel0) / ax
                    lo, hi = max(lo, min(s0, s1)), min(hi, max(s0, s1))
                elif abs(rel0) > half[k]:
                    return False, 0.0
            if lo > hi:
                return False, 0.0
            t = hi if side > 0 else lo
            c0, c1, c2 = c0 + t * a0, c1 + t * a1, c2 + t * a2
    for k in range(3):
        if k != i and abs(rot_b[0, k] * (c0 - o0) + rot_b[1, k] * (c1 - o1) + rot_b[2, k] * (c2 - o2)) > \
                half[k] * (1.0 + 1e-9):
            return False, 0.0
    gap = f0 * (c0 - o0) + f1 * (c1 - o1) + f2 * (c2 - o2) - half[i]
    out_a[0], out_a[1], out_a[2] = c0, c1, c2
    out_b[0], out_b[1], out_b[2] = c0 - gap * f0, c1 - gap * f1, c2 - gap * f2
    out_n[0], out_n[1], out_n[2] = d0, d1, d2
    return True, gap




@njit(cache=True)
def joint_pieces(element_bases, element_tips, twists, elements, half_lengths, poses, chords):
    """The boxes of a finger's joint pieces at a state (``contact.body_geometry``): for the
    rod element ``elements[i]`` (of bases and tips ``element_bases``, ``element_tips`` (E, 4,
    4) and strains ``twists`` (E, 6)), ``poses[i]`` (4, 4) is its cross-section at the
    abscissa ``half_lengths[i]`` (m, half its length) moved to the middle of its chord, and
    ``chords[i]`` that chord's length (m), from its base to its tip (palm frame)."""
    sv = np.empty(24)
    for i in range(elements.shape[0]):
        e = elements[i]
        section_into(element_bases[e], twists[e], half_lengths[i], poses[i], sv)
        d0 = element_tips[e, 0, 3] - element_bases[e, 0, 3]
        d1 = element_tips[e, 1, 3] - element_bases[e, 1, 3]
        d2 = element_tips[e, 2, 3] - element_bases[e, 2, 3]
        chords[i] = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
        for k in range(3):
            poses[i, k, 3] = 0.5 * (element_bases[e, k, 3] + element_tips[e, k, 3])


@njit(cache=True)
def link_boxes(element_tips, elements, offsets, half_lengths, poses):
    """The boxes of a finger's phalanges at a state (``contact.body_geometry``): ``poses[i]``
    (4, 4) is the pose of the phalanx's frame (``offsets[i]`` (4, 4) on the tip of element
    ``elements[i]``, of tips ``element_tips`` (E, 4, 4)) moved along its x by
    ``half_lengths[i]`` (m, half its length): its box's centre (palm frame)."""
    for i in range(elements.shape[0]):
        mul44(element_tips[elements[i]], offsets[i], poses[i])
        for k in range(3):
            poses[i, k, 3] = poses[i, k, 0] * half_lengths[i] + poses[i, k, 3]


@njit(cache=True)
def roll_geometry(kind, dims, rot_b, org_b, point_b, rot_a, org_a, half_a, point_a, normal, t):
    """The rolling geometry of a contact on a face of box a (half sizes ``half_a`` (3,), pose
    ``rot_a`` (3, 3), ``org_a`` (3,)) at its point ``point_a`` (3,) against primitive b
    (``kind``, ``dims``, ``rot_b``, ``org_b``; -1 for another shape) at ``point_b`` (3,), of
    unit ``normal`` (3,) from a: ``contact._roll`` compiled. Returns ``(rho, state)``: b's
    radius of curvature ``rho`` (m) along the face's unit tangent ``t = z_a x n`` (written to
    ``t`` (3,)) and ``state`` 0 (b flat there: no radius), 1 (``n`` along a's z: no tangent),
    2 (rolling) or 3 (a's point on an edge of its face across ``t``). Palm frame, m."""
    z0, z1, z2 = rot_a[0, 2], rot_a[1, 2], rot_a[2, 2]
    n0, n1, n2 = normal[0], normal[1], normal[2]
    t0, t1, t2 = z1 * n2 - z2 * n1, z2 * n0 - z0 * n2, z0 * n1 - z1 * n0
    size = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    # b's radius along t (contact._radius_along); -1: none (flat, or not known)
    rho = -1.0
    if size >= 1e-12:
        if kind == SPHERE:
            rho = dims[0]
        elif kind == CYLINDER or kind == CAPSULE:
            u0, u1, u2 = t0 / size, t1 / size, t2 / size
            a0, a1, a2 = rot_b[0, 2], rot_b[1, 2], rot_b[2, 2]
            height = a0 * (point_b[0] - org_b[0]) + a1 * (point_b[1] - org_b[1]) + a2 * (point_b[2] - org_b[2])
            if kind == CYLINDER and abs(height) >= dims[1] * (1 - 1e-9):
                rho = -1.0  # on a flat end
            elif kind == CAPSULE and abs(height) > dims[1]:
                rho = dims[0]  # on a spherical cap
            else:
                along = u0 * a0 + u1 * a1 + u2 * a2
                across = 1.0 - along ** 2
                rho = dims[0] / across if across > 1e-9 else -1.0
        elif kind == BOX:  # on an edge or a corner: a sharp one (radius 0); on a face: flat
            on = 0
            for i in range(3):
                local = abs(rot_b[0, i] * (point_b[0] - org_b[0]) + rot_b[1, i] * (point_b[1] - org_b[1])
                            + rot_b[2, i] * (point_b[2] - org_b[2]))
                on += local >= dims[i] * (1 - 1e-6)
            rho = 0.0 if on >= 2 else -1.0
    if rho < 0.0:
        return 0.0, 0
    if size < 1e-9:
        return rho, 1
    t[0], t[1], t[2] = t0 / size, t1 / size, t2 / size
    d0, d1, d2 = point_a[0] - org_a[0], point_a[1] - org_a[1], point_a[2] - org_a[2]
    best, top = 0, -1.0  # a's axis most along t (the first of equal ones)
    for k in range(3):
        along = abs(rot_a[0, k] * t[0] + rot_a[1, k] * t[1] + rot_a[2, k] * t[2])
        if along > top:
            best, top = k, along
    local = rot_a[0, best] * d0 + rot_a[1, best] * d1 + rot_a[2, best] * d2
    return rho, 3 if abs(local) >= half_a[best] * (1 - 1e-9) else 2
