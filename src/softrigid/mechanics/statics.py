"""Static equilibrium of a soft-rigid finger (eqs. 11-25) and its Newton solver.

The balance in joint space is (eq. 21)

    r(q) = Q_tendon(q) + Q_gravity(q) + Q_loads(q) - K (q - q*) = 0,

each generalized force obtained by virtual work as ``S^T W`` from the spatial
wrenches ``W`` acting on the chain (``S`` the spatial Jacobian of the frame the
wrench acts on):

* tendon: at each hole a force ``T u`` along the cable; summed over a finger this
  is ``Q_tendon = -T dl/dq`` with ``l(q)`` the cable length between the palm guide
  and the anchor (a revolute joint adds its pulley term ``T r``);
* gravity: a dead force ``m g`` at every link's centre of mass and at the centroid
  of every rod piece (integrated exactly, :mod:`softrigid.rod`);
* loads: wrenches at any frame, dead (fixed in the palm frame) or follower (fixed
  in the frame they act on).

The solver's tangent ``dr/dq`` is analytic: the derivative of every ``S^T W``
(:meth:`~softrigid.mechanics.kinematics.KinematicState.wrench_hessian`) plus the derivative
of each ``W``. For conservative loads it is minus the Hessian of the potential
energy :func:`potential_energy`, which the tests check.

Everything is batched: ``tension``, loads, ``gravity`` and per-joint moduli may
carry leading batch axes, and one call solves every member.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..se3 import lie
from .chain import Chain, Frame
from ..errors import ConvergenceError, DesignError
from . import driver
from .kinematics import KinematicState, forward
from ..se3.rod import first_moment
from . import capstan

Array = NDArray[np.float64]


# ============================================================================ loads
@dataclass(frozen=True, eq=False)
class Wrench:
    """An external wrench on a frame of the finger.

    Attributes:
        frame: where it acts (``chain.tip_frame``, ``chain.link_frames[i]``, ...).
        force: (..., 3) in N.
        moment: (..., 3) in N*m.
        point: (3,) point of application in the frame's coordinates (m).
        follower: ``False``: force and moment are fixed in the palm frame (dead
            load); ``True``: they are given in, and turn with, the frame.
    """

    frame: Frame
    force: ArrayLike = (0.0, 0.0, 0.0)
    moment: ArrayLike = (0.0, 0.0, 0.0)
    point: ArrayLike = (0.0, 0.0, 0.0)
    follower: bool = False

    def __post_init__(self) -> None:
        for name in ("force", "moment"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape[-1:] != (3,) or not np.all(np.isfinite(a)):
                raise DesignError(name, f"must be finite with shape (..., 3), got {a.shape}")
            object.__setattr__(self, name, a)
        p = np.asarray(self.point, dtype=float)
        if p.shape != (3,):
            raise DesignError("point", f"must have shape (3,), got {p.shape}")
        object.__setattr__(self, "point", p)


# ============================================================================ forces
def tendon_length(chain: Chain, state: KinematicState) -> Array:
    """Cable length (m) from the palm guide to the anchor, up to a constant, ``(...)``.

    Straight segments across soft joints plus ``-r theta`` for each revolute joint
    (rigid runs through links have constant length and are left out).
    """
    pts = tendon_points(chain, state)
    length = np.zeros(state.batch_shape)
    for i, j in chain.tendon_straight_segments:
        length = length + np.linalg.norm(pts[j][0] - pts[i][0], axis=-1)
    if chain.tendon_pulley_dofs.size:
        length = length - state.q_elements[..., chain.tendon_pulley_dofs] @ chain.tendon_pulley_arms
    return length


def tendon_chords(chain: Chain, state: KinematicState) -> Array:
    """Length (m) of each straight tendon run across a soft joint, (..., n_runs).

    ``chain.tendon_segment_modules`` names the module of each run.
    """
    pts = tendon_points(chain, state)
    return np.stack([np.linalg.norm(pts[j][0] - pts[i][0], axis=-1) for i, j in chain.tendon_straight_segments]
                    or [np.zeros(state.batch_shape)], axis=-1)


def _diagnose(chain: Chain, q: Array) -> str:
    """Why a solve may have stopped: tendon holes that (nearly) meet across a joint."""
    if not chain.tendon_straight_segments:
        return ""
    chords = tendon_chords(chain, forward(chain, q))
    rest = tendon_chords(chain, forward(chain, chain.rest_q))
    ratio = (chords / rest).reshape(-1, len(rest))
    worst = np.unravel_index(np.argmin(ratio), ratio.shape)
    if ratio[worst] > 0.2:
        return ""
    module = chain.tendon_segment_modules[worst[1]]
    return (f"; the tendon holes across joint {module} nearly meet (chord {1e3 * chords.reshape(ratio.shape)[worst]:.2f} mm, "
            f"{1e3 * rest[worst[1]]:.2f} mm at rest): the joint is bent to about 1/offset, the phalanges would "
            "collide, and the straight-tendon model has no equilibrium much beyond")


def tendon_points(chain: Chain, state: KinematicState):
    return [(lie.transform_points(state.pose(frame), local), frame) for frame, local in chain.tendon_points]


class _Bins:
    """Wrenches of forces at points fixed to element tips, summed per element.

    For element ``e`` it holds the spatial wrench ``W`` (about the palm origin), the
    force ``F`` and ``Phi = sum p F^T`` of the dead forces, and the wrench of the
    follower loads. Columns of element ``e`` see the suffix sums over ``e' >= e``.
    """

    def __init__(self, batch: tuple[int, ...], n_elements: int):
        self.wrench = np.zeros(batch + (n_elements, 6))
        self.force = np.zeros(batch + (n_elements, 3))
        self.phi = np.zeros(batch + (n_elements, 3, 3))
        self.follower = None

    def add_force(self, element: int, point: Array, force: Array, moment: Optional[Array] = None) -> None:
        if element < 0:  # fixed to the palm: does no work
            return
        self.wrench[..., element, :3] += lie.cross(point, force) + (0.0 if moment is None else moment)
        self.wrench[..., element, 3:] += force
        self.force[..., element, :] += force
        self.phi[..., element, :, :] += point[..., :, None] * force[..., None, :]

    def add_follower(self, element: int, wrench: Array) -> None:
        if self.follower is None:
            self.follower = np.zeros_like(self.wrench)
        self.wrench[..., element, :] += wrench
        self.follower[..., element, :] += wrench


def _suffix(a: Array, axis: int) -> Array:
    return np.flip(np.cumsum(np.flip(a, axis), axis), axis)


def _point_jacobian_rows(columns: Array, point: Array) -> Array:
    """``v + w x p`` for every column, ``(..., 6, n), (..., 3) -> (..., 3, n)``."""
    return columns[..., 3:, :] + np.swapaxes(lie.cross(np.swapaxes(columns[..., :3, :], -1, -2), point[..., None, :]), -1, -2)


def _assemble(chain: Chain, state: KinematicState, tension: Array, gravity: Array, loads: Sequence["Wrench"],
              tangent: bool, friction: bool = True):
    """Generalized forces of tendon, gravity and loads, and their q-derivative.

    Returns ``(tendon, gravity, loads, derivative)``; see the module docstring and
    ``docs/model.md`` for the formulas. ``friction=False`` ignores the holes' capstan
    friction (the frictionless tendon force is ``-T dl/dq``).
    """
    batch = state.batch_shape
    n, n_el = chain.n_element_dof, chain.n_elements
    elem = chain.dof_element
    cols = state.columns
    parts = {}
    derivative = np.zeros(batch + (n, n)) if tangent else None
    t = tension[..., None]

    # --- forces at points on element tips, one set of bins per kind of force
    def bins_for(kind):
        b = _Bins(batch, n_el)
        parts[kind] = b
        return b

    tendon = bins_for("tendon")
    pts = tendon_points(chain, state)
    mu = chain.hole_friction
    friction = friction and bool(np.any(mu))  # capstan: each run its own tension (mechanics.capstan)
    if friction:
        spent = np.zeros(batch)  # sum of mu theta over the wraps so far
        d_spent = np.zeros(batch + (n,)) if tangent else None
    for i, j in chain.tendon_straight_segments:
        (pi, fi), (pj, fj) = pts[i], pts[j]
        delta = pj - pi
        dist = np.linalg.norm(delta, axis=-1, keepdims=True)
        # holes that coincide leave the cable direction undefined: NaN, which the solver
        # treats as a failed step (and reports through _diagnose)
        dist = np.where(dist > 1e-12, dist, np.nan)
        u = delta / dist
        dj = (_point_jacobian_rows(cols * (elem <= fj.element), pj)
              - _point_jacobian_rows(cols * (elem <= fi.element), pi)) if tangent else None
        t_run, t_col = tension, t
        if friction:
            omega = (cols[..., :3, :] * (elem <= fi.element)) if fi.element >= 0 else None
            theta, d_theta = capstan.wrap(capstan.channel_axis(state.pose(fi)), u, dist, dj, omega)
            spent = spent + mu[i] * theta
            t_run = tension * np.exp(-spent)
            t_col = t_run[..., None]
            if tangent:
                d_spent = d_spent + mu[i] * d_theta
        tendon.add_force(fj.element, pj, -t_col * u)
        tendon.add_force(fi.element, pi, t_col * u)
        if tangent:  # the cable turns as the holes move: -T dJ^T (I - u u^T) dJ / d
            proj = np.eye(3) - u[..., :, None] * u[..., None, :]
            derivative -= t_run[..., None, None] * np.einsum("...ia,...ij,...jb->...ab", dj, proj, dj) / dist[..., None]
            if friction:  # the run's tension changes with the wraps before it: T_k dl_k/dq (dE_k/dq)^T
                dl = np.einsum("...i,...ia->...a", u, dj)
                derivative += t_run[..., None, None] * dl[..., :, None] * d_spent[..., None, :]
        if friction:  # the exit wrap, into the next link's channel
            omega = cols[..., :3, :] * (elem <= fj.element)
            theta, d_theta = capstan.wrap(capstan.channel_axis(state.pose(fj)), u, dist, dj, omega)
            spent = spent + mu[j] * theta
            if tangent:
                d_spent = d_spent + mu[j] * d_theta

    heavy = bins_for("gravity")
    has_gravity = bool(np.any(gravity))
    if has_gravity:
        for frame, mass in zip(chain.link_com_frames, chain.link_masses):
            if mass:
                heavy.add_force(frame.element, state.pose(frame)[..., :3, 3], mass * gravity)

    external = bins_for("loads")
    for load in loads:
        pose = state.pose(load.frame)
        if load.follower:
            g = pose.copy()
            g[..., :3, 3] = lie.transform_points(pose, load.point)
            w = np.concatenate(np.broadcast_arrays(load.moment, load.force), axis=-1)
            external.add_follower(load.frame.element, np.einsum("...ij,...j->...i", lie.coadjoint(g), w))
        else:
            external.add_force(load.frame.element, lie.transform_points(pose, load.point),
                               np.broadcast_to(load.force, batch + (3,)), np.broadcast_to(load.moment, batch + (3,)))

    # --- weight of the rod pieces, at their centroids
    own_weight = {}
    if has_gravity:
        for e in np.flatnonzero(chain.mass_per_length > 0):
            own_weight[e] = _rod_weight(chain, state, int(e), gravity, heavy, derivative)

    # --- generalized forces per kind; the derivative of S^T W from all kinds at once
    for kind, b in parts.items():
        q_force = np.einsum("...ia,...ai->...a", cols, _suffix(b.wrench, -2)[..., elem, :])
        if kind == "gravity":
            for qg in own_weight.values():
                q_force = q_force + qg
        parts[kind] = q_force
    if tangent:
        bins = [tendon, heavy, external]
        _add_wrench_derivative(chain, state, sum(b.wrench for b in bins), sum(b.force for b in bins),
                               sum(b.phi for b in bins), external.follower, derivative)
    q_tendon = parts["tendon"]
    if chain.tendon_pulley_dofs.size:
        q_tendon = q_tendon.copy()
        q_tendon[..., chain.tendon_pulley_dofs] += t * chain.tendon_pulley_arms
    p = chain.reduction
    if p is not None:  # element variables -> generalized coordinates
        q_tendon, parts["gravity"], parts["loads"] = q_tendon @ p, parts["gravity"] @ p, parts["loads"] @ p
        if derivative is not None:
            derivative = p.T @ derivative @ p
    return q_tendon, parts["gravity"], parts["loads"], derivative


def _add_wrench_derivative(chain: Chain, state: KinematicState, wrench: Array, force: Array, phi: Array,
                           follower: Optional[Array], derivative: Array) -> None:
    """Add ``d(S^T W)/dq`` of the binned point forces to ``derivative`` (..., n, n)."""
    elem = chain.dof_element
    cols = state.columns
    omega, vel = cols[..., :3, :], cols[..., 3:, :]
    maxel = np.maximum(elem[:, None], elem[None, :])
    w_suf = _suffix(wrench, -2)
    w_dof = w_suf[..., elem, :]  # (..., n, 6): the wrench each column sees
    # (a) dS_a/dq_b = ad(S_b) S_a for b before a:  W.ad(S_b)S_a = (ad*(S_a) W).S_b
    ad_star = lie.coad_apply(np.swapaxes(cols, -1, -2), w_dof)  # (..., n, 6)
    derivative += np.einsum("...ai,...ib->...ab", ad_star, cols) * chain.lower_mask
    # (b) same element: w^T dT[B_b] B_a, w the wrench in the element's base frame (all elements at once)
    w_local = np.einsum("...eji,...ej->...ei", lie.adjoint(state.element_bases), w_suf)
    c = lie.tangent_derivative_contracted(state.twists[..., None, :], w_local[..., None, :],
                                          chain.padded_bases, chain.lengths[:, None])  # (..., E, n_max, 6)
    for e, s in enumerate(chain.dof_slices):
        basis = chain.bases[e]
        derivative[..., s, s] += np.swapaxes(c[..., e, : basis.shape[1], :] @ basis, -1, -2)
    # (c) the points move: sum_p w_a . ((v_b + w_b x p) x F_p) over points beyond both a and b
    f_suf = _suffix(force, -2)[..., maxel, :]  # (..., n, n, 3)
    phi_suf = _suffix(phi, -3)[..., maxel, :, :]  # (..., n, n, 3, 3)
    tr = np.trace(phi_suf, axis1=-2, axis2=-1)
    derivative += (np.einsum("...ia,...abij,...jb->...ab", omega, phi_suf, omega)
                   - tr * np.einsum("...ia,...ib->...ab", omega, omega)
                   - np.einsum("...ia,...abi->...ab", omega,
                               lie.cross(f_suf, np.swapaxes(vel, -1, -2)[..., None, :, :])))
    # (d) follower wrenches turn with their frame: dW/dq_b = -ad(S_b)^T W
    if follower is not None:
        wf = _suffix(follower, -2)[..., maxel, :]  # (..., n, n, 6)
        y = lie.coad_apply(np.swapaxes(cols, -1, -2)[..., :, None, :], wf)
        derivative -= np.einsum("...abi,...ib->...ab", y, cols)


def _rod_weight(chain: Chain, state: KinematicState, e: int, gravity: Array, bins: _Bins,
                derivative: Optional[Array]) -> Array:
    """Weight of rod element ``e``: its mass ``rho A l`` at its centroid ``c`` (exact).

    ``c = P_e m(xi_e) / l`` (:mod:`softrigid.rod`). Columns of earlier elements see a
    point force at ``c`` fixed to element ``e - 1``'s tip: it goes into those bins.
    The element's own variables move ``c`` by ``d_a = R_e dm/dxi_a / l``; their terms
    of the derivative are added here. Returns the generalized force on the own dofs.
    """
    from ..se3.rod import first_moment_derivatives

    elem = chain.dof_element
    s = chain.dof_slices[e]
    modes = np.flatnonzero(chain.bases[e].any(axis=1))
    length = chain.lengths[e]
    force = chain.mass_per_length[e] * length * gravity  # (..., 3)
    base = state.element_bases[..., e, :, :]
    rot = base[..., :3, :3]
    m, dm, *second_order = first_moment_derivatives(state.twists[..., e, :], length,
                                                    order=2 if derivative is not None else 1)
    centroid = np.einsum("...ij,...j->...i", rot, m) / length + base[..., :3, 3]
    if e > 0:
        bins.add_force(e - 1, centroid, force)
    d_own = np.einsum("...ij,...ja->...ia", rot, dm[..., :, modes]) / length  # (..., 3, n_e)
    q_force = np.zeros(state.batch_shape + (chain.n_element_dof,))
    q_force[..., s] = np.einsum("...ia,...i->...a", d_own, force)
    if derivative is not None:
        # own and earlier: d(F . d_a)/dq_b = w_b . (d_a x F), symmetric
        earlier = state.columns[..., :3, :] * (elem < e)
        cross = lie.cross(np.swapaxes(d_own, -1, -2), force[..., None, :])  # (..., n_e, 3)
        mixed = np.einsum("...ai,...ib->...ab", cross, earlier)
        derivative[..., s, :] += mixed
        derivative[..., :, s] += np.swapaxes(mixed, -1, -2)
        # own and own: F . R_e d2m / l
        d2m = second_order[0][..., modes, :][..., modes]
        second = np.einsum("...i,...ij,...jab->...ab", force, rot, d2m) / length
        derivative[..., s, s] += second
    return q_force


@dataclass(frozen=True, eq=False)
class Forces:
    """Generalized forces at ``q`` (each (..., n)) and, optionally, their derivatives (..., n, n)."""

    elastic: Array
    tendon: Array
    gravity: Array
    loads: Array
    tangent: Optional[Array] = None

    @property
    def residual(self) -> Array:
        return self.elastic + self.tendon + self.gravity + self.loads


def generalized_forces(chain: Chain, q: ArrayLike, tension: ArrayLike = 0.0, gravity: ArrayLike = (0.0, 0.0, 0.0),
                       loads: Sequence[Wrench] = (), stiffness: Optional[ArrayLike] = None,
                       tangent: bool = False, state: Optional[KinematicState] = None, friction: bool = True) -> Forces:
    """Every term of eq. 21 at ``q`` (..., n); with ``tangent=True`` also ``dr/dq``.

    Args:
        chain: the compiled finger.
        q: joint variables (..., n).
        tension: tendon tension (...), N.
        gravity: (..., 3) acceleration of gravity in the palm frame, m/s^2.
        loads: external wrenches.
        stiffness: ``K`` (..., n, n); default the chain's nominal one.
        friction: include the tendon's capstan friction in its holes (``chain.hole_friction``,
            :mod:`softrigid.mechanics.capstan`); ``False``: the frictionless ``-T dl/dq``.
    """
    state = forward(chain, q) if state is None else state
    tension = np.asarray(tension, dtype=float)
    gravity = np.asarray(gravity, dtype=float)
    k = chain.stiffness if stiffness is None else np.asarray(stiffness, dtype=float)
    batch = np.broadcast_shapes(state.batch_shape, tension.shape, gravity.shape[:-1], k.shape[:-2],
                                *[np.shape(l.force)[:-1] for l in loads], *[np.shape(l.moment)[:-1] for l in loads])
    if batch != state.batch_shape:
        state = forward(chain, np.broadcast_to(state.q, batch + (chain.dof,)))
    tension = np.broadcast_to(tension, batch)
    gravity = np.broadcast_to(gravity, batch + (3,))
    elastic = -np.einsum("...ab,...b->...a", k, state.q - chain.rest_q)
    tq, gq, lq, derivative = _assemble(chain, state, tension, gravity, loads, tangent, friction)
    total = derivative - k if tangent else None
    if np.any(chain.dof_law):  # Neo-Hookean stretches (constant-strain joints: K diagonal there)
        elastic, total = _neo_hookean(chain, k, state.q, elastic, total)
    return Forces(elastic, tq, gq, lq, total)


def _neo_hookean(chain: Chain, k: Array, q: Array, elastic: Array, total: Optional[Array]):
    """The Neo-Hookean stretches' elastic force ``-K_aa q*_a (lam - lam^-2) / 3`` and its
    derivative ``-K_aa (1 + 2 lam^-3) / 3`` (``lam = q_a / q*_a``; NaN where ``lam <= 0``) in
    place of the linear law's, for the variables ``chain.dof_law`` marks."""
    idx = np.flatnonzero(chain.dof_law)
    rest = chain.rest_q[idx]
    kd = np.diagonal(k, axis1=-2, axis2=-1)[..., idx]
    lam = q[..., idx] / rest
    lam = np.where(lam > 0, lam, np.nan)
    elastic = elastic.copy()
    elastic[..., idx] = -kd * rest * (lam - lam ** -2) / 3.0
    if total is not None:
        total = total.copy()
        total[..., idx, idx] = total[..., idx, idx] + kd - kd * (1.0 + 2.0 * lam ** -3) / 3.0
    return elastic, total


