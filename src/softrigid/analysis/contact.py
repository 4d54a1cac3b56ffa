"""Frictional contact statics of a gripper and its objects: quasi-static, path-following.

The unknowns of one step are every finger's ``q``, the displacement of every free
object and three multipliers per contact candidate (normal force ``lambda_n`` and two
friction forces ``lambda_t``, in N, on the second body ``B`` of the pair, along the
normal ``n`` from ``A`` to ``B`` and two tangents). The equations:

* each finger: ``r_f(q_f) + sum_c J_c^T f_c = 0`` (the finger's own forces from the
  solver's backend, the contact forces as dead point loads at the contact points);
* each free object: the balance of its weight, the external load and the contact
  forces (force and moment about its origin);
* each contact, Alart-Curnier's semismooth complementarity: normal
  ``lambda_n - max(0, lambda_n - rho (g + c lambda_n)) = 0`` (``g`` the exact signed
  distance of the two bodies, ``c`` a compliance: 1e-9 m/N by default, so that
  penetration stays under 1e-7 m at 100 N while a redundant set of contacts between
  two rigid bodies keeps a unique solution; the compliant model sets ``c = 1/k``) and
  friction ``lambda_t - proj_{|.| <= mu lambda_n}(lambda_t - rho (s + c lambda_t)) = 0``
  with ``s`` the slip of B's contact point relative to A's over the step, in the
  tangent plane fixed at the start of the step (incremental Coulomb friction: stick
  or slip per contact, so the result depends on the path).

The steps are solved by the one driver (:mod:`softrigid.mechanics.driver`,
interpreted; its scaled norm and its linear systems (Gauss elimination) compiled in
:mod:`._kernels`, on one thread), with its load stepping inside each step. Contacts are
found, not assumed: before a step, every body pair closer than ``margin`` becomes a
candidate (its closest points; where the gap is the same across a body's width, as
between a phalanx and a cylinder in a planar grasp, the two ends of that line instead);
after it, any new overlap adds candidates and the step is solved again. That scan at
the end of a step is kept as the next step's candidates (it is the same state), so
contacts are detected once per step; pairs are culled by bounding spheres, then by
compiled point-to-primitive and separating-axis bounds, before their exact distance.
Inside a step only the candidates' points are updated: the ends of a face's line
contact on a curved primitive are polished along the face from their detection point
(compiled point gaps, :mod:`softrigid.geometry._points`), without a new distance. Where
every candidate is such an end or a smooth object on the palm's face, an evaluation is
one compiled call (:func:`._kernels.evaluate_common`: the
fingers' kinematics, the contacts, the fingers' statics, the objects' rows), whose
kinematics and contacts the end-of-step detection reads; elsewhere it is the steps in
:meth:`ContactProblem._evaluate`, some contacts one compiled call each. Along
a closing Newton starts from a secant prediction (the last step's increments scaled to
the motor's), falling back to the last state if that fails.

Bodies: each phalanx (a box ``length x height x width`` on its link frame), each
soft-joint piece (the convex hull of the rectangular sections at its ends and middle:
the section swept along the deformed rod), the palm, the objects. Free objects move
in the gripper plane and across it (three translations and the rotation about the
plane's normal): point contacts in one plane cannot hold the two tilts, which are kept.
"""

from __future__ import annotations

import copy
import math
import weakref
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import NamedTuple, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import DesignError
from ..geometry import Box, Capsule, ConvexMesh, Cylinder, Proximity, Shape, Sphere, bounding_radius, distance
from ..geometry._points import BOX, point_gap, primitive, separation
from ..mechanics import compiled, driver
from ..mechanics.chain import Chain, Frame
from ..mechanics.compiled import forward, section_pose
from ..mechanics.kinematics import KinematicState
from ..mechanics.statics import SolverOptions, Wrench, _compiled_data, _evaluator, _scale
from . import _friction
from ._kernels import (FACE_END, ON_FACE, POINT_RADIUS, box_contact, contact_rows, drive, evaluate_common,
                       face_contact, face_normal, finger_contact, finger_face_contact, finger_free_contact, gauss_solve,
                       joint_pieces, link_boxes, point_jacobian, roll_geometry, rolling_rows, separations,
                       smooth_on_face, solid_face_contact, solid_on_face_contact, sphere_bounds, turning_normal_rows)
from .gripper import CompiledGripper

Array = NDArray[np.float64]


MAX_TURN = 0.5  # rad: the largest rotation of a free solid within one step
_PROBED = np.array([_friction.PROBE, 0.0, 0.0])  # the multipliers of a closed, sticking contact (ContactProblem.probing)
_PROBED.setflags(write=False)
_NO_COLUMNS, _NO_JACOBIAN = slice(0, 0), np.zeros((3, 0))  # a fixed solid's point or angular velocity Jacobian
_NO_TANGENT = np.zeros(3)
_NO_PULL = np.zeros(3)  # evaluate_common's pull direction where there is no pull
# evaluate_common's probe multipliers: _PROBED (writable: a read-only array is another type to
# numba, and another compilation), or none where not probing (each contact's own)
_PROBED_ARG, _NO_PROBE = _PROBED.copy(), np.zeros(0)

class _Plan(NamedTuple):
    """What :func:`._kernels.evaluate_common` takes that stays the same over a step
    (``ContactProblem._common_plan``), in its order."""

    fingers: tuple  # the first unknowns (F + 1,) and the chains' layouts, reductions, stiffnesses, rest q
    solids: tuple  # the start poses' rotations and origins, free indices, plane normal, masses, centres, radii
    start_coms: Array  # (O, 3) the solids' centres of mass at the step's start (palm frame, m)
    candidates: tuple  # the candidates' arrays (kinds first)
    buffers: tuple  # what the call writes besides the rows: the fingers' kinematics, the contacts (C, 10)
    cands: list  # the candidates (C)
    rows: tuple  # each finger's first rows in the kinematics' buffers: elements (F + 1,), variables (F + 1,)


# ============================================================================ inputs
@dataclass(frozen=True, eq=False)
class Solid:
    """An object or the palm: a shape at a pose, fixed or free.

    ``pose`` (4, 4) palm frame; ``mass`` kg and ``center_of_mass`` (3,) in its frame.
    """

    name: str
    shape: Shape
    pose: Array
    fixed: bool = True
    mass: float = 0.0
    center_of_mass: Array = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class ContactOptions:
    """Settings of the contact solve.

    Attributes:
        friction: Coulomb coefficient.
        compliance: m/N: ``g >= -c lambda_n`` (see the module docstring); the compliant
            model of soft objects is ``1 / stiffness``.
        margin: m: pairs closer than this at the start of a step are candidates.
        rho: N/m: Alart-Curnier's augmentation (any positive value; the solution does
            not depend on it).
        max_rounds: re-solves of a step when new overlaps appear.
        solver: the driver's settings.
        exact: where the semismooth Newton fails a step, solve it by the exact inner
            contact solve of :mod:`._friction`.
        exact_first: try the exact inner solve before the semismooth Newton (where the
            last steps needed it: a path along which Newton cycles on the stick/slip kink).
    """

    friction: float = 0.5
    compliance: float = 1e-9
    margin: float = 2e-3
    rho: float = 1e4
    max_rounds: int = 6
    solver: SolverOptions = SolverOptions(tolerance=1e-9, max_iterations=40, initial_load_step=1.0,
                                          min_load_step=1.0 / 64, max_evaluations=1500, backend="compiled",
                                          line_search_memory=5)
    exact: bool = True
    exact_first: bool = False


# ============================================================================ bodies
@dataclass(frozen=True, eq=False)
class _Body:
    """A body of a finger (``finger >= 0``), an object (``solid >= 0``) or the palm."""

    label: str  # "link:i", "joint:i", an object's name, "palm"
    finger: int = -1
    module: int = -1
    element: int = -1  # the finger element whose tip frame carries the body
    solid: int = -1
    kind: str = ""  # "link", "joint", "solid"
    size: Optional[Array] = None  # link box size
    first: bool = False  # the finger's first joint: touches the palm at its root by design
    section: tuple = ()  # a joint piece's (thickness, width) (m, _joint_section)

    @cached_property
    def box(self) -> Box:
        """A link's box (``size``), made once."""
        return Box(tuple(self.size))


def _finger_bodies(chains: Sequence[Chain]) -> list[_Body]:
    out = []
    for f, chain in enumerate(chains):
        for m, module in enumerate(chain.finger.modules):
            for e in chain.joint_elements(m):
                if not chain.is_revolute[e]:
                    out.append(_Body(f"joint:{m}", f, m, int(e), kind="joint", first=(m == 0),
                                     section=_joint_section(chain, int(e))))
            if module.link is not None:
                link = module.link
                out.append(_Body(f"link:{m}", f, m, chain.link_frames[m].element, kind="link",
                                 size=np.array([link.length, link.height, link.width])))
    return out


def _joint_section(chain: Chain, e: int) -> tuple[float, float]:
    joint = chain.finger.modules[int(chain.element_module[e])].joint
    section = getattr(joint, "section", None)
    thickness = float(getattr(section, "thickness", 0.0) or 0.0)
    width = float(getattr(section, "width", 0.0) or 0.0)
    if not thickness or not width:  # a circle or custom section: a square of equal area
        side = float(np.sqrt(getattr(section, "area", 1e-6)))
        thickness, width = thickness or side, width or side
    return thickness, width


def _body_geometry(body: _Body, chain: Optional[Chain], state: Optional[KinematicState], solids) -> tuple:
    """``(shape, pose)`` of a body in the palm frame, and its attachment pose."""
    if body.kind == "solid":
        s = solids[body.solid]
        return s.shape, s.pose
    if body.kind == "link":
        pose = state.pose(chain.link_frames[body.module])
        centre = pose.copy()
        centre[:3, 3] = pose[:3, 0] * (0.5 * body.size[0]) + pose[:3, 3]
        return body.box, centre
    e = body.element
    thickness, width = body.section
    # the piece's section swept along its chord: a box between its end sections (the
    # element's base and tip), on the mid-section frame (the arc's sag, l^2 kappa / 8, is
    # within the section's rounding)
    start, end = state.element_bases[e, :3, 3], state.element_tips[e, :3, 3]
    chord = math.sqrt((end[0] - start[0]) ** 2 + (end[1] - start[1]) ** 2 + (end[2] - start[2]) ** 2)
    centre = section_pose(state, e, 0.5 * chain.lengths[e])
    centre[:3, 3] = 0.5 * (start + end)
    return _box((max(chord, 1e-6), thickness, width)), centre


def _box(size: tuple[float, float, float], half: Optional[Array] = None) -> Box:
    """``Box(size)`` without its checks, for sizes known valid (three positive finite
    floats, m): a joint piece's box, made at every state; ``half``: its :attr:`Box.half`
    (3,) if known (``0.5 * size``, read-only)."""
    box = object.__new__(Box)
    object.__setattr__(box, "size", size)
    if half is not None:
        box.__dict__["half"] = half  # the cached property's value
    return box


# ============================================================================ contacts
@dataclass(frozen=True, eq=False)
class _Candidate:
    a: _Body
    b: _Body
    side: int  # 0: the closest points; -1 / +1: an end of a line contact across a's width; +-2, +-3 (+-4, +-5): b's (a's) corners on a's (b's) face
    tangents: Array  # (2, 3) fixed over the step
    start_a: Array  # (3,) a's contact point at the start of the step (palm frame)
    start_b: Array
    local_a: Array  # (3,) the same material points, in the attachment frames
    local_b: Array
    normal: Array  # (3,) the normal at the start of the step
    gap: float = float("nan")  # m, at detection: the contact's own (line ends, and overlapping pairs) or the pair's
    face_a: Optional[tuple] = None  # (point (3,), normal (3,)) on a face of box a at detection, in the box's frame


@dataclass(frozen=True)
class ContactRecord:
    """One contact of a solved step (palm frame, SI units).

    ``finger`` is the finger touching (or ``""`` for an object on the palm), ``body``
    its part (``"link:i"``, ``"joint:i"``), ``object`` what it touches (an object's
    name, ``"palm"`` or another finger's name). ``normal`` points from the finger to the
    object; the forces are those on the object; ``state`` is ``"stick"``, ``"slip"`` or
    ``"open"``.
    """

    finger: str
    body: str
    object: str
    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    gap: float
    normal_force: float
    friction_force: float
    state: str
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the whole contact force on the object (N)

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("finger", "body", "object", "point", "normal", "gap", "normal_force",
                                                "friction_force", "state")}


def _tangents(n: Array) -> Array:
    """Two unit tangents (2, 3) across the unit normal ``n`` (3,): ``t1`` across ``n`` and
    the palm's x (or y, for ``n`` near x), and ``n x t1``."""
    n0, n1, n2 = n.tolist()
    h0, h1, h2 = (1.0, 0.0, 0.0) if abs(n0) < 0.9 else (0.0, 1.0, 0.0)
    c0, c1, c2 = n1 * h2 - n2 * h1, n2 * h0 - n0 * h2, n0 * h1 - n1 * h0  # n x helper
    size = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    a0, a1, a2 = c0 / size, c1 / size, c2 / size
    return np.array(((a0, a1, a2), (n1 * a2 - n2 * a1, n2 * a0 - n0 * a2, n0 * a1 - n1 * a0)))  # t1, n x t1


