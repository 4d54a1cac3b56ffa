"""Polynomial (variable-strain) joints: exactness where the field is in the basis, convergence,
and agreement between the two ways of describing the same joint."""

import numpy as np
import pytest

from softrigid.mechanics import kinematics, statics
from softrigid.mechanics.chain import Chain
from softrigid.errors import DesignError
from softrigid.io.design import loads_design
from softrigid.model import Finger, Module, RigidLink, SoftJoint, Tendon

from conftest import ALL_MODES, SECTION, TPU, random_q

L = 0.1
EI = TPU.youngs_modulus * SECTION.second_moment_z


def poly_rod(order, substeps=32, modes=("kx", "ky", "kz")):
    joint = SoftJoint(L, SECTION, TPU, modes, strain_model="polynomial", order=order, substeps=substeps)
    return Chain.from_finger(Finger("rod", (Module(joint, None),), Tendon((0.0001,))))


def test_coefficients_and_energy():
    chain = poly_rod({"kx": 1, "ky": 0, "kz": 3})
    assert chain.dof == 2 + 1 + 4 and chain.n_element_dof == 3 * 32
    # Legendre basis on [0, L]: K is diagonal, Sigma L / (2k + 1)
    k = np.diag(chain.stiffness)
    assert np.allclose(k[3:], EI * L / (2 * np.arange(4) + 1), rtol=1e-14)
    with pytest.raises(DesignError, match="order.px"):
        SoftJoint(L, SECTION, TPU, ("kz",), strain_model="polynomial", order={"px": 2})


def test_pure_moment_arc_is_exact():
    chain = poly_rod(2, substeps=8)
    kappa = 2 * np.pi * 0.4 / L
    eq = statics.solve(chain, loads=[statics.Wrench(chain.tip_frame, moment=[0, 0, kappa * EI])]).raise_if_failed()
    angle = kappa * L
    assert np.allclose(eq.tip_position, [np.sin(angle) / kappa, 2 * np.sin(angle / 2) ** 2 / kappa, 0], atol=1e-12)


@pytest.mark.parametrize("substeps", [8, 16, 32])
def test_linear_end_force_matches_the_discrete_closed_form(substeps):
    # Linear limit, degree-1 curvature field c0 + c1 P1(2X/L - 1), kinematics over M
    # sub-intervals of mean curvature. The generalized forces are g0 = L^2/2 (exact) and
    # g1 = -L^2/6 (1 - 1/M^2) (the sub-interval sum of (L - X) P1 misses h^2/6), K =
    # EI L diag(1, 1/3), so the tip deflection is P (g0^2/K0 + g1^2/K1) =
    # PL^3/3EI (3/4 + (1 - 1/M^2)^2 / 4).
    chain = poly_rod(1, substeps, ("kz",))
    force = 1e-4 * 3 * EI / L**2
    eq = statics.solve(chain, loads=[statics.Wrench(chain.tip_frame, force=[0, force, 0])]).raise_if_failed()
    expected = force * L**3 / (3 * EI) * (0.75 + (1 - 1 / substeps**2) ** 2 / 4)
    assert eq.tip_position[1] == pytest.approx(expected, rel=1e-6)


def test_elastica_converges_with_order_and_substeps():
    force = EI / L**2  # PL^2/EI = 1; Bisshopp-Drucker y/L = 0.30172 (5 digits)
    err = {}
    for order, substeps in [(0, 32), (1, 32), (3, 32), (3, 64)]:
        chain = poly_rod(order, substeps)
        eq = statics.solve(chain, loads=[statics.Wrench(chain.tip_frame, force=[0, force, 0])]).raise_if_failed()
        err[order, substeps] = eq.tip_position[1] / L / 0.30172 - 1
    assert -0.25 < err[0, 32] < -0.18  # degree 0 is one constant-strain piece
    assert abs(err[3, 32]) < 1e-3 and abs(err[3, 64]) < 3e-4
    assert abs(err[1, 32]) < abs(err[0, 32]) / 50


def test_degree_zero_polynomial_equals_one_constant_strain_piece_and_tangent_is_exact():
    poly = Chain.from_finger(Finger("f", tuple(
        Module(SoftJoint(0.01, SECTION, TPU, ALL_MODES, strain_model="polynomial", order=0, substeps=1),
               RigidLink(0.025, 0.005)) for _ in range(2)), Tendon((0.006,))))
    pcs = Chain.from_finger(Finger("f", tuple(
        Module(SoftJoint(0.01, SECTION, TPU, ALL_MODES), RigidLink(0.025, 0.005)) for _ in range(2)), Tendon((0.006,))))
    a = statics.solve(poly, 2.0, (0, -9.81, 0)).raise_if_failed()
    b = statics.solve(pcs, 2.0, (0, -9.81, 0)).raise_if_failed()
    # both solved to 1e-10 rad (curvature x 10 mm): q agrees to ~1e-8 1/m
    assert np.allclose(a.q, b.q, atol=1e-6)
    # tangent of a reduced chain by finite differences (both backends)
    chain = Chain.from_finger(Finger("f", tuple(
        Module(SoftJoint(0.01, SECTION, TPU, ALL_MODES, strain_model="polynomial", order=2, substeps=4),
               RigidLink(0.025, 0.005)) for _ in range(2)), Tendon((0.006,))))
    q = random_q(chain, 20.0, seed=3)
    args = dict(tension=2.0, gravity=(0, -98.1, 0), loads=[statics.Wrench(chain.tip_frame, force=[0.1, 0.2, 0.3])])
    f = statics.generalized_forces(chain, q, tangent=True, **args)
    fd = np.stack([(statics.generalized_forces(chain, q + 1e-6 * e, **args).residual
                    - statics.generalized_forces(chain, q - 1e-6 * e, **args).residual) / 2e-6
                   for e in np.eye(chain.dof)], axis=-1)
    assert np.allclose(f.tangent, fd, atol=1e-7 * np.abs(fd).max())
    r, t = statics.residual_and_tangent(chain, q[None], [2.0], [[0, -98.1, 0]],
                                        [statics.Wrench(chain.tip_frame, force=[0.1, 0.2, 0.3])], backend="compiled")
    # P^T A_e P sums over the element variables in two orders of operations: rounding of
    # ~m eps |A_e| with |A_e| up to ~1e3 |A_q| here
    assert np.allclose(r[0], f.residual, atol=1e-10 * np.abs(f.residual).max())
    assert np.allclose(t[0], f.tangent, atol=1e-10 * np.abs(f.tangent).max())
    # Jacobians in generalized coordinates
    state = kinematics.forward(chain, q)
    jac = state.spatial_jacobian(chain.tip_frame)
    assert jac.shape == (6, chain.dof)


def test_design_file_selects_the_model():
    text = """
    [materials.m]
    youngs_modulus = 2e6
    poisson_ratio = 0.45
    [joints.j]
    material = "m"
    length = 0.02
    section = { shape = "rectangle", width = 0.01, thickness = 0.005 }
    strain_modes = ["kx", "kz", "px", "py"]
    strain_model = "polynomial"
    order = { kz = 3, py = 2 }
    substeps = 20
    [[fingers]]
    name = "f"
    modules = [{ joint = "j" }]
    tendon_offset = 0.002
    """
    joint = loads_design(text).fingers[0].modules[0].joint
    assert joint.mode_orders == {"kx": 0, "kz": 3, "px": 0, "py": 2} and joint.dof == 1 + 4 + 1 + 3
    assert Chain.from_finger(loads_design(text).fingers[0]).n_element_dof == 4 * 20
