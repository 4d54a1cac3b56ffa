"""The SE(3) kernel against independent references: scipy's expm/logm, quadrature,
finite differences, 50-digit mpmath values, and algebraic identities."""

import mpmath as mp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from softrigid.se3 import lie

twists = arrays(np.float64, 6, elements=st.floats(-3.0, 3.0))

# Rotation magnitudes where the kernel has to be careful: near zero (series
# branch), at the series/closed-form switch, near pi (log), and large.
SPECIAL_ANGLES = [0.0, 1e-8, 1e-5, 1e-3, 0.3, lie.SERIES_SWITCH * (1 - 1e-9), lie.SERIES_SWITCH,
                  lie.SERIES_SWITCH * (1 + 1e-9), 2.0, np.pi - 1e-6, np.pi, 5.0, 12.0]


def twist_with_angle(theta, rng):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return np.concatenate([theta * axis, rng.normal(size=3)])


def test_hat_vee_roundtrip_and_bracket():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 6))
    assert np.allclose(lie.vee(lie.hat(a)), a)
    # ad(a) b is the Lie bracket [a^, b^] = a^ b^ - b^ a^
    bracket = lie.hat(a) @ lie.hat(b) - lie.hat(b) @ lie.hat(a)
    assert np.allclose(lie.hat(lie.ad(a) @ b), bracket, atol=1e-13)
    # coad is -ad^T
    assert np.allclose(lie.coad(a), -lie.ad(a).T)


@pytest.mark.parametrize("theta", SPECIAL_ANGLES)
@pytest.mark.parametrize("length", [1.0, 0.01, 0.37])
def test_exp_matches_expm(theta, length):
    rng = np.random.default_rng(int(theta * 1000) % 97)
    xi = twist_with_angle(theta, rng) / length
    ref = scipy.linalg.expm(length * lie.hat(xi))
    got = lie.exp(xi, length)
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * (1 + np.abs(ref).max()))


@given(twists)
@settings(max_examples=200, deadline=None)
def test_exp_property_matches_expm(xi):
    ref = scipy.linalg.expm(lie.hat(xi))
    assert np.allclose(lie.exp(xi), ref, rtol=1e-11, atol=1e-11 * (1 + np.abs(ref).max()))


@pytest.mark.parametrize("theta", [0.0, 1e-8, 1e-5, 0.5, 1.4, 1.6, 3.0, np.pi - 1e-4, np.pi - 1e-7])
def test_log_inverts_exp(theta):
    rng = np.random.default_rng(3)
    xi = twist_with_angle(theta, rng)
    back = lie.log(lie.exp(xi))
    assert np.allclose(back, xi, atol=1e-9 if theta > 3 else 1e-12)


def test_log_matches_logm_and_is_batched():
    rng = np.random.default_rng(4)
    xis = rng.normal(size=(5, 7, 6))
    gs = lie.exp(xis)
    logs = lie.log(gs)
    assert logs.shape == (5, 7, 6)
    for g, x in zip(gs.reshape(-1, 4, 4), logs.reshape(-1, 6)):
        ref = np.real(scipy.linalg.logm(g))
        assert np.allclose(lie.hat(x), ref, atol=1e-10)


def test_log_at_pi_returns_a_valid_twist():
    # A rotation by exactly pi: any of +-axis is valid; exp(log(g)) must give g.
    g = lie.exp(np.array([0.0, np.pi, 0.0, 0.1, 0.2, 0.3]))
    assert np.allclose(lie.exp(lie.log(g)), g, atol=1e-12)


def test_adjoint_identities():
    rng = np.random.default_rng(5)
    g = lie.exp(rng.normal(size=6))
    h = lie.exp(rng.normal(size=6))
    xi = rng.normal(size=6)
    # Ad_g xi^ = g xi^ g^-1
    assert np.allclose(lie.hat(lie.adjoint(g) @ xi), g @ lie.hat(xi) @ np.linalg.inv(g), atol=1e-12)
    # homomorphism, inverse, coadjoint = Ad^-T
    assert np.allclose(lie.adjoint(g @ h), lie.adjoint(g) @ lie.adjoint(h), atol=1e-12)
    assert np.allclose(lie.adjoint_inverse(g), np.linalg.inv(lie.adjoint(g)), atol=1e-12)
    assert np.allclose(lie.coadjoint(g), np.linalg.inv(lie.adjoint(g)).T, atol=1e-12)
    assert np.allclose(lie.inverse(g), np.linalg.inv(g), atol=1e-13)


def _tangent_by_quadrature(xi, length):
    def integrand(s):
        return scipy.linalg.expm(s * lie.ad(xi)).ravel()

    return scipy.integrate.quad_vec(integrand, 0.0, length, epsabs=1e-14, epsrel=1e-13)[0].reshape(6, 6)


