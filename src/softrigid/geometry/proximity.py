"""Signed distance, witness points and contact normal between two posed convex shapes.

:func:`distance` uses closed forms where they are exact and cheap (every pair with a
sphere or a plane, capsule-capsule, and sphere-sphere) and ``coal``'s GJK/EPA for
the other convex pairs (box, cylinder, capsule, convex mesh), with tolerances tight
enough for 1e-9 m (see ``tests/test_geometry.py``).

Poses are 4x4 homogeneous transforms from the shape's frame to the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Optional, Sequence

import numpy as np

from ..errors import DesignError
from .shapes import Box, Capsule, Compound, ConvexMesh, Cylinder, Plane, Shape, Sphere, bounding_radius, check_shape, support


@dataclass(frozen=True)
class Proximity:
    """The signed distance between two shapes and where it is attained.

    Attributes:
        gap: signed distance (m): > 0 apart (their distance), < 0 overlapping (minus the
            penetration depth: the shortest translation that separates them).
        point_a: witness point on a's surface (3,), world frame.
        point_b: witness point on b's surface (3,), world frame.
        normal: unit (3,), from a to b: translating b by ``s * normal`` changes the gap
            by ``s`` to first order (it is the gradient of the gap w.r.t. b's position).

        part_a, part_b: for a :class:`~.shapes.Compound`, the index of its part that the
            witness point is on (``None`` for any other shape).
        radius: for a convex mesh's contact smoothed on a box's face
            (:func:`~.faces.mesh_face_gap`): the mesh's radius of curvature there (m) along the
            face's tangent across its width, the rate at which b's point moves along the face
            as the face turns (``None`` otherwise: the shapes' own curvature).

    ``point_b - point_a = gap * normal`` (up to round-off).
    """

    gap: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    part_a: Optional[int] = None
    part_b: Optional[int] = None
    radius: Optional[float] = None

    def swapped(self) -> "Proximity":
        """The same proximity seen from b to a."""
        return Proximity(self.gap, self.point_b, self.point_a, -self.normal, self.part_b, self.part_a)


# ----------------------------------------------------------------------------- helpers


def _pose(g, field: str) -> np.ndarray:
    g = np.asarray(g, dtype=float)
    # a finite sum: every entry finite (the check of every entry only where it is not)
    if g.shape != (4, 4) or (not math.isfinite(float(g.sum())) and not np.all(np.isfinite(g))):
        raise DesignError(field, f"must be a finite 4x4 homogeneous transform, got shape {g.shape}")
    return g


def _finite3(v) -> bool:
    """Whether the three entries of ``v`` (3,) are finite."""
    v0, v1, v2 = v.tolist()
    return math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _perpendicular(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to ``v`` (any, deterministic)."""
    a = np.zeros(3)
    a[int(np.argmin(np.abs(v)))] = 1.0
    return _unit(np.cross(v, a))


# point-to-shape signed distances in the shape's frame: (sd, closest surface point, outward unit normal)


def _point_box(p: np.ndarray, half: np.ndarray):
    q = np.clip(p, -half, half)
    d = p - q
    n = float(np.linalg.norm(d))
    if n > 0.0:
        return n, q, d / n
    # inside (or on the surface): the nearest face
    depth = half - np.abs(p)
    i = int(np.argmin(depth))
    s = 1.0 if p[i] >= 0.0 else -1.0
    q = p.copy()
    q[i] = s * half[i]
    normal = np.zeros(3)
    normal[i] = s
    return -float(depth[i]), q, normal


def _point_cylinder(p: np.ndarray, radius: float, half_length: float):
    rho = math.hypot(p[0], p[1])
    radial = np.array([p[0] / rho, p[1] / rho, 0.0]) if rho > 0.0 else np.array([1.0, 0.0, 0.0])
    dr, dz = rho - radius, abs(p[2]) - half_length
    sz = 1.0 if p[2] >= 0.0 else -1.0
    if dr <= 0.0 and dz <= 0.0:  # inside: the nearer of the side and the end face
        if -dr < -dz:
            q = np.array([radius * radial[0], radius * radial[1], p[2]])
            return dr, q, radial
        q = np.array([p[0], p[1], sz * half_length])
        return dz, q, np.array([0.0, 0.0, sz])
    rq = min(rho, radius)
    q = np.array([rq * radial[0], rq * radial[1], sz * min(abs(p[2]), half_length)])
    d = p - q
    n = float(np.linalg.norm(d))
    return n, q, d / n


def _segment_point(p: np.ndarray, half_length: float) -> np.ndarray:
    return np.array([0.0, 0.0, min(max(p[2], -half_length), half_length)])


def _point_capsule(p: np.ndarray, radius: float, half_length: float):
    s = _segment_point(p, half_length)
    d = p - s
    n = float(np.linalg.norm(d))
    normal = d / n if n > 0.0 else np.array([1.0, 0.0, 0.0])
    return n - radius, s + radius * normal, normal


def _closest_segments(p1, d1, p2, d2):
    """Closest points of segments ``p1 + s d1`` and ``p2 + t d2``, s, t in [0, 1] (Ericson, 5.1.9)."""
    r = p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return p1 + s * d1, p2 + t * d2


# ----------------------------------------------------------------------------- closed forms
# each returns (gap, point_a, point_b, normal) in the world frame for (a, ga, b, gb)


def _sphere_sphere(a: Sphere, ga, b: Sphere, gb):
    ca, cb = ga[:3, 3], gb[:3, 3]
    d = cb - ca
    n = float(np.linalg.norm(d))
    normal = d / n if n > 0.0 else np.array([1.0, 0.0, 0.0])
    return n - a.radius - b.radius, ca + a.radius * normal, cb - b.radius * normal, normal


def _sphere_other(a: Sphere, ga, b, gb):
    """A sphere against a box, cylinder or capsule: the signed distance of its centre, less its radius."""
    rb, tb = gb[:3, :3], gb[:3, 3]
    c = ga[:3, 3]
    p = rb.T @ (c - tb)
    if isinstance(b, Box):
        sd, q, n = _point_box(p, b.half)
    elif isinstance(b, Cylinder):
        sd, q, n = _point_cylinder(p, b.radius, b.length / 2)
    else:
        sd, q, n = _point_capsule(p, b.radius, b.length / 2)
    nw = rb @ n  # outward normal of b, toward the sphere's centre
    return sd - a.radius, c - a.radius * nw, rb @ q + tb, -nw


def _capsule_capsule(a: Capsule, ga, b: Capsule, gb):
    za, zb = ga[:3, 2], gb[:3, 2]
    p1, p2 = ga[:3, 3] - za * (a.length / 2), gb[:3, 3] - zb * (b.length / 2)
    qa, qb = _closest_segments(p1, za * a.length, p2, zb * b.length)
    d = qb - qa
    n = float(np.linalg.norm(d))
    if n > 0.0:
        normal = d / n
    else:  # crossing axes: perpendicular to both (any if parallel)
        c = np.cross(za, zb)
        normal = _unit(c) if np.linalg.norm(c) > 1e-12 else _perpendicular(za)
    return n - a.radius - b.radius, qa + a.radius * normal, qb - b.radius * normal, normal


def _plane_other(a: Plane, ga, b, gb):
    """The half-space of ``a`` against any bounded convex ``b``: b's point deepest along -n."""
    n, o = ga[:3, 2], ga[:3, 3]
    rb, tb = gb[:3, :3], gb[:3, 3]
    deepest = rb @ support(b, rb.T @ (-n)) + tb
    gap = float(n @ (deepest - o))
    return gap, deepest - gap * n, deepest, n


# ----------------------------------------------------------------------------- coal


_TOLERANCES = (1e-12, 1e-9, 1e-6)
"""GJK/EPA tolerances tried in turn: coal's EPA fails now and then (returns -DBL_MAX) at tight
tolerances on curved shapes; its defaults (1e-6) give errors of ~1e-7 m."""
_HINT_TOLERANCES = (1e-9, 1e-6)  # where coal's answer is only a starting point


@lru_cache(maxsize=1024)
def _coal_geometry(shape: Shape):
    import coal

    if isinstance(shape, Sphere):
        return coal.Sphere(shape.radius)
    if isinstance(shape, Box):
        return coal.Box(*shape.size)
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius, shape.length)
    if isinstance(shape, Capsule):
        return coal.Capsule(shape.radius, shape.length)
    if isinstance(shape, ConvexMesh):
        points = coal.StdVec_Vec3s()
        points.extend(list(shape.vertices))
        triangles = coal.StdVec_Triangle()
        triangles.extend([coal.Triangle(int(i), int(j), int(k)) for i, j, k in shape.faces])
        return coal.Convex(points, triangles)
    raise DesignError("shape", f"no coal geometry for {type(shape).__name__}")  # pragma: no cover


@lru_cache(maxsize=1024)
def _bounding_radius(shape: Shape) -> float:
    """:func:`bounding_radius`, kept per shape (coal's sanity bound on its gaps)."""
    return bounding_radius(shape)


@lru_cache(maxsize=8)
def _coal_request(tolerance: float):
    import coal

    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = tolerance
    req.epa_tolerance = tolerance
    req.gjk_max_iterations = 1000
    req.epa_max_iterations = 1000
    return req


def _coal_pair(a: Shape, ga, b: Shape, gb, tolerances=_TOLERANCES):
    import coal

    oa, ob = _coal_geometry(a), _coal_geometry(b)
    ta, tb = coal.Transform3s(ga[:3, :3], ga[:3, 3]), coal.Transform3s(gb[:3, :3], gb[:3, 3])
    d0, d1, d2 = (ga[:3, 3] - gb[:3, 3]).tolist()
    bound = 10.0 * (_bounding_radius(a) + _bounding_radius(b) + math.sqrt(d0 * d0 + d1 * d1 + d2 * d2))
    for tol in tolerances:
        res = coal.DistanceResult()
        gap = coal.distance(oa, ta, ob, tb, _coal_request(tol), res)
        pa, pb = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
        normal = np.array(res.normal)
        nn = float(np.linalg.norm(normal))
        if abs(gap) < bound and _finite3(pa) and _finite3(pb) and abs(nn - 1.0) < 1e-6:
            return float(gap), pa, pb, normal / nn
    raise RuntimeError(f"coal could not compute the distance between {a!r} and {b!r} (gap {gap})")  # pragma: no cover


# ----------------------------------------------------------------------------- polytope-cylinder

_BOX_SIGNS = np.array([[sx, sy, sz] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0) for sz in (-1.0, 1.0)])
_BOX_EDGES = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1])


