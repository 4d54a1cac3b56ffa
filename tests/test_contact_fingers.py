"""Finger against finger: two fingertips that meet with no object between them (issue 9).

The closings are checked against an independent reference: each finger solved alone
by :func:`softrigid.mechanics.statics.solve` from its rest shape, with the contact
forces of the closing as dead point loads on its bodies, must come to the same ``q``.
"""

import dataclasses as dc

import numpy as np

import pytest

from softrigid.analysis.grasping import close_on
from softrigid.io.design import load_design
from softrigid.mechanics.kinematics import forward
from softrigid.mechanics.statics import SolverOptions, Wrench, solve
from softrigid.model.scene import ContactSettings, Motor, Scene


def _softer(design, finger: int, factor: float):
    """The design with every soft joint of one finger ``factor`` times as stiff (Young's modulus)."""
    f = design.fingers[finger]
    modules = tuple(dc.replace(m, joint=dc.replace(m.joint, material=dc.replace(
        m.joint.material, youngs_modulus=m.joint.material.youngs_modulus * factor))) for m in f.modules)
    fingers = list(design.fingers)
    fingers[finger] = dc.replace(f, modules=modules)
    return dc.replace(design, fingers=tuple(fingers))


def _closing(design, friction: float, tension: float = 30.0, steps: int = 60):
    scene = Scene(design, (), ContactSettings(friction), Motor("tension", tension, steps=steps))
    return close_on(scene)


def _alone(solver, step, start):
    """Each finger solved alone under the step's tension and gravity, the contact forces
    of the step as dead loads at their points, Newton from ``start`` (the closing's
    previous step: a finger under a dead load has other equilibria far away): its ``q``."""
    p = solver.problem
    names = [c.finger.name for c in p.chains]
    loads = [[] for _ in p.chains]
    for c in step.contacts:
        force_b = np.asarray(c.force)
        point_a = np.asarray(c.point)
        point_b = point_a + c.gap * np.asarray(c.normal)  # Proximity: point_b - point_a = gap * normal
        for name, body, force, point in ((c.finger, c.body, -force_b, point_a), (c.object, None, force_b, point_b)):
            f = names.index(name)
            chain = p.chains[f]
            kind, module = (body or _body_of(c, step, solver)).split(":")
            assert kind == "link"  # the fingertips meet on their distal phalanges
            frame = chain.link_frames[int(module)]
            g = forward(chain, step.q[f]).pose(frame)
            loads[f].append(Wrench(frame, force=force, point=g[:3, :3].T @ (point - g[:3, 3])))
    options = SolverOptions(tolerance=1e-12, max_iterations=60)
    out = []
    for f, chain in enumerate(p.chains):
        eq = solve(chain, tension=float(step.finger_tensions[f]), gravity=p.gravity, loads=loads[f],
                   q0=start.q[f], options=options)
        assert bool(eq.converged), eq.message
        out.append(np.asarray(eq.q))
    return out


def _same(chain, q, step, f):
    """The reference ``q`` is the closing's: the in-plane strains to 1e-9 (both solved to a
    scaled residual of 1e-9, 1e-10 seen), the out-of-plane ones (1/m, set by how the
    line's two ends share the force: soft, ~1e-7 around 0) to 1e-6 (1e-8 rad over a
    10 mm joint), the tip to 1e-9 m."""
    assert np.allclose(q, step.q[f], atol=1e-6, rtol=0), np.abs(q - step.q[f]).max()
    tip = forward(chain, q).pose(chain.tip_frame)[:3, 3]
    assert np.allclose(tip, step.tip_positions[f], atol=1e-9, rtol=0)


def _body_of(record, step, solver):
    """The body of the finger ``record.object`` that touches: the candidate's ``b``."""
    p = solver.problem
    for cand in p.candidates:
        if cand.a.label == record.body and p.chains[cand.b.finger].finger.name == record.object:
            return cand.b.label
    raise AssertionError("no candidate for the record")


@pytest.fixture(scope="module")
def pinch_frictionless():
    return _closing(load_design("paper_pinch"), 0.0)