def tendon_gradient(chain: Chain, q: ArrayLike) -> Array:
    """``dl/dq`` (..., n): how the tendon length changes with the joint variables (m per unit)
    (geometric: without the holes' friction)."""
    return -generalized_forces(chain, q, tension=1.0, friction=False).tendon


def potential_energy(chain: Chain, q: ArrayLike, tension: ArrayLike = 0.0, gravity: ArrayLike = (0.0, 0.0, 0.0),
                     loads: Sequence[Wrench] = (), stiffness: Optional[ArrayLike] = None) -> Array:
    """Total potential energy (J) whose negative gradient is the residual, (...).

    ``1/2 (q-q*)^T K (q-q*) + T l(q) - sum m g.c - int rho A g.p dX - sum F.p``.
    Defined for conservative loads only: dead forces (dead moments, follower loads and
    the tendon's friction in its holes have no potential, and raise).
    """
    if np.any(chain.hole_friction) and np.any(tension):
        raise ValueError("potential_energy: the tendon's friction in its holes is not conservative")
    state = forward(chain, q)
    k = chain.stiffness if stiffness is None else np.asarray(stiffness, dtype=float)
    gravity = np.asarray(gravity, dtype=float)
    dq = state.q - chain.rest_q
    energy = 0.5 * np.einsum("...a,...ab,...b->...", dq, k, dq) + np.asarray(tension) * tendon_length(chain, state)
    if np.any(chain.dof_law):  # Neo-Hookean stretches: K q*^2 (lam^2/2 + 1/lam - 3/2) / 3 in place of K dq^2 / 2
        idx = np.flatnonzero(chain.dof_law)
        kd, rest, lam = np.diagonal(k, axis1=-2, axis2=-1)[..., idx], chain.rest_q[idx], state.q[..., idx] / chain.rest_q[idx]
        energy = energy + np.sum(kd * rest ** 2 * (lam ** 2 / 2 + 1 / lam - 1.5) / 3 - 0.5 * kd * dq[..., idx] ** 2, axis=-1)
    for frame, mass in zip(chain.link_com_frames, chain.link_masses):
        energy = energy - mass * np.einsum("...i,...i->...", gravity, state.pose(frame)[..., :3, 3])
    for e in range(chain.n_elements):
        if chain.mass_per_length[e] == 0.0:
            continue
        length = chain.lengths[e]
        base = state.element_bases[..., e, :, :]
        centroid = np.einsum("...ij,...j->...i", base[..., :3, :3], first_moment(state.twists[..., e, :], length)) / length
        mass = chain.mass_per_length[e] * length
        energy = energy - mass * np.einsum("...i,...i->...", centroid + base[..., :3, 3], gravity)
    for load in loads:
        if load.follower or np.any(load.moment):
            raise ValueError("potential_energy: follower loads and dead moments are not conservative")
        p = lie.transform_points(state.pose(load.frame), load.point)
        energy = energy - np.einsum("...i,...i->...", load.force, p)
    return energy


