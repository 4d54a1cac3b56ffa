"""Lumped (pseudo-rigid-body) version of a gripper: every soft joint becomes a hinge.

A soft joint of length ``L``, Young's modulus ``E`` and section moment ``Iz`` (bending
in the closing plane, local x-y) becomes a :class:`~softrigid.model.RevoluteJoint`
about local z with the spring rate ``k = E Iz / L`` (N*m/rad), the joint's
``bending_stiffness``: the moment that bends a uniform beam by one radian under a
pure end moment. Its rest angle is the rest curvature times the length,
``kz* L`` (0 for a straight joint).

Where the hinge sits (``hinge=``):

* ``"base"`` (default): at the soft joint's base. The joint's length is added to
  the link that follows it (a :class:`~softrigid.model.RigidLink` of length
  ``L_joint + L_link``, the link's centre of mass shifted by ``L_joint``), so the finger
  keeps its length and the module boundaries stay where they are: the hinge of
  module ``i`` is at the same place as the base of soft joint ``i``. This is what
  :func:`lumped_gripper` returns by default and what :func:`export_mjcf` exports.
* ``"mid"``: at the soft joint's mid-length, the usual pseudo-rigid-body placement
  for a short flexure bent by a (near) pure moment: a circular arc of angle
  ``theta`` has its tip within ``O(L theta^2)`` of a hinge at mid-length followed by
  ``L/2``, against ``O(L theta)`` for a hinge at the base. The first half of joint 0
  moves the finger base forward by ``L0/2``; link ``i`` becomes
  ``L_i/2 + L_link,i + L_{i+1}/2`` long (the last one ``L_n/2 + L_link,n``).

Tendon: the offsets stay. A revolute joint is crossed at a constant moment arm
(``tendon length = const - sum r_i q_i``, the pulley model of
:class:`~softrigid.model.RevoluteJoint`), so the hinge's moment per newton is the
offset ``r_i`` of its module; in the soft model the straight cable between the holes
has the same arm at rest and a slightly smaller one when bent.

What the lumped model leaves out: torsion, lateral bending and stretch of the joints
(hinges about local z only), and, unless ``include_joint_mass=True``, the joints' own
weight (``rho A L``). The defaults reproduce the brief of the export issue: each new
link keeps the link's mass.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Optional

import numpy as np

from ..errors import DesignError
from ..model import Finger, Gripper, Joint, Module, RevoluteJoint, RigidLink, SoftJoint
from ..model.assembly import rotation_from_rpy

__all__ = ["HINGE_PLACEMENTS", "lumped_stiffness", "lumped_finger", "lumped_gripper"]

HINGE_PLACEMENTS = ("base", "mid")


def lumped_stiffness(joint: Joint) -> float:
    """Spring rate (N*m/rad) of the hinge that replaces a joint: ``E Iz / L`` for a soft joint
    (``Iz = joint.section.second_moment_z``, m^4, resists bending in the closing plane), the
    spring rate of a revolute one (:attr:`~softrigid.model.SoftJoint.planar_stiffness`).
    """
    return joint.planar_stiffness


class _Piece:
    """A rigid piece of a lumped link: mass (kg), centre of mass (m) and inertia about it (kg*m^2)."""

    def __init__(self, mass: float, com, inertia):
        self.mass = float(mass)
        self.com = np.asarray(com, dtype=float)
        self.inertia = np.asarray(inertia, dtype=float)


def _combine(pieces: list[_Piece], default_com) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, centre of mass and inertia about it of rigid pieces (parallel-axis theorem)."""
    mass = sum(p.mass for p in pieces)
    if mass == 0.0:
        return 0.0, np.asarray(default_com, dtype=float), np.zeros((3, 3))
    com = sum(p.mass * p.com for p in pieces) / mass
    inertia = np.zeros((3, 3))
    for p in pieces:
        d = p.com - com
        inertia += p.inertia + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, 0.5 * (inertia + inertia.T)


def _joint_piece(joint: SoftJoint, start: float, length: float) -> _Piece:
    """A straight stretch ``[start, start + length]`` (m, along x) of a soft joint as a rigid piece.

    A prism of density ``rho`` and section moments ``Iy = int z^2 dA``, ``Iz = int y^2 dA``
    has, about its centroid, ``Ixx = rho l (Iy + Iz)``, ``Iyy = rho (l Iy + A l^3/12)``,
    ``Izz = rho (l Iz + A l^3/12)``.
    """
    rho, s = joint.material.density, joint.section
    axial = s.area * length**3 / 12.0
    inertia = rho * np.diag([length * (s.second_moment_y + s.second_moment_z),
                             length * s.second_moment_y + axial, length * s.second_moment_z + axial])
    return _Piece(rho * s.area * length, (start + length / 2.0, 0.0, 0.0), inertia)


def _hinge(joint: Joint, path: str) -> RevoluteJoint:
    try:
        return joint.as_hinge()
    except DesignError as err:
        raise err.within(path) from None