def _polytope(shape, g):
    """World vertices, edges, face normals and inflation radius of a box, mesh or capsule (segment + radius)."""
    rot, t = g[:3, :3], g[:3, 3]
    if isinstance(shape, Box):
        return (_BOX_SIGNS * shape.half) @ rot.T + t, _BOX_EDGES, rot.T.copy(), 0.0
    if isinstance(shape, Capsule):
        z = rot[:, 2] * (shape.length / 2)
        return np.array([t - z, t + z]), np.array([[0, 1]]), np.zeros((0, 3)), shape.radius
    from ._meshes import mesh_index  # (numba: imported where a mesh is measured)

    index = mesh_index(shape)
    return shape.vertices @ rot.T + t, index.edges, index.normals @ rot.T, 0.0


def _cylinder_module():
    """:mod:`._cylinder` (numba: imported on first use, then kept)."""
    global _CYL
    if _CYL is None:
        from . import _cylinder

        _CYL = _cylinder
    return _CYL


_CYL = None


def _polytope_cylinder(a, ga, b: Cylinder, gb):
    """Box, mesh or capsule ``a`` against the cylinder ``b``, exact by :mod:`._cylinder`.

    coal is called first only for large meshes (its witness points select the features
    worth trying), and for the witness points where neither support is unique (a face or
    a straight edge flat on a disc or along the side).
    """
    _cyl = _cylinder_module()

    rb, tb = gb[:3, :3], gb[:3, 3]
    large = isinstance(a, ConvexMesh) and len(a.vertices) > 64
    coal = _coal_pair(a, ga, b, gb, _HINT_TOLERANCES) if large else None
    if large:
        found = _mesh_cylinder_local(a, ga, b, gb, coal)
        if found is None:  # pragma: no cover - the local features never settled: coal's answer
            return _coal_pair(a, ga, b, gb)
        gap, n, vl = found
        inflate = 0.0
    else:
        v, edges, normals, inflate = _polytope(a, ga)
        vl = (v - tb) @ rb
        gap_core, n = _cyl.polytope_cylinder(vl, edges, normals @ rb, b.radius, b.length / 2)
        gap = gap_core - inflate
    if coal is not None and not gap >= coal[0] - 1e-6:  # pragma: no cover - a missed feature pair: keep coal's
        return coal
    tol = 1e-12 * max(b.radius, b.length, float((vl.max(axis=0) - vl.min(axis=0)).max()))  # np.ptp
    q = _cyl.cylinder_support(-n, b.radius, b.length / 2, 1e-12)
    if q is not None:
        pb_l = q
        pa_l = q - gap * n
    else:
        vertex = _cyl.polytope_support(vl, n, tol)
        if vertex is not None:
            pa_l = vertex + inflate * n
        else:  # face or edge on a flat or straight feature: coal's point, put on a's support plane
            coal = coal or _coal_pair(a, ga, b, gb, _HINT_TOLERANCES)
            pa0 = rb.T @ (coal[1] - tb)
            pa_l = pa0 + ((vl @ n).max() + inflate - n @ pa0) * n
        pb_l = pa_l + gap * n
    return gap, rb @ pa_l + tb, rb @ pb_l + tb, rb @ n