class _LazyGeometry(dict):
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
            if body.kind == "joint":
                poses, halves, sizes = self._joints(body.finger)
                value = self[key] = (_box(sizes[at], halves[at]), poses[at])
            else:
                value = self[key] = (body.box, self._links(body.finger)[at])
            return value
        chain = self.problem.chains[body.finger] if body.finger >= 0 else None
        state = self.states[body.finger] if body.finger >= 0 else None
        value = self[key] = _body_geometry(body, chain, state, self.solids)
        return value

    def finger_boxes(self, finger: int) -> tuple[Array, Array, Array]:
        """The box poses of a finger's phalanges (L, 4, 4; those of ``ContactProblem._links``)
        and of its joint pieces (J, 4, 4; ``ContactProblem._joint_pieces``), and the pieces'
        half sizes (J, 3) (m)."""
        joints = self._joints(finger)
        return self._links(finger), joints[0], joints[1]

    def _joints(self, finger: int) -> tuple[Array, Array, list]:
        """The poses (J, 4, 4), half sizes (J, 3, read-only) and sizes (J tuples) (m) of a
        finger's joint pieces' boxes, every piece's in one call (:func:`._kernels.joint_pieces`)."""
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
        ``ContactProblem._links``), in one call (:func:`._kernels.link_boxes`)."""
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

    def contact(self, cand: "_Candidate"):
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

    def measured(self, cand: "_Candidate") -> bool:
        """Whether the candidate's contact is known here (:meth:`contact` or :meth:`keep`)."""
        known = self.contacts.get(id(cand))
        return known is not None and known[0] is cand

    def keep(self, cand: "_Candidate", prox, on_face: Optional[bool] = None) -> None:
        """Keep a candidate's contact measured elsewhere (by a compiled call, as
        :meth:`_measure` would; from its face point: ``on_face``, whether it is still on that face)."""
        self.contacts[id(cand)] = (cand, prox)
        if on_face is not None:
            self.on_face[id(cand)] = on_face

    def roll(self, curved: "_Body", point_c: Array, flat: "_Body", point_f: Array, normal: Array):
        """:func:`._kernels.roll_geometry` (``_roll`` compiled) of a face of box ``flat``
        at its point ``point_f`` (3,) on the primitive ``curved`` at ``point_c`` (3,), the unit
        ``normal`` (3,) from the box: ``(rho, state, t)``, b's radius (m) and the face's unit
        tangent (3,) where it rolls (``state`` 2), else ``(0.0, state, zeros)``."""
        kind, dims = primitive(self[id(curved)][0])
        t = np.empty(3)
        rho, state = roll_geometry(kind, dims, *self.frame(id(curved)), point_c, *self.frame(id(flat)),
                                   self[id(flat)][0].half, point_f, normal, t)
        return (float(rho), state, t) if state == 2 else (0.0, state, _NO_TANGENT)

    def face_end(self, cand: "_Candidate"):
        """The contact of a line contact's end measured from its face point (as
        :meth:`contact`), or None where that does not hold (not such a candidate, or the
        point rolled off the face)."""
        prox = self.contact(cand)
        return prox if self.on_face.get(id(cand), False) else None

    def _measure(self, cand: "_Candidate"):
        """:meth:`contact`, computed."""
        sa, ga = self[id(cand.a)]
        sb, gb = self[id(cand.b)]
        if _finger_boxes(cand.a, sa, cand.b, sb):  # no distance: a corner on a face, or two corners
            if abs(cand.side) >= 4:  # a corner of a on b's face (_corners)
                return _corner_on_face(sb, gb, _face(gb, -cand.normal),
                                       _world(self.problem._attachment(cand.a, self.states, self.solids),
                                              cand.local_a)).swapped()
            if abs(cand.side) >= 2:  # a corner of b on a's face
                return _corner_on_face(sa, ga, _face(ga, cand.normal),
                                       _world(self.problem._attachment(cand.b, self.states, self.solids), cand.local_b))
            hint = _world(self.problem._attachment(cand.a, self.states, self.solids), cand.local_a)
            return _support_contact(sa, ga, sb, gb, cand.normal, hint)
        if cand.side != 0 and cand.face_a is not None and isinstance(sa, Box) and \
                isinstance(sb, (Cylinder, Sphere, Capsule)):
            # _contact from the face point (8 Newton steps), compiled with its moves to that end
            kind, dims = primitive(sb)
            point_a, point_b, normal = np.empty(3), np.empty(3), np.empty(3)
            gap, inside = face_contact(kind, dims, *self.frame(id(cand.b)), *self.frame(id(cand.a)), sa.half,
                                       cand.face_a[0], cand.face_a[1], float(cand.side), 8, point_a, point_b, normal)
            # still inside that face along its length (not rolled onto an edge, maybe past it): done
            self.on_face[id(cand)] = bool(inside)
            if inside:
                return Proximity(float(gap), point_a, point_b, normal)
        if abs(cand.side) <= 1:
            on_face = _smooth_on_face(sa, ga, sb, gb, cand.normal, cand.side)  # an object lying on the palm
            if on_face is not None:
                return on_face
        key = (id(cand.a), id(cand.b))
        prox = self.pairs.get(key)
        if prox is None:
            prox = self.pairs[key] = distance(sa, ga, sb, gb)
        return _contact(sa, ga, sb, gb, cand.side, prox)


