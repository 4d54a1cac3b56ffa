"""Static equilibrium of a soft-rigid finger (eqs. 11-25) and its Newton solver.

The balance in joint space is (eq. 21)

    r(q) = Q_tendon(q) + Q_gravity(q) + Q_loads(q) - K (q - q*) = 0,

each generalized force obtained by virtual work as ``S^T W`` from the spatial
wrenches ``W`` acting on the chain (``S`` the spatial Jacobian of the frame the
wrench acts on):

* tendon: at each hole a force ``T u`` along the cable; summed over a finger this
  is ``Q_tendon = -T dl/dq`` with ``l(q)`` the cable length between the palm guide
  and the anchor (a revolute joint adds its pulley term ``T r``);
* gravity: a dead force ``m g`` at every link's centre of mass and ``rho A g dX``
  along every rod piece (Gauss-Legendre quadrature);
* loads: wrenches at any frame, dead (fixed in the palm frame) or follower (fixed
  in the frame they act on).

The solver's tangent ``dr/dq`` is analytic: the derivative of every ``S^T W``
(:meth:`~softrigid.kinematics.KinematicState.wrench_hessian`) plus the derivative
of each ``W``. For conservative loads it is minus the Hessian of the potential
energy :func:`potential_energy`, which the tests check.

Everything is batched: ``tension``, loads, ``gravity`` and per-joint moduli may
carry leading batch axes, and one call solves every member.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import lie
from .chain import Chain, Frame
from .errors import ConvergenceError, DesignError
from .kinematics import KinematicState, _point_jacobian, forward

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
def _dead_force_terms(state: KinematicState, element: int, jac: Array, point: Array, force: Array,
                      moment: Optional[Array], tangent: bool, own_dt=None):
    """Generalized force and its q-derivative of a dead wrench at a moving point."""
    w = np.concatenate([np.cross(point, force) + (0.0 if moment is None else moment), force], axis=-1)
    q_force = np.einsum("...ia,...i->...a", jac, w)
    if not tangent:
        return q_force, None
    jp = _point_jacobian(jac, point)
    d = state.wrench_hessian(element, jac, w, own_dt)
    # dW/dq_b = [Jp_b x F; 0]
    d += np.einsum("...ia,...ib->...ab", jac[..., :3, :], np.cross(jp, force[..., :, None], axis=-2))
    return q_force, d


def tendon_length(chain: Chain, state: KinematicState) -> Array:
    """Cable length (m) from the palm guide to the anchor, up to a constant, ``(...)``.

    Straight segments across soft joints plus ``-r theta`` for each revolute joint
    (rigid runs through links have constant length and are left out).
    """
    pts = _tendon_points(chain, state)
    length = np.zeros(state.batch_shape)
    for i, j in chain.tendon_straight_segments:
        length = length + np.linalg.norm(pts[j][0] - pts[i][0], axis=-1)
    if chain.tendon_pulley_dofs.size:
        length = length - state.q[..., chain.tendon_pulley_dofs] @ chain.tendon_pulley_arms
    return length


def _tendon_points(chain: Chain, state: KinematicState):
    out = []
    for frame, local in chain.tendon_points:
        out.append((lie.transform_points(state.pose(frame), local), frame))
    return out


def _tendon_terms(chain: Chain, state: KinematicState, tension: Array, tangent: bool):
    batch = state.batch_shape
    n = chain.dof
    q_force = np.zeros(batch + (n,))
    d = np.zeros(batch + (n, n)) if tangent else None
    pts = _tendon_points(chain, state)
    jacs = {}

    def point_jac(k):
        if k not in jacs:
            p, frame = pts[k]
            s = state.spatial_jacobian(frame)
            jacs[k] = (s, _point_jacobian(s, p))
        return jacs[k]

    t = tension[..., None]
    for i, j in chain.tendon_straight_segments:
        (pi, fi), (pj, fj) = pts[i], pts[j]
        delta = pj - pi
        dist = np.linalg.norm(delta, axis=-1, keepdims=True)
        if np.any(dist <= 1e-12):
            raise ConvergenceError("tendon: two consecutive holes coincide; the cable direction is undefined")
        u = delta / dist
        (si, jpi), (sj, jpj) = point_jac(i), point_jac(j)
        dj = jpj - jpi  # (..., 3, n): d(delta)/dq
        grad = np.einsum("...i,...ia->...a", u, dj)
        q_force = q_force - t * grad
        if tangent:
            proj = np.eye(3) - u[..., :, None] * u[..., None, :]
            hess = np.einsum("...ia,...ij,...jb->...ab", dj, proj, dj) / dist[..., None]
            for k, (s, p, frame, sign) in enumerate(((sj, pj, fj, 1.0), (si, pi, fi, -1.0))):
                _, dk = _dead_force_terms(state, frame.element, s, p, u, None, True)
                hess = hess + sign * dk
            d = d - tension[..., None, None] * hess
    if chain.tendon_pulley_dofs.size:
        q_force[..., chain.tendon_pulley_dofs] += t * chain.tendon_pulley_arms
    return q_force, d


def _gravity_terms(chain: Chain, state: KinematicState, gravity: Array, tangent: bool):
    batch = state.batch_shape
    n = chain.dof
    q_force = np.zeros(batch + (n,))
    d = np.zeros(batch + (n, n)) if tangent else None
    if not np.any(gravity):
        return q_force, d
    for frame, mass in zip(chain.link_com_frames, chain.link_masses):
        if mass == 0.0:
            continue
        jac = state.spatial_jacobian(frame)
        p = state.pose(frame)[..., :3, 3]
        qf, dd = _dead_force_terms(state, frame.element, jac, p, mass * gravity, None, tangent)
        q_force += qf
        if tangent:
            d += dd
    for e in range(chain.n_elements):
        rho_a = chain.mass_per_length[e]
        if rho_a == 0.0:
            continue
        length = chain.lengths[e]
        x = chain.gauss_abscissae * length
        weights = chain.gauss_weights * length * rho_a  # kg per Gauss point
        pose, jac, own_dt = state._section(e, x, tangent)
        force = weights[:, None] * gravity[..., None, :]  # (..., G, 3)
        qf, dd = _dead_force_terms(state, e, jac, pose[..., :3, 3], force, None, tangent, own_dt)
        q_force += qf.sum(axis=-2)
        if tangent:
            d += dd.sum(axis=-3)
    return q_force, d


def _load_terms(chain: Chain, state: KinematicState, loads: Sequence[Wrench], tangent: bool):
    batch = state.batch_shape
    n = chain.dof
    q_force = np.zeros(batch + (n,))
    d = np.zeros(batch + (n, n)) if tangent else None
    for load in loads:
        frame = load.frame
        jac = state.spatial_jacobian(frame)
        pose = state.pose(frame)
        if load.follower:
            g = pose @ _translation(load.point)
            w = np.einsum("...ij,...j->...i", lie.coadjoint(g), np.concatenate(
                np.broadcast_arrays(load.moment, load.force), axis=-1))
            q_force = q_force + np.einsum("...ia,...i->...a", jac, w)
            if tangent:
                dd = state.wrench_hessian(frame.element, jac, w)
                ads = lie.ad(np.swapaxes(jac, -1, -2))
                y = np.einsum("...bji,...j->...bi", ads, w)
                d = d + dd - np.einsum("...ia,...bi->...ab", jac, y)
        else:
            p = lie.transform_points(pose, load.point)
            qf, dd = _dead_force_terms(state, frame.element, jac, p, np.broadcast_to(load.force, p.shape[:-1] + (3,))
                                       if load.force.ndim == 1 else load.force, load.moment, tangent)
            q_force = q_force + qf
            if tangent:
                d = d + dd
    return q_force, d


def _translation(p: Array) -> Array:
    g = np.eye(4)
    g[:3, 3] = p
    return g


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
                       tangent: bool = False, state: Optional[KinematicState] = None) -> Forces:
    """Every term of eq. 21 at ``q`` (..., n); with ``tangent=True`` also ``dr/dq``.

    Args:
        chain: the compiled finger.
        q: joint variables (..., n).
        tension: tendon tension (...), N.
        gravity: (..., 3) acceleration of gravity in the palm frame, m/s^2.
        loads: external wrenches.
        stiffness: ``K`` (..., n, n); default the chain's nominal one.
    """
    state = forward(chain, q, derivatives=tangent) if state is None else state
    tension = np.asarray(tension, dtype=float)
    gravity = np.asarray(gravity, dtype=float)
    k = chain.stiffness if stiffness is None else np.asarray(stiffness, dtype=float)
    batch = np.broadcast_shapes(state.batch_shape, tension.shape, gravity.shape[:-1], k.shape[:-2])
    if batch != state.batch_shape:
        state = forward(chain, np.broadcast_to(state.q, batch + (chain.dof,)), derivatives=tangent)
    tension = np.broadcast_to(tension, batch)
    elastic = -np.einsum("...ab,...b->...a", k, state.q - chain.rest_q)
    tq, td = _tendon_terms(chain, state, tension, tangent)
    gq, gd = _gravity_terms(chain, state, gravity, tangent)
    lq, ld = _load_terms(chain, state, loads, tangent)
    total = None
    if tangent:
        total = -np.broadcast_to(k, batch + k.shape[-2:]) + td + gd + ld
    return Forces(elastic, tq, gq, lq, total)


def potential_energy(chain: Chain, q: ArrayLike, tension: ArrayLike = 0.0, gravity: ArrayLike = (0.0, 0.0, 0.0),
                     loads: Sequence[Wrench] = (), stiffness: Optional[ArrayLike] = None) -> Array:
    """Total potential energy (J) whose negative gradient is the residual, (...).

    ``1/2 (q-q*)^T K (q-q*) + T l(q) - sum m g.c - int rho A g.p dX - sum F.p``.
    Defined for conservative loads only: dead forces (dead moments and follower
    loads have no potential, and raise).
    """
    state = forward(chain, q)
    k = chain.stiffness if stiffness is None else np.asarray(stiffness, dtype=float)
    gravity = np.asarray(gravity, dtype=float)
    dq = state.q - chain.rest_q
    energy = 0.5 * np.einsum("...a,...ab,...b->...", dq, k, dq) + np.asarray(tension) * tendon_length(chain, state)
    for frame, mass in zip(chain.link_com_frames, chain.link_masses):
        energy = energy - mass * np.einsum("...i,...i->...", gravity, state.pose(frame)[..., :3, 3])
    for e in range(chain.n_elements):
        if chain.mass_per_length[e] == 0.0:
            continue
        length = chain.lengths[e]
        pose, _ = state.section(e, chain.gauss_abscissae * length)
        w = chain.gauss_weights * length * chain.mass_per_length[e]
        energy = energy - np.einsum("g,...gi,...i->...", w, pose[..., :3, 3], gravity)
    for load in loads:
        if load.follower or np.any(load.moment):
            raise ValueError("potential_energy: follower loads and dead moments are not conservative")
        p = lie.transform_points(state.pose(load.frame), load.point)
        energy = energy - np.einsum("...i,...i->...", load.force, p)
    return energy


# ============================================================================ solver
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
    """

    tolerance: float = 1e-10
    max_iterations: int = 30
    max_load_steps: int = 200
    initial_load_step: float = 1.0
    min_load_step: float = 1e-4
    line_search: bool = True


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

    @property
    def state(self) -> KinematicState:
        return forward(self.chain, self.q)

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