_LOCAL_ROUNDS = 4
_LOCAL_REACH = 1e-4
"""m: the faces within this of coal's witness point are the local features. Coal's witness (at
its 1e-9 tolerance) is within ~1e-7 m of the exact one, so the exact closest feature is among
them; a miss (a flat contact whose exact witness lies elsewhere on a tie) only costs a round."""


def _mesh_cylinder_local(a: ConvexMesh, ga, b: Cylinder, gb, coal):
    """A large mesh against a cylinder on the mesh's features near coal's witness point.

    The exact candidates (:mod:`._cylinder`) are tried on the faces near the witness point
    (and their edges and vertices) and the mesh's spread vertices. The result is checked
    at its normal ``n`` against ``f(n) = -h_A(n) - h_B(-n)`` with the whole mesh's support
    (a lower bound of the signed distance at every ``n``, so the answer is exact when they
    agree); where the local support fell short, the features near the whole mesh's support
    point along ``n`` are added and the candidates tried again. Returns ``(gap, normal,
    vertices in b's frame)`` or ``None`` if that has not settled after a few rounds.
    """
    _cyl = _cylinder_module()
    from ._meshes import mesh_index  # (numba: imported where a mesh is measured)

    index = mesh_index(a)
    ra, ta = ga[:3, :3], ga[:3, 3]
    rb, tb = gb[:3, :3], gb[:3, 3]
    reach = _LOCAL_REACH
    centres = [ra.T @ (coal[1] - ta)]
    hint, near_a, near_b = rb.T @ coal[3], rb.T @ (coal[1] - tb), rb.T @ (coal[2] - tb)
    for _ in range(_LOCAL_ROUNDS):
        found = index.local_features(np.array(centres), reach, cage=True)
        if found is None:  # pragma: no cover - the witness is on the mesh's surface
            return None
        verts, edges, faces = found
        vl = (a.vertices[verts] @ ra.T + (ta - tb)) @ rb
        gap, n = _cyl.polytope_cylinder(vl, edges, index.normals[faces] @ (ra.T @ rb), b.radius, b.length / 2,
                                        hint, near_a, near_b, 0.3 * min(b.radius, b.length / 2))
        n_mesh = ra.T @ (rb @ n)
        i, h_a = index.support(n_mesh)
        h_a += float((rb @ n) @ (ta - tb))
        f_true = -h_a - (b.radius * math.hypot(n[0], n[1]) + b.length / 2 * abs(n[2]))
        if f_true >= gap - 1e-12 * max(1.0, index.extent):
            return gap, n, vl
        centres.append(a.vertices[i])
    return None