# ============================================================================ solver
BACKENDS = ("auto", "compiled", "numpy")


@dataclass(frozen=True)
class SolverOptions:
    """Newton solver settings.

    Attributes:
        tolerance: on the scaled residual ``max |r_a| / K_aa * l_a`` (rad for
            curvature variables, strain for linear ones): the deformation that the
            out-of-balance force would cause.
        max_iterations: Newton iterations per load step.
        max_load_steps: load steps (continuation in the load factor) before giving up.
        initial_load_step: first load-factor increment (1: try the full load at once).
        min_load_step: smallest load-factor increment before giving up.
        line_search: backtrack Newton steps that raise the residual.
        predictor: for a batch of designs (``joint_values``) with no ``q0``, start each
            from the solution of the batch's geometric-mean design scaled by the modulus
            ratios (exact for small deflections; ~1.5x fewer Newton iterations).
        max_evaluations: residual evaluations per problem before giving up (bounds
            the time a solve that cannot succeed takes).
        line_search_memory: 1: a Newton step must lower the residual; M > 1: it must
            lower the largest of the last M (non-monotone; the contact solver's default).
        threads: threads a compiled batch runs on (``None``: the machine's cores); the
            members are independent, so results do not depend on it.
        backend: ``"compiled"`` (the numba kernel, :mod:`softrigid.mechanics.compiled`),
            ``"numpy"`` (the vectorised reference), or ``"auto"``: compiled for problems
            of ``COMPILED_MIN_WORK`` equilibria or more, numpy otherwise
            (:func:`backend_for`). Both run the same driver
            (:mod:`softrigid.mechanics.driver`) and fail the same way.
    """

    tolerance: float = 1e-10
    max_iterations: int = 25
    max_load_steps: int = 200
    initial_load_step: float = 1.0
    min_load_step: float = 1e-4
    line_search: bool = True
    backend: str = "auto"
    predictor: bool = True
    max_evaluations: int = 2000
    line_search_memory: int = 1
    threads: Optional[int] = None

    def __post_init__(self) -> None:
        checks = {"tolerance": self.tolerance > 0, "max_iterations": self.max_iterations >= 1,
                  "max_load_steps": self.max_load_steps >= 1, "initial_load_step": 0 < self.initial_load_step <= 1,
                  "min_load_step": 0 < self.min_load_step <= 1, "max_evaluations": self.max_evaluations >= 1,
                  "line_search_memory": 1 <= self.line_search_memory <= 64,
                  "threads": self.threads is None or (isinstance(self.threads, int) and self.threads >= 1)}
        for name, ok in checks.items():
            if not ok:
                raise DesignError(f"options.{name}", f"out of range: {getattr(self, name)!r}")
        if self.backend not in BACKENDS:
            raise DesignError("options.backend", f"unknown backend {self.backend!r}; use {', '.join(BACKENDS)}")

    @property
    def settings(self) -> tuple:
        """The driver's settings tuple (:func:`softrigid.mechanics.driver.drive`)."""
        return (float(self.tolerance), int(self.max_iterations), int(self.max_load_steps),
                float(self.initial_load_step), float(self.min_load_step), 8 if self.line_search else 0,
                int(self.max_evaluations), int(self.line_search_memory))


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """Result of a static solve. Arrays carry the batch shape ``...`` of the problem.

    Attributes:
        chain: the finger solved.
        q: (..., n) joint variables at equilibrium.
        converged: (...) whether the tolerance was met.
        iterations: (...) Newton iterations used in all (over all load steps).
        load_steps: (...) load steps used.
        residual: (...) ``max |r|`` of the generalized forces (N*m and N).
        scaled_residual: (...) the solver's measure (see :class:`SolverOptions`).
        min_stiffness_eigenvalue: (...) smallest real part of the eigenvalues of the
            tangent stiffness ``-dr/dq`` (N*m per unit of q).
        stable: (...) that eigenvalue is positive.
        tension: (...) the tension solved for (N).
        message: why the solver stopped, for non-converged members.
        tangent_stiffness: (..., n, n) ``-dr/dq`` at the solution.
        joint_stiffness: (..., n, n) the joint stiffness ``K`` used.
    """

    chain: Chain
    q: Array
    converged: Array
    iterations: Array
    load_steps: Array
    residual: Array
    scaled_residual: Array
    min_stiffness_eigenvalue: Array
    stable: Array
    tension: Array
    message: str = ""
    tangent_stiffness: Optional[Array] = field(default=None, repr=False)
    joint_stiffness: Optional[Array] = field(default=None, repr=False)

    @cached_property
    def state(self) -> KinematicState:
        """Kinematics at the solution (computed once)."""
        return forward(self.chain, self.q)

    def member(self, index) -> "Equilibrium":
        """One problem of a batched result, as an unbatched Equilibrium (no re-solve)."""
        def pick(x):
            return None if x is None else np.asarray(x)[index]

        return Equilibrium(self.chain, pick(self.q), pick(self.converged), pick(self.iterations),
                           pick(self.load_steps), pick(self.residual), pick(self.scaled_residual),
                           pick(self.min_stiffness_eigenvalue), pick(self.stable), pick(self.tension), self.message,
                           pick(self.tangent_stiffness), pick(self.joint_stiffness))

    @property
    def tip_pose(self) -> Array:
        """(..., 4, 4) fingertip pose in the palm frame."""
        return self.state.pose(self.chain.tip_frame)

    @property
    def tip_position(self) -> Array:
        return self.tip_pose[..., :3, 3]

    def raise_if_failed(self) -> "Equilibrium":
        if not np.all(self.converged):
            raise ConvergenceError(self.message or "the static solve did not converge", self)
        return self


