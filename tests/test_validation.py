"""A fast subset of validation/run.py: softrigid against the continuum references."""

import numpy as np
import pytest

from validation import continuum
from validation.run import ALL, BENDING, error, rod_chain, tip


@pytest.mark.parametrize("alpha", [1.0, 5.0])
def test_elastica_within_a_tenth_of_a_percent_with_four_unknowns_per_mode(alpha):
    strip = continuum.slender_strip()
    x, y = continuum.elastica_tip(alpha)
    ref = np.array([x, y, 0.0]) * strip["L"]
    force = (0.0, continuum.alpha_force(strip, alpha), 0.0)
    # degree 3 (4 unknowns per mode): the error floor is the 64-interval kinematics, ~1e-4
    assert error(tip(rod_chain(strip, BENDING, "polynomial", 4), force), ref, strip["L"]) < 1e-3
    # 16 constant-strain pieces: second order, ~0.08% at alpha = 2
    assert error(tip(rod_chain(strip, BENDING, "pcs", 16), force), ref, strip["L"]) < 2e-3


def test_stubby_joint_needs_shear_and_stretch():
    joint = continuum.tpu_joint()
    force = np.array([0.0, 10.0, 0.0])
    ref, _ = continuum.cosserat_tip(joint["L"], joint["A"], joint["Iy"], joint["Iz"], joint["J"], joint["E"],
                                    joint["nu"], force, np.zeros(3))
    assert error(tip(rod_chain(joint, ALL, "polynomial", 3), force), ref, joint["L"]) < 1e-3
    assert error(tip(rod_chain(joint, ALL, "pcs", 16), force), ref, joint["L"]) < 1e-3
    # without shear and stretch the same joint is far too stiff
    assert error(tip(rod_chain(joint, BENDING, "pcs", 16), force), ref, joint["L"]) > 0.3


def test_end_moment_is_exact_with_shear_and_stretch():
    joint = continuum.tpu_joint()
    moment = np.array([0.0, 0.0, 0.2])
    ref, _ = continuum.cosserat_tip(joint["L"], joint["A"], joint["Iy"], joint["Iz"], joint["J"], joint["E"],
                                    joint["nu"], np.zeros(3), moment)
    assert np.allclose(tip(rod_chain(joint, ALL, "pcs", 1), moment=moment), ref, atol=1e-12)