def _link_size(module: Module, following: Optional[Module], path: str) -> tuple[float, float]:
    """Height (y) and width (z) of the lumped link of a module (m).

    The module's link gives them; without one, the section of the joint the lumped link
    is made of (this module's, or the next one's first half with ``hinge="mid"``).
    """
    if module.link is not None:
        return module.link.height, module.link.width
    for m in (module, following):
        size = m.joint.outer_size if m is not None else None
        if size is not None:
            return size
    raise DesignError(f"{path}.link", "is missing and the joint has no outer size (a custom section or a revolute "
                                      "joint): the lumped module needs a link to carry its geometry")


def lumped_finger(finger: Finger, hinge: str = "base", include_joint_mass: bool = False) -> Finger:
    """The finger with every soft joint replaced by a hinge (see the module docstring).

    Args:
        finger: any finger; its revolute joints are kept as they are.
        hinge: ``"base"`` (hinge at the soft joint's base) or ``"mid"`` (at mid-joint).
        include_joint_mass: add each soft joint's weight ``rho A L`` (as a rigid prism)
            to the lumped link(s) it is carried by; ``False`` keeps each link's own mass.

    Returns:
        a finger of :class:`RevoluteJoint` modules, each with a :class:`RigidLink`
        (lengths in m, masses in kg), the same tendon offsets, guide and anchor, and
        the same base pose (``"base"``) or the base moved ``L0/2`` along local x
        (``"mid"``).

    Raises:
        DesignError: naming the field, for a joint that cannot be lumped (no ``kz``
        mode, a rest strain other than ``kz``/``px``), a link-less module without an
        outer size, or a zero tendon offset at a lumped hinge (no moment arm).
    """
    if hinge not in HINGE_PLACEMENTS:
        raise DesignError("hinge", f"unknown hinge placement {hinge!r}; use one of {', '.join(HINGE_PLACEMENTS)}")
    mods = finger.modules
    n = len(mods)
    joint_len = [m.joint.rest_length for m in mods]  # 0 for a revolute joint
    # where module i's hinge sits, measured from the base of module i's joint
    split = [(0.5 if hinge == "mid" else 0.0) * length for length in joint_len]
    modules = []
    for i, module in enumerate(mods):
        path = f"modules[{i}]"
        joint = module.joint
        new_joint = _hinge(joint, f"{path}.joint")
        before = joint_len[i] - split[i]  # rest of joint i after the hinge
        link_len = module.link.length if module.link is not None else 0.0
        after = split[i + 1] if i + 1 < n else 0.0  # first part of the next joint, carried by this link
        length = before + link_len + after
        pieces = []
        if module.link is not None:
            link = module.link
            pieces.append(_Piece(link.mass, np.asarray(link.center_of_mass) + (before, 0.0, 0.0), link.inertia))
        if include_joint_mass:
            if before > 0.0:  # the part of a soft joint after its hinge
                pieces.append(_joint_piece(joint, 0.0, before))
            if after > 0.0:
                pieces.append(_joint_piece(mods[i + 1].joint, before + link_len, after))
        if length <= 0.0:  # a revolute joint without a link, and no joint to carry: nothing to add
            modules.append(Module(new_joint, None))
            continue
        height, width = _link_size(module, mods[i + 1] if after > 0.0 else None, path)
        mass, com, inertia = _combine(pieces, (length / 2.0, 0.0, 0.0))
        name = module.link.name if module.link is not None else (joint.name or f"lumped{i}")
        new_link = RigidLink(length, mass, tuple(com), tuple(map(tuple, inertia)), height, width, name)
        modules.append(Module(new_joint, new_link))
    base_position = np.asarray(finger.base_position)
    if split[0] > 0.0:
        base_position = base_position + rotation_from_rpy(finger.base_rpy) @ np.array([split[0], 0.0, 0.0])
    try:
        return Finger(finger.name, tuple(modules), finger.tendon, tuple(base_position), finger.base_rpy)
    except DesignError as err:
        if err.field.startswith("tendon_offset[") and "moment arm" in err.reason:
            raise DesignError(err.field, "is 0 at a soft joint: its lumped hinge would have no moment arm "
                                         "(a pulley of radius 0); give the joint a non-zero tendon offset") from None
        raise


def lumped_gripper(gripper: Gripper, hinge: str = "base", include_joint_mass: bool = False) -> Gripper:
    """The gripper with every finger lumped by :func:`lumped_finger` (same gravity and actuation).

    Errors name the finger: ``fingers[0].modules[1].joint.strain_modes: ...``.
    """
    fingers = []
    for f, finger in enumerate(gripper.fingers):
        try:
            fingers.append(lumped_finger(finger, hinge, include_joint_mass))
        except DesignError as err:
            raise (err if err.field == "hinge" else err.within(f"fingers[{f}]")) from None
    return replace(gripper, fingers=tuple(fingers))
