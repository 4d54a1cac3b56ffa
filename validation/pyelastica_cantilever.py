"""The clamped-rod problems of ``continuum.py`` solved with PyElastica 1.0.0 (``import elastica``).

PyElastica integrates the *dynamic* Cosserat rod explicitly (position Verlet);
a static answer is the damped steady state under a ramped dead end force.

Public API
----------
``solve(L, width, thickness, E, nu, force, n_elements, **options) -> dict``
    One run to steady state.  ``width`` is along body z, ``thickness`` along body y
    (as ``softrigid.model.Section.rectangle``); ``force`` is a (3,) space-frame end
    force or a scalar (then along +y).  Returns ``tip_position`` (3,), ``wall_time``
    (s, integration only, numba already compiled), ``steps``, ``converged``,
    ``simulated_time``, ``dt``, ``damping``, ``ramp_time``, ``omega1``,
    ``history`` ((t, tip x, tip y, tip z) rows, one per check) and ``setup_time``.
``time_to_accuracy(problem, reference_tip, target=0.01, n_list=..., **options) -> dict``
    Runs ``solve`` for increasing ``n_elements`` until the converged tip is within
    ``target`` of ``reference_tip`` (relative to the reference tip displacement);
    returns the winning run and every attempt.
``matched_stiffness(A, Iy, Iz, J, E, nu, kappa_shear)``
    The ``shear_matrix`` / ``bend_matrix`` diagonals that make PyElastica's rest
    stiffness equal to ``continuum.cosserat_tip``'s ``Sigma``.
``slender_problem()`` / ``tpu_problem()``
    The two cases of the study (force for alpha = 1; 5 N on the TPU joint).
``main()``
    Runs both cases and prints the numbers quoted in NOTES.md.

PyElastica's constitutive law (read from ``elastica/rod/factory_function.py`` and
``elastica/rod/cosserat_rod.py``)
-------------------------------------------------------------------------------
* Section: always a disc of ``base_radius`` r: ``A0 = pi r^2``, ``I1 = I2 = A0^2/(4 pi)``,
  ``I3 = 2 I1``.  ``shear_matrix = diag(alpha_c G A0, alpha_c G A0, E A0)`` with
  ``alpha_c = 27/28`` (Kaneko 1975, fitted for nu = 0.5) and, unless
  ``shear_modulus`` is passed, ``G = E / 3`` (nu = 0.5; ``poisson_ratio=`` raises).
  ``bend_matrix = diag(E I1, E I2, G I3)``.  Body axes: d1 = ``normal``,
  d2 = tangent x normal, d3 = tangent (twist is the 3rd entry).
* Strains per *reference* length: ``sigma = e Q t - d3`` (= ``p - e1`` in our
  notation, ``e = l / l0`` the dilatation), ``kappa`` = rotation vector between
  neighbouring directors / rest Voronoi length (= our ``k``).
* Stresses: ``n_L = S (sigma - sigma0)``, ``tau_L = B (kappa - kappa0)``, but the force
  entering the balance is ``Q^T n_L / e`` and the couple is ``tau_L / e_v^3``
  (``e_v`` the Voronoi dilatation), i.e. the stiffnesses are those of the
  current, incompressibly shrunk section (``A = A0/e``, ``I = I0/e^2``).  In our
  strains: ``n = S (p - e1) / |p|`` and ``m = B k / |p|^3``.  It is linear in the
  strains only to first order; ``continuum.cosserat_tip(..., law="pyelastica")``
  solves exactly this law.
* Fair comparison used here: we overwrite ``shear_matrix`` and ``bend_matrix``
  (in place, before ``finalize``) with ``diag(kappa G A, kappa G A, E A)`` and
  ``diag(E Iy, E Iz, G J)`` of the real rectangle (``G = E/(2(1+nu))``), so the rest
  stiffness equals ``Sigma``; ``base_radius = sqrt(A/pi)`` keeps the mass; the
  mass moments of inertia are set to the rectangle's (dynamics only).  At small
  strain the two laws agree to O(strain); at finite strain PyElastica is compared
  with ``law="pyelastica"`` (same continuum law, so the gap is discretization and
  time-stepping error only), and the remaining law difference is reported apart.
"""

from __future__ import annotations

import math
import time

import numpy as np

try:  # imported as the package validation
    from . import continuum
except ImportError:  # run as a script, ``python validation/pyelastica_cantilever.py``
    import continuum

import elastica as ea  # noqa: E402


class _Simulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
    pass


