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


# ============================================================================ computed contacts
from scipy.linalg import expm  # noqa: E402

from softrigid.analysis.grasp import (Feature, analyze_step, computed_contacts, material_geometric_stiffness,  # noqa: E402
                                      rolling_geometric_stiffness, step_equilibria)
from softrigid.se3 import lie  # noqa: E402


def _moved(u, origin):
    """The rigid motion of the object by the twist u = [dphi; dx] about origin: x -> R (x - o) + o + dx."""
    rot = expm(lie.skew(u[:3]))
    return lambda x: rot @ (np.asarray(x) - origin) + origin + u[3:], rot


def _fd_stiffness(wrench, h=1e-6):
    """-dW/du by central differences of the net contact wrench W(u) about the moved origin."""
    k = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        k[:, j] = -(wrench(e) - wrench(-e)) / (2 * h)
    return k


def test_material_geometric_stiffness_against_finite_differences():
    # forces of fixed magnitude and direction held at material points of a turning, moving body
    rng = np.random.default_rng(3)
    points, forces, origin = rng.normal(size=(5, 3)) * 0.05, rng.normal(size=(5, 3)), rng.normal(size=3) * 0.02

    def wrench(u):
        move, _ = _moved(u, origin)
        o = origin + u[3:]
        moment = sum(np.cross(move(p) - o, f) for p, f in zip(points, forces))
        return np.concatenate([moment, forces.sum(axis=0)])

    k = material_geometric_stiffness(points, forces, origin)
    assert np.allclose(k, _fd_stiffness(wrench), atol=1e-8)
    # antisymmetric part [M]x / 2: zero for balanced moments; squeezing is negative
    m = wrench(np.zeros(6))[:3]
    assert np.allclose((k - k.T)[:3, :3], lie.skew(m), atol=1e-12)
    squeeze = material_geometric_stiffness(np.array([[0.04, 0, 0], [-0.04, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]]),
                                           np.zeros(3))
    assert np.allclose(np.diag(squeeze)[:3], [0.0, -0.08, -0.08])


def _rolling_case(kind):
    """A contact whose new point and normal after an object motion u are known in closed form:
    (point on the object, normal from the finger to the object, moved(u) -> (point, normal), features)."""
    rng = np.random.default_rng({"sphere-face": 1, "cylinder-edge": 2, "corner-face": 4, "sphere-sphere": 5}[kind])
    if kind == "sphere-face":  # a ball (radius R, centre c) on a flat finger face of normal n
        n, c, radius = np.array([0.3, -0.9, 0.2]) / np.linalg.norm([0.3, -0.9, 0.2]), rng.normal(size=3) * 0.01, 0.03

        def moved(move, rot):
            return move(c) - radius * n, n
        return moved, Feature("face"), Feature("smooth", (np.eye(3) - np.outer(n, n)) / radius), c - radius * n, n
    if kind == "sphere-sphere":  # a ball on a round finger (radius rf, centre cf, held)
        cf, co, rf, ro = np.zeros(3), np.array([0.02, 0.035, -0.01]), 0.01, 0.03
        n0 = (co - cf) / np.linalg.norm(co - cf)
        co = cf + (rf + ro) * n0

        def moved(move, rot):
            c = move(co)
            n = (c - cf) / np.linalg.norm(c - cf)
            return c - ro * n, n
        t = np.eye(3) - np.outer(n0, n0)
        return moved, Feature("smooth", t / rf), Feature("smooth", t / ro), cf + rf * n0, n0
    if kind == "cylinder-edge":  # a cylinder's side on a straight finger edge (the power grasp's line ends)
        axis, centre, radius = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0]), np.zeros(3), 0.0425
        edge_dir = np.array([1.0, 0.3, 0.0]) / np.linalg.norm([1.0, 0.3, 0.0])

        def closest(a, c):  # closest points of the edge line (through q0) and the axis line (through c)
            w = q0 - c
            b = edge_dir @ a
            s = (b * (a @ w) - (edge_dir @ w)) / (1 - b * b)
            t = (a @ w) + b * s
            return q0 + s * edge_dir, c + t * a
        # put the edge tangent to the cylinder: along a direction normal to both lines
        d = np.cross(edge_dir, axis)
        d /= np.linalg.norm(d)
        q0 = centre + radius * d + 0.01 * edge_dir

        def moved(move, rot):
            a, c = rot @ axis, move(centre)
            pe, pa = closest(a, c)
            n = (pa - pe) / np.linalg.norm(pa - pe)
            return pa - radius * n, n
        p0, n0 = moved(lambda x: x, np.eye(3))
        around = np.cross(axis, -n0)
        around /= np.linalg.norm(around)
        return moved, Feature("edge", direction=edge_dir), Feature("smooth", np.outer(around, around) / radius), p0, n0
    # a finger corner (held at q0) on a flat object face (through c0, outward normal nu)
    nu, c0 = np.array([0.2, 1.0, -0.1]) / np.linalg.norm([0.2, 1.0, -0.1]), np.array([0.01, 0.02, 0.0])
    q0 = c0 + 0.013 * np.cross(nu, [1.0, 0, 0]) / np.linalg.norm(np.cross(nu, [1.0, 0, 0]))

    def moved(move, rot):
        c, v = move(c0), rot @ nu
        return q0 - ((q0 - c) @ v) * v, -v
    return moved, Feature("corner"), Feature("face"), q0, -nu


