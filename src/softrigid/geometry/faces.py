"""A convex mesh pressed on a box's face: the gap along the face's normal, smoothed over the facets.

A polyhedron rolling on a flat face touches it at a vertex (or along an edge); as the face
turns through flush with one of its facets the touching point jumps across that facet, and
the contact's moment arm with it. A single contact point then has no equilibrium where the
force must lie inside the facet (the gap's gradient jumps: Newton cycles between the facet's
ends). :func:`mesh_face_gap` gives the contact smoothed over a length ``ell`` of height:

* the candidate points ``x_k`` of the mesh over the face's rectangle (``side`` 0) or over one
  of its edges across the box's width (``side`` +-1: an end of a line contact): the mesh's
  vertices over it, the points where the mesh's edges cross its sides, and the mesh's lower
  surface over its corners (a convex mesh's lowest point over a rectangle is among them);
* their heights ``d_k`` above the face along its outward normal ``n``;
* the gap ``-ell log sum_k exp(-d_k / ell)`` (a smooth minimum: within ``ell log K`` below
  the least height, equal to it where one point is lowest by many ``ell``), and the mesh's
  point ``sum_k w_k x_k`` (weights ``w_k = exp(-d_k / ell) / sum``), where the force acts: the
  gap's derivative along a rigid motion of the mesh is that of this point along ``n`` (the
  weights' own derivatives cancel) for vertices, and for the points on the rectangle's sides
  for the motions along those sides (across them the points slide along their edges, as
  the closest points of the primitives' line ends do). The point moves continuously across
  a facet as the face turns through flush with it (over a turn of about ``ell`` / the
  facet's width), as the pressure of a flat facet on a flat face moves between its edges.

``ell`` is :data:`SMOOTHING` times the mesh's facet width (the median of its faces' shortest
edges: 1.8 mm on the YCB tuna fish can's hull, ell 36 um, four times the sagitta of a 1.8 mm
facet on the can's 42.8 mm radius, 9 um). On a faceted circle the weights then spread over a
few vertices and the point moves as on the circle (a 180-gon of the can's size and facets rolls
on a face with the circle's radius to 0.1 %, ``tests/test_mesh_faces.py``); with a length of one
sagitta it moved in jerks (its rolling radius from 0.6 to 1.4 times the circle's), a contact
whose moment jumps as the fingers close, where Newton stalled at high tendon tensions.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .shapes import Box, ConvexMesh

SMOOTHING = 2e-2
"""The smoothing length of :func:`mesh_face_gap` relative to the mesh's facet width (see the
module docstring: four facet sagittas on the tuna can's hull)."""


