"""Grasp matrix, hand Jacobian and grasp stiffness against SynGrasp's published formulas."""

import numpy as np
import pytest

from softrigid.errors import DesignError
from softrigid.analysis.grasp import Contact, analyze_grasp, grasp_manipulability, parse_contacts, stiffness_ellipse
from softrigid.analysis.gripper import CompiledGripper, solve_gripper
from softrigid.io.design import load_design
from softrigid.model import Finger, Gripper, Module, RevoluteJoint, RigidLink, Tendon

STIFF = [(0.3, 0.2), (0.25, 0.15)]
LENGTHS = (0.04, 0.03)
BASES = [(-0.03, 0.0), (0.03, 0.0)]
YAWS = [np.pi / 2, np.pi / 2]


def pin_hand():
    fingers = []
    for name, k, base, yaw, rpy0 in zip(("left", "right"), STIFF, BASES, YAWS, (np.pi, 0.0)):
        modules = tuple(Module(RevoluteJoint(ki), RigidLink(li, 0.0)) for ki, li in zip(k, LENGTHS))
        fingers.append(Finger(name, modules, Tendon((0.005,)), (*base, 0.0), (rpy0, 0.0, yaw)))
    return CompiledGripper.from_gripper(Gripper(tuple(fingers), gravity=(0.0, 0.0, 0.0)))


def syngrasp_stiffness(angles, contacts, kc, origin):
    """K_grasp by the SynGrasp formulas, planar hand, built by hand (no softrigid kinematics).

    Wrench order [f; m]; G_i = [I; S(c_i - o)]; J rows: velocity of the contact point,
    columns z x (c - p_joint) for the joints before it; K = G (Kc^-1 + J Kq^-1 J^T)^-1 G^T.
    """
    points, jac_rows = [], []
    n_total = 4
    for (finger, link, fraction) in contacts:
        f = 0 if finger == "left" else 1
        # the left finger is mirrored (roll pi): its joint angles turn it clockwise in the palm plane
        sign = -1.0 if f == 0 else 1.0
        p = np.array([*BASES[f], 0.0])
        phi = YAWS[f]
        joints = []
        for i in range(link + 1):
            joints.append(p.copy())
            phi += sign * angles[f][i]
            length = LENGTHS[i] * (fraction if i == link else 1.0)
            p = p + length * np.array([np.cos(phi), np.sin(phi), 0.0])
        points.append(p)
        rows = np.zeros((3, n_total))
        for i, pj in enumerate(joints):
            rows[:, 2 * f + i] = np.cross(sign * np.array([0, 0, 1.0]), p - pj)
        jac_rows.append(rows)
    g = np.hstack([np.vstack([np.eye(3), np.array([[0, -(c - origin)[2], (c - origin)[1]],
                                                    [(c - origin)[2], 0, -(c - origin)[0]],
                                                    [-(c - origin)[1], (c - origin)[0], 0]])]) for c in points])
    j = np.vstack(jac_rows)
    kq = np.diag([STIFF[0][0], STIFF[0][1], STIFF[1][0], STIFF[1][1]])
    k = g @ np.linalg.inv(np.eye(len(j)) / kc + j @ np.linalg.inv(kq) @ j.T) @ g.T
    return k, np.array(points)