@pytest.mark.parametrize("kind", ["sphere-face", "cylinder-edge", "corner-face", "sphere-sphere"])
def test_rolling_geometric_stiffness_against_the_moved_contact(kind):
    # the contact recomputed in closed form after the object moves (the finger held): the normal
    # force along the new normal at the new contact point, the friction fixed in space
    moved, finger, obj, p0, n0 = _rolling_case(kind)
    origin = p0 + np.array([0.012, -0.021, 0.017])
    lam = 2.5
    t = np.linalg.svd(np.eye(3) - np.outer(n0, n0))[0][:, :2]
    friction = t @ np.array([0.4, -0.7])
    force = lam * n0 + friction
    assert np.allclose(moved(lambda x: x, np.eye(3))[0], p0, atol=1e-12)

    def wrench(u):
        move, rot = _moved(u, origin)
        p, n = moved(move, rot)
        f = lam * n + friction
        return np.concatenate([np.cross(p - (origin + u[3:]), f), f])

    total = material_geometric_stiffness(p0[None], force[None], origin) + \
        rolling_geometric_stiffness(p0, n0, force, lam, origin, finger, obj)
    fd = _fd_stiffness(wrench)
    assert np.allclose(total, fd, atol=1e-7 * np.abs(fd).max())
    if kind == "sphere-face":  # the normal force passes through the centre at any rotation: only friction's arm
        assert np.allclose(rolling_geometric_stiffness(p0, n0, lam * n0, lam, p0 + 0.03 * n0, finger, obj),
                           -material_geometric_stiffness(p0[None], lam * n0[None], p0 + 0.03 * n0), atol=1e-12)


def test_rolling_is_left_out_where_the_contact_would_jump():
    n = np.array([0.0, 1.0, 0.0])
    assert rolling_geometric_stiffness(np.zeros(3), n, n, 1.0, np.ones(3), Feature("face"), Feature("face")) is None
    line = Feature("smooth", np.diag([1 / 0.04, 0.0, 0.0]))  # a cylinder along z lying on a face
    assert rolling_geometric_stiffness(np.zeros(3), n, n, 1.0, np.ones(3), Feature("face"), line) is None


@pytest.fixture(scope="module")
def power_cylinder():
    from softrigid.analysis.grasping import close_on
    from softrigid.io.scene import load_scene

    solver, grasp = close_on(load_scene("paper_power_cylinder"))
    assert grasp.converged
    return solver, grasp.steps[-1]


def test_computed_contact_forces_balance_the_fingers(power_cylinder):
    solver, step = power_cylinder
    contacts = computed_contacts(solver, step)
    assert len(contacts) == len(step.contacts) == 4
    eqs, residuals = step_equilibria(solver, step, contacts)
    for c, rec in zip(contacts, step.contacts):
        # the recovered force: the recorded normal force along the normal plus a friction
        # of the recorded magnitude (along the solver's tangents of the step)
        assert np.isclose(np.linalg.norm(c.force - rec.normal_force * c.normal), rec.friction_force, rtol=1e-6)
        assert c.attachments[0][1] == solver.problem.chains[0].link_frames[1].element
    scale = max(np.abs(step_equilibria(solver, step, [])[1][n]) for n in residuals)
    assert max(residuals.values()) < 1e-7 * scale  # the fingers balance with these forces
    assert all(eq.stable for eq in eqs.values())


def _mirror():
    # x -> -x: a rotation (pseudo-vector) keeps its x component, a translation flips it
    return np.diag([1.0, -1.0, -1.0, -1.0, 1.0, 1.0])


