"""The bodies of contact: a finger's parts (phalanx boxes, soft-joint pieces) and the solids
(objects, the palm), and their geometry at a state."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from ..geometry import Box, Capsule, Compound, Cylinder, Shape, Sphere
from ..mechanics.chain import Chain
from ..mechanics.kernels import section_pose
from ..mechanics.kinematics import KinematicState
from ..mechanics.statics import SolverOptions
from ..model.solids import joint_section_size, link_box_pose, piece_box
from .kinds import BodyKind

Array = NDArray[np.float64]


MAX_TURN = 0.5  # rad: the largest rotation of a free solid within one step
_NO_COLUMNS, _NO_JACOBIAN = slice(0, 0), np.zeros((3, 0))  # a fixed solid's point or angular velocity Jacobian
_NO_TANGENT = np.zeros(3)
_NO_PULL = np.zeros(3)  # evaluate_common's pull direction where there is no pull
TURN_DAMPING = 1e-2  # the free smooth solids' turn in the tangent (ContactProblem._evaluate)
_SMOOTH = (Sphere, Capsule, Cylinder)  # the shapes with a smooth surface (a cylinder: its side; _smooth_at)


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
            contact solve of :mod:`.friction`.
        exact_first: try the exact inner solve before the semismooth Newton (where the
            last steps needed it: a path along which Newton cycles on the stick/slip kink).
        self_contact: a finger's own parts are bodies of each other (a phalanx touching another
            across a bent joint, a joint piece a phalanx), as the palm and the other fingers are.
        turn_damping: the tangent's damping of a free smooth solid's turn, as a fraction of
            its contacts' rolling stiffness about its centre (the sum of their normal forces
            times its radius): the tangent only, never the residual (see
            ``ContactProblem._evaluate``); 0 for the exact tangent.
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
    self_contact: bool = True
    turn_damping: float = TURN_DAMPING


# ============================================================================ bodies
@dataclass(frozen=True, eq=False)
class Body:
    """A body of a finger (``finger >= 0``), an object (``solid >= 0``) or the palm."""

    label: str  # "link:i", "joint:i", an object's name, "palm"
    finger: int = -1
    module: int = -1
    element: int = -1  # the finger element whose tip frame carries the body
    solid: int = -1
    kind: BodyKind = BodyKind.SOLID  # a phalanx, a soft-joint piece, or a solid (an object, the palm)
    size: Optional[Array] = None  # link box size
    first: bool = False  # the finger's first joint: touches the palm at its root by design
    section: tuple = ()  # a joint piece's (thickness, width) (m, joint_section)
    part: int = -1  # a compound solid's part (its index: each convex part a body of one rigid solid); -1 the whole

    @cached_property
    def box(self) -> Box:
        """A link's box (``size``), made once."""
        return Box(tuple(self.size))


def finger_bodies(chains: Sequence[Chain]) -> list[Body]:
    """The bodies of the fingers ``chains``: every soft-joint piece (one a rod element) and
    every phalanx, the one model of a finger's solids (:mod:`softrigid.model.solids`)."""
    out = []
    for f, chain in enumerate(chains):
        for m, module in enumerate(chain.finger.modules):
            for e in chain.joint_elements(m):
                if not chain.is_revolute[e]:
                    out.append(Body(f"joint:{m}", f, m, int(e), kind=BodyKind.JOINT, first=(m == 0),
                                     section=joint_section(chain, int(e))))
            if module.link is not None:
                link = module.link
                out.append(Body(f"link:{m}", f, m, chain.link_frames[m].element, kind=BodyKind.LINK,
                                 size=np.array([link.length, link.height, link.width])))
    return out


def joint_section(chain: Chain, e: int) -> tuple[float, float]:
    """``(thickness, width)`` (m) of the soft-joint piece of element ``e``:
    :func:`softrigid.model.solids.joint_section_size` of its joint."""
    return joint_section_size(chain.finger.modules[int(chain.element_module[e])].joint)


def body_geometry(body: Body, chain: Optional[Chain], state: Optional[KinematicState], solids) -> tuple:
    """``(shape, pose)`` of a body in the palm frame, and its attachment pose."""
    if body.kind == BodyKind.SOLID:
        s = solids[body.solid]
        return solid_shape(body, s.shape), s.pose
    if body.kind == BodyKind.LINK:
        return body.box, link_box_pose(state.pose(chain.link_frames[body.module]), body.size[0])
    # the piece's section swept along its chord, on its mid-section frame (model.solids)
    e = body.element
    middle = section_pose(state, e, 0.5 * chain.lengths[e])
    size, centre = piece_box(state.element_bases[e], state.element_tips[e], middle, body.section)
    return fast_box(size), centre


def solid_bodies(solids: Sequence[Solid]) -> list[Body]:
    """The bodies of the solids: one a solid, or one a convex part of a compound solid (each
    part a body of the one rigid solid: its own contacts, the solid's unknowns)."""
    out = []
    for i, s in enumerate(solids):
        parts = getattr(s.shape, "parts", None)
        if isinstance(s.shape, Compound) and parts:
            out += [Body(s.name, solid=i, kind=BodyKind.SOLID, part=k) for k in range(len(parts))]
        else:
            out.append(Body(s.name, solid=i, kind=BodyKind.SOLID))
    return out


def solid_shape(body: Body, shape: Shape) -> Shape:
    """The shape of a solid's body: its part of a compound ``shape``, or ``shape`` itself."""
    return shape.parts[body.part] if body.part >= 0 else shape


def fast_box(size: tuple[float, float, float], half: Optional[Array] = None) -> Box:
    """``Box(size)`` without its checks, for sizes known valid (three positive finite
    floats, m): a joint piece's box, made at every state; ``half``: its :attr:`Box.half`
    (3,) if known (``0.5 * size``, read-only)."""
    box = object.__new__(Box)
    object.__setattr__(box, "size", size)
    if half is not None:
        box.__dict__["half"] = half  # the cached property's value
    return box