def residual_scale(chain: Chain, kscale: Array) -> Array:
    """Per-dof factor turning a generalized force into a deformation (see SolverOptions),
    ``(..., n)`` for stiffness row scales ``kscale`` (..., n)."""
    return np.where(chain.dof_angular, chain.dof_length, 1.0) / (np.diagonal(chain.stiffness) * kscale)


def solve(chain: Chain, tension: ArrayLike = 0.0, gravity: ArrayLike = (0.0, 0.0, 0.0), loads: Sequence[Wrench] = (),
          joint_values: Optional[ArrayLike] = None, q0: Optional[ArrayLike] = None,
          options: SolverOptions = SolverOptions()) -> Equilibrium:
    """Static equilibrium of one finger, for one or a batch of problems.

    Args:
        chain: the compiled finger (:meth:`Chain.from_finger`).
        tension: tendon tension (...) in N.
        gravity: (..., 3) in m/s^2, palm frame.
        loads: external wrenches (their force/moment arrays may be batched).
        joint_values: (..., n_modules) Young's moduli (Pa) of soft joints or spring
            rates of revolute ones, replacing the finger's own (design searches).
        q0: (..., n) starting point (warm start); default the rest shape. The load
            is applied in steps from the state at ``q0`` with load factor 0 when the
            full load fails.

    Returns:
        an :class:`Equilibrium`; check ``converged`` (or call ``raise_if_failed``).

    Every backend runs the one driver (:func:`softrigid.mechanics.driver.drive`) on
    the flat batch; the backend supplies the evaluation of residual and tangent
    (:func:`backend_for` says which one runs).
    """
    kscale = chain.stiffness_scale(None if joint_values is None else np.asarray(joint_values, dtype=float))
    tension = np.asarray(tension, dtype=float)
    if np.any(tension < 0) or not np.all(np.isfinite(tension)):
        raise DesignError("tension", "a tendon can only pull: tension must be finite and >= 0 N")
    gravity = np.asarray(gravity, dtype=float)
    if gravity.shape[-1:] != (3,) or not np.all(np.isfinite(gravity)):
        raise DesignError("gravity", f"must be finite with shape (..., 3), got {gravity.shape}")
    if q0 is not None:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape[-1:] != (chain.dof,) or not np.all(np.isfinite(q0)):
            raise DesignError("q0", f"must be finite with shape (..., {chain.dof})")
    if q0 is None and joint_values is not None and options.predictor and np.ndim(joint_values) > 1 \
            and np.prod(np.shape(joint_values)[:-1]) > 1 and np.ndim(tension) == 0 and not loads:
        values = np.asarray(joint_values, dtype=float)
        mean = np.exp(np.log(values.reshape(-1, values.shape[-1])).mean(axis=0))
        nominal = solve(chain, tension, gravity, loads, mean, options=options)
        if nominal.converged:
            ratio = (mean / values)[..., chain.stiffness_groups]
            q0 = chain.rest_q + (nominal.q - chain.rest_q) * ratio
    load_shapes = [np.shape(l.force)[:-1] for l in loads] + [np.shape(l.moment)[:-1] for l in loads]
    batch = np.broadcast_shapes(tension.shape, gravity.shape[:-1], kscale.shape[:-1], *load_shapes,
                                () if q0 is None else np.shape(q0)[:-1])
    n = chain.dof
    size = int(np.prod(batch, dtype=int))
    # the driver works on a flat batch of `size` members
    q = np.broadcast_to(chain.rest_q if q0 is None else q0, batch + (n,)).reshape(size, n).copy()
    kscale = np.ascontiguousarray(np.broadcast_to(kscale, batch + (n,)).reshape(size, n))
    scale = np.ascontiguousarray(residual_scale(chain, kscale))
    tension = np.ascontiguousarray(np.broadcast_to(tension, batch).reshape(size))
    gravity = np.ascontiguousarray(np.broadcast_to(gravity, batch + (3,)).reshape(size, 3))
    flat_loads = [Wrench(l.frame, np.broadcast_to(l.force, batch + (3,)).reshape(size, 3),
                         np.broadcast_to(l.moment, batch + (3,)).reshape(size, 3), l.point, l.follower) for l in loads]
    settings = options.settings
    backend = backend_for(options.backend, size, chain.n_element_dof)
    evaluate, data = evaluator(chain, backend, tension, gravity, flat_loads, kscale)
    if backend == "compiled":
        from . import compiled

        lam, its, steps, status, cause, r, a = compiled.drive_batch(data, q, scale, settings, 0, options.threads)
    else:
        lam, its, steps, status, cause, r, a = driver.drive_batch(driver.drive, evaluate, driver.lapack_solve, data, q,
                                                                  scale, settings, 0)
    rs = np.abs(r * scale).max(axis=-1)
    converged = (status == driver.STATUS_CONVERGED) & (rs <= options.tolerance) & np.all(np.isfinite(q), axis=-1)
    status = np.where(converged | (status != driver.STATUS_CONVERGED), status, driver.STATUS_NOT_FINITE)
    message = ""
    if not np.all(converged):
        first = int(np.flatnonzero(~converged)[0])
        what = f"tension {float(tension[first] * lam[first]):.4g} N of {float(tension[first]):.4g} N"
        message = driver.status_message(status, cause, lam, settings, what) + _diagnose(chain, q[~converged])
    kt = -a
    eig = None
    if backend == "compiled" and size >= 16:
        eig = compiled.min_symmetric_eigenvalues(kt, options.threads)  # the same numbers, on threads
    if eig is None:
        eig = _min_real_eigenvalue(kt)

    def shaped(x, tail=()):
        return x.reshape(batch + tail)

    k = chain.stiffness * kscale[:, :, None]
    return Equilibrium(chain, shaped(q, (n,)), shaped(converged), shaped(its), shaped(steps),
                       shaped(np.abs(r).max(axis=-1)), shaped(rs), shaped(eig), shaped(eig > 0), shaped(tension),
                       message, shaped(kt, (n, n)), shaped(k, (n, n)))


