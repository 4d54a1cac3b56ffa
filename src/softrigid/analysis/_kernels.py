"""Compiled (numba) kernels of the contact solver.

:func:`gauss_solve` is :func:`softrigid.mechanics.driver.gauss_solve` compiled, and
:func:`drive` is :func:`softrigid.mechanics.driver.drive` (interpreted: it calls the contact
problem's Python evaluator) with its scaled norm compiled (0.09 ms a call interpreted, on
~100 unknowns, twice a closing step). The Newton
systems of a grasp (~100 unknowns) are solved on one thread. LAPACK through numpy costs
about as much per call at this size when it runs on one thread, but OpenBLAS's threads
make each call wait for a free core on a loaded machine (17 ms instead of 0.1 ms per solve
measured on 2 shared cores), and their summation order depends on the thread count.

:func:`polish_line` is the loop of :func:`softrigid.analysis.contact._polish` (Newton steps
with central-difference slope and curvature on the point gap along the face), with the
point gaps of :func:`softrigid.geometry._points.point_gap`: the same numbers, without a
Python call per gap. ``tests/test_contact.py`` checks that both give the same point.
:func:`box_contact` is one contact of a box (a phalanx, a joint piece) and a primitive:
that polish, the point gap and :func:`face_normal` in one call (``contact._contact``).
:func:`point_jacobian` is a point's velocity Jacobian from a spatial one.
:func:`finger_contact`, :func:`finger_free_contact` and :func:`solid_face_contact` are one
contact's rows in a contact problem's residual and Jacobian (a phalanx on a fixed solid, a
phalanx on a smooth free solid, a smooth free solid on a fixed solid's face: an object on
the palm), each in one call; :func:`finger_face_contact` is the end of a phalanx's line
contact on a smooth solid, fixed or free, from its measure to its rows in one call, and
:func:`solid_on_face_contact` an object on the palm (its measure :func:`smooth_on_face`).
:func:`sphere_bounds` and :func:`separations` are the culling of contact detection
(``ContactProblem.detect``) over all its pairs in one call each, :func:`joint_pieces` and
:func:`link_boxes` the boxes of a finger's joint pieces and phalanges at a state in one call each.
``tests/test_contact_kernels.py`` checks them against the numpy steps they replace.
"""

from __future__ import annotations

import math
from types import FunctionType

import numpy as np
from numba import njit

from ..geometry._points import BOX, CAPSULE, CYLINDER, SPHERE, point_gap, separation
from ..mechanics import driver
from ..mechanics.compiled import (_evaluate as _finger_loads, _forward_into, _mul44, _point_velocity, _section_into,
                                  _tendon_length, _to_elements, statics_member)

