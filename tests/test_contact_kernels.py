"""The compiled parts of the contact solver against the interpreted code they replace
(issue 9, speed): point gaps, the face polish, the linear solve, contact detection with
its culling bounds and its reuse from one step to the next.

Each compiled kernel runs the same formulas as an interpreted one that the other contact
tests check against independent references (tests/test_geometry.py: brute force;
tests/test_contact.py: the SLSQP energy minimum); here they must agree to round-off.
"""

import numpy as np

from softrigid.contact import BodyKind
from softrigid.contact.load import Pull, StepLoad
import pytest
from scipy.spatial.transform import Rotation

import _contact_internals as C
from _contact_internals import POINT_RADIUS, gauss_solve, point_jacobian
from softrigid.analysis.grasping import close_on, solver_for
from softrigid.geometry import Box, Capsule, Cylinder, Sphere, distance
from softrigid.geometry.points import point_gap, primitive
from softrigid.io.scene import load_scene

SHAPES = [Sphere(0.02), Box((0.03, 0.02, 0.05)), Cylinder(0.0425, 0.1), Capsule(0.01, 0.04)]


def _pose(rng):
    g = np.eye(4)
    g[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    g[:3, 3] = rng.uniform(-0.02, 0.02, 3)
    return g


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_point_gap_equals_the_interpreted_closed_forms(shape):
    """Points inside and outside: gap, b's witness point and the normal as distance() of a
    small ball (the same closed forms in numpy); round-off only, 1e-12 m and 1e-9 on
    the unit normal (far below the 1e-9 m the contact solver resolves)."""
    rng = np.random.default_rng(1)
    kind, dims = primitive(shape)
    for _ in range(200):
        g = _pose(rng)
        c = g[:3, 3] + rng.uniform(-0.08, 0.08, 3)
        ball = Sphere(POINT_RADIUS)
        at = np.eye(4)
        at[:3, 3] = c
        ref = distance(ball, at, shape, g)
        pb, n = np.empty(3), np.empty(3)
        gap = point_gap(kind, dims, np.ascontiguousarray(g[:3, :3]), np.ascontiguousarray(g[:3, 3]), c,
                        POINT_RADIUS, pb, n)
        assert abs(gap - ref.gap) < 1e-12
        assert np.allclose(pb, ref.point_b, rtol=0, atol=1e-12)
        assert np.allclose(n, ref.normal, rtol=0, atol=1e-9)


def _compiled_polish(box, ga, sb, gb, point, normal, iterations=4):
    """The kernel polish_line on the same inputs as contact._polish (the face direction
    t = z x n in the box's frame, the point in it)."""
    from _contact_internals import polish_line

    rot, origin = ga[:3, :3], ga[:3, 3]
    t_local = rot.T @ np.cross(ga[:3, 2], normal)
    t_local /= np.linalg.norm(t_local)
    kind, dims = primitive(sb)
    out = np.empty(3)
    polish_line(kind, dims, np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]),
                np.ascontiguousarray(rot), np.ascontiguousarray(origin), primitive(box)[1], t_local,
                rot.T @ (point - origin), iterations, out)
    return out


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_compiled_polish_equals_the_interpreted_one(shape):
    """A phalanx face (a box) near each primitive: the compiled polish lands on the point
    of the interpreted one. Their Newton steps on finite differences differ only by
    round-off, which can move a stopping test by one iteration: within 1e-9 m, the
    polish's own resolution (its steps stop below 1e-3 of the 1e-5*half difference step)."""
    rng = np.random.default_rng(2)
    box = Box((0.03, 0.014, 0.015))
    for _ in range(40):
        ga = _pose(rng)
        gb = ga.copy()
        # the primitive just off the box's +y face, in the face's plane of motion
        gb[:3, 3] = ga[:3, :3] @ np.array([rng.uniform(-0.01, 0.01), 0.007 + 0.03, 0.0]) + ga[:3, 3]
        prox = distance(box, ga, shape, gb)
        fast = _compiled_polish(box, ga, shape, gb, prox.point_a, prox.normal)
        slow = C._polish(box, ga, shape, gb, prox.point_a, prox.normal)
        if isinstance(shape, Box):
            # box on box: the gap along the face is piecewise linear (an edge or a face of b
            # nearest), so the minimiser need not be unique: the gaps agree instead
            gaps = [C._point_distance(p, shape, gb).gap for p in (fast, slow)]
            assert abs(gaps[0] - gaps[1]) < 1e-10
        else:
            assert np.allclose(fast, slow, rtol=0, atol=1e-9)


def _contact_reference(sa, ga, sb, gb, side, prox, iterations=4):
    """contact._contact of a box and a primitive as it was written in numpy: the polish,
    the probe ball's gap, then the face normal inside a face of the box."""
    z = ga[:3, 2]
    point = prox.point_a - float(z @ (prox.point_a - ga[:3, 3])) * z + side * C._half_width(sa) * z
    point = _compiled_polish(sa, ga, sb, gb, point, prox.normal, iterations)
    edge = C._point_distance(point, sb, gb)
    normal = edge.normal
    rot = ga[:3, :3]
    local = rot.T @ (point - ga[:3, 3])
    half = sa.half
    n_local = rot.T @ normal
    i = int(np.argmax(np.abs(n_local)))
    others = [j for j in range(3) if j != i and j != 2]
    if abs(local[i]) >= half[i] * (1 - 1e-9) and all(abs(local[j]) < half[j] * (1 - 1e-9) for j in others):
        normal = float(np.sign(n_local[i])) * rot[:, i]
    return edge.gap, point, edge.point_b, normal


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_compiled_box_contact_equals_the_numpy_one(shape):
    """_contact of a phalanx face (a box) and each primitive, through the one compiled call
    (box_contact: polish, point gap, face normal), against the numpy steps it replaced:
    round-off only (gaps to 1e-12 m; points and normals to 1e-9, the polish's resolution:
    round-off can move its stopping test by one step), at both ends of a line and at the
    closest points, with the box's face normal found inside a face often. (The same numbers
    in paper_power_cylinder's closing: its records to ~1e-10.)"""
    rng = np.random.default_rng(4)
    box = Box((0.03, 0.014, 0.015))
    faces = 0
    for _ in range(40):
        ga = _pose(rng)
        gb = ga.copy()
        gb[:3, 3] = ga[:3, :3] @ np.array([rng.uniform(-0.02, 0.02), 0.007 + 0.03, rng.uniform(-0.003, 0.003)]) \
            + ga[:3, 3]
        prox = distance(box, ga, shape, gb)
        for side in (-1, 0, 1):
            out = C._contact(box, ga, shape, gb, side, prox)
            gap, pa, pb, n = _contact_reference(box, ga, shape, gb, side, prox)
            if side == 0 and gap > prox.gap + 1e-9:
                gap, pa, pb, n = prox.gap, prox.point_a, prox.point_b, prox.normal
            assert abs(out.gap - gap) < 1e-12
            # box on box: the gap along the face is flat where faces are parallel, so round-off
            # moves the minimiser along it (as in the polish's test): the gaps agree instead
            pairs = ((out.normal, n),) if isinstance(shape, Box) else ((out.point_a, pa), (out.point_b, pb),
                                                                         (out.normal, n))
            for u, v in pairs:
                assert np.allclose(u, v, rtol=0, atol=1e-9)
            faces += bool(np.isclose(np.abs(ga[:3, :3].T @ out.normal).max(), 1.0, rtol=0, atol=1e-15))
    assert faces >= 20