def statics_member(data, k: int, q: Array, lam: float, r: Array, a: Array) -> None:
    """The numpy reference evaluator of the driver: residual ``r`` (n,) and tangent
    ``a`` (n, n) of member ``k`` at ``q`` (n,) and load factor ``lam``.

    ``data`` = (chain, tension (B,), gravity (B, 3), loads with (B, 3) arrays, kscale (B, n)).
    """
    chain, tension, gravity, loads, kscale = data
    scaled = [Wrench(l.frame, l.force[k] * lam, l.moment[k] * lam, l.point, l.follower) for l in loads]
    with np.errstate(all="ignore"):  # non-finite states are the driver's to report
        f = generalized_forces(chain, q, tension[k] * lam, gravity[k] * lam, scaled,
                               chain.stiffness * kscale[k][:, None], tangent=True)
    r[:] = f.residual
    a[:] = f.tangent


def residual_and_tangent(chain: Chain, q: ArrayLike, tension: ArrayLike, gravity: ArrayLike,
                         loads: Sequence[Wrench] = (), joint_values: Optional[ArrayLike] = None,
                         backend: str = "numpy") -> tuple[Array, Array]:
    """What a backend supplies to the driver: ``r`` (B, n) and ``dr/dq`` (B, n, n) of a flat
    batch ``q`` (B, n), ``tension`` (B,), ``gravity`` (B, 3), loads with (B, 3) arrays,
    ``joint_values`` (B, n_modules) or None, at the full load, on the named backend."""
    q = np.ascontiguousarray(np.asarray(q, dtype=float))
    size = q.shape[0]
    tension = np.ascontiguousarray(np.broadcast_to(np.asarray(tension, dtype=float), (size,)))
    gravity = np.ascontiguousarray(np.broadcast_to(np.asarray(gravity, dtype=float), (size, 3)))
    kscale = np.ascontiguousarray(np.broadcast_to(chain.stiffness_scale(joint_values), (size, chain.dof)))
    loads = [Wrench(l.frame, np.broadcast_to(l.force, (size, 3)), np.broadcast_to(l.moment, (size, 3)), l.point,
                    l.follower) for l in loads]
    r, a = np.zeros((size, chain.dof)), np.zeros((size, chain.dof, chain.dof))
    evaluate, data = evaluator(chain, backend_for(backend, size), tension, gravity, loads, kscale)
    for k in range(size):
        evaluate(data, k, q[k], 1.0, r[k], a[k])
    return r, a


