"""What every joint type answers, so that the layers above the model never test its type."""

import numpy as np
import pytest

from softrigid.errors import DesignError
from softrigid.model import Material, RevoluteJoint, Section, SoftJoint

from conftest import ALL_MODES, SECTION, TPU


def soft(**kw):
    return SoftJoint(kw.pop("length", 0.010), SECTION, TPU, **kw)


def test_soft_joint_protocol():
    j = soft(strain_modes=ALL_MODES, rest_strain=(0, 0, 5.0, 1.02, 0, 0), name="j")
    assert (j.kind, j.nominal_quantity, j.nominal_unit, j.printed) == ("soft", "youngs_modulus", "Pa", True)
    assert j.rest_length == pytest.approx(0.010 * 1.02, rel=1e-15)
    assert j.nominal_value == TPU.youngs_modulus
    k = TPU.youngs_modulus * SECTION.second_moment_z / 0.010
    assert j.planar_stiffness == pytest.approx(k, rel=1e-15) and j.bending_stiffness == j.planar_stiffness
    assert j.nominal_for_planar_stiffness(k) == pytest.approx(TPU.youngs_modulus, rel=1e-14)
    np.testing.assert_allclose(j.nominal_for_planar_stiffness([k, 2 * k]), [1, 2] * np.array(TPU.youngs_modulus),
                               rtol=1e-14)
    softer = j.with_nominal_value(3e6)
    assert isinstance(softer, SoftJoint) and softer.nominal_value == 3e6 and j.nominal_value == TPU.youngs_modulus
    assert softer.material.poisson_ratio == pytest.approx(TPU.poisson_ratio, rel=1e-14)
    assert softer.planar_stiffness == pytest.approx(k * 3e6 / TPU.youngs_modulus, rel=1e-14)
    assert j.outer_size == pytest.approx((0.004, 0.015))
    hinge = j.as_hinge()
    assert isinstance(hinge, RevoluteJoint) and hinge.stiffness == j.planar_stiffness
    assert hinge.rest_angle == pytest.approx(5.0 * 0.010) and hinge.name == "j"
    assert j.describe("7").startswith("soft joint j: 10 mm, E 6.22 MPa")


def test_revolute_joint_protocol():
    j = RevoluteJoint(0.05, 0.1, "pin")
    assert (j.kind, j.nominal_quantity, j.nominal_unit, j.printed) == ("revolute", "stiffness", "N*m/rad", False)
    assert j.rest_length == 0.0 and j.nominal_value == 0.05 and j.planar_stiffness == 0.05
    assert j.nominal_for_planar_stiffness(0.2) == 0.2
    stiffer = j.with_nominal_value(0.2)
    assert isinstance(stiffer, RevoluteJoint) and (stiffer.stiffness, stiffer.rest_angle) == (0.2, 0.1)
    assert j.outer_size is None and j.as_hinge() is j
    assert RevoluteJoint(0.05).describe("3") == "revolute joint 3: 0.05 N*m/rad"


def test_a_joint_that_cannot_be_a_hinge_says_why():
    with pytest.raises(DesignError, match="^strain_modes: has no kz"):
        soft(strain_modes=("kx", "ky")).as_hinge()
    with pytest.raises(DesignError, match="^rest_strain: has a non-zero ky"):
        soft(rest_strain=(0, 0.5, 0, 1, 0, 0)).as_hinge()
    custom = SoftJoint(0.01, Section(1e-5, 1e-11, 1e-11, 2e-11), Material.from_poisson("m", 1e6, 0.4))
    assert custom.outer_size is None