gauss_solve = njit(cache=True)(driver.gauss_solve)
scaled_norm = njit(cache=True)(driver.scaled_norm)
drive = FunctionType(driver.drive.__code__, dict(vars(driver), scaled_norm=scaled_norm), "drive")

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
    :mod:`softrigid.geometry._points`), from a start ``point`` (3,) on a's face and the
    pair's unit ``normal`` (3,) from a to b: :func:`polish_line` along that face across
    the direction ``z x normal`` (``iterations`` Newton steps; none where ``normal`` is
    along a's z), the probe ball's gap there, and :func:`face_normal` of b's normal.

    Writes a's point ``out_a`` (3,), b's closest point ``out_b`` (3,) and the contact's
    normal ``out_n`` (3,), world frame, m. :func:`softrigid.analysis.contact._contact` of a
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
def point_jacobian(spatial, point, out):
    """The (3, k) Jacobian ``out`` of the velocity of the point ``point`` (3,, m) moving with
    a frame of spatial Jacobian ``spatial`` (6, k; angular rows first, then linear): ``v +
    w x p`` of every column (:meth:`softrigid.mechanics.kinematics.KinematicState.point_jacobian`)."""
    for j in range(spatial.shape[1]):
        _point_velocity(spatial, j, point, out[:, j])


@njit(cache=True)
def _along(v, jac, j):
    """``v . jac[:, j]`` for a (3,) vector and a (3, k) Jacobian."""
    return v[0] * jac[0, j] + v[1] * jac[1, j] + v[2] * jac[2, j]


@njit(cache=True)
def contact_rows(row, gap, lam, slip, normal, tangents, rho, compliance, friction, ja, start_a, jb, start_b,
                 mja, mstart_a, mjb, mstart_b, r, a):
    """Alart-Curnier's rows ``row``, ``row + 1``, ``row + 2`` of one contact (the normal and the
    two friction equations of :meth:`softrigid.analysis.contact.ContactProblem._evaluate`)
    into the residual ``r`` (N,) and its Jacobian ``a`` (N, N), whose rows are zero before.

    ``gap`` m, ``lam`` (3,) the multipliers (N: normal, two tangents), ``slip`` (2,) m along
    ``tangents`` (2, 3), ``normal`` (3,); ``rho`` N/m, ``compliance`` m/N, ``friction`` the
    Coulomb coefficient. The gap's derivative is ``normal . (v_b - v_a)`` at the witness
    points: ``ja`` (3, ka), ``jb`` (3, kb) their velocity Jacobians on the columns from
    ``start_a``, ``start_b``; the slip's is ``tangents (v_b - v_a)`` at the tracked material
    points: ``mja``, ``mjb`` on the columns from ``mstart_a``, ``mstart_b``.
    """
    lam_n = lam[0]
    if lam_n - rho * (gap + compliance * lam_n) > 0.0:  # closed: rho (g + c lambda_n) = 0
        r[row] = rho * (gap + compliance * lam_n)
        for j in range(jb.shape[1]):
            a[row, start_b + j] += rho * _along(normal, jb, j)
        for j in range(ja.shape[1]):
            a[row, start_a + j] -= rho * _along(normal, ja, j)
        a[row, row] += rho * compliance
    else:  # open: lambda_n = 0
        r[row] = lam_n
        a[row, row] = 1.0
    z0 = lam[1] - rho * (slip[0] + compliance * lam[1])
    z1 = lam[2] - rho * (slip[1] + compliance * lam[2])
    bound = friction * max(lam_n, 0.0)
    nz = np.sqrt(z0 * z0 + z1 * z1)
    t0, t1 = tangents[0], tangents[1]
    if bound <= 0.0:  # no normal force or no friction: lambda_t = 0
        r[row + 1] = lam[1]
        r[row + 2] = lam[2]
        a[row + 1, row + 1] = 1.0
        a[row + 2, row + 2] = 1.0
    elif nz <= bound:  # stick: rho (s + c lambda_t) = 0
        r[row + 1] = rho * (slip[0] + compliance * lam[1])
        r[row + 2] = rho * (slip[1] + compliance * lam[2])
        for j in range(mjb.shape[1]):
            a[row + 1, mstart_b + j] += rho * _along(t0, mjb, j)
            a[row + 2, mstart_b + j] += rho * _along(t1, mjb, j)
        for j in range(mja.shape[1]):
            a[row + 1, mstart_a + j] -= rho * _along(t0, mja, j)
            a[row + 2, mstart_a + j] -= rho * _along(t1, mja, j)
        a[row + 1, row + 1] += rho * compliance
        a[row + 2, row + 2] += rho * compliance
    else:  # slip: lambda_t = bound z / |z|, d lambda_t = bound (I - e e^T) / |z| dz
        e0, e1 = z0 / nz, z1 / nz
        r[row + 1] = lam[1] - bound * e0
        r[row + 2] = lam[2] - bound * e1
        p00, p01, p11 = (1.0 - e0 * e0) / nz, (0.0 - e0 * e1) / nz, (1.0 - e1 * e1) / nz
        # dz = d lambda_t - rho (d slip + c d lambda_t): d slip on the material points' columns
        for j in range(mjb.shape[1]):
            d0, d1 = -rho * _along(t0, mjb, j), -rho * _along(t1, mjb, j)
            a[row + 1, mstart_b + j] -= bound * (p00 * d0 + p01 * d1)
            a[row + 2, mstart_b + j] -= bound * (p01 * d0 + p11 * d1)
        for j in range(mja.shape[1]):
            d0, d1 = rho * _along(t0, mja, j), rho * _along(t1, mja, j)
            a[row + 1, mstart_a + j] -= bound * (p00 * d0 + p01 * d1)
            a[row + 2, mstart_a + j] -= bound * (p01 * d0 + p11 * d1)
        own = 1.0 - rho * compliance  # d z / d lambda_t = (1 - rho c) I
        a[row + 1, row + 1] += 1.0 - bound * p00 * own
        a[row + 1, row + 2] -= bound * p01 * own
        a[row + 2, row + 1] -= bound * p01 * own
        a[row + 2, row + 2] += 1.0 - bound * p11 * own
        if lam_n > 0.0:
            a[row + 1, row] -= friction * e0
            a[row + 2, row] -= friction * e1


@njit(cache=True)
def turning_normal_rows(n, force_b, ja, start_a, jb, start_b, w, wstart, a):
    """The contact normal ``n`` (3,) is a face normal of a body of angular velocity
    Jacobian ``w`` (3, kw) (columns from ``wstart``): it turns with it (``dn = w x n``), and
    the normal force ``lambda_n n`` (``lambda_n = force_b . n``, N) on both bodies with it:
    ``a[a's columns, w's] += ja^T (lambda_n [n]x) w``, minus that with ``jb`` for b (see
    :meth:`softrigid.analysis.contact.ContactProblem._turning_normal`)."""
    if w.shape[1] == 0:
        return
    lam_n = force_b[0] * n[0] + force_b[1] * n[1] + force_b[2] * n[2]
    s = np.empty((3, 3))  # lambda_n [n]x
    s[0, 0], s[0, 1], s[0, 2] = 0.0, -n[2] * lam_n, n[1] * lam_n
    s[1, 0], s[1, 1], s[1, 2] = n[2] * lam_n, 0.0, -n[0] * lam_n
    s[2, 0], s[2, 1], s[2, 2] = -n[1] * lam_n, n[0] * lam_n, 0.0
    _add_triple(ja, start_a, s, w, wstart, 1.0, a)
    _add_triple(jb, start_b, s, w, wstart, -1.0, a)


@njit(cache=True)
def _add_triple(j, start, s, w, wstart, sign, a):
    """``a[start + i, wstart + k] += sign (j^T s w)[i, k]`` for ``j`` (3, kj), ``s`` (3, 3), ``w`` (3, kw)."""
    for i in range(j.shape[1]):
        p0 = j[0, i] * s[0, 0] + j[1, i] * s[1, 0] + j[2, i] * s[2, 0]
        p1 = j[0, i] * s[0, 1] + j[1, i] * s[1, 1] + j[2, i] * s[2, 1]
        p2 = j[0, i] * s[0, 2] + j[1, i] * s[1, 2] + j[2, i] * s[2, 2]
        for k in range(w.shape[1]):
            a[start + i, wstart + k] += sign * (p0 * w[0, k] + p1 * w[1, k] + p2 * w[2, k])


@njit(cache=True)
def rolling_rows(rho, t, n, force_b, ja, start_a, jb, start_b, wa, wstart_a, wb, wstart_b, a):
    """The contact point slides on a flat face of body a as a rolls on a curved b (radius
    ``rho`` m along the face's unit tangent ``t`` (3,), normal ``n`` (3,)):
    ``ds = t.(v_b - v_a) + rho (n x t).(w_b - w_a)``, and the forces (``force_b`` (3,) N on
    b, its opposite on a) act at a moving point: their moments change by ``ds (t x F)``;
    the normal is a's face normal and turns with a (:func:`turning_normal_rows`). Adds
    these terms of :meth:`softrigid.analysis.contact.ContactProblem._rolling` to ``a``
    (N, N). ``ja``, ``jb`` (3, k): the contact points' velocity Jacobians on the columns from
    ``start_a``, ``start_b``; ``wa``, ``wb`` the bodies' angular velocity Jacobians."""
    ds = np.zeros(a.shape[1])
    nt0, nt1, nt2 = n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]
    for j in range(jb.shape[1]):
        ds[start_b + j] += t[0] * jb[0, j] + t[1] * jb[1, j] + t[2] * jb[2, j]
    for j in range(ja.shape[1]):
        ds[start_a + j] -= t[0] * ja[0, j] + t[1] * ja[1, j] + t[2] * ja[2, j]
    for j in range(wb.shape[1]):
        ds[wstart_b + j] += rho * (nt0 * wb[0, j] + nt1 * wb[1, j] + nt2 * wb[2, j])
    for j in range(wa.shape[1]):
        ds[wstart_a + j] -= rho * (nt0 * wa[0, j] + nt1 * wa[1, j] + nt2 * wa[2, j])
    _moment_rows(-1.0, t, force_b, wa, wstart_a, ds, a)
    if rho != 0.0:  # else a corner of b: the force stays at that point of b (its Jacobian has it)
        _moment_rows(1.0, t, force_b, wb, wstart_b, ds, a)
    turning_normal_rows(n, force_b, ja, start_a, jb, start_b, wa, wstart_a, a)