def evaluator(chain: Chain, backend: str, tension, gravity, loads, kscale):
    """The backend's member evaluator and its data, for flat arrays (see :func:`solve`)."""
    if backend == "compiled":
        from . import compiled

        return compiled.statics_member, compiled_data(chain, tension, gravity, kscale,
                                                       *_load_arrays(chain, loads, tension.shape[0]))
    return statics_member, (chain, tension, gravity, loads, kscale)


def compiled_data(chain: Chain, tension, gravity, kscale, load_elem, load_point, load_force, load_moment, follower):
    """The data of :func:`softrigid.mechanics.compiled.statics_member` for B members: ``tension``
    (B,) N, ``gravity`` (B, 3) m/s^2, ``kscale`` (B, n), and L loads (see :func:`_load_arrays`):
    ``load_elem`` (L,) int, ``load_point`` (L, 3) m in the element-tip frame, ``load_force``,
    ``load_moment`` (B, L, 3) N, N*m, ``follower`` (L,) bool; contiguous float arrays.

    Every array is contiguous and writeable (a read-only one copied: a broadcast view, a frozen
    value's): numba compiles a kernel once per argument type, and a read-only array is another
    type, so that these data keep the kernel to one specialisation whoever made them."""
    own = lambda x, dtype=float: np.require(x, dtype, ["C", "W"])
    return (chain.layout, own(tension), own(gravity), own(kscale), own(load_elem, np.int64), own(load_point),
            own(load_force), own(load_moment), own(follower, np.bool_),
            np.zeros((0, 0)) if chain.reduction is None else own(chain.reduction), own(chain.stiffness),
            own(chain.rest_q))


