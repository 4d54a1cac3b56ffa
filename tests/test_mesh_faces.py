"""A convex mesh on a phalanx's face (geometry.mesh_face_gap): the smoothed gap against trimesh's
own slice of the mesh and the least vertex height, its derivative against finite differences, its
rolling radius against the rate its point moves (finite differences) and a fine prism's radius."""

import math

import numpy as np
import pytest
import trimesh

from softrigid.geometry import Box, ConvexMesh, mesh_face_gap
from softrigid.geometry.faces import SMOOTHING

BOX = Box((0.025, 0.016, 0.015))  # a phalanx: 25 mm long, 16 mm high, 15 mm wide (along z)


def _can() -> ConvexMesh:
    """A faceted can: the hull of a 60-gon prism, 85 mm across, 34 mm long (axis z), slightly tilted
    (as a scan: its lowest line is not parallel to the face), about its centroid."""
    t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    ring = np.stack([0.0425 * np.cos(t), 0.0425 * np.sin(t)], axis=1)
    v = np.vstack([np.column_stack([ring, np.full(60, z)]) for z in (-0.017, 0.017)])
    v[:, 1] += 0.02 * v[:, 2]  # a tilt of 20 mrad
    return ConvexMesh.from_points(v)


def _box_under(mesh, angle, gap, shift=0.003):
    """The box's +y face ``gap`` (m) under the mesh's lowest point along the face normal, the
    box turned by ``angle`` about z and shifted ``shift`` along its length."""
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    g = np.eye(4)
    g[:3, :3] = rot
    n = rot[:, 1]
    g[:3, 3] = (float(np.min(mesh.vertices @ n)) - gap - BOX.half[1]) * n + shift * rot[:, 0]
    return g


def _ell(mesh) -> float:
    v, f = mesh.vertices, mesh.faces
    edges = np.linalg.norm(v[f] - v[np.roll(f, 1, axis=1)], axis=2)  # (F, 3)
    return SMOOTHING * float(np.median(edges.min(axis=1)))


@pytest.mark.parametrize("angle", np.linspace(-0.06, 0.06, 7))
def test_slice_against_trimesh_section(angle):
    mesh = _can()
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    g = _box_under(mesh, angle, 1e-3)
    n = g[:3, 1]
    ell = _ell(mesh)
    for side in (-1, 1):
        origin = g[:3, 3] + side * BOX.half[2] * g[:3, 2]
        section = np.asarray(tm.section(plane_origin=origin, plane_normal=g[:3, 2]).vertices)
        exact = float(np.min((section - g[:3, 3]) @ n)) - BOX.half[1]  # the slice's lowest height over the face
        gap, pa, pb, normal, _ = mesh_face_gap(BOX, g, 1, 1.0, mesh, np.eye(4), side)
        # a smooth minimum: below the least height by at most ell log K (K: the slice's points
        # near the minimum; 2 on a facet flush with the face), and never above it
        assert exact - 2 * ell * math.log(2) - 1e-12 <= gap <= exact + 1e-12
        np.testing.assert_allclose(normal, n, atol=1e-15)
        assert float(g[:3, 2] @ (pa - g[:3, 3])) == pytest.approx(side * BOX.half[2], abs=1e-12)
        assert float(n @ (pa - g[:3, 3])) == pytest.approx(BOX.half[1], abs=1e-12)  # on the face's plane
        np.testing.assert_allclose(pb - pa, gap * n, atol=1e-15)


def test_icosphere_face_contact():
    mesh = _sphere()
    for angle in (0.0, 0.013, 0.05):
        g = _box_under(mesh, angle, 5e-4, shift=0.0)
        gap, pa, pb, _, _ = mesh_face_gap(BOX, g, 1, 1.0, mesh, np.eye(4), 0)
        heights = (mesh.vertices - g[:3, 3]) @ g[:3, 1] - BOX.half[1]
        assert heights.min() - 3 * _ell(mesh) * math.log(3) <= gap <= heights.min() + 1e-12
        assert gap == pytest.approx(5e-4, abs=3 * _ell(mesh))
        # its point under the sphere's centre, to the facets' size
        centre = float(g[:3, 0] @ (-g[:3, 3]))
        assert float(g[:3, 0] @ (pa - g[:3, 3])) == pytest.approx(centre, abs=3e-3)


def _sphere():
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    return ConvexMesh(np.asarray(s.vertices), np.asarray(s.faces))


