"""Self-checks of validation/contact_reference.py, the independent frictionless-contact reference.

The reference imports nothing from softrigid; these tests check it against closed forms, hand
statics, finite differences, brute-force geometry, a continuum solution and the envelope theorem.
"""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from validation import contact_reference as cr

VALIDATION = Path(__file__).resolve().parents[1] / "validation"


def test_reference_imports_nothing_from_softrigid():
    tree = ast.parse((VALIDATION / "contact_reference.py").read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [m for m in names if m.split(".")[0] == "softrigid"]


# --- pin fingers: closed forms and hand statics ------------------------------------------

def test_pin_finger_without_object_bends_to_Td_over_k():
    for name, err in cr.check_pin_free().items():
        assert err < 1e-12, name


def test_one_pin_on_fixed_circle_multiplier_matches_hand_statics_and_closed_form():
    out = cr.check_one_pin_circle()
    for polish, tol in ((False, 1e-6), (True, 1e-12)):
        tag = f"SLSQP,polish={polish}"
        assert out[f"one_pin_lambda_vs_hand_statics_rel[{tag}]"] < tol
        assert out[f"one_pin_lambda_vs_closed_form_rel[{tag}]"] < tol
        assert out[f"one_pin_theta_vs_closed_form_abs[{tag}]"] < tol
        assert out[f"one_pin_stationarity[{tag}]"] < 1e-10
    # trust-constr (interior point) stops ~1e-5 short; its own multiplier v agrees to ~3e-5
    assert out["one_pin_trust_constr_v_vs_closed_form_rel[trust-constr,polish=False]"] < 1e-4
    assert out["one_pin_lambda_vs_closed_form_rel[trust-constr,polish=True]"] < 1e-12
    assert out["one_pin_closed_form_force_N"] == pytest.approx(0.41905033462368, rel=1e-12)


def test_two_pin_wrap_two_contacts_match_hand_statics_with_and_without_gravity():
    out = cr.check_two_pin_circle()
    assert out["two_pin_contacts"] == 2 and out["two_pin_gravity_contacts"] == 2
    assert out["two_pin_lambda_vs_hand_statics_rel"] < 1e-10
    assert out["two_pin_lambda_vs_own_geometry_rel"] < 1e-10
    assert out["two_pin_gravity_lambda_vs_hand_statics_rel"] < 1e-10


def test_hand_statics_single_contact_is_moment_over_arm():
    f = cr.example_pin_finger(1, k=0.02, T=4.0, Ll=0.04)
    theta, x = 0.3, 0.025
    p = x * np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-math.sin(theta), math.cos(theta)])
    hs = cr.pin_hand_statics(f, [theta], [(0, p, n)])
    assert hs.forces[0] == pytest.approx((4.0 * 0.006 - 0.02 * theta) / x, rel=1e-14)


# --- derivatives and geometry ---------------------------------------------------------------

def test_energy_gradient_and_gap_jacobian_match_finite_differences():
    out = cr.check_gradients()
    assert out["energy_grad_vs_fd_rel"] < 1e-7
    assert out["gap_jac_vs_fd_rel"] < 1e-7
    assert out["gradient_pairs_penetrating"] > 0  # the penetrating branches are exercised too


def test_signed_distances_match_support_function_brute_force():
    out = cr.check_signed_distances()
    assert out["signed_distance_vs_support_abs_m"] < 1e-12
    assert out["signed_distance_cases_penetrating"] > 10


def test_signed_distance_hand_cases():
    sq = cr.Rect((0.0, 0.0), 0.0, (0.01, 0.01))
    # overlapping squares by 1 mm along x
    sd = cr.signed_distance_rect_rect(sq, cr.Rect((0.019, 0.0), 0.0, (0.01, 0.01)))
    assert sd.distance == pytest.approx(-0.001, abs=1e-15)
    assert np.allclose(sd.normal, [1.0, 0.0])
    # corner to corner across a diagonal gap
    sd = cr.signed_distance_rect_rect(sq, cr.Rect((0.023, 0.024), 0.0, (0.01, 0.01)))
    assert sd.distance == pytest.approx(math.hypot(0.003, 0.004), rel=1e-14)
    # a 45-degree square corner 2 mm above the top face: normal is the face normal
    d = cr.Rect((0.0, 0.012 + 0.01 * math.sqrt(2.0)), math.pi / 4, (0.01, 0.01))
    sd = cr.signed_distance_rect_rect(sq, d)
    assert sd.distance == pytest.approx(0.002, rel=1e-12) and np.allclose(sd.normal, [0.0, 1.0])
    # circle centre inside the rectangle, nearest face at 4 mm
    sd = cr.signed_distance_circle_rect((0.003, 0.006), 0.002, sq)
    assert sd.distance == pytest.approx(-0.006, abs=1e-15) and np.allclose(sd.normal, [0.0, 1.0])
    # circle off a corner
    sd = cr.signed_distance_circle_rect((0.013, 0.014), 0.001, sq)
    assert sd.distance == pytest.approx(0.004, rel=1e-14)
    # point in polygon
    d, c, n = cr.point_polygon_signed_distance((0.0, 0.009), sq.vertices())
    assert d == pytest.approx(-0.001, abs=1e-15) and np.allclose(n, [0.0, 1.0])