@pytest.mark.parametrize("theta", SPECIAL_ANGLES)
def test_tangent_matches_quadrature(theta):
    rng = np.random.default_rng(6)
    length = 0.7
    xi = twist_with_angle(theta, rng) / length
    ref = _tangent_by_quadrature(xi, length)
    got = lie.tangent(xi, length)
    assert np.allclose(got, ref, rtol=1e-10, atol=1e-11 * np.abs(ref).max())


@pytest.mark.parametrize("theta", [0.0, 1e-8, 1e-5, 0.9, 1.5, 2.5, np.pi])
def test_tangent_is_the_derivative_of_exp(theta):
    # d/de exp(X (xi + e d)^) exp(-X xi^) = hat(T(xi, X) d), by central differences.
    rng = np.random.default_rng(7)
    length = 0.4
    xi = twist_with_angle(theta, rng) / length
    d = rng.normal(size=6)
    eps = 1e-6
    dg = (lie.exp(xi + eps * d, length) - lie.exp(xi - eps * d, length)) / (2 * eps)
    fd = lie.vee(dg @ lie.inverse(lie.exp(xi, length)))
    assert np.allclose(lie.tangent(xi, length) @ d, fd, atol=1e-8 * np.abs(fd).max())


@pytest.mark.parametrize("theta", SPECIAL_ANGLES)
def test_tangent_derivative_matches_finite_difference(theta):
    rng = np.random.default_rng(8)
    length = 0.6
    xi = twist_with_angle(theta, rng) / length
    d = rng.normal(size=6)
    eps = 1e-5
    fd = (lie.tangent(xi + eps * d, length) - lie.tangent(xi - eps * d, length)) / (2 * eps)
    got = lie.tangent_derivative(xi, d, length)
    # central differences: truncation ~eps^2 |T'''| and rounding ~1e-16/eps
    assert np.allclose(got, fd, atol=1e-8 * max(1.0, np.abs(fd).max()))


def test_batched_calls_equal_a_loop():
    rng = np.random.default_rng(9)
    xis = rng.normal(size=(4, 3, 6)) * np.array([[[0.0]], [[1e-7]], [[1.0]], [[3.0]]])
    lengths = rng.uniform(0.1, 1.0, size=(4, 3))
    deltas = rng.normal(size=(4, 3, 6))
    e, t, dt = lie.exp(xis, lengths), lie.tangent(xis, lengths), lie.tangent_derivative(xis, deltas, lengths)
    for i in range(4):
        for j in range(3):
            assert np.array_equal(e[i, j], lie.exp(xis[i, j], lengths[i, j]))
            assert np.allclose(t[i, j], lie.tangent(xis[i, j], lengths[i, j]), rtol=0, atol=1e-15)
            assert np.allclose(dt[i, j], lie.tangent_derivative(xis[i, j], deltas[i, j], lengths[i, j]),
                               rtol=0, atol=1e-15)


# ----------------------------------------------------- scalar coefficients, both branches
mp.mp.dps = 50


def _mp_functions():
    c, s = mp.cos, mp.sin
    f = {
        "e2": lambda t: (1 - c(t)) / t**2,
        "e3": lambda t: (t - s(t)) / t**3,
        "f1": lambda t: (4 - 4 * c(t) - t * s(t)) / (2 * t**2),
        "f2": lambda t: (4 * t - 5 * s(t) + t * c(t)) / (2 * t**3),
        "f3": lambda t: (2 - 2 * c(t) - t * s(t)) / (2 * t**4),
        "f4": lambda t: (2 * t - 3 * s(t) + t * c(t)) / (2 * t**5),
    }
    for k in (1, 2, 3, 4):
        f[f"h{k}"] = (lambda g: lambda t: mp.diff(g, t) / t)(f[f"f{k}"])
    return f


@pytest.mark.parametrize("t", [1e-6, 1e-3, 0.1, 0.8, 1.4999, 1.5, 1.5001, 2.2, 4.0, 9.0])
def test_scalar_coefficients_against_mpmath(t):
    ref = _mp_functions()
    x = np.array([t])
    got = dict(zip(["e2", "e3"], lie.exp_coefficients(x)))
    got.update(zip(["f1", "f2", "f3", "f4"], lie.tangent_coefficients(x)))
    got.update(zip(["h1", "h2", "h3", "h4"], lie.tangent_coefficient_slopes(x)))
    for name, value in got.items():
        exact = float(ref[name](mp.mpf(t)))
        # 1e-13 relative: the worst cancellation of a closed form at the switch is ~2e-14
        assert abs(value[0] - exact) <= 1e-13 * abs(exact) + 1e-300, (name, t, value[0], exact)
