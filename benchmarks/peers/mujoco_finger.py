"""Peer model of the three-module tendon-driven finger in MuJoCo (lumped).

Pseudo-rigid-body model: each soft joint becomes one hinge about z with a
linear spring k_i = E_i Iz / L (Iz = w t^3 / 12), links are rigid bodies, the
tendon is a MuJoCo tendon driven by a ``motor`` actuator with ctrl = -T (a
negative tendon force pulls/shortens).  Only the public ``mujoco`` Python API is
used: ``MjModel.from_xml_string``, ``MjData``, ``mj_forward``, ``mj_step``,
``mj_resetData`` and the ``opt`` / ``jnt_stiffness`` model fields.

Model variants (arguments of ``solve``)
---------------------------------------
* ``hinge="mid"`` (default): hinge at the soft joint's mid-length (x = L/2 of
  each module).  The proximal half of soft joint i (mass 0.36 g) rides on the
  previous body, the distal half on body i.  This is the usual pseudo-rigid-body
  placement for a short flexure under a (near) pure moment.
  ``hinge="base"``: hinge at the soft joint's base (x = 0 of each module); the
  whole joint (0.72 g) rides on body i.
* ``tendon="spatial"`` (default): spatial tendon through sites at local
  y = +6 mm: palm guide (0, 0.006, 0) in the world, then the proximal and distal
  holes of links 1..3 (anchored at link 3's distal hole).  Straight segments
  between consecutive sites, as in the real finger.
  ``tendon="fixed"``: fixed tendon, length = l0 - 0.006 * (q1 + q2 + q3), i.e.
  constant moment arm 6 mm at every hinge.
* Bodies: links are boxes 25 x 16 x 15 mm, 5 g, centre at mid-length; the soft
  joints are boxes 10 x 4 x 15 mm of 0.72 g (rho = 1200), split in halves for
  ``hinge="mid"``.  Inertias come from the geoms.  Contacts disabled.
* Torsion / out-of-plane bending are not represented (hinges about z only).

Static solvers (``method=``)
----------------------------
* ``"newton"`` (default, best): Newton on the generalized force balance at rest,
  r(q) = qfrc_smooth(q) = qfrc_passive + qfrc_actuator - qfrc_bias (qvel = 0),
  evaluated with ``mj_forward``; Jacobian by forward finite differences
  (3 extra ``mj_forward`` calls, h = 1e-7 rad), step limited to 0.5 rad,
  backtracking line search on |r| (needed for hinge="mid" + spatial tendon
  at T = 4 N with gravity, see ``_newton``).
  Converged when max|dq| < tol (default 1e-12 rad).
* ``"relax"``: damped dynamics to rest with ``mj_step`` (implicitfast
  integrator, dt = 0.02 s, joint damping c_i = 4 dt k_i, i.e. an overdamped
  gradient-flow regime; 2 dt k_i diverges for hinge="mid" at T = 4 N) until max|qvel| < 1e-10 rad/s.

API
---
``solve(tension, gravity=(0,0,0), E=(6.22e6,3.02e6,3.02e6), hinge="mid",
tendon="spatial", method="newton", q0=None, tol=1e-12, max_iter=100) -> dict``
with ``tip_position`` (3,), ``q`` (3,) hinge angles (rad), ``joint_angles``
(= q), ``iterations`` (Newton iterations, or mj_step steps for relax),
``residual_norm`` (max |qfrc_smooth|, N m), ``converged``, ``wall_time`` (s).
"""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

JOINT_LENGTH = 0.010
JOINT_WIDTH = 0.015
JOINT_THICKNESS = 0.004
JOINT_DENSITY = 1200.0
E_DEFAULT = (6.22e6, 3.02e6, 3.02e6)
LINK_LENGTH = 0.025
LINK_MASS = 0.005
LINK_HALF = (LINK_LENGTH / 2, 0.008, 0.0075)
TENDON_OFFSET = 0.006
N_MODULES = 3
IZ = JOINT_WIDTH * JOINT_THICKNESS**3 / 12.0
JOINT_MASS = JOINT_DENSITY * JOINT_WIDTH * JOINT_THICKNESS * JOINT_LENGTH
RELAX_DT = 0.02
RELAX_DAMPING = 4.0  # c_i = RELAX_DAMPING * RELAX_DT * k_i

