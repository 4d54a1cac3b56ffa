"""Frictional contact statics (softrigid.contact) against independent references.

The reference (validation/contact_reference.py, which imports nothing from softrigid)
solves the same planar finger on the same fixed cylinder as a constrained minimum of
the total potential energy (SLSQP, forces = the KKT multipliers, polished to machine
precision). The contact solver here is a semismooth Newton on Alart-Curnier's residual
with a compliance of 1e-9 m/N: it penetrates by c * lambda < 1e-9 m at these forces.
"""

import numpy as np
import pytest

import _contact_internals as C
from softrigid.contact import ContactOptions, ContactSolver, Solid
from softrigid.contact.load import StepLoad
from softrigid.analysis.gripper import CompiledGripper
from softrigid.geometry import Box, Cylinder, bounding_radius
from softrigid.model import Finger, Gripper, Module, RevoluteJoint, RigidLink, Tendon
from validation import contact_reference as cr

K, D, L, H, R = 0.05, 0.004, 0.03, 0.01, 0.01  # N*m/rad, m (tendon arm), link length and height, radius


def pin_finger_on_cylinder(centre, friction=0.0):
    finger = Finger("f", (Module(RevoluteJoint(K), RigidLink(L, 0.0, height=H, width=0.01)),) * 2, Tendon((D,)))
    gripper = CompiledGripper.from_gripper(Gripper((finger,), gravity=(0.0, 0.0, 0.0)))
    pose = np.eye(4)
    pose[:3, 3] = (*centre, 0.0)
    return ContactSolver(gripper, [Solid("can", Cylinder(R, 0.05), pose, True)], ContactOptions(friction=friction))


@pytest.mark.parametrize("centre, tip_tol, force_tol", [
    ((0.05, 0.035), 1e-8, 1e-6),   # the distal phalanx's corner (its edge across the width) on the cylinder
    ((0.055, 0.03), 1e-8, 1e-6),
    ((0.045, 0.03), 1e-8, 1e-6),   # the cylinder on the phalanx face (the witness polished along the face)
])
def test_frictionless_pin_finger_equals_the_constrained_energy_minimum(centre, tip_tol, force_tol):
    tension = 4.0
    ref = cr.solve_equilibrium(cr.Finger((cr.Module(cr.PinJoint(K), cr.Link(L, H)),) * 2, D, tension),
                               [cr.Circle(R, center=centre)], joint_contacts=False, steps=8)
    assert ref.success and len(ref.contacts) == 1
    solver = pin_finger_on_cylinder(centre)
    for t in np.linspace(tension / 8, tension, 8):  # the same path: the answer is path-independent without friction
        result = solver.step(np.array([t]))
        assert result.converged, result.message
    assert result.max_penetration < 1e-6
    assert np.allclose(result.tip_positions[0, :2], ref.fingertips[0], rtol=0, atol=tip_tol)
    assert all(c.body == "link:1" and c.object == "can" for c in result.contacts)
    total = sum(c.normal_force for c in result.contacts)
    assert abs(total - ref.contacts[0].force) <= force_tol * ref.contacts[0].force
    # the normal points from the finger to the cylinder, in the plane
    normal = np.array(result.contacts[0].normal)
    assert abs(normal[2]) < 1e-9 and np.dot(normal[:2], np.array(centre) - np.array(result.contacts[0].point[:2])) > 0



def _at(x, y):
    g = np.eye(4)
    g[:3, 3] = (x, y, 0.0)
    return g


def _pins(k=0.02):
    return Finger("f", (Module(RevoluteJoint(k), RigidLink(0.03, 0.0, height=0.014, width=0.01)),) * 2, Tendon((0.006,)))


def _soft():
    from softrigid.model import Material, Section, SoftJoint

    tpu = Material.from_poisson("tpu", 6.22e6, 0.45, 0.0)
    joint = SoftJoint(0.010, Section.rectangle(0.015, 0.004), tpu, ("kz",), 4)  # EI = E w t^3 / 12, 4 arcs
    return Finger("f", (Module(joint, RigidLink(0.025, 0.0, height=0.014, width=0.015)),) * 3, Tendon((0.006,)))