def test_pinch_tips_meet_and_press_up_to_the_motor_tension(pinch_frictionless):
    solver, grasp = pinch_frictionless
    assert grasp.converged and len(grasp.steps) == 60 and grasp.steps[-1].tension == pytest.approx(30.0)
    touching = [s for s in grasp.steps if s.contacts]
    assert len(touching) >= 40  # they meet at ~5 N of the 30 N and stay pressed
    for s in grasp.steps:
        # the compliance (1e-9 m/N) at ~1 N: ~1e-9 m, well within the 1e-6 m
        assert s.max_penetration < 1e-6
    last = grasp.steps[-1]
    assert {(c.finger, c.body, c.object) for c in last.contacts} == {("left", "link:2", "right")}
    assert len(last.contacts) == 2  # the two ends of the line contact across the width
    total = np.sum([c.force for c in last.contacts], axis=0)
    # mirror symmetry about x = 0: the force between the tips is along x; its ends share it equally
    assert abs(total[1]) < 1e-9 * abs(total[0]) + 1e-12 and abs(total[2]) < 1e-12
    n0, n1 = (c.normal_force for c in last.contacts)
    # their split is set by the fingers' stiff twist and the compliance, solved to the
    # driver's tolerance (1e-9 m on g + c lambda_n): equal to ~1e-8 (5e-9 seen)
    assert n0 == pytest.approx(n1, rel=1e-6) and n0 > 0.1
    for c in last.contacts:
        assert c.normal[0] == pytest.approx(1.0, abs=1e-12)
        assert c.friction_force == 0.0


def test_pinch_tips_are_at_mirror_positions(pinch_frictionless):
    _, grasp = pinch_frictionless
    for s in grasp.steps:
        left, right = s.tip_positions
        # the two fingers are mirror images about the plane x = 0: the solution is too
        assert np.allclose(left * [-1, 1, 1], right, atol=1e-9, rtol=0)


def test_pinch_contact_force_reproduces_each_finger_alone(pinch_frictionless):
    """Independent reference: the finger statics, one finger at a time."""
    solver, grasp = pinch_frictionless
    step = grasp.steps[-1]
    for f, q in enumerate(_alone(solver, step, grasp.steps[-2])):
        assert np.abs(q - grasp.steps[-2].q[f]).max() > 1e-3  # a solve over a distance
        _same(solver.problem.chains[f], q, step, f)
    # and without the contact force the finger would close much further
    free = solve(solver.problem.chains[0], tension=30.0, gravity=solver.problem.gravity)
    assert np.abs(np.asarray(free.q) - step.q[0]).max() > 1e-2


def test_pinch_with_friction_is_the_frictionless_closing():
    """By symmetry the tips' friction forces cancel (Newton's third law between mirror
    images): friction changes nothing."""
    solver, grasp = _closing(load_design("paper_pinch"), 0.5, steps=30)
    assert grasp.converged and grasp.steps[-1].tension == pytest.approx(30.0)
    last = grasp.steps[-1]
    assert len(last.contacts) == 2 and all(c.friction_force < 1e-9 for c in last.contacts)
    ref = _alone(solver, last, grasp.steps[-2])
    for f, q in enumerate(ref):
        _same(solver.problem.chains[f], q, last, f)


def _reference_steps(solver, grasp, every: int = 1, pad=None):
    """Every ``every``-th touching step (and the last) reproduced by each finger alone;
    with ``pad`` (finger, module), only steps touching that phalanx's pad (a corner on a
    face: the two forces on one line, as :func:`_alone` puts them)."""
    touching = [k for k, s in enumerate(grasp.steps) if s.contacts and k > 0 and (pad is None or all(
        np.allclose(c.normal, _pad(solver, s, *pad), atol=1e-12) for c in s.contacts))]
    assert touching
    for k in touching[::every] + touching[-1:]:
        for f, q in enumerate(_alone(solver, grasp.steps[k], grasp.steps[k - 1])):
            _same(solver.problem.chains[f], q, grasp.steps[k], f)


def test_unequal_fingers_one_slides_on_the_other():
    """A finger 0.7 times as stiff: the fingertips meet off the middle, the softer one's
    tip corner slides (Coulomb, mu = 0.5) down the stiffer one's pad. Up to 15 N (the
    corner reaches the end of that pad at ~16.5 N: see the report)."""
    solver, grasp = _closing(_softer(load_design("paper_pinch"), 1, 0.7), 0.5, tension=15.0, steps=30)
    assert grasp.converged and grasp.steps[-1].tension == pytest.approx(15.0)
    touching = [s for s in grasp.steps if s.contacts]
    assert len(touching) >= 15
    for s in grasp.steps:
        assert s.max_penetration < 1e-6
    last = grasp.steps[-1]
    assert {(c.finger, c.body, c.object) for c in last.contacts} == {("left", "link:2", "right")}
    left, right = last.tip_positions
    assert right[1] < left[1] - 5e-3  # the softer finger went under
    for c in last.contacts:
        assert c.state == "slip"
        # sliding: the friction force is on the cone (the solver's own slip test is 1e-6)
        assert c.friction_force == pytest.approx(0.5 * c.normal_force, rel=1e-6)
        # a corner on the stiffer finger's pad: the normal is that pad's (link:2's +y axis)
    for c in last.contacts:
        assert np.allclose(c.normal, _pad(solver, last, 0, 2), atol=1e-12)
    _reference_steps(solver, grasp, every=3, pad=(0, 2))


