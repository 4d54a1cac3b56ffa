"""Compiled (numba) evaluation of the statics residual and its tangent.

The same formulas as :func:`softrigid.mechanics.statics._assemble` (which is the readable,
vectorised reference; ``docs/model.md`` derives them), written as scalar loops over
one problem and run in parallel over a batch. ``tests/test_compiled.py`` checks that
both give the same numbers. Used by :func:`softrigid.mechanics.statics.solve` (backend "compiled") when numba is
installed; the first call compiles (cached on disk afterwards).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

from ..se3 import series as _series
from . import driver as _driver
from .chain import Chain, ChainLayout
from .kinematics import KinematicState, _check_q
from ..se3.lie import SERIES_SWITCH
from ..se3.rod import ROD_SERIES_SWITCH
from . import capstan_kernels as _capstan

_EXP2 = np.array(_series._EXP2)
_EXP3 = np.array(_series._EXP3)
_TCOEF = np.array([_series._T1, _series._T2, _series._T3, _series._T4])
_DTCOEF = np.array([_series._DT1, _series._DT2, _series._DT3, _series._DT4])
_RODCOEF = np.array([_series._ROD_E3, _series._ROD_E4, _series._ROD_D1E3, _series._ROD_D2E3,
                     _series._ROD_D1E4, _series._ROD_D2E4])
# the ten series of _coefficients side by side: f_1..f_4, h_1..h_4, e2, e3 (one length)
_SECOEF = np.array([*_TCOEF, *_DTCOEF, _EXP2, _EXP3])


_kernel = njit(cache=True, _nrt=False)
"""The decorator of the kernel's functions that allocate nothing: compiled without
numba's reference counting (``_nrt=False``). They work on views of arrays that their
caller holds, so no count is needed; with counting, every view and every array
argument is an atomic increment and decrement, which profiling showed took over
half of an evaluation's time. A function under it that tried to allocate would not
compile."""


# ----------------------------------------------------------------------------- scalars
@_kernel
def _horner(table, t2):
    out = table[-1]
    for i in range(table.shape[0] - 2, -1, -1):
        out = out * t2 + table[i]
    return out


@_kernel
def _horner_rows(table, t2, out):
    """out[s] = sum_i table[s, i] t2^i for every row s, by Horner's rule.

    The same operations, in the same order, as :func:`_horner` row by row (the same
    numbers), but with the rows' recurrences interleaved: the series of one element are
    independent, so the processor overlaps them instead of waiting on each product.
    """
    rows, terms = table.shape
    for s in range(rows):
        out[s] = table[s, terms - 1]
    for i in range(terms - 2, -1, -1):
        for s in range(rows):
            out[s] = out[s] * t2 + table[s, i]


@_kernel
def _coefficients(t, f, h):
    """f_k(t), h_k(t) (k = 1..4) into f[0..3], h[0..3]; returns (e2, e3)."""
    if t < SERIES_SWITCH:
        t2 = t * t
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = a8 = a9 = 0.0
        last = _SECOEF.shape[1] - 1
        a0, a1, a2, a3, a4 = _SECOEF[0, last], _SECOEF[1, last], _SECOEF[2, last], _SECOEF[3, last], _SECOEF[4, last]
        a5, a6, a7, a8, a9 = _SECOEF[5, last], _SECOEF[6, last], _SECOEF[7, last], _SECOEF[8, last], _SECOEF[9, last]
        for i in range(last - 1, -1, -1):  # Horner's rule on the ten series at once (see _horner_rows)
            a0 = a0 * t2 + _SECOEF[0, i]
            a1 = a1 * t2 + _SECOEF[1, i]
            a2 = a2 * t2 + _SECOEF[2, i]
            a3 = a3 * t2 + _SECOEF[3, i]
            a4 = a4 * t2 + _SECOEF[4, i]
            a5 = a5 * t2 + _SECOEF[5, i]
            a6 = a6 * t2 + _SECOEF[6, i]
            a7 = a7 * t2 + _SECOEF[7, i]
            a8 = a8 * t2 + _SECOEF[8, i]
            a9 = a9 * t2 + _SECOEF[9, i]
        f[0], f[1], f[2], f[3] = a0, a1, a2, a3
        h[0], h[1], h[2], h[3] = a4, a5, a6, a7
        return a8, a9
    c, s = np.cos(t), np.sin(t)
    f[0] = (4 - 4 * c - t * s) / (2 * t**2)
    f[1] = (4 * t - 5 * s + t * c) / (2 * t**3)
    f[2] = (2 - 2 * c - t * s) / (2 * t**4)
    f[3] = (2 * t - 3 * s + t * c) / (2 * t**5)
    h[0] = ((3 * s - t * c) / (2 * t**2) - (4 - 4 * c - t * s) / t**3) / t
    h[1] = ((4 - 4 * c - t * s) / (2 * t**3) - 3 * (4 * t - 5 * s + t * c) / (2 * t**4)) / t
    h[2] = ((s - t * c) / (2 * t**4) - 2 * (2 - 2 * c - t * s) / t**5) / t
    h[3] = ((2 - 2 * c - t * s) / (2 * t**5) - 5 * (2 * t - 3 * s + t * c) / (2 * t**6)) / t
    return (1 - c) / t**2, (t - s) / t**3


@_kernel
def _rod_moment(xi, l, m, dm, d2m, scratch, order, linear_modes):
    """First moment m (3,), dm/dxi (3, 6), d2m/dxi2 (3, 6, 6) of a rod piece (softrigid.rod).

    ``order`` 1 skips ``d2m``; without ``linear_modes`` its p-rows and columns are
    skipped (left as they were). ``scratch`` (30,) is a workspace.
    """
    k0, k1, k2 = xi[0], xi[1], xi[2]
    k = xi[0:3]
    p = xi[3:6]
    th2 = k0 * k0 + k1 * k1 + k2 * k2
    t = l * np.sqrt(th2)
    sc = scratch[0:6]
    if t < ROD_SERIES_SWITCH:
        _horner_rows(_RODCOEF, t * t, sc)
    else:
        c, s_ = np.cos(t), np.sin(t)
        sc[0] = (t - s_) / t**3
        sc[1] = (t * t / 2 - 1 + c) / t**4
        sc[2] = (3 * s_ - t * c - 2 * t) / t**5
        sc[3] = (t * t * s_ + 7 * t * c + 8 * t - 15 * s_) / t**7
        sc[4] = (4 - t * t - t * s_ - 4 * c) / t**6
        sc[5] = (4 * t * t - t * t * c + 9 * t * s_ + 24 * c - 24) / t**8
    a, cc = l**3 * sc[0], l**4 * sc[1]
    a1, a2, c1, c2 = l**5 * sc[2], l**7 * sc[3], l**6 * sc[4], l**8 * sc[5]
    kp = k0 * p[0] + k1 * p[1] + k2 * p[2]
    kxp = scratch[6:9]
    _cross(k, p, kxp)
    w = scratch[9:12]
    for i in range(3):
        w[i] = k[i] * kp - th2 * p[i]
        m[i] = l * l / 2 * p[i] + a * kxp[i] + cc * w[i]
    kk = scratch[12:21].reshape(3, 3)
    pp = scratch[21:30].reshape(3, 3)
    kk[0, 0], kk[0, 1], kk[0, 2] = 0.0, -k2, k1
    kk[1, 0], kk[1, 1], kk[1, 2] = k2, 0.0, -k0
    kk[2, 0], kk[2, 1], kk[2, 2] = -k1, k0, 0.0
    pp[0, 0], pp[0, 1], pp[0, 2] = 0.0, -p[2], p[1]
    pp[1, 0], pp[1, 1], pp[1, 2] = p[2], 0.0, -p[0]
    pp[2, 0], pp[2, 1], pp[2, 2] = -p[1], p[0], 0.0
    for i in range(3):
        for j in range(3):
            dij = 1.0 if i == j else 0.0
            dm[i, 3 + j] = l * l / 2 * dij + a * kk[i, j] + cc * (k[i] * k[j] - th2 * dij)
            dm[i, j] = a1 * kxp[i] * k[j] - a * pp[i, j] + c1 * w[i] * k[j] + cc * (kp * dij + k[i] * p[j] - 2 * p[i] * k[j])
    if order < 2:
        return
    for i in range(3):
        for j in range(3):
            dij = 1.0 if i == j else 0.0
            for q in range(3):
                dil = 1.0 if i == q else 0.0
                djl = 1.0 if j == q else 0.0
                eps = 0.5 * (i - q) * (q - j) * (j - i)  # Levi-Civita epsilon_{i q j}
                if linear_modes:  # d2m_i / dp_j dk_q
                    v = (a1 * k[q] * kk[i, j] + a * eps + c1 * k[q] * (k[i] * k[j] - th2 * dij)
                         + cc * (dil * k[j] + k[i] * djl - 2 * k[q] * dij))
                    d2m[i, 3 + j, q] = v
                    d2m[i, q, 3 + j] = v
                    d2m[i, 3 + j, 3 + q] = 0.0
                # d2m_i / dk_j dk_q, symmetric in (j, q): the lower half is the upper's
                if q < j:
                    d2m[i, j, q] = d2m[i, q, j]
                    continue
                d2m[i, j, q] = (a2 * k[q] * kxp[i] * k[j] - a1 * pp[i, q] * k[j] + a1 * kxp[i] * djl
                                - a1 * k[q] * pp[i, j] + c2 * k[q] * w[i] * k[j]
                                + c1 * (dil * kp + k[i] * p[q] - 2 * k[q] * p[i]) * k[j] + c1 * w[i] * djl
                                + c1 * k[q] * (kp * dij + k[i] * p[j] - 2 * p[i] * k[j])
                                + cc * (p[q] * dij + dil * p[j] - 2 * p[i] * djl))


# ----------------------------------------------------------------------------- vectors
@_kernel
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@_kernel
def _ad(xi, v, out):
    """out = ad(xi) v = [k x v_w; p x v_w + k x v_v]."""
    out[0] = xi[1] * v[2] - xi[2] * v[1]
    out[1] = xi[2] * v[0] - xi[0] * v[2]
    out[2] = xi[0] * v[1] - xi[1] * v[0]
    out[3] = xi[4] * v[2] - xi[5] * v[1] + xi[1] * v[5] - xi[2] * v[4]
    out[4] = xi[5] * v[0] - xi[3] * v[2] + xi[2] * v[3] - xi[0] * v[5]
    out[5] = xi[3] * v[1] - xi[4] * v[0] + xi[0] * v[4] - xi[1] * v[3]


@_kernel
def _coad(xi, w, out):
    """out = ad*(xi) w = [k x m + p x f; k x f]."""
    out[0] = xi[1] * w[2] - xi[2] * w[1] + xi[4] * w[5] - xi[5] * w[4]
    out[1] = xi[2] * w[0] - xi[0] * w[2] + xi[5] * w[3] - xi[3] * w[5]
    out[2] = xi[0] * w[1] - xi[1] * w[0] + xi[3] * w[4] - xi[4] * w[3]
    out[3] = xi[1] * w[5] - xi[2] * w[4]
    out[4] = xi[2] * w[3] - xi[0] * w[5]
    out[5] = xi[0] * w[4] - xi[1] * w[3]


@_kernel
def _adjoint_apply(g, v, out):
    """out = Ad_g v for a twist v."""
    for i in range(3):
        out[i] = g[i, 0] * v[0] + g[i, 1] * v[1] + g[i, 2] * v[2]
    rw0, rw1, rw2 = out[0], out[1], out[2]
    for i in range(3):
        out[3 + i] = g[i, 0] * v[3] + g[i, 1] * v[4] + g[i, 2] * v[5]
    out[3] += g[1, 3] * rw2 - g[2, 3] * rw1
    out[4] += g[2, 3] * rw0 - g[0, 3] * rw2
    out[5] += g[0, 3] * rw1 - g[1, 3] * rw0


@_kernel
def _adjoint_transpose_apply(g, w, out):
    """out = Ad_g^T w = [R^T (m - u x f); R^T f] for a wrench w."""
    m0 = w[0] - (g[1, 3] * w[5] - g[2, 3] * w[4])
    m1 = w[1] - (g[2, 3] * w[3] - g[0, 3] * w[5])
    m2 = w[2] - (g[0, 3] * w[4] - g[1, 3] * w[3])
    for i in range(3):
        out[i] = g[0, i] * m0 + g[1, i] * m1 + g[2, i] * m2
        out[3 + i] = g[0, i] * w[3] + g[1, i] * w[4] + g[2, i] * w[5]


@_kernel
def _exp(xi, x, e2, e3, out):
    """out = exp(x hat(xi)) (eq. 2), given e2 = (1-cos t)/t^2, e3 = (t-sin t)/t^3 at t = x|k|.

    Uses ``k~^3 = -theta^2 k~`` and ``k~^2 = k k^T - theta^2 I`` to avoid matrix products.
    """
    k0, k1, k2 = xi[0], xi[1], xi[2]
    p0, p1, p2 = xi[3], xi[4], xi[5]
    th2 = k0 * k0 + k1 * k1 + k2 * k2
    a = x - x**3 * e3 * th2  # coefficient of k~
    b = x * x * e2  # coefficient of k~^2
    out[0, 0] = 1.0 + b * (k0 * k0 - th2)
    out[1, 1] = 1.0 + b * (k1 * k1 - th2)
    out[2, 2] = 1.0 + b * (k2 * k2 - th2)
    out[0, 1] = -a * k2 + b * k0 * k1
    out[1, 0] = a * k2 + b * k0 * k1
    out[0, 2] = a * k1 + b * k0 * k2
    out[2, 0] = -a * k1 + b * k0 * k2
    out[1, 2] = -a * k0 + b * k1 * k2
    out[2, 1] = a * k0 + b * k1 * k2
    # x p + x^2 e2 (k x p) + x^3 e3 (k (k.p) - theta^2 p)
    kp0, kp1, kp2 = k1 * p2 - k2 * p1, k2 * p0 - k0 * p2, k0 * p1 - k1 * p0
    kdp = k0 * p0 + k1 * p1 + k2 * p2
    c3 = x**3 * e3
    out[0, 3] = x * p0 + b * kp0 + c3 * (k0 * kdp - th2 * p0)
    out[1, 3] = x * p1 + b * kp1 + c3 * (k1 * kdp - th2 * p1)
    out[2, 3] = x * p2 + b * kp2 + c3 * (k2 * kdp - th2 * p2)
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0


@_kernel
def mul44(a, b, out):
    """out = a @ b for homogeneous matrices (last row 0 0 0 1)."""
    for i in range(3):
        for j in range(4):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
        out[i, 3] += a[i, 3]
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0


@_kernel
def _tangent_column(xi, x, f, mode, out, tmp, tmp2):
    """out = T(xi, x) e_mode = x e + sum_k x^(k+1) f_k ad^k e."""
    for i in range(6):
        tmp[i] = 0.0
        out[i] = 0.0
    tmp[mode] = 1.0
    out[mode] = x
    xp = x * x  # x^(k + 2), by products (no pow in the loop)
    for k in range(4):
        _ad(xi, tmp, tmp2)
        c = xp * f[k]
        xp *= x
        for i in range(6):
            tmp[i] = tmp2[i]
            out[i] += c * tmp[i]


@_kernel
def _coad_row(xi, w, row, out, orow, sign):
    """out[orow] = sign * ad*(xi) w[row] for rows of (., 6) arrays (no views: they cost
    more than the arithmetic at these sizes)."""
    w0, w1, w2, w3, w4, w5 = w[row, 0], w[row, 1], w[row, 2], w[row, 3], w[row, 4], w[row, 5]
    out[orow, 0] = sign * (xi[1] * w2 - xi[2] * w1 + xi[4] * w5 - xi[5] * w4)
    out[orow, 1] = sign * (xi[2] * w0 - xi[0] * w2 + xi[5] * w3 - xi[3] * w5)
    out[orow, 2] = sign * (xi[0] * w1 - xi[1] * w0 + xi[3] * w4 - xi[4] * w3)
    out[orow, 3] = sign * (xi[1] * w5 - xi[2] * w4)
    out[orow, 4] = sign * (xi[2] * w3 - xi[0] * w5)
    out[orow, 5] = sign * (xi[0] * w4 - xi[1] * w3)


@_kernel
def _contracted_dt_rows(xi, w, r, tmp):
    """Rows 0-4 of ``r`` (6, 6): ``w^T ad^j`` (j = 0..4), the part of ``w^T dT`` that no mode changes."""
    for i in range(6):
        r[0, i] = w[i]
    for j in range(4):
        _coad_row(xi, r, j, r, j + 1, -1.0)


@_kernel
def _contracted_dt_mode(xi, mode, x, f, h, out, r, s, tmp):
    """out = w^T dT(xi, x)[e_mode] from the rows of :func:`_contracted_dt_rows` in ``r``;
    s (4, 6), tmp (6,) are workspaces."""
    for i in range(6):
        tmp[i] = 0.0
    tmp[mode] = 1.0
    kd = xi[mode] if mode < 3 else 0.0
    for j in range(4):
        _coad_row(tmp, r, j, s, j, -1.0)
    x2 = x * x
    x4 = x2 * x2
    c0, c1, c2, c3 = x2 * f[0], x2 * x * f[1], x4 * f[2], x4 * x * f[3]
    c = (c0, c1, c2, c3)
    for i in range(6):
        out[i] = c3 * s[0, i]
    for m in (2, 1, 0):
        _coad(xi, out, tmp)
        for i in range(6):
            v = 0.0
            for j in range(4 - m):
                v += c[j + m] * s[j, i]
            out[i] = -tmp[i] + v
    e0, e1, e2, e3 = x4 * h[0] * kd, x4 * x * h[1] * kd, x4 * x2 * h[2] * kd, x4 * x2 * x * h[3] * kd
    for i in range(6):
        out[i] += e0 * r[1, i] + e1 * r[2, i] + e2 * r[3, i] + e3 * r[4, i]


@_kernel
def _contracted_dt(xi, w, mode, x, f, h, out, r, s, tmp):
    """out = w^T dT(xi, x)[e_mode]; r (6, 6), s (4, 6), tmp (6,) are workspaces.

    Rows 0-4 of ``r`` hold ``w^T ad^j``; row 5 is scratch.
    """
    _contracted_dt_rows(xi, w, r, tmp)
    _contracted_dt_mode(xi, mode, x, f, h, out, r, s, tmp)


@_kernel
def _add_force(elem, p, force, moment, wb, fb, phib):
    if elem < 0:
        return
    wb[elem, 0] += p[1] * force[2] - p[2] * force[1] + moment[0]
    wb[elem, 1] += p[2] * force[0] - p[0] * force[2] + moment[1]
    wb[elem, 2] += p[0] * force[1] - p[1] * force[0] + moment[2]
    for i in range(3):
        wb[elem, 3 + i] += force[i]
        fb[elem, i] += force[i]
        for j in range(3):
            phib[elem, i, j] += p[i] * force[j]


@_kernel
def point_velocity(cols, a, p, out):
    """out = v_a + w_a x p for column a."""
    out[0] = cols[3, a] + cols[1, a] * p[2] - cols[2, a] * p[1]
    out[1] = cols[4, a] + cols[2, a] * p[0] - cols[0, a] * p[2]
    out[2] = cols[5, a] + cols[0, a] * p[1] - cols[1, a] * p[0]


# ----------------------------------------------------------------------------- one problem
@_kernel
def _point_of(base, tips, elem, local, row, out):
    """out (3,) = the point ``local[row]`` ((., 3) array) fixed to element ``elem``'s tip
    (-1: the base), in the palm frame."""
    l0, l1, l2 = local[row, 0], local[row, 1], local[row, 2]
    if elem < 0:
        for i in range(3):
            out[i] = base[i, 0] * l0 + base[i, 1] * l1 + base[i, 2] * l2 + base[i, 3]
    else:
        for i in range(3):
            out[i] = tips[elem, i, 0] * l0 + tips[elem, i, 1] * l1 + tips[elem, i, 2] * l2 + tips[elem, i, 3]


@_kernel
def _workspace_size(n_el, n, n_holes):
    """Length of the one float buffer :func:`_evaluate_into` works in."""
    return n_el * (6 + 16 + 16 + 6 + 3 + 9 + 6 + 8) + n * (6 + 3 + 1 + 6 + 6 + 6 + 1) + 3 * n_holes + 400


@_kernel
def forward_into(d, q, xis, bases, tips, cols, fh, sv):
    """Forward kinematics at element variables ``q`` (m,): strains ``xis`` (E, 6), element
    base and tip poses ``bases``, ``tips`` (E, 4, 4) in the palm frame, spatial Jacobian
    columns ``cols`` (6, m), series coefficients ``fh`` (E, 8); ``sv`` (400,) scratch (the
    layout of :func:`_evaluate_into`'s small vectors)."""
    d_base, d_lengths, d_modes, d_n_modes, d_dof_start, d_rest_twists, d_after = d[0], d[1], d[2], d[3], d[4], d[5], d[6]
    n_el = d_lengths.shape[0]
    tmp, tmp2, tcol = sv[8:14], sv[14:20], sv[20:26]
    current = sv[71:87].reshape(4, 4)
    g = sv[321:337].reshape(4, 4)
    xiv, fv, hv = sv[337:343], sv[343:347], sv[347:351]
    for i in range(4):
        for j in range(4):
            current[i, j] = d_base[i, j]
    for e in range(n_el):
        for i in range(6):
            xiv[i] = d_rest_twists[e, i]
        s0 = d_dof_start[e]
        for m in range(d_n_modes[e]):
            xiv[d_modes[e, m]] += q[s0 + m]
        for i in range(6):
            xis[e, i] = xiv[i]
        xi = xiv
        x = d_lengths[e]
        t = x * np.sqrt(xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2)
        f, h = fv, hv
        e2, e3 = _coefficients(t, f, h)
        for i in range(4):
            fh[e, i] = f[i]
            fh[e, 4 + i] = h[i]
        _exp(xi, x, e2, e3, g)
        for i in range(4):
            for j in range(4):
                bases[e, i, j] = current[i, j]
        mul44(current, g, tips[e])
        for m in range(d_n_modes[e]):
            _tangent_column(xi, x, f, d_modes[e, m], tcol, tmp, tmp2)
            _adjoint_apply(current, tcol, tmp)
            for i in range(6):
                cols[i, s0 + m] = tmp[i]
        mul44(tips[e], d_after[e], current)


def forward(chain: Chain, q) -> KinematicState:
    """:func:`softrigid.mechanics.kinematics.forward` of one ``q`` (n,), by :func:`forward_into`:
    the same state (to rounding, ~1e-16 of the poses; ``tests/test_compiled.py``) in tens
    of us instead of ~1.5 ms (the paper's finger), for callers that evaluate one
    configuration at a time (the contact solver, per finger per evaluation)."""
    q = _check_q(chain, q)
    if q.ndim != 1:
        raise ValueError(f"the compiled forward takes one q of shape ({chain.dof},), got {q.shape}")
    qe = np.ascontiguousarray(chain.to_elements(q))
    n_el = chain.n_elements
    twists, bases, tips = np.empty((n_el, 6)), np.empty((n_el, 4, 4)), np.empty((n_el, 4, 4))
    columns = np.empty((6, chain.n_element_dof))
    forward_into(chain.layout, qe, twists, bases, tips, columns, np.empty((n_el, 8)), np.empty(400))
    return KinematicState(chain, q, qe, twists, bases, tips, columns)


@_kernel
def section_into(base, xi, x, out, sv):
    """out (4, 4) = ``base @ exp(x hat(xi))``: the cross-section at abscissa ``x`` (m) of an
    element of strain ``xi`` (6,) whose base pose is ``base`` (4, 4); ``sv`` (24,) scratch."""
    f, h, g = sv[0:4], sv[4:8], sv[8:24].reshape(4, 4)
    e2, e3 = _coefficients(x * np.sqrt(xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2), f, h)
    _exp(xi, x, e2, e3, g)
    mul44(base, g, out)


def section_pose(state: KinematicState, element: int, abscissa: float) -> np.ndarray:
    """Pose (4, 4) of one cross-section of a rod element (the pose of
    :meth:`KinematicState.section` for one abscissa, in m, without its Jacobian), compiled."""
    out = np.empty((4, 4))
    section_into(state.element_bases[element], state.twists[element], float(abscissa), out, np.empty(24))
    return out


@njit(cache=True)
def load_forces(d, q, tension, gravity, load_elem, load_point, load_force, load_moment, load_follower,
              tangent, r, a_out):
    """Residual ``r`` (m,) and, with ``tangent``, its Jacobian ``a_out`` (m, m) of the tendon,
    gravity and load forces at element variables ``q`` (m,) (see :func:`evaluate_batch`)."""
    ws = np.empty(_workspace_size(d.lengths.shape[0], q.shape[0], d.hole_element.shape[0]))
    _evaluate_into(d, q, tension, gravity, 1.0, load_elem, load_point, load_force, load_moment, 1.0, load_follower,
                   tangent, r, a_out, ws)


@_kernel
def _evaluate_into(d, q, tension, gravity_in, gravity_scale, load_elem, load_point, load_force, load_moment,
                   load_scale, load_follower, tangent, r, a_out, buf):
    """:func:`load_forces` in the workspace ``buf`` (:func:`_workspace_size` floats), with
    gravity ``gravity_in * gravity_scale`` and loads ``load_force * load_scale``,
    ``load_moment * load_scale`` (the driver's load factor, applied without a copy).

    The derivative of ``S^T W`` is assembled from per-variable vectors (each pair of
    variables then costs one 6-vector product): with ``m = max(e_a, e_b)`` every term
    for ``e_b <= e_a`` is ``L_a . S_b`` and for ``e_b > e_a`` is ``U_b . S_a``. The
    tendon's term only reaches the variables up to each run's end.
    """
    (d_base, d_lengths, d_modes, d_n_modes, d_dof_start, d_rest_twists, d_after, d_mass_per_length, d_dof_element, d_com_element, d_com_point, d_link_masses, d_hole_element, d_hole_point, d_run_start, d_run_end, d_tendon_pulley_dofs, d_tendon_pulley_arms, d_hole_friction, d_dof_law) = d  # the layout's arrays, once (each field access costs a reference count)
    n = q.shape[0]
    n_el = d_lengths.shape[0]
    n_holes = d_hole_element.shape[0]
    o1 = n_el * 6
    o2 = o1 + n_el * 16
    o3 = o2 + n_el * 16
    o4 = o3 + 6 * n
    o5 = o4 + n_el * 6
    o6 = o5 + n_el * 3
    o7 = o6 + n_el * 9
    o8 = o7 + n_el * 6
    o9 = o8 + 3 * n
    o10 = o9 + n_el * 8
    o11 = o10 + n
    o12 = o11 + 6 * n
    o13 = o12 + 6 * n
    o14 = o13 + 6 * n
    o15 = o14 + 3 * n_holes
    xis = buf[0:o1].reshape(n_el, 6)
    bases = buf[o1:o2].reshape(n_el, 4, 4)
    tips = buf[o2:o3].reshape(n_el, 4, 4)
    cols = buf[o3:o4].reshape(6, n)
    wb = buf[o4:o5].reshape(n_el, 6)
    fb = buf[o5:o6].reshape(n_el, 3)
    phib = buf[o6:o7].reshape(n_el, 3, 3)
    wfb = buf[o7:o8].reshape(n_el, 6)
    dj = buf[o8:o9].reshape(3, n)
    fh = buf[o9:o10].reshape(n_el, 8)  # f_k, h_k of each element
    pu = buf[o10:o11]
    low = buf[o11:o12].reshape(n, 6)
    same = buf[o12:o13].reshape(n, 6)
    upp = buf[o13:o14].reshape(n, 6)
    holes = buf[o14:o15].reshape(n_holes, 3)
    sv = buf[o15:o15 + 400]
    d_spent = buf[o15 + 400:o15 + 400 + n]  # capstan: d(sum of mu theta so far)/dq
    tmp, tmp2, tcol = sv[8:14], sv[14:20], sv[20:26]
    zero3, p, force, u, vi, vj = sv[26:29], sv[29:32], sv[32:35], sv[35:38], sv[38:41], sv[41:44]
    wl, mom, cvec, wloc = sv[44:50], sv[50:53], sv[53:59], sv[59:65]
    current = sv[71:87].reshape(4, 4)
    ws = sv[87:123].reshape(6, 6)
    ss = sv[123:147].reshape(4, 6)
    dmom = sv[147:165].reshape(3, 6)
    d2mom = sv[165:273].reshape(3, 6, 6)
    dvec = sv[273:291].reshape(6, 3)
    rod_scratch = sv[291:321]
    g = sv[321:337].reshape(4, 4)
    xiv, fv, hv, pi, pj = sv[337:343], sv[343:347], sv[347:351], sv[351:354], sv[354:357]
    t2 = sv[357:369].reshape(2, 6)
    gravity, lfv, lmv = sv[369:372], sv[372:375], sv[375:378]
    chan, wv = sv[378:381], sv[381:384]
    for i in range(3):
        gravity[i] = gravity_in[i] * gravity_scale
    for i in range(3):
        zero3[i] = 0.0
    for e in range(n_el):
        for i in range(6):
            wb[e, i] = 0.0
            wfb[e, i] = 0.0
        for i in range(3):
            fb[e, i] = 0.0
            for j in range(3):
                phib[e, i, j] = 0.0
    forward_into(d, q, xis, bases, tips, cols, fh, sv)

    for i in range(n):
        r[i] = 0.0
    if tangent:
        for i in range(n):
            for j in range(n):
                a_out[i, j] = 0.0

    # tendon
    for k in range(n_holes):
        _point_of(d_base, tips, d_hole_element[k], d_hole_point, k, p)
        for i in range(3):
            holes[k, i] = p[i]
    # capstan friction in the holes (softrigid.mechanics.capstan): each run its own tension
    friction = _capstan.has_friction(d_hole_friction)
    spent = 0.0
    if friction and tangent:
        for i in range(n):
            d_spent[i] = 0.0
    for k in range(d_run_start.shape[0]):
        i_, j_ = d_run_start[k], d_run_end[k]
        ei, ej = d_hole_element[i_], d_hole_element[j_]
        for i in range(3):
            pi[i] = holes[i_, i]
            pj[i] = holes[j_, i]
            u[i] = pj[i] - pi[i]
        dist = np.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
        for i in range(3):
            u[i] /= dist
        t_run = tension
        if friction:
            _capstan.channel_axis(d_base, tips, ei, chan)
            spent += d_hole_friction[i_] * _capstan.wrap_angle(chan, u, wv)
            t_run = tension * np.exp(-spent)
        for i in range(3):
            force[i] = -t_run * u[i]
        _add_force(ej, pj, force, zero3, wb, fb, phib)
        for i in range(3):
            force[i] = t_run * u[i]
        _add_force(ei, pi, force, zero3, wb, fb, phib)
        if tangent and ej >= 0:
            # only the variables up to the run's end move its holes apart
            nb = d_dof_start[ej] + d_n_modes[ej]
            for b in range(nb):
                eb = d_dof_element[b]
                for i in range(3):
                    vi[i] = 0.0
                point_velocity(cols, b, pj, vj)
                if eb <= ei:
                    point_velocity(cols, b, pi, vi)
                for i in range(3):
                    dj[i, b] = vj[i] - vi[i]
                pu[b] = u[0] * dj[0, b] + u[1] * dj[1, b] + u[2] * dj[2, b]
            c = t_run / dist
            for a in range(nb):
                for b in range(a, nb):
                    dd = dj[0, a] * dj[0, b] + dj[1, a] * dj[1, b] + dj[2, a] * dj[2, b]
                    v = c * (dd - pu[a] * pu[b])
                    a_out[a, b] -= v
                    if b != a:
                        a_out[b, a] -= v
            if friction:  # the entry wrap, then T_k dl_k/dq (dE_k/dq)^T
                _capstan.add_wrap_derivative(chan, u, wv, dist, dj, cols, d_dof_element, ei, nb,
                                             d_hole_friction[i_], d_spent)
                for a in range(nb):
                    v = t_run * pu[a]
                    for b in range(nb):
                        a_out[a, b] += v * d_spent[b]
        if friction:  # the exit wrap, into the next link's channel
            _capstan.channel_axis(d_base, tips, ej, chan)
            spent += d_hole_friction[j_] * _capstan.wrap_angle(chan, u, wv)
            if tangent and ej >= 0:
                _capstan.add_wrap_derivative(chan, u, wv, dist, dj, cols, d_dof_element, ej, nb,
                                             d_hole_friction[j_], d_spent)
    for k in range(d_tendon_pulley_dofs.shape[0]):
        r[d_tendon_pulley_dofs[k]] += tension * d_tendon_pulley_arms[k]

    has_gravity = gravity[0] != 0.0 or gravity[1] != 0.0 or gravity[2] != 0.0
    if has_gravity:
        for k in range(d_com_element.shape[0]):
            if d_link_masses[k] != 0.0:
                _point_of(d_base, tips, d_com_element[k], d_com_point, k, p)
                for i in range(3):
                    force[i] = d_link_masses[k] * gravity[i]
                _add_force(d_com_element[k], p, force, zero3, wb, fb, phib)

    has_follower = False
    for k in range(load_elem.shape[0]):
        el = load_elem[k]
        if el < 0:
            continue
        _point_of(d_base, tips, el, load_point, k, p)
        for i in range(3):
            lfv[i] = load_force[k, i] * load_scale
            lmv[i] = load_moment[k, i] * load_scale
        if load_follower[k]:
            has_follower = True
            rot = tips[el]
            for i in range(3):
                wl[i] = rot[i, 0] * lmv[0] + rot[i, 1] * lmv[1] + rot[i, 2] * lmv[2]
                wl[3 + i] = rot[i, 0] * lfv[0] + rot[i, 1] * lfv[1] + rot[i, 2] * lfv[2]
            _cross(p, wl[3:], tmp)
            for i in range(3):
                wl[i] += tmp[i]
            for i in range(6):
                wb[el, i] += wl[i]
                wfb[el, i] += wl[i]
        else:
            _add_force(el, p, lfv, lmv, wb, fb, phib)

    # rod weight: mass rho A l at the centroid c = P_e m(xi_e) / l (exact)
    if has_gravity:
        for e in range(n_el):
            if d_mass_per_length[e] == 0.0:
                continue
            for i in range(6):
                xiv[i] = xis[e, i]
            xi = xiv
            s0 = d_dof_start[e]
            ne = d_n_modes[e]
            x = d_lengths[e]
            _rod_moment(xi, x, mom, dmom, d2mom, rod_scratch, 2 if tangent else 1,
                        d_modes[e, ne - 1] >= 3)
            be = bases[e]
            for i in range(3):
                force[i] = d_mass_per_length[e] * x * gravity[i]
                p[i] = (be[i, 0] * mom[0] + be[i, 1] * mom[1] + be[i, 2] * mom[2]) / x + be[i, 3]
            if e > 0:
                _add_force(e - 1, p, force, zero3, wb, fb, phib)
            for ma in range(ne):
                mode = d_modes[e, ma]
                acc = 0.0
                for i in range(3):
                    dvec[ma, i] = (be[i, 0] * dmom[0, mode] + be[i, 1] * dmom[1, mode] + be[i, 2] * dmom[2, mode]) / x
                    acc += dvec[ma, i] * force[i]
                r[s0 + ma] += acc
            if not tangent:
                continue
            for i in range(3):  # F in the element's base frame
                p[i] = force[0] * be[0, i] + force[1] * be[1, i] + force[2] * be[2, i]
            for ma in range(ne):
                # d_a x F
                tmp[0] = dvec[ma, 1] * force[2] - dvec[ma, 2] * force[1]
                tmp[1] = dvec[ma, 2] * force[0] - dvec[ma, 0] * force[2]
                tmp[2] = dvec[ma, 0] * force[1] - dvec[ma, 1] * force[0]
                for b in range(s0):
                    v = tmp[0] * cols[0, b] + tmp[1] * cols[1, b] + tmp[2] * cols[2, b]
                    a_out[s0 + ma, b] += v
                    a_out[b, s0 + ma] += v
                for mb in range(ne):
                    acc = 0.0
                    for i in range(3):
                        acc += p[i] * d2mom[i, d_modes[e, ma], d_modes[e, mb]]
                    a_out[s0 + ma, s0 + mb] += acc / x

    # suffix sums and the tip-attached forces
    for e in range(n_el - 2, -1, -1):
        for i in range(6):
            wb[e, i] += wb[e + 1, i]
            wfb[e, i] += wfb[e + 1, i]
        for i in range(3):
            fb[e, i] += fb[e + 1, i]
            for j in range(3):
                phib[e, i, j] += phib[e + 1, i, j]
    for a in range(n):
        ea = d_dof_element[a]
        acc = 0.0
        for i in range(6):
            acc += cols[i, a] * wb[ea, i]
        r[a] += acc
    if not tangent:
        return
    # per variable a (element ea): with m = ea the points-move term (c) is z_a . S_b,
    # z_a = [Phi^T w_a - tr(Phi) w_a; -(w_a x F)]; (a) adds ad*(S_a) W . S_b for e_b < e_a;
    # the followers (d) subtract ad*(S_a) W_f . S_b. With m = e_b > e_a, (c) is
    # w_a . y_b, y_b = Phi w_b - tr(Phi) w_b - F x v_b, and (d) is +ad*(S_b) W_f . S_a.
    for a in range(n):
        ea = d_dof_element[a]
        for i in range(6):
            wl[i] = cols[i, a]
        tr = phib[ea, 0, 0] + phib[ea, 1, 1] + phib[ea, 2, 2]
        for i in range(3):
            z = phib[ea, 0, i] * wl[0] + phib[ea, 1, i] * wl[1] + phib[ea, 2, i] * wl[2] - tr * wl[i]
            y = phib[ea, i, 0] * wl[0] + phib[ea, i, 1] * wl[1] + phib[ea, i, 2] * wl[2] - tr * wl[i]
            same[a, i] = z
            upp[a, i] = y
            upp[a, 3 + i] = 0.0
        f0, f1, f2 = fb[ea, 0], fb[ea, 1], fb[ea, 2]
        same[a, 3] = -(wl[1] * f2 - wl[2] * f1)
        same[a, 4] = -(wl[2] * f0 - wl[0] * f2)
        same[a, 5] = -(wl[0] * f1 - wl[1] * f0)
        # - F x v
        upp[a, 0] -= f1 * wl[5] - f2 * wl[4]
        upp[a, 1] -= f2 * wl[3] - f0 * wl[5]
        upp[a, 2] -= f0 * wl[4] - f1 * wl[3]
        if has_follower:
            _coad_row(wl, wfb, ea, t2, 1, 1.0)
            for i in range(6):
                same[a, i] -= t2[1, i]
                upp[a, i] += t2[1, i]
        _coad_row(wl, wb, ea, t2, 0, 1.0)
        for i in range(6):
            low[a, i] = same[a, i] + t2[0, i]
    for a in range(n):
        ea = d_dof_element[a]
        for b in range(n):
            eb = d_dof_element[b]
            if eb < ea:
                acc = 0.0
                for i in range(6):
                    acc += low[a, i] * cols[i, b]
            elif eb == ea:
                acc = 0.0
                for i in range(6):
                    acc += same[a, i] * cols[i, b]
            else:
                acc = 0.0
                for i in range(6):
                    acc += upp[b, i] * cols[i, a]
            a_out[a, b] += acc
    # (b) same element
    for e in range(n_el):
        _adjoint_transpose_apply(bases[e], wb[e], wloc)
        s0 = d_dof_start[e]
        for i in range(6):
            xiv[i] = xis[e, i]
        for i in range(4):
            fv[i] = fh[e, i]
            hv[i] = fh[e, 4 + i]
        x = d_lengths[e]
        _contracted_dt_rows(xiv, wloc, ws, tmp)
        for mb in range(d_n_modes[e]):
            _contracted_dt_mode(xiv, d_modes[e, mb], x, fv, hv, cvec, ws, ss, tmp)
            for ma in range(d_n_modes[e]):
                a_out[s0 + ma, s0 + mb] += cvec[d_modes[e, ma]]


@_kernel
def _pose_and_length(d, q, tip_element, tip_offset, pose, buf):
    """Fingertip pose ``pose`` (4, 4) (``tips[tip_element] @ tip_offset``, palm frame) at
    element variables ``q`` (m,); returns the tendon length (m, up to a constant: the
    straight runs minus the pulley terms, as :func:`softrigid.mechanics.statics.tendon_length`).
    ``buf``: :func:`_workspace_size` floats."""
    n = q.shape[0]
    n_el = d.lengths.shape[0]
    o1 = n_el * 6
    o2 = o1 + n_el * 16
    o3 = o2 + n_el * 16
    o4 = o3 + 6 * n
    o5 = o4 + n_el * 8
    xis = buf[0:o1].reshape(n_el, 6)
    bases = buf[o1:o2].reshape(n_el, 4, 4)
    tips = buf[o2:o3].reshape(n_el, 4, 4)
    cols = buf[o3:o4].reshape(6, n)
    fh = buf[o4:o5].reshape(n_el, 8)
    sv = buf[o5:o5 + 400]
    forward_into(d, q, xis, bases, tips, cols, fh, sv)
    frame = d.base if tip_element < 0 else tips[tip_element]
    mul44(frame, tip_offset, pose)
    return tendon_length_of(d, q, tips, sv[351:354], sv[354:357])


@_kernel
def tendon_length_of(d, q, tips, pi, pj):
    """The tendon length (m, up to a constant: the straight runs minus the pulley terms, as
    :func:`softrigid.mechanics.statics.tendon_length`) at element variables ``q`` (m,) whose
    element tip poses are ``tips`` (E, 4, 4); ``pi``, ``pj`` (3,) scratch."""
    length = 0.0
    for k in range(d.run_start.shape[0]):
        _point_of(d.base, tips, d.hole_element[d.run_start[k]], d.hole_point, d.run_start[k], pi)
        _point_of(d.base, tips, d.hole_element[d.run_end[k]], d.hole_point, d.run_end[k], pj)
        length += np.sqrt((pj[0] - pi[0]) ** 2 + (pj[1] - pi[1]) ** 2 + (pj[2] - pi[2]) ** 2)
    for k in range(d.tendon_pulley_dofs.shape[0]):
        length -= q[d.tendon_pulley_dofs[k]] * d.tendon_pulley_arms[k]
    return length


def tendon_length(state: KinematicState) -> float:
    """:func:`softrigid.mechanics.statics.tendon_length` (m) of one state (``q`` (n,)), compiled."""
    return float(tendon_length_of(state.chain.layout, np.ascontiguousarray(state.q_elements),
                                np.ascontiguousarray(state.element_tips), np.empty(3), np.empty(3)))


@njit(parallel=True, cache=True)
def evaluate_batch(d, q, tension, gravity, load_elem, load_point, load_force, load_moment, load_follower,
                   tangent):
    """Residual (B, n) and tangent (B, n, n) of B problems, in parallel.

    Forces of tendon, gravity and loads only, on the element variables (the elastic
    term is the driver evaluator's, :func:`statics_member`). ``q`` (B, m), ``tension``
    (B,), ``gravity`` (B, 3), loads: ``load_elem`` (L,), ``load_point`` (L, 3) in the element-tip frame,
    ``load_force``/``load_moment`` (B, L, 3), ``load_follower`` (L,).
    """
    batch, n = q.shape
    r = np.zeros((batch, n))
    a = np.zeros((batch, n, n))
    for k in prange(batch):
        load_forces(d, q[k], tension[k], gravity[k], load_elem, load_point, load_force[k],
                  load_moment[k], load_follower, tangent, r[k], a[k])
    return r, a




# ----------------------------------------------------------------------------- the driver's evaluator
@njit(cache=True)
def statics_member(data, k, q, lam, r, a):
    """Residual and tangent of member ``k`` at ``q`` (n,) and load factor ``lam``: the
    compiled evaluator of :func:`softrigid.mechanics.driver.drive` for the statics.

    ``data`` = (layout, tension (B,), gravity (B, 3), kscale (B, n), load_elem (L,),
    load_point (L, 3), load_force (B, L, 3), load_moment (B, L, 3), load_follower (L,),
    reduction (m, n) or (0, 0), stiffness (n, n), rest_q (n,)). The elastic term is
    ``-kscale_a K_ab (q_b - q*_b)`` in the generalized coordinates; the other forces are
    evaluated on the element variables ``reduction @ q`` and mapped back by its transpose.
    """
    ws = np.empty(_member_workspace_size(data))
    _member_into(data, k, q, lam, r, a, ws)


@_kernel
def statics_member_ws(data, k, q, lam, r, a):
    """:func:`statics_member` with its workspace carried in the data, ``data[12]``
    (:func:`_member_workspace_size` floats; one per thread): no allocation, and no
    reference counting, per evaluation."""
    _member_into(data[:12], k, q, lam, r, a, data[12])  # (statics_member's data: one specialisation of both)


@_kernel
def _member_workspace_size(data):
    d, red = data[0], data[9]
    m = d.dof_element.shape[0]
    size = _workspace_size(d.lengths.shape[0], m, d.hole_element.shape[0])
    return size + (m * (m + 2) + red.shape[1] if red.shape[0] else 0)


@_kernel
def _member_into(data, k, q, lam, r, a, ws):
    """:func:`statics_member` in the workspace ``ws`` (:func:`_member_workspace_size` floats)."""
    d, tension, gravity, kscale, load_elem, load_point = data[0], data[1], data[2], data[3], data[4], data[5]
    load_force, load_moment, follower, red, stiff, rest_q = data[6], data[7], data[8], data[9], data[10], data[11]
    n = q.shape[0]
    m = red.shape[0]
    size = _workspace_size(d.lengths.shape[0], d.dof_element.shape[0], d.hole_element.shape[0])
    buf = ws[:size]
    if m == 0:
        _evaluate_into(d, q, tension[k] * lam, gravity[k], lam, load_elem, load_point, load_force[k], load_moment[k],
                       lam, follower, True, r, a, buf)
    else:
        qe = ws[size:size + m]
        re = ws[size + m:size + 2 * m]
        ae = ws[size + 2 * m:size + 2 * m + m * m].reshape(m, m)
        row = ws[size + 2 * m + m * m:size + 2 * m + m * m + n]
        for i in range(m):
            acc = 0.0
            for j in range(n):
                acc += red[i, j] * q[j]
            qe[i] = acc
        _evaluate_into(d, qe, tension[k] * lam, gravity[k], lam, load_elem, load_point, load_force[k],
                       load_moment[k], lam, follower, True, re, ae, buf)
        # r = P^T re, a = P^T ae P (P = reduction), ae P formed row by row
        for i in range(n):
            acc = 0.0
            for j in range(m):
                acc += red[j, i] * re[j]
            r[i] = acc
            for j in range(n):
                a[i, j] = 0.0
        for l in range(m):
            for j in range(n):
                acc = 0.0
                for c in range(m):
                    acc += ae[l, c] * red[c, j]
                row[j] = acc
            for i in range(n):
                pli = red[l, i]
                if pli != 0.0:
                    for j in range(n):
                        a[i, j] += pli * row[j]
    law = d.dof_law
    for i in range(n):
        if m == 0 and law[i] == 1:  # a Neo-Hookean stretch (K diagonal there): statics._neo_hookean
            kii = kscale[k, i] * stiff[i, i]
            lam = q[i] / rest_q[i]
            if lam > 0.0:
                r[i] -= kii * rest_q[i] * (lam - 1.0 / (lam * lam)) / 3.0
                a[i, i] -= kii * (1.0 + 2.0 / (lam * lam * lam)) / 3.0
            else:
                r[i] = np.nan
            continue
        acc = 0.0
        for j in range(n):
            kij = kscale[k, i] * stiff[i, j]
            acc += kij * (q[j] - rest_q[j])
            a[i, j] -= kij
        r[i] -= acc


def _this_module():
    import sys

    return sys.modules[__name__]


def _bind(function, name: str, bound: dict, calls: dict):
    """The source of a driver function, compiled again with some of its function
    parameters bound to module-level compiled functions (``bound``: parameter -> function;
    ``calls``: call text -> its replacement). The algorithm is the driver's own text;
    only its signature changes. Function-typed arguments are avoided because numba's
    disk cache cannot save an index holding them once an earlier process wrote it
    (``ReferenceError: underlying object has vanished``).

    numba's disk cache checks only the file of the function it compiles (here the
    driver's), not the files of the functions it calls: the name carries a digest of
    this module's and the driver's source, so that a change to either compiles the
    bound driver again instead of loading the previous kernel from the cache."""
    import hashlib
    import inspect
    import textwrap

    digest = hashlib.sha1((inspect.getsource(_driver) + inspect.getsource(_this_module())).encode()).hexdigest()
    name = f"{name}_{digest[:12]}"

    source = textwrap.dedent(inspect.getsource(function))
    header = source[: source.index(":\n") + 2]
    params = header[header.index("(") + 1: header.rindex(")")].split(",")
    kept = [q.strip() for q in params if q.strip() not in bound]
    source = f"def {name}({', '.join(kept)}):\n" + source[len(header):]
    for old, new in calls.items():
        if old not in source:  # pragma: no cover - the driver's text changed
            raise AssertionError(f"the driver no longer calls {old!r}")
        source = source.replace(old, new)
    first_line = inspect.getsourcelines(function)[1]
    namespace = dict(vars(_driver), scaled_norm=scaled_norm, gauss_solve=gauss_solve, **bound)
    # keep the driver's file and line numbers, so that tracebacks and numba's cache point at it
    exec(compile("\n" * (first_line - 1) + source, _driver.__file__, "exec"), namespace)
    return namespace[name]


scaled_norm = njit(cache=True, nogil=True, _nrt=False)(_driver.scaled_norm)
gauss_solve = njit(cache=True, nogil=True, _nrt=False)(_driver.gauss_solve)
drive = njit(cache=True, nogil=True)(_bind(_driver.drive, "drive_statics",
                                           {"evaluate": statics_member, "linsolve": gauss_solve}, {}))
"""The driver compiled with the statics evaluator and the small dense solver bound:
``drive(data, member, x, scale, settings, r, a)``."""
_drive_chunk = njit(cache=True, nogil=True)(_bind(
    _driver.drive_batch, "drive_batch_statics", {"drive_one": drive, "evaluate": None, "linsolve": None},
    {"drive_one(evaluate, linsolve, data,": "drive_one(data,"}))
drive_ws = njit(cache=True, nogil=True)(_bind(_driver.drive, "drive_statics_ws",
                                              {"evaluate": statics_member_ws, "linsolve": gauss_solve}, {}))
"""As :data:`drive`, for ``data`` with a workspace appended (see :func:`statics_member_ws`)."""
_drive_chunk_ws = njit(cache=True, nogil=True)(_bind(
    _driver.drive_batch, "drive_batch_statics_ws", {"drive_one": drive_ws, "evaluate": None, "linsolve": None},
    {"drive_one(evaluate, linsolve, data,": "drive_one(data,"}))


def _with_workspace(data):
    """``data`` with a fresh workspace appended (one per thread)."""
    return tuple(data) + (np.empty(_member_workspace_size(data)),)


def drive_batch(data, x, scale, settings, first=0, threads=None):
    """The compiled :func:`softrigid.mechanics.driver.drive_batch` of the statics, its
    members split in contiguous chunks over ``threads`` threads (default: the machine's
    cores; the kernel releases the GIL). The members are independent: the result does
    not depend on the number of threads.

    One member runs :func:`softrigid.mechanics.driver.drive` interpreted with the compiled
    evaluator and solver (:func:`statics_member`, :func:`gauss_solve`: the contact solver's
    arrangement, the same numbers): a 61-step closing sweep of a paper finger then takes
    0.09 s instead of 0.055 s (CPU, measured), and a command that solves one member at a
    time (``close``, the demo's sweeps) does not compile the driver (about 20 s of a first
    run's compilation on two cores); batches still run it compiled."""
    batch = x.shape[0]
    if batch == 1:
        return _driver.drive_batch(_driver.drive, statics_member, gauss_solve, data, x, scale, settings, first)
    if batch < 16 or threads == 1:
        return _drive_chunk_ws(_with_workspace(data), x, scale, settings, first)
    import os
    from concurrent.futures import ThreadPoolExecutor

    threads = max(1, min(threads or os.cpu_count() or 1, batch // 8 or 1))
    if threads == 1:
        return _drive_chunk_ws(_with_workspace(data), x, scale, settings, first)
    bounds = np.linspace(0, batch, threads + 1).astype(np.int64)
    with ThreadPoolExecutor(threads) as pool:
        parts = list(pool.map(lambda i: _drive_chunk_ws(_with_workspace(data), x[bounds[i]:bounds[i + 1]],
                                                        scale[bounds[i]:bounds[i + 1]], settings, first + bounds[i]),
                              range(threads)))
    return tuple(np.concatenate([p[j] for p in parts]) for j in range(7))


# ----------------------------------------------------------------------------- design sweeps
def _pick(a, k):  # noqa: D401 - compiled inline below
    return a[k if a.shape[0] > 1 else 0]


_pick = njit(cache=True, inline="always")(_pick)


@njit(cache=True, nogil=True)
def _sweep_chunk(shared, stacked, red, tensions, gravity, settings, lo, hi, q_out, converged, iterations, tip_out,
                 travel):
    """Designs ``lo, ..., hi - 1`` of :func:`sweep_designs`, each swept along its tensions
    from its rest shape (the one driver, bound to :func:`statics_member`). From the third
    step on, Newton starts from the secant prediction ``q_s + c (q_s - q_{s-1})``, ``c``
    the ratio of the tension increments (if that fails, from ``q_s``). ``shared``: the topology's integer arrays and the tip
    element; ``stacked``: per-design arrays with a leading axis of B or 1 (shared)."""
    (modes, n_modes, dof_start, dof_element, com_element, hole_element, run_start, run_end, pulley_dofs, dof_law,
     tip_element) = shared
    (base, lengths, rest_twists, after, mass_per_length, com_point, link_masses, hole_point, pulley_arms, hole_friction,
     stiffness, rest_q, scale, tip_offset) = stacked
    n = rest_q.shape[1]
    m = dof_element.shape[0]
    steps = tensions.shape[1]
    tol = settings[0]
    tension1 = np.zeros(1)
    gravity1 = np.zeros((1, 3))
    for i in range(3):
        gravity1[0, i] = gravity[i]
    kscale1 = np.ones((1, n))
    load_elem = np.zeros(0, dtype=np.int64)
    load_point = np.zeros((0, 3))
    load_zero = np.zeros((1, 0, 3))
    follower = np.zeros(0, dtype=np.bool_)
    r = np.empty(n)
    a = np.empty((n, n))
    x = np.empty(n)
    qe = np.empty(m)
    ws = np.empty(_workspace_size(lengths.shape[1], m, hole_element.shape[0]))
    pose = np.empty((4, 4))
    x_last = np.empty(n)
    member_ws = np.empty(ws.shape[0] + (m * (m + 2) + n if red.shape[0] else 0))
    for k in range(lo, hi):
        d = ChainLayout(_pick(base, k), _pick(lengths, k), modes, n_modes, dof_start, _pick(rest_twists, k),
                        _pick(after, k), _pick(mass_per_length, k), dof_element, com_element, _pick(com_point, k),
                        _pick(link_masses, k), hole_element, _pick(hole_point, k), run_start, run_end, pulley_dofs,
                        _pick(pulley_arms, k), _pick(hole_friction, k), dof_law)
        rest = _pick(rest_q, k)
        sc = _pick(scale, k)
        offset = _pick(tip_offset, k)
        data = (d, tension1, gravity1, kscale1, load_elem, load_point, load_zero, load_zero, follower, red,
                _pick(stiffness, k), rest, member_ws)
        for i in range(n):
            x[i] = rest[i]
        to_elements(red, x, qe)
        length0 = _pose_and_length(d, qe, tip_element, offset, pose, ws)
        row = _pick(tensions, k)
        for s in range(steps):
            tension1[0] = row[s]
            for i in range(n):
                x_last[i] = x[i]
            if s >= 2 and row[s - 1] != row[s - 2]:  # secant predictor along the tension
                c = (row[s] - row[s - 1]) / (row[s - 1] - row[s - 2])
                for i in range(n):
                    x[i] += c * (x[i] - q_out[k - lo, s - 2, i])
            lam, its, _, status, _ = drive_ws(data, 0, x, sc, settings, r, a)
            if status != 0 and s >= 2:  # the prediction failed: from the last solution, as a plain warm start
                for i in range(n):
                    x[i] = x_last[i]
                lam, its2, _, status, _ = drive_ws(data, 0, x, sc, settings, r, a)
                its += its2
            finite = True
            for i in range(n):
                finite = finite and np.isfinite(x[i])
                q_out[k - lo, s, i] = x[i]
            converged[k - lo, s] = status == 0 and scaled_norm(r, sc) <= tol and finite
            iterations[k - lo, s] = its
            to_elements(red, x, qe)
            travel[k - lo, s] = length0 - _pose_and_length(d, qe, tip_element, offset, tip_out[k - lo, s], ws)


@_kernel
def to_elements(red, q, out):
    """out (m,) = reduction @ q, or q itself without a reduction ((0, 0))."""
    if red.shape[0] == 0:
        for i in range(q.shape[0]):
            out[i] = q[i]
        return
    for i in range(red.shape[0]):
        acc = 0.0
        for j in range(q.shape[0]):
            acc += red[i, j] * q[j]
        out[i] = acc


def sweep_designs(shared, stacked, red, tensions, gravity, settings, threads=None):
    """Run :func:`_sweep_chunk` over B designs in contiguous chunks on ``threads``
    threads (default: the machine's cores; the kernel releases the GIL). Returns
    ``q`` (B, S, n), ``converged`` (B, S), ``iterations`` (B, S), ``tip`` (B, S, 4, 4),
    ``travel`` (B, S); the designs are independent, so the result does not depend on
    the number of threads."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    batch = max(stacked[i].shape[0] for i in range(len(stacked)))
    batch = max(batch, tensions.shape[0])
    steps, n = tensions.shape[1], stacked[10].shape[1]
    q = np.empty((batch, steps, n))
    converged = np.zeros((batch, steps), dtype=np.bool_)
    iterations = np.zeros((batch, steps), dtype=np.int64)
    tip = np.empty((batch, steps, 4, 4))
    travel = np.empty((batch, steps))
    threads = max(1, min(threads or os.cpu_count() or 1, batch))

    def run(lo, hi):
        _sweep_chunk(shared, stacked, red, tensions, gravity, settings, lo, hi, q[lo:hi], converged[lo:hi],
                     iterations[lo:hi], tip[lo:hi], travel[lo:hi])

    if threads == 1:
        run(0, batch)
    else:
        # chunks smaller than the threads' share, so that a thread that meets slow designs is helped
        bounds = np.unique(np.linspace(0, batch, 8 * threads + 1).astype(np.int64))
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(lambda i: run(bounds[i], bounds[i + 1]), range(len(bounds) - 1)))
    return q, converged, iterations, tip, travel


# ----------------------------------------------------------------------------- stability
@njit(cache=True, nogil=True)
def _symmetry_chunk(kt):
    """(max |kt|, max |kt - kt^T|, all finite) of a chunk of matrices (B, n, n)."""
    big, skew, finite = 0.0, 0.0, True
    n = kt.shape[1]
    for k in range(kt.shape[0]):
        for i in range(n):
            for j in range(n):
                v = kt[k, i, j]
                if not np.isfinite(v):
                    finite = False
                big = max(big, abs(v))
                skew = max(skew, abs(v - kt[k, j, i]))
    return big, skew, finite


@njit(cache=True, nogil=True)
def _symmetric_min_eig_chunk(kt, out):
    """out[k] = smallest eigenvalue of the symmetric part of kt[k] (n, n) (LAPACK's syevd)."""
    n = kt.shape[1]
    s = np.empty((n, n))
    for k in range(kt.shape[0]):
        for i in range(n):
            for j in range(n):
                s[i, j] = 0.5 * (kt[k, i, j] + kt[k, j, i])
        out[k] = np.linalg.eigvalsh(s)[0] if n else 0.0


def min_symmetric_eigenvalues(kt, threads=None):
    """Smallest eigenvalue of each of B tangent stiffnesses ``kt`` (B, n, n), on threads,
    when the batch is symmetric (to the rule of
    :func:`softrigid.mechanics.statics._min_real_eigenvalue`: ``max |kt - kt^T| <= (1e-12
    + 1e-9) max |kt|``) and finite; ``None`` otherwise (the caller's general path)."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    kt = np.ascontiguousarray(kt)
    batch = kt.shape[0]
    threads = max(1, min(threads or os.cpu_count() or 1, batch // 64 or 1))
    bounds = np.linspace(0, batch, threads + 1).astype(np.int64)
    chunks = [kt[bounds[i]:bounds[i + 1]] for i in range(threads)]
    out = np.empty(batch)
    with ThreadPoolExecutor(threads) as pool:
        parts = list(pool.map(_symmetry_chunk, chunks))
        big = max(p[0] for p in parts)
        if not all(p[2] for p in parts) or max(p[1] for p in parts) > 1e-12 * big + 1e-9 * big:
            return None
        list(pool.map(lambda i: _symmetric_min_eig_chunk(chunks[i], out[bounds[i]:bounds[i + 1]]), range(threads)))
    return out