class ContactProblem:
    """The gripper, its solids and the contact candidates, as one system of unknowns.

    ``x = [q_0, ..., q_{F-1}, u_0, ..., u_{O-1}, lambda_0, ...]`` with ``u`` = (translation
    (3,) m, rotation about the plane normal, rad) of each free solid relative to its pose
    at the start of the step.
    """

    def __init__(self, gripper: CompiledGripper, solids: Sequence[Solid], options: ContactOptions,
                 gravity: Optional[Array] = None):
        self.gripper = gripper
        self.chains = gripper.chains
        self.solids = list(solids)
        self.options = options
        self.gravity = np.asarray(gripper.gripper.gravity if gravity is None else gravity, dtype=float)
        self.fingers = _finger_bodies(self.chains)
        self.solid_bodies = [_Body(s.name, solid=i, kind="solid") for i, s in enumerate(self.solids)]
        zs = [c.base[:3, 2] for c in self.chains]
        self.axis = zs[0] / np.linalg.norm(zs[0])
        self.dof = [c.dof for c in self.chains]
        self.q_start = np.concatenate([[0], np.cumsum(self.dof)]).astype(int)
        self.free = [i for i, s in enumerate(self.solids) if not s.fixed]
        self.n_q = int(self.q_start[-1])
        self.n_u = 4 * len(self.free)
        self.candidates: list[_Candidate] = []
        self._radii: dict = {}
        self.position = False  # motor control: False tension, True position (sum of travels held)
        # a pull under displacement control: (solid index, unit direction (3,), the step's
        # displacement of its centre of mass along it, m); its force (N) is an unknown
        self.pull: Optional[tuple[int, Array, float]] = None
        # the exact solve's linearisation: the complementarity rows written as if every
        # candidate were closed and sticking (their gap and slip rows), the balance at x
        self.probing = False
        self.travel = 0.0
        self.travel_from = 0.0
        self.rest_lengths = np.array([compiled.tendon_length(forward(c, c.rest_q)) for c in self.chains])
        self.tensions = np.zeros(len(self.chains))
        self.external = np.zeros((len(self.solids), 3))  # external force at each solid's centre of mass (N)
        self.external_moment = np.zeros(len(self.solids))  # and moment about the plane's normal (N*m)
        self.external_moment_from = np.zeros(len(self.solids))
        self.start_poses = [s.pose.copy() for s in self.solids]
        self.evaluations = 0  # residual-and-Jacobian evaluations so far (what a solve costs)
        self._kinematics: dict = {}  # finger -> (q bytes, its KinematicState)
        self._normals: dict = {}  # (id(a), id(b)) -> the normal of a finger-finger box pair (detect)
        self._pairs_for = None  # (the solids' names and fixed flags, then what _pair_list returns)
        self._sphere_rows = None  # (_pair_list's bodies, their radii, their rows per finger and solid): _spheres
        self._bodies = {id(b): b for b in self.fingers + self.solid_bodies}
        # per finger, its joint pieces, their elements and half lengths (m): _kernels.joint_pieces
        self._joint_pieces = []
        for f, chain in enumerate(self.chains):
            pieces = [b for b in self.fingers if b.finger == f and b.kind == "joint"]
            self._joint_pieces.append((pieces, np.array([b.element for b in pieces], dtype=np.int64),
                                       np.array([0.5 * chain.lengths[b.element] for b in pieces], dtype=float),
                                       np.array([b.section for b in pieces], dtype=float).reshape(-1, 2)))
        # per finger, its phalanges on an element (a box on its frame), their elements, frames
        # on the element's tip and half lengths (m): _kernels.link_boxes; and the ids of those bodies
        self._links = []
        for f, chain in enumerate(self.chains):
            links = [b for b in self.fingers if b.finger == f and b.kind == "link" and
                     chain.link_frames[b.module].element == b.element >= 0]
            self._links.append((links, np.array([b.element for b in links], dtype=np.int64),
                                np.array([chain.link_frames[b.module].offset for b in links],
                                         dtype=float).reshape(-1, 4, 4),
                                np.array([0.5 * b.size[0] for b in links], dtype=float)))
        # a finger's joint piece's or phalanx's id -> its row in _joint_pieces' or _links' arrays
        self._box_at = {id(b): k for bodies in [j[0] for j in self._joint_pieces] + [l[0] for l in self._links]
                        for k, b in enumerate(bodies)}
        self._link_halves = [np.array([b.box.half for b in links[0]], dtype=float).reshape(-1, 3)
                             for links in self._links]
        self._body_rows = None  # (_pair_list's bodies, their rows per finger in finger_boxes' arrays): detect
        self._last_geometry: Optional[_LazyGeometry] = None
        self._posed = None  # (u bytes, the start poses and solids it was made from, poses, solids): posed
        self._swaps: dict = {}  # id(candidate) -> (it, its copy with a and b swapped): _swapped
        # the contacts of a finger's body on a fixed solid in one compiled call each
        # (_kernels.finger_contact); False: the interpreted steps (what the tests compare it with)
        self.fast = True
        # the whole evaluation in one compiled call (_kernels.evaluate_common) where every
        # candidate is of the kinds it takes (_common_plan); False: a call per contact
        self.fused = True
        self.fused_evaluations = 0  # evaluations done by that one call so far
        self._plan = None  # (the candidates, start poses and solids; their plan or None)
        # (the solids' shapes, fixed flags (which are free), masses and centres; the plan's
        # fingers' and solids' arrays)
        self._plan_static = None
        self._fused_last = None  # (the plan, x) of the last evaluation by evaluate_common: its buffers hold x's

    # ------------------------------------------------------------------ unknowns
    @property
    def size(self) -> int:
        return self.n_q + self.n_u + 3 * len(self.candidates) + int(self.position) + int(self.pull is not None)

    @property
    def tension_index(self) -> int:
        """Index in ``x`` of the one tendon tension (N), an unknown under position control."""
        return self.n_q + self.n_u + 3 * len(self.candidates)

    @property
    def pull_index(self) -> int:
        """Index in ``x`` of the pull's force (N), an unknown under displacement control."""
        return self.n_q + self.n_u + 3 * len(self.candidates) + int(self.position)

    def split(self, x: Array):
        qs = [x[self.q_start[f]:self.q_start[f + 1]] for f in range(len(self.chains))]
        u = x[self.n_q:self.n_q + self.n_u].reshape(-1, 4)
        end = self.n_q + self.n_u + 3 * len(self.candidates)
        lam = x[self.n_q + self.n_u:end].reshape(-1, 3)
        return qs, u, lam

    def solid_poses(self, u: Array) -> list[Array]:
        poses = [p.copy() for p in self.start_poses]
        for k, i in enumerate(self.free):
            rot = _axis_rotation(self.axis, u[k, 3])
            g = self.start_poses[i].copy()
            g[:3, :3] = rot @ g[:3, :3]
            g[:3, 3] = rot @ (g[:3, 3] - g[:3, 3]) + g[:3, 3] + u[k, :3]
            poses[i] = g
        return poses

    def with_poses(self, poses) -> list[Solid]:
        return [Solid(s.name, s.shape, p, s.fixed, s.mass, s.center_of_mass) for s, p in zip(self.solids, poses)]

    def posed(self, u: Array) -> tuple[list[Array], list[Solid]]:
        """:meth:`solid_poses` of the free solids' displacements ``u`` (O_free, 4) and the
        solids at them (:meth:`with_poses`), the last ones kept while ``u``, the start poses
        and the solids are the same (a step's last evaluation, its detection and its result
        are at one ``u``). Read them, never write to them."""
        key = u.tobytes()
        last = self._posed
        if last is None or last[0] != key or last[1] is not self.start_poses or last[2] is not self.solids:
            poses = self.solid_poses(u)
            last = self._posed = (key, self.start_poses, self.solids, poses, self.with_poses(poses))
        return last[3], last[4]

    # ------------------------------------------------------------------ geometry
    def kinematics(self, finger: int, q: Array) -> KinematicState:
        """``forward(chain, q)`` of a finger (the compiled one), the last one kept: a step's
        last evaluation, its end-of-step detection and its result are at the same ``q``."""
        key = q.tobytes()
        last = self._kinematics.get(finger)
        if last is None or last[0] != key:
            state = self._fused_kinematics(finger, key)  # the last evaluation's, if in one call at q
            if state is None:
                state = forward(self.chains[finger], q.copy())
            last = self._kinematics[finger] = (key, state)
        return last[1]

    def _fused_kinematics(self, finger: int, key: bytes) -> Optional[KinematicState]:
        """The finger's state at the last evaluation by :func:`._kernels.evaluate_common`
        (copies of its arrays), where that was at its ``q`` (``key``: its bytes); else None."""
        fused = self._fused_last
        if fused is None:
            return None
        plan, x = fused
        s, e = self.q_start[finger], self.q_start[finger + 1]
        if x[s:e].tobytes() != key:
            return None
        qe, twists, bases, tips, cols = plan.buffers[:5]
        elements, variables = plan.rows
        el, v = slice(elements[finger], elements[finger + 1]), slice(variables[finger], variables[finger + 1])
        return KinematicState(self.chains[finger], x[s:e].copy(), qe[v].copy(), twists[el].copy(), bases[el].copy(),
                              tips[el].copy(), cols[:, v].copy())

    def _keep_fused(self, geo: "_LazyGeometry", x: Array) -> None:
        """Keep in ``geo`` the contacts the last evaluation by :func:`._kernels.evaluate_common`
        measured, where it was at ``x`` (its bodies' unknowns) with these candidates."""
        fused = self._fused_last
        if fused is None:
            return
        plan, xf = fused
        n = self.n_q + self.n_u
        cands = plan.cands
        if len(cands) != len(self.candidates) or any(c is not d for c, d in zip(cands, self.candidates)) or \
                xf[:n].tobytes() != x[:n].tobytes():
            return
        kinds, contacts = plan.candidates[0], plan.buffers[5]
        for c, cand in enumerate(cands):
            if not geo.measured(cand):
                out = contacts[c]
                geo.keep(cand, Proximity(float(out[0]), out[1:4].copy(), out[4:7].copy(), out[7:10].copy()),
                         True if kinds[c] == FACE_END else None)

    def _geometry(self, states, solids) -> _LazyGeometry:
        """The bodies' geometry at ``states`` (per finger; None where not needed) and
        ``solids``: the last one made, while it holds there (:meth:`_LazyGeometry.same`; a
        step's last evaluation, its end-of-step detection and its result are at one state)."""
        last = self._last_geometry
        if last is None or not last.same(states, solids):
            last = self._last_geometry = _LazyGeometry(self, states, solids)
        return last

    def _pairs(self):
        for a in self.fingers:
            for b in self.solid_bodies:
                if self.solids[b.solid].name == "palm" and a.first and a.kind == "joint":
                    continue
                yield a, b
            for a2 in self.fingers:
                if a2.finger > a.finger:
                    yield a, a2
        for i, a in enumerate(self.solid_bodies):
            for b in self.solid_bodies[i + 1:]:
                if not (self.solids[a.solid].fixed and self.solids[b.solid].fixed):
                    yield a, b

    def _sphere(self, body: _Body, states, solids) -> tuple[Array, float]:
        """A sphere (centre, radius) holding the body, from its attachment frame only."""
        key = id(body)
        radius = self._radii.get(key)
        if body.kind == "solid":
            solid = solids[body.solid]
            if radius is None:
                from ..geometry import Plane

                radius = self._radii[key] = np.inf if isinstance(solid.shape, Plane) else \
                    bounding_radius(solid.shape) + (float(np.linalg.norm(solid.shape.vertices.mean(axis=0)))
                                                    if isinstance(solid.shape, ConvexMesh) else 0.0)
            return solid.pose[:3, 3], radius
        chain = self.chains[body.finger]
        if radius is None:
            if body.kind == "link":
                extent = float(np.linalg.norm([body.size[0], body.size[1] / 2, body.size[2] / 2]))
            else:
                thickness, width = _joint_section(chain, body.element)
                extent = float(chain.lengths[body.element] + np.hypot(thickness / 2, width / 2))
            radius = self._radii[key] = extent
        return states[body.finger].element_tips[body.element][:3, 3], radius

    def _spheres(self, bodies: Sequence[_Body], states, solids) -> tuple[Array, Array]:
        """:meth:`_sphere` of each of ``bodies`` (B): centres (B, 3) (palm frame, m) and radii
        (B,) (m; the radii and the bodies' rows per finger kept while ``bodies`` is the same list)."""
        known = self._sphere_rows
        if known is None or known[0] is not bodies:
            radii = np.array([self._sphere(body, states, solids)[1] for body in bodies])
            rows = [(f, np.array([i for i, b in enumerate(bodies) if b.kind != "solid" and b.finger == f], dtype=int))
                    for f in range(len(self.chains))]
            rows = [(f, r, np.array([bodies[i].element for i in r], dtype=int)) for f, r in rows if len(r)]
            solid_rows = [(i, b.solid) for i, b in enumerate(bodies) if b.kind == "solid"]
            known = self._sphere_rows = (bodies, radii, rows, solid_rows)
        _, radii, rows, solid_rows = known
        centres = np.empty((len(bodies), 3))
        for f, r, elements in rows:
            centres[r] = states[f].element_tips[elements, :3, 3]
        for i, k in solid_rows:
            centres[i] = solids[k].pose[:3, 3]
        return centres, radii

    def _pair_list(self) -> tuple[list, list, Array]:
        """The body pairs of :meth:`_pairs`, the bodies in them and each pair's two bodies'
        indices in that list ((P, 2) int), kept while the solids' names and fixed flags stay
        the same."""
        key = tuple((s.name, s.fixed) for s in self.solids)
        if self._pairs_for is None or self._pairs_for[0] != key:
            pairs = list(self._pairs())
            bodies = list({id(b): b for pair in pairs for b in pair}.values())
            index = {id(b): i for i, b in enumerate(bodies)}
            ends = np.array([[index[id(a)], index[id(b)]] for a, b in pairs], dtype=int).reshape(-1, 2)
            self._pairs_for = (key, pairs, bodies, ends)
        return self._pairs_for[1:]

    @staticmethod
    def _solid_primitives(bodies: Sequence[_Body], solids) -> tuple[Array, Array, Array, Array]:
        """Per body of ``bodies`` (B), the primitive of a solid at its pose: ``kinds`` (B,)
        (-1 for a finger's body and a solid that is not a primitive), ``dims`` (B, 3),
        ``rots`` (B, 3, 3), ``origins`` (B, 3) (palm frame, m; zeros where no primitive), the
        arrays of :func:`._kernels.sphere_bounds`."""
        n = len(bodies)
        kinds, dims = np.full(n, -1, dtype=np.int64), np.zeros((n, 3))
        rots, origins = np.zeros((n, 3, 3)), np.zeros((n, 3))
        for i, body in enumerate(bodies):
            if body.kind == "solid":
                solid = solids[body.solid]
                kind, size = primitive(solid.shape)
                if kind >= 0:
                    kinds[i], dims[i], rots[i], origins[i] = kind, size, solid.pose[:3, :3], solid.pose[:3, 3]
        return kinds, dims, rots, origins

    def _finger_rows(self, bodies: Sequence[_Body]) -> list:
        """Per finger, the rows in ``bodies`` of its phalanges and their rows in
        :meth:`_LazyGeometry.finger_boxes`' arrays, of its joint pieces and theirs, and of the
        phalanges that are not there (on the finger's base); kept while ``bodies`` is the
        same list."""
        known = self._body_rows
        if known is None or known[0] is not bodies:
            out = []
            for f in range(len(self.chains)):
                link_at = {id(b): k for k, b in enumerate(self._links[f][0])}
                joint_at = {id(b): k for k, b in enumerate(self._joint_pieces[f][0])}
                links = [i for i, b in enumerate(bodies) if b.finger == f and id(b) in link_at]
                joints = [i for i, b in enumerate(bodies) if b.finger == f and id(b) in joint_at]
                others = [i for i, b in enumerate(bodies)
                          if b.finger == f and b.kind == "link" and id(b) not in link_at]
                out.append((f, np.array(links, dtype=int), np.array([link_at[id(bodies[i])] for i in links], dtype=int),
                            np.array(joints, dtype=int), np.array([joint_at[id(bodies[i])] for i in joints], dtype=int),
                            others))
            known = self._body_rows = (bodies, out)
        return known[1]

    def _attachment(self, body: _Body, states, solids) -> Array:
        if body.kind == "solid":
            return solids[body.solid].pose
        return states[body.finger].element_tips[body.element]

    def detect(self, x: Array, margin: float) -> list[_Candidate]:
        """Candidates at ``x``: every body pair closer than ``margin``: its closest points,
        or the two ends of a line contact across the width."""
        qs, u, _ = self.split(x)
        states = [self.kinematics(f, q) for f, q in enumerate(qs)]
        solids = self.posed(u)[1]
        geo = self._geometry(states, solids)
        self._keep_fused(geo, x)
        found = []
        pairs, bodies, ends = self._pair_list()
        if not pairs:
            return found
        normals, self._normals = self._normals, {}  # the finger-finger pairs' normals, kept while found
        # a cheap sphere test on the attachment frames first (no body geometry), for all pairs at once
        centres, radii = self._spheres(bodies, states, solids)
        reach = radii[ends[:, 0]] + radii[ends[:, 1]]
        apart = np.sqrt(np.sum((centres[ends[:, 0]] - centres[ends[:, 1]]) ** 2, axis=1))
        near = np.flatnonzero(~(apart > reach + margin + 1e-9))
        # then the distance of the other sphere's centre to a primitive solid, less its radius
        # (a lower bound of the gap: the distance to a convex set is 1-Lipschitz), compiled over the pairs
        kinds, dims, rots, origins = self._solid_primitives(bodies, solids)
        keep = np.empty(len(near), dtype=np.bool_)
        sphere_bounds(near, ends, centres, radii, kinds, dims, rots, origins, margin + 1e-9, keep)
        near = near[keep]
        # then a separating axis (apart by more than the margin), on the bodies' geometry: the
        # fingers' boxes, a finger's at once (the solids' are their primitives, above)
        for f, links, link_at, joints, joint_at, others in self._finger_rows(bodies):
            if len(links) or len(joints):
                link_poses, joint_poses, joint_halves = geo.finger_boxes(f)
                kinds[links], kinds[joints] = BOX, BOX
                dims[links] = self._link_halves[f][link_at]
                rots[links], origins[links] = link_poses[link_at, :3, :3], link_poses[link_at, :3, 3]
                dims[joints] = joint_halves[joint_at]
                rots[joints], origins[joints] = joint_poses[joint_at, :3, :3], joint_poses[joint_at, :3, 3]
            for i in others:  # a phalanx on the finger's base
                shape, pose = geo[id(bodies[i])]
                kinds[i], dims[i], rots[i], origins[i] = BOX, shape.half, pose[:3, :3], pose[:3, 3]
        bound = np.empty(len(near))
        separations(near, ends, kinds, dims, rots, origins, bound)
        # the line contacts of a finger's face on a curved solid among the current candidates:
        # their ends measured from their face points (no distance), where both stay on the face
        lines: dict = {}
        if self.fast:
            for c in self.candidates:
                if c.side in (-1, 1) and c.face_a is not None and c.a.kind != "solid" and c.b.kind == "solid":
                    lines.setdefault((id(c.a), id(c.b)), []).append(c)
        for k in near[~(bound > margin + 1e-9)]:
            a, b = pairs[k]
            sa, ga = geo[id(a)]
            sb, gb = geo[id(b)]
            line = lines.get((id(a), id(b)))
            if line is not None and sorted(c.side for c in line) == [-1, 1]:
                ends_ = [geo.face_end(c) for c in line]
                if all(e is not None for e in ends_):
                    if min(e.gap for e in ends_) <= margin:
                        found += [self._candidate(a, b, c.side, e, states, solids, shape_a=sa, pose_a=ga)
                                  for c, e in sorted(zip(line, ends_), key=lambda ce: ce[0].side)]
                    continue
            prox = _smooth_above_face(sa, ga, sb, gb)  # an object over the palm, else None
            if prox is None:
                prox = distance(sa, ga, sb, gb)
            if prox.gap > margin:
                continue
            if _finger_boxes(a, sa, b, sb):
                found += self._finger_pair(a, sa, ga, b, sb, gb, prox, states, solids, normals, margin)
                continue
            if _line_contact(sa, ga, sb, gb, prox):
                for side in (-1, 1):  # its ends (an object lying along the palm's face: exact there)
                    end = _smooth_on_face(sa, ga, sb, gb, prox.normal, side)
                    found.append(self._candidate(a, b, side, end if end is not None else
                                                 _contact(sa, ga, sb, gb, side, prox), states, solids, shape_a=sa,
                                                 pose_a=ga))
            else:
                # an overlapping pair carries the contact's own gap (what the overlap check reads)
                gap = prox.gap if prox.gap > 0.0 else _contact(sa, ga, sb, gb, 0, prox).gap
                found.append(self._candidate(a, b, 0, prox, states, solids, gap))
        return found

    def _finger_pair(self, a, sa, ga, b, sb, gb, prox, states, solids, normals, margin) -> list[_Candidate]:
        """Candidates of two touching finger boxes (phalanges, joint pieces): the closest
        points' normal while apart; once they touch (a closed contact overlaps by its
        compliance, ``c lambda_n``), the normal they had, carried by a face of either box
        if it was a face's (a corner on a face), else kept (two corners or edges pressed
        together: any direction of their normal cone holds; the one they met along). The
        overlap's own normal (the least translation) is a face normal that may change
        between two faces of equal depth, in a mirror-symmetric grasp at every state."""
        key = (id(a), id(b))
        normal = normals[key] if prox.gap <= 0.0 and key in normals else prox.normal
        normal = self._normals[key] = _face_normal(ga, gb, normal)
        z = ga[:3, 2]
        if abs(normal @ z) < 1e-9:
            # within 0.1 rad of two faces flat on each other: each box's face corners on the other's face
            # (the force moves between them continuously as the faces turn through flush)
            if min(np.abs(ga[:3, :3].T @ normal).max(), np.abs(gb[:3, :3].T @ normal).max()) > np.cos(0.1):
                out = self._corners(a, sa, ga, b, sb, gb, normal, states, solids, margin)
                out += self._corners(b, sb, gb, a, sa, ga, -normal, states, solids, margin, swap=True)
                if out and min(c.gap for c in out) <= prox.gap + 1e-9:  # they hold the pair's closest approach
                    return out
        mid = prox.point_a - float(z @ (prox.point_a - ga[:3, 3])) * z
        sides = (-1, 1) if abs(normal @ z) < 1e-9 else (0,)  # across a's width: a line contact, its two ends
        out = []
        for side in sides:
            hint = prox.point_a if side == 0 else mid + side * _half_width(sa) * z
            contact = _support_contact(sa, ga, sb, gb, normal, hint)
            out.append(self._candidate(a, b, side, contact, states, solids, shape_a=sa, pose_a=ga))
        return out

    def _corners(self, a, sa, ga, b, sb, gb, normal, states, solids, margin, swap=False) -> list[_Candidate]:
        """Candidates of b's corners (the ends of its two edges across the width on its face
        most against ``normal`` (3,)) on a's face most along it, where they are over that face
        and within ``margin`` (m) of its plane: ``side`` -2 / +2 the ends of b's first edge, -3 / +3
        of its second; ``swap``: the candidates of the pair (b, a) (a's corners on b's face:
        -4 / +4, -5 / +5)."""
        rot_a, rot_b = ga[:3, :3], gb[:3, :3]
        face = _face(ga, normal)  # a's face: its outward normal in a's frame, along its axis i (in the plane)
        i = int(np.flatnonzero(face)[0])
        n = rot_a @ face
        k = int(np.argmax(np.abs(rot_b.T @ n)[:2]))  # b's face against it: axis k
        j, ja = 1 - k, 1 - i  # the faces' other in-plane axes
        out = []
        for e, across in enumerate((-1.0, 1.0)):
            for end in (-1.0, 1.0):
                local = np.zeros(3)
                local[k] = -np.sign(rot_b[:, k] @ n) * sb.half[k]
                local[j] = across * sb.half[j]
                local[2] = end * sb.half[2] * float(np.sign(rot_b[:, 2] @ rot_a[:, 2]))
                corner = _world(gb, local)
                contact = _corner_on_face(sa, ga, face, corner)
                on = np.abs(rot_a.T @ (contact.point_a - ga[:3, 3]))
                if contact.gap <= margin and on[ja] <= sa.half[ja] and on[2] <= sa.half[2] * (1 + 1e-9):
                    if swap:
                        out.append(self._candidate(b, a, int(end) * (4 + e), contact.swapped(), states, solids,
                                                   shape_a=sb, pose_a=gb))
                    else:
                        out.append(self._candidate(a, b, int(end) * (2 + e), contact, states, solids, shape_a=sa,
                                                   pose_a=ga))
        return out

    def _candidate(self, a, b, side, prox, states, solids, gap=None, shape_a=None, pose_a=None) -> _Candidate:
        ga, gb = self._attachment(a, states, solids), self._attachment(b, states, solids)
        face = None
        if isinstance(shape_a, Box):  # a face contact: its point and face normal in the box's frame
            n_local = (pose_a[:3, :3].T @ prox.normal).tolist()
            i = max(range(3), key=lambda k: abs(n_local[k]))  # the first of the largest
            if abs(n_local[i]) > 1.0 - 1e-12:  # _contact's exact face normal, up to the rotation's round-off
                axis = np.zeros(3)
                axis[i] = 1.0 if n_local[i] > 0.0 else -1.0
                face = (_local(pose_a, prox.point_a), axis)
        return _Candidate(a, b, side, _tangents(prox.normal), prox.point_a.copy(), prox.point_b.copy(),
                          _local(ga, prox.point_a), _local(gb, prox.point_b), prox.normal.copy(),
                          float(prox.gap if gap is None else gap), face)

    # ------------------------------------------------------------------ residual
    def _point_jacobian(self, body: _Body, point: Array, states, poses) -> tuple[slice, Array]:
        """Columns of ``x`` and the (3, k) Jacobian of the palm-frame velocity of a point of ``body``."""
        if body.kind == "solid":
            if body.solid not in self.free:
                return _NO_COLUMNS, _NO_JACOBIAN
            k = self.free.index(body.solid)
            j = np.zeros((3, 4))
            j[:, :3] = np.eye(3)
            j[:, 3] = _cross(self.axis, point - poses[body.solid][:3, 3])
            return slice(self.n_q + 4 * k, self.n_q + 4 * k + 4), j
        state = states[body.finger]
        # v + w x p of every column of the element's spatial Jacobian (KinematicState.point_jacobian)
        spatial = state.element_jacobian(body.element)
        jac = np.empty((3, spatial.shape[1]))
        point_jacobian(spatial, point, jac)
        f = body.finger
        return slice(self.q_start[f], self.q_start[f + 1]), jac

    def evaluate(self, data, member, x, lam, r, a):
        """The driver's evaluator: residual and Jacobian at load factor ``lam`` of the step.

        A state the geometry cannot measure (a deep overlap in a trial step) gets a NaN
        residual: the driver then shortens the step."""
        self.evaluations += 1
        try:
            self._evaluate(x, lam, r, a)
        except (RuntimeError, ValueError, FloatingPointError):
            r[:] = np.nan

    def _evaluate(self, x, lam, r, a):
        o = self.options
        qs, u, mult = self.split(x)
        if self.n_u and float(np.max(np.abs(u[:, 3]))) > MAX_TURN:
            # a solid spun in one step (a cylinder or sphere about its axis costs no energy but
            # friction's): not a quasi-static path; the driver shortens the step
            raise FloatingPointError(f"a solid turned by more than {MAX_TURN:g} rad in one step")
        plan = self._common_plan() if self.fast and self.fused else None
        if plan is not None:
            self._fused_last = None  # its buffers are written over
            status = self._evaluate_common(plan, x, lam, r, a)
            if status == 2:
                raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
            if status == 0:
                self.fused_evaluations += 1
                self._fused_last = (plan, x.copy())
                return
            # status 1: a contact the steps below do (rolled off its face, on an edge or a rim)
        ti = self.tension_index
        if self.position:  # the differential: one tension in every tendon, an unknown
            tension = np.full(len(self.chains), x[ti])
        else:
            tension = self.tension_from + lam * (self.tensions - self.tension_from)
        external = self.external_from + lam * (self.external - self.external_from)
        # the kinematics of the fingers that touch something (all of them in position control)
        touching = {c.a.finger for c in self.candidates} | {c.b.finger for c in self.candidates}
        states = [self.kinematics(f, q) if self.position or f in touching else None for f, q in enumerate(qs)]
        poses, solids = self.posed(u)
        geo = self._geometry(states, solids)
        r[:] = 0.0
        a[:] = 0.0
        loads = [[] for _ in self.chains]
        base = self.n_q + self.n_u
        for c, cand in enumerate(self.candidates):
            row = base + 3 * c
            sa, ga = geo[id(cand.a)]
            sb, gb = geo[id(cand.b)]
            if self.fast and cand.side != 0 and cand.face_a is not None and cand.a.kind != "solid" and \
                    cand.b.kind == "solid" and isinstance(sa, Box) and isinstance(sb, _SMOOTH) and \
                    not geo.measured(cand) and self._face_end(c, cand, sa, sb, geo, states, mult, r, a, loads):
                continue  # a phalanx's line contact end on a smooth solid: in one compiled call
            if self.fast and cand.side == 0 and cand.a.kind == "solid" and cand.a.solid in self.free and \
                    cand.b.kind == "solid" and cand.b.solid not in self.free and isinstance(sa, _SMOOTH) and \
                    isinstance(sb, Box) and not geo.measured(cand) and self._on_face(c, cand, sa, sb, geo, mult, r, a):
                continue  # a free smooth solid on a fixed box's face (an object on the palm): in one compiled call
            prox = geo.contact(cand)
            n = prox.normal
            if n @ cand.normal < 0.5:  # the bodies passed through each other in a trial step
                raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
            if self.fast and cand.a.kind != "solid" and cand.b.kind == "solid" and cand.b.solid not in self.free \
                    and isinstance(sa, Box):
                # a finger's body on a fixed solid: the steps below in one compiled call (but
                # a's edge rolling over b: there the interpreted ones)
                rho_b, rolls, t = geo.roll(cand.b, prox.point_b, cand.a, prox.point_a, n)
                if rolls != 3:
                    f, e = cand.a.finger, cand.a.element
                    state = states[f]
                    load_point, load_force = np.empty(3), np.empty(3)
                    finger_contact(row, int(self.q_start[f]), state.element_jacobian(e), state.element_tips[e],
                                   cand.local_a, cand.start_a, cand.start_b,
                                   _world(solids[cand.b.solid].pose, cand.local_b), prox.point_a, float(prox.gap), n,
                                   cand.tangents, mult[c], _PROBED if self.probing else mult[c], rolls == 2, rho_b, t,
                                   o.rho, o.compliance, o.friction, load_point, load_force, r, a)
                    loads[f].append((e, load_point, load_force))
                    continue
            elif self.fast and cand.a.kind != "solid" and cand.b.kind == "solid" and isinstance(sa, Box) and \
                    _smooth_at(sb, gb, prox.point_b):
                # a finger's body on a free solid, smooth there (a cylinder's side): in one
                # compiled call (but for a's edge rolling over b)
                rho_b, rolls, t = geo.roll(cand.b, prox.point_b, cand.a, prox.point_a, n)
                if rolls in (1, 2):
                    f, e = cand.a.finger, cand.a.element
                    state = states[f]
                    load_point, load_force = np.empty(3), np.empty(3)
                    pose_b = solids[cand.b.solid].pose
                    finger_free_contact(row, int(self.q_start[f]), state.element_jacobian(e), state.element_tips[e],
                                        cand.local_a, cand.start_a, cand.start_b, _world(pose_b, cand.local_b),
                                        prox.point_a, prox.point_b, float(prox.gap), n, cand.tangents, mult[c],
                                        _PROBED if self.probing else mult[c], rolls == 2, rho_b, t, o.rho,
                                        o.compliance, o.friction, self.n_q + 4 * self.free.index(cand.b.solid),
                                        np.ascontiguousarray(pose_b[:3, 3]), self.axis, load_point, load_force, r, a)
                    loads[f].append((e, load_point, load_force))
                    continue
            elif self.fast and cand.side == 0 and cand.a.kind == "solid" and cand.a.solid in self.free and \
                    cand.b.kind == "solid" and cand.b.solid not in self.free and isinstance(sb, Box) and \
                    _smooth_at(sa, ga, prox.point_a):
                # a free solid, smooth there, on a fixed solid's face (an object on the palm): in
                # one compiled call (but for the face's edge under it)
                rho_a, rolls, t = geo.roll(cand.a, prox.point_a, cand.b, prox.point_b, -n)  # seen from b's face
                rot_b, org_b = geo.frame(id(cand.b))
                if rolls != 3:
                    solid_face_contact(row, self.n_q + 4 * self.free.index(cand.a.solid), *geo.frame(id(cand.a)),
                                       self.axis, cand.local_a, cand.start_a, cand.start_b, rot_b, org_b,
                                       cand.local_b, prox.point_a, float(prox.gap), n, cand.tangents, mult[c],
                                       _PROBED if self.probing else mult[c], rolls == 2, rho_a, t, o.rho,
                                       o.compliance, o.friction, r, a)
                    continue
            edge_on_flat = self._edge_on_flat(cand, sa, ga, sb, gb, prox)
            basis = np.empty((3, 3))  # columns n, t1, t2
            basis[:, 0], basis[:, 1:] = n, cand.tangents.T
            force_b = basis @ mult[c]
            # the tracked material points give the slip; the witness points carry the forces
            ta, tb = self._attachment(cand.a, states, solids), self._attachment(cand.b, states, solids)
            ma, mb = _world(ta, cand.local_a), _world(tb, cand.local_b)
            slip = cand.tangents @ ((mb - ma) - (cand.start_b - cand.start_a))
            cols_a, ja = self._point_jacobian(cand.a, prox.point_a, states, poses)
            cols_b, jb = self._point_jacobian(cand.b, prox.point_b, states, poses)
            mcols_a, mja = self._point_jacobian(cand.a, ma, states, poses)
            mcols_b, mjb = self._point_jacobian(cand.b, mb, states, poses)
            for body, point, sign, cols, jac in ((cand.a, prox.point_a, -1.0, cols_a, ja),
                                                 (cand.b, prox.point_b, 1.0, cols_b, jb)):
                if body.kind == "solid":
                    if body.solid in self.free:
                        r[cols] += sign * jac.T @ force_b
                        a[cols, row:row + 3] += sign * jac.T @ basis
                        k = self.free.index(body.solid)
                        arm = point - poses[body.solid][:3, 3]
                        if edge_on_flat and body is cand.b:
                            # b's point is the projection of a's edge on b's face: it follows b
                            # along n, a across it (d point = n n^T v_b + (I - n n^T) v_a), and the
                            # arm runs from b's moving origin: d(axis . (arm x F)) = (F x axis) . d arm
                            across = np.eye(3) - np.outer(n, n)
                            moved = np.zeros((3, self.size))
                            moved[:, cols] += np.outer(n, n @ jac)
                            moved[:, cols.start:cols.start + 3] -= np.eye(3)
                            moved[:, cols_a] += across @ ja
                            a[cols.start + 3] += sign * (_cross(force_b, self.axis) @ moved)
                        else:
                            # the moment arm turns with the solid: d(axis . (arm x F))/dphi
                            a[cols.start + 3, cols.start + 3] += sign * self.axis @ _cross(_cross(self.axis, arm),
                                                                                          force_b)
                            if _smooth_at(*geo[id(body)], point):
                                # but a smooth surface has no material point there: its point
                                # follows the body along the normal and the other body across it
                                # (a flat face's point, a corner or an edge; the slide on a flat
                                # face as the bodies roll is _rolling's), so that d arm =
                                # n n^T J_self dx + (I - n n^T) J_other dx - d origin
                                other_cols, other_jac = (cols_b, jb) if body is cand.a else (cols_a, ja)
                                m = sign * _cross(force_b, self.axis)  # (force on the body) x axis
                                m = m - (m @ n) * n
                                a[cols.start + 3, other_cols] += m @ other_jac
                                a[cols.start + 3, cols] -= m @ jac
                else:
                    f = body.finger
                    tip = states[f].element_tips[body.element]
                    loads[f].append((body.element, _local(tip, point), sign * force_b))
                    a[cols, row:row + 3] += sign * jac.T @ basis
            if abs(cand.side) >= 4:  # a's corner on b's face (_corners): b's face is the one it slides on
                self._rolling(self._swapped(cand), sb, gb, sa, ga, prox.swapped(), -force_b, states,
                              (cols_b, jb), (cols_a, ja), a)
            elif cand.a.kind == "solid" and isinstance(sb, Box) and _smooth_at(sa, ga, prox.point_a):
                # a smooth solid rolling on a solid's face (an object on the palm): the point
                # slides on b's face
                self._rolling(self._swapped(cand), sb, gb, sa, ga, prox.swapped(), -force_b, states,
                              (cols_b, jb), (cols_a, ja), a, flat_solid=True)
            else:
                self._rolling(cand, sa, ga, sb, gb, prox, force_b, states, (cols_a, ja), (cols_b, jb), a)
            contact_rows(row, prox.gap, _PROBED if self.probing else mult[c], slip, n, cand.tangents, o.rho,
                         o.compliance, o.friction, ja, _start(cols_a), jb, _start(cols_b), mja, _start(mcols_a), mjb,
                         _start(mcols_b), r, a)
        # fingers: their own forces with the contact forces as dead point loads
        for f, chain in enumerate(self.chains):
            s = slice(self.q_start[f], self.q_start[f + 1])
            rf, af = _finger_forces(chain, qs[f], tension[f], self.gravity, loads[f], o.solver.backend)
            r[s] += rf
            a[s, s] += af
            if self.position:  # d r_f / d T = -dl_f/dq; the travel row: sum of l_rest - l(q)
                unit = _finger_forces(chain, qs[f], 1.0, np.zeros(3), [], o.solver.backend)[0] - \
                    _finger_forces(chain, qs[f], 0.0, np.zeros(3), [], o.solver.backend)[0]
                a[s, ti] += unit
                a[ti, s] += unit
                r[ti] += self.rest_lengths[f] - compiled.tendon_length(states[f])
        if self.position:
            r[ti] -= self.travel_from + lam * (self.travel - self.travel_from)
        # free solids: weight and external load at the centre of mass
        for k, i in enumerate(self.free):
            s = self.solids[i]
            cols = slice(self.n_q + 4 * k, self.n_q + 4 * k + 4)
            if isinstance(s.shape, _SMOOTH):
                # the tangent only (not the residual): a smooth solid's turn is neutral where
                # every contact on it slips along the turn (any spin holds the same forces:
                # a cylinder pulled out between slipping fingers), and the tangent singular
                # there; a stiffness of TURN_DAMPING times the contacts' rolling stiffness
                # about its centre (sum of lambda_n times its radius) picks no spin in that
                # mode and changes Newton's steps elsewhere by that fraction
                pressed = sum(max(float(mult[c, 0]), 0.0) for c, cand in enumerate(self.candidates)
                              if i in (cand.a.solid, cand.b.solid))
                a[cols.start + 3, cols.start + 3] -= TURN_DAMPING * pressed * bounding_radius(s.shape)
            g = poses[i]
            com = g[:3, :3] @ s.center_of_mass + g[:3, 3]
            load = s.mass * self.gravity + external[i]
            arm = com - g[:3, 3]
            if self.pull is not None and self.pull[0] == i:
                # displacement control: the pull's force x[pi] along d at the centre of mass
                # (its generalized direction e = [d; axis . (arm x d)]), and the row that
                # moves the centre of mass along d by the step's displacement
                pi, d = self.pull_index, self.pull[1]
                load = load + x[pi] * d
                start = self.start_poses[i]
                moved = com - (start[:3, :3] @ s.center_of_mass + start[:3, 3])
                e = np.concatenate([d, [self.axis @ _cross(arm, d)]])
                a[cols, pi] += e
                a[pi, cols] += e
                r[pi] = d @ moved - lam * self.pull[2]
            r[cols.start:cols.start + 3] += load
            r[cols.start + 3] += self.axis @ _cross(arm, load)
            r[cols.start + 3] += self.external_moment_from[i] + lam * (self.external_moment[i] - self.external_moment_from[i])
            a[cols.start + 3, cols.start + 3] += self.axis @ _cross(_cross(self.axis, arm), load)

    def _common_plan(self) -> Optional[_Plan]:
        """The arrays of :func:`._kernels.evaluate_common` that stay the same over a step
        (made once per candidate list), or None where a candidate is not of the kinds it
        takes: the end of a phalanx's line contact on a smooth solid, found on the
        phalanx's face (``FACE_END``), or a free smooth solid on a fixed box's face, the
        palm's (``ON_FACE``)."""
        cands = tuple(self.candidates)
        known = self._plan
        if known is not None and known[0] == cands and known[1] is self.start_poses and known[2] is self.solids:
            return known[3]  # (the free solids are the solids' that are not fixed)
        plan = None
        rows = []
        for cand in cands:
            a, b = cand.a, cand.b
            if cand.side in (-1, 1) and cand.face_a is not None and id(a) in self._box_at and a.kind == "link" and \
                    b.kind == "solid" and isinstance(self.solids[b.solid].shape, _SMOOTH):
                rows.append((FACE_END, cand, self.solids[b.solid].shape))
            elif cand.side == 0 and a.kind == "solid" and a.solid in self.free and b.kind == "solid" and \
                    b.solid not in self.free and isinstance(self.solids[a.solid].shape, _SMOOTH) and \
                    isinstance(self.solids[b.solid].shape, Box):
                rows.append((ON_FACE, cand, self.solids[a.solid].shape))
            else:
                break
        else:
            plan = self._make_plan(rows)
        self._plan = (cands, self.start_poses, self.solids, plan)
        return plan

    def _make_plan(self, rows) -> _Plan:
        """:meth:`_common_plan`'s arrays, of its candidates ``rows`` ((kind, candidate, the
        smooth solid's shape), C): the fingers' and the solids' (kept while the solids are
        the same), the step's start poses and the candidates'."""
        n_c, n_o = len(rows), len(self.solids)
        static = self._plan_static
        # what of the solids the arrays hold (the solids are made again at each step's poses)
        solids = [(s.shape, s.fixed, s.mass, s.center_of_mass) for s in self.solids]
        if static is None or len(static[0]) != n_o or \
                any(a is not b for old, new in zip(static[0], solids) for a, b in zip(old, new)):
            chains = self.chains
            fingers_data = (np.array(self.q_start, dtype=np.int64), tuple(c.layout for c in chains),
                            tuple(np.zeros((0, 0)) if c.reduction is None else
                                  np.ascontiguousarray(c.reduction, dtype=float) for c in chains),
                            tuple(np.ascontiguousarray(c.stiffness, dtype=float) for c in chains),
                            tuple(np.ascontiguousarray(c.rest_q, dtype=float) for c in chains))
            free_index = np.array([self.free.index(i) if i in self.free else -1 for i in range(n_o)], dtype=np.int64)
            coms = np.array([s.center_of_mass for s in self.solids], dtype=float).reshape(n_o, 3)
            turn = np.array([bounding_radius(s.shape) if not s.fixed and isinstance(s.shape, _SMOOTH) else 0.0
                             for s in self.solids])  # the smooth free solids' radii (m): their turns' damping
            solids_data = (free_index, np.ascontiguousarray(self.axis, dtype=float),
                           np.array([s.mass for s in self.solids], dtype=float), coms, turn)
            # each finger's rows in the kinematics' buffers: its elements', its element variables'
            elements = np.concatenate([[0], np.cumsum([c.n_elements for c in chains])]).astype(int)
            variables = np.concatenate([[0], np.cumsum([c.n_element_dof for c in chains])]).astype(int)
            static = self._plan_static = (solids, fingers_data, solids_data, elements, variables)
        fingers_data, (free_index, axis, masses, coms, turn), elements, variables = static[1:]
        starts = np.array(self.start_poses, dtype=float).reshape(n_o, 4, 4)
        start_coms = np.einsum("oij,oj->oi", starts[:, :3, :3], coms) + starts[:, :3, 3]
        solids_data = (np.ascontiguousarray(starts[:, :3, :3]), np.ascontiguousarray(starts[:, :3, 3]), free_index,
                       axis, masses, coms, turn)  # turn: TURN_DAMPING's factor, at each call (what the tests vary)
        # the candidates: their integers (kind, finger, element, solids a and b, primitive, side)
        # and their floats, a row each
        ints = np.full((7, n_c), -1, dtype=np.int64)
        offsets, lengths, halves = np.zeros((n_c, 4, 4)), np.zeros(n_c), np.zeros((n_c, 3))
        prim_dims, prim_radii, prim_lengths = np.zeros((n_c, 3)), np.zeros(n_c), np.zeros(n_c)
        face_points, face_axes = np.zeros((n_c, 3)), np.zeros((n_c, 3))
        for c, (kind, cand, shape) in enumerate(rows):
            ints[[0, 3, 4, 6], c] = kind, cand.a.solid, cand.b.solid, cand.side
            ints[5, c], prim_dims[c] = primitive(shape)
            if kind == FACE_END:
                ints[1:3, c] = cand.a.finger, cand.a.element
                offsets[c] = self.chains[cand.a.finger].link_frames[cand.a.module].offset
                lengths[c], halves[c] = cand.a.size[0], cand.a.box.half
                face_points[c], face_axes[c] = cand.face_a
            else:
                prim_radii[c] = shape.radius
                prim_lengths[c] = 0.0 if isinstance(shape, Sphere) else shape.length
                halves[c] = self.solids[cand.b.solid].shape.half
        cands = [cand for _, cand, _ in rows]
        vectors = np.array([(c.normal, c.local_a, c.start_a, c.start_b, c.local_b) for c in cands],
                           dtype=float).reshape(n_c, 5, 3).transpose(1, 0, 2).copy()
        tangents = np.array([c.tangents for c in cands], dtype=float).reshape(n_c, 2, 3)
        candidates_data = (ints[0], ints[1], ints[2], offsets, lengths, halves, ints[3], ints[4], ints[5], prim_dims,
                           prim_radii, prim_lengths, face_points, face_axes, ints[6], *vectors, tangents)
        # what the call writes besides the rows: the fingers' kinematics and the contacts
        buffers = (np.empty(variables[-1]), np.empty((elements[-1], 6)), np.empty((elements[-1], 4, 4)),
                   np.empty((elements[-1], 4, 4)), np.empty((6, variables[-1])), np.empty((n_c, 10)))
        return _Plan(fingers_data, solids_data, start_coms, candidates_data, buffers, cands, (elements, variables))

    def _evaluate_common(self, plan: _Plan, x, lam, r, a) -> int:
        """:func:`._kernels.evaluate_common` of :meth:`_common_plan`'s ``plan`` at ``x`` and
        load factor ``lam``: its status (0: ``r`` and ``a`` written)."""
        o = self.options
        solids_data = plan.solids[:6] + (TURN_DAMPING * plan.solids[6],)
        if self.position:  # the differential: one tension in every tendon, an unknown
            tension = np.full(len(self.chains), x[self.tension_index])
            position = (self.tension_index, self.rest_lengths, self.travel_from + lam * (self.travel - self.travel_from))
        else:
            tension = self.tension_from + lam * (self.tensions - self.tension_from)
            position = (-1, self.rest_lengths, 0.0)
        external = self.external_from + lam * (self.external - self.external_from)
        moments = self.external_moment_from + lam * (self.external_moment - self.external_moment_from)
        if self.pull is not None:
            pull_solid, pull_dir, pull_disp, pull_index = self.pull[0], self.pull[1], self.pull[2], self.pull_index
        else:
            pull_solid, pull_dir, pull_disp, pull_index = -1, _NO_PULL, 0.0, 0
        return evaluate_common(x, float(lam), self.n_q, *plan.fingers, np.ascontiguousarray(tension, dtype=float),
                               np.ascontiguousarray(self.gravity, dtype=float), *solids_data,
                               np.ascontiguousarray(external, dtype=float), np.ascontiguousarray(moments, dtype=float),
                               int(pull_solid), np.ascontiguousarray(pull_dir, dtype=float), float(pull_disp),
                               int(pull_index), plan.start_coms, *plan.candidates,
                               _PROBED_ARG if self.probing else _NO_PROBE, o.rho, o.compliance, o.friction,
                               int(position[0]), position[1], float(position[2]), *plan.buffers, r, a)

    def _face_end(self, c: int, cand: _Candidate, sa: Box, sb, geo: _LazyGeometry, states, mult: Array, r: Array,
                  a: Array, loads: list) -> bool:
        """The steps of :meth:`_evaluate` for candidate ``c``, the end of a finger's box's line
        contact on a smooth solid (fixed or free), in one compiled call
        (:func:`._kernels.finger_face_contact`): its contact, kept in ``geo`` for the step's
        detection and result, and its rows in ``r`` and ``a`` and load in ``loads``. Returns
        False where the rows are left to the interpreted steps (a's edge rolling over b, a
        free b's flat end, a's point rolled off its face: then not measured here either)."""
        o = self.options
        f, e = cand.a.finger, cand.a.element
        state = states[f]
        free = cand.b.solid in self.free
        kind, dims = primitive(sb)
        out_a, out_b, out_n, load_point, load_force = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        status, gap = finger_face_contact(
            kind, dims, *geo.frame(id(cand.b)), *geo.frame(id(cand.a)), sa.half, cand.face_a[0], cand.face_a[1],
            float(cand.side), cand.normal, free, self.n_q + self.n_u + 3 * c, int(self.q_start[f]),
            state.element_jacobian(e), state.element_tips[e], cand.local_a, cand.start_a, cand.start_b, cand.local_b,
            cand.tangents, mult[c], _PROBED if self.probing else mult[c], o.rho, o.compliance, o.friction,
            self.n_q + 4 * self.free.index(cand.b.solid) if free else -1, self.axis, out_a, out_b, out_n, load_point,
            load_force, r, a)
        if status == 3:
            return False
        geo.keep(cand, Proximity(float(gap), out_a, out_b, out_n), True)
        if status == 2:
            raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
        if status == 1:
            return False
        loads[f].append((e, load_point, load_force))
        return True

    def _on_face(self, c: int, cand: _Candidate, sa, sb: Box, geo: _LazyGeometry, mult: Array, r: Array,
                 a: Array) -> bool:
        """The steps of :meth:`_evaluate` for candidate ``c``, a free smooth solid on the face of
        a fixed box (an object on the palm), in one compiled call
        (:func:`._kernels.solid_on_face_contact`): its contact, kept in ``geo``, and its rows.
        Returns False where the rows are left to the interpreted steps (a cylinder's rim on the
        face, the face's edge under the solid; not on the face: then not measured here either)."""
        o = self.options
        kind, dims = primitive(sa)
        out_a, out_b, out_n = np.empty(3), np.empty(3), np.empty(3)
        rot_a, org_a = geo.frame(id(cand.a))
        status, gap = solid_on_face_contact(
            kind, dims, sa.radius, 0.0 if isinstance(sa, Sphere) else sa.length, rot_a, org_a,
            *geo.frame(id(cand.b)), sb.half, cand.normal, self.n_q + self.n_u + 3 * c,
            self.n_q + 4 * self.free.index(cand.a.solid), self.axis, cand.local_a, cand.start_a, cand.start_b,
            cand.local_b, cand.tangents, mult[c], _PROBED if self.probing else mult[c], o.rho, o.compliance,
            o.friction, out_a, out_b, out_n, r, a)
        if status == 3:
            return False
        geo.keep(cand, Proximity(float(gap), out_a, out_b, out_n))
        if status == 2:
            raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
        return status == 0

    def _swapped(self, cand: _Candidate) -> _Candidate:
        """The candidate with its bodies a and b swapped (made once per candidate: a
        dataclass copy per evaluation costs more than the rows it serves)."""
        known = self._swaps.get(id(cand))
        if known is None or known[0] is not cand:
            if len(self._swaps) > 256:  # those of past steps
                self._swaps.clear()
            known = self._swaps[id(cand)] = (cand, replace(cand, a=cand.b, b=cand.a))
        return known[1]

    def _angular_jacobian(self, body: _Body, states) -> tuple[slice, Array]:
        """Columns of ``x`` and the (3, k) Jacobian of the body's angular velocity."""
        if body.kind == "solid":
            if body.solid not in self.free:
                return _NO_COLUMNS, _NO_JACOBIAN
            k = self.free.index(body.solid)
            j = np.zeros((3, 4))
            j[:, 3] = self.axis
            return slice(self.n_q + 4 * k, self.n_q + 4 * k + 4), j
        f = body.finger
        jac = states[f].element_jacobian(body.element)[:3]
        return slice(self.q_start[f], self.q_start[f + 1]), jac

    def _rolling(self, cand, sa, ga, sb, gb, prox, force_b, states, jac_a, jac_b, a, flat_solid: bool = False) -> None:
        """The contact point slides on a flat face of body a as a rolls on a curved b
        (radius rho along the face's tangent t): ``ds = t.(v_b - v_a) + rho (n x t).(w_b - w_a)``
        (the rolling kinematics of a flat face on a curved surface). The forces then act
        at a moving point: their moments change by ``ds (t x F)``, on both bodies. A face of a
        solid (a box: the palm) is a's only with ``flat_solid``."""
        if not isinstance(sa, Box) or (cand.a.kind == "solid" and not flat_solid):
            return
        if _finger_boxes(cand.a, sa, cand.b, sb) and np.abs(ga[:3, :3].T @ prox.normal).max() < 1.0 - 1e-12:
            return  # two finger boxes along a normal kept over the step (_support_contact): not a's face's
        rho, t, edge = _roll(sa, ga, sb, gb, prox)
        if rho is None:
            if self._edge_on_flat(cand, sa, ga, sb, gb, prox):
                # an edge of a on a flat face of b: the normal is b's face normal, turning with b
                self._turning_normal(cand, cand.b, prox.normal, force_b, states, jac_a, jac_b, a)
            return
        n = prox.normal
        if t is None:
            return
        if edge:
            # at an edge of a's face: the edge is the contact and stays a's material point;
            # it rolls over b, whose normal there turns: dn = -(t t^T)(v_a - v_b) / rho
            if rho > 0.0:
                (cols_a, ja), (cols_b, jb) = jac_a, jac_b
                lam_n = float(force_b @ prox.normal)
                rel = np.zeros((3, self.size))
                rel[:, cols_a] += ja
                rel[:, cols_b] -= jb
                d_force_b = -(lam_n / rho) * np.outer(t, t @ rel)  # (3, size): d(force on b)/dx
                a[cols_b] += jb.T @ d_force_b
                a[cols_a] -= ja.T @ d_force_b
            return
        (cols_a, ja), (cols_b, jb) = jac_a, jac_b
        wcols_a, wa = self._angular_jacobian(cand.a, states)
        wcols_b, wb = self._angular_jacobian(cand.b, states)
        rolling_rows(float(rho), t, np.ascontiguousarray(n, dtype=float), force_b, ja, _start(cols_a), jb,
                     _start(cols_b), wa, _start(wcols_a), wb, _start(wcols_b), a)

    def _turning_normal(self, cand, body, n, force_b, states, jac_a, jac_b, a) -> None:
        """The contact normal ``n`` (3,) is a face normal of ``body`` (a or b): it turns with
        that body (``dn = w x n``), and the normal force ``lambda_n n`` on both bodies with it."""
        (cols_a, ja), (cols_b, jb) = jac_a, jac_b
        wcols, w = self._angular_jacobian(body, states)
        if not w.shape[1]:
            return
        turning_normal_rows(np.ascontiguousarray(n, dtype=float), force_b, ja, _start(cols_a), jb, _start(cols_b), w,
                            _start(wcols), a)

    def _edge_on_flat(self, cand, sa, ga, sb, gb, prox) -> bool:
        """Whether a line contact's end sits on an edge of box a (along its length) against a
        flat face of b (a box's face): the contact point is then a's, the normal b's."""
        if cand.side == 0 or not isinstance(sa, Box) or not isinstance(sb, Box) or cand.a.kind == "solid":
            return False
        if _radius_along(sb, gb, prox.point_b, ga[:3, 2], prox.normal) is not None:
            return False  # b's point on an edge of b
        t = _cross(ga[:3, 2], prox.normal)
        size = _norm(t)
        if size < 1e-9:
            return False
        along = ga[:3, :3].T @ (t / size)
        i = int(np.argmax(np.abs(along)))
        local = ga[:3, :3].T @ (prox.point_a - ga[:3, 3])
        return bool(abs(local[i]) >= 0.5 * sa.size[i] * (1 - 1e-9))

    def scale(self) -> Array:
        """Residual scales: joint rows as the finger solver; object rows per N (1e-6 m/N),
        contact rows to m (``1/rho``: the tolerance is then a gap or a slip in m)."""
        parts = [_finger_scale(c) for c in self.chains]
        parts.append(np.full(self.n_u, 1e-6))
        parts.append(np.full(3 * len(self.candidates), 1.0 / self.options.rho))
        if self.position:
            parts.append([1.0])  # the travel, m
        if self.pull is not None:
            parts.append([1.0])  # the pull's displacement, m
        return np.concatenate(parts)