def _pad(solver, step, finger, module):
    """The outward normal (3,) of a phalanx's pad (its link frame's +y) at a step."""
    chain = solver.problem.chains[finger]
    return forward(chain, step.q[finger]).pose(chain.link_frames[module])[:3, 1]


def test_power_fingertips_meet_and_press():
    """The power fingers (three phalanges each) meet at their tips at ~9 N, corner to
    corner, and press them together up to 30 N, through their end faces coming flush at
    ~29.5 N (there each tip's corners bear on the other's end face)."""
    solver, grasp = _closing(load_design("paper_power"), 0.5)
    assert grasp.converged and grasp.steps[-1].tension == pytest.approx(30.0)
    assert sum(1 for s in grasp.steps if s.contacts) >= 30
    for s in grasp.steps:
        assert s.max_penetration < 1e-6
        left, right = s.tip_positions
        assert np.allclose(left * [-1, 1, 1], right, atol=1e-9, rtol=0)
    last = grasp.steps[-1]
    assert {(c.finger, c.body, c.object) for c in last.contacts} == {("left", "link:2", "right")}
    # flush: corners of the tips on the other's end face, both faces within 0.1 rad of the mirror plane
    assert len(last.contacts) >= 2 and all(c.normal[0] > np.cos(0.1) for c in last.contacts)
    total = np.sum([c.force for c in last.contacts], axis=0)
    assert abs(total[1]) < 1e-9 * np.linalg.norm(total)  # on the right finger: along x (mirror symmetry)
    _reference_steps(solver, grasp, every=10)


def _pose(angle: float, x: float, y: float) -> np.ndarray:
    g = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    g[:2, :2] = [[c, -s], [s, c]]
    g[:2, 3] = x, y
    return g


def _corners_pose() -> np.ndarray:
    """b (as a, turned 0.2 rad) with its corner (-x, -y) 2 mm from a's corner (+x, +y) along their diagonal."""
    g = _pose(0.2, 0.0, 0.0)
    rot = g[:3, :3]
    d = rot @ np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    g[:3, 3] = rot @ [0.0125, 0.008, 0.0] + 0.002 * d - rot @ [-0.0125, -0.008, 0.0]
    return g


@pytest.mark.parametrize("case", ["b's corner on a's face", "a's corner on b's face", "corners"])
def test_support_gap_is_the_distance_apart_and_the_depth_along_the_normal_overlapping(case):
    """Two phalanx boxes in one plane, against coal's GJK/EPA (independent): apart, the
    separating-axis gap along the closest points' normal is their distance; overlapping,
    moving b by minus that gap along the normal makes them just touch, and the normal
    stays the one it was given (the point-box distance turned to a side face there)."""
    from softrigid.contact.pairs import _support_contact
    from softrigid.geometry import Box, distance

    box = Box((0.025, 0.016, 0.015))
    ga = _pose(0.2, 0.0, 0.0)
    start = {"b's corner on a's face": _pose(0.3, 0.03, 0.004), "a's corner on b's face": _pose(np.pi / 4, 0.03, 0.03),
             "corners": _corners_pose()}[case]
    first = distance(box, ga, box, start)
    normal = first.normal
    on_a = np.abs(ga[:3, :3].T @ normal).max() > 1 - 1e-9
    on_b = np.abs(start[:3, :3].T @ normal).max() > 1 - 1e-9
    assert (on_a, on_b) == {"b's corner on a's face": (True, False), "a's corner on b's face": (False, True),
                            "corners": (False, False)}[case]
    for depth in (1e-3, 1e-5, 0.0, -1e-7, -1e-4):  # the gap sought: apart, touching, overlapping
        gb = start.copy()
        gb[:3, 3] += (depth - first.gap) * normal  # a translation along the normal: gap -> depth
        out = _support_contact(box, ga, box, gb, normal, first.point_a)
        assert out.gap == pytest.approx(depth, abs=1e-9)  # coal's tolerance (1e-9 m) on the first distance
        if depth > 0:
            assert out.gap == pytest.approx(distance(box, ga, box, gb).gap, abs=1e-9)
        moved = gb.copy()
        moved[:3, 3] -= out.gap * out.normal
        assert abs(distance(box, ga, box, moved).gap) < 1e-9  # just touching
        # the normal given, or the face's it is within round-off of
        assert np.linalg.norm(out.normal - normal) < 1e-9
        # both points on their boxes' surfaces, on one line along the normal
        assert np.allclose(out.point_b - out.point_a, out.gap * out.normal, atol=1e-12)
        for p, g in ((out.point_a, ga), (out.point_b, gb)):
            local = np.abs(g[:3, :3].T @ (p - g[:3, 3]))
            assert np.all(local <= box.half + 1e-12) and np.any(np.abs(local - box.half) < 1e-12)


