"""Peer model of the three-module tendon-driven finger in soromox (PCS).

This script only *calls* the public soromox API (``soromox.LinkSpec``,
``soromox.PCS``, ``soromox.PCSStructure``, ``soromox.ThreadlikeRouting``,
``soromox.ThreadlikeActuator``, and the model methods ``potential_force``,
``actuation_force``, ``forward_kinematics``, ``forward_kinematics_abscissa_batched``,
``forward_dynamics``).  soromox has no static solver, so the static equilibrium
is found here with a damped Newton iteration on its generalized forces::

    r(q) = tau_act(q, T) + tau_ext(q, T) - G(q) - K q = 0      (soromox sign
    convention: M qdd + C qd + G + K q + D qd = tau_act + tau_ext)

with the Jacobian dr/dq from ``jax.jacfwd``, all inside one ``eqx.filter_jit``
compiled ``lax.while_loop``.

How the finger is represented
-----------------------------
* One spatial ``soromox.PCS`` with six constant-strain segments, in order
  [soft joint 1, link 1, soft joint 2, link 2, soft joint 3, link 3].
* Soft joints: active strains (kappa_x, kappa_y, kappa_z) only, via
  ``PCSStructure(strain_selector=...)``; linear strains fixed at the reference
  [1, 0, 0] (inextensible, unshearable).  The generalized stiffness is passed
  explicitly as ``L * diag(G J, E Iy, E Iz, E A, G A, G A)`` (soromox's own
  convention, same as what ``LinkSpec`` builds from materials), with
  Iz = w t^3/12 (bending toward +y = kappa_z > 0), Iy = t w^3/12 and the
  *rectangular* torsion constant J (exact Saint-Venant series, see
  ``torsion_constant_rect``).  soromox's own material path would use the polar
  moment Iy + Iz for torsion and - for PCS - only circular sections, which is
  why the matrix is explicit.
* Rigid links: PCS segments with *all six strains deactivated* (the same device
  soromox's own I-SUPPORT model uses for its rigid connectors), so each is a
  straight rigid body of length 25 mm whose uniform mass (5 g) puts the centre
  of mass exactly at mid-length.
* Mass/inertia: spatial PCS only supports solid *circular* sections for its
  mass matrix.  Radii are chosen with the same area as the real section
  (soft: 15 x 4 mm -> r = 4.37 mm, rho = 1200; link: 16 x 15 mm -> r = 8.74 mm,
  rho = 0.005 / (A L) = 833 kg/m^3), so masses and centres of mass are exact;
  only the rotational inertia densities differ (irrelevant for statics).
* Gravity: ``PCS.from_links(gravity=...)`` (world frame), integrated with
  soromox's Gauss quadrature (5 points per segment; exact for the rigid links).
* Base: ``base_pose = poses.spatial_mounting_pose("horizontal")`` (identity), so
  the backbone starts at the origin along +x.  (soromox's default base is
  "upright", i.e. along world +z.)

Tendon: two variants (``routing=`` argument)
* ``"threadlike"`` (default): soromox's native ``ThreadlikeActuator.tendons``
  with a linear material-frame routing at constant offset y = +6 mm over all six
  segments.  soromox routes the tendon *along the deformed backbone at that
  offset* (length = integral of |nu + kappa x r| ds), so across a bent soft
  joint it follows the offset arc, not the straight hole-to-hole chord of the
  real finger.  For a constant-curvature joint the tendon length is then
  L (1 - kappa_z d): a constant moment arm d, i.e. joint moment exactly T*d for
  every bend angle.  Inside the rigid links the routing is equivalent to the
  real one (constant length).
* ``"holes"``: exact hole-to-hole routing of the brief, built from soromox's
  public forward kinematics: the tendon length is
  sum_i |p_hole_distal(joint i) - p_hole_proximal(joint i)| (+ constants), the
  holes being the points at local y = +6 mm of the soft-joint end frames
  (joint-1 proximal hole = palm guide (0, 0.006, 0)), and the tendon force is
  applied as an external generalized force tau_ext = -T d(length)/dq (passed to
  soromox through the residual above).  This is what the physical finger does.

API
---
``solve(tension, gravity=(0,0,0), E=(6.22e6,3.02e6,3.02e6), routing="threadlike",
q0=None, tol=1e-11, max_iter=100) -> dict`` with keys ``tip_position`` (3,),
``q`` (9,) [per joint kappa_x, kappa_y, kappa_z in rad/m], ``joint_angles`` (3,)
(kappa_z * L, rad), ``iterations``, ``residual_norm``, ``converged``,
``wall_time`` (s), ``routing``.

Run ``python3 benchmarks/peers/soromox_finger.py`` for tip positions and
timings.
"""

