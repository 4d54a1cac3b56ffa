"""The capstan friction of the tendon in its holes, compiled: the formulas of
:mod:`softrigid.mechanics.capstan` (the numpy reference, which derives them) as scalar
loops, called from the statics kernel (:func:`softrigid.mechanics.compiled._evaluate_into`).
"""

from __future__ import annotations

import numpy as np
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

from .capstan import WRAP_EPSILON

_kernel = njit(cache=True, _nrt=False)


@_kernel
def has_friction(mu):
    """Whether any hole has a non-zero coefficient (else the frictionless path runs, unchanged)."""
    for k in range(mu.shape[0]):
        if mu[k] != 0.0:
            return True
    return False


@_kernel
def channel_axis(base, tips, elem, out):
    """out (3,) = the local x axis, in the palm frame, of a hole on element ``elem``'s tip
    (-1: on the finger base)."""
    for i in range(3):
        out[i] = base[i, 0] if elem < 0 else tips[elem, i, 0]


@_kernel
def wrap_angle(c, u, w):
    """Wrap angle between unit vectors ``c`` and ``u``; ``w`` (3,) receives ``c x u``."""
    w[0] = c[1] * u[2] - c[2] * u[1]
    w[1] = c[2] * u[0] - c[0] * u[2]
    w[2] = c[0] * u[1] - c[1] * u[0]
    s = np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    return np.arctan2(s, c[0] * u[0] + c[1] * u[1] + c[2] * u[2])


@_kernel
def add_wrap_derivative(c, u, w, dist, dj, cols, dof_element, elem, nb, mu, d_spent):
    """``d_spent[b] += mu d theta / dq_b`` for ``b < nb``: ``d theta = -(omega . w + (c - (c.u) u)
    . dj / dist) / |w|`` (0 where ``|w| <= WRAP_EPSILON``), ``omega`` the angular column of the
    channel's frame (variables of elements up to ``elem``; none for the base, ``elem < 0``)."""
    s = np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    if not s > WRAP_EPSILON or mu == 0.0:
        return
    cu = c[0] * u[0] + c[1] * u[1] + c[2] * u[2]
    a0, a1, a2 = c[0] - cu * u[0], c[1] - cu * u[1], c[2] - cu * u[2]
    f = -mu / s
    for b in range(nb):
        d = (a0 * dj[0, b] + a1 * dj[1, b] + a2 * dj[2, b]) / dist
        if elem >= 0 and dof_element[b] <= elem:
            d += w[0] * cols[0, b] + w[1] * cols[1, b] + w[2] * cols[2, b]
        d_spent[b] += f * d
