"""Compiled (numba) rows of one contact in a contact problem's residual and Jacobian.

:func:`point_jacobian` is a point's velocity Jacobian from a spatial one. :func:`contact_record`
writes a contact's record (its gap and slip and their rows in the bodies' unknowns: its
kinematics, nothing of its forces), and :func:`law_rows` Alart-Curnier's three rows of every
contact from the records and the multipliers (the law reads the records only). :func:`rolling_rows` and
:func:`turning_normal_rows` the geometric terms of a contact point sliding on a face and of a
normal that turns with a body. :func:`finger_contact`, :func:`finger_free_contact` and
:func:`solid_face_contact` are one contact's rows (a phalanx on a fixed solid, a phalanx on a
smooth free solid, a smooth free solid on a fixed solid's face: an object on the palm), each in
one call; :func:`finger_face_contact` is the end of a phalanx's line contact on a smooth solid,
fixed or free, from its measure to its rows in one call, and :func:`solid_on_face_contact` an
object on the palm.
"""

from __future__ import annotations

import numpy as np
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

from ..mechanics.kernels import point_velocity
from ._geometry_kernels import (
    _smooth_at,
    _turned,
    face_contact,
    roll_geometry,
    smooth_on_face,
)


@njit(cache=True)
def point_jacobian(spatial, point, out):
    """The (3, k) Jacobian ``out`` of the velocity of the point ``point`` (3,, m) moving with
    a frame of spatial Jacobian ``spatial`` (6, k; angular rows first, then linear): ``v +
    w x p`` of every column (:meth:`softrigid.mechanics.kinematics.KinematicState.point_jacobian`)."""
    for j in range(spatial.shape[1]):
        point_velocity(spatial, j, point, out[:, j])


@njit(cache=True)
def _along(v, jac, j):
    """``v . jac[:, j]`` for a (3,) vector and a (3, k) Jacobian."""
    return v[0] * jac[0, j] + v[1] * jac[1, j] + v[2] * jac[2, j]


@njit(cache=True)
def contact_record(c, gap, slip, normal, tangents, ja, start_a, jb, start_b, mja, mstart_a, mjb, mstart_b, values,
                   rows):
    """Contact ``c``'s record: its gap (m) and slip (2,, m) in ``values[c]`` (3,), and their rows
    ``rows[c]`` (3, n): the gap's derivative ``normal . (v_b - v_a)`` at the witness points
    (``ja`` (3, ka), ``jb`` (3, kb): their velocity Jacobians on the columns of the bodies'
    unknowns from ``start_a``, ``start_b``) and the slip's ``tangents (v_b - v_a)`` (``tangents``
    (2, 3)) at the tracked material points (``mja``, ``mjb`` on the columns from ``mstart_a``,
    ``mstart_b``). What the laws read (:func:`law_rows`, the exact solve's programs): the
    contact's kinematics, nothing of its forces."""
    values[c, 0] = gap
    values[c, 1] = slip[0]
    values[c, 2] = slip[1]
    for i in range(3):
        for k in range(rows.shape[2]):
            rows[c, i, k] = 0.0
    t0, t1 = tangents[0], tangents[1]
    for j in range(jb.shape[1]):
        rows[c, 0, start_b + j] += _along(normal, jb, j)
    for j in range(ja.shape[1]):
        rows[c, 0, start_a + j] -= _along(normal, ja, j)
    for j in range(mjb.shape[1]):
        rows[c, 1, mstart_b + j] += _along(t0, mjb, j)
        rows[c, 2, mstart_b + j] += _along(t1, mjb, j)
    for j in range(mja.shape[1]):
        rows[c, 1, mstart_a + j] -= _along(t0, mja, j)
        rows[c, 2, mstart_a + j] -= _along(t1, mja, j)


