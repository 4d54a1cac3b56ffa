"""The bodies' geometry at a state, computed on first use, and the candidates' contacts
(:class:`PosedGeometry`)."""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import NDArray

from ..geometry import Box, Capsule, ConvexMesh, Cylinder, Proximity, Sphere, distance
from ..geometry.points import SPHERE, primitive
from ._geometry_kernels import face_contact, joint_pieces, link_boxes, roll_geometry
from .bodies import _NO_TANGENT, Body, body_geometry, fast_box
from .frames import _world
from .kinds import BodyKind, Feature, is_corner_of_a, is_corner_of_b, is_line_end
from .pairs import (
    _contact,
    _corner_on_face,
    _face,
    _finger_boxes,
    _smooth_on_face,
    _support_contact,
)
from .records import Candidate

Array = NDArray[np.float64]


class PosedGeometry(dict):
    """Body geometry computed on first use (``geo[id(body)] -> (shape, pose)``), and the
    candidates' contacts (:meth:`contact`)."""

    def __init__(self, problem, states, solids):
        super().__init__()
        self.bodies = problem._bodies
        self.problem, self.states, self.solids = problem, states, solids
        self.pairs: dict = {}  # (id(a), id(b)) -> the pair's distance
        self.contacts: dict = {}  # id(candidate) -> (the candidate, its contact)
        self.frames: dict = {}  # id(body) -> its pose's rotation (3, 3) and origin (3,), contiguous
        self.on_face: dict = {}  # id(candidate) -> whether its contact was measured from its face point
        self.joints: dict = {}  # finger -> its joint pieces' box poses (J, 4, 4), half sizes (J, 3), sizes: _joints
        self.links: dict = {}  # finger -> its phalanges' box poses (L, 4, 4) (those of ContactProblem._links)

    def same(self, states, solids) -> bool:
        """Whether this geometry holds at ``states`` (a finger's None: not needed) and
        ``solids``: the same state objects where both have one, the same solid poses. The
        states it lacks are taken from ``states``."""
        if len(states) != len(self.states) or any(s is not None and t is not None and s is not t
                                                  for s, t in zip(states, self.states)):
            return False
        if any(a.pose.tobytes() != b.pose.tobytes() for a, b in zip(solids, self.solids)):
            return False
        self.states = [t if t is not None else s for s, t in zip(states, self.states)]
        return True

    def __missing__(self, key):
        body = self.bodies[key]
        at = self.problem._box_at.get(key)
        if at is not None:  # a joint piece or a phalanx: from its finger's boxes, made at once
            if body.kind == BodyKind.JOINT:
                poses, halves, sizes = self._joints(body.finger)
                value = self[key] = (fast_box(sizes[at], halves[at]), poses[at])
            else:
                value = self[key] = (body.box, self._links(body.finger)[at])
            return value
        chain = self.problem.chains[body.finger] if body.finger >= 0 else None
        state = self.states[body.finger] if body.finger >= 0 else None
        value = self[key] = body_geometry(body, chain, state, self.solids)
        return value

    def finger_boxes(self, finger: int) -> tuple[Array, Array, Array]:
        """The box poses of a finger's phalanges (L, 4, 4; those of ``ContactProblem._links``)
        and of its joint pieces (J, 4, 4; ``ContactProblem._joint_pieces``), and the pieces'
        half sizes (J, 3) (m)."""
        joints = self._joints(finger)
        return self._links(finger), joints[0], joints[1]

    def _joints(self, finger: int) -> tuple[Array, Array, list]:
        """The poses (J, 4, 4), half sizes (J, 3, read-only) and sizes (J tuples) (m) of a
        finger's joint pieces' boxes, every piece's in one call (:func:`._geometrykernels joint_pieces`)."""
        known = self.joints.get(finger)
        if known is None:
            bodies, elements, half_lengths, sections = self.problem._joint_pieces[finger]
            state = self.states[finger]
            poses, chords = np.empty((len(bodies), 4, 4)), np.empty(len(bodies))
            joint_pieces(state.element_bases, state.element_tips, state.twists, elements, half_lengths, poses, chords)
            sizes = np.empty((len(bodies), 3))
            sizes[:, 0], sizes[:, 1:] = np.maximum(chords, 1e-6), sections
            halves = 0.5 * sizes  # Box.half of each
            halves.setflags(write=False)
            known = self.joints[finger] = (poses, halves, [tuple(size) for size in sizes.tolist()])
        return known

    def _links(self, finger: int) -> Array:
        """The poses (L, 4, 4) of a finger's phalanges' boxes (those of
        ``ContactProblem._links``), in one call (:func:`._geometrykernels link_boxes`)."""
        known = self.links.get(finger)
        if known is None:
            bodies, elements, offsets, half_lengths = self.problem._links[finger]
            known = self.links[finger] = np.empty((len(bodies), 4, 4))
            link_boxes(self.states[finger].element_tips, elements, offsets, half_lengths, known)
        return known

    def frame(self, key) -> tuple[Array, Array]:
        """The rotation (3, 3) and origin (3,) of a body's pose (``key``: its id), contiguous
        copies (what the compiled kernels take), made once."""
        known = self.frames.get(key)
        if known is None:
            g = self[key][1]
            known = self.frames[key] = (np.ascontiguousarray(g[:3, :3]), np.ascontiguousarray(g[:3, 3]))
        return known

    def contact(self, cand: "Candidate"):
        """:func:`_contact` of a candidate (computed once per candidate: a step's last
        evaluation and its result read the same); the pair's distance computed once for
        both ends of a line contact.

        The end of a line contact found on a face of a box, against a curved primitive
        (cylinder, sphere, capsule), needs no distance: its polish along that face starts
        from the candidate's point, carried by the box (the gap along the face is convex
        there, and Newton's steps on it reach the same minimiser from either start)."""
        known = self.contacts.get(id(cand))
        if known is None or known[0] is not cand:
            known = self.contacts[id(cand)] = (cand, self._measure(cand))
        return known[1]

    def measured(self, cand: "Candidate") -> bool:
        """Whether the candidate's contact is known here (:meth:`contact` or :meth:`keep`)."""
        known = self.contacts.get(id(cand))
        return known is not None and known[0] is cand

    def keep(self, cand: "Candidate", prox, on_face: Optional[bool] = None) -> None:
        """Keep a candidate's contact measured elsewhere (by a compiled call, as
        :meth:`_measure` would; from its face point: ``on_face``, whether it is still on that face)."""
        self.contacts[id(cand)] = (cand, prox)
        if on_face is not None:
            self.on_face[id(cand)] = on_face

    def roll(self, curved: "Body", point_c: Array, flat: "Body", point_f: Array, normal: Array,
             radius: Optional[float] = None):
        """:func:`._geometry_kernels.roll_geometry` (``_roll`` compiled) of a face of box ``flat``
        at its point ``point_f`` (3,) on the primitive ``curved`` at ``point_c`` (3,), the unit
        ``normal`` (3,) from the box: ``(rho, state, t)``, b's radius (m) and the face's unit
        tangent (3,) where it rolls (``state`` 2), else ``(0.0, state, zeros)``. ``radius``: a
        convex mesh's radius there where it is smoothed on that face (its contact's
        ``Proximity.radius``): it rolls as a sphere of that radius would."""
        if radius is not None and isinstance(self[id(curved)][0], ConvexMesh):
            kind, dims = SPHERE, np.array([float(radius), 0.0, 0.0])
        else:
            kind, dims = primitive(self[id(curved)][0])
        t = np.empty(3)
        rho, state = roll_geometry(kind, dims, *self.frame(id(curved)), point_c, *self.frame(id(flat)),
                                   np.array(self[id(flat)][0].half), point_f, normal, t)  # (writeable: one kernel type)
        return (float(rho), state, t) if state == 2 else (0.0, state, _NO_TANGENT)

    def face_end(self, cand: "Candidate"):
        """The contact of a line contact's end measured from its face point (as
        :meth:`contact`), or None where that does not hold (not such a candidate, or the
        point rolled off the face)."""
        prox = self.contact(cand)
        return prox if self.on_face.get(id(cand), False) else None

    def _measure(self, cand: "Candidate"):
        """:meth:`contact`, computed."""
        sa, ga = self[id(cand.a)]
        sb, gb = self[id(cand.b)]
        if _finger_boxes(cand.a, sa, cand.b, sb):  # no distance: a corner on a face, or two corners
            if is_corner_of_a(cand.side):  # a corner of a on b's face (_corners)
                return _corner_on_face(sb, gb, _face(gb, -cand.normal),
                                       _world(self.problem._attachment(cand.a, self.states, self.solids),
                                              cand.local_a)).swapped()
            if is_corner_of_b(cand.side):  # a corner of b on a's face
                return _corner_on_face(sa, ga, _face(ga, cand.normal),
                                       _world(self.problem._attachment(cand.b, self.states, self.solids), cand.local_b))
            hint = _world(self.problem._attachment(cand.a, self.states, self.solids), cand.local_a)
            return _support_contact(sa, ga, sb, gb, cand.normal, hint)
        if cand.a.kind != BodyKind.SOLID and isinstance(sa, Box) and isinstance(sb, Box) and cand.b.kind == BodyKind.SOLID \
                and not is_line_end(cand.side):
            # a finger's box on a box object (a cube pinched): as two finger boxes, their distance
            # but near touching (a phalanx's corner passing over the object's edge: the point gap
            # of the corner switches faces there, a turn of 90 degrees within the compliance);
            # not a line contact's end (a phalanx's face flat on the object's: each end its own
            # point, below; the support contact gives both ends one point, and a pinch pulled
            # across its plane then holds no moment: tests/test_friction.py)
            hint = _world(self.problem._attachment(cand.a, self.states, self.solids), cand.local_a)
            return _support_contact(sa, ga, sb, gb, cand.normal, hint)
        if cand.side != Feature.CLOSEST and cand.face_a is not None and isinstance(sa, Box) and \
                isinstance(sb, (Cylinder, Sphere, Capsule)):
            # _contact from the face point (8 Newton steps), compiled with its moves to that end
            kind, dims = primitive(sb)
            point_a, point_b, normal = np.empty(3), np.empty(3), np.empty(3)
            gap, inside = face_contact(kind, dims, *self.frame(id(cand.b)), *self.frame(id(cand.a)), np.array(sa.half),
                                       cand.face_a[0], cand.face_a[1], float(cand.side), 8, point_a, point_b, normal)
            # still inside that face along its length (not rolled onto an edge, maybe past it): done
            self.on_face[id(cand)] = bool(inside)
            if inside:
                return Proximity(float(gap), point_a, point_b, normal)
        if abs(cand.side) <= Feature.LINE_END:
            on_face = _smooth_on_face(sa, ga, sb, gb, cand.normal, cand.side)  # an object lying on the palm
            if on_face is not None:
                return on_face
        key = (id(cand.a), id(cand.b))
        prox = self.pairs.get(key)
        if prox is None:
            prox = self.pairs[key] = distance(sa, ga, sb, gb)
        return _contact(sa, ga, sb, gb, cand.side, prox, toward=cand.normal)