_POINT = Sphere(POINT_RADIUS)
TURN_DAMPING = 1e-2  # the free smooth solids' turn in the tangent (ContactProblem._evaluate)
_SMOOTH = (Sphere, Capsule, Cylinder)  # the shapes with a smooth surface (a cylinder: its side; _smooth_at)


def _smooth_on_face(sa, ga: Array, box: Box, gb: Array, normal: Array, side: int = 0) -> Optional[Proximity]:
    """The contact of a smooth solid ``sa`` (a sphere, a capsule, a cylinder; None for
    another shape, or where ``box`` is not a box) at ``ga`` with the face of ``box`` (at
    ``gb``) that faces it (its outward
    normal the box axis nearest ``-normal``, the contact's normal (3,) from a to the box at
    detection), exactly: a's point is its support point towards the face (a line along it:
    its middle), the box's that point's projection on the face, the gap their signed
    distance along the face normal (the shortest translation that separates them while
    the point stays on the face). ``side`` -1 / +1: an end of a line contact of a capsule
    or cylinder lying along the face (``_contact``'s sides: along a's axis): its support
    line towards the face, where it leaves the face on that side: the support point of that
    end's sphere or rim, or the face's edge under the solid where the solid reaches past it
    (the edge, a point of the box, carries the end). None where the projection falls outside
    the face (an edge of the box is nearest: the general distance)."""
    if not isinstance(sa, _SMOOTH) or not isinstance(box, Box) or (side != 0 and isinstance(sa, Sphere)):
        return None
    kind, _ = primitive(sa)
    point_a, point_b, out_n = np.empty(3), np.empty(3), np.empty(3)
    found, gap = smooth_on_face(kind, sa.radius, 0.0 if isinstance(sa, Sphere) else sa.length,
                                np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(ga[:3, 3]),
                                np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]), box.half,
                                np.ascontiguousarray(normal, dtype=float), side, point_a, point_b, out_n)
    return Proximity(float(gap), point_a, point_b, out_n) if found else None