def test_unequal_fingers_stop_where_a_second_contact_opens_between_the_tips():
    """Past 22 N the softer finger's tip corner slides ever faster down the stiffer one's pad
    (1.4 mm per 0.5 N at 22 N), towards where the two tips' end edges meet: a second contact
    between the same two phalanges, which the candidates of a pair (its closest features) do
    not include. The closing keeps its last equilibrium (23.5 N: the tips' line contact
    slipping, no overlap) and stops at 24 N. (Before the gap of two finger boxes was their
    distance, the step to 22.5 N landed far along on a state where the end edges overlapped,
    and said so; now the steps to 23.5 N converge without, and Newton finds none at 24 N.
    Where the wider margin adds the features, the step goes on: the power fingertips' end
    faces coming flush at 29.5 N, test_power_fingertips_meet_and_press.)"""
    solver, grasp = _closing(_softer(load_design("paper_pinch"), 1, 0.7), 0.5, tension=24.0, steps=48)
    assert not grasp.converged
    last = [s for s in grasp.steps if s.converged][-1]
    assert 22.0 <= last.tension < 24.0 and last.max_penetration < 1e-6
    assert {(c.finger, c.body, c.object, c.state) for c in last.contacts} == {("left", "link:2", "right", "slip")}


@pytest.mark.parametrize("whose", ["a's corner", "b's corner"])
def test_a_corner_slid_past_the_face_it_pressed_is_as_far_as_coal_says(whose):
    """A corner found on the other box's face, kept along that face's normal over a step, that
    slides past the face's edge within the step: the separating-axis gap along the normal (the
    face's plane) falls below the distance there (a force where the boxes are apart: the
    pinch at full torque stopped on such a phantom self-contact). The support contact's gap is
    the corner's distance to the other box then: against coal's GJK (independent), for corners
    over the face (the plane's gap), at its edge and past it, apart and pressed (compliance
    overlap), continuous through the edge."""
    from softrigid.contact.pairs import _support_contact
    from softrigid.geometry import Box, distance

    box = Box((0.025, 0.016, 0.015))
    ga = _pose(0.0, 0.0, 0.0)
    # b turned 0.3 rad, its lowest corner over a's top face (a's +y face: the normal a -> b +y)
    rot = _pose(0.3, 0.0, 0.0)[:3, :3]
    corner_local = np.array([-0.0125, -0.008, 0.0])  # b's corner lowest along y at this turn
    gaps = []
    for x in (0.004, 0.0124, 0.0125, 0.0126, 0.0135, 0.016):  # a's face ends at x = 12.5 mm
        for lift in (1e-4, -1e-9):
            gb = np.eye(4)
            gb[:3, :3] = rot
            gb[:3, 3] = np.array([x, 0.008 + lift, 0.0]) - rot @ corner_local
            if whose == "a's corner":  # the same pair seen from b: b's face... a's corner on b's face
                out = _support_contact(box, gb, box, ga, np.array([0.0, -1.0, 0.0]), gb[:3, 3] + rot @ corner_local)
                ref = distance(box, gb, box, ga)
            else:
                out = _support_contact(box, ga, box, gb, np.array([0.0, 1.0, 0.0]), np.array([x, 0.008, 0.0]))
                ref = distance(box, ga, box, gb)
            if lift > 0:
                assert out.gap == pytest.approx(ref.gap, abs=1e-9)  # coal's tolerance
                assert np.allclose(out.point_b - out.point_a, out.gap * out.normal, atol=1e-9)
            else:  # pressed over the face: the plane's overlap; past the edge: apart by the corner's distance
                expected = -1e-9 if x <= 0.0125 else ref.gap
                assert out.gap == pytest.approx(expected, abs=1e-9)
            gaps.append((x, lift, out.gap))
    # continuous through the face's edge (12.5 mm): 0.1 mm either side moves the gap by < 0.1 mm
    apart = [g for x, lift, g in gaps if lift > 0]
    assert max(abs(np.diff(apart[1:4]))) < 1.1e-4