CASES = {
    # name: (reference finger, reference object, softrigid finger, softrigid solid, tension)
    "two pins wrapping a cylinder (two contacts)": (
        lambda: cr.example_pin_finger(2, k=0.02, T=3.0, Ll=0.03, h=0.014), lambda: cr.Circle(0.02, (0.016, 0.028)),
        _pins, lambda: Solid("c", Cylinder(0.02, 0.05), _at(0.016, 0.028), True), 3.0),
    "soft finger, distal phalanx on a cylinder": (
        lambda: cr.example_soft_finger(3, T=2.0, h=0.014), lambda: cr.Circle(0.01, (0.07, 0.03)),
        _soft, lambda: Solid("c", Cylinder(0.01, 0.05), _at(0.07, 0.03), True), 2.0),
    "soft finger, middle phalanx on a cylinder": (
        lambda: cr.example_soft_finger(3, T=2.0, h=0.014), lambda: cr.Circle(0.01, (0.06, 0.035)),
        _soft, lambda: Solid("c", Cylinder(0.01, 0.05), _at(0.06, 0.035), True), 2.0),
    "pin finger on a box": (
        lambda: cr.example_pin_finger(2, k=0.02, T=3.0, Ll=0.03, h=0.014), lambda: cr.Box((0.01, 0.01), (0.05, 0.03)),
        _pins, lambda: Solid("b", Box((0.02, 0.02, 0.05)), _at(0.05, 0.03), True), 3.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_frictionless_equilibria_equal_the_energy_minimum_for_soft_and_pin_fingers(name):
    """The independent reference's soft joints are inextensible arcs (the PCS model with
    kz alone), its pins the revolute joints; its forces are the KKT multipliers. Each of
    softrigid's line contacts carries half of the reference's point force."""
    ref_finger, ref_object, finger, solid, tension = CASES[name]
    ref = cr.solve_equilibrium(ref_finger(), [ref_object()], joint_contacts=True, steps=8)
    assert ref.success
    gripper = CompiledGripper.from_gripper(Gripper((finger(),), gravity=(0.0, 0.0, 0.0)))
    solver = ContactSolver(gripper, [solid()], ContactOptions(friction=0.0))
    for t in np.linspace(tension / 8, tension, 8):
        result = solver.step(np.array([t]))
        assert result.converged, result.message
    assert np.allclose(result.tip_positions[0, :2], ref.fingertips[0], rtol=0, atol=1e-8)
    ours = {}
    for c in result.contacts:
        ours[int(c.body.split(":")[1])] = ours.get(int(c.body.split(":")[1]), 0.0) + c.normal_force
    theirs = {c.module: c.force for c in ref.contacts}
    assert ours.keys() == theirs.keys()
    for module, force in theirs.items():
        assert abs(ours[module] - force) <= 1e-6 * force


def test_contact_jacobian_of_a_phalanx_edge_on_a_free_box_equals_finite_differences():
    """The pinch of the 25 mm cube, pulled across the gripper plane (issue 9): the phalanges'
    edges on the cube's faces, the normal the cube's face normal (it turns with the cube).
    The residual's derivatives in the cube's four unknowns (three translations, the rotation
    about the plane normal) equal central differences (h = 1e-9 m or rad: truncation ~1e-18,
    round-off ~1e-7 of a scaled row). Before the normal's turn was in the Jacobian, the
    finger rows' derivative in the cube's rotation was 0 against 3.7e-2 (scaled)."""
    from softrigid.analysis.grasping import close_on
    from softrigid.io.scene import load_scene

    scene = load_scene("paper_pinch_cube")
    solver, _ = close_on(scene)
    solver.release(["cube"])
    p = solver.problem
    held = solver.finger_tensions.copy()
    external = np.zeros((len(p.solids), 3))
    external[0] = (0.0, 0.0, 0.125)
    load = StepLoad(held, held, solver.external, external, solver.external_moment, solver.external_moment)
    p.candidates = solver._detected[1]
    x = solver._x(p.candidates, load)
    n, scale, data = p.size(load), p.scale(load), p.data(load)
    r, a = np.zeros(n), np.zeros((n, n))
    p._evaluate(data, x, 1.0, r, a)
    x = x + np.linalg.solve(a, -r)  # one Newton step: the cube moved and every contact in a definite state
    p._evaluate(data, x, 1.0, r, a)
    qs, u, _ = p.split(x)
    geo = p._geometry([p.kinematics(f, q) for f, q in enumerate(qs)], p.with_poses(p.solid_poses(u)))
    assert any(p._edge_on_flat(c, *geo[id(c.a)], *geo[id(c.b)], geo.contact(c)) for c in p.candidates)
    cols = list(range(p.n_q, p.n_q + p.n_u))
    worst = float(np.max(np.abs(_central_differences(p, data, x, cols, 1e-9) - a[:, cols]) * scale[:, None]))
    assert worst < 5e-6


def _central_differences(p, data, x, columns, h: float):
    """The central differences (size, len(columns)) of a contact problem's residual at its
    unknowns ``x`` (the step's loads and records ``data``) in the unknowns ``columns``, step ``h``
    (m or rad, N for multipliers)."""
    n = x.shape[0]
    columns = list(columns)
    fd = np.zeros((n, len(columns)))
    for k, j in enumerate(columns):
        e = np.zeros(n)
        e[j] = h
        rp, rm, work = np.zeros(n), np.zeros(n), np.zeros((n, n))
        p._evaluate(data, x + e, 1.0, rp, work)
        p._evaluate(data, x - e, 1.0, rm, work)
        fd[:, k] = (rp - rm) / (2 * h)
    return fd


def test_contact_jacobian_of_a_free_cylinder_between_phalanges_on_the_palm_equals_finite_differences():
    """The power grasp of the 85 mm cylinder, released onto the palm at first touch and
    closing on (issue 9's free cylinder): the phalanges' faces on its side, its side on the
    palm. A smooth surface has no material point at its contact: the point follows the
    cylinder along the normal and the other body (the face) across it, sliding on the face
    as they roll. The cylinder's four rows (forces N, moment N*m about the plane normal)
    and the fingers' rows equal central differences in every finger and cylinder unknown
    (h = 1e-5 m or rad). Before, the moment row's derivative in the cylinder's own turn was
    0.146 N*m/rad against 1e-6 (a cylinder turning about its axis moves no contact point),
    and Newton needed 250 to 1500 evaluations a step of this closing instead of 3.

    The tangent damps the turn of a smooth free solid (TURN_DAMPING times its contacts'
    normal forces times its radius: where every contact slips along the turn it is neutral
    and the tangent singular): that known term is taken out before the comparison.

    The tolerance, 1e-6 (N/m, N/rad, N*m/rad): the turning normal's force is read as
    ``force . n``, which takes in the friction force's component along a normal turned since
    the tangents were made (|t . n| ~ 1e-3 here): ~5e-7 in the force rows; truncation is
    ~h^2 of the curvatures (~1e-9). The palm's contact is exact (the cylinder's support
    point), the phalanges' from their face points.
    """
    from softrigid.analysis.grasping import solver_for
    from softrigid.io.scene import load_scene

    scene = load_scene("paper_power_cylinder")
    solver = solver_for(scene)
    solver.hold(True)
    for t in np.arange(0.3, 6.01, 0.3):
        res = solver.step(tensions=scene.gripper.tensions(t))
        assert res.converged, res.message
        if not solver.problem.free and len({c.finger for c in res.contacts if c.object == "cylinder"}) == 2:
            assert solver.release(["cylinder"]).converged
    p = solver.problem
    assert p.free == [0]
    load = StepLoad(solver.finger_tensions.copy(), scene.gripper.tensions(6.3), solver.external, solver.external,
                    solver.external_moment, solver.external_moment)
    p.candidates = solver._detected[1]
    assert sorted((c.a.label, c.b.label) for c in p.candidates) == [("cylinder", "palm")] + [("link:1", "cylinder")] * 4
    x = solver._x(p.candidates, load)
    n, data = p.size(load), p.data(load)
    r, a = np.zeros(n), np.zeros((n, n))
    p._evaluate(data, x, 1.0, r, a)
    x = x + np.linalg.solve(a, -r)  # one Newton step: the fingers closing, the cylinder moved
    p._evaluate(data, x, 1.0, r, a)
    mult = p.split(x)[2]
    palm = mult[[c.b.label for c in p.candidates].index("palm"), 0]
    assert 2.0 < palm < 4.0  # the cylinder's weight (2.45 N) and the fingers' push, N
    # the tangent's damping of the cylinder's turn (not in the residual: ContactProblem._evaluate)
    pressed = float(np.sum(np.maximum(mult[:, 0], 0.0)))
    a[p.n_q + 3, p.n_q + 3] += p.options.turn_damping * pressed * bounding_radius(p.solids[0].shape)
    fd = _central_differences(p, data, x, range(p.n_q + p.n_u), 1e-5)
    rows = slice(p.n_q, p.n_q + p.n_u)
    assert np.abs(a[rows, :p.n_q + p.n_u] - fd[rows]).max() <= 1e-6
    fingers = slice(0, p.n_q)
    assert np.abs(a[fingers, :p.n_q + p.n_u] - fd[fingers]).max() <= 1e-7 * np.abs(a[fingers]).max()


def test_a_free_solids_turn_is_scipys_rotation_about_the_plane_normal():
    # the turn of a free solid (ContactProblem.solid_poses: Rodrigues' formula written out)
    # against scipy's rotation vector, about unit axes and at angles up to MAX_TURN and past
    from scipy.spatial.transform import Rotation

    from softrigid.contact.frames import _axis_rotation

    rng = np.random.default_rng(3)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = float(rng.uniform(-3.0, 3.0))
        assert np.allclose(_axis_rotation(axis, angle), Rotation.from_rotvec(angle * axis).as_matrix(),
                           rtol=0, atol=1e-14)


@pytest.mark.parametrize("length", [0.02, 0.04])
def test_a_capsule_lying_on_the_palm_rests_on_a_line_contact_whose_jacobian_equals_finite_differences(length):
    """A free capsule lying along the palm's face (its axis across the gripper plane) under
    its weight alone: a line contact, its two ends the support points of the end spheres
    (contact._smooth_on_face with a side), also where the segment ends on the palm's edges
    (length 0.04 on the 0.04 m wide palm: there a point's distance has no unique normal, and
    the first step failed). It rests: the ends carry its weight, half each (its centre of
    mass between them), within the solve's tolerance; each end's gap equals the library's
    distance from that end's sphere to the palm (1e-9 m, coal's tolerance). Its rows equal
    central differences in its four unknowns and the multipliers (h = 1e-7 m or rad; the
    turn's damping taken out, as for the cylinder; 1e-6 N/m, N/rad, N*m/rad)."""
    from softrigid.analysis.grasping import solver_for
    from softrigid.examples import scene_path
    from softrigid.geometry import Sphere, distance
    from softrigid.io.scene import loads_scene

    text = scene_path("paper_power_cylinder").read_text()
    design = scene_path("paper_power_cylinder").parent / "designs" / "paper_power_wide.toml"
    text = text.replace('design = "designs/paper_power_wide.toml"', f'design = "{design}"')
    text = text.replace('name = "cylinder"\nshape = "cylinder"\nradius = 0.0425\nlength = 0.10\n'
                        'position = [0.0, 0.0425, 0.0]',
                        f'name = "capsule"\nshape = "capsule"\nradius = 0.015\nlength = {length}\n'
                        'position = [0.0, 0.015, 0.0]')
    sc = loads_scene(text)
    solver = solver_for(sc)
    res = solver.step(tensions=sc.gripper.tensions(0.3))
    assert res.converged, res.message
    p = solver.problem
    assert sorted((c.a.label, c.b.label, c.side) for c in p.candidates) == [("capsule", "palm", -1),
                                                                           ("capsule", "palm", 1)]
    weight = sc.objects[0].mass * np.linalg.norm(p.gravity)
    for c in res.contacts:
        assert abs(c.normal_force - weight / 2) < 1e-6 * weight
    # each end's gap: the library's distance of that end's sphere to the palm
    palm = p.solids[[s.name for s in p.solids].index("palm")]
    pose = res.solid_poses[0]
    for c in p.candidates:
        end = pose.copy()
        end[:3, 3] += 0.5 * length * c.side * pose[:3, 2]
        gap = C._LazyGeometry(p, [p.kinematics(f, q) for f, q in enumerate(solver.q)], p.solids).contact(c).gap
        assert abs(gap - distance(Sphere(0.015), end, palm.shape, palm.pose).gap) < 1e-9
    # the Jacobian of the capsule's rows and the contacts' rows against central differences
    load = StepLoad(solver.finger_tensions.copy(), sc.gripper.tensions(0.3), solver.external, solver.external,
                    solver.external_moment, solver.external_moment)
    p.candidates = solver._detected[1]
    x = solver._x(p.candidates, load)
    x[p.n_q:p.n_q + p.n_u] += (2e-6, -1e-7, 1e-6, 1e-5)  # moved off the rest: sliding, turned
    n, data = p.size(load), p.data(load)
    r, a = np.zeros(n), np.zeros((n, n))
    p._evaluate(data, x, 1.0, r, a)
    pressed = float(np.sum(np.maximum(p.split(x)[2][:, 0], 0.0)))
    a[p.n_q + 3, p.n_q + 3] += p.options.turn_damping * pressed * bounding_radius(p.solids[0].shape)
    cols = list(range(p.n_q, n))
    fd = _central_differences(p, data, x, cols, 1e-7)
    rows = slice(p.n_q, n)
    assert np.abs(a[rows][:, cols] - fd[rows]).max() <= 1e-6


def test_a_step_tried_again_after_a_failure_starts_from_the_same_candidates():
    """A step that fails keeps the last state and the candidates found at the end of the
    last step, at that state: the step tried again from it (shorter, as resist's pull does)
    starts from the same candidates, the same objects. A detection made afresh there has no
    line contacts' face points to go on from: a tilted phalanx's line contact would become
    one point, and Table I's pull across the plane at four times the tension stopped 0.8 mm
    early that way. Both attempts are seen through the solve they call."""
    from softrigid.analysis.grasping import close_on
    from softrigid.io.scene import load_scene

    sc = load_scene("paper_power_cylinder")
    solver, grasp = close_on(sc, tension_max=6.0, steps=6)
    assert grasp.converged
    kept = solver._detected
    assert kept is not None and sum(c.side in (-1, 1) for c in kept[1]) == 4  # two line contacts, their ends
    seen, real = [], solver._solve

    def failing(start, load, vector, what, budget=None):
        seen.append(list(solver.problem.candidates))
        return False, start, "newton", "made to fail"

    solver._solve = failing
    res = solver.step(tensions=sc.gripper.tensions(6.5))
    assert not res.converged and solver._detected is kept

    def watched(start, load, vector, what, budget=None):
        seen.append(list(solver.problem.candidates))
        return real(start, load, vector, what, budget)

    solver._solve = watched
    res = solver.step(tensions=sc.gripper.tensions(6.25))
    assert res.converged
    assert len(seen) == 2
    for attempt in seen:
        assert len(attempt) == len(kept[1]) and all(a is b for a, b in zip(attempt, kept[1]))
    assert solver._detected is not kept  # the next step's, found at the end of this one
