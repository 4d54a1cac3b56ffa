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
:mod:`._fused_kernel`, on one thread), with its load stepping inside each step. Contacts are
found, not assumed: before a step, every body pair closer than ``margin`` becomes a
candidate (its closest points; where the gap is the same across a body's width, as
between a phalanx and a cylinder in a planar grasp, the two ends of that line instead);
after it, any new overlap adds candidates and the step is solved again. That scan at
the end of a step is kept as the next step's candidates (it is the same state), so
contacts are detected once per step; pairs are culled by bounding spheres, then by
compiled point-to-primitive and separating-axis bounds, before their exact distance.
Inside a step only the candidates' points are updated: the ends of a face's line
contact on a curved primitive are polished along the face from their detection point
(compiled point gaps, :mod:`softrigid.geometry.points`), without a new distance. Where
every candidate is such an end or a smooth object on the palm's face, an evaluation is
one compiled call (:func:`._fused_kernel.evaluate_common`: the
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

import weakref
from dataclasses import replace
from typing import Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from ..geometry import Box, Proximity, bounding_radius, distance
from ..mechanics.chain import Chain, Frame
from ..mechanics.gripper import CompiledGripper
from ..mechanics.kernels import (
    compiled_data,
    evaluator,
    forward,
    residual_scale,
    statics_member,
    tendon_length,
)
from ..mechanics.kinematics import KinematicState
from ..mechanics.statics import Wrench
from ._fused_kernel import FACE_END
from ._row_kernels import (
    contact_record,
    law_rows,
    finger_contact,
    finger_free_contact,
    point_jacobian,
    rolling_rows,
    solid_face_contact,
    turning_normal_rows,
)
from .bodies import (
    _NO_COLUMNS,
    _NO_JACOBIAN,
    _SMOOTH,
    MAX_TURN,
    Body,
    ContactOptions,
    Solid,
    finger_bodies,
    solid_bodies,
)
from .detect import Detection
from .frames import _axis_rotation, _cross, _jacobian, _local, _norm, _start, _world
from .fused import FusedEvaluation
from .geometry import PosedGeometry
from .load import StepData, StepLoad
from .kinds import BodyKind, Feature, is_corner_of_a, is_line_end
from .pairs import _contact, _finger_boxes, _line_contact, _radius_along, _roll, _smooth_above_face, _smooth_at
from .records import Candidate

Array = NDArray[np.float64]


class ContactProblem(Detection, FusedEvaluation):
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
        self.fingers = finger_bodies(self.chains)
        self.solid_bodies = solid_bodies(self.solids)
        zs = [c.base[:3, 2] for c in self.chains]
        self.axis = zs[0] / np.linalg.norm(zs[0])
        self.dof = [c.dof for c in self.chains]
        self.q_start = np.concatenate([[0], np.cumsum(self.dof)]).astype(int)
        self.free = [i for i, s in enumerate(self.solids) if not s.fixed]
        self.n_q = int(self.q_start[-1])
        self.n_u = 4 * len(self.free)
        self.candidates: list[Candidate] = []
        self._radii: dict = {}
        self.rest_lengths = np.array([tendon_length(forward(c, c.rest_q)) for c in self.chains])
        self.start_poses = [s.pose.copy() for s in self.solids]
        self.evaluations = 0  # residual-and-Jacobian evaluations so far (what a solve costs)
        self._kinematics: dict = {}  # finger -> (q bytes, its KinematicState)
        self._normals: dict = {}  # (id(a), id(b)) -> the normal of a finger-finger box pair (detect)
        self._pairs_for = None  # (the solids' names and fixed flags, then what _pair_list returns)
        self._sphere_rows = None  # (_pair_list's bodies, their radii, their rows per finger and solid): _spheres
        self._bodies = {id(b): b for b in self.fingers + self.solid_bodies}
        # per finger, its joint pieces, their elements and half lengths (m): kernels joint_pieces
        self._joint_pieces = []
        for f, chain in enumerate(self.chains):
            pieces = [b for b in self.fingers if b.finger == f and b.kind == BodyKind.JOINT]
            self._joint_pieces.append((pieces, np.array([b.element for b in pieces], dtype=np.int64),
                                       np.array([0.5 * chain.lengths[b.element] for b in pieces], dtype=float),
                                       np.array([b.section for b in pieces], dtype=float).reshape(-1, 2)))
        # per finger, its phalanges on an element (a box on its frame), their elements, frames
        # on the element's tip and half lengths (m): kernels link_boxes; and the ids of those bodies
        self._links = []
        for f, chain in enumerate(self.chains):
            links = [b for b in self.fingers if b.finger == f and b.kind == BodyKind.LINK and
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
        self._last_geometry: Optional[PosedGeometry] = None
        self._posed = None  # (u bytes, the start poses and solids it was made from, poses, solids): posed
        self._swaps: dict = {}  # id(candidate) -> (it, its copy with a and b swapped): _swapped
        # the contacts of a finger's body on a fixed solid in one compiled call each
        # (kernels finger_contact); False: the interpreted steps (what the tests compare it with)
        self.fast = True
        # the whole evaluation in one compiled call (kernels evaluate_common) where every
        # candidate is of the kinds it takes (_common_plan); False: a call per contact
        self.fused = True
        self.fused_evaluations = 0  # evaluations done by that one call so far
        self._plan = None  # (the candidates, start poses and solids; their plan or None)
        # (the solids' shapes, fixed flags (which are free), masses and centres; the plan's
        # fingers' and solids' arrays)
        self._plan_static = None
        self._plan_rows: dict = {}  # (kind, the bodies' ids, side, the shape's id) -> a candidate's row: _make_plan
        self._fused_last = None  # (the plan, x) of the last evaluation by evaluate_common: its buffers hold x's

    # ------------------------------------------------------------------ unknowns
    def size(self, load: StepLoad) -> int:
        """The number of unknowns of a step under ``load`` at the current candidates."""
        return self.n_q + self.n_u + 3 * len(self.candidates) + int(load.position) + int(load.pull is not None)

    def tension_index(self, load: StepLoad) -> int:
        """Index in ``x`` of the one tendon tension (N), an unknown under position control."""
        return self.n_q + self.n_u + 3 * len(self.candidates)

    def pull_index(self, load: StepLoad) -> int:
        """Index in ``x`` of the pull's force (N), an unknown under displacement control."""
        return self.n_q + self.n_u + 3 * len(self.candidates) + int(load.position)

    def data(self, load: StepLoad) -> StepData:
        """The evaluation's data for a step under ``load`` at the current candidates (its
        records' buffers sized for them)."""
        return StepData.for_contacts(load, len(self.candidates), self.n_q + self.n_u)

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

    def remeasured(self, x: Array, candidates: Sequence[Candidate]) -> Optional[list[Candidate]]:
        """``candidates`` (of this problem's bodies) measured again at the bodies' unknowns ``x``
        as :meth:`detect` measures them there (their points, normal, tangents and face points),
        one to one and without the search over the body pairs (the set of contacts held): a
        phalanx's line contact end from its face point, the closest points of a pair that is
        not two finger boxes nor a line contact. None where one is not of those kinds, or its
        end rolled off its face (then :meth:`detect`)."""
        if not candidates:
            return []
        qs, u, _ = self.split(x)
        # (the kinematics and the geometry made afresh, not the last ones kept: the same
        # computation at every x, so that two problems measured at one x agree to the bit)
        states = [forward(chain, q.copy()) for chain, q in zip(self.chains, qs)]
        solids = self.with_poses(self.solid_poses(u))
        geo = PosedGeometry(self, states, solids)
        out = []
        for c in candidates:
            sa, ga = geo[id(c.a)]
            sb, gb = geo[id(c.b)]
            finger_face = c.a.kind != BodyKind.SOLID and c.b.kind == BodyKind.SOLID and c.face_a is not None
            if is_line_end(c.side) and finger_face:
                end = geo.face_end(c)
                if end is None:
                    return None
                out.append(self._candidate(c.a, c.b, c.side, end, states, solids, shape_a=sa, pose_a=ga))
                continue
            if c.side != Feature.CLOSEST or _finger_boxes(c.a, sa, c.b, sb):
                return None
            prox = _smooth_above_face(sa, ga, sb, gb)
            if prox is None:
                prox = distance(sa, ga, sb, gb)
            if _line_contact(sa, ga, sb, gb, prox):
                return None
            gap = prox.gap if prox.gap > 0.0 else _contact(sa, ga, sb, gb, 0, prox).gap
            out.append(self._candidate(c.a, c.b, 0, prox, states, solids, gap))
        return out

    def law_residual(self, values: Array, x: Array, friction: float, compliance: float) -> Array:
        """The contacts' law rows of the residual at ``x`` (3 C,: the normal and the two friction
        equations of each candidate, :func:`._row_kernels.law_rows`) from the records ``values``
        (C, 3: each contact's gap and slip, m), the Coulomb coefficient ``friction`` and the
        ``compliance`` (m/N)."""
        base = self.n_q + self.n_u
        r, a = np.zeros(x.size), np.zeros((x.size, x.size))
        law_rows(base, np.ascontiguousarray(values, dtype=float), np.zeros((len(values), 3, 0)), x, self.options.rho,
                 float(compliance), float(friction), r, a)
        return r[base:base + 3 * len(values)]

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
        """The finger's state at the last evaluation by :func:`._fused_kernel.evaluate_common`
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

    def _keep_fused(self, geo: "PosedGeometry", x: Array) -> None:
        """Keep in ``geo`` the contacts the last evaluation by :func:`._fused_kernel.evaluate_common`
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

    def _geometry(self, states, solids) -> PosedGeometry:
        """The bodies' geometry at ``states`` (per finger; None where not needed) and
        ``solids``: the last one made, while it holds there (:meth:`PosedGeometry.same`; a
        step's last evaluation, its end-of-step detection and its result are at one state)."""
        last = self._last_geometry
        if last is None or not last.same(states, solids):
            last = self._last_geometry = PosedGeometry(self, states, solids)
        return last

    def _point_jacobian(self, body: Body, point: Array, states, poses) -> tuple[slice, Array]:
        """Columns of ``x`` and the (3, k) Jacobian of the palm-frame velocity of a point of ``body``."""
        if body.kind == BodyKind.SOLID:
            if body.solid not in self.free:
                return _NO_COLUMNS, _NO_JACOBIAN
            k = self.free.index(body.solid)
            j = np.zeros((3, 4))
            j[:, :3] = np.eye(3)
            j[:, 3] = _cross(self.axis, point - poses[body.solid][:3, 3])
            return slice(self.n_q + 4 * k, self.n_q + 4 * k + 4), j
        state = states[body.finger]
        # v + w x p of every column of the element's spatial Jacobian (KinematicState.point_jacobian)
        spatial = _jacobian(state, body.element)
        jac = np.empty((3, spatial.shape[1]))
        point_jacobian(spatial, point, jac)
        f = body.finger
        return slice(self.q_start[f], self.q_start[f + 1]), jac

    def evaluate(self, data: StepData, member, x, lam, r, a):
        """The driver's evaluator: residual and Jacobian at load factor ``lam`` of the step
        whose loads and records' buffers are ``data`` (:class:`~.load.StepData`).

        A state the geometry cannot measure (a deep overlap in a trial step) gets a NaN
        residual: the driver then shortens the step."""
        self.evaluations += 1
        try:
            self._evaluate(data, x, lam, r, a)
        except (RuntimeError, ValueError, FloatingPointError):
            r[:] = np.nan

    def _evaluate(self, data: StepData, x, lam, r, a):
        """The residual ``r`` and Jacobian ``a`` at ``x`` and load factor ``lam`` (raising where the
        geometry cannot be measured): the bodies' balance and every contact's record
        (:meth:`_balance`), then the law's rows from the records (:func:`._row_kernels.law_rows`)."""
        self._balance(data, x, lam, r, a)
        o = self.options
        law_rows(self.n_q + self.n_u, data.values, data.rows, x, o.rho, o.compliance, o.friction, r, a)

    def _balance(self, data: StepData, x, lam, r, a):
        """The fingers' and solids' rows of the residual and Jacobian, and each contact's record
        (``data.values``, ``data.rows``); the contacts' own rows are left zero."""
        o = self.options
        step = data.load
        qs, u, mult = self.split(x)
        if self.n_u and float(np.max(np.abs(u[:, 3]))) > MAX_TURN:
            # a solid spun in one step (a cylinder or sphere about its axis costs no energy but
            # friction's): not a quasi-static path; the driver shortens the step
            raise FloatingPointError(f"a solid turned by more than {MAX_TURN:g} rad in one step")
        plan = self._common_plan() if self.fast and self.fused else None
        if plan is not None:
            self._fused_last = None  # its buffers are written over
            status = self._evaluate_common(plan, data, x, lam, r, a)
            if status == 2:
                raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
            if status == 0:
                self.fused_evaluations += 1
                self._fused_last = (plan, x.copy())
                return
            # status 1: a contact the steps below do (rolled off its face, on an edge or a rim)
        ti = self.tension_index(step)
        if step.position:  # the differential: one tension in every tendon, an unknown
            tension = np.full(len(self.chains), x[ti])
        else:
            tension = step.tensions_at(lam)
        external = step.external_at(lam)
        moments = step.moment_at(lam)
        # the kinematics of the fingers that touch something (all of them in position control)
        touching = {c.a.finger for c in self.candidates} | {c.b.finger for c in self.candidates}
        states = [self.kinematics(f, q) if step.position or f in touching else None for f, q in enumerate(qs)]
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
            if self.fast and cand.side != Feature.CLOSEST and cand.face_a is not None and cand.a.kind != BodyKind.SOLID and \
                    cand.b.kind == BodyKind.SOLID and isinstance(sa, Box) and isinstance(sb, _SMOOTH) and \
                    not geo.measured(cand) and self._face_end(c, cand, sa, sb, geo, states, mult, data, r, a, loads):
                continue  # a phalanx's line contact end on a smooth solid: in one compiled call
            if self.fast and cand.side == Feature.CLOSEST and cand.a.kind == BodyKind.SOLID and cand.a.solid in self.free and \
                    cand.b.kind == BodyKind.SOLID and cand.b.solid not in self.free and isinstance(sa, _SMOOTH) and \
                    isinstance(sb, Box) and not geo.measured(cand) and self._on_face(c, cand, sa, sb, geo, mult, data, r, a):
                continue  # a free smooth solid on a fixed box's face (an object on the palm): in one compiled call
            prox = geo.contact(cand)
            n = prox.normal
            # the bodies passed through each other in a trial step (but a finger's box apart from another
            # box: their distance's normal, which turns with their closest features)
            if n @ cand.normal < 0.5 and not (prox.gap > 0.0 and cand.a.kind != BodyKind.SOLID and isinstance(sa, Box)
                                              and isinstance(sb, Box)):
                raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
            if self.fast and cand.a.kind != BodyKind.SOLID and cand.b.kind == BodyKind.SOLID and cand.b.solid not in self.free \
                    and isinstance(sa, Box):
                # a finger's body on a fixed solid: the steps below in one compiled call (but
                # a's edge rolling over b: there the interpreted ones)
                rho_b, rolls, t = geo.roll(cand.b, prox.point_b, cand.a, prox.point_a, n, prox.radius)
                if rolls != 3:
                    f, e = cand.a.finger, cand.a.element
                    state = states[f]
                    load_point, load_force = np.empty(3), np.empty(3)
                    finger_contact(row, int(self.q_start[f]), _jacobian(state, e), state.element_tips[e],
                                   cand.local_a, cand.start_a, cand.start_b,
                                   _world(solids[cand.b.solid].pose, cand.local_b), prox.point_a, float(prox.gap), n,
                                   cand.tangents, mult[c], c, rolls == 2, rho_b, t, data.values, data.rows, load_point,
                                   load_force, r, a)
                    loads[f].append((e, load_point, load_force))
                    continue
            elif self.fast and cand.a.kind != BodyKind.SOLID and cand.b.kind == BodyKind.SOLID and isinstance(sa, Box) and \
                    _smooth_at(sb, gb, prox.point_b):
                # a finger's body on a free solid, smooth there (a cylinder's side): in one
                # compiled call (but for a's edge rolling over b)
                rho_b, rolls, t = geo.roll(cand.b, prox.point_b, cand.a, prox.point_a, n)
                if rolls in (1, 2):
                    f, e = cand.a.finger, cand.a.element
                    state = states[f]
                    load_point, load_force = np.empty(3), np.empty(3)
                    pose_b = solids[cand.b.solid].pose
                    finger_free_contact(row, int(self.q_start[f]), _jacobian(state, e), state.element_tips[e],
                                        cand.local_a, cand.start_a, cand.start_b, _world(pose_b, cand.local_b),
                                        prox.point_a, prox.point_b, float(prox.gap), n, cand.tangents, mult[c],
                                        c, rolls == 2, rho_b, t, data.values, data.rows,
                                        self.n_q + 4 * self.free.index(cand.b.solid),
                                        np.ascontiguousarray(pose_b[:3, 3]), self.axis, load_point, load_force, r, a)
                    loads[f].append((e, load_point, load_force))
                    continue
            elif self.fast and cand.side == Feature.CLOSEST and cand.a.kind == BodyKind.SOLID and cand.a.solid in self.free and \
                    cand.b.kind == BodyKind.SOLID and cand.b.solid not in self.free and isinstance(sb, Box) and \
                    _smooth_at(sa, ga, prox.point_a):
                # a free solid, smooth there, on a fixed solid's face (an object on the palm): in
                # one compiled call (but for the face's edge under it)
                rho_a, rolls, t = geo.roll(cand.a, prox.point_a, cand.b, prox.point_b, -n)  # seen from b's face
                rot_b, org_b = geo.frame(id(cand.b))
                if rolls != 3:
                    solid_face_contact(row, self.n_q + 4 * self.free.index(cand.a.solid), *geo.frame(id(cand.a)),
                                       self.axis, cand.local_a, cand.start_a, cand.start_b, rot_b, org_b,
                                       cand.local_b, prox.point_a, float(prox.gap), n, cand.tangents, mult[c],
                                       c, rolls == 2, rho_a, t, data.values, data.rows, r, a)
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
                if body.kind == BodyKind.SOLID:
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
                            moved = np.zeros((3, a.shape[1]))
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
            if is_corner_of_a(cand.side):  # a's corner on b's face (_corners): b's face is the one it slides on
                self._rolling(self._swapped(cand), sb, gb, sa, ga, prox.swapped(), -force_b, states,
                              (cols_b, jb), (cols_a, ja), a)
            elif cand.a.kind == BodyKind.SOLID and isinstance(sb, Box) and _smooth_at(sa, ga, prox.point_a):
                # a smooth solid rolling on a solid's face (an object on the palm): the point
                # slides on b's face
                self._rolling(self._swapped(cand), sb, gb, sa, ga, prox.swapped(), -force_b, states,
                              (cols_b, jb), (cols_a, ja), a, flat_solid=True)
            else:
                self._rolling(cand, sa, ga, sb, gb, prox, force_b, states, (cols_a, ja), (cols_b, jb), a)
            contact_record(c, prox.gap, slip, n, cand.tangents, ja, _start(cols_a), jb, _start(cols_b), mja,
                           _start(mcols_a), mjb, _start(mcols_b), data.values, data.rows)
        # fingers: their own forces with the contact forces as dead point loads
        for f, chain in enumerate(self.chains):
            s = slice(self.q_start[f], self.q_start[f + 1])
            rf, af = _finger_forces(chain, qs[f], tension[f], self.gravity, loads[f], o.solver.backend)
            r[s] += rf
            a[s, s] += af
            if step.position:  # d r_f / d T = -dl_f/dq; the travel row: sum of l_rest - l(q)
                unit = _finger_forces(chain, qs[f], 1.0, np.zeros(3), [], o.solver.backend)[0] - \
                    _finger_forces(chain, qs[f], 0.0, np.zeros(3), [], o.solver.backend)[0]
                a[s, ti] += unit
                a[ti, s] += unit
                r[ti] += self.rest_lengths[f] - tendon_length(states[f])
        if step.position:
            r[ti] -= step.travel_at(lam)
        # free solids: weight and external load at the centre of mass
        for k, i in enumerate(self.free):
            s = self.solids[i]
            cols = slice(self.n_q + 4 * k, self.n_q + 4 * k + 4)
            if isinstance(s.shape, _SMOOTH):
                # the tangent only (not the residual): a smooth solid's turn is neutral where
                # every contact on it slips along the turn (any spin holds the same forces:
                # a cylinder pulled out between slipping fingers), and the tangent singular
                # there; a stiffness of options.turn_damping times the contacts' rolling stiffness
                # about its centre (sum of lambda_n times its radius) picks no spin in that
                # mode and changes Newton's steps elsewhere by that fraction
                pressed = sum(max(float(mult[c, 0]), 0.0) for c, cand in enumerate(self.candidates)
                              if i in (cand.a.solid, cand.b.solid))
                a[cols.start + 3, cols.start + 3] -= o.turn_damping * pressed * bounding_radius(s.shape)
            g = poses[i]
            com = g[:3, :3] @ s.center_of_mass + g[:3, 3]
            load = s.mass * self.gravity + external[i]
            arm = com - g[:3, 3]
            if step.pull is not None and step.pull.solid == i:
                # displacement control: the pull's force x[pi] along d at the centre of mass
                # (its generalized direction e = [d; axis . (arm x d)]), and the row that
                # moves the centre of mass along d by the step's displacement
                pi, d = self.pull_index(step), step.pull.direction
                load = load + x[pi] * d
                start = self.start_poses[i]
                moved = com - (start[:3, :3] @ s.center_of_mass + start[:3, 3])
                e = np.concatenate([d, [self.axis @ _cross(arm, d)]])
                a[cols, pi] += e
                a[pi, cols] += e
                r[pi] = d @ moved - lam * step.pull.displacement
            r[cols.start:cols.start + 3] += load
            r[cols.start + 3] += self.axis @ _cross(arm, load)
            r[cols.start + 3] += moments[i]
            a[cols.start + 3, cols.start + 3] += self.axis @ _cross(_cross(self.axis, arm), load)

    def _swapped(self, cand: Candidate) -> Candidate:
        """The candidate with its bodies a and b swapped (made once per candidate: a
        dataclass copy per evaluation costs more than the rows it serves)."""
        known = self._swaps.get(id(cand))
        if known is None or known[0] is not cand:
            if len(self._swaps) > 256:  # those of past steps
                self._swaps.clear()
            known = self._swaps[id(cand)] = (cand, replace(cand, a=cand.b, b=cand.a))
        return known[1]

    def _angular_jacobian(self, body: Body, states) -> tuple[slice, Array]:
        """Columns of ``x`` and the (3, k) Jacobian of the body's angular velocity."""
        if body.kind == BodyKind.SOLID:
            if body.solid not in self.free:
                return _NO_COLUMNS, _NO_JACOBIAN
            k = self.free.index(body.solid)
            j = np.zeros((3, 4))
            j[:, 3] = self.axis
            return slice(self.n_q + 4 * k, self.n_q + 4 * k + 4), j
        f = body.finger
        jac = _jacobian(states[f], body.element)[:3]
        return slice(self.q_start[f], self.q_start[f + 1]), jac

    def _rolling(self, cand, sa, ga, sb, gb, prox, force_b, states, jac_a, jac_b, a, flat_solid: bool = False) -> None:
        """The contact point slides on a flat face of body a as a rolls on a curved b
        (radius rho along the face's tangent t): ``ds = t.(v_b - v_a) + rho (n x t).(w_b - w_a)``
        (the rolling kinematics of a flat face on a curved surface). The forces then act
        at a moving point: their moments change by ``ds (t x F)``, on both bodies. A face of a
        solid (a box: the palm) is a's only with ``flat_solid``."""
        if not isinstance(sa, Box) or (cand.a.kind == BodyKind.SOLID and not flat_solid):
            return
        if _finger_boxes(cand.a, sa, cand.b, sb) and np.abs(ga[:3, :3].T @ prox.normal).max() < 1.0 - 1e-12:
            # two finger boxes along a normal that is not a's face's (_support_contact): b's face's
            # (a's corner on it) slides on and turns with b, seen from b; else a corner's or an
            # edge's, kept over the step (or the distance's of two apart: no force at a solution)
            if np.abs(gb[:3, :3].T @ prox.normal).max() > 1.0 - 1e-12:
                self._rolling(self._swapped(cand), sb, gb, sa, ga, prox.swapped(), -force_b, states, jac_b, jac_a, a)
            return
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
                rel = np.zeros((3, a.shape[1]))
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
        if cand.side == Feature.CLOSEST or not isinstance(sa, Box) or not isinstance(sb, Box) or cand.a.kind == BodyKind.SOLID:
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

    def scale(self, load: StepLoad) -> Array:
        """Residual scales of a step under ``load``: joint rows as the finger solver; object rows
        per N (1e-6 m/N), contact rows to m (``1/rho``: the tolerance is then a gap or a slip in m)."""
        parts = [_finger_scale(c) for c in self.chains]
        parts.append(np.full(self.n_u, 1e-6))
        parts.append(np.full(3 * len(self.candidates), 1.0 / self.options.rho))
        if load.position:
            parts.append([1.0])  # the travel, m
        if load.pull is not None:
            parts.append([1.0])  # the pull's displacement, m
        return np.concatenate(parts)

_FINGER_DATA = weakref.WeakKeyDictionary()  # chain -> (kscale, its _compiled_data): the data that stays the same
_FINGER_SCALES = weakref.WeakKeyDictionary()  # chain -> its joint rows' residual scales (read-only)


def _finger_scale(chain: Chain) -> Array:
    """The residual scales (n,) of a finger's joint rows, as the finger solver's
    (``statics._scale`` at unit stiffness scale), made once per chain."""
    known = _FINGER_SCALES.get(chain)
    if known is None:
        known = _FINGER_SCALES[chain] = residual_scale(chain, np.ones(chain.dof))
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
        evaluate = statics_member
        known = _FINGER_DATA.get(chain)
        if known is None:  # the chain's own arrays of the data (a frozen chain's), once per chain
            kscale = np.ones((1, chain.dof))
            known = _FINGER_DATA[chain] = (kscale, compiled_data(
                chain, tension, gravity, kscale, elems, points, forces, np.zeros((1, count, 3)),
                np.zeros(count, dtype=np.bool_)))
        kscale, chain_data = known
        data = (chain_data[0], tension, gravity, kscale, elems, points, forces, np.zeros((1, count, 3)),
                np.zeros(count, dtype=np.bool_)) + chain_data[9:]
    else:
        kscale = np.ones((1, chain.dof))
        flat = [Wrench(Frame(e), force[None], np.zeros((1, 3)), point, False) for e, point, force in loads]
        evaluate, data = evaluator(chain, backend, tension, gravity, flat, kscale)
    r, a = np.zeros(chain.dof), np.zeros((chain.dof, chain.dof))
    evaluate(data, 0, np.ascontiguousarray(q), 1.0, r, a)
    return r, a


