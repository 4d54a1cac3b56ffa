"""First moment of a constant-strain rod piece, and its derivatives in the strain.

For a piece of length ``l`` and constant strain ``xi = [k; p]``, the centroid of its
cross-section origins in the piece's base frame is ``m(xi) / l`` with

    m(xi) = int_0^l position(exp(X hat(xi))) dX
          = l^2/2 p + A(theta) k x p + C(theta) (k (k.p) - theta^2 p),

``A = l^3 e3(l theta)``, ``C = l^4 e4(l theta)``, ``e3 = (t - sin t)/t^3``,
``e4 = (t^2/2 - 1 + cos t)/t^4``. The weight of a uniform piece is then a single
force at its centroid, for the piece's own strain as for the rest of the chain:
that is how :mod:`softrigid.mechanics.statics` integrates the gravity of soft joints exactly,
with no quadrature.

Functions of ``theta = |k|`` enter the derivatives through ``A1 = A'/theta`` and
``A2 = A1'/theta`` (likewise ``C``). Below ``t = l theta = 3`` they come from Taylor
series (22 terms, :mod:`softrigid.se3._series`), above from closed forms, whose
cancellation error at ``t = 3`` is below 1e-14 relative (checked in ``tests/test_rod.py``
against mpmath).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _series
from .lie import _polyval_t2, skew

Array = NDArray[np.float64]

ROD_SERIES_SWITCH = 3.0

_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


def _switched(t, closed, table):
    small = t < ROD_SERIES_SWITCH
    t2 = t * t
    if np.all(small):
        return _polyval_t2(t2, table)
    safe = np.where(small, ROD_SERIES_SWITCH, t)
    return np.where(small, _polyval_t2(t2, table), closed(safe, np.cos(safe), np.sin(safe)))


def rod_scalars(t: ArrayLike) -> tuple[Array, ...]:
    """``(e3, e4, D1e3, D2e3, D1e4, D2e4)`` at ``t >= 0``; ``D1 f = f'/t``, ``D2 f = (D1 f)'/t``."""
    t = np.abs(np.asarray(t, dtype=float))
    return (
        _switched(t, lambda t, c, s: (t - s) / t**3, _series._ROD_E3),
        _switched(t, lambda t, c, s: (t * t / 2 - 1 + c) / t**4, _series._ROD_E4),
        _switched(t, lambda t, c, s: (3 * s - t * c - 2 * t) / t**5, _series._ROD_D1E3),
        _switched(t, lambda t, c, s: (t * t * s + 7 * t * c + 8 * t - 15 * s) / t**7, _series._ROD_D2E3),
        _switched(t, lambda t, c, s: (4 - t * t - t * s - 4 * c) / t**6, _series._ROD_D1E4),
        _switched(t, lambda t, c, s: (4 * t * t - t * t * c + 9 * t * s + 24 * c - 24) / t**8, _series._ROD_D2E4),
    )


def first_moment(xi: ArrayLike, length: ArrayLike) -> Array:
    """``m(xi) = int_0^l position(exp(X hat(xi))) dX`` (m^2), ``(..., 6) -> (..., 3)``."""
    return first_moment_derivatives(xi, length, order=0)[0]


def first_moment_derivatives(xi: ArrayLike, length: ArrayLike, order: int = 2):
    """``m`` (..., 3), ``dm/dxi`` (..., 3, 6) and ``d2m/dxi2`` (..., 3, 6, 6), up to ``order``."""
    xi = np.asarray(xi, dtype=float)
    l = np.asarray(length, dtype=float)
    k, p = xi[..., :3], xi[..., 3:]
    th2 = np.einsum("...i,...i->...", k, k)
    e3, e4, d1e3, d2e3, d1e4, d2e4 = rod_scalars(l * np.sqrt(th2))
    a, c = l**3 * e3, l**4 * e4
    kp = np.einsum("...i,...i->...", k, p)
    kxp = np.cross(k, p)
    w = k * kp[..., None] - th2[..., None] * p
    m = (l**2 / 2)[..., None] * p + a[..., None] * kxp + c[..., None] * w
    if order == 0:
        return (m,)
    a1, a2, c1, c2 = l**5 * d1e3, l**7 * d2e3, l**6 * d1e4, l**8 * d2e4
    eye = np.eye(3)
    outer = lambda x, y: x[..., :, None] * y[..., None, :]
    s = lambda x: x[..., None, None]
    kk, pp = skew(k), skew(p)
    dm = np.zeros(xi.shape[:-1] + (3, 6))
    dm[..., :, 3:] = s(l**2 / 2) * eye + s(a) * kk + s(c) * (outer(k, k) - s(th2) * eye)
    dm[..., :, :3] = (s(a1) * outer(kxp, k) - s(a) * pp + s(c1) * outer(w, k)
                      + s(c) * (s(kp) * eye + outer(k, p) - 2 * outer(p, k)))
    if order == 1:
        return m, dm
    x = lambda v: v[..., None, None, None]
    d = np.zeros(xi.shape[:-1] + (3, 6, 6))
    # d2m_i / dp_j dk_l
    kl = k[..., None, None, :]
    kij = outer(k, k) - s(th2) * eye
    d_pk = (x(a1) * kk[..., :, :, None] * kl + x(a) * np.swapaxes(_EPS, 1, 2)
            + x(c1) * kij[..., :, :, None] * kl
            + x(c) * (eye[:, None, :] * k[..., None, :, None] + k[..., :, None, None] * eye[None, :, :]
                      - 2 * eye[:, :, None] * kl))
    d[..., :, 3:, :3] = d_pk
    d[..., :, :3, 3:] = np.swapaxes(d_pk, -1, -2)
    # d2m_i / dk_j dk_l
    kj = k[..., None, :, None]
    pi_ = p[..., :, None, None]
    d_kk = (x(a2) * kxp[..., :, None, None] * kj * kl
            - x(a1) * pp[..., :, None, :] * kj + x(a1) * kxp[..., :, None, None] * eye[None, :, :]
            - x(a1) * pp[..., :, :, None] * kl
            + x(c2) * w[..., :, None, None] * kj * kl
            + x(c1) * (eye[:, None, :] * x(kp) + k[..., :, None, None] * p[..., None, None, :] - 2 * kl * pi_) * kj
            + x(c1) * w[..., :, None, None] * eye[None, :, :]
            + x(c1) * kl * (x(kp) * eye[:, :, None] + k[..., :, None, None] * p[..., None, :, None] - 2 * pi_ * kj)
            + x(c) * (p[..., None, None, :] * eye[:, :, None] + eye[:, None, :] * p[..., None, :, None]
                      - 2 * pi_ * eye[None, :, :]))
    d[..., :, :3, :3] = d_kk
    return m, dm, d
