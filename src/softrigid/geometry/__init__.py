"""Geometry layer: convex shapes, their mass properties, and signed distances between them.

It knows nothing of fingers. Shapes (:mod:`.shapes`) are frozen, validated dataclasses
in their own frame (a :class:`Compound` is a rigid union of convex meshes); :func:`distance` (:mod:`.proximity`) gives the signed distance,
witness points and normal of two posed shapes (closed forms for spheres, planes and
capsule pairs, ``coal``'s GJK/EPA for the other convex pairs).
"""

from .faces import mesh_face_gap
from .proximity import Proximity, distance, distances, method, part_distances
from .shapes import (
    SHAPE_TYPES,
    Box,
    Capsule,
    Compound,
    ConvexMesh,
    Cylinder,
    Plane,
    Shape,
    Sphere,
    bounding_radius,
    centroid,
    check_shape,
    inertia,
    read_mesh,
    support,
    volume,
)

__all__ = [
    "Sphere", "Cylinder", "Capsule", "Box", "Plane", "ConvexMesh", "Compound", "Shape", "SHAPE_TYPES", "check_shape",
    "volume", "centroid", "inertia", "bounding_radius", "support", "read_mesh",
    "Proximity", "distance", "distances", "part_distances", "method", "mesh_face_gap",
]