HINGES = ("mid", "base")
TENDONS = ("spatial", "fixed")
METHODS = ("newton", "relax")


def stiffnesses(E=E_DEFAULT):
    return np.array([e * IZ / JOINT_LENGTH for e in E])


def _f(x):
    return " ".join(f"{v:.10g}" for v in x)


def model_xml(hinge: str = "mid", E=E_DEFAULT) -> str:
    """MJCF of the lumped finger (both tendons + one motor per tendon)."""
    if hinge not in HINGES:
        raise ValueError(f"hinge must be one of {HINGES}")
    L, Lr, d = JOINT_LENGTH, LINK_LENGTH, TENDON_OFFSET
    k = stiffnesses(E)
    hw, hh = JOINT_WIDTH / 2, JOINT_THICKNESS / 2
    joint_geom = (
        '<geom type="box" size="{sx} {hh} {hw}" pos="{cx} 0 0" mass="{m}" '
        'rgba=".9 .5 .2 1"/>'
    )
    link_geom = (
        f'<geom type="box" size="{_f(LINK_HALF)}" pos="{{cx}} 0 0" '
        f'mass="{LINK_MASS}" rgba=".6 .6 .7 1"/>'
    )
    # x of the hinge inside each module, and body-local offset of the link start
    x_h = L / 2 if hinge == "mid" else 0.0
    link0 = L - x_h  # link proximal end in body frame
    bodies = []
    for i in range(N_MODULES):
        n = i + 1
        parts = [
            f'<joint name="j{n}" type="hinge" axis="0 0 1" stiffness="{k[i]:.10g}" '
            f'springref="0" damping="{RELAX_DAMPING * RELAX_DT * k[i]:.10g}"/>'
        ]
        if hinge == "mid":
            parts.append(
                joint_geom.format(sx=L / 4, hh=hh, hw=hw, cx=L / 4, m=JOINT_MASS / 2)
            )
        else:
            parts.append(
                joint_geom.format(sx=L / 2, hh=hh, hw=hw, cx=L / 2, m=JOINT_MASS)
            )
        parts.append(link_geom.format(cx=link0 + Lr / 2))
        parts.append(f'<site name="p{n}" pos="{link0} {d} 0" size="0.001"/>')
        parts.append(f'<site name="d{n}" pos="{link0 + Lr} {d} 0" size="0.001"/>')
        if hinge == "mid" and n < N_MODULES:
            parts.append(
                joint_geom.format(
                    sx=L / 4, hh=hh, hw=hw, cx=link0 + Lr + L / 4, m=JOINT_MASS / 2
                )
            )
        if n == N_MODULES:
            parts.append(f'<site name="tip" pos="{link0 + Lr} 0 0" size="0.001"/>')
        pos = x_h if n == 1 else L + Lr
        bodies.append((f'<body name="m{n}" pos="{pos:.10g} 0 0">', parts))
    nested = ""
    for open_tag, parts in reversed(bodies):
        nested = open_tag + "".join(parts) + nested + "</body>"
    spatial_sites = '<site site="palm"/>' + "".join(
        f'<site site="p{n}"/><site site="d{n}"/>' for n in range(1, N_MODULES + 1)
    )
    fixed_joints = "".join(
        f'<joint joint="j{n}" coef="{-d}"/>' for n in range(1, N_MODULES + 1)
    )
    return f"""<mujoco model="finger_{hinge}">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option gravity="0 0 0" timestep="{RELAX_DT}" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <site name="palm" pos="0 {d} 0" size="0.001"/>
    {nested}
  </worldbody>
  <tendon>
    <spatial name="spatial">{spatial_sites}</spatial>
    <fixed name="fixed">{fixed_joints}</fixed>
  </tendon>
  <actuator>
    <motor name="pull_spatial" tendon="spatial" gear="1"/>
    <motor name="pull_fixed" tendon="fixed" gear="1"/>
  </actuator>
</mujoco>"""