@njit(cache=True)
def _moment_rows(sign, t, force_b, w, wstart, ds, a):
    """``a[w's columns] += outer(w^T (t x sign force_b), ds)``: the change of the moment of
    the force on a body (``sign``: -1 a, +1 b) as its point moves by ``ds``."""
    f0, f1, f2 = sign * force_b[0], sign * force_b[1], sign * force_b[2]
    m0, m1, m2 = t[1] * f2 - t[2] * f1, t[2] * f0 - t[0] * f2, t[0] * f1 - t[1] * f0
    for i in range(w.shape[1]):
        arm = w[0, i] * m0 + w[1, i] * m1 + w[2, i] * m2
        for j in range(ds.shape[0]):
            if ds[j] != 0.0:
                a[wstart + i, j] += arm * ds[j]


@njit(cache=True)
def sphere_bounds(pairs, ends, centres, radii, kinds, dims, rots, origins, limit, keep):
    """Culling of body pairs by their bounding spheres against primitive solids: for each
    pair ``pairs[k]`` (an index into ``ends`` (P, 2), the two bodies' indices), ``keep[k]``
    is False where the distance of one body's sphere centre (``centres`` (B, 3), m) to the
    other body, a primitive solid (``kinds`` (B,) its kind, -1 for any other body; ``dims``
    (B, 3), ``rots`` (B, 3, 3), ``origins`` (B, 3): see :mod:`softrigid.geometry._points`),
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
    """:func:`softrigid.geometry._points.separation` (a lower bound of the gap, m) of the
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
    point (``_LazyGeometry._measure``)."""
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
def _slip(tangents, ma, mb, start_a, start_b):
    """The slip (2,) m along ``tangents`` (2, 3) of the tracked material points ``ma``, ``mb``
    (3,) over the step, from ``start_a``, ``start_b`` (3,): ``T ((mb - ma) - (start_b - start_a))``."""
    slip = np.empty(2)
    for m in range(2):
        slip[m] = (tangents[m, 0] * ((mb[0] - ma[0]) - (start_b[0] - start_a[0]))
                   + tangents[m, 1] * ((mb[1] - ma[1]) - (start_b[1] - start_a[1]))
                   + tangents[m, 2] * ((mb[2] - ma[2]) - (start_b[2] - start_a[2])))
    return slip


@njit(cache=True)
def _finger_side(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, normal, tangents, mult,
                 load_point, load_force, a):
    """The finger's side of :func:`finger_contact` and :func:`finger_free_contact`: a's
    point Jacobians at its witness point and at its tracked material point (3, k), the
    force on b (3,), N, the slip over the step (2,), m, the dead load on a's finger
    (written to ``load_point``, ``load_force``) and a's rows of the contact force."""
    k = spatial.shape[1]
    ja = np.empty((3, k))
    mja = np.empty((3, k))
    point_jacobian(spatial, point_a, ja)
    ma = np.empty(3)
    for i in range(3):
        ma[i] = tip[i, 0] * local_a[0] + tip[i, 1] * local_a[1] + tip[i, 2] * local_a[2] + tip[i, 3]
    point_jacobian(spatial, ma, mja)
    force_b = np.empty(3)
    for i in range(3):
        force_b[i] = normal[i] * mult[0] + tangents[0, i] * mult[1] + tangents[1, i] * mult[2]
    slip = _slip(tangents, ma, mb, start_a, start_b)
    d0, d1, d2 = point_a[0] - tip[0, 3], point_a[1] - tip[1, 3], point_a[2] - tip[2, 3]
    for i in range(3):
        load_point[i] = tip[0, i] * d0 + tip[1, i] * d1 + tip[2, i] * d2
        load_force[i] = -force_b[i]
    for j in range(k):  # a's rows: -ja^T [n t1 t2]
        a[start + j, row] -= _along(normal, ja, j)
        a[start + j, row + 1] -= _along(tangents[0], ja, j)
        a[start + j, row + 2] -= _along(tangents[1], ja, j)
    return ja, mja, force_b, slip


@njit(cache=True)
def _free_solid_side(sign, row, u, origin, axis, point, mpoint, normal, tangents, force_b, r, a):
    """A free solid's side of a contact (:func:`finger_free_contact`: the solid is b,
    ``sign`` +1; :func:`solid_face_contact`: it is a, -1), smooth at the contact, its four
    unknowns from column ``u`` (three translations, m, and a turn about the plane normal
    ``axis`` (3,), rad, about its origin ``origin`` (3,)): its point Jacobians (3, 4)
    ``[I, axis x (p - origin)]`` at its witness point ``point`` and its tracked material
    point ``mpoint`` and its angular one (``axis`` on the turn); adds its rows of the contact
    force (``sign force_b``, N, and its moment about ``axis``) and the moment's change as its
    arm turns with it and as the point follows the other body across the normal (a smooth
    surface has no material point there): ``- m . J``, with ``m = sign (force_b x axis)``
    less its normal part, returned for the other body's columns (``+ m . J_other``)."""
    j = np.zeros((3, 4))
    mj = np.zeros((3, 4))
    w = np.zeros((3, 4))
    arm = np.empty(3)
    marm = np.empty(3)
    for i in range(3):
        j[i, i] = 1.0
        mj[i, i] = 1.0
        w[i, 3] = axis[i]
        arm[i] = point[i] - origin[i]
        marm[i] = mpoint[i] - origin[i]
    j[0, 3], j[1, 3], j[2, 3] = (axis[1] * arm[2] - axis[2] * arm[1], axis[2] * arm[0] - axis[0] * arm[2],
                                 axis[0] * arm[1] - axis[1] * arm[0])
    mj[0, 3], mj[1, 3], mj[2, 3] = (axis[1] * marm[2] - axis[2] * marm[1], axis[2] * marm[0] - axis[0] * marm[2],
                                    axis[0] * marm[1] - axis[1] * marm[0])
    for k in range(4):  # its rows: sign j^T force_b and sign j^T [n t1 t2]
        r[u + k] += sign * _along(force_b, j, k)
        a[u + k, row] += sign * _along(normal, j, k)
        a[u + k, row + 1] += sign * _along(tangents[0], j, k)
        a[u + k, row + 2] += sign * _along(tangents[1], j, k)
    # the arm turns with the solid: sign axis . ((axis x arm) x F)
    c0, c1, c2 = j[0, 3], j[1, 3], j[2, 3]
    a[u + 3, u + 3] += sign * (axis[0] * (c1 * force_b[2] - c2 * force_b[1])
                               + axis[1] * (c2 * force_b[0] - c0 * force_b[2])
                               + axis[2] * (c0 * force_b[1] - c1 * force_b[0]))
    # but the point follows the other body across the normal
    m = np.empty(3)
    m[0] = sign * (force_b[1] * axis[2] - force_b[2] * axis[1])
    m[1] = sign * (force_b[2] * axis[0] - force_b[0] * axis[2])
    m[2] = sign * (force_b[0] * axis[1] - force_b[1] * axis[0])
    along = m[0] * normal[0] + m[1] * normal[1] + m[2] * normal[2]
    for i in range(3):
        m[i] -= along * normal[i]
    for k in range(4):
        a[u + 3, u + k] -= _along(m, j, k)
    return j, mj, w, m


