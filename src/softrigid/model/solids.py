"""The one model of a finger's solids: what the start check, contact, the figures, the viewer
and the export take a finger's parts to be.

* A phalanx (:class:`~.parts.RigidLink`) is the box ``length x height x width`` from its
  proximal end along its link frame's x (centred on the frame's y and z).
* A soft joint is cut into the pieces its rod is solved in (:func:`joint_pieces`: the
  ``pieces`` constant-strain pieces, or the ``substeps`` sub-intervals of a polynomial
  strain), and each piece is a box (:func:`piece_box`): its section's size
  (:func:`joint_section_size`) swept along the piece's chord, from the centre of its base
  section to the centre of its tip section, on the piece's mid-section frame (centred on the
  chord's midpoint). The arc's sag within a piece, ``l^2 kappa / 8``, is left out.
* A joint's section size is its outer size (:attr:`~.parts.SoftJoint.outer_size`:
  ``thickness x width`` of a rectangle, the bounding square ``d x d`` of a circle: exact along
  the section's axes, its corners beyond the circle by ``(sqrt(2) - 1) d / 2``) or, for a
  custom section (no outline), a square of the section's area: a stated assumption.
* A revolute joint has no solid.

Positions in m, poses (4, 4) in the frame of the poses given (the palm frame for a finger).
"""

from __future__ import annotations

import math
from typing import Optional, Union

import numpy as np
from numpy.typing import NDArray

from .parts import RevoluteJoint, SoftJoint

Array = NDArray[np.float64]

MIN_CHORD = 1e-6
"""m: the shortest box a piece becomes (a piece whose ends meet)."""


def joint_section_size(joint: Union[SoftJoint, RevoluteJoint]) -> Optional[tuple[float, float]]:
    """``(thickness along local y, width along local z)`` (m) of a soft joint's solid: its outer
    size, or the square of its area for a custom section (see the module docstring); ``None``
    for a revolute joint (no solid)."""
    if isinstance(joint, RevoluteJoint):
        return None
    size = joint.outer_size
    if size is not None:
        return float(size[0]), float(size[1])
    side = math.sqrt(float(joint.section.area))
    return side, side


def joint_pieces(joint: Union[SoftJoint, RevoluteJoint]) -> int:
    """How many rod pieces (elements) a joint is solved in: a soft joint's ``pieces``, or its
    ``substeps`` for a polynomial strain; a revolute joint's one."""
    if isinstance(joint, RevoluteJoint):
        return 1
    return int(joint.substeps if joint.strain_model == "polynomial" else joint.pieces)


def piece_box(base: Array, tip: Array, middle: Array, section: tuple[float, float]) -> tuple[tuple[float, float, float],
                                                                                             Array]:
    """A soft-joint piece's box: ``(size (3,) m, pose (4, 4))`` for the poses of its base,
    tip and mid sections ``base``, ``tip``, ``middle`` (4, 4) and its ``section`` size
    (:func:`joint_section_size`): the section swept along the chord (at least
    :data:`MIN_CHORD` long), on the mid-section frame moved to the chord's midpoint."""
    a, b = base[:3, 3], tip[:3, 3]
    chord = math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
    pose = np.array(middle, dtype=float)
    pose[:3, 3] = 0.5 * (a + b)
    return (max(chord, MIN_CHORD), float(section[0]), float(section[1])), pose


def link_box_pose(frame: Array, length: float) -> Array:
    """The pose (4, 4) of a phalanx's box centre for its link frame's pose ``frame``: moved
    ``length / 2`` (m) along the frame's x."""
    pose = np.array(frame, dtype=float)
    pose[:3, 3] = frame[:3, 0] * (0.5 * length) + frame[:3, 3]
    return pose


__all__ = ["MIN_CHORD", "joint_section_size", "joint_pieces", "piece_box", "link_box_pose"]