COMPILED_MIN_WORK = 64
"""With ``backend="auto"``, problems of at least this many equilibria (batch members,
or steps of a sweep) use the compiled kernel: loading it costs ~0.5 s per process
(~20 s once, to compile it into numba's disk cache), the numpy reference a few ms per
equilibrium."""


def backend_for(backend: str, work: int, variables: int = 0) -> str:
    """``"compiled"`` or ``"numpy"`` for a problem of ``work`` equilibria of ``variables``
    element variables each.

    ``"auto"`` is ``"compiled"`` when ``work >= COMPILED_MIN_WORK`` or ``variables >
    COMPILED_MIN_VARIABLES`` (a polynomial joint or many pieces: the numpy reference
    then costs tens of ms per evaluation), and ``"numpy"`` otherwise: a rule of the
    problem alone, never of what the process did before.
    """
    if backend not in ("auto", "compiled", "numpy"):
        raise DesignError("backend", f"unknown backend {backend!r}; use auto, compiled or numpy")
    if backend != "auto":
        return backend
    return "compiled" if work >= COMPILED_MIN_WORK or variables > COMPILED_MIN_VARIABLES else "numpy"


COMPILED_MIN_VARIABLES = 72
"""With ``backend="auto"``, chains of more element variables than this use the compiled
kernel whatever the batch (the built-in examples have 36)."""



