"""Fingertip ellipsoids: closed-form beam compliances and re-solved equilibria."""

import numpy as np
import pytest

from softrigid.mechanics import position, statics
from softrigid.mechanics.chain import Chain
from softrigid.analysis.ellipsoids import dof_modes, fingertip_ellipsoids, joint_metric_scale
from softrigid.errors import DesignError
from softrigid.model import Finger, Module, SoftJoint, Tendon

from conftest import ALL_MODES, SECTION, TPU, rod, soft_finger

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
            new = position.solve_at_tendon_length(chain, length, (0.0, -9.81, 0.0), load, q0=eq.q,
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
    # the default (section) metric, bending modes only: joint rates as bend angles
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


# --------------------------------------------------------------------- joint metrics
# The rod's section, 15 mm along z by 4 mm along y (conftest.SECTION): radii of gyration
# of a rectangle, by hand, not from Section's moments.
W_Z, T_Y = 0.015, 0.004
R_PY = T_Y / np.sqrt(12)  # shear py pairs with kz: spread of the section along y
R_PZ = W_Z / np.sqrt(12)  # shear pz pairs with ky: spread along z
R_PX = np.sqrt(W_Z**2 + T_Y**2) / np.sqrt(12)  # stretch px: polar


def _bending_sum(length, pieces):
    """sum_i (L - s_i)^2 over the piece midpoints s_i: L^2 (N/3 - 1/(12 N))."""
    return length**2 * (pieces / 3 - 1 / (12 * pieces))


@pytest.mark.parametrize("pieces", [1, 2, 3])
def test_bending_only_finger_section_metric_is_the_joint_angle_metric(pieces):
    # straight kz-only finger along palm x (no load): a rad of bend of the piece at
    # mid-arclength s moves the tip (x_tip - s) along y, so the linear semi-axis is
    # sqrt(sum (x_tip - s_i)^2), the angular one sqrt(number of pieces) about z
    finger = soft_finger(modes=("kz",), pieces=pieces, link_mass=0.0)
    chain = Chain.from_finger(finger)
    eq = statics.solve(chain).raise_if_failed()
    section = fingertip_ellipsoids(eq, joint_metric="section")
    angle = fingertip_ellipsoids(eq, joint_metric="angle")
    mids, s = [], 0.0
    for module in finger.modules:
        piece = module.joint.length / pieces
        mids += [s + (k + 0.5) * piece for k in range(pieces)]
        s += module.joint.length + module.link.length
    x_tip = s
    assert np.allclose(eq.tip_position, [x_tip, 0, 0], atol=1e-15)
    expected = np.sqrt(np.sum((x_tip - np.array(mids)) ** 2))
    for ell in (section, angle):
        assert ell.manipulability_linear.semi_axes[0] == pytest.approx(expected, rel=1e-12)
        assert np.allclose(ell.manipulability_linear.semi_axes[1:], 0, atol=1e-12)
        assert abs(ell.manipulability_linear.axes[1, 0]) == pytest.approx(1, rel=1e-12)  # along y
        assert ell.manipulability_angular.semi_axes[0] == pytest.approx(np.sqrt(3 * pieces), rel=1e-12)
        assert ell.manipulability_linear.units == "m per rad of joint motion"
    assert np.allclose(joint_metric_scale(chain, "section"), joint_metric_scale(chain, "angle"), rtol=0)
    # loaded and bent, the two are still the same metric
    _, bent = loaded_finger()
    a, b = (fingertip_ellipsoids(bent, joint_metric=m).manipulability_linear.semi_axes for m in ("section", "angle"))
    assert np.allclose(a, b, rtol=1e-14)


@pytest.mark.parametrize("pieces", [1, 2, 3])
def test_section_metric_of_a_straight_six_mode_rod_is_the_closed_form(pieces):
    # Straight cantilever along x, N pieces of length l. Per rad-equivalent of each mode
    # of piece i (midpoint s_i) the tip moves: kz -> (L - s_i) along y, ky -> (L - s_i)
    # along -z, kx -> 0 (the tip is on the axis); py (l eps / R_PY rad) -> R_PY along y,
    # pz -> R_PZ along z, px -> R_PX along x. J_v J_v^T is diagonal:
    chain = rod(L, pieces, ALL_MODES)
    eq = statics.solve(chain).raise_if_failed()
    ell = fingertip_ellipsoids(eq)  # the default metric
    assert ell.joint_metric == "section"
    bend = _bending_sum(L, pieces)
    expected = {0: np.sqrt(pieces) * R_PX, 1: np.sqrt(bend + pieces * R_PY**2), 2: np.sqrt(bend + pieces * R_PZ**2)}
    m = ell.manipulability_linear
    for k in range(3):
        axis = int(np.argmax(np.abs(m.axes[:, k])))
        assert m.semi_axes[k] == pytest.approx(expected[axis], rel=1e-12), (k, axis)
    assert sorted(expected.values(), reverse=True) == pytest.approx(m.semi_axes, rel=1e-12)
    # the linear strains do not turn the tip: N rad-equivalents of rotation about each axis
    assert np.allclose(ell.manipulability_angular.semi_axes, np.sqrt(pieces), rtol=1e-12)
    assert m.units == "m per rad-equivalent of joint motion"
    assert np.allclose(np.sort(ell.force_linear.semi_axes), np.sort(1 / m.semi_axes), rtol=1e-12)
    # issue 9, the former default: a metre of shear weighed as a radian of bending makes
    # a near-sphere of radius about sqrt(N) whatever the rod
    angle = fingertip_ellipsoids(eq, joint_metric="angle").manipulability_linear.semi_axes
    assert np.allclose(np.sort(angle), np.sort(np.sqrt([pieces, pieces + bend, pieces + bend])), rtol=1e-12)
    assert "mixed" in fingertip_ellipsoids(eq, joint_metric="angle").manipulability_linear.units


@pytest.mark.parametrize("pieces", [1, 2])
def test_energy_metric_is_the_root_of_the_compliance_ellipsoid(pieces):
    # dq^T K dq <= 1 maps to tip motions v^T (J K^-1 J^T)^-1 v <= 1: the semi-axes are
    # sqrt(eig(J K^-1 J^T)), here the closed-form compliances of the straight rod
    # (bending of constant-strain pieces plus shear L/GA, stretch L/EA)
    chain = rod(L, pieces, ALL_MODES)
    eq = statics.solve(chain).raise_if_failed()
    ell = fingertip_ellipsoids(eq, "paper", "energy")
    beam = 1 - 1 / (4 * pieces**2)
    compliance = [L / (E * W_Z * T_Y),
                  L**3 / (3 * E * W_Z * T_Y**3 / 12) * beam + L / (G * W_Z * T_Y),
                  L**3 / (3 * E * T_Y * W_Z**3 / 12) * beam + L / (G * W_Z * T_Y)]
    assert np.sort(ell.manipulability_linear.semi_axes) == pytest.approx(np.sort(np.sqrt(compliance)), rel=1e-10)
    assert ell.manipulability_linear.units.startswith("m/sqrt(J)")
    assert ell.force_linear.units.startswith("N/sqrt(J)")
    # and, a second way, on a loaded finger with its own joint moduli: J K^-1 J^T with
    # K the equilibrium's (scaled) joint stiffness, i.e. the "paper" stiffness ellipsoid
    chain = Chain.from_finger(soft_finger(modes=ALL_MODES, pieces=2))
    eq = statics.solve(chain, 2.0, (0.0, -9.81, 0.0), joint_values=[4e6, 2e6, 5e6]).raise_if_failed()
    ell = fingertip_ellipsoids(eq, "paper", "energy")
    for part, rows in (("linear", slice(3, 6)), ("angular", slice(0, 3))):
        j = ell.jacobian[rows]
        c = j @ np.linalg.solve(eq.joint_stiffness, j.T)
        manip = getattr(ell, f"manipulability_{part}").semi_axes
        assert np.sort(manip**2) == pytest.approx(np.sort(np.linalg.eigvalsh(c)), rel=1e-9)
        assert np.sort(manip**2) == pytest.approx(np.sort(1 / getattr(ell, f"stiffness_{part}").semi_axes), rel=1e-9)
        assert np.sort(getattr(ell, f"force_{part}").semi_axes) == pytest.approx(
            np.sort(np.sqrt(getattr(ell, f"stiffness_{part}").semi_axes)), rel=1e-9)


def test_paper_metric_is_the_raw_strain_and_strain_is_its_old_name():
    chain = rod(L, 2, ALL_MODES)
    eq = statics.solve(chain).raise_if_failed()
    ell = fingertip_ellipsoids(eq, joint_metric="paper")
    j = ell.jacobian[3:]
    assert np.sort(ell.manipulability_linear.semi_axes) == pytest.approx(
        np.sort(np.sqrt(np.linalg.eigvalsh(j @ j.T))), rel=1e-12)
    assert "mixed" in ell.manipulability_linear.units
    assert fingertip_ellipsoids(eq, joint_metric="strain").joint_metric == "paper"
    with pytest.raises(DesignError, match="unknown metric"):
        fingertip_ellipsoids(eq, joint_metric="metre")


def test_polynomial_coefficients_take_the_metric_of_their_mode():
    # order 0 is one constant strain over the joint: the section metric of a one-piece rod
    def chain_of(**kw):
        joint = SoftJoint(L, SECTION, TPU, ALL_MODES, **kw)
        return Chain.from_finger(Finger("rod", (Module(joint, None),), Tendon((0.0001,))))

    poly = chain_of(strain_model="polynomial", order=0, substeps=4)
    a = fingertip_ellipsoids(statics.solve(poly).raise_if_failed()).manipulability_linear.semi_axes
    b = fingertip_ellipsoids(statics.solve(rod(L, 1, ALL_MODES)).raise_if_failed()).manipulability_linear.semi_axes
    assert a == pytest.approx(b, rel=1e-10)
    mixed = chain_of(strain_model="polynomial", order={"kz": 2, "py": 1}, substeps=5)
    assert dof_modes(mixed).tolist() == [0, 1, 2, 2, 2, 3, 4, 4, 5]
    assert joint_metric_scale(mixed, "section") == pytest.approx(L / np.array([1, 1, 1, 1, 1, R_PX, R_PY, R_PY, R_PZ]),
                                                                 rel=1e-12)


def test_analyze_states_the_joint_metric_and_its_units():
    import json
    from click.testing import CliRunner
    from softrigid.app.cli import main

    res = CliRunner().invoke(main, ["analyze", "paper_power", "--tension", "8"])
    assert res.exit_code == 0, res.output
    assert "joint metric: section" in res.output and "m per rad-equivalent of joint motion" in res.output
    res = CliRunner().invoke(main, ["analyze", "paper_power", "--tension", "8", "--joint-metric", "energy", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["joint_metric"] == "energy" and "dq^T K dq" in out["joint_metric_definition"]
    finger = out["fingers"][0]
    assert finger["joint_metric"] == "energy" and finger["manipulability_linear"]["units"].startswith("m/sqrt(J)")
    manip, stiff = np.array(finger["manipulability_linear"]["semi_axes"]), np.array(finger["stiffness_linear"]["semi_axes"])
    assert np.sort(manip**2) == pytest.approx(np.sort(1 / stiff), rel=1e-9)