@pytest.mark.parametrize("shape", [s for s in SHAPES if not isinstance(s, Box)], ids=lambda s: type(s).__name__)
def test_compiled_face_contact_equals_the_interpreted_one(shape):
    """face_contact (a line contact's end from its point on a phalanx face, carried by the
    phalanx) against the interpreted steps it replaced in ContactProblem's contacts: the
    face point and normal to the world, _contact from them (8 Newton steps), and the test
    of the point still inside that face along its length. Round-off only: gaps to 1e-12 m,
    points and normals to 1e-9 (the polish's resolution, as box_contact's test), the
    inside flag the same (but within 1e-13 m of its threshold, 1.5e-11 m inside the face's
    end: a point clipped to the end is outside on both sides)."""
    from _contact_internals import face_contact

    rng = np.random.default_rng(9)
    box = Box((0.03, 0.014, 0.015))
    kind, dims = primitive(shape)
    inside_seen = outside_seen = 0
    for _ in range(40):
        ga = _pose(rng)
        gb = ga.copy()
        gb[:3, 3] = ga[:3, :3] @ np.array([rng.uniform(-0.03, 0.03), 0.007 + 0.03, rng.uniform(-0.003, 0.003)]) \
            + ga[:3, 3]
        axis = np.array([0.0, 1.0, 0.0])  # the pad: the face toward b
        face_point = np.array([rng.uniform(-0.015, 0.015), 0.007, rng.uniform(-0.0075, 0.0075)])
        for side in (-1, 1):
            start = ga[:3, :3] @ face_point + ga[:3, 3]
            ref = C._contact(box, ga, shape, gb, side, C.Proximity(float("nan"), start, start, ga[:3, :3] @ axis),
                             iterations=8)
            along = abs(float(ga[:3, 0] @ (ref.point_a - ga[:3, 3])))
            pa, pb, n = np.empty(3), np.empty(3), np.empty(3)
            gap, inside = face_contact(kind, dims, np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]),
                                       np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(ga[:3, 3]), box.half,
                                       face_point, axis, float(side), 8, pa, pb, n)
            assert abs(gap - ref.gap) < 1e-12
            for u, v in ((pa, ref.point_a), (pb, ref.point_b), (n, ref.normal)):
                assert np.allclose(u, v, rtol=0, atol=1e-9)
            if abs(along - 0.015 * (1 - 1e-9)) > 1e-13:
                assert inside == (along < 0.015 * (1 - 1e-9))
                inside_seen += inside
                outside_seen += not inside
    assert inside_seen >= 10 and outside_seen >= 5


def test_compiled_point_jacobian_equals_numpy():
    """A point's velocity Jacobian v + w x p from a spatial Jacobian (6, k): the kernel
    against numpy's cross product of each column (round-off only)."""
    rng = np.random.default_rng(5)
    for k in (1, 7, 12):
        spatial, point = rng.standard_normal((6, k)), rng.uniform(-0.1, 0.1, 3)
        out = np.empty((3, k))
        point_jacobian(spatial, point, out)
        ref = spatial[3:] + np.cross(spatial[:3].T, point).T
        assert np.allclose(out, ref, rtol=0, atol=1e-15)


def test_compiled_gauss_solve_equals_lapack():
    """The Newton system's solve: against numpy's LAPACK on a random well-conditioned
    system of a grasp's size (cond ~ 1e2: agreement to 1e-12 relative)."""
    rng = np.random.default_rng(3)
    n = 91
    a = rng.standard_normal((n, n)) + 10 * np.eye(n)
    b = rng.standard_normal(n)
    out = np.empty(n)
    assert gauss_solve(a, b, np.empty((n, n + 1)), out)
    assert np.allclose(out, np.linalg.solve(a, b), rtol=1e-12, atol=1e-12)
    assert not gauss_solve(np.zeros((3, 3)), np.ones(3), np.empty((3, 4)), np.empty(3))


def _brute_force(problem, x, margin):
    """Every pair of the problem closer than ``margin``, by distance() alone (no culling)."""
    qs, u, _ = problem.split(x)
    states = [C.forward(c, q) for c, q in zip(problem.chains, qs)]
    solids = problem.with_poses(problem.solid_poses(u))
    geo = problem._geometry(states, solids)
    near = set()
    for a, b in problem._pairs():
        sa, ga = geo[id(a)]
        sb, gb = geo[id(b)]
        if distance(sa, ga, sb, gb).gap <= margin:
            near.add((a.kind, a.finger, a.label, a.element, b.kind, b.finger, b.label))
    return near


@pytest.mark.parametrize("scene", ["paper_power_cylinder", "paper_pinch_cube"])
def test_culled_detection_finds_every_pair_the_brute_force_finds(scene):
    """Along a closing, detection (bounding spheres, then point-to-primitive bounds) keeps
    exactly the pairs within the margin that distance() over all pairs finds (wider
    margins too, so that pairs well inside the bounds are exercised)."""
    sc = load_scene(scene)
    solver = solver_for(sc)
    solver.hold(True)
    p = solver.problem
    for t in np.linspace(sc.motor.tension_max / 8, sc.motor.tension_max, 8):
        assert solver.step(tensions=sc.gripper.tensions(t)).converged
        x = np.concatenate(solver.q + [np.zeros(p.n_u)])
        for margin in (p.options.margin, 0.02, 0.05):
            found = {(c.a.kind, c.a.finger, c.a.label, c.a.element, c.b.kind, c.b.finger, c.b.label)
                     for c in p.detect(x, margin)}
            assert found == _brute_force(p, x, margin)


def test_candidates_found_after_a_step_are_those_a_fresh_detection_finds():
    """The scan at the end of a step (the overlap check) is reused as the next step's
    candidates: it equals a detection at the start of that step, point for point."""
    sc = load_scene("paper_power_cylinder")
    solver, grasp = close_on(sc, tension_max=6.0, steps=12)
    assert grasp.converged and grasp.steps[-1].contacts
    p = solver.problem
    signature, reused = solver._detected
    assert signature == solver._signature()
    fresh = p.detect(np.concatenate(solver.q + [np.zeros(p.n_u)]), p.options.margin)
    assert [C._key(c) for c in reused] == [C._key(c) for c in fresh]
    for a, b in zip(reused, fresh):
        for name in ("start_a", "start_b", "local_a", "local_b", "normal", "tangents"):
            assert np.array_equal(getattr(a, name), getattr(b, name))
    solver.hold(False)  # the set of pairs changes with what is fixed: the reuse is off
    assert solver._detected[0] != solver._signature()