def _smooth_above_face(sa, ga: Array, box: Box, gb: Array) -> Optional[Proximity]:
    """:func:`_smooth_on_face` where the smooth solid's centre lies outside ``box`` over
    one of its faces (within the face's extent along the other two axes: that face is then
    the box's nearest feature), e.g. an object over the palm; else None."""
    if not isinstance(sa, _SMOOTH) or not isinstance(box, Box):
        return None
    rel = gb[:3, :3].T @ (ga[:3, 3] - gb[:3, 3])
    half = box.half
    out = np.abs(rel) - half
    i = int(np.argmax(out))
    if out[i] <= 0.0 or any(out[k] > 0.0 for k in range(3) if k != i):
        return None
    return _smooth_on_face(sa, ga, box, gb, -math.copysign(1.0, rel[i]) * gb[:3, i])


def _smooth_at(shape: Shape, pose: Array, point: Array) -> bool:
    """Whether ``shape`` at ``pose`` is smooth (curved, no edge or corner) at its surface
    ``point`` (3,): a sphere's or a capsule's anywhere, a cylinder's on its side (not on an
    end face or its rim). There the contact point is no material point of the shape."""
    if isinstance(shape, (Sphere, Capsule)):
        return True
    if isinstance(shape, Cylinder):
        along = float(pose[:3, 2] @ (point - pose[:3, 3]))
        return abs(along) < 0.5 * shape.length * (1.0 - 1e-9)
    return False