def matched_stiffness(A, Iy, Iz, J, E, nu, kappa_shear=1.0):
    """``(shear_diag, bend_diag)`` in PyElastica's (d1 = y, d2 = z, d3 = x) order."""
    G = E / (2.0 * (1.0 + nu))
    return (np.array([kappa_shear * G * A, kappa_shear * G * A, E * A]),
            np.array([E * Iy, E * Iz, G * J]))


def _section(width, thickness):
    s = continuum.rectangle_section(width, thickness)
    return s["A"], s["Iy"], s["Iz"], s["J"]


def first_frequency(L, A, Iz, E, nu, density, kappa_shear=1.0):
    """Fundamental bending frequency (rad/s): Timoshenko tip stiffness over 33/140 of the mass."""
    G = E / (2.0 * (1.0 + nu))
    k = 1.0 / (L**3 / (3.0 * E * Iz) + L / (kappa_shear * G * A))
    return math.sqrt(k / (33.0 / 140.0 * density * A * L))


def stable_dt(length, n_elements, density, E, shear_diag, bend_diag, rot_inertia):
    """Estimate of the largest stable position-Verlet step, ``2 / omega_max``.

    ``omega_max^2 = (2/dx)^2 max(E/rho, B_i/(rho I_i)) + max_i S_i/(rho I_i)`` over the two
    bending axes: the shortest axial / bending wave of the chain plus the
    shear-rotation mode of one element (``S_i`` shear stiffness, ``B_i`` bending
    stiffness, ``rho I_i dx`` the element's rotational inertia).  Measured: runs are
    stable at 0.9 of it and blow up at 1.1.
    """
    dx = length / n_elements
    waves = max([E / density] + [bend_diag[i] / (density * rot_inertia[i]) for i in (0, 1)])
    shear_rot = max(shear_diag[i] / (density * rot_inertia[i]) for i in (0, 1))
    return 2.0 / math.sqrt(4.0 * waves / dx**2 + shear_rot)