@pytest.mark.parametrize("a", SHAPES, ids=lambda s: type(s).__name__)
@pytest.mark.parametrize("b", SHAPES, ids=lambda s: type(s).__name__)
def test_separating_axis_bound_never_exceeds_the_distance(a, b):
    """The culling bound is a lower bound of the exact signed distance (distance():
    closed forms, the exact polytope-cylinder search, coal), apart and overlapping; and it
    is tight along a face normal (a sphere straight off a box face: the bound is the gap).
    Slack 1e-9 m: coal's GJK/EPA tolerance on the pairs it computes."""
    rng = np.random.default_rng(4)
    for _ in range(60):
        ga, gb = _pose(rng), _pose(rng)
        gb[:3, 3] = ga[:3, 3] + rng.uniform(-0.12, 0.12, 3)
        exact = distance(a, ga, b, gb).gap
        bound = C._separation(a, ga, b, gb)
        assert bound <= exact + 1e-9
    box, ball = Box((0.02, 0.02, 0.02)), Sphere(0.005)
    g = np.eye(4)
    g[:3, 3] = (0.0, 0.03, 0.0)
    assert abs(C._separation(box, np.eye(4), ball, g) - 0.015) < 1e-15


def _primitive_bodies(rng, count=12):
    """Random bodies for the culling kernels: primitives of SHAPES (and a body that is not
    one, kind -1) at random poses: kinds (B,), dims (B, 3), rots (B, 3, 3), origins (B, 3), and
    the shapes and poses (None for the non-primitive)."""
    kinds, dims = np.full(count, -1, dtype=np.int64), np.zeros((count, 3))
    rots, origins, shapes, poses = np.zeros((count, 3, 3)), np.zeros((count, 3)), [], []
    for i in range(count):
        g = _pose(rng)
        g[:3, 3] = rng.uniform(-0.08, 0.08, 3)
        shape = SHAPES[i % len(SHAPES)] if i % 5 != 4 else None
        shapes.append(shape)
        poses.append(g)
        if shape is not None:
            kinds[i], dims[i] = primitive(shape)
            rots[i], origins[i] = g[:3, :3], g[:3, 3]
    return kinds, dims, rots, origins, shapes, poses


def test_compiled_sphere_bounds_equal_the_per_pair_bounds():
    """sphere_bounds over all pairs at once against the rule it replaces, per pair in
    Python (``ContactProblem._bound``: point_gap of one body's sphere centre to the other
    if that is a primitive, less the radius, b's side first): the same flags (the same
    compiled point gap on the same numbers: no tolerance). And the culling is safe: no pair
    it removes has an exact distance() within the limit."""
    from _contact_internals import sphere_bounds

    rng = np.random.default_rng(7)
    kinds, dims, rots, origins, shapes, poses = _primitive_bodies(rng)
    n = len(kinds)
    centres = np.array([g[:3, 3] for g in poses])
    radii = rng.uniform(0.0, 0.03, n)
    ends = np.array([(i, j) for i in range(n) for j in range(n) if i != j], dtype=np.int64)
    pairs = np.arange(len(ends))[rng.random(len(ends)) < 0.8]
    wb, wn = np.empty(3), np.empty(3)
    culled = 0
    for limit in (0.0, 0.002, 0.02):
        keep = np.empty(len(pairs), dtype=np.bool_)
        sphere_bounds(pairs, ends, centres, radii, kinds, dims, rots, origins, limit, keep)
        for k, p in enumerate(pairs):
            i, j = ends[p]

            def bound(body, point):
                if kinds[body] < 0:
                    return -np.inf
                return point_gap(kinds[body], dims[body], rots[body], origins[body], point, 0.0, wb, wn)

            expected = not (bound(j, centres[i]) - radii[i] > limit or bound(i, centres[j]) - radii[j] > limit)
            assert bool(keep[k]) == expected
            if not keep[k]:
                culled += 1
                # each body inside its sphere: a ball of that radius about the centre
                for body, other in ((i, j), (j, i)):
                    if kinds[other] >= 0:
                        ball = Sphere(max(radii[body], 1e-6))
                        at = np.eye(4)
                        at[:3, 3] = centres[body]
                        gap = distance(ball, at, shapes[other], poses[other]).gap
                        assert gap > limit - 1e-6 or bound(other, centres[body]) - radii[body] <= limit
    assert 0 < culled


def test_compiled_separations_equal_the_per_pair_separation():
    """separations over all pairs at once against contact._separation of each pair (the
    same compiled separating-axis bound on the same numbers: equal, no tolerance); -inf
    where a body is not a primitive."""
    from _contact_internals import separations

    rng = np.random.default_rng(8)
    kinds, dims, rots, origins, shapes, poses = _primitive_bodies(rng)
    n = len(kinds)
    ends = np.array([(i, j) for i in range(n) for j in range(i + 1, n)], dtype=np.int64)
    pairs = np.arange(len(ends))[::-1].copy()
    out = np.empty(len(pairs))
    separations(pairs, ends, kinds, dims, rots, origins, out)
    for k, p in enumerate(pairs):
        i, j = ends[p]
        if shapes[i] is None or shapes[j] is None:
            assert out[k] == -np.inf
        else:
            assert out[k] == C._separation(shapes[i], poses[i], shapes[j], poses[j])
    assert np.isfinite(out).sum() > len(out) // 2


@pytest.mark.parametrize("dx", [0.0, -0.004])
def test_line_contact_ends_without_a_distance_equal_those_with_it(dx):
    """Inside a step, the ends of a phalanx face's line contact on the cylinder are
    polished from the detection's point carried by the phalanx, not from a new distance:
    at every solved step of a closing (centred, and off-centre, where one finger touches
    first and the contact slides along its face), both give the same points and gaps,
    within the polish's resolution (its Newton steps stop below ~1.5e-10 m)."""
    sc = load_scene("paper_power_cylinder")
    if dx:
        from tests.test_grasping import off_centre_scene
        sc = off_centre_scene(dx)
    solver = solver_for(sc)
    solver.hold(True)
    p = solver.problem
    checked = 0
    for t in np.linspace(0.5, 12.0, 24):
        assert solver.step(tensions=sc.gripper.tensions(t)).converged
        x = solver._x(p.candidates, solver._held_load())
        qs, u, _ = p.split(x)
        states = [C.forward(c, q) for c, q in zip(p.chains, qs)]
        geo = p._geometry(states, p.with_poses(p.solid_poses(u)))
        for cand in p.candidates:
            if cand.side == 0 or cand.face_a is None:
                continue
            sa, ga = geo[id(cand.a)]
            sb, gb = geo[id(cand.b)]
            fast, slow = geo.contact(cand), C._contact(sa, ga, sb, gb, cand.side)
            assert np.allclose(fast.point_a, slow.point_a, rtol=0, atol=1e-9)
            assert abs(fast.gap - slow.gap) < 1e-12 and np.allclose(fast.normal, slow.normal, rtol=0, atol=1e-9)
            checked += 1
    assert checked >= 60  # four line ends from the first touch (about 2 N) on