@njit(cache=True)
def law_rows(base, values, rows, x, rho, compliance, friction, r, a):
    """Alart-Curnier's rows of every contact ``c`` (rows ``base + 3 c`` .. ``+ 2`` of the residual
    ``r`` (N,) and its Jacobian ``a`` (N, N), zero there before): the normal and the two
    friction equations, from the contacts' records (:func:`contact_record`: ``values`` (C, 3),
    gap and slip, m; ``rows`` (C, 3, n) their derivatives in the bodies' unknowns) and their
    multipliers ``x[base + 3 c:base + 3 c + 3]`` (N: normal, two tangents). ``rho`` N/m,
    ``compliance`` m/N, ``friction`` the Coulomb coefficient.

    Normal: ``lambda_n - max(0, lambda_n - rho (g + c lambda_n)) = 0``; friction:
    ``lambda_t - proj_{|.| <= mu lambda_n}(lambda_t - rho (s + c lambda_t)) = 0``."""
    n = rows.shape[2]
    for c in range(values.shape[0]):
        row = base + 3 * c
        lam_n, lam_1, lam_2 = x[row], x[row + 1], x[row + 2]
        gap, s0, s1 = values[c, 0], values[c, 1], values[c, 2]
        if lam_n - rho * (gap + compliance * lam_n) > 0.0:  # closed: rho (g + c lambda_n) = 0
            r[row] = rho * (gap + compliance * lam_n)
            for k in range(n):
                a[row, k] = rho * rows[c, 0, k]
            a[row, row] += rho * compliance
        else:  # open: lambda_n = 0
            r[row] = lam_n
            a[row, row] = 1.0
        z0 = lam_1 - rho * (s0 + compliance * lam_1)
        z1 = lam_2 - rho * (s1 + compliance * lam_2)
        bound = friction * max(lam_n, 0.0)
        nz = np.sqrt(z0 * z0 + z1 * z1)
        if bound <= 0.0:  # no normal force or no friction: lambda_t = 0
            r[row + 1] = lam_1
            r[row + 2] = lam_2
            a[row + 1, row + 1] = 1.0
            a[row + 2, row + 2] = 1.0
        elif nz <= bound:  # stick: rho (s + c lambda_t) = 0
            r[row + 1] = rho * (s0 + compliance * lam_1)
            r[row + 2] = rho * (s1 + compliance * lam_2)
            for k in range(n):
                a[row + 1, k] = rho * rows[c, 1, k]
                a[row + 2, k] = rho * rows[c, 2, k]
            a[row + 1, row + 1] += rho * compliance
            a[row + 2, row + 2] += rho * compliance
        else:  # slip: lambda_t = bound z / |z|, d lambda_t = bound (I - e e^T) / |z| dz
            e0, e1 = z0 / nz, z1 / nz
            r[row + 1] = lam_1 - bound * e0
            r[row + 2] = lam_2 - bound * e1
            p00, p01, p11 = (1.0 - e0 * e0) / nz, (0.0 - e0 * e1) / nz, (1.0 - e1 * e1) / nz
            # dz = d lambda_t - rho (d slip + c d lambda_t)
            for k in range(n):
                d0, d1 = -rho * rows[c, 1, k], -rho * rows[c, 2, k]
                a[row + 1, k] -= bound * (p00 * d0 + p01 * d1)
                a[row + 2, k] -= bound * (p01 * d0 + p11 * d1)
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
    :meth:`softrigid.contact.ContactProblem._turning_normal`)."""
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
    these terms of :meth:`softrigid.contact.ContactProblem._rolling` to ``a``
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
                   c, rolling, rho_b, t, values, rows, load_point, load_force, r, a):
    """One contact's terms in the residual ``r`` (N,) and Jacobian ``a`` (N, N) of a
    contact problem (:meth:`softrigid.contact.ContactProblem._evaluate`) where
    body a is a finger's (columns of ``x`` from ``start``: its element's spatial Jacobian
    ``spatial`` (6, k), tip pose ``tip`` (4, 4)) and b a fixed solid (no columns).

    ``local_a`` (3,) a's tracked material point in its tip frame, ``start_a``, ``start_b``
    (3,) both at the start of the step, ``mb`` (3,) b's (fixed); ``point_a`` (3,) a's
    witness point, ``gap`` (m) and ``normal`` (3,) of the contact, ``tangents`` (2, 3);
    ``mult`` (3,) its multipliers (N; the force ``force_b = [n t1 t2] mult`` on b); its record is
    contact ``c`` of ``values``, ``rows`` (:func:`contact_record`); palm frame, m.
    ``rolling``: a's face rolls on b's curvature ``rho_b`` (m) along the face's unit tangent
    ``t`` (3,) (:func:`rolling_rows`, b without columns); else none (b flat there, or the
    normal along a's z).

    Writes the dead load on a's finger: ``load_point`` (3,) (the witness point in the tip
    frame, m) and ``load_force`` (3,) (``-force_b``, N). The steps of ``_evaluate`` for such
    a pair (a's rows of the contact force, ``_rolling``, the record), in their order."""
    none = np.empty((3, 0))
    ja, mja, force_b, slip = _finger_side(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, normal,
                                          tangents, mult, load_point, load_force, a)
    if rolling:
        rolling_rows(rho_b, t, normal, force_b, ja, start, none, 0, spatial[:3], start, none, 0, a)
    contact_record(c, gap, slip, normal, tangents, ja, start, none, 0, mja, start, none, 0, values, rows)


@njit(cache=True)
def finger_free_contact(row, start, spatial, tip, local_a, start_a, start_b, mb, point_a, point_b, gap, normal,
                        tangents, mult, c, rolling, rho_b, t, values, rows, ub, origin_b, axis,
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
    contact_record(c, gap, slip, normal, tangents, ja, start, jb, ub, mja, start, mjb, ub, values, rows)




@njit(cache=True)
def finger_face_contact(kind, dims, rot_b, org_b, rot_a, org_a, half, face_point, face_axis, side, cand_normal,
                        free, row, start, spatial, tip, local_a, start_a, start_b, local_b, tangents, mult, c, values,
                        rows, ub, axis, out_a, out_b, out_n, load_point, load_force, r, a):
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
                            tangents, mult, c, state == 2, rho_b, t, values, rows, ub, org_b, axis,
                            load_point, load_force, r, a)
    else:
        finger_contact(row, start, spatial, tip, local_a, start_a, start_b, mb, out_a, gap, out_n, tangents, mult,
                       c, state == 2, rho_b, t, values, rows, load_point, load_force, r, a)
    return 0, gap


@njit(cache=True)
def solid_face_contact(row, ua, rot_a, org_a, axis, local_a, start_a, start_b, rot_b, org_b, local_b, point_a, gap,
                       normal, tangents, mult, c, rolling, rho_a, t, values, rows, r, a):
    """One contact's terms in the residual ``r`` (N,) and Jacobian ``a`` (N, N) of a contact
    problem (:meth:`softrigid.contact.ContactProblem._evaluate`) where body a is a
    free solid, smooth at the contact (a sphere, a capsule, a cylinder's side:
    ``contact._smooth_at``), lying on a flat face of b, a fixed solid (an object on the
    palm): a's four unknowns from column ``ua`` (three translations, m, and a turn about the
    plane normal ``axis`` (3,), rad, about its origin ``org_a`` (3,), rotation ``rot_a``
    (3, 3)); b (pose ``rot_b``, ``org_b``) has no columns.

    ``local_a``, ``local_b`` (3,) the tracked material points in a's and b's frames,
    ``start_a``, ``start_b`` (3,) both at the start of the step; ``point_a`` (3,) a's
    witness point, ``gap`` (m) and ``normal`` (3,, from a to b) of the contact, ``tangents``
    (2, 3); ``mult`` (3,) its multipliers (N; the force ``force_b = [n t1 t2] mult`` on b);
    its record is contact ``c`` of ``values``, ``rows`` (:func:`contact_record`); palm frame,
    m. ``rolling``: a rolls on b's face, a's curvature ``rho_a`` (m) along the face's unit
    tangent ``t`` (3,) (:func:`roll_geometry` of the pair seen from b: :func:`rolling_rows`
    with b's face first); else none.

    The steps of ``_evaluate`` for such a pair, in their order: a's rows of the contact
    force (its force and its moment about ``axis``), the moment's change as its arm turns
    with a and as the point stays on b's face across the normal (a smooth surface has no
    material point there), the rolling on b's face, the record."""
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
    contact_record(c, gap, slip, normal, tangents, ja, ua, none, 0, mja, ua, none, 0, values, rows)




@njit(cache=True)
def solid_on_face_contact(kind, dims, radius, length, rot_a, org_a, rot_b, org_b, half_b, cand_normal, row, ua, axis,
                          local_a, start_a, start_b, local_b, tangents, mult, c, values, rows, out_a,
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
                       out_n, tangents, mult, c, state == 2, rho_a, t, values, rows, r, a)
    return 0, gap