@lru_cache(maxsize=None)
def build(hinge: str = "mid"):
    """Return cached (model, data) for a hinge placement."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(model_xml(hinge))
    d = mujoco.MjData(m)
    return m, d


def _configure(m, d, tension, gravity, E, tendon):
    k = stiffnesses(E)
    m.jnt_stiffness[:] = k
    m.dof_damping[:] = RELAX_DAMPING * RELAX_DT * k
    m.opt.gravity[:] = gravity
    d.ctrl[:] = 0.0
    d.ctrl[TENDONS.index(tendon)] = -float(tension)


def _residual(m, d, q):
    import mujoco

    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    return d.qfrc_smooth.copy()


def _newton(m, d, q, tol, max_iter, h=1e-7):
    """Newton with FD Jacobian, 0.5 rad step limit and backtracking on |r|."""
    nq = m.nq
    d.qvel[:] = 0.0
    Jr = np.empty((nq, nq))
    r = _residual(m, d, q)
    it = 0
    step = np.inf
    while it < max_iter:
        for j in range(nq):
            qh = q.copy()
            qh[j] += h
            Jr[:, j] = (_residual(m, d, qh) - r) / h
        dq = -np.linalg.solve(Jr, r)
        amax = np.max(np.abs(dq))
        if amax > 0.5:
            dq *= 0.5 / amax
        # backtracking: the hinge-mid spatial tendon is singular where the two
        # holes of a joint meet (theta = 2 atan(L / 2d) = 1.395 rad); a full
        # Newton step can jump past it.
        alpha = 1.0
        rn = np.linalg.norm(r)
        while True:
            q_new = q + alpha * dq
            r_new = _residual(m, d, q_new)
            if (
                alpha * amax < 1e-8
                or np.linalg.norm(r_new) <= (1.0 - 1e-4 * alpha) * rn
                or alpha < 1e-4
            ):
                break
            alpha *= 0.5
        q, r = q_new, r_new
        it += 1
        step = alpha * np.max(np.abs(dq))
        if step < tol:
            break
    _residual(m, d, q)
    return q, it, step


def _relax(m, d, q, vtol, max_steps):
    import mujoco

    d.qpos[:] = q
    d.qvel[:] = 0.0
    d.time = 0.0
    mujoco.mj_forward(m, d)
    n = 0
    while n < max_steps:
        mujoco.mj_step(m, d)
        n += 1
        if np.max(np.abs(d.qvel)) < vtol:
            break
    vmax = float(np.max(np.abs(d.qvel)))
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    return d.qpos.copy(), n, vmax


def solve(
    tension,
    gravity=(0.0, 0.0, 0.0),
    E=E_DEFAULT,
    hinge: str = "mid",
    tendon: str = "spatial",
    method: str = "newton",
    q0=None,
    tol: float = 1e-12,
    max_iter: int = 100,
) -> dict:
    """Static equilibrium of the lumped finger under tendon tension (N)."""
    import mujoco

    if tendon not in TENDONS:
        raise ValueError(f"tendon must be one of {TENDONS}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}")
    m, d = build(hinge)
    t0 = time.perf_counter()
    _configure(m, d, tension, gravity, E, tendon)
    q = np.zeros(m.nq) if q0 is None else np.array(q0, dtype=float)
    if method == "newton":
        q, it, step = _newton(m, d, q, tol, max_iter)
        converged = step < tol
    else:
        q, it, vmax = _relax(m, d, q, 1e-10, 200_000)
        converged = vmax < 1e-10
    wall = time.perf_counter() - t0
    tip_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
    return dict(
        tip_position=d.site_xpos[tip_id].copy(),
        q=q.copy(),
        joint_angles=q.copy(),
        iterations=int(it),
        residual_norm=float(np.max(np.abs(d.qfrc_smooth))),
        tendon_length=float(d.ten_length[TENDONS.index(tendon)]),
        converged=bool(converged),
        wall_time=wall,
        hinge=hinge,
        tendon=tendon,
        method=method,
    )


def benchmark(hinge="mid", tendon="spatial", method="newton", gravity=(0, 0, 0),
              tension=2.0, repeats=50):
    import mujoco

    t0 = time.perf_counter()
    mujoco.MjData(mujoco.MjModel.from_xml_string(model_xml(hinge)))  # uncached
    t_build = time.perf_counter() - t0
    build(hinge)
    t0 = time.perf_counter()
    first = solve(tension, gravity, hinge=hinge, tendon=tendon, method=method)
    t_first = time.perf_counter() - t0
    rest = [solve(tension, gravity, hinge=hinge, tendon=tendon, method=method)
            for _ in range(repeats)]
    warm, q_prev = [], first["q"]
    for k in range(repeats):
        T = tension * (1.0 + 0.01 * (1 if k % 2 else -1))
        r = solve(T, gravity, hinge=hinge, tendon=tendon, method=method, q0=q_prev)
        q_prev = r["q"]
        warm.append(r)
    return dict(
        build=t_build,
        first_call=t_first,
        rest_mean=float(np.mean([r["wall_time"] for r in rest])),
        rest_iters=float(np.mean([r["iterations"] for r in rest])),
        warm_mean=float(np.mean([r["wall_time"] for r in warm])),
        warm_iters=float(np.mean([r["iterations"] for r in warm])),
    )


def closed_form_angles(tension, E=E_DEFAULT):
    return tension * TENDON_OFFSET / stiffnesses(E)


def _main():
    import mujoco

    print(f"mujoco {mujoco.__version__}; k = E Iz / L = {np.round(stiffnesses(), 6)} N m/rad")
    tensions = [0.5, 1.0, 2.0, 4.0]
    cases = [("no gravity", (0.0, 0.0, 0.0)), ("gravity -y", (0.0, -9.81, 0.0))]
    for hinge in HINGES:
        for tendon in TENDONS:
            print(f"\n=== hinge = {hinge}, tendon = {tendon} ===")
            for label, g in cases:
                print(f"-- {label} g={g}")
                for T in tensions:
                    r = solve(T, g, hinge=hinge, tendon=tendon)
                    rr = solve(T, g, hinge=hinge, tendon=tendon, method="relax")
                    tip = r["tip_position"]
                    ang = ", ".join(f"{a:+.5f}" for a in r["q"])
                    print(
                        f"T={T:4.1f} N tip=({tip[0]:+.6f}, {tip[1]:+.6f}, "
                        f"{tip[2]:+.1e}) m angles=[{ang}] rad it={r['iterations']}"
                        f" |r|={r['residual_norm']:.1e}"
                        f" | relax: {rr['iterations']} steps,"
                        f" |dtip|={np.max(np.abs(rr['tip_position'] - tip)):.1e}"
                    )
    print("\nclosed-form angles at T=0.5 N:", np.round(closed_form_angles(0.5), 5))
    print()
    for hinge in HINGES:
        for tendon in TENDONS:
            for method in METHODS:
                tm = benchmark(hinge, tendon, method)
                print(
                    f"[{hinge:4s}/{tendon:7s}/{method:6s}] build {tm['build']*1e3:.1f} ms;"
                    f" first solve {tm['first_call']*1e3:.3f} ms; warm from rest "
                    f"{tm['rest_mean']*1e3:.3f} ms ({tm['rest_iters']:.1f} it); "
                    f"warm from previous sol. {tm['warm_mean']*1e3:.3f} ms "
                    f"({tm['warm_iters']:.1f} it)"
                )


if __name__ == "__main__":
    _main()