from __future__ import annotations

import math
import time
from functools import lru_cache

import numpy as np

# ---------------------------------------------------------------------------
# Finger data (SI units)
# ---------------------------------------------------------------------------
JOINT_LENGTH = 0.010
JOINT_WIDTH = 0.015  # along z
JOINT_THICKNESS = 0.004  # along y
POISSON = 0.45
JOINT_DENSITY = 1200.0
E_DEFAULT = (6.22e6, 3.02e6, 3.02e6)

LINK_LENGTH = 0.025
LINK_MASS = 0.005
LINK_BOX = (0.025, 0.016, 0.015)  # x, y, z  (only its 16 x 15 mm area is used)

TENDON_OFFSET = 0.006  # local +y
N_MODULES = 3
TOTAL_LENGTH = N_MODULES * (JOINT_LENGTH + LINK_LENGTH)
ROUTINGS = ("threadlike", "holes")


def torsion_constant_rect(a: float, b: float, nterms: int = 200) -> tuple[float, float]:
    """Saint-Venant torsion constant of a solid a x b rectangle (a >= b).

    J = (a b^3 / 3) [1 - (192 / pi^5)(b / a) sum_{n odd} tanh(n pi a / (2 b)) / n^5]
    Returns ``(J, beta)`` with J = beta a b^3 (beta = 0.2805 for a/b = 3.75).
    """
    if a < b:
        a, b = b, a
    s = sum(
        math.tanh(n * math.pi * a / (2.0 * b)) / n**5 for n in range(1, 2 * nterms, 2)
    )
    beta = (1.0 - 192.0 / math.pi**5 * (b / a) * s) / 3.0
    return beta * a * b**3, beta


def section_constants() -> dict:
    w, t = JOINT_WIDTH, JOINT_THICKNESS
    J, beta = torsion_constant_rect(w, t)
    return dict(A=w * t, Iz=w * t**3 / 12.0, Iy=t * w**3 / 12.0, J=J, beta=beta)


# ---------------------------------------------------------------------------
# Lazy JAX / soromox
# ---------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _jax():
    import jax

    jax.config.update("jax_enable_x64", True)  # soromox assumes float64
    return jax


@lru_cache(maxsize=None)
def _sx():
    _jax()
    import soromox

    return soromox


def _key(gravity, E):
    return tuple(float(g) for g in gravity), tuple(float(e) for e in E)


def build_robot(gravity=(0.0, 0.0, 0.0), E=E_DEFAULT):
    """Build (and cache) the soromox PCS finger for one gravity / E set.

    The first build costs a few seconds (soromox jit-compiles its precompute
    step); later builds with other numbers reuse it (~0.2 s) and, because only
    array leaves change, also reuse the compiled Newton solver.
    """
    return _build_robot_cached(*_key(gravity, E))


@lru_cache(maxsize=32)
def _build_robot_cached(gravity, E):
    _jax()
    import jax.numpy as jnp

    sx = _sx()
    sc = section_constants()
    A, Iy, Iz, J = sc["A"], sc["Iy"], sc["Iz"], sc["J"]
    r_soft = math.sqrt(A / math.pi)
    A_link = LINK_BOX[1] * LINK_BOX[2]
    r_link = math.sqrt(A_link / math.pi)
    rho_link = LINK_MASS / (A_link * LINK_LENGTH)
    straight = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]

    links, selector = [], []
    for i in range(N_MODULES):
        Ei = float(E[i])
        Gi = Ei / (2.0 * (1.0 + POISSON))
        C = np.diag([Gi * J, Ei * Iy, Ei * Iz, Ei * A, Gi * A, Gi * A])
        links.append(
            sx.LinkSpec.circular(
                length=JOINT_LENGTH,
                radius=r_soft,
                density=JOINT_DENSITY,
                reference_strain=straight,
                stiffness=jnp.asarray(JOINT_LENGTH * C),
            )
        )
        selector += [True, True, True, False, False, False]
        # rigid link: all strains inactive; stiffness never used
        links.append(
            sx.LinkSpec.circular(
                length=LINK_LENGTH,
                radius=r_link,
                density=rho_link,
                reference_strain=straight,
                stiffness=jnp.eye(6),
            )
        )
        selector += [False] * 6

    routing = sx.ThreadlikeRouting.linear(
        intercept=jnp.array([0.0, TENDON_OFFSET, 0.0]),
        slope=0.0,
        start_segment_index=0,
        end_segment_index=2 * N_MODULES - 1,
    )
    tendon = sx.ThreadlikeActuator.tendons(routing)
    robot = sx.PCS.from_links(
        links,
        structure=sx.PCSStructure(strain_selector=jnp.array(selector)),
        gravity=jnp.asarray(gravity, dtype=jnp.float64),
        base_pose=sx.poses.spatial_mounting_pose("horizontal"),
        actuators=tendon,
        backend="jax",
    )
    return robot


