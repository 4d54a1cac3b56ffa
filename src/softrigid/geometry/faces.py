"""A convex mesh pressed on a box's face: the gap along the face's normal, smoothed over the facets.

A polyhedron rolling on a flat face touches it at a vertex (or along an edge); as the face
turns through flush with one of its facets the touching point jumps across that facet, and
the contact's moment arm with it. A single contact point then has no equilibrium where the
force must lie inside the facet (the gap's gradient jumps: Newton cycles between the facet's
ends). :func:`mesh_face_gap` gives the contact smoothed over a length ``ell`` of height:

* the candidate points ``x_k`` of the mesh: its vertices near the face (``side`` 0), or, for
  an end of a line contact across the box's width (``side`` +-1), the points where the
  mesh's edges cross the plane of that end (the mesh's slice there: the lowest point of a
  convex slice is among them);
* their heights ``d_k`` above the face along its outward normal ``n``;
* the gap ``-ell log sum_k exp(-d_k / ell)`` (a smooth minimum: within ``ell log K`` below
  the least height, equal to it where one point is lowest by many ``ell``), and the mesh's
  point ``sum_k w_k x_k`` (weights ``w_k = exp(-d_k / ell) / sum``): the gap's derivative
  along a rigid motion of the mesh is that of this point along ``n`` (the weights' own
  derivatives cancel), so that the force acts at it: exactly for vertices (``side`` 0); for a
  slice, for the motions in its plane (across it the slice's points slide along their
  edges, as the closest points of the primitives' line ends do). It moves continuously across a
  facet as the face turns through flush with it (over a turn of about ``ell`` / the facet's
  width), as the pressure of a flat facet on a flat face moves between its edges.

``ell`` is :data:`SMOOTHING` times the mesh's facet width (the median of its faces' shortest
edges: 0.8 mm on the YCB tuna fish can's hull, ell 4 um; the hull's own departure from the
can's cylinder, a facet's sagitta, is 2 um).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .shapes import Box, ConvexMesh

SMOOTHING = 5e-3
"""The smoothing length of :func:`mesh_face_gap` relative to the mesh's facet width."""


def mesh_face_gap(box: Box, pose_box: np.ndarray, axis: int, sign: float, mesh: ConvexMesh, pose_mesh: np.ndarray,
                  side: int = 0, hint: Optional[np.ndarray] = None):
    """The smoothed contact of ``mesh`` (at ``pose_mesh``) on the face of ``box`` (at ``pose_box``)
    whose outward normal is ``sign`` times the box's local axis ``axis`` (0 or 1).

    ``side`` 0: the mesh's vertices near the face; -1 / +1: the mesh's slice at that end of the
    box's width (local z = side * half width). ``hint`` (3,) world: a point of the mesh near the
    contact (its closest point; default its support point toward the face).

    Returns ``(gap, point_a, point_b, normal)`` (m; world; ``point_a`` on the face's plane under
    the mesh's point ``point_b``; ``normal`` the face's outward normal), or None where the smoothed
    point is not over the face (the box's edge is nearest: the general distance then) or the
    slice is empty (the mesh does not reach that end).
    """
    from ._meshes import mesh_index

    index = mesh_index(mesh)
    rot_a, org_a = pose_box[:3, :3], pose_box[:3, 3]
    rot_b, org_b = pose_mesh[:3, :3], pose_mesh[:3, 3]
    half = box.half
    n_world = sign * rot_a[:, axis]
    u_mesh = -(rot_b.T @ n_world)  # the face's normal into the mesh, mesh frame: its lowest vertex along it
    if hint is None:
        hint = rot_b @ index.vertices[index.support(u_mesh)[0]] + org_b
    local_hint = rot_b.T @ (np.asarray(hint, dtype=float) - org_b)
    reach = 2.0 * index.max_face_radius + 0.5 * float(np.linalg.norm(half))
    if side != 0:  # the slice's plane through the hint's nearest point on it
        z_b = rot_b.T @ rot_a[:, 2]
        offset = float(rot_a[:, 2] @ (np.asarray(hint, dtype=float) - org_a)) - side * half[2]
        local_hint = local_hint - offset * z_b
    found = index.local_features(local_hint[None], reach)
    if found is None:
        return None
    verts, edges, _ = found
    x = (index.vertices[verts] @ rot_b.T + org_b - org_a) @ rot_a  # box frame (K, 3)
    if side != 0:
        c = side * half[2]
        za, zb = x[edges[:, 0], 2], x[edges[:, 1], 2]
        cross = (za - c) * (zb - c) <= 0.0
        cross &= za != zb
        if not np.any(cross):
            return None
        ea, eb = x[edges[cross, 0]], x[edges[cross, 1]]
        t = (c - ea[:, 2]) / (eb[:, 2] - ea[:, 2])
        x = ea + t[:, None] * (eb - ea)
        x[:, 2] = c
    heights = sign * x[:, axis] - half[axis]
    ell = SMOOTHING * index.facet_width
    low = float(heights.min())
    w = np.exp(-(heights - low) / ell)
    total = float(w.sum())
    gap = low - ell * math.log(total)
    point = (w @ x) / total
    other = 1 - axis
    if abs(point[other]) > half[other] or abs(point[2]) > half[2] * (1 + 1e-9):
        return None  # over the face's edge: not a face contact
    on_face = point.copy()
    on_face[axis] = sign * half[axis]
    point_b = rot_a @ point + org_a
    point_a = rot_a @ on_face + org_a
    # the mesh's point is within ell log K below its weighted height: put it at the gap (the
    # force's line of action through the weighted point, its height the smooth minimum's)
    point_b = point_a + gap * n_world
    return gap, point_a, point_b, n_world.copy()


__all__ = ["mesh_face_gap", "SMOOTHING"]