def _roll(sa: Box, ga: Array, sb, gb: Array, prox) -> tuple[Optional[float], Optional[Array], bool]:
    """The rolling geometry of a contact on a face of box a (pose ``ga``) against ``sb``
    at ``gb`` (:meth:`ContactProblem._rolling`): b's radius of curvature ``rho`` (m) along
    the face's unit tangent ``t = z x n`` (3,) (``rho`` None where b is flat there; ``t``
    None where ``n`` is along a's z) and whether a's point is on an edge of the face across
    ``t`` (within 1e-9 of a's half size along a's axis most along ``t``)."""
    rot = ga[:3, :3].tolist()
    z0, z1, z2 = rot[0][2], rot[1][2], rot[2][2]
    n0, n1, n2 = prox.normal.tolist()
    t0, t1, t2 = z1 * n2 - z2 * n1, z2 * n0 - z0 * n2, z0 * n1 - z1 * n0
    size = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    rho = _radius_along(sb, gb, prox.point_b, ga[:3, 2], prox.normal, (t0, t1, t2, size))
    if rho is None or size < 1e-9:
        return rho, None, False
    t0, t1, t2 = t0 / size, t1 / size, t2 / size
    d0, d1, d2 = (prox.point_a - ga[:3, 3]).tolist()
    i, top = 0, -1.0  # a's axis most along t (the first of equal ones)
    for k in range(3):
        along = abs(rot[0][k] * t0 + rot[1][k] * t1 + rot[2][k] * t2)
        if along > top:
            i, top = k, along
    local_i = rot[0][i] * d0 + rot[1][i] * d1 + rot[2][i] * d2
    return rho, np.array([t0, t1, t2]), bool(abs(local_i) >= sa.half[i] * (1 - 1e-9))


def _radius_along(shape, pose, point, z_a, normal, tangent=None) -> Optional[float]:
    """Radius of curvature (m) of ``shape``'s surface at ``point`` along the tangent
    ``z_a x normal``; None where it is flat (a face) or not known. ``tangent``: that
    cross product and its length, ``(t0, t1, t2, size)``, if known."""
    if tangent is None:
        z0, z1, z2 = z_a.tolist()
        n0, n1, n2 = normal.tolist()
        t0, t1, t2 = z1 * n2 - z2 * n1, z2 * n0 - z0 * n2, z0 * n1 - z1 * n0
        size = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    else:
        t0, t1, t2, size = tangent
    if size < 1e-12:
        return None
    if isinstance(shape, Sphere):
        return float(shape.radius)
    if isinstance(shape, (Cylinder, Capsule)):
        t0, t1, t2 = t0 / size, t1 / size, t2 / size
        a0, a1, a2 = pose[:3, 2].tolist()
        d0, d1, d2 = (point - pose[:3, 3]).tolist()
        height = a0 * d0 + a1 * d1 + a2 * d2
        if isinstance(shape, Cylinder) and abs(height) >= 0.5 * shape.length * (1 - 1e-9):
            return None  # on a flat end
        if isinstance(shape, Capsule) and abs(height) > 0.5 * shape.length:
            return float(shape.radius)  # on a spherical cap
        across = 1.0 - float(t0 * a0 + t1 * a1 + t2 * a2) ** 2
        return float(shape.radius) / across if across > 1e-9 else None
    if isinstance(shape, Box):  # on an edge or a corner: a sharp one (radius 0); on a face: flat
        local = np.abs(pose[:3, :3].T @ (point - pose[:3, 3]))
        on = local >= 0.5 * np.asarray(shape.size) * (1 - 1e-6)
        return 0.0 if on.sum() >= 2 else None
    return None


def _half_width(shape) -> float:
    """Half the extent of a body along its local z (its width across the gripper plane)."""
    if isinstance(shape, Box):
        return 0.5 * float(shape.size[2])
    if isinstance(shape, (Cylinder, Capsule)):
        return 0.5 * float(shape.length)
    return 0.0


def _line_contact(sa, ga, sb, gb, prox) -> bool:
    """Whether the gap stays the same along a's width through its closest point (parallel
    features: a line contact across the width, as in a planar grasp)."""
    h = _half_width(sa)
    if h <= 0.0:
        return False
    z = ga[:3, 2]
    mid = prox.point_a - float(z @ (prox.point_a - ga[:3, 3])) * z
    # within a tilt of 1 mrad across the width (each end then gets its own exact gap)
    return all(abs(_point_distance(mid + s * h * z, sb, gb).gap - prox.gap) <= 1e-3 * h for s in (-1.0, 1.0))


def _contact(sa, ga, sb, gb, side: int, prox=None, iterations: int = 4):
    """Gap, witness points and normal of one contact: the closest points (``side = 0``) or
    one end of a line contact across a's width (``side = -1, +1``): the closest points
    moved to that edge of a, with b's own closest point and normal to it. The line's
    ends follow the closest points along a's length: no switching between corners and
    faces as a phalanx rolls on an object. ``prox``: the pair's :func:`distance`, if known."""
    prox = distance(sa, ga, sb, gb) if prox is None else prox
    if side == 0 and not isinstance(sa, Box):
        return prox
    z = ga[:3, 2]
    point = prox.point_a - float(z @ (prox.point_a - ga[:3, 3])) * z + side * _half_width(sa) * z
    if isinstance(sa, Box):
        kind_a, half = primitive(sa)
        kind, dims = primitive(sb)
        rot_a, org_a = np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(ga[:3, 3])
        if kind >= 0:  # polish, point gap and face normal in one compiled call
            point_a, point_b, normal = np.empty(3), np.empty(3), np.empty(3)
            gap = float(box_contact(kind, dims, np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]),
                                    rot_a, org_a, half, point, np.ascontiguousarray(prox.normal, dtype=float),
                                    iterations, point_a, point_b, normal))
            if side == 0 and gap > prox.gap + 1e-9:  # the polish left the closest point: keep the library's
                return prox
            return type(prox)(gap, point_a, point_b, normal)
        point = _polish(sa, ga, sb, gb, point, prox.normal, iterations)
    edge = _point_distance(point, sb, gb)
    if side == 0 and edge.gap > prox.gap + 1e-9:  # the polish left the closest point: keep the library's
        return prox
    normal = edge.normal
    if isinstance(sa, Box):
        # inside a face of a (not on its edges) the normal is that face's: exact, where the
        # point-based one carries the polish's residual error over b's curvature
        normal = np.empty(3)
        face_normal(rot_a, org_a, half, point, np.ascontiguousarray(edge.normal, dtype=float), normal)
    return type(prox)(edge.gap, point, edge.point_b, normal)


def _polish(box: Box, ga, sb, gb, point, normal, iterations: int = 4):
    """The point of ``box``'s surface nearest to ``sb`` along the face through ``point``.

    The library's witness point on a flat face is fixed only to ~1e-5 m near contact
    (the gap is quadratic in it); the point gap along the face's in-plane direction
    ``t = z x n`` is minimised by Newton steps with a central-difference slope, within
    the face, so that contact forces act at the right place. Interpreted, on the
    library's distances: for the shapes that are not primitives (the primitives' polish
    is compiled, :func:`._kernels.box_contact`, checked against this one)."""
    rot, origin = ga[:3, :3], ga[:3, 3]
    half = primitive(box)[1]
    t_local = rot.T @ _cross(ga[:3, 2], normal)
    size = _norm(t_local)
    if size < 1e-9:
        return point
    t_local /= size
    local = rot.T @ (point - origin)

    def gap(s):
        p = np.clip(local + s * t_local, -half, half)
        return distance(_POINT, _at(rot @ p + origin), sb, gb).gap

    s, h = 0.0, 1e-5 * float(half.max())
    for _ in range(iterations):
        g0, gp, gm = gap(s), gap(s + h), gap(s - h)
        slope, curve = (gp - gm) / (2 * h), (gp - 2 * g0 + gm) / h ** 2
        if curve <= 1e-12 or abs(slope) < 1e-14:
            break
        step = -slope / curve
        # near the minimum the gap no longer decreases measurably (it is quadratic in the
        # step): there the slope, not the gap, decides
        if abs(step) > h and gap(s + step) >= g0:
            break
        s += step
        if abs(step) <= 1e-3 * h:
            break
    return rot @ np.clip(local + s * t_local, -half, half) + origin


def _point_distance(p: Array, sb, gb):
    """``distance(_POINT, _at(p), sb, gb)``: the probe ball at ``p`` (3,) against ``sb`` at
    ``gb``; compiled for the primitives."""
    kind, dims = primitive(sb)
    if kind < 0:
        return distance(_POINT, _at(p), sb, gb)
    point_b, normal = np.empty(3), np.empty(3)
    gap = point_gap(kind, dims, np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]),
                    np.ascontiguousarray(p, dtype=float), POINT_RADIUS, point_b, normal)
    return Proximity(float(gap), p + POINT_RADIUS * normal, point_b, normal)


def _separation(sa, ga, sb, gb) -> float:
    """A lower bound (m) of the gap of two posed primitives (-inf for other shapes)."""
    kind_a, dims_a = primitive(sa)
    kind_b, dims_b = primitive(sb)
    if kind_a < 0 or kind_b < 0:
        return -np.inf
    return float(separation(kind_a, dims_a, np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(ga[:3, 3]),
                            kind_b, dims_b, np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3])))


def _finger_boxes(a: _Body, sa, b: _Body, sb) -> bool:
    """Whether a pair is two boxes of fingers (phalanges, joint pieces): both move."""
    return a.kind != "solid" and b.kind != "solid" and isinstance(sa, Box) and isinstance(sb, Box)