# abscissae of the soft-joint ends (hole frames)
def _joint_abscissae():
    starts = [i * (JOINT_LENGTH + LINK_LENGTH) for i in range(N_MODULES)]
    ends = [s + JOINT_LENGTH for s in starts]
    return np.array(starts), np.array(ends)


@lru_cache(maxsize=None)
def _compiled():
    """Return the jitted Newton solver (compiled once per routing/structure)."""
    jax = _jax()
    import equinox as eqx
    import jax.numpy as jnp
    from jax import lax

    s_start, s_end = _joint_abscissae()
    s_start = jnp.asarray(s_start)
    s_end = jnp.asarray(s_end)
    hole = jnp.array([0.0, TENDON_OFFSET, 0.0, 1.0])

    def hole_length(robot, q):
        g0 = robot.forward_kinematics_abscissa_batched(q, s_start)
        g1 = robot.forward_kinematics_abscissa_batched(q, s_end)
        p0 = (g0 @ hole)[:, :3]
        p1 = (g1 @ hole)[:, :3]
        return jnp.sum(jnp.sqrt(jnp.sum((p1 - p0) ** 2, axis=-1)))

    def residual(robot, q, T, holes):
        pot = robot.potential_force(q)  # G(q) + K q
        if holes:
            tau = -T * jax.grad(lambda qq: hole_length(robot, qq))(q)
        else:
            tau = robot.actuation_force(q, jnp.atleast_1d(T))
        return tau - pot

    @eqx.filter_jit
    def newton(robot, q0, T, tol, max_iter, holes: bool):
        def res(q):
            return residual(robot, q, T, holes)

        def body(state):
            q, it, _, _ = state
            r = res(q)
            Jr = jax.jacfwd(res)(q)
            dq = -jnp.linalg.solve(Jr, r)
            # step limiter: at most 0.5 rad bend change per joint per step
            scale = jnp.minimum(
                1.0, 0.5 / (JOINT_LENGTH * jnp.max(jnp.abs(dq)) + 1e-300)
            )
            dq = scale * dq
            return q + dq, it + 1, jnp.max(jnp.abs(dq)), jnp.max(jnp.abs(r))

        def cond(state):
            _, it, step, _ = state
            return (it < max_iter) & (step > tol)

        init = (q0, jnp.asarray(0), jnp.asarray(jnp.inf), jnp.asarray(jnp.inf))
        q, it, step, _ = lax.while_loop(cond, body, init)
        r_final = jnp.max(jnp.abs(res(q)))
        tip = robot.forward_kinematics(q, jnp.asarray(TOTAL_LENGTH))[:3, 3]
        return q, it, step, r_final, tip

    return newton


def solve(
    tension,
    gravity=(0.0, 0.0, 0.0),
    E=E_DEFAULT,
    routing: str = "threadlike",
    q0=None,
    tol: float = 1e-11,
    max_iter: int = 100,
) -> dict:
    """Static equilibrium of the finger under tendon tension ``tension`` (N).

    ``q0``: optional initial guess (9,) (warm start); default = rest (zeros).
    ``tol``: Newton stops when max|dq| < tol (q in rad/m; |q| ~ 10..100).
    """
    import jax.numpy as jnp

    if routing not in ROUTINGS:
        raise ValueError(f"routing must be one of {ROUTINGS}")
    robot = build_robot(gravity, E)
    newton = _compiled()
    q_init = jnp.zeros(robot.num_internal_dofs) if q0 is None else jnp.asarray(q0)
    t0 = time.perf_counter()
    q, it, step, r, tip = newton(
        robot,
        q_init,
        jnp.asarray(float(tension)),
        jnp.asarray(tol),
        jnp.asarray(max_iter),
        routing == "holes",
    )
    q = np.asarray(q)  # blocks until ready
    wall = time.perf_counter() - t0
    return dict(
        tip_position=np.asarray(tip),
        q=q,
        joint_angles=q.reshape(N_MODULES, 3)[:, 2] * JOINT_LENGTH,
        iterations=int(it),
        last_step=float(step),
        residual_norm=float(r),
        converged=bool(step <= tol),
        wall_time=wall,
        routing=routing,
    )