def _contact_rows_reference(row, gap, lam, slip, n, tangents, rho, comp, friction, ja, cols_a, jb, cols_b, mja,
                            mcols_a, mjb, mcols_b, size):
    """Alart-Curnier's rows of one contact as they were written in numpy (whole rows)."""
    r, a = np.zeros(size), np.zeros((size, size))
    lam_n, lam_t = lam[0], lam[1:]
    gap_rows = np.zeros(size)
    gap_rows[cols_b] += n @ jb
    gap_rows[cols_a] -= n @ ja
    if lam_n - rho * (gap + comp * lam_n) > 0.0:
        r[row] = rho * (gap + comp * lam_n)
        a[row] = rho * gap_rows
        a[row, row] += rho * comp
    else:
        r[row] = lam_n
        a[row, row] = 1.0
    slip_rows = np.zeros((2, size))
    slip_rows[:, mcols_b] += tangents @ mjb
    slip_rows[:, mcols_a] -= tangents @ mja
    z = lam_t - rho * (slip + comp * lam_t)
    bound = friction * max(lam_n, 0.0)
    nz = float(np.linalg.norm(z))
    t_rows = slice(row + 1, row + 3)
    if bound <= 0.0:
        r[t_rows] = lam_t
        a[t_rows, t_rows] = np.eye(2)
    elif nz <= bound:
        r[t_rows] = rho * (slip + comp * lam_t)
        a[t_rows] = rho * slip_rows
        a[t_rows, t_rows] += rho * comp * np.eye(2)
    else:
        e = z / nz
        r[t_rows] = lam_t - bound * e
        dz = np.zeros((2, size))
        dz[:, t_rows] = np.eye(2)
        dz -= rho * slip_rows
        dz[:, t_rows] -= rho * comp * np.eye(2)
        de = (np.eye(2) - np.outer(e, e)) / nz @ dz
        a[t_rows, t_rows] += np.eye(2)
        a[t_rows] -= bound * de
        if lam_n > 0.0:
            a[t_rows, row] -= friction * e
    return r, a


@pytest.mark.parametrize("case", ["open", "no friction", "stick", "slip"])
def test_compiled_contact_rows_equal_the_interpreted_ones(case):
    """A contact's record (contact_record: its gap and slip and their rows) and the law's rows
    from it (law_rows: the complementarity rows of _evaluate) against the numpy rows, to
    round-off, on every branch; a finger's columns on one side, a free solid's or none on the other."""
    from _contact_internals import contact_record, law_rows

    rng = np.random.default_rng(7)
    size, row = 30, 24
    rho, comp = 1e4, 1e-9
    for trial in range(20):
        gap = {"open": 1e-4}.get(case, -1e-6 * rng.uniform(0.1, 1.0))
        lam = np.array([rng.uniform(0.1, 2.0), *rng.normal(scale=0.3, size=2)])
        slip = rng.normal(scale={"stick": 1e-9, "slip": 1e-3}.get(case, 1e-6), size=2)
        friction = 0.0 if case == "no friction" else (0.5 if case == "stick" else 0.1)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        tangents = C._tangents(n)
        ja, jb, mja, mjb = (rng.normal(size=(3, 9)), rng.normal(size=(3, 4)) if trial % 2 else np.zeros((3, 0)),
                            rng.normal(size=(3, 9)), rng.normal(size=(3, 4)) if trial % 2 else np.zeros((3, 0)))
        cols_a, cols_b = slice(3, 12), slice(18, 18 + jb.shape[1])
        want_r, want_a = _contact_rows_reference(row, gap, lam, slip, n, tangents, rho, comp, friction, ja, cols_a,
                                                 jb, cols_b, mja, cols_a, mjb, cols_b, size)
        r, a = np.zeros(size), np.zeros((size, size))
        values, rows = np.zeros((1, 3)), np.zeros((1, 3, row))
        contact_record(0, gap, slip, n, tangents, ja, cols_a.start, jb, cols_b.start, mja, cols_a.start, mjb,
                       cols_b.start, values, rows)
        x = np.zeros(size)
        x[row:row + 3] = lam
        law_rows(row, values, rows, x, rho, comp, friction, r, a)
        assert np.allclose(r, want_r, rtol=0, atol=1e-12 * np.abs(want_r).max())
        assert np.allclose(a, want_a, rtol=0, atol=1e-12 * np.abs(want_a).max())
        assert np.array_equal(a != 0.0, want_a != 0.0)


def _rolling_reference(rho, t, n, force_b, ja, cols_a, jb, cols_b, wa, wcols_a, wb, wcols_b, size):
    """The rolling terms of ContactProblem._rolling and its turning normal, as they were
    written in numpy (whole rows)."""
    a = np.zeros((size, size))
    ds = np.zeros(size)
    nt = np.cross(n, t)
    ds[cols_b] += t @ jb
    ds[cols_a] -= t @ ja
    ds[wcols_b] += rho * (nt @ wb)
    ds[wcols_a] -= rho * (nt @ wa)
    for (wcols, w), sign in (((wcols_a, wa), -1.0), ((wcols_b, wb), 1.0)):
        if sign > 0.0 and rho == 0.0:
            continue
        moment = np.cross(t, sign * force_b)
        if w.shape[1]:
            a[wcols] += np.outer(w.T @ moment, ds)
    lam_n = float(force_b @ n)
    skew = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    if wa.shape[1]:
        if ja.shape[1]:
            a[cols_a, wcols_a] += ja.T @ (lam_n * skew) @ wa
        if jb.shape[1]:
            a[cols_b, wcols_a] -= jb.T @ (lam_n * skew) @ wa
    return a


