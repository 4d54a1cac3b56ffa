"""The narrow phase: the contact of one candidate pair of bodies (gap, witness points,
normal), by the pair's shapes and feature, and the rolling geometry of a contact on a face."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from ..geometry import Box, Capsule, ConvexMesh, Cylinder, Proximity, Shape, Sphere, distance, mesh_face_gap
from ..geometry.points import point_gap, primitive, separation
from ._geometry_kernels import (
    POINT_RADIUS,
    box_contact,
    box_face_normal,
    face_normal,
    smooth_on_face,
    support_contact,
)
from .bodies import _SMOOTH, Body
from .frames import _at, _cross, _norm
from .kinds import BodyKind

Array = NDArray[np.float64]


_POINT = Sphere(POINT_RADIUS)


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
                                np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]), np.array(box.half),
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
    ``t`` (within 1e-9 of a's half size along a's axis most along ``t``). A convex mesh smoothed
    on a's face (``prox.radius``): its radius there, and never on an edge (its normal is the
    face's, turning with a, up to the face's edge)."""
    rot = ga[:3, :3].tolist()
    z0, z1, z2 = rot[0][2], rot[1][2], rot[2][2]
    n0, n1, n2 = prox.normal.tolist()
    t0, t1, t2 = z1 * n2 - z2 * n1, z2 * n0 - z0 * n2, z0 * n1 - z1 * n0
    size = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    smoothed = isinstance(sb, ConvexMesh) and prox.radius is not None  # a mesh smoothed on a's face (_mesh_on_face)
    if smoothed:
        rho = prox.radius if size >= 1e-12 else None
    else:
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
    return rho, np.array([t0, t1, t2]), bool(abs(local_i) >= sa.half[i] * (1 - 1e-9)) and not smoothed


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
    features: a line contact across the width, as in a planar grasp); a convex mesh under a
    box's face: whether its gap is linear across the width (:func:`_ruled_across`)."""
    h = _half_width(sa)
    if h <= 0.0:
        return False
    if isinstance(sa, Box) and isinstance(sb, ConvexMesh) and len(sb.vertices) <= SMOOTHED_UP_TO:
        ruled = _ruled_across(sa, ga, sb, gb, prox)
        if ruled is not None:
            return ruled
    z = ga[:3, 2]
    mid = prox.point_a - float(z @ (prox.point_a - ga[:3, 3])) * z
    # within a tilt of 1 mrad across the width (each end then gets its own exact gap)
    return all(abs(_point_distance(mid + s * h * z, sb, gb).gap - prox.gap) <= 1e-3 * h for s in (-1.0, 1.0))


def _ruled_across(box: Box, ga: Array, mesh: ConvexMesh, gb: Array, prox) -> Optional[bool]:
    """Whether a convex mesh's gap under a face of ``box`` is linear across the face's width
    ``2 h``: its smoothed slices' gaps (:func:`_mesh_on_face`) at the width's two ends and its
    middle (a slice of the face, of no width) within :data:`RULED` of a line (their second
    difference ``D``; the gap between the ends' line and the mesh then differs by at most
    ``D / 2``, 37 um on a phalanx 15 mm wide: a side flatter across the width than a radius of
    100 half widths, where a ball of the gallery's, 73 mm across, has ``D = h^2 / r`` = 1.5 mm).
    A cylinder lying along the width (equal ends), or a ruled side tilted under it: a slightly
    conical can (the YCB tuna fish can's hull, 0.35 mm wider at one edge of a phalanx than at
    the other, its slices 20 um off a line across 15 mm: a scan), lowest at an end. Its contact is then the line's two ends, each with its own
    exact gap, the higher one open: as the finger twists (its joints' torsion) that end
    closes, where a single smoothed point at the lower end would jump across the face's width
    within a twist of its facet smoothing (well under 1 mrad) and Newton cycle. None where the
    mesh is not over the face (the general test)."""
    h = _half_width(box)
    ends = [_mesh_on_face(box, ga, mesh, gb, side, prox) for side in (-1, 1)]
    thin = Box((box.size[0], box.size[1], 1e-9 * h))
    middle = _mesh_on_face(thin, ga, mesh, gb, 1, prox)
    if middle is None or any(e is None for e in ends):
        return None
    return abs(ends[0].gap + ends[1].gap - 2.0 * middle.gap) <= RULED * h


RULED = 1e-2
"""The largest second difference of a mesh's gap across a face's width (times its half width)
for which :func:`_ruled_across` makes the contact a line's two ends."""


def _contact(sa, ga, sb, gb, side: int, prox=None, iterations: int = 4, toward=None):
    """Gap, witness points and normal of one contact: the closest points (``side = 0``) or
    one end of a line contact across a's width (``side = -1, +1``): the closest points
    moved to that edge of a, with b's own closest point and normal to it. The line's
    ends follow the closest points along a's length: no switching between corners and
    faces as a phalanx rolls on an object. ``prox``: the pair's :func:`distance`, if known;
    ``toward`` (3,): for a convex mesh on a's face, the normal that picks the face (a candidate's
    at detection, so that its face stays the same over a step; default ``prox``'s)."""
    prox = distance(sa, ga, sb, gb) if prox is None else prox
    if side == 0 and not isinstance(sa, Box):
        return prox
    if isinstance(sa, Box) and isinstance(sb, ConvexMesh) and len(sb.vertices) <= SMOOTHED_UP_TO:
        on_face = _mesh_on_face(sa, ga, sb, gb, side, prox, toward)
        if on_face is not None:
            return on_face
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


