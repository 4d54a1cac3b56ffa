"""Self-contact against coal's distance between the posed phalanx boxes (issue 22's checks).

tests/test_self_contact.py folds a finger of three soft pins until its last phalanx meets its
first, and checks with coal (through softrigid.geometry.distance) that the boxes never overlap.
Here the contact the solver reports is checked against coal called directly (its own request,
GJK/EPA at 1e-12, signed distance on) on boxes posed from the finger's forward kinematics
(independent of the contact code's bodies): the gap of every converged state's self-contact
record is coal's signed distance between the two boxes, and its points lie on both boxes.
"""

import numpy as np
import pytest

coal = pytest.importorskip("coal")

from test_self_contact import H, L, W, _finger  # noqa: E402 (tests/ is on the path, as for conftest)

from softrigid.contact import ContactOptions, ContactSolver  # noqa: E402
from softrigid.mechanics.kinematics import forward  # noqa: E402

HALF = np.array([L, H, W]) / 2


def _boxes(model, q):
    """(3, 4, 4) the phalanx boxes' poses: each link frame moved by L/2 along its x (the box's centre)."""
    chain = model.chains[0]
    state = forward(chain, np.asarray(q))
    out = []
    for m in range(3):
        g = state.pose(chain.link_frames[m]).copy()
        g[:3, 3] += g[:3, 0] * L / 2
        out.append(g)
    return out


def _coal_gap(a, b) -> float:
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    result = coal.DistanceResult()
    return coal.distance(coal.Box(L, H, W), coal.Transform3s(a[:3, :3], a[:3, 3]),
                         coal.Box(L, H, W), coal.Transform3s(b[:3, :3], b[:3, 3]), request, result)


def test_self_contact_gaps_are_coals_distance_between_the_posed_boxes():
    """Up to the last converged tension (the fold stops on the first phalanx at about 5 N): every
    self-contact record's gap is coal's distance between the first and the last phalanx to 1e-12 m
    (both near 1e-11 m of overlap once pressed: the solver's compliance), and each of its points
    lies on the surface of both boxes to 1e-12 m (an edge of one across an edge of the other)."""
    model = _finger()
    solver = ContactSolver(model, [], ContactOptions(friction=0.5))
    pressed = 0
    for t in np.concatenate([np.linspace(0.5, 5.0, 10), np.linspace(5.05, 6.0, 20)]):
        res = solver.step(np.array([t]))
        if not res.converged:
            break
        boxes = _boxes(model, res.q[0])
        own = [c for c in res.contacts if c.object == "f"]
        for c in own:
            assert c.body == "link:0"  # the first phalanx, touched by the last
            assert c.gap == pytest.approx(_coal_gap(boxes[0], boxes[2]), abs=1e-12)
            for box in (boxes[0], boxes[2]):
                local = box[:3, :3].T @ (np.asarray(c.point) - box[:3, 3])
                assert np.all(np.abs(local) <= HALF + 1e-12)  # inside or on the box
                assert np.min(HALF - np.abs(local)) < 1e-12  # on its surface
        pressed += any(c.normal_force > 0 for c in own)
    assert pressed >= 2  # the check saw pressed states, not only open candidates


def _coal_box_gap(sa, ga, sb, gb) -> float:
    """coal's signed distance (GJK/EPA at 1e-12) between two posed boxes (softrigid Box, 4x4 pose)."""
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    result = coal.DistanceResult()
    return coal.distance(coal.Box(*sa.size), coal.Transform3s(ga[:3, :3], ga[:3, 3]),
                         coal.Box(*sb.size), coal.Transform3s(gb[:3, :3], gb[:3, 3]), request, result)


def _coal_point_gap(point, s, g) -> float:
    """coal's signed distance (m) of a point (a ball of 1e-12 m) to a posed box."""
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    return coal.distance(coal.Sphere(1e-12), coal.Transform3s(np.eye(3), np.asarray(point, dtype=float)),
                         coal.Box(*s.size), coal.Transform3s(g[:3, :3], g[:3, 3]), request, coal.DistanceResult())