@pytest.mark.parametrize("other", ["finger", "free solid", "fixed solid", "corner"])
def test_compiled_rolling_rows_equal_the_interpreted_ones(other):
    """rolling_rows (the rolling kinematics' and turning normal's terms of _rolling) against
    the numpy terms, to round-off: a finger's box rolling on another finger, a free or a
    fixed solid, or on a corner (rho = 0)."""
    from _contact_internals import rolling_rows

    rng = np.random.default_rng(11)
    size = 40
    for _ in range(10):
        rho = 0.0 if other == "corner" else rng.uniform(0.005, 0.05)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        t = np.cross(rng.normal(size=3), n)
        t /= np.linalg.norm(t)
        force_b = rng.normal(size=3)
        ja, wa = rng.normal(size=(3, 12)), rng.normal(size=(3, 12))
        cols_a = slice(2, 14)
        width = {"finger": 12, "free solid": 4, "fixed solid": 0, "corner": 12}[other]
        jb, wb = rng.normal(size=(3, width)), rng.normal(size=(3, width))
        cols_b = slice(20, 20 + width) if width else slice(0, 0)
        want = _rolling_reference(rho, t, n, force_b, ja, cols_a, jb, cols_b, wa, cols_a, wb, cols_b, size)
        a = np.zeros((size, size))
        rolling_rows(rho, t, n, force_b, ja, cols_a.start, jb, cols_b.start, wa, cols_a.start, wb, cols_b.start, a)
        assert np.allclose(a, want, rtol=0, atol=1e-12 * np.abs(want).max())
        assert np.array_equal(a != 0.0, want != 0.0)


def _fast_and_interpreted(solver, base, rng, moved: int, trials: int = 8, load=None):
    """The residual and Jacobian of a contact problem ``p`` with the compiled contacts (a
    call per contact: ``fast`` on, ``fused`` off) and with the interpreted steps (``fast``
    off), asserted equal to round-off (1e-12 of the largest entry: the same sums, in another
    order), at ``base`` (its unknowns) and around it: the first ``moved`` unknowns moved by
    ~1e-5, the multipliers drawn so that the contacts open, stick and slip; and the whole
    evaluation in one call (``fused`` on: evaluate_common, where it takes the candidates)
    equal to both the same way; the contacts' records (gaps, slips and their rows) too.
    ``load``: the step's loads (default: the solver's state held). Yields each trial's
    unknowns, residual and Jacobian (the calls per contact)."""
    p = solver.problem
    load = solver._held_load() if load is None else load
    for trial in range(trials):
        x = base.copy()
        if trial:
            x[:moved] += rng.normal(0.0, 1e-5, moved)
            lam = x[p.n_q + p.n_u:p.n_q + p.n_u + 3 * len(p.candidates)].reshape(-1, 3)
            lam[:, 0] = rng.uniform(-0.5, 2.0, len(lam))
            lam[:, 1:] = rng.normal(0.0, 0.5, (len(lam), 2))
        out = []
        for fast, fused in ((False, False), (True, False), (True, True)):
            p.fast, p.fused = fast, fused
            size = p.size(load)
            r, a, data = np.zeros(size), np.zeros((size, size)), p.data(load)
            p._evaluate(data, x, 0.7, r, a)
            out.append((r, a, data))
        p.fast, p.fused = True, True
        (r0, a0, d0), (r1, a1, d1), (r2, a2, d2) = out
        for r, a, d in ((r1, a1, d1), (r2, a2, d2)):
            # round-off of sums of terms of order one (N, N*m, rho m): at a converged state the
            # residual itself is ~1e-13, so not a scale of its own round-off
            assert np.allclose(r, r0, rtol=0, atol=1e-12 * max(1.0, np.abs(r0).max()))
            assert np.allclose(a, a0, rtol=0, atol=1e-12 * np.abs(a0).max())
            assert np.allclose(d.values, d0.values, rtol=0, atol=1e-15)
            assert np.allclose(d.rows, d0.rows, rtol=0, atol=1e-12 * max(float(np.abs(d0.rows).max()), 1e-300))
        yield x, r1, a1


@pytest.mark.parametrize("scene", ["paper_power_cylinder", "paper_pinch_cube"])
def test_compiled_finger_contact_equals_the_interpreted_evaluation(scene):
    """A contact problem's residual and Jacobian with the contacts of a finger on a fixed
    solid in one compiled call each (finger_contact) against the interpreted steps
    (ContactProblem.fast off), at states of a closing and around them, with multipliers
    that open, stick and slip the contacts and with the probe's rows: round-off only (1e-12
    of the largest entry: the same sums, in another order)."""
    sc = load_scene(scene)
    solver, grasp = close_on(sc, tension_max=sc.motor.tension_max, steps=12)
    assert grasp.converged
    p = solver.problem
    fast = [c for c in p.candidates if c.a.kind != BodyKind.SOLID and c.b.kind == BodyKind.SOLID and c.b.solid not in p.free]
    assert fast and len(fast) == len(p.candidates)
    rolled = 0
    for x, _, _ in _fast_and_interpreted(solver, solver._x(p.candidates, solver._held_load()), np.random.default_rng(11), p.n_q):
        geo = p._geometry([p.kinematics(f, q) for f, q in enumerate(p.split(x)[0])], p.solids)
        for cand in p.candidates:
            sa, ga = geo[id(cand.a)]
            sb, gb = geo[id(cand.b)]
            rolled += C._roll(sa, ga, sb, gb, geo.contact(cand))[1] is not None
    assert rolled > 0 or scene == "paper_pinch_cube"


