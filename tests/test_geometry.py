"""softrigid.geometry against independent references.

* closed forms written out here (sphere-sphere, sphere-plane, box-plane, cylinder-plane);
* a brute force over the vertices of trimesh meshes of the shapes: the signed distance of
  two convex polytopes is the signed distance of the origin to their Minkowski difference,
  the convex hull of all vertex differences (qhull), exact for boxes and meshes. A cylinder
  is bracketed between an inscribed and a circumscribed polygonal prism (finely sampled
  around the contact): the true signed distance lies between the two. A capsule is its
  segment inflated by its radius (sd = sd(segment) - radius);
* two cylinders: the support-function form of the signed distance, max over unit n of
  -h_a(n) - h_b(-n), by a dense search of directions and Nelder-Mead;
* normals: the finite-difference gradient of the gap w.r.t. translating b.
"""

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from softrigid.errors import DesignError
from softrigid.geometry import (
    Box, Capsule, ConvexMesh, Cylinder, Plane, Sphere, centroid, distance, distances, inertia, method, volume,
)

trimesh = pytest.importorskip("trimesh")

# ----------------------------------------------------------------------------- references


def pose(rng, spread):
    g = np.eye(4)
    g[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    g[:3, 3] = rng.normal(size=3) * spread
    return g


def world(v, g):
    return np.asarray(v) @ g[:3, :3].T + g[:3, 3]


def minkowski_sd(va, vb):
    """Signed distance and normal (a to b) of hull(va) and hull(vb): the origin against hull{a - b}."""
    d = (va[:, None, :] - vb[None, :, :]).reshape(-1, 3)
    hull = ConvexHull(d)
    offsets, normals = hull.equations[:, 3], hull.equations[:, :3]
    if np.all(offsets < 0):  # overlapping: the nearest facet
        i = int(np.argmax(offsets))
        return float(offsets[i]), normals[i]
    tri = d[hull.simplices]
    closest = trimesh.triangles.closest_point(tri, np.zeros((len(tri), 3)))
    dist = np.linalg.norm(closest, axis=1)
    i = int(np.argmin(dist))
    return float(dist[i]), -closest[i] / dist[i]


def box_vertices(size):
    return trimesh.creation.box(extents=size).vertices


def prism_vertices(radius, length, angles, circumscribed):
    """A prism on the polygon through ``angles`` (inscribed), or on its tangents (circumscribed)."""
    if circumscribed:
        t2 = np.r_[angles, angles[0] + 2 * np.pi]
        mid, half = 0.5 * (t2[1:] + t2[:-1]), 0.5 * (t2[1:] - t2[:-1])
        r = radius / np.cos(half)
        ring = np.c_[r * np.cos(mid), r * np.sin(mid)]
    else:
        ring = np.c_[radius * np.cos(angles), radius * np.sin(angles)]
    n = len(ring)
    return np.r_[np.c_[ring, np.full(n, -length / 2)], np.c_[ring, np.full(n, length / 2)]]


def cylinder_bracket(va_world, cyl, gb, normal_guess, coarse=128, fine=16384, window=3):
    """(lower, upper) bounds of sd(A, cylinder) from circumscribed and inscribed prisms.

    The polygon is coarse everywhere and fine within ``window`` coarse steps of the
    contact angle (from ``normal_guess``); the bracket is rigorous whatever the guess,
    only its width depends on it (checked by the callers).
    """
    d = gb[:3, :3].T @ (-np.asarray(normal_guess))
    centre = math.atan2(d[1], d[0])
    w = window * 2 * np.pi / coarse
    angles = np.unique(np.mod(np.r_[np.arange(coarse) * 2 * np.pi / coarse,
                                    centre + np.arange(-w, w, 2 * np.pi / fine)], 2 * np.pi))
    inscribed = minkowski_sd(va_world, world(prism_vertices(cyl.radius, cyl.length, angles, False), gb))[0]
    circumscribed = minkowski_sd(va_world, world(prism_vertices(cyl.radius, cyl.length, angles, True), gb))[0]
    return circumscribed, inscribed


def place(a, ga, b, gb, target, iterations=8):
    """Translate b until the gap is ``target`` (Newton along the normal)."""
    gb = gb.copy()
    for _ in range(iterations):
        p = distance(a, ga, b, gb)
        gb[:3, 3] += (target - p.gap) * p.normal
    return gb


def fd_normal(a, ga, b, gb, h=1e-7):
    grad = np.zeros(3)
    for i in range(3):
        g1, g2 = gb.copy(), gb.copy()
        g1[i, 3] += h
        g2[i, 3] -= h
        grad[i] = (distance(a, ga, b, g1).gap - distance(a, ga, b, g2).gap) / (2 * h)
    return grad


def translation(p):
    g = np.eye(4)
    g[:3, 3] = p
    return g


TARGETS = (3e-3, 1e-6, 0.0, -1e-6, -2e-3)
BOX = Box((0.03, 0.02, 0.04))


def random_mesh(seed=0, n=30, scale=0.01):
    return ConvexMesh.from_points(np.random.default_rng(seed).normal(size=(n, 3)) * scale)


# ----------------------------------------------------------------------------- shapes


@pytest.mark.parametrize("build, field", [
    (lambda: Sphere(-1.0), "radius"),
    (lambda: Sphere(float("nan")), "radius"),
    (lambda: Sphere("big"), "radius"),
    (lambda: Cylinder(0.01, 0.0), "length"),
    (lambda: Capsule(0.0, 0.1), "radius"),
    (lambda: Box((0.1, -0.2, 0.3)), "size[1]"),
    (lambda: Box((0.1, 0.2)), "size"),
    (lambda: ConvexMesh(np.zeros((3, 3)), np.zeros((4, 3), int)), "vertices"),
    (lambda: ConvexMesh(box_vertices((1, 1, 1)), np.array([[0, 1, 2]] * 4)), "faces"),
    (lambda: ConvexMesh(box_vertices((1, 1, 1)), np.array([[0, 1, 99]] * 4)), "faces"),
    (lambda: ConvexMesh.from_points(np.c_[np.random.default_rng(0).normal(size=(10, 2)), np.zeros(10)]), "vertices"),
])
def test_shapes_validate_their_fields(build, field):
    with pytest.raises(DesignError) as err:
        build()
    assert err.value.field == field


def test_shapes_are_frozen_and_meshes_read_only():
    s = Sphere(0.01)
    with pytest.raises(Exception):
        s.radius = 0.02
    m = random_mesh()
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 1.0
    assert m == random_mesh() and hash(m) == hash(random_mesh())


@pytest.mark.parametrize("shape, mesh, tol", [
    (Sphere(0.02), lambda: trimesh.creation.icosphere(7, 0.02), 2e-4),
    (Cylinder(0.01, 0.05), lambda: trimesh.creation.cylinder(0.01, 0.05, sections=2048), 1e-5),
    (Capsule(0.01, 0.04), lambda: trimesh.creation.capsule(0.04, 0.01, count=[64, 64]), 3e-3),  # trimesh breaks finer
    (Box((0.01, 0.02, 0.03)), lambda: trimesh.creation.box((0.01, 0.02, 0.03)), 1e-12),
])
def test_volume_and_inertia_against_trimesh(shape, mesh, tol):
    m = mesh()
    assert volume(shape) == pytest.approx(m.volume, rel=tol)
    mass = 0.3
    expected = m.moment_inertia * mass / m.mass  # trimesh: density 1, about the centre of mass
    np.testing.assert_allclose(inertia(shape, mass), expected, rtol=tol, atol=tol * np.abs(expected).max())
    np.testing.assert_allclose(centroid(shape), m.center_mass, atol=1e-12)


def test_mesh_mass_properties_exact():
    tm = trimesh.creation.box((0.02, 0.03, 0.05))
    tm.apply_transform(pose(np.random.default_rng(3), 0.05))
    m = ConvexMesh(tm.vertices, tm.faces)
    assert volume(m) == pytest.approx(tm.volume, rel=1e-12)
    np.testing.assert_allclose(centroid(m), tm.center_mass, atol=1e-14)
    np.testing.assert_allclose(inertia(m, 2.0), tm.moment_inertia * 2.0 / tm.mass, rtol=1e-10, atol=1e-16)
    with pytest.raises(DesignError, match="no finite volume"):
        volume(Plane())


def test_mesh_from_file(tmp_path):
    tm = trimesh.creation.cylinder(0.02, 0.05, sections=64)
    path = tmp_path / "can.stl"
    tm.export(path)
    m = ConvexMesh.from_file(path)
    assert volume(m) == pytest.approx(tm.volume, rel=1e-6)  # STL holds float32
    assert ConvexMesh.from_file(path, scale=1e-3).vertices.max() == pytest.approx(tm.vertices.max() * 1e-3)
    with pytest.raises(DesignError) as err:
        ConvexMesh.from_file(tmp_path / "missing.stl")
    assert err.value.field == "file"


# ----------------------------------------------------------------------------- closed forms


def test_sphere_sphere_closed_form():
    rng = np.random.default_rng(1)
    for target in (0.01, 1e-9, 0.0, -1e-9, -0.005):
        ca, u = rng.normal(size=3) * 0.05, rng.normal(size=3)
        u /= np.linalg.norm(u)
        cb = ca + (0.02 + 0.015 + target) * u
        p = distance(Sphere(0.02), translation(ca), Sphere(0.015), translation(cb))
        assert p.gap == pytest.approx(target, abs=1e-15)
        np.testing.assert_allclose(p.normal, u, atol=1e-12)
        np.testing.assert_allclose(p.point_a, ca + 0.02 * u, atol=1e-15)
        np.testing.assert_allclose(p.point_b, cb - 0.015 * u, atol=1e-15)


def test_plane_pairs_closed_form():
    rng = np.random.default_rng(2)
    for _ in range(20):
        gp, gs = pose(rng, 0.05), pose(rng, 0.05)
        n, o = gp[:3, 2], gp[:3, 3]
        height = lambda x: (np.atleast_2d(x) - o) @ n  # noqa: E731 - signed height over the plane
        # sphere: centre height minus radius
        p = distance(Plane(), gp, Sphere(0.01), gs)
        assert p.gap == pytest.approx(height(gs[:3, 3])[0] - 0.01, abs=1e-15)
        np.testing.assert_allclose(p.normal, n, atol=1e-15)
        # box: the lowest corner
        p = distance(Plane(), gp, BOX, gs)
        assert p.gap == pytest.approx(height(world(box_vertices(BOX.size), gs)).min(), abs=1e-15)
        assert height(p.point_a)[0] == pytest.approx(0.0, abs=1e-15)
        # cylinder: lowest of the two end circles, rho = r along the steepest descent
        c, axis = gs[:3, 3], gs[:3, 2]
        radial = n - (n @ axis) * axis
        low = [height(c + s * 0.02 * axis)[0] - 0.01 * np.linalg.norm(radial) for s in (-1, 1)]
        p = distance(Plane(), gp, Cylinder(0.01, 0.04), gs)
        assert p.gap == pytest.approx(min(low), abs=1e-15)
        # swapped: the normal flips
        q = distance(Cylinder(0.01, 0.04), gs, Plane(), gp)
        assert q.gap == p.gap and np.allclose(q.normal, -p.normal)
    with pytest.raises(DesignError):
        distance(Plane(), np.eye(4), Plane(), np.eye(4))


def test_sphere_box_and_capsule_against_brute_force():
    rng = np.random.default_rng(4)
    s = Sphere(0.008)
    for target in TARGETS + (-0.009,):
        ga, gb = pose(rng, 0.0), pose(rng, 0.03)
        gb = place(BOX, ga, s, gb, target)
        p = distance(BOX, ga, s, gb)
        ref, n = minkowski_sd(world(box_vertices(BOX.size), ga), gb[:3, 3][None, :])
        assert p.gap == pytest.approx(ref - s.radius, abs=1e-12)
        cap = Capsule(0.006, 0.02)
        q = distance(s, gb, cap, ga)
        s0, s1 = world([[0, 0, -0.01], [0, 0, 0.01]], ga)
        c = gb[:3, 3]
        ref2 = np.linalg.norm(c - (s0 + np.clip((c - s0) @ (s1 - s0) / ((s1 - s0) @ (s1 - s0)), 0, 1) * (s1 - s0)))
        assert q.gap == pytest.approx(ref2 - s.radius - cap.radius, abs=1e-12)


# ----------------------------------------------------------------------------- brute force


def _check(p, ref_low, ref_high, tol):
    assert ref_low - tol <= p.gap <= ref_high + tol, (p.gap, ref_low, ref_high)
    np.testing.assert_allclose(p.point_b - p.point_a, p.gap * p.normal, atol=1e-12)
    assert np.linalg.norm(p.normal) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("target", TARGETS)
def test_box_box_brute_force(target):
    rng = np.random.default_rng(10 + TARGETS.index(target))
    other = Box((0.01, 0.025, 0.02))
    for _ in range(3):
        ga, gb = pose(rng, 0.01), pose(rng, 0.03)
        gb = place(BOX, ga, other, gb, target)
        p = distance(BOX, ga, other, gb)
        ref, n = minkowski_sd(world(box_vertices(BOX.size), ga), world(box_vertices(other.size), gb))
        _check(p, ref, ref, 1e-9)
        assert abs(p.gap - ref) < 1e-11


@pytest.mark.parametrize("target", TARGETS)
def test_box_mesh_brute_force(target):
    rng = np.random.default_rng(20 + TARGETS.index(target))
    mesh = random_mesh(5)
    for _ in range(3):
        ga, gb = pose(rng, 0.01), pose(rng, 0.03)
        gb = place(BOX, ga, mesh, gb, target)
        p = distance(BOX, ga, mesh, gb)
        ref, n = minkowski_sd(world(box_vertices(BOX.size), ga), world(mesh.vertices, gb))
        _check(p, ref, ref, 1e-9)
        assert abs(p.gap - ref) < 1e-11


@pytest.mark.parametrize("target", TARGETS)
def test_box_capsule_brute_force(target):
    rng = np.random.default_rng(30 + TARGETS.index(target))
    cap = Capsule(0.006, 0.02)
    mesh = trimesh.creation.capsule(cap.length, cap.radius, count=[64, 64])
    for _ in range(3):
        ga, gb = pose(rng, 0.01), pose(rng, 0.03)
        gb = place(BOX, ga, cap, gb, target)
        p = distance(BOX, ga, cap, gb)
        va = world(box_vertices(BOX.size), ga)
        ref, n = minkowski_sd(va, world([[0, 0, -cap.length / 2], [0, 0, cap.length / 2]], gb))
        _check(p, ref - cap.radius, ref - cap.radius, 1e-9)
        assert abs(p.gap - (ref - cap.radius)) < 1e-11
        # and the inscribed trimesh capsule: a coarse upper bound (its facets lie within 1e-5 m of the surface)
        upper, _ = minkowski_sd(va, world(mesh.vertices, gb))
        assert p.gap <= upper + 1e-12 and upper - p.gap < 1e-5


@pytest.mark.parametrize("target", TARGETS + (1e-9, -1e-9, -0.006))
def test_box_cylinder_brute_force(target):
    rng = np.random.default_rng(40 + int(abs(target) * 1e9) % 97)
    cyl = Cylinder(0.01, 0.03)
    ga, gb = pose(rng, 0.01), pose(rng, 0.03)
    gb = place(BOX, ga, cyl, gb, target)
    p = distance(BOX, ga, cyl, gb)
    low, high = cylinder_bracket(world(box_vertices(BOX.size), ga), cyl, gb, p.normal)
    assert high - low < 1e-9  # the bracket itself is tight
    _check(p, low, high, 1e-12)
    # also against the other shapes' order
    q = distance(cyl, gb, BOX, ga)
    assert q.gap == pytest.approx(p.gap, abs=1e-15)
    np.testing.assert_allclose(q.normal, -p.normal, atol=1e-12)


def test_mesh_and_capsule_cylinder_brute_force():
    rng = np.random.default_rng(50)
    cyl = Cylinder(0.012, 0.02)
    mesh = random_mesh(7)
    for target in (1e-3, 1e-7, -1e-7, -2e-3):
        ga, gb = pose(rng, 0.01), pose(rng, 0.03)
        gb = place(mesh, ga, cyl, gb, target)
        p = distance(mesh, ga, cyl, gb)
        low, high = cylinder_bracket(world(mesh.vertices, ga), cyl, gb, p.normal)
        assert high - low < 1e-9
        _check(p, low, high, 1e-12)
        cap = Capsule(0.004, 0.03)
        gb = place(cap, ga, cyl, gb, target)
        p = distance(cap, ga, cyl, gb)
        low, high = cylinder_bracket(world([[0, 0, -0.015], [0, 0, 0.015]], ga), cyl, gb, p.normal)
        _check(p, low - cap.radius, high - cap.radius, 1e-12)


def _cylinder_support(n, g, cyl):
    """Support function of a posed cylinder along the rows of n (|n x axis|: no cancellation near the axis)."""
    axis = g[:3, 2]
    return n @ g[:3, 3] + cyl.radius * np.linalg.norm(np.cross(n, axis), axis=-1) + cyl.length / 2 * np.abs(n @ axis)


def support_form_reference(a, ga, b, gb, directions=20000, starts=6):
    """max over unit n of -h_a(n) - h_b(-n): a Fibonacci grid of directions, then Nelder-Mead from the best."""
    from scipy.optimize import minimize

    i = np.arange(directions) + 0.5
    phi, theta = np.arccos(1 - 2 * i / directions), np.pi * (1 + 5**0.5) * i
    grid = np.c_[np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)]
    f = lambda n: -_cylinder_support(n, ga, a) - _cylinder_support(-n, gb, b)  # noqa: E731
    values = f(grid)
    best = -np.inf
    for k in np.argsort(-values)[:starts]:
        n0 = grid[k]
        e1 = np.cross(n0, [1, 0, 0] if abs(n0[0]) < 0.9 else [0, 1, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n0, e1)

        def unit(x):
            n = n0 + x[0] * e1 + x[1] * e2
            return n / np.linalg.norm(n)

        r = minimize(lambda x: -f(unit(x)[None])[0], [0.0, 0.0], method="Nelder-Mead",
                     options=dict(xatol=1e-13, fatol=1e-17, maxiter=4000, initial_simplex=[[0, 0], [0.02, 0], [0, 0.02]]))
        best = max(best, -r.fun)
    return best


def test_cylinder_cylinder_against_the_support_form():
    """Two cylinders: no polytope to brute-force; the signed distance is max_n -h_a(n) - h_b(-n), found
    here by a dense search of directions and a local optimiser (independent of the candidates)."""
    a, b = Cylinder(0.01, 0.03), Cylinder(0.015, 0.01)
    rng = np.random.default_rng(70)
    for target in (2e-3, 1e-6, 0.0, -1e-6, -1e-3, -4e-3) * 2:
        ga, gb = pose(rng, 0.0), pose(rng, 0.03)
        gb = place(a, ga, b, gb, target)
        p = distance(a, ga, b, gb)
        assert p.gap == pytest.approx(support_form_reference(a, ga, b, gb), abs=1e-12)
        np.testing.assert_allclose(p.point_b - p.point_a, p.gap * p.normal, atol=1e-12)
    # parallel axes side by side, and coaxial end to end
    g = translation([0.03, 0.0, 0.0])
    assert distance(a, np.eye(4), b, g).gap == pytest.approx(0.005, abs=1e-15)
    g = translation([0.0, 0.0, 0.025])
    p = distance(a, np.eye(4), b, g)
    assert p.gap == pytest.approx(0.005, abs=1e-15) and np.allclose(p.normal, [0, 0, 1])


# ----------------------------------------------------------------------------- normals


@pytest.mark.parametrize("pair", [
    (BOX, Cylinder(0.01, 0.03)), (BOX, Box((0.01, 0.02, 0.03))), (BOX, Capsule(0.005, 0.02)), (BOX, Sphere(0.01)),
    (Cylinder(0.01, 0.03), Sphere(0.01)), (Plane(), Cylinder(0.01, 0.03)), (BOX, random_mesh(2)),
    (Capsule(0.004, 0.02), Capsule(0.006, 0.01)), (random_mesh(3), Cylinder(0.015, 0.01)),
    (Cylinder(0.01, 0.03), Cylinder(0.015, 0.01)),
])
def test_normal_is_the_gradient_of_the_gap(pair):
    a, b = pair
    rng = np.random.default_rng(60)
    for target in (2e-3, -1e-3):
        for _ in range(3):
            ga, gb = pose(rng, 0.0), pose(rng, 0.03)
            gb = place(a, ga, b, gb, target)
            p = distance(a, ga, b, gb)
            np.testing.assert_allclose(fd_normal(a, ga, b, gb), p.normal, atol=1e-6)


def test_gap_and_normal_continuous_through_contact():
    """A box face sliding into a cylinder's side: the gap passes 0 linearly, the normal stays put."""
    cyl = Cylinder(0.01, 0.03)
    gc = np.eye(4)
    gc[:3, :3] = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # axis along world y
    rows = []
    for x in np.linspace(-1e-6, 1e-6, 21):
        gbx = translation([0.015 + 0.01 + x, 0.001, 0.002])
        rows.append(distance(cyl, gc, BOX, gbx))
    gaps = np.array([r.gap for r in rows])
    np.testing.assert_allclose(gaps, np.linspace(-1e-6, 1e-6, 21), atol=1e-15)
    for r in rows:
        np.testing.assert_allclose(r.normal, [1.0, 0.0, 0.0], atol=1e-12)


def test_distances_batch_and_method():
    pairs = [(Sphere(0.01), np.eye(4), Sphere(0.01), translation([0.05, 0, 0])),
             (BOX, np.eye(4), Cylinder(0.01, 0.02), translation([0.0, 0.0, 0.05]))]
    out = distances(pairs)
    assert [round(p.gap, 12) for p in out] == [0.03, 0.02]
    assert method(Sphere(1), Box((1, 1, 1))) == "closed form" and method(BOX, BOX) == "coal"
    assert method(Cylinder(1, 1), BOX) == "exact candidates" == method(Cylinder(1, 1), Cylinder(1, 2))
    with pytest.raises(DesignError) as err:
        distance(Sphere(1), np.eye(3), Sphere(1), np.eye(4))
    assert err.value.field == "pose_a"
