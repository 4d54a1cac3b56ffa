"""Independent reference for planar frictionless contact of tendon-driven fingers (no softrigid imports).

Planar (x-y plane) fingers made of modules ``[joint, rigid link]`` close onto fixed or free
objects (circles = cylinders seen along their axis, and boxes).  The equilibrium is computed as a
**constrained minimum of the total potential energy** with ``scipy.optimize.minimize`` (SLSQP, or
trust-constr) under the gap constraints ``g_c(q) >= 0``; the normal contact forces are the KKT
multipliers.  Everything (kinematics, tendon length, signed distances, gradients) is implemented
here, independently of softrigid.

Units and coordinates
---------------------
SI throughout (m, rad, N, N m, J, kg).  The plane is x-y; angles are counter-clockwise about +z.

* A finger has a base pose ``base = (x0, y0, heading)``.  In the finger's *local* frame the base
  is the origin, the straight finger lies along +x and the **closing side is +local y** (positive
  joint angles / curvatures bend the finger toward +y, and that is where the tendon runs).
  World coordinates: ``p_world = (x0, y0) + R(heading) S p_local`` with ``S = diag(1, +1)``, or
  ``S = diag(1, -1)`` when ``mirror=True`` (a mirror-image finger that closes toward its local
  -y side of the base frame; used for the symmetric pinch).  World angles are
  ``heading + s * local_angle`` with ``s = -1`` if mirrored, else +1.
* Soft joint (:class:`SoftJoint`) of length ``L``: the inextensible planar piecewise-constant-curvature
  model with ``pieces = N`` arcs of length ``L/N`` and curvatures ``k_i`` (1/m), energy
  ``0.5 EI k_i^2 L/N`` each.  A piece of curvature ``k`` and length ``s`` moves its frame by
  ``(sin(ks)/k, (1 - cos(ks))/k)`` and turns it by ``ks`` (Taylor branch for ``|ks| < 1e-3``).
* Pin joint (:class:`PinJoint`): a zero-length revolute joint, angle ``theta`` (rad),
  energy ``0.5 k theta^2`` (rest angle 0).
* Rigid link (:class:`Link`) of length ``Ll`` and height ``h``: a rectangle ``Ll x h`` centred on
  the axis, from the joint's distal frame (proximal end) to ``Ll`` further along local x (distal
  end).  Its mass (kg) sits at its centre.  Soft-joint masses are neglected.
* Generalized coordinates ``q``: the fingers in order (per finger, per module: the ``N``
  curvatures of a soft joint, or the angle of a pin), then the free objects in order
  (a free circle: ``x, y``; a free box: ``x, y, phi``).  :attr:`Scene.layout` names them.
* Tendon (one per finger, offset ``d`` on the closing side): a guide fixed on the base at local
  ``(0, d)``; holes at local ``(0, d)`` and ``(Ll, d)`` of every link frame.  The tendon runs
  straight from hole to hole across each soft joint (from the previous link's distal hole, or the
  guide, to the next link's proximal hole), along each link (constant ``Ll``), and is anchored at
  the last link's distal hole.  Across a pin joint it uses the constant moment arm ``d``: its
  length changes by ``-d theta``.  So ``l(q) = sum_soft |h_b - h_a| + sum_pin (-d theta) + sum Ll``
  (defined up to this constant for pins).  Tension control: the motor pulls with a constant ``T``,
  potential ``T l(q)``; the generalized tendon force is ``-T dl/dq``.
* Gravity: a 2-vector ``gravity`` (m/s^2, e.g. ``(0, -9.81)``; default off), potential
  ``-m gravity . c`` for each link centre ``c`` and each free object centre.
* Objects: :class:`Circle` (radius ``R``, centre) and :class:`Box` (half sizes ``(hx, hy)``,
  centre, angle).  Fixed by default; ``free=True`` makes them bodies with mass ``m`` under
  gravity and a constant external force ``force`` (potential ``-force . c``) and, for a box,
  moment ``torque`` (potential ``-torque phi``).
* Contact geometry: every link rectangle against every object; with ``joint_contacts=True`` also
  every soft-joint piece of a joint with ``thickness > 0``, as the rectangle of height
  ``thickness`` centred on the **chord** of the piece (a polygonal approximation of the arc; the
  chord lies ``s^2 |k| / 8`` inside the arc at mid-piece).  Object-object pairs are included when
  at least one of the two is free (e.g. a free circle in a fixed V groove).  No finger-finger
  contacts, no self-contact.
* Gaps: exact signed distances, positive when separated, negative = penetration depth.
  Circle vs rectangle: distance from the centre to the rectangle minus ``R`` (inside: minus the
  distance to the nearest face).  Rectangle vs rectangle (``box_contacts="distance"``, default):
  exact signed distance of convex polygons (vertex-edge distances when separated, least
  separating-axis overlap when overlapping), one constraint per pair.  That function has a kink
  when two faces are parallel (a link lying flat on a box face), where a single multiplier cannot
  represent the two corner forces: the solver then reports ``success=False``.  Use
  ``box_contacts="vertices"`` for such cases: per rectangle-rectangle pair, 8 constraints, the
  signed distance of each vertex of one rectangle to the other rectangle (``Contact.feature``:
  0-3 = vertex of the finger body, 4-7 = vertex of the box).  Those are smooth at flat contact
  but only guard vertices (two thin rectangles crossing like a "+" are not detected; the
  quasi-static path from a separated start never gets there), and a vertex-on-vertex contact gives
  two nearly identical constraints whose split is arbitrary.

Sign conventions for contacts
-----------------------------
The contact **normal points from the finger to the object**.  ``point_finger`` and
``point_object`` are the witness points, with ``point_object - point_finger = gap * normal``.
The normal force ``force = lambda >= 0`` (N) is the KKT multiplier of ``g_c >= 0``: the force on
the object is ``+lambda * normal`` applied at ``point_object``, the force on the finger is
``-lambda * normal`` at ``point_finger``.  Stationarity: ``grad E = sum_c lambda_c grad g_c``.
For an object-object contact, object ``module`` plays the finger's role.

Public API
----------
Model (frozen dataclasses): ``SoftJoint(length, EI, pieces=4, thickness=0.0)``,
``PinJoint(stiffness)``, ``Link(length, height, mass=0.0)``, ``Module(joint, link)``,
``Finger(modules, tendon_offset, tension, base=(0, 0, 0), mirror=False)``;
``Circle(radius, center=(0, 0), free=False, mass=0.0, force=(0, 0))``,
``Box(half_size, center=(0, 0), angle=0.0, free=False, mass=0.0, force=(0, 0), torque=0.0)``.

``solve_equilibrium(fingers, objects=(), *, gravity=(0, 0), joint_contacts=True,
box_contacts="distance", q0=None, steps=1, method="SLSQP", polish=True, ...) -> Equilibrium``
    The frictionless quasi-static equilibrium (a local constrained energy minimum reached from
    ``q0``, by default the straight fingers, with the tension ramped in ``steps``).
    :class:`Equilibrium` holds ``q``, ``finger_q``, the per-finger poses (:class:`FingerPose`:
    :class:`LinkPose` per link, soft-joint piece points, ``fingertip``, ``tendon_length``), the
    ``object_poses``, the active ``contacts`` (:class:`Contact`: witness points, normal, force),
    all ``gaps`` and ``multipliers`` (per ``scene.pairs``), the net contact force and moment on
    every object, the ``energy``, and the KKT measures (``stationarity``, ``min_force``,
    ``min_gap``, ``active_gap``, ``success``).
``Scene(fingers, objects, gravity, joint_contacts, box_contacts)``
    ``energy(q)``, ``gradient(q)``, ``energy_terms(q)``, ``gaps(q)``, ``gap_jacobian(q)``,
    ``gaps_and_jacobian(q)``, ``rest_q()``, ``layout``, ``pairs`` (used by the solver, exposed for checks).
``finger_pose(finger, qf) -> FingerPose``
    Forward kinematics of one finger.
``signed_distance_circle_rect(center, radius, rect)``, ``signed_distance_polygons(PA, PB)``,
``signed_distance_rect_rect(rect_a, rect_b)`` -> :class:`SignedDistance`;
``point_polygon_signed_distance(p, P)``; ``support_signed_distance(...)`` (brute-force check)
    The gap functions (``Rect(center, angle, half_size)``; polygons counter-clockwise).
``pin_hand_statics(finger, theta, contacts, gravity=(0, 0)) -> HandStatics``
    Classic hand statics of a pin finger: ``W lambda = tau`` with ``W = [J_c^T n_c]`` and
    ``tau = T d - K theta + (gravity torques)``; ``contacts`` is a list of
    ``(link_index, point_world, normal_world)``.  ``pin_circle_contact(...)`` finds them for a
    cylinder touching known links; ``single_pin_circle_closed_form(...)`` is the fully closed form of
    a one-pin finger closing on a fixed cylinder.
``symmetric_pinch(finger, box, half_spacing, mu, **solve_kwargs) -> PinchResult`` and
``pull_out_force(normal_forces, mu)``
    A mirror-symmetric two-finger pinch of a fixed box; the largest pull-out force out of the
    gripper plane is ``mu * sum(lambda)``.
``soft_joint_tendon_continuum(length, EI, d, T)``
    The continuum limit of one soft joint under its chord tendon (shooting), for the PCC check.
``example_pin_finger(...)``, ``example_soft_finger(...)``, ``v_groove(...)``: test fixtures.
``check_*()`` and ``self_check() -> {name: value}``; ``python validation/contact_reference.py``
prints them (about 3 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Union

import numpy as np
from scipy import integrate, optimize

_TAYLOR = 1e-3  # |k s| below which the arc formulas use their Taylor series


# ---------------------------------------------------------------------------
# model description
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SoftJoint:
    """Inextensible planar PCC soft joint: ``pieces`` arcs, bending stiffness ``EI`` (N m^2).

    ``thickness`` (m) > 0 gives each piece a contact rectangle of that height on its chord.
    """

    length: float
    EI: float
    pieces: int = 4
    thickness: float = 0.0


@dataclass(frozen=True)
class PinJoint:
    """Zero-length revolute joint with a torsion spring ``stiffness`` (N m / rad), rest angle 0."""

    stiffness: float


@dataclass(frozen=True)
class Link:
    """Rigid phalanx: rectangle ``length x height`` centred on the axis; ``mass`` at its centre."""

    length: float
    height: float
    mass: float = 0.0


@dataclass(frozen=True)
class Module:
    joint: Union[SoftJoint, PinJoint]
    link: Link


@dataclass(frozen=True)
class Finger:
    """A chain of modules from ``base = (x0, y0, heading)``; tendon offset ``d`` (m), tension ``T`` (N)."""

    modules: tuple
    tendon_offset: float
    tension: float
    base: tuple = (0.0, 0.0, 0.0)
    mirror: bool = False

    @property
    def dof(self) -> int:
        return sum(m.joint.pieces if isinstance(m.joint, SoftJoint) else 1 for m in self.modules)

    @property
    def total_length(self) -> float:
        return sum((m.joint.length if isinstance(m.joint, SoftJoint) else 0.0) + m.link.length
                   for m in self.modules)


@dataclass(frozen=True)
class Circle:
    """Cylinder seen along its axis. Free: dofs ``(x, y)``, gravity on ``mass``, constant ``force``."""

    radius: float
    center: tuple = (0.0, 0.0)
    free: bool = False
    mass: float = 0.0
    force: tuple = (0.0, 0.0)

    @property
    def dof(self) -> int:
        return 2 if self.free else 0


@dataclass(frozen=True)
class Box:
    """Rectangle of half sizes ``(hx, hy)``. Free: dofs ``(x, y, phi)``, ``force`` and ``torque``."""

    half_size: tuple
    center: tuple = (0.0, 0.0)
    angle: float = 0.0
    free: bool = False
    mass: float = 0.0
    force: tuple = (0.0, 0.0)
    torque: float = 0.0

    @property
    def dof(self) -> int:
        return 3 if self.free else 0


@dataclass(frozen=True)
class Rect:
    """A rectangle: ``center`` (2,), ``angle`` (rad), ``half_size`` ``(hx, hy)`` along its own x, y."""

    center: tuple
    angle: float
    half_size: tuple

    def vertices(self) -> np.ndarray:
        """The 4 corners, counter-clockwise, (4, 2)."""
        hx, hy = self.half_size
        c, s = math.cos(self.angle), math.sin(self.angle)
        loc = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return np.asarray(self.center, float) + loc @ np.array([[c, s], [-s, c]])


# ---------------------------------------------------------------------------
# small planar helpers
# ---------------------------------------------------------------------------

def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def _perp(p) -> np.ndarray:
    """``e_z x p`` for a vector (2,) or the columns of an array (2, n)."""
    p = np.asarray(p, float)
    return np.array([-p[1], p[0]])


def _arc(k: float, s: float):
    """Chord of a piece in its start frame, ``(sin(ks)/k, (1-cos ks)/k)``, and its derivative in k."""
    a = k * s
    if abs(a) < _TAYLOR:
        k2 = k * k
        e = np.array([s - k2 * s**3 / 6.0 + k2 * k2 * s**5 / 120.0,
                      k * s**2 / 2.0 - k2 * k * s**4 / 24.0 + k2 * k2 * k * s**6 / 720.0])
        de = np.array([-k * s**3 / 3.0 + k2 * k * s**5 / 30.0,
                       s**2 / 2.0 - k2 * s**4 / 8.0 + k2 * k2 * s**6 / 144.0])
    else:
        sa, ca = math.sin(a), math.cos(a)
        e = np.array([sa / k, (1.0 - ca) / k])
        de = np.array([(a * ca - sa) / k**2, (a * sa - (1.0 - ca)) / k**2])
    return e, de


# ---------------------------------------------------------------------------
# signed distances
# ---------------------------------------------------------------------------

@dataclass
class SignedDistance:
    """``distance`` (m, < 0 = penetration), witness points on A and B, unit ``normal`` from A to B.

    ``point_b - point_a = distance * normal`` always holds.
    """

    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray


def signed_distance_circle_rect(center, radius: float, rect: Rect) -> SignedDistance:
    """Exact signed distance from the rectangle ``rect`` (A) to the circle (B).

    In the rectangle frame, with ``p`` the circle centre and ``q = |p| - half``: outside,
    ``d = |max(q, 0)| - R`` to the clamped point; inside, ``d = max(q) - R`` to the nearest face.
    """
    c0 = np.asarray(rect.center, float)
    Rm = _rot(rect.angle)
    p = Rm.T @ (np.asarray(center, float) - c0)
    h = np.asarray(rect.half_size, float)
    q = np.abs(p) - h
    if np.any(q > 0.0):
        cl = np.clip(p, -h, h)
        diff = p - cl
        dist = float(np.linalg.norm(diff))
        n_loc = diff / dist
        pa_loc = cl
        d = dist - radius
    else:  # centre inside: nearest face
        i = int(np.argmax(q))
        n_loc = np.zeros(2)
        n_loc[i] = 1.0 if p[i] >= 0.0 else -1.0
        pa_loc = p.copy()
        pa_loc[i] = n_loc[i] * h[i]
        d = float(q[i]) - radius
    n = Rm @ n_loc
    pa = c0 + Rm @ pa_loc
    return SignedDistance(float(d), pa, pa + d * n, n)


def _vertex_edge(V, Q):
    """Distances from every vertex of ``V`` (n, 2) to every edge of the closed polygon ``Q`` (m, 2).

    Returns ``(dist (n, m), closest points (n, m, 2), edge parameters t (n, m) in [0, 1])``.
    """
    A = Q
    E = np.roll(Q, -1, axis=0) - Q
    W = V[:, None, :] - A[None, :, :]
    t = np.clip(np.einsum("nmk,mk->nm", W, E) / np.einsum("mk,mk->m", E, E)[None, :], 0.0, 1.0)
    C = A[None, :, :] + t[:, :, None] * E[None, :, :]
    return np.linalg.norm(V[:, None, :] - C, axis=2), C, t


def _edge_normal(Q, j):
    e = Q[(j + 1) % len(Q)] - Q[j]
    return np.array([e[1], -e[0]]) / np.linalg.norm(e)


def signed_distance_polygons(PA, PB) -> SignedDistance:
    """Exact signed distance between convex polygons A and B (vertices counter-clockwise, (n, 2)).

    Separating axes: for every edge of either polygon, the least signed distance of the other's
    vertices to that edge's line.  If the largest of these is ``<= 0`` the polygons overlap and the
    signed distance is that value (minus the penetration depth: in 2-D the minimum translation is
    along an edge normal).  Otherwise it is the least vertex-to-edge distance.
    """
    PA, PB = np.asarray(PA, float), np.asarray(PB, float)
    if not (np.all(np.isfinite(PA)) and np.all(np.isfinite(PB))):
        raise FloatingPointError("non-finite polygon")
    best = None
    for owner, P, Q in ((0, PA, PB), (1, PB, PA)):
        E = np.roll(P, -1, axis=0) - P
        N = np.stack([E[:, 1], -E[:, 0]], axis=1) / np.linalg.norm(E, axis=1)[:, None]  # outward (CCW)
        S = np.einsum("ijk,ik->ij", Q[None, :, :] - P[:, None, :], N)  # (edge of P, vertex of Q)
        j = np.argmin(S, axis=1)
        i = int(np.argmax(S[np.arange(len(P)), j]))
        sep = float(S[i, j[i]])
        if best is None or sep > best[0]:
            best = (sep, owner, N[i], Q[j[i]])
    sep, owner, nrm, v = best
    if sep > 0.0:
        # the normal is taken from the edge when the witness lies inside it (exact even when the
        # distance is tiny), from the vertex-vertex difference otherwise
        dA, CA, tA = _vertex_edge(PA, PB)  # vertex of A to edge of B
        dB, CB, tB = _vertex_edge(PB, PA)
        ia, ib = np.unravel_index(np.argmin(dA), dA.shape), np.unravel_index(np.argmin(dB), dB.shape)
        if dA[ia] <= dB[ib]:
            dmin, pa, pb = float(dA[ia]), PA[ia[0]].copy(), CA[ia].copy()
            n = -_edge_normal(PB, ia[1]) if 0.0 < tA[ia] < 1.0 else None
        else:
            dmin, pa, pb = float(dB[ib]), CB[ib].copy(), PB[ib[0]].copy()
            n = _edge_normal(PA, ib[1]) if 0.0 < tB[ib] < 1.0 else None
        if n is not None:
            return SignedDistance(dmin, pa, pa + dmin * n, n)
        if dmin > 1e-12 * max(np.ptp(PA), np.ptp(PB)):
            return SignedDistance(dmin, pa, pb, (pb - pa) / dmin)
    # overlapping (or touching to round-off): the least separating-axis overlap
    if owner == 0:  # axis of A's edge, deepest vertex of B
        n = nrm
        pb = v.copy()
        pa = pb - sep * n
    else:           # axis of B's edge, deepest vertex of A
        n = -nrm
        pa = v.copy()
        pb = pa + sep * n
    return SignedDistance(sep, pa, pb, n)


def point_polygon_signed_distance(p, P):
    """Signed distance of the point ``p`` to the convex polygon ``P`` (CCW), negative inside.

    Returns ``(d, closest boundary point c, outward unit normal n at c)`` with ``p - c = d n``.
    """
    p, P = np.asarray(p, float), np.asarray(P, float)
    E = np.roll(P, -1, axis=0) - P
    N = np.stack([E[:, 1], -E[:, 0]], axis=1) / np.linalg.norm(E, axis=1)[:, None]
    s = np.einsum("ik,ik->i", p[None, :] - P, N)
    i = int(np.argmax(s))
    if s[i] > 0.0:
        dist, C, t = _vertex_edge(p[None, :], P)
        j = int(np.argmin(dist[0]))
        d, c = float(dist[0, j]), C[0, j]
        if 0.0 < t[0, j] < 1.0 or d <= 1e-12 * np.ptp(P):
            n = N[j] if 0.0 < t[0, j] < 1.0 else N[i]
            return d, p - d * n, n
        return d, c, (p - c) / d
    d = float(s[i])
    return d, p - d * N[i], N[i]


def _vertex_feature(ra: Rect, rb: Rect, k: int) -> SignedDistance:
    """Feature constraint of ``box_contacts="vertices"``: vertex k (0-3) of A vs B, or k-4 of B vs A."""
    if k < 4:
        v = ra.vertices()[k]
        d, c, nb = point_polygon_signed_distance(v, rb.vertices())
        return SignedDistance(d, v.copy(), c, -nb)
    v = rb.vertices()[k - 4]
    d, c, na = point_polygon_signed_distance(v, ra.vertices())
    return SignedDistance(d, c, v.copy(), na)


def signed_distance_rect_rect(rect_a: Rect, rect_b: Rect) -> SignedDistance:
    """Exact signed distance between two rectangles (A = finger side, B = object)."""
    return signed_distance_polygons(rect_a.vertices(), rect_b.vertices())


def support_signed_distance(PA, PB=None, circle=None, samples: int = 20000) -> float:
    """Brute-force signed distance from the support functions (used to check the closed forms).

    For convex sets, ``sd(A, B) = max_u [min_{b in B} u.b - max_{a in A} u.a]`` over unit ``u``
    (the distance from the origin to the Minkowski difference B - A, negative inside).  B is the
    polygon ``PB`` or ``circle = (center, R)``.  Sampled on ``samples`` directions, then the best
    sample is refined by a bounded scalar search over the neighbouring interval (the function is
    unimodal there; at a kink, vertex-vertex case, plain sampling would be only first-order).
    """
    PA = np.asarray(PA, float)

    def f(t):
        t = np.atleast_1d(t)
        U = np.stack([np.cos(t), np.sin(t)], axis=1)
        hA = np.max(PA @ U.T, axis=0)
        if circle is not None:
            lowB = U @ np.asarray(circle[0], float) - circle[1]
        else:
            lowB = np.min(np.asarray(PB, float) @ U.T, axis=0)
        return lowB - hA

    t = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    vals = f(t)
    i = int(np.argmax(vals))
    dt = 2.0 * np.pi / samples
    # search the offset from t[i] (fminbound's tolerance is relative to |x|)
    res = optimize.minimize_scalar(lambda x: -f(t[i] + x)[0], bounds=(-dt, dt), method="bounded",
                                   options=dict(xatol=1e-15, maxiter=2000))
    return float(max(vals[i], -res.fun))


# ---------------------------------------------------------------------------
# finger kinematics
# ---------------------------------------------------------------------------

@dataclass
class LinkPose:
    """World pose of a link: axis end points, centre, angle and its contact rectangle."""

    proximal: np.ndarray
    distal: np.ndarray
    center: np.ndarray
    angle: float
    rect: Rect


@dataclass
class FingerPose:
    """World kinematics of a finger at ``q``.

    ``links``: one :class:`LinkPose` per module; ``pieces``: per module the list of the
    piece-end points of a soft joint (``pieces + 1`` points, first = joint base), ``[]`` for a pin;
    ``fingertip``: distal end of the last link on its axis; ``tendon_length`` (m, for pins up to a
    constant, see the module docstring).
    """

    links: list
    pieces: list
    fingertip: np.ndarray
    tendon_length: float


class _Kin:
    """Local-frame kinematics of one finger with planar spatial twists.

    For every frame we keep ``V`` (3, nf): column j = (omega_j, v0_j), the spatial twist of that body
    for a unit rate of dof j, in finger-local coordinates; a point p on the body moves with
    ``dp/dq_j = v0_j + omega_j perp(p)``.  Upstream twists are inherited unchanged downstream.
    """

    def __init__(self, finger: Finger, qf):
        qf = np.asarray(qf, float)
        nf = finger.dof
        d = finger.tendon_offset
        pos, ang = np.zeros(2), 0.0
        V = np.zeros((3, nf))
        self.links, self.pieces, self.piece_twists = [], [], []
        # tendon: previous hole (local) and its body twist; the base guide does not move
        hole, hole_V = np.array([0.0, d]), np.zeros((3, nf))
        length, dlen = 0.0, np.zeros(nf)
        j = 0
        for mod in finger.modules:
            jt = mod.joint
            if isinstance(jt, SoftJoint):
                s = jt.length / jt.pieces
                pts, Vs = [pos.copy()], [V.copy()]
                for _ in range(jt.pieces):
                    k = qf[j]
                    e, de = _arc(k, s)
                    Rm = _rot(ang)
                    pos = pos + Rm @ e
                    ang = ang + k * s
                    V = V.copy()
                    V[0, j] = s
                    V[1:, j] = Rm @ de - s * _perp(pos)
                    pts.append(pos.copy())
                    Vs.append(V.copy())
                    j += 1
                self.pieces.append(pts)
                self.piece_twists.append(Vs)
                # tendon straight across the joint to the next link's proximal hole
                hb = pos + _rot(ang) @ np.array([0.0, d])
                u = hb - hole
                lu = float(np.linalg.norm(u))
                length += lu
                dlen += (u / lu) @ (self.point_jac(V, hb) - self.point_jac(hole_V, hole))
            else:
                V = V.copy()
                V[0, j] = 1.0
                V[1:, j] = -_perp(pos)
                ang = ang + qf[j]
                length += -d * qf[j]
                dlen[j] += -d
                self.pieces.append([])
                self.piece_twists.append([])
                j += 1
            Ll = mod.link.length
            self.links.append((pos.copy(), ang, V.copy()))
            length += Ll
            pos = pos + _rot(ang) @ np.array([Ll, 0.0])
            hole, hole_V = pos + _rot(ang) @ np.array([0.0, d]), V.copy()
        self.tip = pos
        self.tendon_length = length
        self.tendon_grad = dlen

    @staticmethod
    def point_jac(V, p):
        """Local Jacobian (2, nf) of the material point at local position ``p`` of the body with twist ``V``."""
        return V[1:] + np.outer(_perp(p), V[0])


class _Placement:
    """The affine map local -> world of a finger base (rotation, optional mirror)."""

    def __init__(self, finger: Finger):
        x0, y0, psi = finger.base
        self.b = np.array([x0, y0], float)
        self.sigma = -1.0 if finger.mirror else 1.0
        self.psi = float(psi)
        self.A = _rot(psi) @ np.diag([1.0, self.sigma])

    def point(self, p):
        return self.b + self.A @ p

    def local(self, pw):
        return self.A.T @ (np.asarray(pw, float) - self.b)

    def angle(self, a):
        return self.psi + self.sigma * a


def finger_pose(finger: Finger, qf) -> FingerPose:
    """World kinematics of one finger (see :class:`FingerPose`)."""
    kin, pl = _Kin(finger, qf), _Placement(finger)
    return _finger_pose(finger, kin, pl)


def _finger_pose(finger, kin, pl) -> FingerPose:
    links = []
    for mod, (pos, ang, _) in zip(finger.modules, kin.links):
        Ll, h = mod.link.length, mod.link.height
        prox = pl.point(pos)
        dist = pl.point(pos + _rot(ang) @ np.array([Ll, 0.0]))
        cen = 0.5 * (prox + dist)
        wa = pl.angle(ang)
        links.append(LinkPose(prox, dist, cen, wa, Rect(tuple(cen), wa, (0.5 * Ll, 0.5 * h))))
    pieces = [[pl.point(p) for p in pts] for pts in kin.pieces]
    return FingerPose(links, pieces, pl.point(kin.tip), kin.tendon_length)


# ---------------------------------------------------------------------------
# the scene: energy, gaps and their gradients
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Pair:
    finger: int
    body: str      # "link", "piece" or "object"
    module: int
    piece: int     # piece index for "piece", -1 otherwise
    obj: int
    feature: int = -1  # -1: signed distance of the shapes; 0-3: vertex k of A vs B; 4-7: vertex k-4 of B vs A


@dataclass
class Contact:
    """An active contact. ``normal`` from finger to object; ``force`` = lambda (N) >= 0.

    The force on the object is ``force_on_object = force * normal`` at ``point_object``.
    ``body`` is ``"link"`` (``module`` = link index) or ``"piece"`` (soft joint ``module``, ``piece``),
    or ``"object"`` for an object-object contact (``finger = -1``; ``module`` = index of the first
    object, which plays the finger's role: the normal points from it to object ``obj``, and
    ``point_finger`` lies on it).
    """

    finger: int
    body: str
    module: int
    piece: int
    obj: int
    gap: float
    point_finger: np.ndarray
    point_object: np.ndarray
    normal: np.ndarray
    force: float
    feature: int = -1

    @property
    def force_on_object(self) -> np.ndarray:
        return self.force * self.normal


class Scene:
    """Fingers + objects: ``energy``, ``gradient``, ``gaps``, ``gap_jacobian`` of the full ``q``.

    ``layout`` lists ``(owner, name)`` per coordinate; ``pairs`` the contact pairs (one gap each).
    """

    def __init__(self, fingers, objects=(), gravity=(0.0, 0.0), joint_contacts=True, box_contacts="distance"):
        if box_contacts not in ("distance", "vertices"):
            raise ValueError(f"box_contacts must be 'distance' or 'vertices', got {box_contacts!r}")
        vertex_mode = box_contacts == "vertices"
        self.box_contacts = box_contacts
        if isinstance(fingers, Finger):
            fingers = [fingers]
        self.fingers = list(fingers)
        self.objects = list(objects)
        self.gravity = np.asarray(gravity, float)
        self.offsets, self.layout = [], []
        n = 0
        for i, f in enumerate(self.fingers):
            self.offsets.append(n)
            for mi, m in enumerate(f.modules):
                if isinstance(m.joint, SoftJoint):
                    self.layout += [(f"finger{i}", f"module{mi}.k{p}") for p in range(m.joint.pieces)]
                else:
                    self.layout.append((f"finger{i}", f"module{mi}.theta"))
            n += f.dof
        self.obj_offsets = []
        for i, o in enumerate(self.objects):
            self.obj_offsets.append(n)
            names = ("x", "y", "phi")[: o.dof]
            self.layout += [(f"object{i}", nm) for nm in names]
            n += o.dof
        self.n = n
        self.pairs = []
        for fi, f in enumerate(self.fingers):
            for mi, m in enumerate(f.modules):
                for oi in range(len(self.objects)):
                    feats = range(8) if (vertex_mode and isinstance(self.objects[oi], Box)) else (-1,)
                    if joint_contacts and isinstance(m.joint, SoftJoint) and m.joint.thickness > 0.0:
                        for p in range(m.joint.pieces):
                            self.pairs += [_Pair(fi, "piece", mi, p, oi, k) for k in feats]
                    self.pairs += [_Pair(fi, "link", mi, -1, oi, k) for k in feats]
        # object-object pairs (at least one free): A = object ``module``, B = object ``obj``
        for i in range(len(self.objects)):
            for j in range(i + 1, len(self.objects)):
                if self.objects[i].free or self.objects[j].free:
                    both = isinstance(self.objects[i], Box) and isinstance(self.objects[j], Box)
                    self.pairs += [_Pair(-1, "object", i, -1, j, k) for k in (range(8) if vertex_mode and both else (-1,))]
        # scales: soft dofs by the piece length (z = k s is the piece angle), lengths by Lc
        self.Lc = max([f.total_length for f in self.fingers] + [1e-3])
        sc = []
        for f in self.fingers:
            for m in f.modules:
                if isinstance(m.joint, SoftJoint):
                    sc += [m.joint.pieces / m.joint.length] * m.joint.pieces
                else:
                    sc.append(1.0)
        for o in self.objects:
            sc += [self.Lc, self.Lc, 1.0][: o.dof]
        self.scale = np.array(sc, float)
        g = float(np.linalg.norm(self.gravity))
        e0 = [abs(f.tension) * self.Lc for f in self.fingers]
        for f in self.fingers:
            for m in f.modules:
                e0.append(m.joint.EI / m.joint.length if isinstance(m.joint, SoftJoint) else m.joint.stiffness)
                e0.append(m.link.mass * g * self.Lc)
        for o in self.objects:
            if o.free:
                e0.append((o.mass * g + float(np.linalg.norm(o.force))) * self.Lc)
        self.E0 = max(e0 + [1e-12])

    # --- configuration helpers -------------------------------------------------
    def rest_q(self) -> np.ndarray:
        """Straight fingers, objects at their given poses."""
        q = np.zeros(self.n)
        for o, off in zip(self.objects, self.obj_offsets):
            if o.free:
                q[off:off + 2] = o.center
                if isinstance(o, Box):
                    q[off + 2] = o.angle
        return q

    def finger_q(self, q, i):
        off = self.offsets[i]
        return np.asarray(q, float)[off:off + self.fingers[i].dof]

    def object_pose(self, q, i):
        """``(x, y, phi)`` of object i (fixed objects: their given pose)."""
        o, off = self.objects[i], self.obj_offsets[i]
        if o.free:
            x, y = q[off], q[off + 1]
            phi = q[off + 2] if isinstance(o, Box) else 0.0
        else:
            (x, y), phi = o.center, (o.angle if isinstance(o, Box) else 0.0)
        return float(x), float(y), float(phi)

    def _kins(self, q):
        return [(_Kin(f, self.finger_q(q, i)), _Placement(f)) for i, f in enumerate(self.fingers)]

    # --- energy --------------------------------------------------------------
    def energy_terms(self, q, kins=None):
        """``{name: (E, grad)}`` for ``elastic``, ``tendon``, ``gravity`` and ``load`` (objects)."""
        q = np.asarray(q, float)
        kins = kins or self._kins(q)
        out = {k: [0.0, np.zeros(self.n)] for k in ("elastic", "tendon", "gravity", "load")}
        for i, (f, (kin, pl)) in enumerate(zip(self.fingers, kins)):
            off = self.offsets[i]
            qf = self.finger_q(q, i)
            j = 0
            for mod, (pos, ang, V) in zip(f.modules, kin.links):
                jt = mod.joint
                if isinstance(jt, SoftJoint):
                    s = jt.length / jt.pieces
                    kk = qf[j:j + jt.pieces]
                    out["elastic"][0] += 0.5 * jt.EI * s * float(kk @ kk)
                    out["elastic"][1][off + j:off + j + jt.pieces] += jt.EI * s * kk
                    j += jt.pieces
                else:
                    out["elastic"][0] += 0.5 * jt.stiffness * qf[j] ** 2
                    out["elastic"][1][off + j] += jt.stiffness * qf[j]
                    j += 1
                if mod.link.mass and np.any(self.gravity):
                    c = pos + _rot(ang) @ np.array([0.5 * mod.link.length, 0.0])
                    out["gravity"][0] += -mod.link.mass * float(self.gravity @ pl.point(c))
                    Jw = pl.A @ kin.point_jac(V, c)
                    out["gravity"][1][off:off + f.dof] += -mod.link.mass * (Jw.T @ self.gravity)
            out["tendon"][0] += f.tension * kin.tendon_length
            out["tendon"][1][off:off + f.dof] += f.tension * kin.tendon_grad
        for i, o in enumerate(self.objects):
            if not o.free:
                continue
            off = self.obj_offsets[i]
            c = q[off:off + 2]
            F = o.mass * self.gravity + np.asarray(o.force, float)
            out["load"][0] += -float(F @ c)
            out["load"][1][off:off + 2] += -F
            if isinstance(o, Box):
                out["load"][0] += -o.torque * q[off + 2]
                out["load"][1][off + 2] += -o.torque
        return {k: (float(v[0]), v[1]) for k, v in out.items()}

    def energy(self, q) -> float:
        return sum(e for e, _ in self.energy_terms(q).values())

    def gradient(self, q) -> np.ndarray:
        return sum(g for _, g in self.energy_terms(q).values())

    # --- gaps ----------------------------------------------------------------
    def _object_shape(self, q, oi):
        x, y, phi = self.object_pose(q, oi)
        o = self.objects[oi]
        if isinstance(o, Circle):
            return ("circle", np.array([x, y]), o.radius)
        return ("rect", Rect((x, y), phi, tuple(o.half_size)))

    def _body_shape(self, pair, kins):
        kin, pl = kins[pair.finger]
        f = self.fingers[pair.finger]
        if pair.body == "link":
            pos, ang, V = kin.links[pair.module]
            Ll, h = f.modules[pair.module].link.length, f.modules[pair.module].link.height
            cen = pl.point(pos + _rot(ang) @ np.array([0.5 * Ll, 0.0]))
            return Rect(tuple(cen), pl.angle(ang), (0.5 * Ll, 0.5 * h))
        pts = kin.pieces[pair.module]
        a, b = pl.point(pts[pair.piece]), pl.point(pts[pair.piece + 1])
        c = b - a
        t = f.modules[pair.module].joint.thickness
        return Rect(tuple(0.5 * (a + b)), math.atan2(c[1], c[0]), (0.5 * float(np.linalg.norm(c)), 0.5 * t))

    def _finger_point_jac(self, pair, kins, pw):
        """World Jacobian (2, nf) of the material point of the finger body at world ``pw``."""
        kin, pl = kins[pair.finger]
        if pair.body == "link":
            V = kin.links[pair.module][2]
            return pl.A @ kin.point_jac(V, pl.local(pw))
        pts, Vs = kin.pieces[pair.module], kin.piece_twists[pair.module]
        i = pair.piece
        a, b = pl.point(pts[i]), pl.point(pts[i + 1])
        Ja = pl.A @ kin.point_jac(Vs[i], pts[i])
        Jb = pl.A @ kin.point_jac(Vs[i + 1], pts[i + 1])
        c = b - a
        lc = float(np.linalg.norm(c))
        e = c / lc
        nperp = _perp(e)
        u = float((pw - a) @ e) / lc
        v = float((pw - a) @ nperp)
        dc = Jb - Ja
        de = (np.eye(2) - np.outer(e, e)) @ dc / lc
        return Ja + u * dc + v * _perp(de)

    def _object_point_jac(self, q, oi, pw):
        o = self.objects[oi]
        J = np.zeros((2, o.dof))
        if o.free:
            J[:, :2] = np.eye(2)
            if isinstance(o, Box):
                J[:, 2] = _perp(np.asarray(pw) - q[self.obj_offsets[oi]:self.obj_offsets[oi] + 2])
        return J

    def contact_geometry(self, q, kins=None, which=None):
        """``[SignedDistance]`` per pair (A = finger body or first object, B = object).

        ``which``: indices of the pairs to evaluate (default all).
        """
        q = np.asarray(q, float)
        kins = kins or self._kins(q)
        out = []
        for pr in (self.pairs if which is None else [self.pairs[c] for c in which]):
            shp = self._object_shape(q, pr.obj)
            if pr.feature >= 0:  # rectangle-rectangle, one vertex against the other polygon
                ra = self._object_shape(q, pr.module)[1] if pr.body == "object" else self._body_shape(pr, kins)
                out.append(_vertex_feature(ra, shp[1], pr.feature))
                continue
            if pr.body == "object":
                a = self._object_shape(q, pr.module)
                if a[0] == "circle" and shp[0] == "circle":
                    dv = shp[1] - a[1]
                    dist = float(np.linalg.norm(dv))
                    n = dv / dist
                    pa = a[1] + a[2] * n
                    out.append(SignedDistance(dist - a[2] - shp[2], pa, shp[1] - shp[2] * n, n))
                elif a[0] == "circle":
                    sd = signed_distance_circle_rect(a[1], a[2], shp[1])
                    out.append(SignedDistance(sd.distance, sd.point_b, sd.point_a, -sd.normal))
                elif shp[0] == "circle":
                    out.append(signed_distance_circle_rect(shp[1], shp[2], a[1]))
                else:
                    out.append(signed_distance_rect_rect(a[1], shp[1]))
                continue
            body = self._body_shape(pr, kins)
            if shp[0] == "circle":
                out.append(signed_distance_circle_rect(shp[1], shp[2], body))
            else:
                out.append(signed_distance_rect_rect(body, shp[1]))
        return out

    def gaps(self, q) -> np.ndarray:
        return np.array([sd.distance for sd in self.contact_geometry(q)])

    def gaps_and_jacobian(self, q, which=None):
        """``(g (m,), G = dg/dq (m, n), [SignedDistance])`` for all pairs or those in ``which``."""
        q = np.asarray(q, float)
        kins = self._kins(q)
        geo = self.contact_geometry(q, kins, which)
        prs = self.pairs if which is None else [self.pairs[c] for c in which]
        G = np.zeros((len(prs), self.n))
        for c, (pr, sd) in enumerate(zip(prs, geo)):
            if pr.body == "object":
                oa = self.objects[pr.module]
                if oa.free:
                    oo = self.obj_offsets[pr.module]
                    G[c, oo:oo + oa.dof] = -sd.normal @ self._object_point_jac(q, pr.module, sd.point_a)
            else:
                off = self.offsets[pr.finger]
                nf = self.fingers[pr.finger].dof
                G[c, off:off + nf] = -sd.normal @ self._finger_point_jac(pr, kins, sd.point_a)
            o = self.objects[pr.obj]
            if o.free:
                oo = self.obj_offsets[pr.obj]
                G[c, oo:oo + o.dof] = sd.normal @ self._object_point_jac(q, pr.obj, sd.point_b)
        return np.array([sd.distance for sd in geo]), G, geo

    def gap_jacobian(self, q) -> np.ndarray:
        return self.gaps_and_jacobian(q)[1]


# ---------------------------------------------------------------------------
# equilibrium
# ---------------------------------------------------------------------------

@dataclass
class Equilibrium:
    """Frictionless equilibrium (a local constrained minimum of the potential energy).

    ``q`` full coordinates (see :attr:`Scene.layout`); ``finger_q``: per finger; ``fingers``:
    :class:`FingerPose` per finger; ``fingertips``: (2,) per finger; ``object_poses``: ``(x, y, phi)``
    per object; ``contacts``: the active :class:`Contact` list; ``gaps`` and ``multipliers``: per
    pair of ``scene.pairs`` (lambda = 0 off the active set); ``object_forces``: per object
    ``(F (2,), M)``, the total contact force on it and its moment about the object's centre (for a
    free object in equilibrium ``F + m gravity + force = 0`` and ``M + torque = 0``).
    KKT quality: ``stationarity`` = ``|S (grad E - G^T lambda)|_inf`` divided by the largest of the
    same norms of the individual force terms (elastic, tendon, gravity, loads, contacts), ``S`` the
    coordinate scales (so every entry is an energy); ``min_force`` = least lambda on the active set
    (N); ``min_gap`` (m, over all pairs); ``active_gap`` = max ``|g_c|`` over the active set (m,
    complementarity).  ``success`` when the optimizer converged (or the polish did) and
    ``stationarity <= stat_tol``, ``min_gap >= -gap_tol``, ``active_gap <= gap_tol``,
    ``min_force >= -force_tol``.  ``indeterminate``: the active gradients are linearly dependent
    (e.g. flat face-on-face contacts in ``box_contacts="vertices"``, statically indeterminate): the
    multipliers are then one non-negative solution, not the only one.  ``optimizer_multipliers``: with
    ``method="trust-constr"``, its own multipliers (``-v``, in N, per pair, at the optimizer's point
    before the polish), else ``None``.
    """

    q: np.ndarray
    finger_q: list
    fingers: list
    fingertips: list
    object_poses: list
    contacts: list
    gaps: np.ndarray
    multipliers: np.ndarray
    object_forces: list
    energy: float
    stationarity: float
    min_gap: float
    active_gap: float
    min_force: float
    indeterminate: bool
    success: bool
    polished: bool
    message: str
    scene: Scene = field(repr=False)
    optimizer_multipliers: np.ndarray = None


def _kkt(scene: Scene, q, active):
    """Multipliers on ``active`` and the relative stationarity residual.

    ``lambda_A = argmin |S (grad E - G_A^T lambda)|`` subject to ``lambda >= 0`` (non-negative least
    squares, Lawson-Hanson; equal to the plain least squares when that one is non-negative).  Returns
    ``(lambda (all pairs), stationarity, g, geometry, indeterminate)``; ``indeterminate`` when the
    active gradients are linearly dependent (the multipliers are then not unique).
    """
    terms = scene.energy_terms(q)
    gE = sum(g for _, g in terms.values())
    g, G, geo = scene.gaps_and_jacobian(q) if scene.pairs else (np.zeros(0), np.zeros((0, scene.n)), [])
    S = scene.scale  # z = q / scale, so dE/dz = scale * dE/dq (an energy)
    lam = np.zeros(len(scene.pairs))
    indeterminate = False
    if len(active):
        A = (G[active] * S).T / scene.Lc
        lam_a, _ = optimize.nnls(A, gE * S / scene.E0)
        lam[active] = lam_a * scene.E0 / scene.Lc
        sv = np.linalg.svd(A, compute_uv=False)
        indeterminate = bool(len(active) > A.shape[0] or sv[-1] < 1e-9 * sv[0])
    r = (gE - G.T @ lam) * S
    ref = [np.max(np.abs(t[1] * S)) for t in terms.values()] + [np.max(np.abs((G.T @ lam) * S), initial=0.0)]
    ref = max(max(ref), 1e-300)
    return lam, float(np.max(np.abs(r), initial=0.0)) / ref, g, geo, indeterminate


def solve_equilibrium(fingers, objects=(), *, gravity=(0.0, 0.0), joint_contacts=True, box_contacts="distance",
                      q0=None, steps=1,
                      method="SLSQP", polish=True, active_tol=1e-9, stat_tol=1e-8, gap_tol=1e-9,
                      force_tol=1e-9, maxiter=2000, max_piece_angle=0.5 * math.pi) -> Equilibrium:
    """Frictionless equilibrium: ``min E(q)`` s.t. ``g_c(q) >= 0`` (see the module docstring).

    ``q0``: start (default :meth:`Scene.rest_q`, straight fingers).  ``steps``: the tensions are
    ramped linearly in that many solves, each started from the previous one (follows the closing).
    ``method``: ``"SLSQP"`` (multipliers by least squares on the stationarity condition over the
    active set ``g < active_tol * Lc``) or ``"trust-constr"`` (its ``v`` is used as the start of the
    same least squares).  ``polish``: then solve the KKT equations of that active set
    (``grad E = G_A^T lambda``, ``g_A = 0``) with MINPACK hybr to machine precision, dropping
    contacts with negative multipliers and adding violated ones (at most 10 rounds); the polished
    point is kept only if it is feasible and its multipliers are non-negative.
    """
    if isinstance(fingers, Finger):
        fingers = [fingers]
    fingers = list(fingers)
    scene = Scene(fingers, objects, gravity, joint_contacts, box_contacts)
    q = scene.rest_q() if q0 is None else np.array(q0, float)
    message = ""
    ok = True
    for step in range(1, steps + 1):
        fs = [replace(f, tension=f.tension * step / steps) for f in fingers]
        sc = Scene(fs, objects, gravity, joint_contacts, box_contacts)
        q, ok, message, v = _minimize(sc, q, method, maxiter, max_piece_angle)
    eq = _finish(scene, q, ok, message, polish, active_tol, stat_tol, gap_tol, force_tol, v)
    eq.optimizer_multipliers = v
    return eq


def _minimize(scene: Scene, q, method, maxiter, max_piece_angle):
    S, E0, Lc = scene.scale, scene.E0, scene.Lc
    # bounds on the scaled coordinates: piece angles k s and pin angles; objects unbounded
    lo = np.array([-max_piece_angle if nm.split(".")[-1].startswith("k") else -math.pi
                   if own.startswith("finger") else -np.inf for own, nm in scene.layout])
    bounds = optimize.Bounds(lo, -lo)
    cache = {}

    def ev(z):
        key = z.tobytes()
        if key not in cache:
            qq = z * S
            terms = scene.energy_terms(qq)
            e = sum(t[0] for t in terms.values())
            gr = sum(t[1] for t in terms.values())
            if scene.pairs:
                g, G, _ = scene.gaps_and_jacobian(qq)
            else:
                g, G = np.zeros(0), np.zeros((0, scene.n))
            cache.clear()
            cache[key] = (e / E0, gr * S / E0, g / Lc, G * S / Lc)
        return cache[key]

    z0 = q / S
    cons = []
    if scene.pairs:
        if method == "SLSQP":
            cons = [dict(type="ineq", fun=lambda z: ev(z)[2], jac=lambda z: ev(z)[3])]
        else:
            cons = [optimize.NonlinearConstraint(lambda z: ev(z)[2], 0.0, np.inf, jac=lambda z: ev(z)[3],
                                                 hess=optimize.BFGS())]
    if method == "SLSQP":
        res = optimize.minimize(lambda z: ev(z)[0], z0, jac=lambda z: ev(z)[1], method="SLSQP",
                                constraints=cons, bounds=bounds, options=dict(ftol=1e-12, maxiter=maxiter))
    elif method == "trust-constr":
        res = optimize.minimize(lambda z: ev(z)[0], z0, jac=lambda z: ev(z)[1], method="trust-constr",
                                hess=optimize.BFGS(), constraints=cons, bounds=bounds,
                                options=dict(gtol=1e-12, xtol=1e-14, maxiter=maxiter))
    else:
        raise ValueError(f"method must be 'SLSQP' or 'trust-constr', got {method!r}")
    ok = bool(res.success) or (method == "trust-constr" and res.status in (1, 2))
    v = None
    if method == "trust-constr" and scene.pairs:
        v = -np.asarray(res.v[0], float) * E0 / Lc  # scipy's sign: grad f + v . grad c = 0
    return res.x * S, ok, str(res.message), v


def _polish(scene: Scene, q, active, method="hybr"):
    """Solve ``[grad E - G_A^T lam; g_A] = 0`` (scaled) from ``q``; returns (q, lam_A) or None.

    ``method="hybr"`` (MINPACK Powell hybrid) for independent constraints, ``"lm"`` (Levenberg-Marquardt,
    tolerates the rank deficiency of dependent constraints) otherwise.
    """
    S, E0, Lc = scene.scale, scene.E0, scene.Lc
    n, m = scene.n, len(active)
    lam0, *_ = np.linalg.lstsq((scene.gaps_and_jacobian(q, active)[1] * S / Lc).T,
                               scene.gradient(q) * S / E0, rcond=None) if m else (np.zeros(0),)

    def F(x):
        qq = x[:n] * S
        try:
            gr = scene.gradient(qq) * S / E0
            if not m:
                return gr
            g, G, _ = scene.gaps_and_jacobian(qq, active)
            r = np.concatenate([gr - (G * S / Lc).T @ x[n:], g / Lc])
        except (FloatingPointError, ZeroDivisionError, ValueError):
            r = np.full(n + m, 1e10)
        return r if np.all(np.isfinite(r)) else np.full(n + m, 1e10)

    x0 = np.concatenate([q / S, lam0])
    if method == "hybr":
        sol = optimize.root(F, x0, method="hybr", options=dict(xtol=1e-15, maxfev=200 * (n + m + 1)))
    else:
        sol = optimize.root(F, x0, method="lm", options=dict(xtol=1e-15, ftol=1e-15, maxiter=200 * (n + m + 1)))
    if not np.all(np.isfinite(sol.x)) or np.max(np.abs(F(sol.x))) > 1e-10:
        return None
    return sol.x[:n] * S, sol.x[n:] * E0 / Lc


def _finish(scene, q, ok, message, polish, active_tol, stat_tol, gap_tol, force_tol, v=None) -> Equilibrium:
    Lc = scene.Lc
    g = scene.gaps(q) if scene.pairs else np.zeros(0)
    active = [c for c in range(len(g)) if g[c] < active_tol * Lc]
    if v is not None and len(v) and np.max(v) > 0.0:  # interior point: the gaps stay open by ~barrier
        active = sorted(set(active) | {c for c in range(len(g)) if v[c] > 1e-6 * np.max(v) and g[c] < 1e-3 * Lc})
    lam, stat, g, geo, indet = _kkt(scene, q, active)
    polished = False
    if polish:
        act = list(active)
        for _ in range(10):
            res = _polish(scene, q, act, "lm" if indet else "hybr")
            if res is None:
                break
            qp, lam_a = res
            gp = scene.gaps(qp) if scene.pairs else np.zeros(0)
            viol = [c for c in range(len(gp)) if c not in act and gp[c] < -gap_tol]
            if not viol:  # certify with the non-negative multipliers at the polished point
                act_p = sorted(set(act) | {c for c in range(len(gp)) if gp[c] < active_tol * Lc})
                kk = _kkt(scene, qp, act_p)
                if kk[1] <= stat_tol and np.max(np.abs(gp[act_p]), initial=0.0) <= gap_tol:
                    q, polished, active = qp, True, act_p
                    lam, stat, g, geo, indet = kk
                    break
            neg = [c for c, l in zip(act, lam_a) if l < -force_tol]
            if not neg and not viol:
                break
            act = sorted((set(act) - set(neg)) | set(viol))
    min_gap = float(np.min(g, initial=np.inf))
    active_gap = float(np.max(np.abs(g[active]), initial=0.0))
    min_force = float(np.min(lam[active], initial=np.inf)) if active else np.inf
    contacts = []
    for c in active:
        pr, sd = scene.pairs[c], geo[c]
        contacts.append(Contact(pr.finger, pr.body, pr.module, pr.piece, pr.obj, float(g[c]), sd.point_a,
                                sd.point_b, sd.normal, float(lam[c]), pr.feature))
    obj_forces = []
    for oi in range(len(scene.objects)):
        x, y, _ = scene.object_pose(q, oi)
        F, M = np.zeros(2), 0.0
        for ct in contacts:
            for sign, p, hit in ((1.0, ct.point_object, ct.obj == oi),
                                 (-1.0, ct.point_finger, ct.body == "object" and ct.module == oi)):
                if hit:
                    f = sign * ct.force_on_object
                    F += f
                    r = p - np.array([x, y])
                    M += float(r[0] * f[1] - r[1] * f[0])
        obj_forces.append((F, M))
    kins = scene._kins(q)
    poses = [_finger_pose(f, kin, pl) for f, (kin, pl) in zip(scene.fingers, kins)]
    success = bool((ok or polished) and stat <= stat_tol and min_gap >= -gap_tol and active_gap <= gap_tol
                   and min_force >= -force_tol)
    return Equilibrium(q=q, finger_q=[scene.finger_q(q, i).copy() for i in range(len(scene.fingers))],
                       fingers=poses, fingertips=[p.fingertip for p in poses],
                       object_poses=[scene.object_pose(q, i) for i in range(len(scene.objects))],
                       contacts=contacts, gaps=g, multipliers=lam, object_forces=obj_forces, indeterminate=indet,
                       energy=scene.energy(q), stationarity=stat, min_gap=min_gap, active_gap=active_gap,
                       min_force=min_force,
                       success=success, polished=polished, message=message, scene=scene)


# ---------------------------------------------------------------------------
# hand statics of pin fingers (independent closed forms)
# ---------------------------------------------------------------------------

@dataclass
class HandStatics:
    """``W lambda = tau``: ``forces`` lambda (m,) N, ``tau`` (n,) N m, ``W`` (n, m) with column c
    ``J_c^T n_c``, ``residual = |W lambda - tau|_inf / |tau|_inf`` (0 when square and regular)."""

    forces: np.ndarray
    tau: np.ndarray
    W: np.ndarray
    residual: float


def _pin_chain(finger: Finger, theta):
    """Own forward kinematics of a pin finger: joint origins, link angles (world)."""
    x0, y0, psi = finger.base
    sg = -1.0 if finger.mirror else 1.0
    o = np.array([x0, y0], float)
    phi = float(psi)
    origins, angles = [], []
    for mod, th in zip(finger.modules, theta):
        if not isinstance(mod.joint, PinJoint):
            raise TypeError("pin_hand_statics needs a finger of pin joints only")
        phi += sg * th
        origins.append(o.copy())
        angles.append(phi)
        o = o + mod.link.length * np.array([math.cos(phi), math.sin(phi)])
    return origins, angles, sg


def pin_hand_statics(finger: Finger, theta, contacts, gravity=(0.0, 0.0)) -> HandStatics:
    """Contact normal forces of a pin finger in a known contact configuration.

    Joint balance (virtual work): ``T d - k_j theta_j + tau_g,j = sum_c (J_c^T n_c)_j lambda_c`` with
    ``J_c[:, j] = s perp(p_c - o_j)`` for joints ``j <= link(c)`` (``s = -1`` if mirrored), ``n_c`` the
    normal from the finger to the object, ``lambda_c`` the force on the object along ``n_c``, and
    ``tau_g = sum_links m J(c_link)^T gravity``.  ``contacts``: ``[(link_index, point_world,
    normal_world)]``.  Square systems are solved exactly, others by least squares.
    """
    theta = np.asarray(theta, float)
    origins, angles, sg = _pin_chain(finger, theta)
    n = len(theta)
    g = np.asarray(gravity, float)
    tau = np.array([finger.tension * finger.tendon_offset - m.joint.stiffness * t
                    for m, t in zip(finger.modules, theta)])
    for i, mod in enumerate(finger.modules):
        if mod.link.mass:
            c = origins[i] + 0.5 * mod.link.length * np.array([math.cos(angles[i]), math.sin(angles[i])])
            for j in range(i + 1):
                tau[j] += mod.link.mass * sg * float(_perp(c - origins[j]) @ g)
    W = np.zeros((n, len(contacts)))
    for c, (li, p, nrm) in enumerate(contacts):
        for j in range(li + 1):
            W[j, c] = sg * float(_perp(np.asarray(p, float) - origins[j]) @ np.asarray(nrm, float))
    if W.shape[0] == W.shape[1]:
        lam = np.linalg.solve(W, tau)
    else:
        lam, *_ = np.linalg.lstsq(W, tau, rcond=None)
    res = float(np.max(np.abs(W @ lam - tau)) / max(np.max(np.abs(tau)), 1e-300))
    return HandStatics(lam, tau, W, res)


def pin_circle_contact(finger: Finger, theta, center, radius, link: int):
    """Contact of link ``link`` of a pin finger with a circle: ``(link, point_on_link, normal, gap)``.

    The closest point of the link rectangle to the centre (clamped in the link frame), the unit
    normal from it toward the centre, and ``gap = distance - R``.
    """
    origins, angles, sg = _pin_chain(finger, theta)
    mod = finger.modules[link]
    c, s = math.cos(angles[link]), math.sin(angles[link])
    ex, ey = np.array([c, s]), sg * np.array([-s, c])  # ey: the local closing side in the world
    r = np.asarray(center, float) - origins[link]
    u = float(np.clip(r @ ex, 0.0, mod.link.length))
    v = float(np.clip(r @ ey, -0.5 * mod.link.height, 0.5 * mod.link.height))
    p = origins[link] + u * ex + v * ey
    dv = np.asarray(center, float) - p
    dist = float(np.linalg.norm(dv))
    return link, p, dv / dist, dist - radius


def single_pin_circle_closed_form(stiffness, tendon_offset, tension, link_length, link_height, center, radius):
    """One pin at the origin (heading 0), link along x, closing on a fixed circle above it.

    The closing face ``y_local = h/2`` first touches the circle when the centre's local height
    ``rho cos(theta + alpha)`` (``rho = |c|``, ``alpha = atan2(c_x, c_y)``) equals ``h/2 + R``:
    ``theta_c = acos((h/2 + R)/rho) - alpha``.  The contact point lies at local
    ``x_c = rho sin(theta_c + alpha)`` on the face; if ``T d > k theta_c`` the contact is active
    and ``lambda = (T d - k theta_c) / x_c``.  Returns ``dict(theta, contact_x, force, point, normal)``
    (``force = 0`` and ``theta = T d / k`` if the finger stops short of the circle).
    """
    cx, cy = center
    rho, alpha = math.hypot(cx, cy), math.atan2(cx, cy)
    th = math.acos((0.5 * link_height + radius) / rho) - alpha
    xc = rho * math.sin(th + alpha)
    if not 0.0 <= xc <= link_length:
        raise ValueError("the circle does not touch the face of the link (corner contact)")
    free = tension * tendon_offset / stiffness
    if free <= th:
        return dict(theta=free, contact_x=xc, force=0.0, point=None, normal=None)
    lam = (tension * tendon_offset - stiffness * th) / xc
    ex, ey = np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])
    return dict(theta=th, contact_x=xc, force=lam, point=xc * ex + 0.5 * link_height * ey, normal=ey)


# ---------------------------------------------------------------------------
# symmetric two-finger pinch
# ---------------------------------------------------------------------------

def pull_out_force(normal_forces, mu: float) -> float:
    """Largest force along z (out of the gripper plane) that Coulomb friction can resist:
    ``mu * sum(lambda)``.  Assumes the in-plane friction is unused (frictionless in-plane balance)
    and that the z load does not change the normal forces (the planar model)."""
    return float(mu * np.sum(normal_forces))


@dataclass
class PinchResult:
    """``equilibrium``; ``finger_forces``: total normal force of each finger (2,) N (right, left);
    ``total_normal`` N; ``mu``; ``pull_out`` = mu * total_normal (N)."""

    equilibrium: Equilibrium
    finger_forces: np.ndarray
    total_normal: float
    mu: float
    pull_out: float


def symmetric_pinch(finger: Finger, box: Box, half_spacing: float, mu: float, **solve_kwargs) -> PinchResult:
    """Two copies of ``finger`` mirror-symmetric about the world y axis pinch the fixed ``box``.

    Finger 0 has its base at ``(+half_spacing, 0)``, heading +y (pi/2), closing toward -x; finger 1
    is its mirror image at ``(-half_spacing, 0)`` (``mirror=True``), closing toward +x.  Both have the
    template's tension (ideal differential).  The box must be fixed (frictionless in-plane contact
    cannot hold a free box along the faces).
    """
    if box.free:
        raise ValueError("symmetric_pinch needs a fixed box")
    right = replace(finger, base=(half_spacing, 0.0, 0.5 * math.pi), mirror=False)
    left = replace(finger, base=(-half_spacing, 0.0, 0.5 * math.pi), mirror=True)
    eq = solve_equilibrium([right, left], [box], **solve_kwargs)
    ff = np.zeros(2)
    for c in eq.contacts:
        ff[c.finger] += c.force
    tot = float(ff.sum())
    return PinchResult(eq, ff, tot, mu, pull_out_force([c.force for c in eq.contacts], mu))


# ---------------------------------------------------------------------------
# verification
# ---------------------------------------------------------------------------

def example_pin_finger(n=3, k=0.05, d=0.006, T=2.0, Ll=0.03, h=0.012, **kw) -> Finger:
    """A pin finger of ``n`` equal modules (default stiffness 0.05 N m/rad, d = 6 mm, T = 2 N)."""
    return Finger(tuple(Module(PinJoint(k), Link(Ll, h)) for _ in range(n)), d, T, **kw)


def example_soft_finger(n=3, EI=6.22e6 * 0.015 * 0.004**3 / 12, L=0.010, pieces=4, d=0.006, T=2.0,
                        Ll=0.025, h=0.012, t=0.004, mass=0.0, **kw) -> Finger:
    """A soft finger of ``n`` modules (default: TPU 15 x 4 mm joints 10 mm long, 25 mm links)."""
    return Finger(tuple(Module(SoftJoint(L, EI, pieces, t), Link(Ll, h, mass)) for _ in range(n)), d, T, **kw)


def v_groove(vertex=(0.06, -0.02), half_length=0.02, half_thickness=0.005, opening=0.5 * math.pi):
    """Two fixed boxes forming a V: walls at ``+-opening/2`` from the vertical, inner faces crossing at ``vertex``.

    Each wall's inner face extends ``half_thickness`` past the vertex (into the other wall), so that
    an object in the groove never touches a wall corner.
    """
    v = np.asarray(vertex, float)
    walls = []
    for al in (0.5 * math.pi + 0.5 * opening, 0.5 * math.pi - 0.5 * opening):  # left, right wall
        u = np.array([math.cos(al), math.sin(al)])
        inner = np.array([-u[1], u[0]]) if al < 0.5 * math.pi else np.array([u[1], -u[0]])
        c = v + (half_length - half_thickness) * u - half_thickness * inner
        walls.append(Box((half_length, half_thickness), tuple(c), al))
    return walls


def soft_joint_tendon_continuum(length, EI, d, T, rtol=1e-13):
    """Continuum (elastica) shape of one soft joint bent by the chord tendon, for the PCC convergence check.

    Base at the origin, heading 0; guide ``G = (0, d)``; the tendon pulls the distal hole
    ``H = r(L) + d n(L)`` toward ``G`` with ``T``, so the bending moment at ``X`` is the moment of that
    force about ``r(X)``: ``EI theta'(X) = T (H - r(X)) x u``, ``u = (G - H)/|G - H|``; ``x' = cos theta``,
    ``y' = sin theta``.  ``H`` is found by MINPACK hybr on ``H = hole(H)`` (DOP853 at ``rtol``).
    Returns ``dict(theta_tip, tip (2,), hole (2,), chord)``.
    """
    G = np.array([0.0, d])

    def shoot(H):
        u = (G - H) / np.linalg.norm(G - H)

        def rhs(X, y):
            th, x, yy = y
            rr = H - np.array([x, yy])
            return [T / EI * (rr[0] * u[1] - rr[1] * u[0]), math.cos(th), math.sin(th)]

        sol = integrate.solve_ivp(rhs, (0.0, length), [0.0, 0.0, 0.0], method="DOP853", rtol=rtol,
                                  atol=1e-15 * length)
        th, x, yy = sol.y[:, -1]
        return th, np.array([x, yy]), np.array([x, yy]) + d * np.array([-math.sin(th), math.cos(th)])

    H = optimize.root(lambda H: shoot(H)[2] - H, np.array([length, d]), method="hybr",
                      options=dict(xtol=1e-15)).x
    th, tip, hole = shoot(H)
    return dict(theta_tip=float(th), tip=tip, hole=hole, chord=float(np.linalg.norm(hole - G)))


def _fd(f, x, h):
    x = np.asarray(x, float)
    cols = []
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h[i] if np.ndim(h) else h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2.0 * e[i]))
    return np.array(cols).T


def check_pin_free() -> dict:
    """Pin finger, no object (rotated base, and mirrored): ``theta_j = T d / k_j`` exactly."""
    out = {}
    for mirror in (False, True):
        f = Finger(tuple(Module(PinJoint(k), Link(0.03, 0.012)) for k in (0.05, 0.03, 0.02)), 0.006, 2.0,
                   base=(0.01, -0.02, 0.3), mirror=mirror)
        eq = solve_equilibrium(f)
        exact = np.array([2.0 * 0.006 / k for k in (0.05, 0.03, 0.02)])
        out[f"pin_free_theta_rel_mirror={mirror}"] = float(np.max(np.abs(eq.q / exact - 1.0)))
    return out


def check_one_pin_circle() -> dict:
    """One pin pressing a fixed circle: multiplier vs hand statics vs the closed form."""
    f1 = example_pin_finger(1, k=0.02, T=4.0, Ll=0.04)
    circ = Circle(0.01, (0.02, 0.03))
    cf = single_pin_circle_closed_form(0.02, 0.006, 4.0, 0.04, 0.012, circ.center, circ.radius)
    out = {}
    for method in ("SLSQP", "trust-constr"):
        for polish in (False, True):
            eq = solve_equilibrium(f1, [circ], method=method, polish=polish)
            (ct,) = eq.contacts
            hs = pin_hand_statics(f1, eq.q, [(0, ct.point_finger, ct.normal)])
            tag = f"{method},polish={polish}"
            out[f"one_pin_theta_vs_closed_form_abs[{tag}]"] = abs(float(eq.q[0]) - cf["theta"])
            out[f"one_pin_lambda_vs_closed_form_rel[{tag}]"] = abs(ct.force / cf["force"] - 1.0)
            out[f"one_pin_lambda_vs_hand_statics_rel[{tag}]"] = abs(ct.force / hs.forces[0] - 1.0)
            out[f"one_pin_stationarity[{tag}]"] = eq.stationarity
            if method == "trust-constr":
                out[f"one_pin_trust_constr_v_vs_closed_form_rel[{tag}]"] = abs(
                    float(np.max(eq.optimizer_multipliers)) / cf["force"] - 1.0)
    out["one_pin_closed_form_force_N"] = cf["force"]
    return out


def check_two_pin_circle() -> dict:
    """Two pins wrapping a fixed circle (two contacts, square hand statics); and with gravity."""
    out = {}
    f2 = example_pin_finger(2, k=0.02, T=3.0, Ll=0.03)
    circ2 = Circle(0.02, (0.016, 0.028))
    eq = solve_equilibrium(f2, [circ2])
    out["two_pin_contacts"] = float(len(eq.contacts))
    lam = np.array([c.force for c in eq.contacts])
    hs = pin_hand_statics(f2, eq.q, [(c.module, c.point_finger, c.normal) for c in eq.contacts])
    out["two_pin_lambda_vs_hand_statics_rel"] = float(np.max(np.abs(lam / hs.forces - 1.0)))
    own = [pin_circle_contact(f2, eq.q, circ2.center, circ2.radius, c.module)[:3] for c in eq.contacts]
    out["two_pin_lambda_vs_own_geometry_rel"] = float(
        np.max(np.abs(lam / pin_hand_statics(f2, eq.q, own).forces - 1.0)))
    # heavy links, gravity, rotated and mirrored base: hand statics with gravity torques
    fg = Finger(tuple(Module(PinJoint(0.02), Link(0.03, 0.012, 0.05)) for _ in range(2)), 0.006, 3.0,
                base=(0.0, 0.0, 0.4), mirror=True)
    # the same circle, expressed in the rotated/mirrored base frame
    A = _rot(0.4) @ np.diag([1.0, -1.0])
    circg = Circle(0.02, tuple(A @ np.array([0.016, 0.028])))
    eq = solve_equilibrium(fg, [circg], gravity=(0.0, -9.81))
    lam = np.array([c.force for c in eq.contacts])
    hs = pin_hand_statics(fg, eq.q, [(c.module, c.point_finger, c.normal) for c in eq.contacts], gravity=(0.0, -9.81))
    out["two_pin_gravity_contacts"] = float(len(eq.contacts))
    out["two_pin_gravity_lambda_vs_hand_statics_rel"] = float(np.max(np.abs(lam / hs.forces - 1.0)))
    out["two_pin_gravity_stationarity"] = eq.stationarity
    return out


def check_gradients(seed=1) -> dict:
    """Energy gradient and gap Jacobian vs central differences (step 1e-6 of the scaled coordinates).

    Two fingers (soft with link masses; pin, mirrored), a free circle, a free box, a fixed box, gravity;
    random configurations (many pairs penetrating); both ``box_contacts`` modes.  The gap error is
    per unit scaled coordinate, relative to ``Lc``.
    """
    rng = np.random.default_rng(seed)
    fs = example_soft_finger(3, pieces=3, mass=0.005, base=(0.0, 0.0, 0.2))
    fp = example_pin_finger(2, base=(0.09, 0.0, 2.6), mirror=True)
    objs = [Circle(0.015, (0.05, 0.03), free=True, mass=0.05, force=(0.3, -0.2)),
            Box((0.012, 0.008), (0.06, 0.05), 0.4, free=True, mass=0.02, torque=0.01),
            Box((0.05, 0.005), (0.05, -0.02), 0.1)]
    e_err, g_err, npen = 0.0, 0.0, 0
    scenes = (Scene([fs, fp], objs, gravity=(0.0, -9.81)),
              Scene([fs, fp], objs, gravity=(0.0, -9.81), box_contacts="vertices"))
    for sc in scenes:
        for _ in range(2):
            q = sc.rest_q()
            q[: fs.dof] = rng.normal(scale=20.0, size=fs.dof)
            q[fs.dof: fs.dof + fp.dof] = rng.normal(scale=0.3, size=fp.dof)
            q[fs.dof + fp.dof:] += rng.normal(scale=0.01, size=5)
            h = 1e-6 * sc.scale
            ge = sc.gradient(q) * sc.scale
            gfd = _fd(lambda x: [sc.energy(x)], q, h)[0] * sc.scale
            e_err = max(e_err, float(np.max(np.abs(ge - gfd)) / np.max(np.abs(ge))))
            g, G, _ = sc.gaps_and_jacobian(q)
            npen += int(np.sum(g < 0.0))
            g_err = max(g_err, float(np.max(np.abs((G - _fd(sc.gaps, q, h)) * sc.scale))) / sc.Lc)
    return {"energy_grad_vs_fd_rel": e_err, "gap_jac_vs_fd_rel": g_err, "gradient_pairs_penetrating": float(npen)}


def check_signed_distances(seed=1, n=40) -> dict:
    """Signed distances vs the support-function brute force, random rectangles and circles (m)."""
    rng = np.random.default_rng(seed)
    err, npen = 0.0, 0
    for _ in range(n):
        ra = Rect(tuple(rng.normal(scale=0.02, size=2)), rng.uniform(0, 6.3), tuple(rng.uniform(0.003, 0.02, 2)))
        rb = Rect(tuple(rng.normal(scale=0.02, size=2)), rng.uniform(0, 6.3), tuple(rng.uniform(0.003, 0.02, 2)))
        c, R = rng.normal(scale=0.02, size=2), rng.uniform(0.002, 0.02)
        for sd, bf in ((signed_distance_rect_rect(ra, rb), support_signed_distance(ra.vertices(), rb.vertices())),
                       (signed_distance_circle_rect(c, R, ra), support_signed_distance(ra.vertices(), circle=(c, R)))):
            err = max(err, abs(sd.distance - bf))
            npen += sd.distance < 0.0
            # witness identity
            err = max(err, float(np.linalg.norm(sd.point_b - sd.point_a - sd.distance * sd.normal)))
    return {"signed_distance_vs_support_abs_m": err, "signed_distance_cases_penetrating": float(npen)}


def check_soft_arc() -> dict:
    """Uniform curvature = one arc: tip ``(sin kL/k, (1-cos kL)/k)``, tendon chord ``2 (1/k - d) sin(kL/2)``."""
    L, d, N = 0.01, 0.003, 5
    f = Finger((Module(SoftJoint(L, 1e-4, N), Link(0.02, 0.01)),), d, 1.0)
    err_tip, err_l = 0.0, 0.0
    for k in (1e-7, 1e-4, 0.09, 50.0, 200.0, -120.0):  # Taylor branch and closed form
        p = finger_pose(f, np.full(N, k))
        tip = np.array([math.sin(k * L) / k, 2.0 * math.sin(0.5 * k * L) ** 2 / k])  # stable 1 - cos
        err_tip = max(err_tip, float(np.linalg.norm(p.pieces[0][-1] - tip)) / L)
        chord = 2.0 * (1.0 / k - d) * math.sin(0.5 * k * L)
        err_l = max(err_l, abs(p.tendon_length - 0.02 - chord) / L)
    return {"arc_tip_rel": err_tip, "arc_tendon_chord_rel": err_l}


def check_soft_continuum() -> dict:
    """PCC soft joint under its chord tendon vs the continuum shooting solution: second-order convergence."""
    L, EI, d, T = 0.010, 6.22e6 * 0.015 * 0.004**3 / 12, 0.006, 2.0
    ref = soft_joint_tendon_continuum(L, EI, d, T)
    errs = []
    for N in (4, 8, 16, 32):
        f = Finger((Module(SoftJoint(L, EI, N), Link(0.025, 0.012)),), d, T)
        eq = solve_equilibrium(f)
        errs.append(abs(float(np.sum(eq.q)) * L / N - ref["theta_tip"]) / ref["theta_tip"])
    out = {f"pcc_tip_angle_rel_err_N={N}": e for N, e in zip((4, 8, 16, 32), errs)}
    out["pcc_observed_order_16_32"] = math.log2(errs[2] / errs[3])
    out["continuum_theta_tip_rad"] = ref["theta_tip"]
    return out


def check_sensitivity() -> dict:
    """Envelope theorem (independent of the multiplier code): force on a fixed object
    ``F = -dE*/d(object position)``; tendon length ``l = dE*/dT``; soft finger, link and piece contacts."""
    out = {}
    for name, circ0 in (("link", Circle(0.015, (0.06, 0.035))), ("piece", Circle(0.003, (0.04, 0.0055)))):
        fs = example_soft_finger(3, pieces=4, T=2.0)

        def solve(dx=0.0, dy=0.0, T=2.0):
            c = Circle(circ0.radius, (circ0.center[0] + dx, circ0.center[1] + dy))
            return solve_equilibrium(replace(fs, tension=T), [c])

        e0 = solve()
        F = e0.object_forces[0][0]
        h = 1e-6
        dEx = (solve(dx=h).energy - solve(dx=-h).energy) / (2 * h)
        dEy = (solve(dy=h).energy - solve(dy=-h).energy) / (2 * h)
        dET = (solve(T=2.0 + h).energy - solve(T=2.0 - h).energy) / (2 * h)
        out[f"sensitivity_{name}_contact_bodies"] = ",".join(f"{c.body}{c.module}.{c.piece}" for c in e0.contacts)
        out[f"sensitivity_{name}_force_rel"] = float(np.linalg.norm(F + np.array([dEx, dEy])) / np.linalg.norm(F))
        out[f"sensitivity_{name}_tendon_rel"] = abs(dET / e0.fingers[0].tendon_length - 1.0)
        out[f"sensitivity_{name}_stationarity"] = e0.stationarity
    return out


def check_flat_contact() -> dict:
    """Distal link of a 2-pin finger closing flat onto a tilted fixed box.

    ``box_contacts="distance"`` (one exact signed distance) has a kink there and must report
    failure; ``"vertices"`` finds the two corner contacts, whose forces match the (square) hand
    statics.
    """
    f2 = example_pin_finger(2, k=0.02, T=3.0, Ll=0.03)
    ang = 0.7
    n = np.array([-math.sin(ang), math.cos(ang)])
    box = Box((0.02, 0.01), tuple(np.array([0.045, 0.02]) + 0.01 * n), ang)
    eqd = solve_equilibrium(f2, [box], box_contacts="distance")
    eqv = solve_equilibrium(f2, [box], box_contacts="vertices")
    lam = np.array([c.force for c in eqv.contacts])
    hs = pin_hand_statics(f2, eqv.q, [(c.module, c.point_finger, c.normal) for c in eqv.contacts])
    return {"flat_distance_mode_success": float(eqd.success), "flat_distance_mode_stationarity": eqd.stationarity,
            "flat_vertices_contacts": float(len(eqv.contacts)), "flat_vertices_success": float(eqv.success),
            "flat_link_angle_minus_box_angle_rad": abs(float(np.sum(eqv.q)) - ang),
            "flat_vertices_lambda_vs_hand_statics_rel": float(np.max(np.abs(lam / hs.forces - 1.0)))}


def check_groove() -> dict:
    """Mirrored soft finger pressing a free circle (gravity) into a fixed V groove: KKT and balance."""
    R, m = 0.015, 0.05
    walls = v_groove((0.06, -0.02), 0.02, 0.005)
    circ = Circle(R, (0.06, -0.02 + R * math.sqrt(2.0) + 0.001), free=True, mass=m)
    fs = example_soft_finger(3, pieces=4, base=(0.0, 0.03, 0.0), mirror=True, T=1.0)
    eq = solve_equilibrium(fs, [circ] + walls, gravity=(0.0, -9.81))
    F, M = eq.object_forces[0]
    fin = [c for c in eq.contacts if c.finger == 0]
    # the circle's own balance: two wall normals (+-45 deg) and the finger normal
    wall = [c for c in eq.contacts if c.body == "object"]
    Wm = np.array([-c.normal for c in wall]).T  # forces on the circle from the walls along -normal
    rhs = -(m * np.array([0.0, -9.81]) + sum(c.force_on_object for c in fin))
    lam_w = np.linalg.solve(Wm, rhs)
    return {"groove_contacts": float(len(eq.contacts)), "groove_finger_force_N": sum(c.force for c in fin),
            "groove_stationarity": eq.stationarity,
            "groove_circle_force_balance_rel": float(np.linalg.norm(F + m * np.array([0.0, -9.81])) / (9.81 * m)),
            "groove_circle_moment_N_m": abs(M),
            "groove_wall_forces_vs_statics_rel": float(np.max(np.abs(np.array([c.force for c in wall]) / lam_w - 1.0))),
            "groove_min_force_N": eq.min_force, "groove_success": float(eq.success)}


def check_pinch() -> dict:
    """Symmetric pinch of a fixed box: equal finger forces, horizontal normals, pull-out = mu sum."""
    pin = symmetric_pinch(example_soft_finger(2, pieces=3, T=3.0), Box((0.01, 0.02), (0.0, 0.06)), 0.025, 0.5)
    eq = pin.equilibrium
    return {"pinch_symmetry_rel": abs(pin.finger_forces[0] / pin.finger_forces[1] - 1.0),
            "pinch_net_force_on_box_rel": float(np.linalg.norm(eq.object_forces[0][0]) / pin.total_normal),
            "pinch_stationarity": eq.stationarity, "pinch_total_normal_N": pin.total_normal,
            "pinch_pull_out_N": pin.pull_out,
            "pinch_pull_out_vs_mu_sum_abs": abs(pin.pull_out - 0.5 * sum(c.force for c in eq.contacts))}


CHECKS = (check_pin_free, check_one_pin_circle, check_two_pin_circle, check_gradients, check_signed_distances,
          check_soft_arc, check_soft_continuum, check_sensitivity, check_flat_contact, check_groove,
          check_pinch)


def self_check(verbose=True) -> dict:
    """Run every ``check_*``; returns ``{name: value}`` (errors unless the name says otherwise)."""
    out = {}
    for chk in CHECKS:
        out.update(chk())
    if verbose:
        for k, v in out.items():
            print(f"  {k:62s} {v:.3e}" if isinstance(v, float) else f"  {k:62s} {v}")
    return out


if __name__ == "__main__":
    self_check()