def test_compiled_joint_pieces_equal_the_interpreted_bodies():
    """joint_pieces (every joint piece's box of a finger in one call) against
    contact._body_geometry of each piece, at states of a closing and at random strains: the
    same compiled cross-section and the same float operations on the chord, so the same
    numbers (no tolerance: the closings' records were checked bit for bit). And link_boxes
    (every phalanx's box of a finger in one call) against _body_geometry of each phalanx: the
    same box, and its pose within 1e-15 (the 4 x 4 product of the tip and the frame's offset,
    summed in another order; the same steps after it)."""
    from _contact_internals import joint_pieces, link_boxes

    sc = load_scene("paper_power_cylinder")
    solver, grasp = close_on(sc, tension_max=6.0, steps=6)
    p = solver.problem
    rng = np.random.default_rng(12)
    checked = linked = 0
    for f, chain in enumerate(p.chains):
        pieces, elements, half_lengths, _ = p._joint_pieces[f]
        assert len(pieces) >= 2
        for q in (solver.q[f], chain.rest_q, solver.q[f] + rng.normal(0.0, 0.5, chain.dof)):
            state = C.forward(chain, np.array(q))
            poses, chords = np.empty((len(pieces), 4, 4)), np.empty(len(pieces))
            joint_pieces(state.element_bases, state.element_tips, state.twists, elements, half_lengths, poses, chords)
            for body, pose, chord in zip(pieces, poses, chords):
                box, ref = C._body_geometry(body, chain, state, p.solids)
                assert np.array_equal(pose, ref)
                assert box.size == (max(float(chord), 1e-6),) + body.section
                checked += 1
            links, link_elements, offsets, link_halves = p._links[f]
            assert len(links) == len([b for b in p.fingers if b.finger == f and b.kind == BodyKind.LINK]) >= 2
            link_poses = np.empty((len(links), 4, 4))
            link_boxes(state.element_tips, link_elements, offsets, link_halves, link_poses)
            for body, pose in zip(links, link_poses):
                box, ref = C._body_geometry(body, chain, state, p.solids)
                assert box is body.box and np.allclose(pose, ref, rtol=0, atol=1e-15)
                linked += 1
        # the boxes the geometry holds: their sizes and half sizes as Box's own
        geo = p._geometry([p.kinematics(g, q) for g, q in enumerate(solver.q)], p.solids)
        for body in pieces:
            box = geo[id(body)][0]
            assert np.array_equal(box.half, Box(box.size).half) and not box.half.flags.writeable
    assert checked >= 12 and linked >= 12


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_compiled_roll_geometry_equals_the_interpreted_one(shape):
    """roll_geometry (a phalanx face's rolling on b: b's radius along the face's tangent,
    the tangent, the face's edge) against contact._roll, on contacts of a phalanx box and
    each primitive at random poses (off and on b's ends, faces, edges and caps; a's point on
    and off its face's edges): the same radius (to 1e-12 relative: the same float steps, but
    for a box's point in its frame: that is only compared with a threshold), the same cases,
    the tangent to round-off (1e-15)."""
    from _contact_internals import roll_geometry

    rng = np.random.default_rng(13)
    box = Box((0.03, 0.014, 0.015))
    kind, dims = primitive(shape)
    seen = set()
    for _ in range(200):
        ga = _pose(rng)
        gb = ga.copy()
        if rng.random() < 0.5:
            gb[:3, :3] = ga[:3, :3] @ Rotation.from_rotvec([0.0, 0.0, rng.uniform(-1, 1)]).as_matrix()
        gb[:3, 3] = ga[:3, :3] @ np.array([rng.uniform(-0.03, 0.03), 0.007 + 0.03, rng.uniform(-0.07, 0.07)]) \
            + ga[:3, 3]
        side = int(rng.integers(-1, 2))
        prox = C._contact(box, ga, shape, gb, side, distance(box, ga, shape, gb))
        if rng.random() < 0.2:  # a point on an edge of a's face
            local = ga[:3, :3].T @ (prox.point_a - ga[:3, 3])
            local[0] = np.sign(local[0]) * 0.015
            prox = C.Proximity(prox.gap, ga[:3, :3] @ local + ga[:3, 3], prox.point_b, prox.normal)
        rho, t, edge = C._roll(box, ga, shape, gb, prox)
        out = np.empty(3)
        rho_k, state = roll_geometry(kind, dims, np.ascontiguousarray(gb[:3, :3]), np.ascontiguousarray(gb[:3, 3]),
                                     prox.point_b, np.ascontiguousarray(ga[:3, :3]), np.ascontiguousarray(ga[:3, 3]),
                                     box.half, prox.point_a, np.ascontiguousarray(prox.normal), out)
        expected = 0 if rho is None else 1 if t is None else 3 if edge else 2
        assert state == expected
        if state:
            assert abs(rho_k - rho) <= 1e-12 * abs(rho)
        if state >= 2:
            assert np.allclose(out, t, rtol=0, atol=1e-15)
        seen.add(state)
    # a sphere and a capsule are curved everywhere; a cylinder's flat ends and a box's faces are flat
    assert {2, 3} <= seen and (0 in seen) == isinstance(shape, (Box, Cylinder))


def _free_closing(tension: float = 9.0):
    """The power grasp of the 85 mm cylinder, the cylinder released onto the palm where both
    fingers first touch it, closing on to ``tension`` N: the solver and its steps."""
    sc = load_scene("paper_power_cylinder")
    solver = solver_for(sc)
    solver.hold(True)
    steps = []
    for t in np.arange(0.3, tension + 1e-9, 0.3):
        steps.append(solver.step(tensions=sc.gripper.tensions(t)))
        assert steps[-1].converged, steps[-1].message
        if not solver.problem.free and len({c.finger for c in steps[-1].contacts if c.object == "cylinder"}) == 2:
            assert solver.release(["cylinder"]).converged
    assert solver.problem.free == [0]
    return sc, solver, steps


def test_compiled_finger_contact_on_a_free_cylinder_equals_the_interpreted_evaluation():
    """The phalanges' faces on the side of a free cylinder in one compiled call each
    (finger_free_contact: the cylinder's rows and columns too) against the interpreted
    steps, at the closing's state and around it, the multipliers opening, sticking and
    slipping the contacts, and with the probe's rows: round-off only (1e-12 of the largest
    entry). The cylinder on the palm's face is one compiled call too (solid_face_contact)."""
    _, solver, _ = _free_closing()
    p = solver.problem
    fingers = [c for c in p.candidates if c.a.kind != BodyKind.SOLID]
    assert len(fingers) == 4 and all(c.b.solid in p.free for c in fingers)
    on_palm = [c for c in p.candidates if c.a.kind == BodyKind.SOLID]
    assert [(c.a.label, c.b.label, c.side) for c in on_palm] == [("cylinder", "palm", 0)]
    before = p.fused_evaluations
    for _, _, a in _fast_and_interpreted(solver, solver._x(p.candidates, solver._held_load()), np.random.default_rng(5), p.n_q + p.n_u):
        assert np.abs(a[p.n_q:p.n_q + p.n_u]).max() > 0.0  # the cylinder's rows are there
    assert p.fused_evaluations - before == 8  # every trial's one-call evaluation took these candidates


def test_one_call_evaluation_with_a_pull_and_loads_equals_the_interpreted_one():
    """The whole evaluation in one call (_kernels.evaluate_common) on the free cylinder with
    what a resist search adds: a displacement-controlled pull across the gripper plane (its
    force an unknown, its row and column), an external force and moment ramping with the
    load factor, tensions ramping too: equal to the interpreted steps and to a call per
    contact to round-off (1e-12 of the largest entry), at the state and around it, with the
    multipliers opening, sticking and slipping the contacts and with the probe's rows; every
    trial took the one call. The same under position control (the one tension an unknown,
    its column, the travel's row), with the travel ramping too."""
    _, solver, _ = _free_closing()
    p = solver.problem
    pull = Pull(0, np.array([0.6, 0.0, 0.8]), 2e-4)
    solver.pull_force = 0.4
    held = solver.finger_tensions
    load = StepLoad(held - 0.5, held, np.zeros((1, 3)), np.array([[0.2, -0.3, 0.1]]), np.zeros(1), np.array([0.004]),
                    pull=pull)
    x = solver._x(p.candidates, load)
    assert x.shape == (p.size(load),) and p.size(load) == p.pull_index(load) + 1
    before = p.fused_evaluations
    for _, r, a in _fast_and_interpreted(solver, x, np.random.default_rng(8), p.n_q + p.n_u, load=load):
        i = p.pull_index(load)
        assert r[i] != 0.0 and np.abs(a[i, p.n_q:p.n_q + p.n_u]).max() > 0.0
    assert p.fused_evaluations - before == 8
    load = StepLoad(held, held, load.external_from, load.external, load.moment_from, load.moment, solver.travel,
                    solver.travel + 1e-4, pull)
    ti = p.tension_index(load)
    x = np.concatenate([x[:ti], [float(held[0])], x[ti:]])
    assert x.shape == (p.size(load),) and p.pull_index(load) == ti + 1
    for _, r, a in _fast_and_interpreted(solver, x, np.random.default_rng(10), p.n_q + p.n_u, load=load):
        assert r[ti] != 0.0 and np.abs(a[ti, :p.n_q]).max() > 0.0
        assert np.abs(a[:p.n_q, ti]).max() > 0.0
    assert p.fused_evaluations - before == 16