# --- soft joints -----------------------------------------------------------------------------

def test_uniform_curvature_is_one_arc_with_the_exact_tendon_chord():
    out = cr.check_soft_arc()
    assert out["arc_tip_rel"] < 1e-13
    assert out["arc_tendon_chord_rel"] < 1e-13


def test_pcc_joint_converges_to_the_continuum_tendon_elastica_at_second_order():
    out = cr.check_soft_continuum()
    assert out["pcc_tip_angle_rel_err_N=32"] < 2e-6
    assert 1.9 < out["pcc_observed_order_16_32"] < 2.1


def test_free_soft_finger_joints_are_identical_and_symmetric():
    f = cr.example_soft_finger(3, pieces=5, T=2.0)
    eq = cr.solve_equilibrium(f)
    k = eq.q.reshape(3, 5)
    assert eq.success and not eq.contacts
    assert np.allclose(k, k[0], rtol=1e-10)
    assert np.allclose(k[0], k[0][::-1], rtol=1e-10)


def test_envelope_theorem_force_on_fixed_object_and_tendon_length():
    out = cr.check_sensitivity()
    assert out["sensitivity_link_contact_bodies"].startswith("link")
    assert out["sensitivity_piece_contact_bodies"].startswith("piece")
    for name in ("link", "piece"):
        assert out[f"sensitivity_{name}_force_rel"] < 1e-7
        assert out[f"sensitivity_{name}_tendon_rel"] < 1e-7
        assert out[f"sensitivity_{name}_stationarity"] < 1e-10


# --- contacts with boxes and free objects -----------------------------------------------------

def test_flat_link_on_box_needs_vertex_contacts():
    out = cr.check_flat_contact()
    assert out["flat_distance_mode_success"] == 0.0  # the kink of one signed distance is reported
    assert out["flat_vertices_success"] == 1.0 and out["flat_vertices_contacts"] == 2
    assert out["flat_link_angle_minus_box_angle_rad"] < 1e-10
    assert out["flat_vertices_lambda_vs_hand_statics_rel"] < 1e-10


def test_free_circle_in_groove_pressed_by_mirrored_soft_finger_balances():
    out = cr.check_groove()
    assert out["groove_success"] == 1.0 and out["groove_contacts"] == 3
    assert out["groove_finger_force_N"] > 0.01
    assert out["groove_circle_force_balance_rel"] < 1e-10
    assert out["groove_wall_forces_vs_statics_rel"] < 1e-10
    assert out["groove_stationarity"] < 1e-10


def test_symmetric_pinch_pull_out_is_mu_times_normal_sum():
    out = cr.check_pinch()
    assert out["pinch_symmetry_rel"] < 1e-10
    assert out["pinch_net_force_on_box_rel"] < 1e-10
    assert out["pinch_pull_out_vs_mu_sum_abs"] < 1e-15
    assert out["pinch_pull_out_N"] == pytest.approx(0.5 * out["pinch_total_normal_N"])
    assert cr.pull_out_force([1.0, 2.0, 0.5], 0.4) == pytest.approx(1.4)


def test_result_conventions():
    f = cr.example_soft_finger(3, pieces=4, T=2.0)
    eq = cr.solve_equilibrium(f, [cr.Circle(0.015, (0.06, 0.035))])
    assert eq.success and eq.polished and eq.contacts
    pose = cr.finger_pose(f, eq.finger_q[0])
    assert np.allclose(eq.fingertips[0], pose.fingertip)
    assert np.allclose(eq.fingers[0].links[2].distal, pose.fingertip)
    total = np.zeros(2)
    for c in eq.contacts:
        assert c.force > 0.0
        assert np.allclose(c.point_object - c.point_finger, c.gap * c.normal, atol=1e-15)
        # the normal points from the finger into the circle's centre
        assert np.dot(np.array([0.06, 0.035]) - c.point_finger, c.normal) > 0.0
        total += c.force_on_object
    assert np.allclose(eq.object_forces[0][0], total)
    # KKT: multipliers on the pairs, zero off the active set, gaps complementary
    assert np.all(eq.multipliers >= 0.0) and np.all(eq.gaps >= -1e-12)
    assert np.max(np.abs(eq.multipliers * eq.gaps)) < 1e-15
    assert eq.active_gap < 1e-12 and eq.stationarity < 1e-10