def _box_support(box: Box, g: Array, n: Array, hint: Array) -> Array:
    """The point (3,) of ``box`` at pose ``g`` (4, 4) furthest along the unit ``n`` (3,);
    where that is an edge or a face (``n`` across it within 1e-9), its point nearest to
    ``hint`` (3,). Palm frame, m."""
    rot, origin = g[:3, :3], g[:3, 3]
    n_local, half = rot.T @ n, box.half
    local = np.where(np.abs(n_local) > 1e-9, np.sign(n_local) * half, np.clip(rot.T @ (hint - origin), -half, half))
    return rot @ local + origin


def _face_normal(ga: Array, gb: Array, normal: Array) -> Array:
    """The outward normal (3,) of a face of box a (pose ``ga``), or minus one of box b's,
    within 10 mrad of the unit ``normal`` (3,) from a to b; else (no face, or one of
    each: two faces flat on each other) ``normal``."""
    faces = np.concatenate([ga[:3, :3].T, -ga[:3, :3].T, -gb[:3, :3].T, gb[:3, :3].T])  # (12, 3)
    near = faces @ normal > 1.0 - 5e-5
    if near[:6].any() == near[6:].any():
        return normal
    return faces[int(np.flatnonzero(near)[0])].copy()


def _face(g: Array, normal: Array) -> Array:
    """The outward normal (3,), in its frame, of the face of a box at pose ``g`` across the
    gripper plane (local x or y) most along ``normal`` (3,)."""
    along = g[:3, :3].T @ normal
    i = int(np.argmax(np.abs(along[:2])))
    return np.where(np.arange(3) == i, np.sign(along[i]), 0.0)


def _corner_on_face(box: Box, g: Array, face: Array, corner: Array) -> Proximity:
    """A point ``corner`` (3,) (a corner of the other box) against the plane of the face of
    ``box`` (pose ``g``) with the outward normal ``face`` (3,) in the box's frame (a unit
    axis): the signed distance to that plane (m), the point under it on the plane, the
    face's normal (it turns with the box). Smooth through an overlap and past the face's
    edges (its tangent plane over a step)."""
    n = g[:3, :3] @ face
    gap = float(n @ (corner - g[:3, 3])) - float(np.abs(face) @ box.half)
    return Proximity(gap, corner - gap * n, corner.copy(), n)


def _support_contact(sa: Box, ga: Array, sb: Box, gb: Array, normal: Array, hint: Array) -> Proximity:
    """Gap, points and normal of two boxes along a given unit ``normal`` (3,) from a to b:
    the separating-axis gap ``min_b n.y - max_a n.y`` (m), between a's support point
    nearest ``hint`` (3,) and b's nearest to it (material points of each: the gap's
    derivative is ``n.(v_b - v_a)`` at them; ``point_b - point_a = gap * normal`` but
    where two corners have slid apart across the normal within a step).

    It equals the distance where ``normal`` is the closest points' (two corners, a corner
    on a face), and stays smooth and of one sign convention through an overlap, where a
    point's distance to a box turns to the nearest face's (across the width, for fingers
    in one plane: a point on a's side face is on b's), and the least translation to the
    face of either box with the smaller depth. An overlap along ``normal`` bounds the
    penetration (the least translation is no longer than it). A ``normal`` within 10 mrad
    of a face's is that face's now (a corner on a face: it turns with the face; on a's,
    :meth:`ContactProblem._rolling` carries that in the Jacobian)."""
    normal = _face_normal(ga, gb, normal)
    pa = _box_support(sa, ga, normal, hint)
    pb = _box_support(sb, gb, -normal, pa)
    pa = _box_support(sa, ga, normal, pb)  # a's face, where b's corner is on it: the point facing that corner
    pb = _box_support(sb, gb, -normal, pa)
    return Proximity(float(normal @ (pb - pa)), pa, pb, normal.copy())


def _at(p: Array) -> Array:
    g = np.eye(4)
    g[:3, 3] = p
    return g



def _norm(v) -> float:
    """``|v|`` of a (3,) vector (numpy's norm costs ~3 us a call at this size)."""
    v0, v1, v2 = float(v[0]), float(v[1]), float(v[2])
    return math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)


def _cross(a, b) -> Array:
    """``a x b`` of two (3,) vectors (numpy's cross costs ~10 us a call at this size)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _start(cols: slice) -> int:
    """The first column of a slice of ``x`` (0 for an empty one)."""
    return int(cols.start or 0)


def _local(g: Array, p: Array) -> Array:
    """``R^T (p - o)``: the point ``p`` (3,) in the frame of the pose ``g`` (4, 4) (on floats:
    numpy's per-call cost is most of the time for one 3-vector)."""
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z) = g[:3].tolist()
    d0, d1, d2 = p.tolist()
    d0, d1, d2 = d0 - x, d1 - y, d2 - z
    return np.array((r00 * d0 + r10 * d1 + r20 * d2, r01 * d0 + r11 * d1 + r21 * d2, r02 * d0 + r12 * d1 + r22 * d2))


def _world(g: Array, p: Array) -> Array:
    """``R p + o``: the point ``p`` (3,) given in the frame of the pose ``g`` (4, 4), in the
    palm frame (on floats, as :func:`_local`)."""
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z) = g[:3].tolist()
    p0, p1, p2 = p.tolist()
    return np.array((r00 * p0 + r01 * p1 + r02 * p2 + x, r10 * p0 + r11 * p1 + r12 * p2 + y,
                     r20 * p0 + r21 * p1 + r22 * p2 + z))


def _axis_rotation(axis: Array, angle: float) -> Array:
    """Rodrigues' rotation (3, 3) by ``angle`` (rad) about the unit ``axis`` (3,):
    ``I + sin [k]x + (1 - cos) [k]x^2``, ``[k]x^2 = k k^T - I``."""
    x, y, z = float(axis[0]), float(axis[1]), float(axis[2])
    s, c = math.sin(angle), 1.0 - math.cos(angle)
    return np.array([[1.0 + c * (x * x - 1.0), c * x * y - s * z, c * x * z + s * y],
                     [c * x * y + s * z, 1.0 + c * (y * y - 1.0), c * y * z - s * x],
                     [c * x * z - s * y, c * y * z + s * x, 1.0 + c * (z * z - 1.0)]])


_FINGER_DATA = weakref.WeakKeyDictionary()  # chain -> (kscale, its _compiled_data): the data that stays the same
_FINGER_SCALES = weakref.WeakKeyDictionary()  # chain -> its joint rows' residual scales (read-only)


def _finger_scale(chain: Chain) -> Array:
    """The residual scales (n,) of a finger's joint rows, as the finger solver's
    (``statics._scale`` at unit stiffness scale), made once per chain."""
    known = _FINGER_SCALES.get(chain)
    if known is None:
        known = _FINGER_SCALES[chain] = _scale(chain, np.ones(chain.dof))
        known.setflags(write=False)
    return known


def _finger_forces(chain: Chain, q: Array, tension: float, gravity: Array, loads: list, backend: str):
    """Residual (n,) and tangent (n, n) of one finger at ``q`` (n,) (the solver's backend
    evaluator, one member) under the tendon ``tension`` (N), ``gravity`` (3,) m/s^2 and
    dead point ``loads``: (element, point (3,) m in its tip frame, force (3,) N, palm frame)."""
    tension, gravity = np.array([tension], dtype=float), gravity[None].astype(float)
    if backend == "compiled":  # the kernel's load arrays directly, without Wrenches
        count = len(loads)
        elems, points, forces = np.empty(count, dtype=np.int64), np.empty((count, 3)), np.empty((1, count, 3))
        for k, (element, point, force) in enumerate(loads):
            elems[k], points[k], forces[0, k] = element, point, force
        evaluate = compiled.statics_member
        known = _FINGER_DATA.get(chain)
        if known is None:  # the chain's own arrays of the data (a frozen chain's), once per chain
            kscale = np.ones((1, chain.dof))
            known = _FINGER_DATA[chain] = (kscale, _compiled_data(
                chain, tension, gravity, kscale, elems, points, forces, np.zeros((1, count, 3)),
                np.zeros(count, dtype=np.bool_)))
        kscale, chain_data = known
        data = (chain_data[0], tension, gravity, kscale, elems, points, forces, np.zeros((1, count, 3)),
                np.zeros(count, dtype=np.bool_)) + chain_data[9:]
    else:
        kscale = np.ones((1, chain.dof))
        flat = [Wrench(Frame(e), force[None], np.zeros((1, 3)), point, False) for e, point, force in loads]
        evaluate, data = _evaluator(chain, backend, tension, gravity, flat, kscale)
    r, a = np.zeros(chain.dof), np.zeros((chain.dof, chain.dof))
    evaluate(data, 0, np.ascontiguousarray(q), 1.0, r, a)
    return r, a


# ============================================================================ stepping
def _key(c: _Candidate):
    other = (c.b.kind, c.b.solid, c.b.finger, c.b.label)
    return (c.a.kind, c.a.solid, c.a.finger, c.a.label, c.a.element, other, c.b.element,
            c.side)


@dataclass(frozen=True, eq=False)
class StepResult:
    """One solved step: motor tension, per-finger tension and travel, contacts, solid poses."""

    tension: float
    converged: bool
    message: str
    finger_tensions: Array
    tendon_travel: Array
    q: tuple[Array, ...]
    tip_positions: Array
    contacts: tuple[ContactRecord, ...]
    solid_poses: tuple[Array, ...]
    max_penetration: float
    pull_force: float = 0.0  # N: the force of a displacement-controlled pull (ContactSolver.step's ``pull``)
    solved_by: str = "newton"  # "newton" (the semismooth Newton) or "exact" (the exact inner solve)