def _cylinder_cylinder(a: Cylinder, ga, b: Cylinder, gb):
    """Two cylinders, exact by :mod:`._cylinder` (coal only for witness points of flat or straight contacts)."""
    _cyl = _cylinder_module()

    rb, tb = gb[:3, :3], gb[:3, 3]
    c, u = rb.T @ (ga[:3, 3] - tb), rb.T @ ga[:3, 2]
    gap, n = _cyl.cylinder_cylinder(c, u, a.radius, a.length / 2, b.radius, b.length / 2)
    q = _cyl.cylinder_support(-n, b.radius, b.length / 2, 1e-12)
    if q is not None:
        pb_l = q
        pa_l = q - gap * n
    else:
        ra = np.column_stack([_perpendicular(u), np.cross(u, _perpendicular(u)), u])  # A's axes in B's frame
        qa = _cyl.cylinder_support(ra.T @ n, a.radius, a.length / 2, 1e-12)
        if qa is not None:
            pa_l = ra @ qa + c
        else:
            coal = _coal_pair(a, ga, b, gb, _HINT_TOLERANCES)
            pa0 = rb.T @ (coal[1] - tb)
            h_a = n @ c + a.radius * float(np.linalg.norm(np.cross(n, u))) + a.length / 2 * abs(n @ u)
            pa_l = pa0 + (h_a - n @ pa0) * n
        pb_l = pa_l + gap * n
    return gap, rb @ pa_l + tb, rb @ pb_l + tb, rb @ n