SMOOTHED_UP_TO = 16384
"""Meshes of up to this many vertices are measured on a phalanx's face by :func:`_mesh_on_face`
(measured: a 10,242-vertex icosphere's closing to 12 N in 20 steps, in tests/test_mesh_grasps.py,
11 s with it and its rolling radius, 90 s with it before its rolling radius, 8.4 s without; a
40,962-vertex scan is left to the general distance)."""


def _mesh_on_face(box: Box, ga: Array, mesh: ConvexMesh, gb: Array, side: int, prox,
                  toward: Optional[Array] = None) -> Optional[Proximity]:
    """A convex mesh on the face of ``box`` that the pair's normal leaves (one across the
    gripper plane, local x or y, within 60 deg of it), smoothed over the facets
    (:func:`softrigid.geometry.mesh_face_gap`): a polyhedron rolling on a phalanx has a
    contact that moves continuously across a facet turning through flush with the face,
    where a single vertex's jumps (and Newton cycles between them). None where the mesh's
    point is not over that face (its edge is nearest: the general distance). ``toward`` (3,):
    the normal that picks the face (default the pair's; a candidate's own at detection keeps its
    face over a step, where the pair's closest points may turn to another face of the box near
    its corner: a normal jump of 90 degrees within a step)."""
    along = ga[:3, :3].T @ (prox.normal if toward is None else np.asarray(toward, dtype=float))
    axis = 0 if abs(along[0]) >= abs(along[1]) else 1
    if abs(along[axis]) < 0.5:
        return None
    found = mesh_face_gap(box, ga, axis, math.copysign(1.0, along[axis]), mesh, gb, side, prox.point_b)
    if found is None:
        return None
    gap, point_a, point_b, normal, radius = found
    return Proximity(gap, point_a, point_b, normal, radius=radius)


def _polish(box: Box, ga, sb, gb, point, normal, iterations: int = 4):
    """The point of ``box``'s surface nearest to ``sb`` along the face through ``point``.

    The library's witness point on a flat face is fixed only to ~1e-5 m near contact
    (the gap is quadratic in it); the point gap along the face's in-plane direction
    ``t = z x n`` is minimised by Newton steps with a central-difference slope, within
    the face, so that contact forces act at the right place. Interpreted, on the
    library's distances: for the shapes that are not primitives (the primitives' polish
    is compiled, :func:`._geometry_kernels.box_contact`, checked against this one)."""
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


def _finger_boxes(a: Body, sa, b: Body, sb) -> bool:
    """Whether a pair is two boxes of fingers (phalanges, joint pieces): both move."""
    return a.kind != BodyKind.SOLID and b.kind != BodyKind.SOLID and isinstance(sa, Box) and isinstance(sb, Box)


def _face_normal(ga: Array, gb: Array, normal: Array) -> Array:
    """The outward normal (3,) of a face of box a (pose ``ga``), or minus one of box b's,
    within 10 mrad of the unit ``normal`` (3,) from a to b; else (no face, or one of
    each: two faces flat on each other) ``normal`` (:func:`._geometry_kernels.box_face_normal`)."""
    out = np.empty(3)
    box_face_normal(np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(gb[:3, :3]),
                    np.ascontiguousarray(normal, dtype=float), out)
    return out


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
    """Gap, points and normal of two finger boxes at their poses, from the unit ``normal`` (3,)
    from a to b kept from detection (:func:`._geometry_kernels.support_contact`): the
    separating-axis gap ``min_b n.y - max_a n.y`` (m) along it, between a's support point
    nearest ``hint`` (3,) and b's nearest to it (material points of each: the gap's derivative
    is ``n.(v_b - v_a)`` at them), where that is within ``KEPT_GAP`` (1 um, and a factor of the
    penetration depth overlapping) of the boxes' signed distance; else that signed distance
    (:func:`._box_kernels.box_signed_distance`: closest features apart, the separating-axis
    depth overlapping, against coal to ~4e-12 m) along its own normal, with the support points
    along it nearest ``hint``. The kept normal is never above the distance (a separating axis
    bounds it); it equals it where ``normal`` is the closest points' (a corner on a face, two
    corners along their line), and stays put where two corners or edges press on each other
    (any direction of their normal cones holds: mirror-symmetric fingertips meet so). Where
    the boxes turn relative to each other within a step, the gap along the kept normal falls
    below their distance (0.6 mm for 30 mrad over 20 mm: a force where they are apart, the
    pinch's phantom self-contact at full torque); the distance is the gap then. A ``normal``
    within 10 mrad of a face's is that face's now (a corner on a face: it turns with the face;
    :meth:`ContactProblem._rolling` carries that in the Jacobian)."""
    point_a, point_b, out_n = np.empty(3), np.empty(3), np.empty(3)
    # (the halves copied writeable: the compiled callers of point_gap pass writeable ones, one kernel type)
    gap = support_contact(np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(ga[:3, 3]), np.array(sa.half),
                          np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]), np.array(sb.half),
                          np.ascontiguousarray(normal, dtype=float), np.ascontiguousarray(hint, dtype=float),
                          point_a, point_b, out_n)
    return Proximity(float(gap), point_a, point_b, out_n)