def mesh_face_gap(box: Box, pose_box: np.ndarray, axis: int, sign: float, mesh: ConvexMesh, pose_mesh: np.ndarray,
                  side: int = 0, hint: Optional[np.ndarray] = None):
    """The smoothed contact of ``mesh`` (at ``pose_mesh``) on the face of ``box`` (at ``pose_box``)
    whose outward normal is ``sign`` times the box's local axis ``axis`` (0 or 1).

    ``side`` 0: the mesh's vertices near the face; -1 / +1: the mesh's slice at that end of the
    box's width (local z = side * half width). ``hint`` (3,) world: a point of the mesh near the
    contact (its closest point; default its support point toward the face).

    Returns ``(gap, point_a, point_b, normal, radius)`` (m; world; ``point_a`` on the face's plane
    under the mesh's point ``point_b``; ``normal`` the face's outward normal; ``radius`` the rate
    (m/rad) at which the mesh's point moves along the face's tangent across its width as the face
    turns about the box's z: the smoothed mesh's radius of curvature there), or None where the
    mesh is over no point of the face (of that edge, ``side`` +-1).

    ``radius``: turning the face by ``d theta`` changes each point's height by its coordinate
    ``s_k`` along the tangent times ``d theta``, and the weighted point's ``s`` by
    ``Var_w(s) / ell`` times ``d theta`` (the weights' derivative): 0 at a vertex alone (a
    corner, which stays where it is), the circle's radius on a finely faceted circle (weights
    spread over many vertices), larger while the point crosses a facet turning through flush.
    """
    from ._meshes import mesh_index

    index = mesh_index(mesh)
    rot_a, org_a = pose_box[:3, :3], pose_box[:3, 3]
    rot_b, org_b = pose_mesh[:3, :3], pose_mesh[:3, 3]
    half = np.asarray(box.half, dtype=float)
    other = 1 - axis
    verts, edges, faces = _near(index, rot_b.T @ (np.asarray(hint, dtype=float) - org_b) if hint is not None else None,
                                float(np.linalg.norm(half)))
    rel = rot_a.T @ rot_b
    x = index.vertices[verts] @ rel.T + rot_a.T @ (org_b - org_a)  # the mesh's points in the box's frame (K, 3)
    up = np.zeros(3)
    up[axis] = sign  # the face's outward normal, box frame
    # the lowest points of the mesh over the face's rectangle (or over one of its edges across the
    # width, side +-1): the mesh's vertices over it, where its edges cross the rectangle's sides,
    # and the mesh over the rectangle's corners (convexity: the least height is at one of them)
    bounds = [(2, side * half[2])] if side != 0 else [(2, -half[2]), (2, half[2]), (other, -half[other]),
                                                      (other, half[other])]
    points = [] if side != 0 else [x[(np.abs(x[:, other]) <= half[other]) & (np.abs(x[:, 2]) <= half[2])]]
    for k, c in bounds:
        za, zb = x[edges[:, 0], k], x[edges[:, 1], k]
        cross = ((za - c) * (zb - c) <= 0.0) & (za != zb)
        ea, eb = x[edges[cross, 0]], x[edges[cross, 1]]
        t = (c - ea[:, k]) / (eb[:, k] - ea[:, k])
        p = ea + t[:, None] * (eb - ea)
        p[:, k] = c
        j = 2 if k == other else other
        points.append(p[np.abs(p[:, j]) <= half[j]])
    normals = index.normals[faces] @ rel.T
    offsets = np.einsum("ij,ij->i", normals, x[np.searchsorted(verts, index.faces[faces, 0])])
    corners = [(sx * half[other], sz * half[2]) for sx in (-1.0, 1.0) for sz in ((-1.0, 1.0) if side == 0 else (side,))]
    for cx, cz in corners:
        base = np.zeros(3)
        base[other], base[2] = cx, cz
        base[axis] = sign * half[axis]
        along = normals @ up  # the line base + t up enters the mesh where t is the largest entry
        at = (offsets - normals @ base)
        entering, leaving = along < -1e-12, along > 1e-12
        if not entering.any():
            continue
        t_in = float(np.max(at[entering] / along[entering]))
        t_out = float(np.min(at[leaving] / along[leaving])) if leaving.any() else np.inf
        inside = np.all(at[~(entering | leaving)] >= -1e-12)
        if t_in <= t_out and inside:
            points.append((base + t_in * up)[None])
    x = np.concatenate(points)
    if len(x) == 0:
        return None
    heights = sign * x[:, axis] - half[axis]
    ell = SMOOTHING * index.facet_width
    low = float(heights.min())
    w = np.exp(-(heights - low) / ell)
    total = float(w.sum())
    gap = low - ell * math.log(total)
    point = (w @ x) / total
    spread = x[:, other] - point[other]
    radius = float((w @ (spread * spread)) / total) / ell
    on_face = point.copy()
    on_face[axis] = sign * half[axis]
    n_world = rot_a @ up
    point_a = rot_a @ on_face + org_a
    # the force's line of action through the weighted point, the mesh's point at the smooth minimum's height
    return gap, point_a, point_a + gap * n_world, n_world, radius


_ALL = 4096
"""Meshes of up to this many vertices are measured whole (vectorised); finer ones near the hint."""


def _near(index, hint, reach: float):
    """The vertex ids, edges (positions in them) and faces of the mesh to measure: all of a mesh of
    up to :data:`_ALL` vertices; else those within ``reach`` (m) of ``hint`` (mesh frame)."""
    if hint is not None and len(index.vertices) > _ALL:
        found = index.local_features(hint[None], reach)
        if found is not None:
            return found
    verts = np.arange(len(index.vertices))
    return verts, index.edges, np.arange(len(index.faces))


__all__ = ["mesh_face_gap", "SMOOTHING"]