def test_one_call_evaluation_leaves_the_kinematics_and_contacts_of_its_state():
    """After an evaluation in one call, the step's detection and result read the fingers'
    kinematics and the candidates' contacts it computed, where they are at its unknowns: the
    kinematics equal the compiled forward kinematics' (1e-15 m, rad), the contacts a fresh
    measure's (gaps and points within 1e-15 m, normals 1e-15); at other unknowns neither is
    used."""
    _, solver, _ = _free_closing()
    p = solver.problem
    load = solver._held_load()
    x = solver._x(p.candidates, load)
    x[:p.n_q + p.n_u] += np.random.default_rng(9).normal(0.0, 1e-6, p.n_q + p.n_u)
    r, a = np.zeros(p.size(load)), np.zeros((p.size(load), p.size(load)))
    before = p.fused_evaluations
    p._kinematics.clear()
    p._evaluate(p.data(load), x, 1.0, r, a)
    assert p.fused_evaluations == before + 1
    qs, u, _ = p.split(x)
    states, fresh = [], []
    for f, q in enumerate(qs):
        ours, theirs = p.kinematics(f, q), C.forward(p.chains[f], q.copy())
        assert ours is not theirs and np.array_equal(ours.q, theirs.q)
        for name in ("q_elements", "twists", "element_bases", "element_tips", "columns"):
            assert np.allclose(getattr(ours, name), getattr(theirs, name), rtol=0, atol=1e-15)
        states.append(ours)
        fresh.append(theirs)
    solids = p.posed(u)[1]
    geo = C._LazyGeometry(p, states, solids)
    p._keep_fused(geo, x)
    again = C._LazyGeometry(p, fresh, solids)
    assert len(p.candidates) == 5
    for cand in p.candidates:
        assert geo.measured(cand) and not again.measured(cand)
        ours, theirs = geo.contact(cand), again.contact(cand)
        assert abs(ours.gap - theirs.gap) <= 1e-15
        for name in ("point_a", "point_b", "normal"):
            assert np.allclose(getattr(ours, name), getattr(theirs, name), rtol=0, atol=1e-15)
        if cand.a.kind != BodyKind.SOLID:
            assert geo.face_end(cand) is not None and again.face_end(cand) is not None
    other = x.copy()
    other[0] += 1e-9
    geo = C._LazyGeometry(p, states, solids)
    p._keep_fused(geo, other)
    assert not any(geo.measured(c) for c in p.candidates)
    p._kinematics.clear()
    assert p._fused_kinematics(0, other[:p.q_start[1]].tobytes()) is None


def test_detection_from_the_line_contacts_equals_a_fresh_one():
    """At the end of a step the detection measures the line contacts of the phalanges on a
    curved object from their face points (no distance), where both ends stay on the face;
    at every solved step of a closing (held, then the cylinder free) it finds the pairs
    and ends a detection without that (ContactProblem.fast off) finds, with the same
    points within the polish's resolution (~1.5e-10 m) and gaps within 1e-12 m."""
    sc = load_scene("paper_power_cylinder")
    solver = solver_for(sc)
    solver.hold(True)
    p = solver.problem
    checked = 0
    for t in np.arange(0.3, 9.0 + 1e-9, 0.3):
        res = solver.step(tensions=sc.gripper.tensions(t))
        assert res.converged
        if not p.free and len({c.finger for c in res.contacts}) == 2:
            assert solver.release(["cylinder"]).converged
        x = solver._x(p.candidates, solver._held_load())
        found = {}
        for flag in (True, False):
            p.fast = flag
            found[flag] = p.detect(x, p.options.margin)
        p.fast = True
        assert [C._key(c) for c in found[True]] == [C._key(c) for c in found[False]]
        for a, b in zip(found[True], found[False]):
            assert abs(a.gap - b.gap) < 1e-12
            for name in ("start_a", "start_b", "normal"):
                assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9)
            checked += a.side in (-1, 1)
    assert p.free and checked >= 60


@pytest.mark.parametrize("shape", [Sphere(0.02), Cylinder(0.0425, 0.1), Capsule(0.01, 0.04)])
def test_smooth_solid_on_a_box_face_equals_the_distance(shape):
    """An object over the palm: its contact with the box's face from its support point
    (contact._smooth_above_face) against the library's distance, at random turns (a
    cylinder or capsule lying along the face, and tilted: a rim or an end nearest),
    apart and overlapping by up to 1 mm: the same gap within 1e-9 m (coal's
    tolerance), the same points within 1e-6 m (the library's witness point along a line
    lying on the face is any of its points: only tilted ones are compared) and normal."""
    rng = np.random.default_rng(2)
    box = Box((0.3, 0.01, 0.2))
    gb = np.eye(4)
    gb[:3, 3] = (0.0, -0.005, 0.0)  # the top face at y = 0
    compared = 0
    for k in range(40):
        g = np.eye(4)
        tilted = k % 2 == 1
        if tilted:
            g[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        else:  # lying along the face: its axis along palm z, turned about it
            g[:3, :3] = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi)).as_matrix()
        g[:3, 3] = (rng.uniform(-0.05, 0.05), 0.08, rng.uniform(-0.02, 0.02))
        g[1, 3] -= C._smooth_above_face(shape, g, box, gb).gap - rng.uniform(-1e-3, 2e-3)  # that gap
        ours = C._smooth_above_face(shape, g, box, gb)
        theirs = distance(shape, g, box, gb)
        assert ours is not None
        assert abs(ours.gap - theirs.gap) < 1e-9
        assert np.allclose(ours.normal, theirs.normal, rtol=0, atol=1e-9)
        assert np.allclose(ours.point_b - ours.point_a, ours.gap * ours.normal, rtol=0, atol=1e-15)
        if tilted or isinstance(shape, Sphere):
            assert np.allclose(ours.point_a, theirs.point_a, rtol=0, atol=1e-6)
            compared += 1
    assert compared >= 20
    # centred beyond the face's extent: the box's edge may be nearest: not this contact
    g = np.eye(4)
    g[:3, 3] = (0.2, 0.03, 0.0)
    assert C._smooth_above_face(shape, g, box, gb) is None