class ContactSolver:
    """Path-following quasi-static solves of a gripper with its solids (see the module docstring).

    Keeps the state between steps: the fingers' ``q``, the solids' poses, the
    candidates and their multipliers (warm start), so that friction follows the path.
    """

    def __init__(self, gripper: CompiledGripper, solids: Sequence[Solid], options: ContactOptions = ContactOptions()):
        if options.friction < 0 or not np.isfinite(options.friction):
            raise DesignError("contact.friction", "must be finite and >= 0")
        if not options.compliance > 0:
            raise DesignError("contact.compliance", "must be > 0 m/N")
        self.problem = ContactProblem(gripper, solids, options)
        p = self.problem
        self.q = [c.rest_q.copy() for c in p.chains]
        self.multipliers: dict = {}
        self.finger_tensions = np.zeros(len(p.chains))
        self.problem.tension_from = np.zeros(len(p.chains))
        self.problem.external_from = np.zeros((len(p.solids), 3))
        self._detected = None  # (state signature, candidates) found at the end of the last step
        self._load = np.zeros(0)  # the load parameters of the current state (_load_vector)
        self._increment = None  # the last step's (load, q, multiplier, solid displacement) increments: the predictor's secant
        self._previous = None  # the increments of the step before it: with them the predictor's curvature
        self.pull_force = 0.0  # N: the last pull's force (the next pull's warm start)

    def hold(self, held: bool, names: Optional[Sequence[str]] = None) -> None:
        """Hold the named solids in place (``held=True``, as a hand placing an object for
        the closing) or release them (free to move, as the scene says), at their current pose."""
        p = self.problem
        chosen = set(names) if names is not None else {s.name for s in p.solids if s.name != "palm"}
        p.solids = [replace(s, fixed=held) if s.name in chosen else s for s in p.solids]
        p.free = [i for i, s in enumerate(p.solids) if not s.fixed]
        p.n_u = 4 * len(p.free)

    def snapshot(self) -> "ContactSolver":
        """A copy of the solver's state (its path: q, poses, multipliers, loads), to go back
        to with :meth:`restore`; it shares the gripper, chains, options and bodies
        (immutable) and does not copy the caches."""
        p = self.problem
        memo = {id(p.gripper): p.gripper, id(p.options): p.options}
        memo.update({id(c): c for c in p.chains})
        memo.update({key: body for key, body in p._bodies.items()})  # the bodies: keys of the caches are their ids
        # the caches: the body pairs shared (replaced, never changed), the last geometry and
        # kinematics made again on use
        memo.update({id(p._pairs_for): p._pairs_for, id(p._last_geometry): None, id(p._kinematics): {},
                     id(p._swaps): {}})
        if p._posed is not None:
            memo[id(p._posed)] = None
        for cache in (p._plan, p._plan_static, p._fused_last):  # made again on use
            if cache is not None:
                memo[id(cache)] = None
        return copy.deepcopy(self, memo)

    def restore(self, snapshot: "ContactSolver") -> None:
        """Go back to the state of ``snapshot`` (:meth:`snapshot`; kept reusable), counting
        on from this solver's evaluations."""
        evaluations = self.problem.evaluations
        self.__dict__.update(snapshot.snapshot().__dict__)
        self.problem.evaluations = evaluations

    def release(self, names: Sequence[str], steps: int = 8) -> StepResult:
        """Release held solids: the fixture's reaction (what held them, found from their
        balance at the current state) is ramped to zero over one step, so that each finds
        its equilibrium in the grasp continuously."""
        p = self.problem
        p.pull = None
        before = p.n_u
        x = self._x(p.candidates)
        self.hold(False, names)  # (a solid already free stays so)
        x = np.concatenate([x[:p.n_q], np.zeros(p.n_u), x[p.n_q + before:]])
        r, a = np.zeros(p.size), np.zeros((p.size, p.size))
        p.tension_from = p.tensions = self.finger_tensions.copy()
        p.external_from = p.external.copy()
        p.external_moment_from = p.external_moment.copy()
        p._evaluate(x, 1.0, r, a)
        for k, i in enumerate(p.free):
            rows = r[p.n_q + 4 * k:p.n_q + 4 * k + 4]
            p.external[i] -= rows[:3]
            p.external_moment[i] -= rows[3]
        p.external_moment_from = p.external_moment.copy()
        reaction, reaction_moment = p.external.copy(), p.external_moment.copy()
        result = None
        for k in range(1, steps + 1):  # the fixture lets go gradually: the object may slide to its equilibrium
            target, goal_moment = reaction.copy(), reaction_moment.copy()
            for i in p.free:
                target[i] *= 1.0 - k / steps
                goal_moment[i] *= 1.0 - k / steps
            result = self.step(tensions=self.finger_tensions.copy(), external=target, external_moment=goal_moment)
            if not result.converged:
                break
        return result

    def _x(self, candidates) -> Array:
        p = self.problem
        lam = [self.multipliers.get(_key(c), np.zeros(3)) for c in candidates]
        tail = [np.array([float(np.max(self.finger_tensions))])] if p.position else []
        if p.pull is not None:
            tail.append(np.array([self.pull_force]))
        return np.concatenate(self.q + [np.zeros(p.n_u)] + [np.asarray(l) for l in lam] + tail)

    @property
    def travel(self) -> float:
        """Sum of the fingers' tendon travels (m) at the current state: what a position-
        controlled motor holds through the differential."""
        p = self.problem
        return float(np.sum(p.rest_lengths - [compiled.tendon_length(forward(c, q)) for c, q in zip(p.chains, self.q)]))

    def step(self, tensions: Optional[Array] = None, external: Optional[Array] = None,
             travel: Optional[float] = None, external_moment: Optional[Array] = None,
             pull: Optional[tuple[int, Sequence[float], float]] = None) -> StepResult:
        """Go from the current state to new motor and load values; returns the new state
        (also kept as the start of the next step).

        Tension control: ``tensions`` (F,) N, each finger's tendon tension (with the
        differential all equal: a finger that meets the object stops, the others go on
        closing). Position control: ``travel`` (m), the sum of the tendon travels that the
        motor holds; the fingers share it by equilibrium under one tension, solved for.
        ``external`` (O, 3) N: forces on the solids at their centres of mass.
        ``pull``: ``(solid, direction, displacement)``: a force along the unit ``direction``
        (3,) at the centre of mass of the free solid of index ``solid``, under displacement
        control: the step moves that centre of mass by ``displacement`` (m) along the
        direction, and the force is solved for (``StepResult.pull_force``, N; added to
        ``external``). A pull goes through the largest force a grasp holds, where a
        rising force has no equilibrium beyond.
        """
        p, o = self.problem, self.problem.options
        if (tensions is None) == (travel is None):
            raise DesignError("motor", "give either the tensions (tension control) or the travel (position control)")
        if pull is not None:
            index, direction, displacement = pull
            d = np.asarray(direction, dtype=float)
            if index not in p.free:
                raise DesignError("pull", f"solid {index} is not a free solid")
            if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0 or not np.isfinite(displacement):
                raise DesignError("pull", "needs a finite direction (3,), not zero, and a finite displacement (m)")
            pull = (int(index), d / np.linalg.norm(d), float(displacement))
        p.pull = pull
        p.tension_from, p.external_from = self.finger_tensions.copy(), p.external.copy()
        p.position = travel is not None
        if p.position:
            p.travel_from, p.travel = self.travel, float(travel)
            p.tensions = self.finger_tensions.copy()
        else:
            p.tensions = np.broadcast_to(np.asarray(tensions, dtype=float), (len(p.chains),)).copy()
        p.external = p.external if external is None else np.asarray(external, dtype=float)
        p.external_moment_from = p.external_moment.copy()
        if external_moment is not None:
            p.external_moment = np.asarray(external_moment, dtype=float)
        margin = o.margin
        message = ""
        ok = False
        solved_by = "newton"
        x = None
        load = self._load_vector()
        what = (f"travel {1e3 * p.travel:.4g} mm" if p.position else f"tension {float(np.max(p.tensions)):.4g} N")
        overlapped: frozenset = frozenset()  # the last round's overlaps between bodies already paired
        # the candidates found at the end of the last step, at this state: kept for a step tried
        # again from it (a shorter one, after this one fails), which must start from the same
        # candidates (detected afresh, without the line contacts' face points to go on from,
        # a phalanx's line contact on a tilted face would become one point)
        detected = self._detected
        for round_ in range(o.max_rounds):
            p.candidates = []
            solved_by = "newton"
            if round_ == 0 and detected is not None and detected[0] == self._signature():
                p.candidates = detected[1]  # found at the end of the last step, at this state
            else:
                p.candidates = p.detect(np.concatenate(self.q + [np.zeros(p.n_u)]), margin)
            self._detected = None
            start = self._x(p.candidates)
            ok, x, solved_by, message = self._solve(start, load, what)
            if not ok:
                break
            if p.position and x[p.tension_index] < 0.0:
                ok, message = False, f"the tendons would go slack (tension {x[p.tension_index]:.4g} N) at {what}"
                break
            # the bodies at the solution: overlaps the candidates missed, and the next step's candidates
            found = p.detect(x, o.margin)
            worst = self._overlap(found)
            if worst >= -1e-6:
                after = (x, found)
                break
            missed, over = self._missed_features(found)
            if missed and over == overlapped:  # the wider margin changed nothing there: fail now
                ok, message = False, (f"no equilibrium found at {what}: at the step's solution {missed}, at features "
                                      "other than those its contacts hold, again with a wider margin (a second "
                                      "contact between the same two bodies, which the candidates of a pair do not "
                                      "include)")
                break
            overlapped = over
            margin *= 2.0  # something the candidates missed closed in the step: look wider
        else:
            ok, message = False, f"new overlaps kept appearing after {o.max_rounds} rounds of contact detection"
        if not ok:  # keep the last good state and its candidates; report it
            self._detected = detected
            p.tensions, p.external = p.tension_from.copy(), p.external_from.copy()
            p.external_moment = p.external_moment_from.copy()
            if p.position:
                p.travel = p.travel_from
            p.candidates = []
            last = np.concatenate(self.q + [np.zeros(p.n_u)] + ([self.finger_tensions[:1]] if p.position else []) +
                                  ([np.array([self.pull_force])] if p.pull is not None else []))
            return self._result(last, False, message, record=False)
        if p.position:
            p.tensions = np.full(len(p.chains), x[p.tension_index])
        if p.pull is not None:
            self.pull_force = float(x[p.pull_index])
        before_q, before_m = [q.copy() for q in self.q], dict(self.multipliers)
        result = replace(self._result(x, True, "", record=True), solved_by=solved_by)
        self._detected = (self._signature(), after[1])
        self._previous = self._increment
        self._increment = None if self._load.shape != load.shape else (
            load - self._load, [q1 - q0 for q1, q0 in zip(self.q, before_q)],
            {k: m - before_m[k] for k, m in self.multipliers.items() if k in before_m},
            x[p.n_q:p.n_q + p.n_u].copy())
        self._load = load
        return result

    def _solve(self, start: Array, load: Array, what: str) -> tuple[bool, Array, str, str]:
        """One solve of the step at its candidates, from ``start`` (the last state's
        unknowns): the semismooth Newton (from the predicted state, then from ``start``),
        then, where it fails, the exact inner solve (first with ``exact_first``). Returns
        (converged, x, "newton" or "exact", why not: every failed attempt's reason)."""
        p, o = self.problem, self.problem.options
        exact = o.exact
        if exact and o.exact_first:
            ok, x, why = _friction.solve(p, start)
            if ok:
                return True, x, "exact", ""
        guess = self._predicted(start, load)
        # the prediction, else the last state (without a prediction Newton works on ``start``
        # itself: the exact solve then starts where Newton's load steps got to)
        for x in ([start] if guess is None else [guess, start.copy()]):
            lam, its, steps, status, cause, r, a = driver.drive_batch(
                drive, p.evaluate, gauss_solve, None, x[None], p.scale()[None], o.solver.settings, 0)
            if status[0] == driver.STATUS_CONVERGED:
                return True, x, "newton", ""
        message = driver.status_message(status, cause, lam, o.solver.settings, what)
        if not exact:
            return False, start, "newton", message
        if not o.exact_first:
            ok, x, why = _friction.solve(p, start)
            if ok:
                return True, x, "exact", ""
        return False, start, "newton", f"{message}; the exact contact solve: {why}"

    def _load_vector(self) -> Array:
        """The step's load parameters: the motor (tensions (F,) N, or the travel, m) and the
        loads on the solids (forces (O, 3) N, moments (O,) N*m)."""
        p = self.problem
        motor = np.array([p.travel]) if p.position else p.tensions
        pulled = [0.0, 0.0] if p.pull is None else [p.pull[2], 1.0]  # a pull's displacement: no predictor
        return np.concatenate([motor, np.ravel(p.external), np.ravel(p.external_moment), [float(p.position)], pulled])

    def _predicted(self, start: Array, load: Array) -> Optional[Array]:
        """A predictor of the step's solution along a closing: the last step's increment of
        ``q``, of the multipliers (per contact) and of the free solids' displacements,
        scaled to this step's motor increment when both steps moved the motor alone, the
        same way (a secant); with the step before it, moved the same way too, the quadratic
        through the three states (the secant's error is second order in the step, the
        quadratic's third: Newton then starts close enough to converge in one iteration
        where the secant's start needs two). The curvature is dropped where it is not small
        beside the secant (a contact that came or went between the steps). None otherwise (a
        load on a solid: near the limit of a grasp a predicted start costs more Newton
        iterations than it saves). It only moves Newton's start: the equations (and the
        slip, measured from the step's start) are those of the step."""
        h = self._along(self._increment, load)
        if h is None:
            return None
        p = self.problem
        _, dq, dm, du = self._increment
        # the step before, in units of the last one (h0), where it too moved the motor alone
        before = self._along(self._previous, self._increment[0] + self._load)
        h0 = None if before is None else 1.0 / before
        q1 = np.concatenate(dq)
        q0 = None if h0 is None else np.concatenate(self._previous[1])
        # the quadratic's second divided difference (d1 / h1 - d0 / h0) / (h0 + h1), h1 = 1
        # (Newton's form of the interpolant through the states at -h0, 0 and 1 step,
        # extrapolated to h), kept where its term is at most half the secant's
        if h0 is not None and (h + 1.0) * np.linalg.norm((q1 - q0 / h0) / (h0 + 1.0)) > 0.5 * np.linalg.norm(q1):
            h0 = q0 = None
        previous = self._previous if h0 is not None else (None, None, {}, None)

        def extrapolated(d1, d0):
            if d0 is None or d0.shape != d1.shape:
                return h * d1
            return h * d1 + h * (h + 1.0) * (d1 - d0 / h0) / (h0 + 1.0)

        x = start.copy()
        x[:p.n_q] += extrapolated(q1, q0)
        if du.shape == (p.n_u,):  # the free solids' displacements over the last step (from its start)
            x[p.n_q:p.n_q + p.n_u] = extrapolated(du, previous[3])
        base = p.n_q + p.n_u
        for c, cand in enumerate(p.candidates):
            key = _key(cand)
            change = dm.get(key)
            if change is not None:
                x[base + 3 * c:base + 3 * c + 3] += extrapolated(change, previous[2].get(key))
        return x

    def _along(self, increment, load: Array) -> Optional[float]:
        """The ratio of the step from the current load parameters to ``load`` (the
        :meth:`_load_vector` layout) over ``increment``'s load increment, where both moved
        the motor alone, the same way (0 < ratio <= 2); else None."""
        if increment is None or self._load.shape != load.shape or len(increment[1]) != len(self.q):
            return None
        d_load = increment[0]
        if d_load.shape != load.shape:
            return None
        step = load - self._load
        motor = 1 if self.problem.position else len(self.problem.chains)
        if step[motor:].any() or d_load[motor:].any():
            return None
        size = float(d_load @ d_load)
        if size <= 0.0:
            return None
        ratio = float(step @ d_load) / size
        off = step - ratio * d_load  # not along the last increment by more than 1e-9 of the step
        if not 0.0 < ratio <= 2.0 or float(off @ off) > 1e-18 * float(step @ step):
            return None
        return ratio

    def _signature(self) -> tuple:
        """What the candidates found at a state depend on: the fingers' q, the solids' poses
        and which of them are fixed (bytes, compared exactly)."""
        p = self.problem
        return (tuple(q.tobytes() for q in self.q), tuple(g.tobytes() for g in p.start_poses),
                tuple(s.fixed for s in p.solids), p.options.margin)

    def _missed_features(self, found: Sequence[_Candidate]) -> tuple[str, frozenset]:
        """Where every overlap at a solved state (``found``: its candidates) is between two
        bodies that the step's candidates already paired (other features of them), a
        description of the deepest one (which bodies, by how much) and the overlapping
        candidates' keys; else ``("", {})`` (a pair the margin missed). A wider margin may
        still add those features (a corner within the margin of a face): the step fails only
        where the same overlap comes back after one."""
        p = self.problem
        keys = {_key(c) for c in p.candidates}
        paired = {(id(c.a), id(c.b)) for c in p.candidates}
        over = [c for c in found if c.gap < -1e-6 and _key(c) not in keys]
        if not over or any((id(c.a), id(c.b)) not in paired for c in over):
            return "", frozenset()
        c = min(over, key=lambda c: c.gap)
        names = [chain.finger.name for chain in p.chains]

        def who(body: _Body) -> str:
            return body.label if body.kind == "solid" else f"{body.label} of {names[body.finger]}"

        return f"{who(c.a)} and {who(c.b)} overlap by {-1e3 * c.gap:.3g} mm", frozenset(_key(c) for c in over)

    def _overlap(self, found: Sequence[_Candidate]) -> float:
        """The most negative gap over the pairs ``found`` at a solved state (0 if none
        overlaps), but for the step's own candidates within the compliance's 1e-6 m."""
        p = self.problem
        worst = 0.0
        keys = {_key(c) for c in p.candidates}
        for c in found:
            if c.gap > 0.0 or (_key(c) in keys and c.gap >= -1e-6):
                continue
            worst = min(worst, c.gap)
        return worst

    def _result(self, x: Array, converged: bool, message: str, record: bool) -> StepResult:
        p = self.problem
        qs, u, mult = p.split(x)
        poses, solids = p.posed(u)
        states = [p.kinematics(f, q) for f, q in enumerate(qs)]
        geo = p._geometry(states, solids)
        contacts = []
        worst = 0.0
        names = [c.finger.name for c in p.chains]
        for c, cand in enumerate(p.candidates if record else []):
            lam_n, lam_t = float(mult[c, 0]), mult[c, 1:]
            prox = geo.contact(cand)
            worst = min(worst, prox.gap)
            if lam_n <= 1e-9:
                continue
            ft = float(np.linalg.norm(lam_t))
            state = "slip" if ft >= p.options.friction * lam_n * (1 - 1e-6) and p.options.friction > 0 else "stick"
            if cand.a.kind == "solid":
                finger, body = "", cand.a.label
            else:
                finger, body = names[cand.a.finger], cand.a.label
            other = names[cand.b.finger] if cand.b.kind != "solid" else cand.b.label
            basis = np.empty((3, 3))  # columns n, t1, t2
            basis[:, 0], basis[:, 1:] = prox.normal, cand.tangents.T
            contacts.append(ContactRecord(finger, body, other, tuple(prox.point_a.tolist()),
                                          tuple(prox.normal.tolist()), float(prox.gap), lam_n, ft, state,
                                          tuple((basis @ mult[c]).tolist())))
            self.multipliers[_key(cand)] = mult[c].copy()
        if record:
            keys = {_key(c) for c in p.candidates}
            self.multipliers = {k: v for k, v in self.multipliers.items() if k in keys}
            self.q = [q.copy() for q in qs]
            self.finger_tensions = p.tensions.copy()
            p.start_poses = [g.copy() for g in poses]
            p.solids = p.with_poses(poses)
        travel = p.rest_lengths - np.array([compiled.tendon_length(s) for s in states])
        tips = np.array([s.pose(c.tip_frame)[:3, 3] for c, s in zip(p.chains, states)])
        return StepResult(float(np.max(p.tensions)) if len(p.tensions) else 0.0, converged, message, p.tensions.copy(),
                          travel, tuple(q.copy() for q in qs), tips, tuple(contacts), tuple(g.copy() for g in poses),
                          float(-worst), float(x[p.pull_index]) if p.pull is not None else 0.0)