@njit(cache=True)
def finger_contact(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, gap, normal, tangents, mult,
                   lam, rolling, rho_b, t, rho, compliance, friction, load_point, load_force, r, a):
    """One contact's terms in the residual ``r`` (N,) and Jacobian ``a`` (N, N) of a
    contact problem (:meth:`softrigid.analysis.contact.ContactProblem._evaluate`) where
    body a is a finger's (columns of ``x`` from ``start``: its element's spatial Jacobian
    ``spatial`` (6, k), tip pose ``tip`` (4, 4)) and b a fixed solid (no columns).

    ``local_a`` (3,) a's tracked material point in its tip frame, ``start_a``, ``start_b``
    (3,) both at the start of the step, ``mb`` (3,) b's (fixed); ``point_a`` (3,) a's
    witness point, ``gap`` (m) and ``normal`` (3,) of the contact, ``tangents`` (2, 3);
    ``mult`` (3,) its multipliers (N; the force ``force_b = [n t1 t2] mult`` on b) and
    ``lam`` (3,) those its complementarity rows read (:func:`contact_rows`); palm frame, m.
    ``rolling``: a's face rolls on b's curvature ``rho_b`` (m) along the face's unit tangent
    ``t`` (3,) (:func:`rolling_rows`, b without columns); else none (b flat there, or the
    normal along a's z). ``rho`` N/m, ``compliance`` m/N, ``friction``.

    Writes the dead load on a's finger: ``load_point`` (3,) (the witness point in the tip
    frame, m) and ``load_force`` (3,) (``-force_b``, N). The steps of ``_evaluate`` for such
    a pair (a's rows of the contact force, ``_rolling``, :func:`contact_rows`), in their order."""
    none = np.empty((3, 0))
    ja, mja, force_b, slip = _finger_side(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, normal,
                                          tangents, mult, load_point, load_force, a)
    if rolling:
        rolling_rows(rho_b, t, normal, force_b, ja, start, none, 0, spatial[:3], start, none, 0, a)
    contact_rows(row, gap, lam, slip, normal, tangents, rho, compliance, friction, ja, start, none, 0, mja, start,
                 none, 0, r, a)


@njit(cache=True)
def finger_free_contact(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, point_b, gap, normal,
                        tangents, mult, lam, rolling, rho_b, t, rho, compliance, friction, ub, origin_b, axis,
                        load_point, load_force, r, a):
    """:func:`finger_contact` where b is a free solid, smooth at the contact (a sphere, a
    capsule, a cylinder's side: ``contact._smooth_at``), of four unknowns from column
    ``ub`` (three translations, m, and a turn about the plane normal ``axis`` (3,), rad, about
    its origin ``origin_b`` (3,)): its point ``point_b`` (3,) and tracked material point
    ``mb`` (3,) move with it. Adds b's rows of the contact force (its force and its moment
    about ``axis``), the moment's change as its arm turns with b and as the point follows a
    across the normal (a smooth surface has no material point there), and b's columns of
    the rolling and complementarity rows: the steps of ``_evaluate`` for such a pair, in
    their order. The other arguments are :func:`finger_contact`'s (palm frame, m, N)."""
    k = spatial.shape[1]
    ja, mja, force_b, slip = _finger_side(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, normal,
                                          tangents, mult, load_point, load_force, a)
    jb, mjb, wb, m = _free_solid_side(1.0, row, ub, origin_b, axis, point_b, mb, normal, tangents, force_b, r, a)
    for j in range(k):  # the point follows a across the normal: m . J_a
        a[ub + 3, start + j] += _along(m, ja, j)
    if rolling:
        rolling_rows(rho_b, t, normal, force_b, ja, start, jb, ub, spatial[:3], start, wb, ub, a)
    contact_rows(row, gap, lam, slip, normal, tangents, rho, compliance, friction, ja, start, jb, ub, mja, start,
                 mjb, ub, r, a)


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
def finger_face_contact(kind, dims, rot_b, org_b, rot_a, org_a, half, face_point, face_axis, side, cand_normal,
                        free, row, start, spatial, tip, local_a, start_a, start_b, local_b, tangents, mult, lam, rho,
                        compliance, friction, ub, axis, out_a, out_b, out_n, load_point, load_force, r, a):
    """The steps of ``ContactProblem._evaluate`` for one end (``side`` -1 / +1) of a line
    contact of a finger's box a (``rot_a``, ``org_a``, half sizes ``half``) on a smooth
    primitive b (``kind``, ``dims``, ``rot_b``, ``org_b``: a sphere, a capsule, a cylinder),
    fixed or ``free`` (its unknowns from column ``ub``), in one call: the contact from the
    candidate's face point (:func:`face_contact`, 8 Newton steps, written to ``out_a``,
    ``out_b``, ``out_n``), the normal's check against the candidate's ``cand_normal`` (3,),
    a free b's smoothness there (``contact._smooth_at``), the rolling geometry
    (:func:`roll_geometry`) and the rows (:func:`finger_contact` or
    :func:`finger_free_contact`, whose arguments the others are; ``local_b`` (3,) b's
    tracked material point in its frame).

    Returns ``(status, gap)``: status 0 (the rows written), 1 (the contact measured, its rows
    left to the interpreted steps: a's edge rolling over b, or a free b touched on its flat
    end or along its axis), 2 (the normal turned by more than 60 degrees: the bodies passed
    through each other in a trial step), 3 (a's point rolled off its face: the contact is
    measured otherwise). Nothing is written to ``r`` and ``a`` but
    with status 0. Palm frame, m, N."""
    gap, inside = face_contact(kind, dims, rot_b, org_b, rot_a, org_a, half, face_point, face_axis, side, 8, out_a,
                               out_b, out_n)
    if not inside:
        return 3, gap
    if _turned(out_n, cand_normal):
        return 2, gap
    if free and not _smooth_at(kind, dims, rot_b, org_b, out_b):
        return 1, gap
    t = np.zeros(3)
    rho_b, state = roll_geometry(kind, dims, rot_b, org_b, out_b, rot_a, org_a, half, out_a, out_n, t)
    if state == 3 or (free and state == 0):
        return 1, gap
    if state != 2:
        rho_b = 0.0
        t[:] = 0.0
    mb = np.empty(3)
    for i in range(3):
        mb[i] = rot_b[i, 0] * local_b[0] + rot_b[i, 1] * local_b[1] + rot_b[i, 2] * local_b[2] + org_b[i]
    if free:
        finger_free_contact(row, start, spatial, tip, local_a, start_a, start_b, mb, out_a, out_b, gap, out_n,
                            tangents, mult, lam, state == 2, rho_b, t, rho, compliance, friction, ub, org_b, axis,
                            load_point, load_force, r, a)
    else:
        finger_contact(row, start, spatial, tip, local_a, start_a, start_b, mb, out_a, gap, out_n, tangents, mult,
                       lam, state == 2, rho_b, t, rho, compliance, friction, load_point, load_force, r, a)
    return 0, gap


