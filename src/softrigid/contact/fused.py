"""The whole evaluation in one compiled call (:func:`._fused_kernel.evaluate_common`) where
every candidate is of the kinds it takes: the plan of its arrays, made once per step."""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np
from numpy.typing import NDArray

from ..geometry import Box, Proximity, Sphere, bounding_radius
from ..geometry.points import primitive
from ._fused_kernel import FACE_END, ON_FACE, evaluate_common
from ._row_kernels import finger_face_contact, solid_on_face_contact
from .bodies import _NO_PULL, _SMOOTH
from .frames import _jacobian
from .geometry import PosedGeometry
from .load import StepData
from .kinds import BodyKind, Feature, is_line_end
from .records import Candidate

Array = NDArray[np.float64]



class _Plan(NamedTuple):
    """What :func:`._fused_kernel.evaluate_common` takes that stays the same over a step
    (``ContactProblem._common_plan``), in its order."""

    fingers: tuple  # the first unknowns (F + 1,) and the chains' layouts, reductions, stiffnesses, rest q
    solids: tuple  # the start poses' rotations and origins, free indices, plane normal, masses, centres, radii
    start_coms: Array  # (O, 3) the solids' centres of mass at the step's start (palm frame, m)
    candidates: tuple  # the candidates' arrays (kinds first)
    buffers: tuple  # what the call writes besides the rows: the fingers' kinematics, the contacts (C, 10)
    cands: list  # the candidates (C)
    rows: tuple  # each finger's first rows in the kinematics' buffers: elements (F + 1,), variables (F + 1,)