def solve(L, width, thickness, E, nu, force, n_elements, *, density=1200.0, kappa_shear=1.0,
          match_stiffness=True, rect_inertia=True, cfl=0.8, dt=None, damping=1.5, ramp=0.5,
          clamp="node", tol=1e-3, max_time=None, max_wall=110.0, check_every=None):
    """Damped dynamic relaxation of a clamped PyElastica rod to its static tip position.

    ``cfl`` scales :func:`stable_dt` (ignored if ``dt`` is given).  ``damping`` is the
    uniform velocity damping rate (``AnalyticalLinearDamper(uniform_damping_constant)``)
    in units of the first bending frequency ``omega1`` (2 = critical for mode 1), and
    ``ramp`` the force ramp time in units of ``1/omega1``.  The run stops when, for
    four checks in a row after the ramp (checks every ``0.25/omega1``), both the
    largest nodal speed divided by ``omega1`` (the remaining creep of a critically
    damped mode) and the geometric tail of the last two tip increments are below
    ``tol * |tip displacement|`` (``converged=True``), or at ``max_time`` (default
    ``200/omega1``) or ``max_wall`` seconds (``converged=False``).
    ``clamp="node"`` is PyElastica's usual set-up (rod from x = 0, node 0 and the
    director of element 0 fixed): the rotation is then held over the whole first
    element, which makes the rod too stiff by ~0.85-1.35/n_elements.  ``clamp="centre"``
    starts the rod half an element behind the wall (x = -dx/2, ``dx = L/(n - 1/2)``)
    so that the fixed director sits at x = 0; the tip stays at x = L.
    ``match_stiffness=False`` keeps PyElastica's own disc-section stiffness (with
    ``G = E/(2(1+nu))`` passed as ``shear_modulus``) for comparison.
    """
    t_setup = time.perf_counter()
    A, Iy, Iz, J = _section(width, thickness)
    F = np.array([0.0, float(force), 0.0]) if np.ndim(force) == 0 else np.asarray(force, float)
    G = E / (2.0 * (1.0 + nu))
    radius = math.sqrt(A / math.pi)
    omega1 = first_frequency(L, A, Iz, E, nu, density, kappa_shear)
    if clamp not in ("node", "centre"):
        raise ValueError(f"clamp must be 'node' or 'centre', got {clamp!r}")
    if clamp == "centre":
        dx = L / (n_elements - 0.5)
        start, length = np.array([-0.5 * dx, 0.0, 0.0]), L + 0.5 * dx
    else:
        start, length = np.zeros(3), L
    sim = _Simulator()
    rod = ea.CosseratRod.straight_rod(
        n_elements, start, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
        length, radius, density, youngs_modulus=E, shear_modulus=G)
    if match_stiffness:
        shear_d, bend_d = matched_stiffness(A, Iy, Iz, J, E, nu, kappa_shear)
        rod.shear_matrix[...] = 0.0
        rod.bend_matrix[...] = 0.0
        for i in range(3):
            rod.shear_matrix[i, i, :] = shear_d[i]
            rod.bend_matrix[i, i, :] = bend_d[i]
    if rect_inertia:
        dl = rod.rest_lengths
        inertia = np.array([Iy, Iz, Iy + Iz])
        rod.mass_second_moment_of_inertia[...] = 0.0
        rod.inv_mass_second_moment_of_inertia[...] = 0.0
        for i in range(3):
            rod.mass_second_moment_of_inertia[i, i, :] = density * dl * inertia[i]
            rod.inv_mass_second_moment_of_inertia[i, i, :] = 1.0 / (density * dl * inertia[i])
    if dt is None:
        dl = rod.rest_lengths
        dt = cfl * stable_dt(length, n_elements, density, E, np.diagonal(rod.shear_matrix[..., 0]),
                             np.diagonal(rod.bend_matrix[..., 0]),
                             np.diagonal(rod.mass_second_moment_of_inertia[..., 0]) / (density * dl[0]))
    gamma = damping * omega1
    ramp_time = max(ramp / omega1, dt)
    if max_time is None:
        max_time = 200.0 / omega1
    if check_every is None:
        check_every = max(1, int(round(0.25 / omega1 / dt)))
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(ea.EndpointForces, np.zeros(3), F, ramp_up_time=ramp_time)
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=gamma, time_step=dt)
    sim.finalize()
    if match_stiffness:  # the memory block copies the arrays at finalize: check it kept ours
        assert np.allclose(rod.shear_matrix[[0, 1, 2], [0, 1, 2], 0], shear_d)
        assert np.allclose(rod.bend_matrix[[0, 1, 2], [0, 1, 2], 0], bend_d)
    stepper = ea.PositionVerlet()
    x0 = rod.position_collection[:, -1].copy()
    setup_time = time.perf_counter() - t_setup

    t, steps, calm, converged = 0.0, 0, 0, False
    history = []
    last_tip, last_step = None, None
    t0 = time.perf_counter()
    while True:
        for _ in range(check_every):
            t = stepper.step(sim, t, dt)
        steps += check_every
        tip = rod.position_collection[:, -1].copy()
        history.append((t, *tip))
        if not np.all(np.isfinite(tip)):
            break
        if t > ramp_time and last_tip is not None:
            # remaining error estimates: creep of a critically damped mode (v / omega1)
            # and the geometric tail of the last two increments (Aitken)
            vmax = float(np.max(np.linalg.norm(rod.velocity_collection, axis=0)))
            step_now = float(np.linalg.norm(tip - last_tip))
            ratio = step_now / last_step if last_step else 1.0
            tail = step_now * ratio / (1.0 - ratio) if ratio < 0.95 else math.inf
            disp = float(np.linalg.norm(tip - x0))
            calm = calm + 1 if max(vmax / omega1, tail) < tol * disp else 0
            if calm >= 4:
                converged = True
                break
            last_step = step_now
        elif last_tip is not None:
            last_step = float(np.linalg.norm(tip - last_tip))
        last_tip = tip
        if t >= max_time or time.perf_counter() - t0 > max_wall:
            break
    wall = time.perf_counter() - t0
    return dict(tip_position=rod.position_collection[:, -1].copy(), wall_time=wall, steps=steps,
                converged=converged, simulated_time=t, clamp=clamp, dt=dt, damping=gamma, ramp_time=ramp_time,
                omega1=omega1, n_elements=n_elements, history=np.array(history), setup_time=setup_time)


def tip_error(tip, reference_tip, L):
    """``|tip - ref| / |ref - (L, 0, 0)|``: error relative to the reference tip displacement."""
    ref = np.asarray(reference_tip, float)
    return float(np.linalg.norm(np.asarray(tip) - ref) / np.linalg.norm(ref - np.array([L, 0.0, 0.0])))