@njit(cache=True)
def solid_face_contact(row, ua, rot_a, org_a, axis, local_a, start_a, start_b, rot_b, org_b, local_b, point_a, gap,
                       normal, tangents, mult, lam, rolling, rho_a, t, rho, compliance, friction, r, a):
    """One contact's terms in the residual ``r`` (N,) and Jacobian ``a`` (N, N) of a contact
    problem (:meth:`softrigid.analysis.contact.ContactProblem._evaluate`) where body a is a
    free solid, smooth at the contact (a sphere, a capsule, a cylinder's side:
    ``contact._smooth_at``), lying on a flat face of b, a fixed solid (an object on the
    palm): a's four unknowns from column ``ua`` (three translations, m, and a turn about the
    plane normal ``axis`` (3,), rad, about its origin ``org_a`` (3,), rotation ``rot_a``
    (3, 3)); b (pose ``rot_b``, ``org_b``) has no columns.

    ``local_a``, ``local_b`` (3,) the tracked material points in a's and b's frames,
    ``start_a``, ``start_b`` (3,) both at the start of the step; ``point_a`` (3,) a's
    witness point, ``gap`` (m) and ``normal`` (3,, from a to b) of the contact, ``tangents``
    (2, 3); ``mult`` (3,) its multipliers (N; the force ``force_b = [n t1 t2] mult`` on b)
    and ``lam`` (3,) those its complementarity rows read (:func:`contact_rows`); palm frame,
    m. ``rolling``: a rolls on b's face, a's curvature ``rho_a`` (m) along the face's unit
    tangent ``t`` (3,) (:func:`roll_geometry` of the pair seen from b: :func:`rolling_rows`
    with b's face first); else none. ``rho`` N/m, ``compliance`` m/N, ``friction``.

    The steps of ``_evaluate`` for such a pair, in their order: a's rows of the contact
    force (its force and its moment about ``axis``), the moment's change as its arm turns
    with a and as the point stays on b's face across the normal (a smooth surface has no
    material point there), the rolling on b's face, the complementarity rows."""
    none = np.empty((3, 0))
    ma = np.empty(3)
    mb = np.empty(3)
    force_b = np.empty(3)
    for i in range(3):
        ma[i] = rot_a[i, 0] * local_a[0] + rot_a[i, 1] * local_a[1] + rot_a[i, 2] * local_a[2] + org_a[i]
        mb[i] = rot_b[i, 0] * local_b[0] + rot_b[i, 1] * local_b[1] + rot_b[i, 2] * local_b[2] + org_b[i]
        force_b[i] = normal[i] * mult[0] + tangents[0, i] * mult[1] + tangents[1, i] * mult[2]
    slip = _slip(tangents, ma, mb, start_a, start_b)
    # b is fixed: the point's move across the normal adds nothing
    ja, mja, wa, _ = _free_solid_side(-1.0, row, ua, org_a, axis, point_a, ma, normal, tangents, force_b, r, a)
    if rolling:  # seen from b's face: its normal -n, the force on a -force_b
        n_b = np.empty(3)
        force_a = np.empty(3)
        for i in range(3):
            n_b[i] = -normal[i]
            force_a[i] = -force_b[i]
        rolling_rows(rho_a, t, n_b, force_a, none, 0, ja, ua, none, 0, wa, ua, a)
    contact_rows(row, gap, lam, slip, normal, tangents, rho, compliance, friction, ja, ua, none, 0, mja, ua, none, 0,
                 r, a)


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
def solid_on_face_contact(kind, dims, radius, length, rot_a, org_a, rot_b, org_b, half_b, cand_normal, row, ua, axis,
                          local_a, start_a, start_b, local_b, tangents, mult, lam, rho, compliance, friction, out_a,
                          out_b, out_n, r, a):
    """The steps of ``ContactProblem._evaluate`` for a free smooth solid a (``kind``,
    ``dims`` as ``primitive``'s, ``radius``, ``length``) on the face of a fixed box b (an
    object on the palm; the candidate's side 0) in one call: its contact
    (:func:`smooth_on_face`, written to ``out_a``, ``out_b``, ``out_n``), the normal's check
    against the candidate's ``cand_normal`` (3,), a's smoothness there (a cylinder's side),
    the rolling geometry seen from b's face (:func:`roll_geometry`) and the rows
    (:func:`solid_face_contact`, whose arguments the others are). Returns ``(status, gap)``:
    status 0 (the rows written), 1 (the contact measured, its rows left to the interpreted
    steps: a cylinder's rim on the face, or the face's edge under a), 2 (the normal turned by
    more than 60 degrees), 3 (not on the face: the contact is measured otherwise). Nothing is
    written to ``r`` and ``a`` but with status 0. Palm frame, m, N."""
    found, gap = smooth_on_face(kind, radius, length, rot_a, org_a, rot_b, org_b, half_b, cand_normal, 0, out_a,
                                out_b, out_n)
    if not found:
        return 3, gap
    if _turned(out_n, cand_normal):
        return 2, gap
    if not _smooth_at(kind, dims, rot_a, org_a, out_a):
        return 1, gap
    t = np.zeros(3)
    seen = np.empty(3)  # the normal seen from b's face
    for k in range(3):
        seen[k] = -out_n[k]
    rho_a, state = roll_geometry(kind, dims, rot_a, org_a, out_a, rot_b, org_b, half_b, out_b, seen, t)
    if state == 3:
        return 1, gap
    if state != 2:
        rho_a = 0.0
        t[:] = 0.0
    solid_face_contact(row, ua, rot_a, org_a, axis, local_a, start_a, start_b, rot_b, org_b, local_b, out_a, gap,
                       out_n, tangents, mult, lam, state == 2, rho_a, t, rho, compliance, friction, r, a)
    return 0, gap