@pytest.mark.parametrize("shape", ["sphere", "capsule", "cylinder"])
def test_compiled_smooth_solid_on_the_palm_equals_the_interpreted_evaluation(shape):
    """A free smooth solid lying on the palm's face under its weight alone (the fingers
    open, away from it) in one compiled call (solid_face_contact: its rows, the turning arm,
    the point held on the face, the rolling on it) against the interpreted steps, at the
    solved state and around it, the multipliers opening, sticking and slipping the contact,
    and with the probe's rows: round-off only (1e-12 of the largest entry). And the state
    itself: the palm carries the weight (m g, within the solve's tolerance)."""
    from softrigid.examples import scene_path
    from softrigid.io.scene import loads_scene

    text = scene_path("paper_power_cylinder").read_text()
    design = scene_path("paper_power_cylinder").parent / "designs" / "paper_power_wide.toml"
    text = text.replace('design = "designs/paper_power_wide.toml"', f'design = "{design}"')
    body = {"sphere": 'shape = "sphere"\nradius = 0.02\nposition = [0.0, 0.02, 0.0]',
            "capsule": 'shape = "capsule"\nradius = 0.015\nlength = 0.04\nposition = [0.0, 0.035, 0.0]\n'
                       'rpy = [1.5707963267948966, 0.0, 0.0]',  # standing on an end: a point contact
            "cylinder": 'shape = "cylinder"\nradius = 0.02\nlength = 0.05\nposition = [0.0, 0.02, 0.0]'}[shape]
    text = text.replace('shape = "cylinder"\nradius = 0.0425\nlength = 0.10\nposition = [0.0, 0.0425, 0.0]\n'
                        'rpy = [0.0, 0.0, 0.0]', body if "rpy" in body else body + '\nrpy = [0.0, 0.0, 0.0]')
    text = text.replace('name = "cylinder"', f'name = "{shape}"')
    sc = loads_scene(text)
    solver = solver_for(sc)
    p = solver.problem
    res = solver.step(tensions=sc.gripper.tensions(0.3))
    assert res.converged and p.free == [0]
    assert [(c.a.label, c.b.label, c.side) for c in p.candidates] == [(shape, "palm", 0)]
    weight = sc.objects[0].mass * np.linalg.norm(p.gravity)
    assert abs(sum(c.normal_force for c in res.contacts) - weight) < 1e-6 * weight
    calls = []
    import softrigid.contact.problem as P

    compiled = P.solid_face_contact
    P.solid_face_contact = lambda *args: calls.append(1) or compiled(*args)
    try:
        for _, _, a in _fast_and_interpreted(solver, solver._x(p.candidates, solver._held_load()), np.random.default_rng(7), p.n_q + p.n_u):
            assert np.abs(a[p.n_q:p.n_q + p.n_u]).max() > 0.0
    finally:
        P.solid_face_contact = compiled
    assert len(calls) == 8  # every trial's fast evaluation took the compiled call


def _coal_signed(half_a, ga, half_b, gb) -> float:
    import coal

    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = request.epa_tolerance = 1e-12
    return coal.distance(coal.Box(*(2 * half_a)), coal.Transform3s(ga[:3, :3], ga[:3, 3]),
                         coal.Box(*(2 * half_b)), coal.Transform3s(gb[:3, :3], gb[:3, 3]), request,
                         coal.DistanceResult())


@pytest.mark.parametrize("planar", [False, True], ids=["3d", "in one plane"])
def test_box_signed_distance_is_coals(planar):
    """Two boxes of random sizes (4-30 mm) and poses, apart and overlapping, in 3D and in one
    plane (the fingers' boxes: parallel z, equal widths, edges parallel): the signed distance of
    the closest features and the separating-axis depth is coal's GJK/EPA (at 1e-12; independent)
    to 1e-10 m (4e-12 m seen); its points differ by the gap along its unit normal (1e-12 m), and
    on two boxes apart its derivative in b's rigid motion (three translations, three turns) is
    ``n . v_b`` at b's point: central differences of h = 1e-7 to 1e-7 (truncation ~h^2 / radius;
    in one plane, the motions in that plane and across it)."""
    pytest.importorskip("coal")
    from softrigid.contact._box_kernels import box_signed_distance

    rng = np.random.default_rng(3 if planar else 4)
    apart = overlapping = 0

    def signed(ha, ga, hb, gb):
        pa, pb, n = np.empty(3), np.empty(3), np.empty(3)
        g, _ = box_signed_distance(np.ascontiguousarray(ga[:3, :3]), ga[:3, 3].copy(), ha,
                                   np.ascontiguousarray(gb[:3, :3]), gb[:3, 3].copy(), hb, pa, pb, n)
        return g, pa, pb, n

    for _ in range(1500):
        ha, hb = rng.uniform(0.002, 0.015, 3), rng.uniform(0.002, 0.015, 3)
        ga, gb = np.eye(4), np.eye(4)
        if planar:
            ga[:3, :3] = Rotation.from_rotvec([0.0, 0.0, rng.uniform(-3, 3)]).as_matrix()
            gb[:3, :3] = Rotation.from_rotvec([0.0, 0.0, rng.uniform(-3, 3)]).as_matrix()
            gb[:2, 3] = rng.uniform(-0.04, 0.04, 2)
            hb[2] = ha[2]
        else:
            ga[:3, :3] = Rotation.random(random_state=rng).as_matrix()
            gb[:3, :3] = Rotation.random(random_state=rng).as_matrix()
            gb[:3, 3] = rng.uniform(-0.04, 0.04, 3)
        g, pa, pb, n = signed(ha, ga, hb, gb)
        assert g == pytest.approx(_coal_signed(ha, ga, hb, gb), abs=1e-10)
        assert np.allclose(pb - pa, g * n, rtol=0, atol=1e-12)
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        if g > 1e-4 and apart < 100:  # the gradient on b's rigid motion: v_b = dt + dw x (p_b - o_b)
            apart += 1
            # (in one plane the closest features are edges along the width: turns across the plane
            # tilt them, a kink of the gap, either end nearer; the line contact's two ends carry those)
            for k in ((0, 1, 2, 5) if planar else range(6)):
                e = np.zeros(6)
                e[k] = 1e-7
                moved = []
                for sign in (1.0, -1.0):
                    m = gb.copy()
                    m[:3, :3] = Rotation.from_rotvec(sign * e[3:]).as_matrix() @ gb[:3, :3]
                    m[:3, 3] = gb[:3, 3] + sign * e[:3]
                    moved.append(signed(ha, ga, hb, m)[0])
                fd = (moved[0] - moved[1]) / 2e-7
                v = np.zeros(3) + (np.eye(3)[k] if k < 3 else np.cross(np.eye(3)[k - 3], pb - gb[:3, 3]))
                assert fd == pytest.approx(n @ v, abs=1e-7)
        overlapping += g < 0
    assert apart == 100 and overlapping >= 100