def first_time_within(result, reference_tip, L, target):
    """Earliest simulated time after which the recorded tip stays within ``target`` (or None)."""
    h = result["history"]
    errs = np.array([tip_error(row[1:], reference_tip, L) for row in h])
    bad = np.nonzero(errs >= target)[0]
    if len(bad) == 0:
        return float(h[0, 0])
    if bad[-1] == len(h) - 1:
        return None
    return float(h[bad[-1] + 1, 0])


_WARM = False


def warm_up():
    """Compile (or load from numba's cache) every kernel once; returns the seconds it took."""
    global _WARM
    t0 = time.perf_counter()
    solve(0.1, 0.015, 0.004, 6.22e6, 0.45, 0.01, 4, max_time=1e-4, tol=1e-30)
    _WARM = True
    return time.perf_counter() - t0


def time_to_accuracy(problem, reference_tip, target=0.01, n_list=(4, 8, 16, 32, 64, 96, 128, 144, 160, 176, 192, 224, 256),
                     repeats=3, **options):
    """Wall time PyElastica needs to get within ``target`` of ``reference_tip``.

    ``problem``: dict with ``L, width, thickness, E, nu, force`` (+ any :func:`solve`
    option).  For each ``n_elements`` in ``n_list`` a run is made to steady state
    with ``tol = target / 20``; the first whose converged tip error
    (:func:`tip_error`) is below ``target`` wins.  Returns ``dict(n_elements,
    wall_time, steps, simulated_time, dt, error, first_within_time,
    first_within_wall, result, attempts)`` where ``first_within_*`` is the earliest
    moment the tip entered and stayed in the band (an a-posteriori lower bound:
    the run needs the extra time to *know* it has converged), and ``attempts``
    lists ``(n_elements, error, wall_time, steps, converged)`` of every run.
    The winning configuration is run ``repeats`` times in all; ``wall_time`` is the
    median and ``wall_times`` lists them.
    """
    if not _WARM:
        warm_up()
    opts = dict(problem)
    opts.update(options)
    opts.setdefault("tol", target / 20.0)
    attempts = []
    for n in n_list:
        r = solve(n_elements=n, **opts)
        err = tip_error(r["tip_position"], reference_tip, problem["L"])
        attempts.append((n, err, r["wall_time"], r["steps"], r["converged"]))
        if r["converged"] and err < target:
            tw = first_time_within(r, reference_tip, problem["L"], target)
            walls = [r["wall_time"]] + [solve(n_elements=n, **opts)["wall_time"] for _ in range(repeats - 1)]
            return dict(n_elements=n, wall_time=float(np.median(walls)), wall_times=walls, steps=r["steps"], simulated_time=r["simulated_time"],
                        dt=r["dt"], error=err, first_within_time=tw,
                        first_within_wall=None if tw is None else float(np.median(walls)) * tw / r["simulated_time"],
                        result=r, attempts=attempts)
    return dict(n_elements=None, wall_time=None, error=None, result=None, attempts=attempts)


# ---------------------------------------------------------------------------
# the two study cases
# ---------------------------------------------------------------------------

def slender_problem(alpha=1.0):
    """100 mm x 15 mm (z) x 4 mm (y) TPU strip, end force along +y for ``alpha = P L^2/(E Iz)``."""
    s = continuum.slender_strip()
    return dict(L=0.1, width=0.015, thickness=0.004, E=s["E"], nu=s["nu"],
                force=continuum.alpha_force(s, alpha))


def tpu_problem(force=5.0):
    """Stubby TPU joint: 10 mm long, 10 mm x 10 mm, end force along +y."""
    return dict(L=0.010, width=0.010, thickness=0.010, E=continuum.TPU_E, nu=continuum.TPU_NU, force=force)


def references(problem, kappa_shear=1.0):
    """``continuum`` tips for a problem: linear law, PyElastica's law, and no shear/extension."""
    A, Iy, Iz, J = _section(problem["width"], problem["thickness"])
    args = dict(L=problem["L"], A=A, Iy=Iy, Iz=Iz, J=J, E=problem["E"], nu=problem["nu"],
                F=[0.0, problem["force"], 0.0], M=np.zeros(3), kappa_shear=kappa_shear)
    return dict(linear=continuum.cosserat_tip(**args)[0],
                pyelastica=continuum.cosserat_tip(**args, law="pyelastica")[0],
                euler=continuum.cosserat_tip(**{**args, "kappa_shear": 1.0}, shear=False, extension=False)[0])


def _mm(v):
    return "(" + ", ".join(f"{1e3 * x:.5f}" for x in v) + ") mm"