def test_pinch_self_contact_gaps_during_the_steps_are_coals_distance():
    """The pinch gripper closing on the cube to 80 N (tension control, 1.25 N steps, the cube held
    in place as close_on does; self-contact on, its default): at each converged state, every
    candidate of two bodies of one finger (phalanx on phalanx across a bent joint, joint piece on
    phalanx) has the gap the step solved with (along the normal kept from the step's detection,
    the boxes turned within the step) equal to coal's signed distance between the posed boxes:
    never above it (1e-10 m: coal and the closest features agree to ~4e-12 m), and at most
    KEPT_GAP (1 um) below it (where the kept normal's gap is that near the distance, it stays:
    a corner pressed on a corner keeps the normal it met along; 3.4e-9 m below seen). A corner on the other box's face (two faces within
    0.1 rad of flush) is its own candidate, its gap the corner's height over that face's plane:
    never above coal's distance of the corner to the box, and a pressed one (gap <= 1 um)
    within 1 um of touching by coal. Before the gap was the distance, at 82.5 N link:1 and
    joint:2 pressed link:2 of their own finger (3.15 N, 0.53 N) while coal put them 0.50-0.78 mm
    apart."""
    from softrigid.analysis.grasping import solver_for
    from softrigid.contact._geometry_kernels import KEPT_GAP
    from softrigid.contact.kinds import is_corner_of_a, is_corner_of_b
    from softrigid.io.scene import load_scene

    scene = load_scene("paper_pinch_cube")
    solver = solver_for(scene)
    solver.hold(True)  # the cube held in place as the fingers close on it (close_on's)
    p = solver.problem
    checked = apart = corners = 0
    for t in np.arange(1.25, 80.0 + 1e-9, 1.25):
        res = solver.step(tensions=scene.gripper.tensions(t))
        assert res.converged, (t, res.message)
        geo = p._geometry([p.kinematics(f, q) for f, q in enumerate(res.q)], p.solids)
        for c in p.candidates:
            if c.a.kind.name == "SOLID" or c.b.kind.name == "SOLID" or c.a.finger != c.b.finger:
                continue
            prox = geo.contact(c)
            if is_corner_of_a(c.side) or is_corner_of_b(c.side):
                corner, other = (prox.point_a, c.b) if is_corner_of_a(c.side) else (prox.point_b, c.a)
                own = _coal_point_gap(corner, *geo[id(other)])
                assert prox.gap <= own + 1e-10, (t, c.a.label, c.b.label, prox.gap, own)
                if prox.gap <= 1e-6:
                    assert own <= 1e-6
                corners += 1
                continue
            ref = _coal_box_gap(*geo[id(c.a)], *geo[id(c.b)])
            assert ref - KEPT_GAP - 9.0 * max(-ref, 0.0) - 1e-10 <= prox.gap <= ref + 1e-10, \
                (t, c.a.label, c.b.label, prox.gap, ref)
            apart += ref > KEPT_GAP
            checked += 1
    # the check saw the pairs within the detection margin (from ~75 N: 20 measures of two boxes
    # apart, 40 of corners, seen); at 77.5 N the gap along the kept normal of joint:2 on link:2
    # was 1.869 mm where coal says 1.928 mm, before the distance was the gap
    assert checked >= 16 and apart >= 16 and corners >= 20


def test_self_contact_jacobian_equals_central_differences():
    """The folding finger of three soft pins pressed on its own first phalanx (5.5 N, the last
    phalanx's edge on the first's face, friction 0.5, stuck): the contact problem's Jacobian in
    the finger's unknowns (its joint rows and the contact's three rows) equals central
    differences of its residual, h = 1e-10 rad (below the 5e-11 m overlap over the 30 mm
    phalanx, so that no difference crosses the contact's opening; round-off ~1e-16 / 1e-10 of a
    scaled row of order 1), to 1e-5 scaled. The turning face normal (turning_normal_rows) and the
    force's point sliding on the face are in it."""
    from test_contact import _central_differences

    from softrigid.contact.load import StepLoad

    model = _finger()
    solver = ContactSolver(model, [], ContactOptions(friction=0.5))
    for t in np.concatenate([np.linspace(0.5, 5.0, 10), np.linspace(5.05, 5.5, 10)]):
        res = solver.step(np.array([t]))
        assert res.converged, res.message
    assert any(c.normal_force > 0.01 for c in res.contacts if c.object == "f")
    p = solver.problem
    held = solver.finger_tensions.copy()
    load = StepLoad(held, held, solver.external, solver.external, solver.external_moment, solver.external_moment)
    p.candidates = solver._detected[1]
    x = solver._x(p.candidates, load)
    n, scale, data = p.size(load), p.scale(load), p.data(load)
    r, a = np.zeros(n), np.zeros((n, n))
    p._evaluate(data, x, 1.0, r, a)
    cols = list(range(p.n_q)) + list(range(p.n_q + p.n_u, n))
    fd = _central_differences(p, data, x, cols, 1e-10)
    assert float(np.max(np.abs(fd - a[:, cols]) * scale[:, None])) < 1e-5