# ----------------------------------------------------------------------------- dispatch


_CLOSED = {
    (Sphere, Sphere): _sphere_sphere,
    (Sphere, Box): _sphere_other,
    (Sphere, Cylinder): _sphere_other,
    (Sphere, Capsule): _sphere_other,
    (Capsule, Capsule): _capsule_capsule,
    (Plane, Sphere): _plane_other,
    (Plane, Box): _plane_other,
    (Plane, Cylinder): _plane_other,
    (Plane, Capsule): _plane_other,
    (Plane, ConvexMesh): _plane_other,
    (Box, Cylinder): _polytope_cylinder,
    (ConvexMesh, Cylinder): _polytope_cylinder,
    (Capsule, Cylinder): _polytope_cylinder,
    (Cylinder, Cylinder): _cylinder_cylinder,
}


def _pair(a: Shape, ga, b: Shape, gb) -> Proximity:
    """:func:`distance` of two shapes, neither a compound (poses checked)."""
    ta, tb = type(a), type(b)
    f = _CLOSED.get((ta, tb))
    if f is not None:
        return Proximity(*f(a, ga, b, gb))
    f = _CLOSED.get((tb, ta))
    if f is not None:
        gap, pb, pa, n = f(b, gb, a, ga)
        return Proximity(gap, pa, pb, -n)
    if ta is Plane and tb is Plane:
        raise DesignError("b", "the distance between two planes is not defined")
    return Proximity(*_coal_pair(a, ga, b, gb))


def _lower_bounds(c: Compound, g, centre: np.ndarray, radius: float) -> np.ndarray:
    """Lower bounds of the gaps between each part of ``c`` (at ``g``) and a body within ``radius`` of ``centre``."""
    centres, radii = c.part_spheres
    world = centres @ g[:3, :3].T + g[:3, 3]
    return np.linalg.norm(world - centre, axis=1) - radii - radius


def _cull_sphere(shape: Shape, g) -> tuple[np.ndarray, float]:
    """A ball (centre, radius) holding ``shape`` at ``g`` (infinite for a plane)."""
    if isinstance(shape, Compound):
        centres, radii = shape.part_spheres
        lo, hi = centres.min(axis=0), centres.max(axis=0)
        c = 0.5 * (lo + hi)
        return g[:3, :3] @ c + g[:3, 3], float((np.linalg.norm(centres - c, axis=1) + radii).max())
    if isinstance(shape, Plane):
        return g[:3, 3], math.inf
    return g[:3, 3], _bounding_radius(shape)