CASES = (
    # name, problem, tuned damping (units of omega1), see NOTES.md for the scan
    ("slender strip, alpha = 1", slender_problem(), 2.0),
    ("TPU joint, 5 N", tpu_problem(), 1.5),
)


def finite_strain_cases():
    """Larger loads: PyElastica (clamp='centre') vs both continuum laws."""
    return (("slender strip, alpha = 5", slender_problem(5.0), 2.0, 48),
            ("TPU joint, 20 N", tpu_problem(20.0), 1.5, 96))


def main():
    t_all = time.perf_counter()
    print(f"numba warm-up (compile or load cache): {warm_up():.1f} s")
    for name, prob, damping in CASES:
        refs = references(prob)
        print(f"\n== {name}: force {prob['force']:.6g} N (damping {damping} omega1, ramp 0.5/omega1)")
        for k, v in refs.items():
            print(f"  reference {k:10s} {_mm(v)}")
        for clamp in ("node", "centre"):
            res = time_to_accuracy(prob, refs["pyelastica"], 0.01, damping=damping, clamp=clamp)
            print(f"  clamp = {clamp!r}")
            for n, err, wall, steps, conv in res["attempts"]:
                print(f"    n={n:4d} error {100 * err:7.3f} %  wall {wall:7.3f} s  steps {steps:8d}  converged {conv}")
            r = res["result"]
            if r is None:
                print("    no run reached 1 %")
                continue
            print(f"    -> within 1 %: n_elements {res['n_elements']}, wall {res['wall_time']:.3f} s "
                  f"(median of {', '.join(f'{w:.3f}' for w in res['wall_times'])}), steps {res['steps']}, "
                  f"simulated {res['simulated_time']:.4g} s (omega1 t = {res['simulated_time'] * r['omega1']:.2f}), "
                  f"dt {res['dt']:.3g} s, set-up {r['setup_time']:.3f} s; in the band from t = {res['first_within_time']:.4g} s "
                  f"(~{res['first_within_wall']:.3f} s wall)")
            print(f"       tip {_mm(r['tip_position'])}; error vs linear-law ref "
                  f"{100 * tip_error(r['tip_position'], refs['linear'], prob['L']):.3f} %, vs no shear/ext "
                  f"{100 * tip_error(r['tip_position'], refs['euler'], prob['L']):.3f} %")
        # PyElastica's own defaults (disc section of equal area, alpha_c = 27/28)
        r = solve(n_elements=64, **prob, damping=damping, clamp="centre", match_stiffness=False, rect_inertia=False,
                  tol=5e-4)
        print(f"  PyElastica default stiffness (disc r = sqrt(A/pi), G = E/(2(1+nu)), alpha_c = 27/28), n=64 centre, "
              f"converged {r['converged']}: "
              f"tip {_mm(r['tip_position'])}, error {100 * tip_error(r['tip_position'], refs['pyelastica'], prob['L']):.2f} %")

    print("\n== finite strain: PyElastica (clamp 'centre', tol 1e-5) vs the two continuum laws")
    for name, prob, damping, n in finite_strain_cases():
        refs = references(prob)
        law_gap = tip_error(refs["pyelastica"], refs["linear"], prob["L"])
        print(f"  {name}: law=pyelastica {_mm(refs['pyelastica'])}, law=linear {_mm(refs['linear'])} "
              f"(law gap {100 * law_gap:.3f} %)")
        tips = []
        for m in (n // 2, n, 2 * n):
            r = solve(n_elements=m, **prob, damping=damping, clamp="centre", tol=1e-5)
            tips.append(r["tip_position"])
            print(f"    n={m:4d} wall {r['wall_time']:6.2f} s steps {r['steps']:7d} converged {r['converged']}  "
                  f"tip {_mm(r['tip_position'])}  error vs law=pyelastica "
                  f"{100 * tip_error(r['tip_position'], refs['pyelastica'], prob['L']):.4f} %, vs law=linear "
                  f"{100 * tip_error(r['tip_position'], refs['linear'], prob['L']):.4f} %")
        order = math.log2(np.linalg.norm(tips[1] - tips[0]) / np.linalg.norm(tips[2] - tips[1]))
        rich = tips[2] + (tips[2] - tips[1]) / (2.0**order - 1.0)
        print(f"    observed order {order:.2f}; Richardson extrapolation: error vs law=pyelastica "
              f"{100 * tip_error(rich, refs['pyelastica'], prob['L']):.4f} %, vs law=linear "
              f"{100 * tip_error(rich, refs['linear'], prob['L']):.4f} %")
    print(f"\ntotal {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
