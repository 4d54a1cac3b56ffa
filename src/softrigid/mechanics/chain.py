"""A finger compiled into arrays: the constant data of its kinematics and statics.

A :class:`Chain` is to a :class:`~softrigid.model.Finger` what Pinocchio's ``Model``
is to a URDF: everything the solvers need, computed once. It is a sequence of
*elements*, each a constant-strain rod piece or a revolute joint, with fixed
transforms between them:

    base -> element 0 -> F_0 -> element 1 -> F_1 -> ... -> element E-1 -> F_{E-1}

Element ``e`` has strain ``xi_e = B_e q_e + xibar_e`` and pose
``exp(l_e hat(xi_e))`` from its base to its tip. A revolute joint is the element
``l = 1``, ``B = e_kz``, ``xibar = 0``: ``exp`` is then a rotation by ``q`` about z.
``F_e`` is the identity between pieces of one joint, and the link (a translation
by its length along x) after the last piece of a module.

A *frame* is attached to the tip of an element with a constant offset:
``pose = P_e exp(l_e hat(xi_e)) offset``; element ``-1`` is the finger base.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple, Optional

import numpy as np

from ..errors import DesignError
from ..model import Finger, RevoluteJoint, SoftJoint
from ..model.solids import joint_pieces

LAW_LINEAR = 0
"""``dof_law`` of a variable with the linear law ``K (q - q*)`` (eq. 25)."""
LAW_NEO_HOOKEAN = 1
"""``dof_law`` of a stretch with the Neo-Hookean law ``K q* (lam - lam^-2) / 3``, ``lam = q / q*``."""


def _padded(rows: list[np.ndarray]) -> np.ndarray:
    """Stack (n_e, 6) arrays into (E, max n_e, 6), zero-padded."""
    out = np.zeros((len(rows), max(r.shape[0] for r in rows), 6))
    for e, r in enumerate(rows):
        out[e, : r.shape[0]] = r
    return out


def translation(x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    g = np.eye(4)
    g[:3, 3] = (x, y, z)
    return g


@dataclass(frozen=True)
class Frame:
    """A frame on the chain: ``pose = tip(element) @ offset`` (``element = -1``: base)."""

    element: int
    offset: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = ""


@dataclass(frozen=True, eq=False)
class Chain:
    """Compiled, constant data of one finger. Build it with :meth:`from_finger`.

    Array attributes (``E`` elements, ``n`` joint variables):

    * ``base`` (4, 4): finger base pose in the palm frame.
    * ``lengths`` (E,): element lengths (m; 1 for revolute joints).
    * ``bases`` list of (6, n_e): strain bases ``B_e``; ``rest_twists`` (E, 6): ``xibar_e``.
    * ``dof_slices``: slice of the element variables for each element; ``dof_element``
      (m,): element of each element variable.
    * ``after`` (E, 4, 4): fixed transform ``F_e`` from element tip to next element base.
    * ``reduction`` (m, n) or ``None``: element variables ``= reduction @ q`` for
      polynomial-strain joints (their generalized coordinates are Legendre coefficients,
      evaluated at the sub-interval midpoints); ``None`` when they are the same (PCS).
    * ``stiffness`` (n, n): ``K`` (eq. 25, exact strain energy of the polynomial fields);
      ``rest_q`` (n,): ``q*``; ``dof_length``, ``dof_angular`` (n,): the length over
      which each variable acts and whether it is a curvature (solver scaling).
    * ``stiffness_groups`` (n,): index of the module each dof belongs to (for scaling K
      by a per-joint modulus in design searches).
    * ``mass_per_length`` (E,): rho A of rod pieces (0 for revolute joints).
    * ``hole_friction`` (H,): the capstan coefficient ``mu`` of each tendon hole (its
      channel runs along the local x of the hole's frame); all 0 without friction.
    * ``dof_law`` (m,): the elastic law of each element variable, :data:`LAW_LINEAR` or
      :data:`LAW_NEO_HOOKEAN` (the stretch ``px`` of a joint with ``axial_law =
      "neo-hookean"``; only in constant-strain joints, whose element variables are the
      generalized coordinates).
    """

    finger: Finger
    base: np.ndarray
    lengths: np.ndarray
    bases: tuple[np.ndarray, ...]
    rest_twists: np.ndarray
    dof_slices: tuple[slice, ...]
    dof_element: np.ndarray
    after: np.ndarray
    stiffness: np.ndarray
    rest_q: np.ndarray
    element_rest_q: np.ndarray
    reduction: Optional[np.ndarray]
    dof_length: np.ndarray
    dof_angular: np.ndarray
    stiffness_groups: np.ndarray
    mass_per_length: np.ndarray
    element_module: np.ndarray
    is_revolute: np.ndarray
    # frames
    link_frames: tuple[Frame, ...]
    link_distal_frames: tuple[Frame, ...]
    tip_frame: Frame
    # masses: (frame, mass) of links with their centre of mass in the frame's offset
    link_masses: np.ndarray
    link_com_frames: tuple[Frame, ...]
    # tendon
    tendon_points: tuple[tuple[Frame, np.ndarray], ...]
    tendon_straight_segments: tuple[tuple[int, int], ...]
    tendon_segment_modules: tuple[int, ...]
    tendon_pulley_dofs: np.ndarray
    tendon_pulley_arms: np.ndarray
    lower_mask: np.ndarray
    padded_bases: np.ndarray
    # the same data as flat arrays (the layout every backend reads; see ChainLayout)
    modes: np.ndarray
    n_modes: np.ndarray
    dof_start: np.ndarray
    com_element: np.ndarray
    com_point: np.ndarray
    hole_element: np.ndarray
    hole_point: np.ndarray
    run_start: np.ndarray
    run_end: np.ndarray
    hole_friction: np.ndarray
    dof_law: np.ndarray

    @cached_property
    def layout(self) -> "ChainLayout":
        """The chain's flat arrays as one typed tuple, as the compiled backend reads them."""
        return ChainLayout(**{name: getattr(self, name) for name in ChainLayout._fields})

    @property
    def n_elements(self) -> int:
        return len(self.lengths)

    @property
    def dof(self) -> int:
        """Number of generalized coordinates ``q``."""
        return len(self.rest_q)

    @property
    def n_element_dof(self) -> int:
        """Number of element strain variables (``reduction @ q``; equal to ``dof`` without reduction)."""
        return len(self.dof_element)

    def to_elements(self, q: np.ndarray) -> np.ndarray:
        """Element strain variables (..., m) of generalized coordinates (..., n)."""
        return q if self.reduction is None else q @ self.reduction.T

    @property
    def n_modules(self) -> int:
        return len(self.finger.modules)

    @classmethod
    def from_finger(cls, finger: Finger) -> "Chain":
        """Compile a finger: one small builder per concern (elements, stiffness, frames and
        masses, tendon route), each returning the arrays it owns."""
        elements = _build_elements(finger)
        elements = dict(elements)
        stiffness = _build_stiffness(elements.pop("_stiffness_diagonal"))
        return cls(finger=finger, base=finger.base_pose, **elements, **stiffness,
                   **_build_frames(finger, elements), **_build_tendon(finger, elements))

    def joint_elements(self, module: int) -> np.ndarray:
        return np.flatnonzero(self.element_module == module)

    def stiffness_scale(self, joint_values: Optional[np.ndarray]) -> np.ndarray:
        """Row scale of ``K`` (..., n) for per-module ``joint_values`` (see :meth:`stiffness_for`)."""
        if joint_values is None:
            return np.ones(self.dof)
        values = np.asarray(joint_values, dtype=float)
        if values.shape[-1:] != (self.n_modules,):
            raise DesignError("joint_stiffness", f"needs {self.n_modules} values per design, got shape {values.shape}")
        if np.any(values <= 0) or not np.all(np.isfinite(values)):
            raise DesignError("joint_stiffness", "moduli and spring rates must be finite and positive")
        return (values / self.nominal_joint_values)[..., self.stiffness_groups]

    def stiffness_for(self, joint_values: Optional[np.ndarray]) -> np.ndarray:
        """``K`` with each module's joint stiffness scaled by ``joint_values / nominal``.

        ``joint_values`` (..., n_modules): Young's moduli (Pa) of soft joints or spring
        rates (N*m/rad) of revolute ones; ``None`` gives the nominal ``K`` (n, n).
        With a fixed Poisson ratio every entry of a soft joint's block scales with E.
        """
        if joint_values is None:
            return self.stiffness
        values = np.asarray(joint_values, dtype=float)
        if values.shape[-1] != self.n_modules:
            raise DesignError("joint_stiffness", f"needs {self.n_modules} values per design, got shape {values.shape}")
        if np.any(values <= 0) or not np.all(np.isfinite(values)):
            raise DesignError("joint_stiffness", "moduli and spring rates must be finite and positive")
        scale = values / self.nominal_joint_values
        s = scale[..., self.stiffness_groups]
        return self.stiffness * s[..., :, None]

    @property
    def nominal_joint_values(self) -> np.ndarray:
        """(n_modules,) each joint's nominal value: Young's modulus (Pa) or spring rate (N*m/rad)."""
        return np.asarray([module.joint.nominal_value for module in self.finger.modules], dtype=float)


class ChainLayout(NamedTuple):
    """The chain's flat arrays, by the names of :class:`Chain`'s attributes (no copy).

    ``E`` elements, ``m`` element variables, ``C`` link masses, ``H`` tendon holes, ``S``
    straight tendon runs, ``Pu`` pulley (revolute) dofs.
    """

    base: np.ndarray  # (4, 4)
    lengths: np.ndarray  # (E,)
    modes: np.ndarray  # (E, 6) int: free strain-mode indices, -1 padded
    n_modes: np.ndarray  # (E,) int
    dof_start: np.ndarray  # (E,) int: first element variable of each element
    rest_twists: np.ndarray  # (E, 6)
    after: np.ndarray  # (E, 4, 4)
    mass_per_length: np.ndarray  # (E,)
    dof_element: np.ndarray  # (m,) int
    com_element: np.ndarray  # (C,) int
    com_point: np.ndarray  # (C, 3) in the element-tip frame
    link_masses: np.ndarray  # (C,)
    hole_element: np.ndarray  # (H,) int, -1: on the finger base
    hole_point: np.ndarray  # (H, 3) in the element-tip (or base) frame
    run_start: np.ndarray  # (S,) int: hole index at each straight run's start
    run_end: np.ndarray  # (S,) int: and at its end
    tendon_pulley_dofs: np.ndarray  # (Pu,) int
    tendon_pulley_arms: np.ndarray  # (Pu,)
    hole_friction: np.ndarray  # (H,): capstan coefficient of each hole (all 0: no friction)
    dof_law: np.ndarray  # (m,) int: each element variable's law, LAW_LINEAR or LAW_NEO_HOOKEAN (a stretch)


@dataclass(frozen=True)
class _Piece:
    """One element as a joint type builds it: its length, basis, fixed strain, the stiffness
    of its variables and their rest values (or ``None`` where a reduction owns them)."""

    length: float
    basis: np.ndarray  # (6, n_e)
    fixed: np.ndarray  # (6,)
    element_rest: np.ndarray  # (n_e,)
    mass_per_length: float
    module: int
    revolute: bool


def _soft_elements(joint: SoftJoint, m: int):
    """Pieces of a soft joint and its generalized coordinates: ``(pieces, reduction block,
    stiffness diagonal, rest values, dof lengths, dof angular)``."""
    modes = joint.mode_indices
    basis = np.zeros((6, len(modes)))
    basis[list(modes), range(len(modes))] = 1.0
    rest = np.asarray(joint.rest_strain)
    fixed = rest.copy()
    fixed[list(modes)] = 0.0
    sigma = np.diag(joint.section_stiffness())[list(modes)]
    polynomial = joint.strain_model == "polynomial"
    count = joint_pieces(joint)  # the one rule of model.solids (a piece is a body of contact)
    piece = joint.length / count
    pieces = [_Piece(piece, basis, fixed, rest[list(modes)], joint.mass_per_length, m, False) for _ in range(count)]
    diag, rest_q, dof_length, angular = [], [], [], []
    if polynomial:
        # generalized variables: Legendre coefficients, mode by mode; each sub-interval
        # carries the mean of the field over it (exact integrals of the basis), so that a
        # constant or pure-moment field is reproduced exactly
        u = np.linspace(-1.0, 1.0, count + 1)  # sub-interval ends, u = 2X/L - 1
        orders = list(joint.mode_orders.values())
        block = np.zeros((count * len(modes), sum(o + 1 for o in orders)))
        col = 0
        for i, order in enumerate(orders):
            for k in range(order + 1):
                antiderivative = np.polynomial.legendre.Legendre.basis(k).integ()
                block[i::len(modes), col] = np.diff(antiderivative(u)) / np.diff(u)
                diag.append(sigma[i] * joint.length / (2 * k + 1))
                rest_q.append(rest[modes[i]] if k == 0 else 0.0)
                dof_length.append(joint.length)
                angular.append(modes[i] < 3)
                col += 1
        return pieces, block, diag, rest_q, dof_length, angular
    for _ in range(count):
        for i, mode in enumerate(modes):
            diag.append(piece * sigma[i])
            rest_q.append(rest[mode])
            dof_length.append(piece)
            angular.append(mode < 3)
    return pieces, None, diag, rest_q, dof_length, angular


def _revolute_elements(joint: RevoluteJoint, m: int):
    """A revolute joint is one element: ``l = 1``, ``B = e_kz``, no fixed strain."""
    basis = np.zeros((6, 1))
    basis[2, 0] = 1.0
    piece = _Piece(1.0, basis, np.zeros(6), np.array([joint.rest_angle]), 0.0, m, True)
    return [piece], None, [joint.stiffness], [joint.rest_angle], [1.0], [True]


ELEMENT_BUILDERS = {SoftJoint: _soft_elements, RevoluteJoint: _revolute_elements}
"""One builder per joint type: ``builder(joint, module) -> (pieces, reduction block or None,
stiffness diagonal, rest values, dof lengths, dof angular)`` of its generalized coordinates."""


def _block_diagonal(blocks):
    """scipy's ``block_diag`` of ``blocks``, imported where a finger needs a reduction
    (its import costs about half a second of a command's start: ``softrigid solve`` needs none)."""
    from scipy.linalg import block_diag

    return block_diag(*blocks)


def _build_elements(finger: Finger) -> dict:
    """Elements, their variables, the generalized coordinates and the reduction between them."""
    pieces, red_blocks, diag, rest_q, dof_length, angular, groups = [], [], [], [], [], [], []
    reduced = False
    for m, module in enumerate(finger.modules):
        builder = ELEMENT_BUILDERS.get(type(module.joint))
        if builder is None:  # pragma: no cover - the model layer only makes the registered types
            raise DesignError(f"modules[{m}].joint", f"unknown joint type {type(module.joint).__name__}")
        ps, block, d, r, length, ang = builder(module.joint, m)
        pieces += ps
        reduced |= block is not None
        red_blocks += [block] if block is not None else [np.eye(p.basis.shape[1]) for p in ps]
        diag += d
        rest_q += r
        dof_length += length
        angular += ang
        groups += [m] * len(d)
    if reduced and any(_neo_hookean(finger, m) for m in range(len(finger.modules))):
        raise DesignError("modules", "a Neo-Hookean axial law (a constant-strain joint) cannot share a finger with "
                                     "polynomial-strain joints: use pcs joints throughout, or the linear law")
    sizes = [p.basis.shape[1] for p in pieces]
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    modes = -np.ones((len(pieces), 6), dtype=np.int64)
    for e, p in enumerate(pieces):
        idx = np.flatnonzero(p.basis.any(axis=1))
        modes[e, : len(idx)] = idx
    dof_element = np.repeat(np.arange(len(pieces)), sizes).astype(np.int64)
    bases = tuple(p.basis for p in pieces)
    return dict(
        lengths=np.array([p.length for p in pieces], dtype=float),
        bases=bases,
        rest_twists=np.array([p.fixed for p in pieces], dtype=float),
        dof_slices=tuple(slice(int(s), int(s) + n) for s, n in zip(starts, sizes)),
        dof_element=dof_element,
        element_rest_q=np.concatenate([p.element_rest for p in pieces]).astype(float),
        reduction=_block_diagonal(red_blocks) if reduced else None,
        rest_q=np.asarray(rest_q, dtype=float),
        dof_length=np.asarray(dof_length, dtype=float),
        dof_angular=np.asarray(angular, dtype=bool),
        stiffness_groups=np.asarray(groups, dtype=np.int64),
        mass_per_length=np.array([p.mass_per_length for p in pieces], dtype=float),
        element_module=np.array([p.module for p in pieces], dtype=np.int64),
        is_revolute=np.array([p.revolute for p in pieces], dtype=bool),
        lower_mask=dof_element[None, :] < dof_element[:, None],
        padded_bases=_padded([b.T for b in bases]),
        modes=modes,
        dof_law=np.array([LAW_NEO_HOOKEAN if _neo_hookean(finger, pieces[e].module) and modes[e, a - starts[e]] == 3
                          else LAW_LINEAR for a, e in enumerate(dof_element)], dtype=np.int64),
        n_modes=np.asarray(sizes, dtype=np.int64),
        dof_start=starts,
        _stiffness_diagonal=np.asarray(diag, dtype=float),
    )


def _neo_hookean(finger: Finger, module: int) -> bool:
    joint = finger.modules[module].joint
    return isinstance(joint, SoftJoint) and joint.axial_law == "neo-hookean"


def _build_stiffness(diagonal: np.ndarray) -> dict:
    """``K`` (n, n): diagonal, one entry per generalized variable (eq. 25)."""
    return dict(stiffness=np.diag(diagonal))


def _last_element(elements: dict, module: int) -> int:
    return int(np.flatnonzero(elements["element_module"] == module)[-1])


def _build_frames(finger: Finger, elements: dict) -> dict:
    """Link frames, the fixed transforms after each element, the link masses."""
    after = np.repeat(np.eye(4)[None], len(elements["lengths"]), axis=0)
    link_frames, distal_frames, com_frames, masses = [], [], [], []
    for m, module in enumerate(finger.modules):
        last = _last_element(elements, m)
        link = module.link
        link_frames.append(Frame(last, np.eye(4), f"link{m}"))
        if link is not None:
            after[last] = translation(link.length)
            distal_frames.append(Frame(last, translation(link.length), f"link{m}.distal"))
            com_frames.append(Frame(last, translation(*link.center_of_mass), f"link{m}.com"))
            masses.append(link.mass)
        else:
            distal_frames.append(Frame(last, np.eye(4), f"joint{m}.tip"))
    return dict(
        after=after,
        link_frames=tuple(link_frames),
        link_distal_frames=tuple(distal_frames),
        tip_frame=Frame(distal_frames[-1].element, distal_frames[-1].offset, "tip"),
        link_masses=np.asarray(masses, dtype=float),
        link_com_frames=tuple(com_frames),
        com_element=np.array([f.element for f in com_frames], dtype=np.int64),
        com_point=np.array([f.offset[:3, 3] for f in com_frames], dtype=float).reshape(-1, 3),
    )


def _build_tendon(finger: Finger, elements: dict) -> dict:
    """The tendon route: holes (palm guide, proximal and distal holes of each module up to
    the anchor), the straight runs across soft joints, the pulley terms of revolute joints."""
    offsets, anchor = finger.tendon.offsets, finger.tendon.anchor_module
    points: list[tuple[Frame, np.ndarray]] = [(Frame(-1, np.eye(4), "palm guide"), np.asarray(finger.tendon.guide))]
    runs, run_modules, pulley_dofs, pulley_arms = [], [], [], []
    for m, module in enumerate(finger.modules[: anchor + 1]):
        last = _last_element(elements, m)
        hole = np.array([0.0, offsets[m], 0.0])
        revolute = bool(elements["is_revolute"][last])
        if revolute:
            pulley_dofs.append(int(elements["dof_start"][last]))
            pulley_arms.append(offsets[m])
        else:
            runs.append((len(points) - 1, len(points)))
            run_modules.append(m)
        points.append((Frame(last, np.eye(4), f"link{m}"), hole))
        if module.link is not None:  # the run through the link is rigid: constant length, no force
            points.append((Frame(last, translation(module.link.length), f"link{m}.distal"), hole))
    return dict(
        tendon_points=tuple(points),
        tendon_straight_segments=tuple(runs),
        tendon_segment_modules=tuple(run_modules),
        tendon_pulley_dofs=np.asarray(pulley_dofs, dtype=np.int64),
        tendon_pulley_arms=np.asarray(pulley_arms, dtype=float),
        hole_element=np.array([f.element for f, _ in points], dtype=np.int64),
        hole_point=np.array([f.offset[:3, :3] @ p + f.offset[:3, 3] for f, p in points], dtype=float).reshape(-1, 3),
        run_start=np.array([i for i, _ in runs], dtype=np.int64),
        run_end=np.array([j for _, j in runs], dtype=np.int64),
        hole_friction=np.full(len(points), float(finger.tendon.friction)),
    )