def _scale(chain: Chain, k: Array) -> Array:
    """Per-dof factor turning a generalized force into a deformation (see SolverOptions)."""
    diag = np.diagonal(k, axis1=-2, axis2=-1)
    lengths = np.where(chain.is_revolute, 1.0, chain.lengths)[chain.dof_element]
    angular = np.zeros(chain.dof, dtype=bool)
    for e, (s, basis) in enumerate(zip(chain.dof_slices, chain.bases)):
        angular[s] = basis[:3].any(axis=0)
    return np.where(angular, lengths, 1.0) / diag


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
    """
    k = chain.stiffness_for(None if joint_values is None else np.asarray(joint_values, dtype=float))
    tension = np.asarray(tension, dtype=float)
    if np.any(tension < 0) or not np.all(np.isfinite(tension)):
        raise DesignError("tension", "a tendon can only pull: tension must be finite and >= 0 N")
    gravity = np.asarray(gravity, dtype=float)
    load_shapes = [np.shape(l.force)[:-1] for l in loads] + [np.shape(l.moment)[:-1] for l in loads]
    batch = np.broadcast_shapes(tension.shape, gravity.shape[:-1], k.shape[:-2], *load_shapes,
                                () if q0 is None else np.shape(q0)[:-1])
    n = chain.dof
    q = np.broadcast_to(chain.rest_q if q0 is None else np.asarray(q0, dtype=float), batch + (n,)).copy()
    k = np.broadcast_to(k, batch + (n, n))
    scale = _scale(chain, k)
    tension = np.broadcast_to(tension, batch)
    gravity = np.broadcast_to(gravity, batch + (3,))

    def scaled_loads(lam):
        return [Wrench(l.frame, l.force * lam[..., None], l.moment * lam[..., None], l.point, l.follower) for l in loads]

    def evaluate(q, lam, tangent=True):
        f = generalized_forces(chain, q, tension * lam, gravity * lam[..., None], scaled_loads(lam), k, tangent)
        return f.residual, f.tangent

    lam = np.zeros(batch)
    step = np.full(batch, options.initial_load_step)
    iterations = np.zeros(batch, dtype=int)
    load_steps = np.zeros(batch, dtype=int)
    failed = np.zeros(batch, dtype=bool)
    message = ""
    for _ in range(options.max_load_steps):
        active = (lam < 1.0) & ~failed
        if not np.any(active):
            break
        target = np.where(active, np.minimum(lam + step, 1.0), lam)
        q_new, ok, its = _newton(evaluate, q, target, scale, options, active)
        iterations += its
        load_steps += active
        accept = active & ok
        q = np.where(accept[..., None], q_new, q)
        lam = np.where(accept, target, lam)
        step = np.where(accept, np.minimum(step * 2.0, 1.0), np.where(active, step * 0.5, step))
        newly_failed = active & ~ok & (step < options.min_load_step)
        if np.any(newly_failed):
            message = (f"Newton did not converge: the load step fell below {options.min_load_step:g} at load factor "
                       f"{float(np.min(lam[newly_failed])):.4g} (tension {float(np.max(tension[newly_failed] * lam[newly_failed])):.4g} N "
                       f"of {float(np.max(tension[newly_failed])):.4g} N)")
        failed |= newly_failed
    else:
        if np.any((lam < 1.0) & ~failed):
            message = f"Newton did not reach the full load in {options.max_load_steps} load steps"
    r, a = evaluate(q, np.ones(batch))
    rs = np.abs(r * scale).max(axis=-1)
    converged = (lam >= 1.0) & (rs <= options.tolerance)
    kt = -a
    eig = _min_real_eigenvalue(kt)
    if not message and not np.all(converged):
        message = "Newton did not converge to the tolerance"
    return Equilibrium(chain, q, converged, iterations, load_steps, np.abs(r).max(axis=-1), rs, eig, eig > 0,
                       np.asarray(tension), message, kt)


def _min_real_eigenvalue(kt: Array) -> Array:
    sym = np.allclose(kt, np.swapaxes(kt, -1, -2), rtol=1e-9, atol=1e-12 * np.abs(kt).max())
    if sym:
        return np.linalg.eigvalsh(0.5 * (kt + np.swapaxes(kt, -1, -2)))[..., 0]
    return np.linalg.eigvals(kt).real.min(axis=-1)


def _newton(evaluate, q, lam, scale, options: SolverOptions, active):
    """Newton iterations at fixed load factor; returns (q, converged, iterations) per member."""
    q = q.copy()
    batch = q.shape[:-1]
    done = ~active
    its = np.zeros(batch, dtype=int)
    r, a = evaluate(q, lam)
    norm = np.abs(r * scale).max(axis=-1)
    done |= norm <= options.tolerance
    for _ in range(options.max_iterations):
        if np.all(done):
            break
        try:
            dq = -np.linalg.solve(a, r[..., None])[..., 0]
        except np.linalg.LinAlgError:  # a singular tangent somewhere in the batch
            dq = -np.einsum("...ab,...b->...a", np.linalg.pinv(a), r)
        dq = np.where(done[..., None] | ~np.isfinite(dq), 0.0, dq)
        alpha = np.ones(batch)
        q_try = q + dq
        r_try, a_try = evaluate(q_try, lam)
        norm_try = np.abs(r_try * scale).max(axis=-1)
        if options.line_search:
            for _ in range(8):
                bad = ~done & ~(norm_try <= norm * (1 - 1e-4 * alpha) + options.tolerance)
                if not np.any(bad):
                    break
                alpha = np.where(bad, alpha * 0.5, alpha)
                q_half = q + alpha[..., None] * dq
                r_h, a_h = evaluate(q_half, lam)
                nh = np.abs(r_h * scale).max(axis=-1)
                q_try = np.where(bad[..., None], q_half, q_try)
                r_try = np.where(bad[..., None], r_h, r_try)
                a_try = np.where(bad[..., None, None], a_h, a_try)
                norm_try = np.where(bad, nh, norm_try)
        upd = ~done
        q = np.where(upd[..., None], q_try, q)
        r = np.where(upd[..., None], r_try, r)
        a = np.where(upd[..., None, None], a_try, a)
        norm = np.where(upd, norm_try, norm)
        its += upd
        done |= norm <= options.tolerance
        done |= ~np.isfinite(norm)
    ok = active & (norm <= options.tolerance) & np.isfinite(norm)
    return q, ok, its