@njit(cache=True)
def joint_pieces(element_bases, element_tips, twists, elements, half_lengths, poses, chords):
    """The boxes of a finger's joint pieces at a state (``contact._body_geometry``): for the
    rod element ``elements[i]`` (of bases and tips ``element_bases``, ``element_tips`` (E, 4,
    4) and strains ``twists`` (E, 6)), ``poses[i]`` (4, 4) is its cross-section at the
    abscissa ``half_lengths[i]`` (m, half its length) moved to the middle of its chord, and
    ``chords[i]`` that chord's length (m), from its base to its tip (palm frame)."""
    sv = np.empty(24)
    for i in range(elements.shape[0]):
        e = elements[i]
        _section_into(element_bases[e], twists[e], half_lengths[i], poses[i], sv)
        d0 = element_tips[e, 0, 3] - element_bases[e, 0, 3]
        d1 = element_tips[e, 1, 3] - element_bases[e, 1, 3]
        d2 = element_tips[e, 2, 3] - element_bases[e, 2, 3]
        chords[i] = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
        for k in range(3):
            poses[i, k, 3] = 0.5 * (element_bases[e, k, 3] + element_tips[e, k, 3])


@njit(cache=True)
def link_boxes(element_tips, elements, offsets, half_lengths, poses):
    """The boxes of a finger's phalanges at a state (``contact._body_geometry``): ``poses[i]``
    (4, 4) is the pose of the phalanx's frame (``offsets[i]`` (4, 4) on the tip of element
    ``elements[i]``, of tips ``element_tips`` (E, 4, 4)) moved along its x by
    ``half_lengths[i]`` (m, half its length): its box's centre (palm frame)."""
    for i in range(elements.shape[0]):
        _mul44(element_tips[elements[i]], offsets[i], poses[i])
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


FACE_END, ON_FACE = 0, 1  # the kinds of contact evaluate_common takes


@njit(cache=True)
def _contact_out(gap, point_a, point_b, normal, out):
    out[0] = gap
    for i in range(3):
        out[1 + i], out[4 + i], out[7 + i] = point_a[i], point_b[i], normal[i]


