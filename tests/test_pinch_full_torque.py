"""The built-in pinch closes on the cube at the full motor torque (issue 22): 2.5 N*m through a 10 mm
pulley shared by the differential's two outputs, 125 N a tendon, in Table I's 100 tension steps.

Before two finger boxes' gap was their distance, the closing stopped at 82.5 N on parts of one finger
pressing each other while coal put them 0.5-0.78 mm apart; with that fixed it stopped at 81.25 N, where
the distal phalanges' tip corners reach the cube's lower edge (a phalanx's corner passing over a box
object's edge, whose point gap switched faces there). Measuring the phalanges' line ends on the cube
as two boxes, the closing passed that as a limit point (the tips snap past the edge, followed in
travel control) and reached 125 N; but that measure gave both ends of a phalanx flat on the cube one
point, and the pinch pulled across its plane failed uncertified (tests/test_friction.py): it was left
out, and the closing stops at 82.5 N again (a strict xfail until the line ends pass the edge).

The closing takes ~48 s of CPU (9,800 residual evaluations, most around the limit point; 4 min wall
on the shared 2-core machine): run with ``SOFTRIGID_SLOW_TESTS=1``.
"""

import os

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(not os.environ.get("SOFTRIGID_SLOW_TESTS"),
                                reason="the full-torque pinch closing takes ~48 s CPU, 4 min on 2 shared cores "
                                       "(SOFTRIGID_SLOW_TESTS=1 runs it)")


@pytest.mark.xfail(strict=True, reason="the distal phalanges' line ends do not pass the cube's lower edge: "
                                      "no equilibrium past 82.5 N")
def test_the_pinch_closes_on_the_cube_at_full_torque():
    """Every step converges up to 125 N; at the end both fingers touch the cube (their tips on its
    lower edges: the curled fingers' first phalanges also press the palm and their second ones
    their own finger), no pair of bodies overlaps beyond the contact compliance's micrometre
    (coal's distance between every posed finger box and the cube, the palm and the finger's own
    boxes; every pair that presses touching by coal within 1 um), the two fingers mirror each other (tips at x -> -x to 1e-6 m: the cube is held in
    place, the closing symmetric), and the limit point passed is reported between 81.25 and
    83.75 N (the last equilibrium before it and the step after, as the closings of section 5 of
    validation/NOTES.md found)."""
    coal = pytest.importorskip("coal")
    from softrigid.analysis.grasping import close_on
    from softrigid.app.table1_band import full_torque_scene
    from softrigid.io.scene import load_scene

    scene = full_torque_scene(load_scene("paper_pinch_cube"))
    assert scene.motor.tension_max == pytest.approx(125.0)
    solver, grasp = close_on(scene)
    assert grasp.converged, grasp.steps[-1].message
    last = grasp.steps[-1]
    assert last.tension == pytest.approx(125.0)
    assert {c.finger for c in last.contacts if c.object == "cube"} == {"left", "right"}
    assert {c.object for c in last.contacts} <= {"cube", "palm", "left", "right"}
    assert last.max_penetration < 1e-6
    left, right = last.tip_positions
    assert np.allclose(left * [-1, 1, 1], right, atol=1e-6, rtol=0)
    assert grasp.events and all(81.25 <= e.tension <= 83.75 for e in grasp.events)
    # coal on the posed bodies: no finger box into the cube, the palm or its own finger beyond 1 um
    p = solver.problem
    geo = p._geometry([p.kinematics(f, q) for f, q in enumerate(last.q)], p.solids)
    request = coal.DistanceRequest()
    request.enable_signed_distance = True

    def gap(a, b):
        (sa, ga), (sb, gb) = geo[id(a)], geo[id(b)]
        return coal.distance(coal.Box(*sa.size), coal.Transform3s(ga[:3, :3], ga[:3, 3]), coal.Box(*sb.size),
                             coal.Transform3s(gb[:3, :3], gb[:3, 3]), request, coal.DistanceResult())

    from softrigid.geometry import Box

    pairs = [(a, b) for a, b in p._pair_list()[0] if isinstance(geo[id(a)][0], Box) and isinstance(geo[id(b)][0], Box)]
    assert len(pairs) > 20
    for a, b in pairs:
        assert gap(a, b) > -1e-6, (a.label, b.label)
    # and every pair of boxes that presses touches by coal (no force across a gap: a phantom contact)
    from softrigid.contact.records import candidate_key

    pressed = [c for c in p.candidates if solver.multipliers.get(candidate_key(c), np.zeros(3))[0] > 1e-9
               and isinstance(geo[id(c.a)][0], Box) and isinstance(geo[id(c.b)][0], Box)]
    assert {c.b.label for c in pressed} >= {"cube"}
    for c in pressed:
        assert gap(c.a, c.b) < 1e-6, (c.a.label, c.b.label)
