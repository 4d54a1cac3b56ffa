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