@njit(cache=True)
def evaluate_common(x, lam, n_q, q_starts, layouts, reductions, stiffnesses, rest_qs, tensions, gravity, solid_rots,
                    solid_origins, free_index, axis, masses, coms, turn_stiffness, external, moments, pull_solid,
                    pull_dir, pull_disp, pull_index, start_coms, kinds, fingers, elements, offsets, lengths, halves,
                    solid_a, solid_b, prim_kinds, prim_dims, prim_radii, prim_lengths, face_points, face_axes, sides,
                    normals, local_a, start_a, start_b, local_b, tangents, probed, rho, compliance, friction,
                    tension_index, rest_lengths, travel, out_qe, out_twists, out_bases, out_tips, out_cols,
                    out_contacts, r, a):
    """``ContactProblem._evaluate`` in one call where every candidate is one of the two kinds
    the compiled contacts take whole: ``FACE_END``, an end of a phalanx's line contact on a
    smooth solid, fixed or free (:func:`finger_face_contact`), and ``ON_FACE``, a free smooth
    solid on a fixed box's face (:func:`solid_on_face_contact`). The same
    steps in the same order: the fingers' forward kinematics (``compiled._forward_into``) and
    their elements' spatial Jacobians, the solids' poses from their displacements, each
    contact's measure and rows, each finger's statics with the contacts' forces as dead point
    loads (``compiled.statics_member``), each free solid's weight, external load, pull and
    turn. Writes ``r`` (N,) and ``a`` (N, N) (zeroed first).

    Unknowns ``x`` (N,) and load factor ``lam``; fingers (F): ``q_starts`` (F + 1,) their
    first unknowns, ``layouts``, ``reductions`` ((m, n), or (0, 0)), ``stiffnesses`` (n, n),
    ``rest_qs`` (n,) (tuples of F: their chains' arrays), ``tensions`` (F,) N at ``lam``,
    ``gravity`` (3,) m/s^2. Solids (O): their poses at the step's start ``solid_rots`` (O,
    3, 3), ``solid_origins`` (O, 3), ``free_index`` (O,) (the free solid's index among the
    free, -1 fixed), the plane's unit normal ``axis`` (3,), ``masses`` (O,) kg, centres of
    mass ``coms`` (O, 3) in their frames and ``start_coms`` (O, 3) at the start (palm frame),
    ``turn_stiffness`` (O,) (``TURN_DAMPING`` times the radius of a smooth solid, else 0; m),
    ``external`` (O, 3) N and ``moments`` (O,) N*m at ``lam``; the pull on solid
    ``pull_solid`` (-1: none) along ``pull_dir`` (3,) by ``pull_disp`` (m), its force
    ``x[pull_index]``. Candidates (C): ``kinds`` (C,), the finger ``fingers`` (C,) and
    element ``elements`` (C,) of a face end's phalanx, its frame's ``offsets`` (C, 4, 4) on
    the element's tip, ``lengths`` (C,) and half sizes ``halves`` (C, 3) (m); the solids
    ``solid_a``, ``solid_b`` (C,) (-1: a finger's body); the smooth solid's primitive
    ``prim_kinds`` (C,), ``prim_dims`` (C, 3), ``prim_radii``, ``prim_lengths`` (C,) (m),
    and the candidates' own arrays (``face_points``, ``face_axes``, ``sides``, ``normals``,
    ``local_a``, ``start_a``, ``start_b``, ``local_b``: (C, 3) or (C,); ``tangents`` (C, 2,
    3)); ``probed`` (3,) the multipliers of the probe's rows, or empty (C's own).

    Position control (``tension_index`` >= 0, the one tension's unknown, in ``tensions``
    too): each finger's column of the tension, ``-dl_f/dq`` (the tendon's forces at unit
    tension, ``compiled._evaluate`` without gravity or loads), and the travel's row, the sum of the fingers' tendon
    shortenings from their ``rest_lengths`` (F,) less the motor's ``travel`` (m) at ``lam``.

    Also writes the fingers' kinematics, each finger's rows one after the other (its
    ``KinematicState``'s arrays): element variables ``out_qe`` (sum m,), strains
    ``out_twists`` (sum E, 6), element bases and tips ``out_bases``, ``out_tips`` (sum E, 4,
    4), Jacobian columns ``out_cols`` (6, sum m); and each contact ``out_contacts`` (C, 10):
    its gap, a's and b's points and the normal (m; the contact's ``Proximity``).

    Returns 0 (written), 1 (a contact the interpreted steps must do: rolled off its face, or
    on an edge, a rim or a flat end; ``r`` and ``a`` then mean nothing) or 2 (a contact's
    normal turned by more than 60 degrees: the bodies passed through each other)."""
    n_f = q_starts.shape[0] - 1
    n_o = solid_rots.shape[0]
    n_c = kinds.shape[0]
    n_u = 0
    for i in range(n_o):
        if free_index[i] >= 0:
            n_u += 4
    r[:] = 0.0
    a[:] = 0.0
    # the solids' poses
    rots = np.empty((n_o, 3, 3))
    origins = np.empty((n_o, 3))
    for i in range(n_o):
        k = free_index[i]
        if k < 0:
            rots[i] = solid_rots[i]
            origins[i] = solid_origins[i]
            continue
        u0 = n_q + 4 * k
        x0, x1, x2 = axis[0], axis[1], axis[2]
        s, c = math.sin(x[u0 + 3]), 1.0 - math.cos(x[u0 + 3])
        turn = np.array([[1.0 + c * (x0 * x0 - 1.0), c * x0 * x1 - s * x2, c * x0 * x2 + s * x1],
                         [c * x0 * x1 + s * x2, 1.0 + c * (x1 * x1 - 1.0), c * x1 * x2 - s * x0],
                         [c * x0 * x2 - s * x1, c * x1 * x2 + s * x0, 1.0 + c * (x2 * x2 - 1.0)]])
        for p in range(3):
            for q in range(3):
                rots[i, p, q] = turn[p, 0] * solid_rots[i, 0, q] + turn[p, 1] * solid_rots[i, 1, q] + \
                    turn[p, 2] * solid_rots[i, 2, q]
            origins[i, p] = solid_origins[i, p] + x[u0 + p]
    # the fingers' kinematics: element tips and spatial Jacobian columns, one flat layout
    tip_start = np.zeros(n_f + 1, dtype=np.int64)
    col_start = np.zeros(n_f + 1, dtype=np.int64)
    for f in range(n_f):
        tip_start[f + 1] = tip_start[f] + layouts[f].lengths.shape[0]
        col_start[f + 1] = col_start[f] + layouts[f].dof_element.shape[0]
    tips, cols = out_tips, out_cols
    sv = np.empty(400)
    for f in range(n_f):
        m = layouts[f].dof_element.shape[0]
        qe = out_qe[col_start[f]:col_start[f + 1]]
        _to_elements(reductions[f], x[q_starts[f]:q_starts[f + 1]], qe)
        n_el = layouts[f].lengths.shape[0]
        fcols = np.empty((6, m))
        _forward_into(layouts[f], qe, out_twists[tip_start[f]:tip_start[f + 1]], out_bases[tip_start[f]:tip_start[f + 1]],
                      tips[tip_start[f]:tip_start[f + 1]], fcols, np.empty((n_el, 8)), sv)
        cols[:, col_start[f]:col_start[f + 1]] = fcols
    # the contacts
    load_count = np.zeros(n_f, dtype=np.int64)
    load_elem = np.empty(n_c, dtype=np.int64)
    load_points = np.empty((n_c, 3))
    load_forces = np.empty((n_c, 3))
    out_a, out_b, out_n = np.empty(3), np.empty(3), np.empty(3)
    rot_a, org_a = np.empty((3, 3)), np.empty(3)
    pose = np.empty((4, 4))
    last_f, last_e = -1, -1
    spatial = np.empty((6, 0))
    base = n_q + n_u
    for c in range(n_c):
        row = base + 3 * c
        mult = x[row:row + 3]
        lam_c = probed if probed.shape[0] == 3 else mult
        if kinds[c] == FACE_END:
            f, e, b = fingers[c], elements[c], solid_b[c]
            tip = tips[tip_start[f] + e]
            if f != last_f or e != last_e:  # the element's spatial Jacobian (KinematicState.element_jacobian)
                red = reductions[f]
                dof_element = layouts[f].dof_element
                m = dof_element.shape[0]
                n = q_starts[f + 1] - q_starts[f]
                spatial = np.zeros((6, n))
                for k in range(m):
                    if dof_element[k] <= e:
                        for i in range(6):
                            v = cols[i, col_start[f] + k]
                            if red.shape[0] == 0:
                                spatial[i, k] += v
                            else:
                                for j in range(n):
                                    spatial[i, j] += v * red[k, j]
                last_f, last_e = f, e
            _mul44(tip, offsets[c], pose)  # the phalanx's box: on its frame, from 0 to its length along x
            for i in range(3):
                for j in range(3):
                    rot_a[i, j] = pose[i, j]
                org_a[i] = pose[i, 0] * (0.5 * lengths[c]) + pose[i, 3]
            free = free_index[b] >= 0
            ub = n_q + 4 * free_index[b] if free else -1
            load_point, load_force = load_points[c], load_forces[c]
            status, gap = finger_face_contact(
                prim_kinds[c], prim_dims[c], rots[b], origins[b], rot_a, org_a, halves[c], face_points[c],
                face_axes[c], float(sides[c]), normals[c], free, row, q_starts[f], spatial, tip, local_a[c], start_a[c],
                start_b[c], local_b[c], tangents[c], mult, lam_c, rho, compliance, friction, ub, axis, out_a, out_b,
                out_n, load_point, load_force, r, a)
            _contact_out(gap, out_a, out_b, out_n, out_contacts[c])
            if status == 2:
                return 2
            if status != 0:
                return 1
            load_elem[c] = e
            load_count[f] += 1
        else:
            i, b = solid_a[c], solid_b[c]
            status, gap = solid_on_face_contact(
                prim_kinds[c], prim_dims[c], prim_radii[c], prim_lengths[c], rots[i], origins[i], rots[b], origins[b],
                halves[c], normals[c], row, n_q + 4 * free_index[i], axis, local_a[c], start_a[c], start_b[c],
                local_b[c], tangents[c], mult, lam_c, rho, compliance, friction, out_a, out_b, out_n, r, a)
            _contact_out(gap, out_a, out_b, out_n, out_contacts[c])
            if status == 2:
                return 2
            if status != 0:
                return 1
    # the fingers: their own forces with the contacts' forces as dead point loads
    for f in range(n_f):
        count = load_count[f]
        elems = np.empty(count, dtype=np.int64)
        points = np.empty((count, 3))
        forces = np.empty((1, count, 3))
        k = 0
        for c in range(n_c):
            if kinds[c] == FACE_END and fingers[c] == f:
                elems[k] = load_elem[c]
                points[k] = load_points[c]
                forces[0, k] = load_forces[c]
                k += 1
        n = q_starts[f + 1] - q_starts[f]
        data = (layouts[f], tensions[f:f + 1], gravity.reshape(1, 3), np.ones((1, n)), elems, points, forces,
                np.zeros((1, count, 3)), np.zeros(count, dtype=np.bool_), reductions[f], stiffnesses[f], rest_qs[f])
        rf, af = np.zeros(n), np.zeros((n, n))
        statics_member(data, 0, np.ascontiguousarray(x[q_starts[f]:q_starts[f + 1]]), 1.0, rf, af)
        s = q_starts[f]
        for i in range(n):
            r[s + i] += rf[i]
            for j in range(n):
                a[s + i, s + j] += af[i, j]
        if tension_index >= 0:  # the differential: the tension's column, the travel's row
            # the tendon's force at unit tension, -dl/dq: the forces alone (no elastic term),
            # without gravity or loads, on the element variables, then by the reduction's transpose
            qe = out_qe[col_start[f]:col_start[f + 1]]
            re = np.zeros(qe.shape[0])
            _finger_loads(layouts[f], qe, 1.0, np.zeros(3), np.empty(0, dtype=np.int64), np.empty((0, 3)),
                          np.empty((0, 3)), np.empty((0, 3)), np.zeros(0, dtype=np.bool_), False, re, np.empty((0, 0)))
            red = reductions[f]
            for i in range(n):
                unit = re[i] if red.shape[0] == 0 else 0.0
                for j in range(red.shape[0]):
                    unit += red[j, i] * re[j]
                a[s + i, tension_index] += unit
                a[tension_index, s + i] += unit
            r[tension_index] += rest_lengths[f] - _tendon_length(layouts[f], qe, tips[tip_start[f]:tip_start[f + 1]],
                                                                  np.empty(3), np.empty(3))
    if tension_index >= 0:
        r[tension_index] -= travel
    # the free solids: weight, external load and pull at the centre of mass, the turn
    for i in range(n_o):
        k = free_index[i]
        if k < 0:
            continue
        cs = n_q + 4 * k
        if turn_stiffness[i] != 0.0:
            pressed = 0.0
            for c in range(n_c):
                if solid_a[c] == i or solid_b[c] == i:
                    pressed += max(x[base + 3 * c], 0.0)
            a[cs + 3, cs + 3] -= turn_stiffness[i] * pressed
        com = np.empty(3)
        arm = np.empty(3)
        load = np.empty(3)
        for p in range(3):
            com[p] = rots[i, p, 0] * coms[i, 0] + rots[i, p, 1] * coms[i, 1] + rots[i, p, 2] * coms[i, 2] + \
                origins[i, p]
            arm[p] = com[p] - origins[i, p]
            load[p] = masses[i] * gravity[p] + external[i, p]
        if pull_solid == i:
            for p in range(3):
                load[p] += x[pull_index] * pull_dir[p]
            turn = axis[0] * (arm[1] * pull_dir[2] - arm[2] * pull_dir[1]) + \
                axis[1] * (arm[2] * pull_dir[0] - arm[0] * pull_dir[2]) + \
                axis[2] * (arm[0] * pull_dir[1] - arm[1] * pull_dir[0])
            for p in range(3):
                a[cs + p, pull_index] += pull_dir[p]
                a[pull_index, cs + p] += pull_dir[p]
            a[cs + 3, pull_index] += turn
            a[pull_index, cs + 3] += turn
            moved = 0.0
            for p in range(3):
                moved += pull_dir[p] * (com[p] - start_coms[i, p])
            r[pull_index] = moved - lam * pull_disp
        for p in range(3):
            r[cs + p] += load[p]
        r[cs + 3] += axis[0] * (arm[1] * load[2] - arm[2] * load[1]) + \
            axis[1] * (arm[2] * load[0] - arm[0] * load[2]) + axis[2] * (arm[0] * load[1] - arm[1] * load[0])
        r[cs + 3] += moments[i]
        w0 = axis[1] * arm[2] - axis[2] * arm[1]  # axis x arm
        w1 = axis[2] * arm[0] - axis[0] * arm[2]
        w2 = axis[0] * arm[1] - axis[1] * arm[0]
        a[cs + 3, cs + 3] += axis[0] * (w1 * load[2] - w2 * load[1]) + axis[1] * (w2 * load[0] - w0 * load[2]) + \
            axis[2] * (w0 * load[1] - w1 * load[0])
    return 0