def _load_arrays(chain: Chain, loads: Sequence[Wrench], size: int):
    if any(not np.allclose(l.frame.offset[:3, :3], np.eye(3)) for l in loads):  # pragma: no cover - frames are translations
        raise DesignError("loads", "the compiled backend takes loads on frames offset by translations only")
    load_elem = np.array([l.frame.element for l in loads], dtype=np.int64)
    load_point = np.array([l.frame.offset[:3, 3] + l.point for l in loads], dtype=float).reshape(-1, 3)
    follower = np.array([l.follower for l in loads], dtype=np.bool_)
    lf = np.stack([l.force for l in loads], axis=1) if loads else np.zeros((size, 0, 3))
    lm = np.stack([l.moment for l in loads], axis=1) if loads else np.zeros((size, 0, 3))
    return load_elem, load_point, np.ascontiguousarray(lf), np.ascontiguousarray(lm), follower


def _min_real_eigenvalue(kt: Array) -> Array:
    """Smallest real part of the eigenvalues of each (n, n) matrix; NaN where it is not finite."""
    finite = np.all(np.isfinite(kt), axis=(-2, -1))
    if not np.all(finite):
        out = np.full(kt.shape[:-2], np.nan)
        if np.any(finite):
            out[finite] = _min_real_eigenvalue(kt[finite])
        return out
    if kt.size == 0:
        return np.zeros(kt.shape[:-2])
    big = np.abs(kt).max()
    sym = np.abs(kt - np.swapaxes(kt, -1, -2)).max() <= 1e-12 * big + 1e-9 * big
    if sym:
        return np.linalg.eigvalsh(0.5 * (kt + np.swapaxes(kt, -1, -2)))[..., 0]
    return np.linalg.eigvals(kt).real.min(axis=-1)