def test_computed_grasp_of_the_power_cylinder(power_cylinder):
    solver, step = power_cylinder
    a = analyze_step(solver, step)
    assert a.contacts[0].object == "cylinder" and len(a.contacts) == 4
    assert np.allclose(a.object_position, step.solid_poses[0][:3, 3])
    assert all(note.startswith("edge on smooth") for note in a.rolling_contacts)
    m = _mirror()
    for k in (a.grasp_stiffness, a.grasp_stiffness_underactuated, a.geometric_stiffness):
        assert np.allclose(m @ k @ m, k, atol=1e-6 * np.abs(k).max())
    # positive semi-definite in the directions the contacts constrain (the range of G)
    u, s, _ = np.linalg.svd(a.grasp_matrix)
    basis = u[:, s > 1e-9 * s[0]]
    for k in (a.grasp_stiffness, a.grasp_stiffness_underactuated):
        assert np.linalg.eigvalsh(basis.T @ k @ basis).min() > -1e-9 * np.abs(k).max()
    # the cylinder spun about its axis: the normal forces pass through the axis, the material
    # and rolling terms cancel; with material points only, squeezing makes it negative
    assert abs(a.geometric_stiffness[2, 2]) < 1e-6 * np.abs(a.geometric_material).max()
    assert a.geometric_material[2, 2] < 0
    flat = analyze_step(solver, step, rolling=False)
    g = flat.geometric_material
    assert np.allclose(flat.geometric_stiffness, 0.5 * (g + g.T))
    # the scene's rolling term against the contacts recomputed after moving the cylinder (the
    # phalanx edges held): the closest points of each edge line and the cylinder's axis
    origin, radius = a.object_position, 0.0425

    def wrench(u):
        move, rot = _moved(u, origin)
        axis, centre = rot @ np.array([0, 0, 1.0]), move(origin)
        total = np.zeros(6)
        for c in a.contacts:
            shape, pose = c.shapes[0]
            e = pose[:3, 0]  # the phalanx edge along its length, through the contact point
            w = c.point - centre
            b = e @ axis
            s = (b * (axis @ w) - e @ w) / (1 - b * b)
            pe = c.point + s * e
            pa = centre + ((pe - centre) @ axis) * axis
            n = (pa - pe) / np.linalg.norm(pa - pe)
            f = c.force + c.normal_force * (n - c.normal)
            total += np.concatenate([np.cross(pa - radius * n - (origin + u[3:]), f), f])
        return total

    fd = _fd_stiffness(wrench)
    assert np.allclose(a.geometric_material + a.geometric_rolling, fd, atol=1e-5 * np.abs(fd).max())


def test_computed_grasp_agrees_with_the_assumed_one_at_the_same_points(power_cylinder):
    solver, step = power_cylinder
    model = solver.problem.gripper
    eqs, _ = step_equilibria(solver, step)
    for stiffness in ("paper", "tension-held", "length-held"):
        computed = analyze_step(solver, step, stiffness=stiffness, contact_model="soft", contact_stiffness=1500.0)
        contacts = []
        for c in computed.contacts:
            chain = model.chain(c.finger)
            link = int(c.body.split(":")[1])
            part = chain.finger.modules[link].link
            pose = eqs[c.finger].state.pose(chain.link_frames[link])
            local = pose[:3, :3].T @ (c.point - pose[:3, 3])  # the point in the link frame
            assert np.isclose(local[1], part.height / 2, atol=1e-9)  # on the closing-side face
            contacts.append(Contact(c.finger, link, local[0] / part.length,
                                    across=float(np.clip(local[2] / (part.width / 2), -1, 1))))
        assumed = analyze_grasp(model, eqs, contacts, 1500.0, "soft", computed.object_position, stiffness)
        assert np.allclose(assumed.contact_points, computed.contact_points, atol=1e-9)
        assert np.allclose(assumed.contact_normals, computed.contact_normals, atol=1e-9)
        jh = assumed.hand_jacobian
        assert np.allclose(jh, computed.hand_jacobian, atol=1e-8 * np.abs(jh).max())
        for name in ("grasp_stiffness", "grasp_stiffness_underactuated"):
            ours = getattr(computed, name) - computed.geometric_stiffness
            assert np.allclose(ours, getattr(assumed, name), rtol=1e-6, atol=1e-6 * np.abs(ours).max())
        assert not np.any(assumed.geometric_stiffness)


def test_analyze_command_on_a_scene(tmp_path):
    import json

    from click.testing import CliRunner

    from softrigid.app.cli import main

    run = CliRunner().invoke(main, ["analyze", "paper_power_cylinder", "--scene", "--json"])
    assert run.exit_code == 0, run.output
    data = json.loads(run.stdout)
    assert data["step"] == 39 and data["object"] == "cylinder" and len(data["computed_contacts"]) == 4
    assert np.array(data["geometric_stiffness"]["added"]).shape == (6, 6)
    assert {"contacts", "grasp_matrix", "hand_jacobian", "grasp_stiffness", "grasp_stiffness_underactuated",
            "quality", "fingers"} <= set(data)
    text = CliRunner().invoke(main, ["analyze", "paper_power_cylinder", "--scene", "--step", "-2"])
    assert text.exit_code == 0 and "geometric stiffness" in text.output and "step 39 of 40" in text.output
    assert CliRunner().invoke(main, ["analyze", "paper_power", "--step", "2"]).exit_code == 1
    assert CliRunner().invoke(main, ["analyze", "paper_power_cylinder", "--scene", "--step", "40"]).exit_code == 1
    assert CliRunner().invoke(main, ["analyze", "paper_power", "--tension", "8", "--contacts",
                                     "left:1:0.5:-1,right:tip"]).exit_code == 0
