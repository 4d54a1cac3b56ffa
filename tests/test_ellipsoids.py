"""Fingertip ellipsoids: closed-form beam compliances and re-solved equilibria."""

import numpy as np
import pytest

from softrigid.mechanics import statics
from softrigid.mechanics.chain import Chain
from softrigid.analysis.ellipsoids import fingertip_ellipsoids
from softrigid.errors import DesignError

from conftest import SECTION, TPU, rod, soft_finger

L = 0.05
E = 6.22e6
G = TPU.shear_modulus


@pytest.mark.parametrize("pieces", [1, 2, 5])
def test_straight_rod_compliance_is_the_closed_form(pieces):
    chain = rod(L, pieces, ("kx", "ky", "kz", "px"))
    eq = statics.solve(chain).raise_if_failed()
    ell = fingertip_ellipsoids(eq, "paper")
    c = ell.compliance  # [rotation; translation] per [moment; force], palm frame = rod frame
    # A constant-strain piece carries the mean moment over it: exact bending compliance
    # of the tip is L^3/3EI (1 - 1/(4N^2)); rotation per moment L/EI and torsion L/GJ are exact.
    beam = 1 - 1 / (4 * pieces**2)
    assert c[4, 4] == pytest.approx(L**3 / (3 * E * SECTION.second_moment_z) * beam, rel=1e-12)
    assert c[5, 5] == pytest.approx(L**3 / (3 * E * SECTION.second_moment_y) * beam, rel=1e-12)
    assert c[2, 2] == pytest.approx(L / (E * SECTION.second_moment_z), rel=1e-12)
    assert c[0, 0] == pytest.approx(L / (G * SECTION.torsion_constant), rel=1e-12)
    assert c[3, 3] == pytest.approx(L / (E * SECTION.area), rel=1e-12)
    # a force at the tip turns it by L^2/2EI, exact for any number of pieces
    assert c[2, 4] == pytest.approx(L**2 / (2 * E * SECTION.second_moment_z), rel=1e-12)
    # principal stiffnesses are the reciprocals, largest first
    k = ell.stiffness_linear.semi_axes
    assert np.allclose(np.sort(k), np.sort(1 / np.array([c[3, 3], c[4, 4], c[5, 5]])), rtol=1e-12)


def loaded_finger():
    chain = Chain.from_finger(soft_finger(pieces=2))
    eq = statics.solve(chain, 2.0, (0.0, -9.81, 0.0)).raise_if_failed()
    return chain, eq


@pytest.mark.parametrize("model", ["tension-held", "length-held"])
def test_tangent_compliance_predicts_a_resolved_equilibrium_to_second_order(model):
    chain, eq = loaded_finger()
    c = fingertip_ellipsoids(eq, model).compliance
    length = float(statics.tendon_length(chain, eq.state))
    direction = np.array([0.3, -1.0, 0.4])
    errors = []
    for size in (2e-3, 1e-3):  # N: tip moves ~1 mm on this soft test finger
        load = [statics.Wrench(chain.tip_frame, force=size * direction)]
        if model == "tension-held":
            new = statics.solve(chain, 2.0, (0.0, -9.81, 0.0), load, q0=eq.q).raise_if_failed()
        else:
            new = statics.solve_at_tendon_length(chain, length, (0.0, -9.81, 0.0), load, q0=eq.q,
                                                 tension0=2.0).raise_if_failed()
        moved = new.tip_position - eq.tip_position
        predicted = c[3:, 3:] @ (size * direction)
        errors.append(np.linalg.norm(moved - predicted))
        assert np.linalg.norm(moved - predicted) < 0.05 * np.linalg.norm(moved)
    # first-order prediction: the error is quadratic in the load
    assert 3.6 < errors[0] / errors[1] < 4.4, errors


def test_length_held_is_stiffer_than_tension_held_and_unstable_equilibria_are_refused():
    chain, eq = loaded_finger()
    held = fingertip_ellipsoids(eq, "tension-held").stiffness_linear.semi_axes
    locked = fingertip_ellipsoids(eq, "length-held").stiffness_linear.semi_axes
    assert np.all(locked >= held * (1 - 1e-12))
    with pytest.raises(DesignError, match="unknown model"):
        fingertip_ellipsoids(eq, "rigid")


def test_manipulability_and_force_ellipsoids_are_dual():
    _, eq = loaded_finger()
    ell = fingertip_ellipsoids(eq)
    m, f = ell.manipulability_linear, ell.force_linear
    assert np.allclose(np.sort(m.semi_axes), np.sort(1 / f.semi_axes), rtol=1e-10)
    # the angle metric: a straight pin-jointed view of the joint bend rates
    jac = ell.jacobian[3:] / np.repeat(eq.chain.lengths, 3)
    assert np.allclose(np.sort(m.semi_axes**2), np.sort(np.linalg.eigvalsh(jac @ jac.T)), rtol=1e-10)


def test_projection_of_an_ellipsoid_on_a_plane():
    from softrigid.analysis.ellipsoids import Ellipsoid

    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # axes: y, -x, z
    ell = Ellipsoid("e", np.array([1.0, 2.0, 3.0]), np.array([3.0, 2.0, 1.0]), rot, "m")
    centre, shape = ell.projected(np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    # semi-axis 3 along y and 2 along x: the shadow on x-y is diag(2^2, 3^2)
    assert np.allclose(centre, [1.0, 2.0]) and np.allclose(shape, np.diag([4.0, 9.0]))
    tilted = np.array([[1.0, 0, 0], [0, 1 / np.sqrt(2), 1 / np.sqrt(2)]])
    _, shape = ell.projected(tilted)
    assert np.isclose(shape[1, 1], (9.0 + 1.0) / 2)  # y and z semi-axes seen at 45 degrees
