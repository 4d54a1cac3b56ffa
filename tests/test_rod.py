"""The rod's first moment against quadrature, finite differences and mpmath."""

import mpmath as mp
import numpy as np
import pytest
import scipy.integrate

from softrigid.se3 import lie
from softrigid.se3.rod import ROD_SERIES_SWITCH, first_moment, first_moment_derivatives, rod_scalars


def twist(theta, seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    return np.concatenate([theta * axis / np.linalg.norm(axis), rng.normal(size=3)])


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.5, 2.9, 3.1, 6.0, 11.0])
def test_first_moment_is_the_integral_of_positions(angle):
    length = 0.3
    xi = twist(angle / length, 1)
    ref = scipy.integrate.quad_vec(lambda x: lie.exp(xi, x)[:3, 3], 0.0, length, epsabs=1e-15, epsrel=1e-13)[0]
    assert np.allclose(first_moment(xi, length), ref, rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.5, 2.99, 3.01, 6.0, 11.0])
def test_derivatives_match_finite_differences(angle):
    length = 0.3
    xi = twist(angle / length, 2)
    m, dm, d2m = first_moment_derivatives(xi, length)
    eps = 1e-6
    fd1 = np.stack([(first_moment(xi + eps * e, length) - first_moment(xi - eps * e, length)) / (2 * eps)
                    for e in np.eye(6)], axis=-1)
    fd2 = np.stack([(first_moment_derivatives(xi + eps * e, length, 1)[1]
                     - first_moment_derivatives(xi - eps * e, length, 1)[1]) / (2 * eps) for e in np.eye(6)], axis=-1)
    # central differences: truncation ~ eps^2 |m'''| ~ 1e-12, rounding ~ 1e-16 |m| / eps
    assert np.allclose(dm, fd1, atol=1e-9)
    assert np.allclose(d2m, fd2, atol=1e-8)
    assert np.allclose(d2m, np.swapaxes(d2m, -1, -2), atol=1e-15)


@pytest.mark.parametrize("t", [1e-4, 0.7, 2.9999, ROD_SERIES_SWITCH, 3.0001, 5.0, 20.0])
def test_scalar_functions_against_mpmath(t):
    mp.mp.dps = 50
    e3 = lambda t: (t - mp.sin(t)) / t**3
    e4 = lambda t: (t**2 / 2 - 1 + mp.cos(t)) / t**4
    d1 = lambda f: (lambda t: mp.diff(f, t) / t)
    refs = [e3, e4, d1(e3), d1(d1(e3)), d1(e4), d1(d1(e4))]
    got = rod_scalars(np.array([t]))
    for g, f in zip(got, refs):
        exact = float(f(mp.mpf(t)))
        assert abs(g[0] - exact) <= 2e-14 * abs(exact), (t, g[0], exact)