@pytest.mark.parametrize("angle", [0.0, 0.021, 0.0523])  # (the 60-gon's facets 0.105 rad apart; 0.0523 near the middle)
@pytest.mark.parametrize("side", [0, 1])
def test_gap_derivative_is_the_points(angle, side):
    """The smoothed gap's derivative along a rigid motion of the mesh is the mesh point's velocity
    along the normal (central differences): every motion for vertices (an icosphere, side 0), the
    motions in the slice's plane for a slice (the can's end, side 1: x, y and about z)."""
    mesh = _sphere() if side == 0 else _can()
    g = _box_under(mesh, angle, 2e-4, shift=0.0 if side == 0 else 0.003)
    gap0, _, pb, n, _ = mesh_face_gap(BOX, g, 1, 1.0, mesh, np.eye(4), side)
    h = 1e-7
    for twist in (np.eye(6) if side == 0 else np.eye(6)[[0, 1, 5]]):
        v, w = twist[:3], twist[3:]
        moved = []
        for sign in (-1.0, 1.0):
            gm = np.eye(4)
            x = sign * h * w
            theta = np.linalg.norm(x)
            k = np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])
            gm[:3, :3] = np.eye(3) + k + (k @ k) * (0.5 if theta == 0 else (1 - math.cos(theta)) / theta**2)
            gm[:3, 3] = sign * h * v
            moved.append(mesh_face_gap(BOX, g, 1, 1.0, mesh, gm, side)[0])
        fd = (moved[1] - moved[0]) / (2 * h)
        expected = float(n @ (v + np.cross(w, pb)))  # the point pb moving with the mesh (about the origin)
        assert fd == pytest.approx(expected, abs=1e-6 * max(1.0, abs(expected)))


def test_off_the_face_is_none():
    mesh = _can()
    g = _box_under(mesh, 0.0, 1e-3, shift=0.06)  # the box 60 mm along its length away: the mesh is past its end
    assert mesh_face_gap(BOX, g, 1, 1.0, mesh, np.eye(4), 0) is None


def _turned(angle: float, about: np.ndarray) -> np.ndarray:
    """The rigid motion turning by ``angle`` about the axis along z through ``about`` (3,)."""
    c, s = math.cos(angle), math.sin(angle)
    g = np.eye(4)
    g[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    g[:3, 3] = about - g[:3, :3] @ about
    return g


@pytest.mark.parametrize("angle", [0.0, 0.013, 0.031, 0.05])
def test_radius_is_the_rate_of_the_point(angle):
    """The radius is the rate (m/rad) at which the mesh's point moves along the face's tangent
    (the box's x) as the mesh turns about the box's z through that point (central differences:
    every height changes by its point's distance along the tangent times the turn; within 0.5 %:
    the points where the mesh's edges cross the face's sides slide along their edges as it turns,
    which the variance leaves out)."""
    mesh = _sphere()
    g = _box_under(mesh, angle, 2e-4, shift=0.0)
    *_, pb, _, radius = mesh_face_gap(BOX, g, 1, 1.0, mesh, np.eye(4), 0)
    h = 1e-7
    along = [float(g[:3, 0] @ mesh_face_gap(BOX, g, 1, 1.0, mesh, _turned(sign * h, pb), 0)[2])
             for sign in (-1.0, 1.0)]
    assert abs(along[1] - along[0]) / (2 * h) == pytest.approx(radius, rel=5e-3, abs=1e-6)


def test_radius_of_a_fine_prism_is_its_circle():
    """A 180-gon prism (radius 42.5 mm, facets 1.5 mm: the YCB tuna fish can's hull's facet size) on
    the face at any turn rolls as its circle: the radius within 0.2 % of 42.5 mm over the face
    (its ripple), within 25 % over a slice at the face's edge (the slice's points where the
    triangulated facets' diagonals cross it are not evenly spread); a cube's edge under the face:
    under 1 mm (sharp)."""
    t = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    v = np.vstack([np.column_stack([0.0425 * np.cos(t), 0.0425 * np.sin(t), np.full(180, z)]) for z in (-0.017, 0.017)])
    prism = ConvexMesh.from_points(v)
    for angle in np.linspace(0.0, 2 * np.pi / 180, 5):
        for side, within in ((0, 0.002), (1, 0.25)):
            radius = mesh_face_gap(BOX, _box_under(prism, angle, 1e-4, shift=0.0), 1, 1.0, prism, np.eye(4), side)[4]
            assert radius == pytest.approx(0.0425, rel=within)
    cube = ConvexMesh.from_points(np.array([[x, y, z] for x in (-0.02, 0.02) for y in (-0.02, 0.02)
                                            for z in (-0.02, 0.02)]) @ np.array(_turned(0.4, np.zeros(3))[:3, :3]).T)
    radius = mesh_face_gap(BOX, _box_under(cube, 0.0, 1e-4, shift=0.0), 1, 1.0, cube, np.eye(4), 0)[4]
    assert 0.0 <= radius < 1e-3  # sharp against its 40 mm (the nearest other points' weights are not 0)