def check_dynamics_at_rest(result, tension, gravity=(0.0, 0.0, 0.0), E=E_DEFAULT):
    """max |qdd| of soromox's own forward_dynamics at (q*, qd=0).

    Only meaningful for routing="threadlike" (native actuator); a value ~0
    confirms the sign convention of the residual used by ``solve``.
    """
    import jax.numpy as jnp

    robot = build_robot(gravity, E)
    q = jnp.asarray(result["q"])
    y = jnp.concatenate([q, jnp.zeros_like(q)])
    dy = robot.forward_dynamics(0.0, y, (jnp.atleast_1d(float(tension)),))
    return float(jnp.max(jnp.abs(dy[q.shape[0] :])))


def closed_form_angles(tension, E=E_DEFAULT):
    """Small-load estimate: joint i bends by T d L / (E_i Iz)."""
    Iz = section_constants()["Iz"]
    return np.array([tension * TENDON_OFFSET * JOINT_LENGTH / (e * Iz) for e in E])


def benchmark(routing="threadlike", gravity=(0.0, 0.0, 0.0), tension=2.0, repeats=30):
    """Timings: first (build+compile) call, warm solves from rest and from the
    previous solution (T perturbed by +-1 %, i.e. a small continuation step)."""
    t0 = time.perf_counter()
    build_robot(gravity, E_DEFAULT)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    first = solve(tension, gravity, routing=routing)
    t_first = time.perf_counter() - t0
    rest_t, rest_it = [], []
    for _ in range(repeats):
        r = solve(tension, gravity, routing=routing)
        rest_t.append(r["wall_time"])
        rest_it.append(r["iterations"])
    warm_t, warm_it = [], []
    q_prev = first["q"]
    for k in range(repeats):
        T = tension * (1.0 + 0.01 * (1 if k % 2 else -1))
        r = solve(T, gravity, routing=routing, q0=q_prev)
        q_prev = r["q"]
        warm_t.append(r["wall_time"])
        warm_it.append(r["iterations"])
    return dict(
        build=t_build,
        first_call=t_first,
        rest_mean=float(np.mean(rest_t)),
        rest_min=float(np.min(rest_t)),
        rest_iters=float(np.mean(rest_it)),
        warm_mean=float(np.mean(warm_t)),
        warm_min=float(np.min(warm_t)),
        warm_iters=float(np.mean(warm_it)),
    )


def _main():
    t_import = time.perf_counter()
    _sx()
    t_import = time.perf_counter() - t_import
    import jax
    import soromox

    print(f"soromox {soromox.__version__}, jax {jax.__version__}, x64 on")
    sc = section_constants()
    print(
        f"section: A={sc['A']:.3e} Iz={sc['Iz']:.3e} Iy={sc['Iy']:.3e} "
        f"J={sc['J']:.4e} (beta={sc['beta']:.4f} for w/t=3.75)"
    )
    tensions = [0.5, 1.0, 2.0, 4.0]
    cases = [("no gravity", (0.0, 0.0, 0.0)), ("gravity -y", (0.0, -9.81, 0.0))]
    timings = {}
    for routing in ROUTINGS:
        for label, g in cases:
            timings[(routing, label)] = benchmark(routing=routing, gravity=g)
        print(f"\n=== routing = {routing} ===")
        for label, g in cases:
            print(f"-- {label} g={g}")
            for T in tensions:
                r = solve(T, g, routing=routing)
                tip = r["tip_position"]
                extra = ""
                if routing == "threadlike":
                    extra = f" |qdd|@eq={check_dynamics_at_rest(r, T, g):.1e}"
                ang = ", ".join(f"{a:+.5f}" for a in r["joint_angles"])
                oop = np.max(np.abs(r["q"].reshape(N_MODULES, 3)[:, :2]))
                print(
                    f"T={T:4.1f} N tip=({tip[0]:+.6f}, {tip[1]:+.6f}, {tip[2]:+.1e}) m"
                    f" angles=[{ang}] rad it={r['iterations']}"
                    f" |r|={r['residual_norm']:.1e} |kx,ky|max={oop:.0e}{extra}"
                )
    print("\nclosed-form angles at T=0.5 N:", np.round(closed_form_angles(0.5), 5))
    print(f"\nimport soromox+jax: {t_import:.2f} s")
    for (routing, label), tm in timings.items():
        print(
            f"[{routing:10s}/{label}] build {tm['build']:.2f} s; first solve "
            f"{tm['first_call']:.2f} s; warm from rest {tm['rest_mean']*1e3:.3f} ms "
            f"(min {tm['rest_min']*1e3:.3f}, {tm['rest_iters']:.1f} it); "
            f"warm from previous sol. {tm['warm_mean']*1e3:.3f} ms "
            f"(min {tm['warm_min']*1e3:.3f}, {tm['warm_iters']:.1f} it)"
        )
    print("(first solve = trace + XLA compile, once per routing; T = 2 N, 30 repeats)")


if __name__ == "__main__":
    _main()