def part_distances(a: Shape, pose_a, b: Shape, pose_b, within: float = math.inf) -> list[Proximity]:
    """One :class:`Proximity` per pair of parts (a compound's parts, any other shape as one part) with
    a gap below ``within`` (m), nearest first; ``part_a``/``part_b`` name the parts.

    What a contact code wants of a compound: a contact per part that touches (every part
    within ``within`` of the other shape), not only the nearest. Parts whose bounding balls
    are farther than ``within`` are skipped without a distance call.
    """
    ga, gb = _pose(pose_a, "pose_a"), _pose(pose_b, "pose_b")
    check_shape(a, "a")
    check_shape(b, "b")
    if isinstance(b, Compound) and not isinstance(a, Compound):
        return [p.swapped() for p in part_distances(b, gb, a, ga, within)]
    if not isinstance(a, Compound):
        p = _pair(a, ga, b, gb)
        return [p] if p.gap < within else []
    out = []
    centre, radius = _cull_sphere(b, gb)
    bounds = _lower_bounds(a, ga, centre, radius) if math.isfinite(radius) else np.full(len(a.parts), -math.inf)
    for i in np.flatnonzero(bounds < within):
        part = a.parts[int(i)]
        if isinstance(b, Compound):
            for q in part_distances(b, gb, part, ga, within):
                out.append(Proximity(q.gap, q.point_b, q.point_a, -q.normal, int(i), q.part_a))
        else:
            p = _pair(part, ga, b, gb)
            if p.gap < within:
                out.append(Proximity(p.gap, p.point_a, p.point_b, p.normal, int(i), None))
    out.sort(key=lambda p: p.gap)
    return out


def _compound_distance(a: Compound, ga, b: Shape, gb) -> Proximity:
    """The nearest pair of parts: the parts in the order of their bounding balls' lower bounds,
    stopping once a bound exceeds the best gap found."""
    centre, radius = _cull_sphere(b, gb)
    bounds = _lower_bounds(a, ga, centre, radius) if math.isfinite(radius) else np.full(len(a.parts), -math.inf)
    best = None
    for i in np.argsort(bounds, kind="stable"):
        if best is not None and bounds[i] > best.gap:
            break
        part = a.parts[int(i)]
        if isinstance(b, Compound):
            q = _compound_distance(b, gb, part, ga)
            p = Proximity(q.gap, q.point_b, q.point_a, -q.normal, int(i), q.part_a)
        else:
            q = _pair(part, ga, b, gb)
            p = Proximity(q.gap, q.point_a, q.point_b, q.normal, int(i), None)
        if best is None or p.gap < best.gap:
            best = p
    return best


def method(a: Shape, b: Shape) -> str:
    """How :func:`distance` computes this pair: ``"closed form"``, ``"exact candidates"``
    (polytope-cylinder: :mod:`._cylinder`), ``"coal"`` (GJK/EPA) or ``"compound"`` (each part's way)."""
    ta, tb = type(check_shape(a, "a")), type(check_shape(b, "b"))
    if ta is Plane and tb is Plane:
        raise DesignError("b", "the distance between two planes is not defined")
    if ta is Compound or tb is Compound:
        return "compound"
    f = _CLOSED.get((ta, tb), _CLOSED.get((tb, ta)))
    if f is _polytope_cylinder or f is _cylinder_cylinder:
        return "exact candidates"
    return "closed form" if f is not None else "coal"


def distance(a: Shape, pose_a, b: Shape, pose_b) -> Proximity:
    """Signed distance, witness points and normal of shape ``a`` at ``pose_a`` and ``b`` at ``pose_b``.

    Poses are (4, 4) world-from-shape transforms. See :class:`Proximity`. A
    :class:`~.shapes.Compound` gives the minimum over its parts, naming the witness part
    (``part_a``/``part_b``): the exact distance when apart; when overlapping, the deepest
    part's penetration (the union's can be deeper where the other shape overlaps several
    parts). :func:`part_distances` gives every part's.
    """
    ga, gb = _pose(pose_a, "pose_a"), _pose(pose_b, "pose_b")
    check_shape(a, "a")
    check_shape(b, "b")
    if isinstance(a, Compound):
        return _compound_distance(a, ga, b, gb)
    if isinstance(b, Compound):
        return _compound_distance(b, gb, a, ga).swapped()
    return _pair(a, ga, b, gb)


def distances(pairs: Iterable[Sequence]) -> list[Proximity]:
    """:func:`distance` of each ``(a, pose_a, b, pose_b)`` in ``pairs``."""
    return [distance(a, ga, b, gb) for a, ga, b, gb in pairs]


__all__ = ["Proximity", "distance", "distances", "part_distances", "method"]
