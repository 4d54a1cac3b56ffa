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
from typing import Optional

import numpy as np

from ..errors import DesignError
from ..model import Finger, RevoluteJoint, SoftJoint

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

    @cached_property
    def kernel_data(self):
        """The arrays of the compiled kernel (:mod:`softrigid._compiled`), built once."""
        from .compiled import kernel_data

        return kernel_data(self)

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
        lengths, bases, rests, slices, after, blocks, rest_q = [], [], [], [], [], [], []
        element_rest, red_blocks, dof_length, dof_angular = [], [], [], []
        reduced = False
        groups, mass_per_length, element_module, is_rev = [], [], [], []
        link_frames, distal_frames, com_frames, link_masses = [], [], [], []
        tendon_points: list[tuple[Frame, np.ndarray]] = []
        straight: list[tuple[int, int]] = []
        straight_modules: list[int] = []
        pulley_dofs, pulley_arms = [], []
        offsets = finger.tendon.offsets
        anchor = finger.tendon.anchor_module
        tendon_points.append((Frame(-1, np.eye(4), "palm guide"), np.asarray(finger.tendon.guide)))
        dof = 0
        for m, module in enumerate(finger.modules):
            joint = module.joint
            if isinstance(joint, SoftJoint):
                modes = joint.mode_indices
                basis = np.zeros((6, len(modes)))
                basis[list(modes), range(len(modes))] = 1.0
                rest = np.asarray(joint.rest_strain)
                fixed = rest.copy()
                fixed[list(modes)] = 0.0
                sigma = np.diag(joint.section_stiffness())[list(modes)]
                polynomial = joint.strain_model == "polynomial"
                count = joint.substeps if polynomial else joint.pieces
                piece = joint.length / count
                for _ in range(count):
                    lengths.append(piece)
                    bases.append(basis)
                    rests.append(fixed)
                    slices.append(slice(dof, dof + len(modes)))
                    dof += len(modes)
                    element_rest.append(rest[list(modes)])
                    mass_per_length.append(joint.mass_per_length)
                    element_module.append(m)
                    is_rev.append(False)
                    after.append(np.eye(4))
                if polynomial:
                    # generalized variables: Legendre coefficients, mode by mode; each
                    # sub-interval carries the mean of the field over it (exact integrals of
                    # the basis), so that a constant or pure-moment field is reproduced exactly
                    u = np.linspace(-1.0, 1.0, count + 1)  # sub-interval ends, u = 2X/L - 1
                    orders = list(joint.mode_orders.values())
                    block = np.zeros((count * len(modes), sum(o + 1 for o in orders)))
                    col = 0
                    for i, order in enumerate(orders):
                        for k in range(order + 1):
                            antiderivative = np.polynomial.legendre.Legendre.basis(k).integ()
                            values = np.diff(antiderivative(u)) / np.diff(u)
                            block[i::len(modes), col] = values
                            blocks.append(np.array([[sigma[i] * joint.length / (2 * k + 1)]]))
                            rest_q.append(np.array([rest[modes[i]] if k == 0 else 0.0]))
                            groups.append(m)
                            dof_length.append(joint.length)
                            dof_angular.append(modes[i] < 3)
                            col += 1
                    red_blocks.append(block)
                    reduced = True
                else:
                    for _ in range(count):
                        red_blocks.append(np.eye(len(modes)))
                        for i, mode in enumerate(modes):
                            blocks.append(np.array([[piece * sigma[i]]]))
                            rest_q.append(np.array([rest[mode]]))
                            groups.append(m)
                            dof_length.append(piece)
                            dof_angular.append(mode < 3)
            elif isinstance(joint, RevoluteJoint):
                basis = np.zeros((6, 1))
                basis[2, 0] = 1.0
                lengths.append(1.0)
                bases.append(basis)
                rests.append(np.zeros(6))
                slices.append(slice(dof, dof + 1))
                if m <= anchor:
                    pulley_dofs.append(dof)
                    pulley_arms.append(offsets[m])
                dof += 1
                blocks.append(np.array([[joint.stiffness]]))
                rest_q.append(np.array([joint.rest_angle]))
                element_rest.append(np.array([joint.rest_angle]))
                red_blocks.append(np.eye(1))
                groups.append(m)
                dof_length.append(1.0)
                dof_angular.append(True)
                mass_per_length.append(0.0)
                element_module.append(m)
                is_rev.append(True)
                after.append(np.eye(4))
            else:  # pragma: no cover - the model layer only makes these two
                raise DesignError(f"modules[{m}].joint", f"unknown joint type {type(joint).__name__}")
            last = len(lengths) - 1
            link = module.link
            link_frames.append(Frame(last, np.eye(4), f"link{m}"))
            if link is not None:
                after[last] = translation(link.length)
                distal = Frame(last, translation(link.length), f"link{m}.distal")
                com_frames.append(Frame(last, translation(*link.center_of_mass), f"link{m}.com"))
                link_masses.append(link.mass)
            else:
                distal = Frame(last, np.eye(4), f"joint{m}.tip")
            distal_frames.append(distal)
            if m <= anchor:
                hole = np.array([0.0, offsets[m], 0.0])
                proximal_index = len(tendon_points)
                tendon_points.append((link_frames[-1], hole))
                if not isinstance(joint, RevoluteJoint):
                    straight.append((proximal_index - 1, proximal_index))
                    straight_modules.append(m)
                if link is not None:
                    tendon_points.append((distal, hole))
                    # the segment through the link is rigid: constant length, no force
        dof_element = np.concatenate([[e] * (s.stop - s.start) for e, s in enumerate(slices)]).astype(int)
        from scipy.linalg import block_diag

        stiffness = block_diag(*blocks)  # diagonal: one entry per generalized variable
        reduction = block_diag(*red_blocks) if reduced else None
        return cls(
            finger=finger,
            base=finger.base_pose,
            lengths=np.asarray(lengths),
            bases=tuple(bases),
            rest_twists=np.asarray(rests),
            dof_slices=tuple(slices),
            dof_element=dof_element,
            after=np.asarray(after),
            stiffness=stiffness,
            rest_q=np.concatenate(rest_q),
            element_rest_q=np.concatenate(element_rest),
            reduction=reduction,
            dof_length=np.asarray(dof_length, dtype=float),
            dof_angular=np.asarray(dof_angular, dtype=bool),
            stiffness_groups=np.asarray(groups, dtype=int),
            mass_per_length=np.asarray(mass_per_length),
            element_module=np.asarray(element_module, dtype=int),
            is_revolute=np.asarray(is_rev, dtype=bool),
            link_frames=tuple(link_frames),
            link_distal_frames=tuple(distal_frames),
            tip_frame=Frame(distal_frames[-1].element, distal_frames[-1].offset, "tip"),
            link_masses=np.asarray(link_masses),
            link_com_frames=tuple(com_frames),
            tendon_points=tuple(tendon_points),
            tendon_straight_segments=tuple(straight),
            tendon_segment_modules=tuple(straight_modules),
            tendon_pulley_dofs=np.asarray(pulley_dofs, dtype=int),
            tendon_pulley_arms=np.asarray(pulley_arms, dtype=float),
            lower_mask=dof_element[None, :] < dof_element[:, None],
            padded_bases=_padded([b.T for b in bases]),
        )

    def joint_elements(self, module: int) -> np.ndarray:
        return np.flatnonzero(self.element_module == module)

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
        out = []
        for module in self.finger.modules:
            j = module.joint
            out.append(j.material.youngs_modulus if isinstance(j, SoftJoint) else j.stiffness)
        return np.asarray(out)