class FusedEvaluation:
    """The one-call evaluation of a :class:`~.problem.ContactProblem` (a part of its class):
    its plan, the call, and the one-call contacts of the evaluation's steps."""

    def _common_plan(self) -> Optional[_Plan]:
        """The arrays of :func:`._fused_kernel.evaluate_common` that stay the same over a step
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
            if is_line_end(cand.side) and cand.face_a is not None and id(a) in self._box_at and a.kind == BodyKind.LINK and \
                    b.kind == BodyKind.SOLID and isinstance(self.solids[b.solid].shape, _SMOOTH):
                rows.append((FACE_END, cand, self.solids[b.solid].shape))
            elif cand.side == Feature.CLOSEST and a.kind == BodyKind.SOLID and a.solid in self.free and b.kind == BodyKind.SOLID and \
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
                       axis, masses, coms, turn)  # turn: options.turn_damping's factor, at each call
        # the candidates: their integers (kind, finger, element, solids a and b, primitive, side)
        # and their floats, a row each
        # (what of a candidate's row stays with its bodies, feature and shape: kept per problem,
        # as the same pairs come back step after step)
        known_rows = self._plan_rows
        if len(known_rows) > 4096:
            known_rows.clear()
        ints = np.full((7, n_c), -1, dtype=np.int64)
        offsets, lengths, halves = np.zeros((n_c, 4, 4)), np.zeros(n_c), np.zeros((n_c, 3))
        prim_dims, prim_radii, prim_lengths = np.zeros((n_c, 3)), np.zeros(n_c), np.zeros(n_c)
        face_points, face_axes = np.zeros((n_c, 3)), np.zeros((n_c, 3))
        for c, (kind, cand, shape) in enumerate(rows):
            key = (kind, id(cand.a), id(cand.b), cand.side, id(shape))
            row = known_rows.get(key)
            if row is None or row[0] is not cand.a or row[1] is not cand.b or row[2] is not shape:
                ints[[0, 3, 4, 6], c] = kind, cand.a.solid, cand.b.solid, cand.side
                ints[5, c], prim_dims[c] = primitive(shape)
                if kind == FACE_END:
                    ints[1:3, c] = cand.a.finger, cand.a.element
                    offsets[c] = self.chains[cand.a.finger].link_frames[cand.a.module].offset
                    lengths[c], halves[c] = cand.a.size[0], cand.a.box.half
                else:
                    prim_radii[c] = shape.radius
                    prim_lengths[c] = 0.0 if isinstance(shape, Sphere) else shape.length
                    halves[c] = self.solids[cand.b.solid].shape.half
                row = known_rows[key] = (cand.a, cand.b, shape, ints[:, c].copy(), offsets[c].copy(), lengths[c],
                                         halves[c].copy(), prim_dims[c].copy(), prim_radii[c], prim_lengths[c])
            else:
                (ints[:, c], offsets[c], lengths[c], halves[c], prim_dims[c], prim_radii[c],
                 prim_lengths[c]) = row[3:]
            if kind == FACE_END:
                face_points[c], face_axes[c] = cand.face_a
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

    def _evaluate_common(self, plan: _Plan, data: StepData, x, lam, r, a) -> int:
        """:func:`._fused_kernel.evaluate_common` of :meth:`_common_plan`'s ``plan`` at ``x`` and
        load factor ``lam`` of the step ``data``: its status (0: ``r``, ``a`` and the records written)."""
        o = self.options
        load = data.load
        solids_data = plan.solids[:6] + (o.turn_damping * plan.solids[6],)
        if load.position:  # the differential: one tension in every tendon, an unknown
            ti = self.tension_index(load)
            tension = np.full(len(self.chains), x[ti])
            position = (ti, self.rest_lengths, load.travel_at(lam))
        else:
            tension = load.tensions_at(lam)
            position = (-1, self.rest_lengths, 0.0)
        external = load.external_at(lam)
        moments = load.moment_at(lam)
        if load.pull is not None:
            pull = load.pull
            pull_solid, pull_dir, pull_disp, pull_index = pull.solid, pull.direction, pull.displacement, \
                self.pull_index(load)
        else:
            pull_solid, pull_dir, pull_disp, pull_index = -1, _NO_PULL, 0.0, 0
        return evaluate_common(x, float(lam), self.n_q, *plan.fingers, np.ascontiguousarray(tension, dtype=float),
                               np.ascontiguousarray(self.gravity, dtype=float), *solids_data,
                               np.ascontiguousarray(external, dtype=float), np.ascontiguousarray(moments, dtype=float),
                               int(pull_solid), np.ascontiguousarray(pull_dir, dtype=float), float(pull_disp),
                               int(pull_index), plan.start_coms, *plan.candidates,
                               data.values, data.rows, int(position[0]), position[1], float(position[2]),
                               *plan.buffers, r, a)

    def _face_end(self, c: int, cand: Candidate, sa: Box, sb, geo: PosedGeometry, states, mult: Array,
                  data: StepData, r: Array, a: Array, loads: list) -> bool:
        """The steps of :meth:`_evaluate` for candidate ``c``, the end of a finger's box's line
        contact on a smooth solid (fixed or free), in one compiled call
        (:func:`._fused_kernel.finger_face_contact`): its contact, kept in ``geo`` for the step's
        detection and result, and its rows in ``r`` and ``a`` and load in ``loads``. Returns
        False where the rows are left to the interpreted steps (a's edge rolling over b, a
        free b's flat end, a's point rolled off its face: then not measured here either)."""
        f, e = cand.a.finger, cand.a.element
        state = states[f]
        free = cand.b.solid in self.free
        kind, dims = primitive(sb)
        out_a, out_b, out_n, load_point, load_force = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        status, gap = finger_face_contact(
            kind, dims, *geo.frame(id(cand.b)), *geo.frame(id(cand.a)), np.array(sa.half), cand.face_a[0], cand.face_a[1],
            float(cand.side), cand.normal, free, self.n_q + self.n_u + 3 * c, int(self.q_start[f]),
            _jacobian(state, e), state.element_tips[e], cand.local_a, cand.start_a, cand.start_b, cand.local_b,
            cand.tangents, mult[c], c, data.values, data.rows,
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

    def _on_face(self, c: int, cand: Candidate, sa, sb: Box, geo: PosedGeometry, mult: Array, data: StepData,
                 r: Array, a: Array) -> bool:
        """The steps of :meth:`_evaluate` for candidate ``c``, a free smooth solid on the face of
        a fixed box (an object on the palm), in one compiled call
        (:func:`._fused_kernel.solid_on_face_contact`): its contact, kept in ``geo``, and its rows.
        Returns False where the rows are left to the interpreted steps (a cylinder's rim on the
        face, the face's edge under the solid; not on the face: then not measured here either)."""
        kind, dims = primitive(sa)
        out_a, out_b, out_n = np.empty(3), np.empty(3), np.empty(3)
        rot_a, org_a = geo.frame(id(cand.a))
        # (the box's read-only half copied: evaluate_common passes writeable ones, one kernel type)
        status, gap = solid_on_face_contact(
            kind, dims, sa.radius, 0.0 if isinstance(sa, Sphere) else sa.length, rot_a, org_a,
            *geo.frame(id(cand.b)), np.array(sb.half), cand.normal, self.n_q + self.n_u + 3 * c,
            self.n_q + 4 * self.free.index(cand.a.solid), self.axis, cand.local_a, cand.start_a, cand.start_b,
            cand.local_b, cand.tangents, mult[c], c, data.values, data.rows, out_a, out_b, out_n, r, a)
        if status == 3:
            return False
        geo.keep(cand, Proximity(float(gap), out_a, out_b, out_n))
        if status == 2:
            raise FloatingPointError("a contact normal turned by more than 60 degrees in one step")
        return status == 0