def test_rigid_pin_hand_matches_the_syngrasp_formulas():
    model = pin_hand()
    eqs = solve_gripper(model, 0.4, gravity=False)
    angles = [eqs["left"].q, eqs["right"].q]
    spec = [("left", 0, 0.5), ("left", 1, 1.0), ("right", 0, 0.5), ("right", 1, 1.0)]
    contacts = [Contact(f, l, x, surface=False) for f, l, x in spec]
    origin = np.array([0.0, 0.06, 0.01])
    ours = analyze_grasp(model, eqs, contacts, contact_stiffness=800.0, object_position=origin)
    ref, points = syngrasp_stiffness(angles, spec, 800.0, origin)
    assert np.allclose(ours.contact_points, points, atol=1e-14)
    swap = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])  # [m; f] <-> [f; m]
    assert np.allclose(swap @ ours.grasp_stiffness @ swap.T, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_rigid_contacts_and_joints_in_series():
    # contacts much softer than the joints: K_grasp -> kc G G^T, to first order in
    # kc |J K^-1 J^T| (~1e-6 * 0.07^2 / 0.2 here)
    model = pin_hand()
    eqs = solve_gripper(model, 0.4, gravity=False)
    contacts = [Contact(f, l, x) for f, l, x in [("left", 0, 0.5), ("left", 1, 1.0), ("right", 0, 0.5), ("right", 1, 1.0)]]
    soft_contacts = analyze_grasp(model, eqs, contacts, contact_stiffness=1e-6)
    g = soft_contacts.grasp_matrix
    assert np.allclose(soft_contacts.grasp_stiffness, 1e-6 * g @ g.T, rtol=1e-6, atol=1e-6 * 1e-6)


def test_power_grasp_has_eight_contacts_and_is_stiffer_than_the_pinch():
    results = {}
    for name, spec, tension in (("paper_power", "phalanges", 10.0), ("paper_pinch", "fingertips", 7.0)):
        model = CompiledGripper.from_gripper(load_design(name))
        eqs = solve_gripper(model, tension)
        contacts = parse_contacts(spec, model)
        results[name] = analyze_grasp(model, eqs, contacts, contact_stiffness=2000.0)
    power, pinch = results["paper_power"], results["paper_pinch"]
    assert len(power.contacts) == 8 and len(pinch.contacts) == 2
    assert power.grasp_matrix.shape == (6, 24) and power.hand_jacobian.shape == (24, 72)
    kp, _ = stiffness_ellipse(power.grasp_stiffness)
    kq, _ = stiffness_ellipse(pinch.grasp_stiffness)
    # the paper (Fig. 3 e, f): the pinch ellipse is smaller (it also calls it less isotropic,
    # which these assumed configurations do not show: see the Section III report)
    assert kp.min() > kq.min() and kp.max() > kq.max()
    # the locked motor (through the differential) can only stiffen the grasp
    assert np.all(np.linalg.eigvalsh(power.grasp_stiffness_underactuated - power.grasp_stiffness) > -1e-9)
    assert grasp_manipulability(power, CompiledGripper.from_gripper(load_design("paper_power"))).shape == (6, 72)


def test_contact_specs_are_checked():
    model = CompiledGripper.from_gripper(load_design("paper_power"))
    assert [c.label() for c in parse_contacts("left:0:0.5,right:tip", model)] == ["left:0:0.5", "right:-1:1"]
    with pytest.raises(DesignError, match="finger:link:fraction"):
        parse_contacts("left:zero", model)
    with pytest.raises(DesignError, match="no finger named 'middle'"):
        parse_contacts("middle:tip", model)
    with pytest.raises(DesignError, match=r"\[0, 1\]"):
        Contact("left", 0, 1.5)


def test_soft_finger_contacts_add_a_torsional_constraint():
    model = CompiledGripper.from_gripper(load_design("paper_pinch"))
    eqs = solve_gripper(model, 5.0)
    contacts = parse_contacts("fingertips", model)
    hard = analyze_grasp(model, eqs, contacts, contact_stiffness=1500.0)
    soft = analyze_grasp(model, eqs, contacts, contact_stiffness=1500.0, contact_model="soft")
    assert hard.grasp_matrix.shape == (6, 6) and soft.grasp_matrix.shape == (6, 8)
    assert soft.hand_jacobian.shape == (8, 72)
    # one more spring per contact, in parallel paths: the grasp can only get stiffer
    assert np.linalg.eigvalsh(soft.grasp_stiffness - hard.grasp_stiffness).min() > -1e-9
    # the extra column of each soft contact is its normal moment: [n; 0]
    g = soft.grasp_matrix
    assert np.allclose(g[:3, 3], soft.contact_normals[0]) and np.allclose(g[3:, 3], 0.0)
    with pytest.raises(DesignError, match="contact_stiffness"):
        analyze_grasp(model, eqs, contacts, contact_stiffness=-1.0)
