"""Independent reference solutions for a clamped rod (no softrigid imports).

A straight rod along +x is clamped at X = 0 and loaded at its free end X = L by a
dead force ``F`` and a dead moment ``M`` (both fixed in the space frame).

Public API
----------
``elastica_tip(alpha)``
    Planar inextensible, unshearable elastica (Euler-Bernoulli) under a dead end
    force perpendicular to the undeformed rod, ``alpha = P L^2 / (E I)``.  Exact
    solution in incomplete elliptic integrals; returns ``(x/L, y/L)``.
``elastica_tip_angle(alpha)``
    Tip rotation (rad) of the same problem.
``elastica_table(alphas=ELASTICA_ALPHAS)``
    ``{alpha: (x/L, y/L, tip_angle)}``.
``cosserat_solve(L, A, Iy, Iz, J, E, nu, F, M, shear=True, extension=True, kappa_shear=1.0, law="linear")``
    Full 3-D static Cosserat rod (shooting with DOP853 at rtol 1e-12 on the three
    unknown base moments); returns a :class:`CosseratSolution` (tip position,
    tip rotation, base moment, residual, and a dense ``state(s)``).
``cosserat_tip(...)``
    Same arguments; returns ``(position (3,), rotation (3, 3))``.
``cosserat_tip_bvp(...)``
    The same problem solved a second, independent way (scipy ``solve_bvp`` with a
    quaternion attitude); used to cross-check ``cosserat_tip`` in 3-D.
``square_torsion_constant(a)`` / ``rectangle_torsion_constant(b, h)``
    Saint-Venant torsion constant from the exact series.
``timoshenko_tip(L, A, I, E, nu, P, kappa_shear=1.0)``
    Linear Timoshenko tip deflection ``P L^3/(3 E I) + P L/(kappa G A)``.
``tpu_joint()`` / ``tpu_joint_table()``
    The "stubby TPU joint" parameters and its load-case table (part (c)).
``slender_strip()``
    The slender 100 mm x 15 mm x 4 mm strip used for the elastica alpha = 1 case.
``self_check()``
    Runs every verification listed in the NOTES and returns the measured errors.

Constitutive laws (``law=``)
----------------------------
``"linear"`` (the softrigid model): body wrench ``[m; n] = Sigma (xi - xi*)``,
``Sigma = diag(G J, E Iy, E Iz, E A, kappa G A, kappa G A)``, ``xi = [k; p]``,
rest ``p* = e1``, ``k* = 0``, with ``k`` and ``p`` per unit *reference* length.

``"pyelastica"``: the law PyElastica 1.0.0 integrates, written in the same
strains: ``n = S (p - e1) / |p|`` and ``m = B k / |p|^3`` with
``S = diag(E A, kappa G A, kappa G A)`` and ``B = diag(G J, E Iy, E Iz)`` (the
rest-state matrices; PyElastica divides by the dilatation ``e = |p|`` once for
forces and by ``e^3`` for couples, see ``pyelastica_cantilever.py``).  Needs
shear and extension on.  Used to compare with PyElastica at finite strain.

Frames: body axis 1 is the rod tangent (x), 2 is y, 3 is z.  ``Iy`` is the second
moment about y (resists bending in the x-z plane), ``Iz`` about z (bending in x-y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import integrate, optimize, special

ELASTICA_ALPHAS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)

# Bisshopp & Drucker (1945), Quart. Appl. Math. 3, table: (x/L, y/L) of the tip.
BISSHOPP_DRUCKER = {1.0: (0.94357, 0.30172), 2.0: (0.83936, 0.49346)}


# ---------------------------------------------------------------------------
# (a) planar elastica, exact in elliptic integrals
# ---------------------------------------------------------------------------

def _elastica_modulus(alpha: float) -> tuple[float, float]:
    """Return ``(k, phi1)`` with ``K(k) - F(phi1, k) = sqrt(alpha)``, ``sin phi1 = 1/(k sqrt 2)``.

    Derivation: ``E I theta' = P (x_L - x)`` gives ``E I theta'^2 / 2 = P (sin theta0 - sin theta)``;
    the substitution ``1 + sin theta = 2 k^2 sin^2 phi`` (``2 k^2 = 1 + sin theta0``)
    turns ``ds`` into ``dphi / (lambda sqrt(1 - k^2 sin^2 phi))``, ``lambda^2 = P / E I``.
    """
    if not alpha > 0.0:
        raise ValueError(f"alpha must be > 0, got {alpha!r}")
    target = math.sqrt(alpha)

    def residual(k: float) -> float:
        m = k * k
        phi1 = math.asin(min(1.0, 1.0 / (k * math.sqrt(2.0))))
        return special.ellipk(m) - special.ellipkinc(phi1, m) - target

    # k ranges over (1/sqrt 2, 1): theta0 from 0 to pi/2.  residual -> -target at the
    # lower end and -> +inf as k -> 1.
    lo, hi = 1.0 / math.sqrt(2.0) * (1.0 + 1e-15), 1.0 - 1e-16
    k = optimize.brentq(residual, lo, hi, xtol=1e-16, rtol=4 * np.finfo(float).eps, maxiter=500)
    phi1 = math.asin(1.0 / (k * math.sqrt(2.0)))
    return k, phi1


def elastica_tip(alpha: float) -> tuple[float, float]:
    """Tip ``(x/L, y/L)`` of the inextensible, unshearable cantilever elastica.

    Dead end force ``P`` perpendicular to the undeformed rod, ``alpha = P L^2/(E I)``.
    ``x/L = 2 k cos(phi1) / sqrt(alpha)``,
    ``y/L = 1 - 2 (E(k) - E(phi1, k)) / sqrt(alpha)``.
    Accurate to ~1e-15 (limited by the root of the modulus equation).
    """
    k, phi1 = _elastica_modulus(alpha)
    m = k * k
    sa = math.sqrt(alpha)
    x = 2.0 * k * math.cos(phi1) / sa
    y = 1.0 - 2.0 * (special.ellipe(m) - special.ellipeinc(phi1, m)) / sa
    return x, y


def elastica_tip_angle(alpha: float) -> float:
    """Tip rotation ``theta0 = asin(2 k^2 - 1)`` (rad) of the cantilever elastica."""
    k, _ = _elastica_modulus(alpha)
    return math.asin(2.0 * k * k - 1.0)


def elastica_table(alphas=ELASTICA_ALPHAS) -> dict[float, tuple[float, float, float]]:
    """``{alpha: (x/L, y/L, tip angle in rad)}`` for the given load parameters."""
    return {float(a): (*elastica_tip(a), elastica_tip_angle(a)) for a in alphas}


def elastica_tip_shooting(alpha: float, rtol: float = 1e-13) -> tuple[float, float]:
    """The same elastica by shooting on ``theta'(0)`` (an independent check of :func:`elastica_tip`).

    ``theta'' = -alpha cos(theta)`` on s in [0, 1], ``theta(0) = 0``, ``theta'(1) = 0``.
    """
    def rhs(s, y):
        th, dth, x, yy = y
        return [dth, -alpha * math.cos(th), math.cos(th), math.sin(th)]

    def end(c):
        sol = integrate.solve_ivp(rhs, (0.0, 1.0), [0.0, c, 0.0, 0.0], method="DOP853",
                                  rtol=rtol, atol=1e-15)
        return sol.y[:, -1]

    # theta'(0) is the base curvature = alpha * x_tip / L, in (0, alpha].
    c = optimize.brentq(lambda c: end(c)[1], 1e-12, alpha, xtol=1e-15, rtol=1e-15)
    y = end(c)
    return float(y[2]), float(y[3])


# ---------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------

def rectangle_torsion_constant(b: float, h: float, terms: int = 60) -> float:
    """Saint-Venant torsion constant of a solid ``b x h`` rectangle (exact series).

    With ``a >= c`` the longer and shorter sides,
    ``J = a c^3 / 3 * (1 - 192 c / (pi^5 a) * sum_{n = 1, 3, 5, ...} tanh(n pi a / (2 c)) / n^5)``.
    """
    a, c = max(b, h), min(b, h)
    total = 0.0
    for i in range(terms):
        n = 2 * i + 1
        total += math.tanh(n * math.pi * a / (2.0 * c)) / n**5
    return a * c**3 / 3.0 * (1.0 - 192.0 * c / (math.pi**5 * a) * total)


def square_torsion_constant(a: float) -> float:
    """``J = beta a^4`` with ``beta = 0.1405770...`` (exact series) for a square of side ``a``."""
    return rectangle_torsion_constant(a, a)


def rectangle_section(width_z: float, thickness_y: float) -> dict:
    """Area and moments of a solid rectangle: ``width_z`` along body z, ``thickness_y`` along y."""
    w, t = width_z, thickness_y
    return dict(A=w * t, Iy=t * w**3 / 12.0, Iz=w * t**3 / 12.0, J=rectangle_torsion_constant(w, t))


# ---------------------------------------------------------------------------
# (b) 3-D static Cosserat rod
# ---------------------------------------------------------------------------

def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass
class CosseratSolution:
    """Result of :func:`cosserat_solve` (SI units)."""

    position: np.ndarray        # tip position r(L), (3,)
    rotation: np.ndarray        # tip rotation R(L) (columns: body axes in the space frame), (3, 3)
    base_moment: np.ndarray     # internal moment m_s(0) = reaction moment at the clamp, space frame
    residual: float             # |m_s(L) - M| L / B_ref after the shooting (dimensionless)
    orthogonality: float        # |R^T R - I| at the tip (integration drift)
    state: Callable[[float], dict]  # s in [0, L] -> dict(r, R, m, k, p)


class _Rod:
    """Dimensionless right-hand side: lengths by L, moments by B_ref / L, forces by B_ref / L^2."""

    def __init__(self, L, A, Iy, Iz, J, E, nu, F, M, shear, extension, kappa_shear, law):
        if law not in ("linear", "pyelastica"):
            raise ValueError(f"law must be 'linear' or 'pyelastica', got {law!r}")
        if law == "pyelastica" and not (shear and extension):
            raise ValueError("law='pyelastica' needs shear=True and extension=True")
        G = E / (2.0 * (1.0 + nu))
        self.L = float(L)
        self.bref = E * Iz
        self.law = law
        self.B = np.array([G * J, E * Iy, E * Iz]) / self.bref
        self.S = np.array([E * A, kappa_shear * G * A, kappa_shear * G * A]) * self.L**2 / self.bref
        self.F = np.asarray(F, float) * self.L**2 / self.bref
        self.M = np.asarray(M, float) * self.L / self.bref
        self.shear, self.extension = shear, extension

    def strains(self, R, m):
        """Body curvature k (per reference length) and linear strain p from the space-frame wrench."""
        nb = R.T @ self.F
        mb = R.T @ m
        if self.law == "linear":
            p = np.array([1.0, 0.0, 0.0])
            if self.extension:
                p[0] += nb[0] / self.S[0]
            if self.shear:
                p[1:] = nb[1:] / self.S[1:]
            k = mb / self.B
        else:
            # n = S (p - e1) / |p|  ->  p = e1 + t q, q = S^-1 n, t = |p| solves
            # t^2 (1 - |q|^2) - 2 q1 t - 1 = 0.
            q = nb / self.S
            qq = q @ q
            if qq >= 1.0:
                raise FloatingPointError("load too large for the pyelastica law (|S^-1 n| >= 1)")
            t = (q[0] + math.sqrt(q[0] ** 2 + 1.0 - qq)) / (1.0 - qq)
            p = np.array([1.0, 0.0, 0.0]) + t * q
            k = t**3 * mb / self.B
        return k, p

    def rhs(self, s, y):
        R = y[3:12].reshape(3, 3)
        m = y[12:15]
        k, p = self.strains(R, m)
        rp = R @ p
        dR = R @ _skew(k)
        return np.concatenate([rp, dR.ravel(), -np.cross(rp, self.F)])


def _shoot(rod: _Rod, m0, rtol=1e-12, dense=False):
    y0 = np.concatenate([np.zeros(3), np.eye(3).ravel(), m0])
    return integrate.solve_ivp(rod.rhs, (0.0, 1.0), y0, method="DOP853", rtol=rtol, atol=1e-14,
                               dense_output=dense)


def cosserat_solve(L, A, Iy, Iz, J, E, nu, F, M, shear=True, extension=True, kappa_shear=1.0,
                   law="linear", rtol=1e-12, steps=None) -> CosseratSolution:
    """Solve the static clamped-free Cosserat rod by shooting on the base moment.

    Equations (space frame, no distributed load): ``n_s' = 0`` so ``n_s = F``;
    ``m_s' = -(R p) x F``; ``r' = R p``; ``R' = R skew(k)``; strains from the
    constitutive law of ``law``.  Unknown ``m_s(0)``; residual ``m_s(L) - M``,
    solved by MINPACK ``hybr`` to ~1e-14.  Large loads are reached by load
    continuation (``steps`` increments, chosen automatically if ``None``).
    ``kappa_shear`` multiplies ``G A`` in the shear stiffness; ``shear=False`` sets
    ``p2 = p3 = 0`` (kappa -> inf), ``extension=False`` sets ``p1 = 1``.
    """
    rod = _Rod(L, A, Iy, Iz, J, E, nu, F, M, shear, extension, kappa_shear, law)
    Ffull, Mfull = rod.F.copy(), rod.M.copy()
    load = max(np.linalg.norm(Ffull), np.linalg.norm(Mfull))
    if steps is None:
        steps = max(1, int(math.ceil(load / 2.0)))
    history = []  # converged base moments of the previous load steps
    for i in range(1, steps + 1):
        lam = i / steps
        rod.F, rod.M = lam * Ffull, lam * Mfull
        if not history:  # linear guess: undeformed lever arm
            m0 = rod.M + np.cross([1.0, 0.0, 0.0], rod.F)
        elif len(history) == 1:
            m0 = history[-1] * (i / (i - 1))
        else:  # linear extrapolation in the load factor
            m0 = 2.0 * history[-1] - history[-2]

        def res(m):
            y = _shoot(rod, m, rtol).y[:, -1]
            return y[12:15] - rod.M

        sol = optimize.root(res, m0, method="hybr", options=dict(xtol=1e-14, maxfev=400))
        if not np.all(np.isfinite(sol.x)) or np.linalg.norm(res(sol.x)) > 1e-9 * max(1.0, load):
            raise RuntimeError(f"shooting failed at load step {i}/{steps}: {sol.message}")
        history.append(sol.x)
    m0 = history[-1]
    # final, dense solve
    ivp = _shoot(rod, m0, rtol, dense=True)
    yL = ivp.y[:, -1]
    RL = yL[3:12].reshape(3, 3)
    resid = float(np.linalg.norm(yL[12:15] - rod.M))
    Ls, bref = rod.L, rod.bref

    def state(s):
        y = ivp.sol(np.clip(s / Ls, 0.0, 1.0))
        R = y[3:12].reshape(3, 3)
        k, p = rod.strains(R, y[12:15])
        return dict(r=y[:3] * Ls, R=R, m=y[12:15] * bref / Ls, k=k / Ls, p=p)

    return CosseratSolution(position=yL[:3] * Ls, rotation=RL, base_moment=m0 * bref / Ls,
                            residual=resid, orthogonality=float(np.linalg.norm(RL.T @ RL - np.eye(3))),
                            state=state)


def cosserat_tip(L, A, Iy, Iz, J, E, nu, F, M, shear=True, extension=True, kappa_shear=1.0,
                 law="linear"):
    """Tip ``(position (3,), rotation (3, 3))`` of the clamped Cosserat rod; see :func:`cosserat_solve`."""
    s = cosserat_solve(L, A, Iy, Iz, J, E, nu, F, M, shear, extension, kappa_shear, law)
    return s.position, s.rotation


# --- an independent second solver: solve_bvp with a unit quaternion --------

def _quat_to_R(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def cosserat_tip_bvp(L, A, Iy, Iz, J, E, nu, F, M, shear=True, extension=True, kappa_shear=1.0,
                     law="linear", tol=1e-10, nodes=41):
    """Tip ``(position, rotation)`` from ``scipy.integrate.solve_bvp`` (quaternion attitude).

    State ``[r (3), q (4), m_s (3)]``; ``q' = q (x) [0, k] / 2``; boundary
    ``r(0) = 0``, ``q(0) = 1``, ``m_s(L) = M``.  Independent of the shooting code
    except for the constitutive-law helper.  Accuracy is set by ``tol`` (~1e-10).
    """
    rod = _Rod(L, A, Iy, Iz, J, E, nu, F, M, shear, extension, kappa_shear, law)

    def f(s, Y):
        out = np.empty_like(Y)
        for j in range(Y.shape[1]):
            r, q, m = Y[:3, j], Y[3:7, j], Y[7:10, j]
            R = _quat_to_R(q)
            k, p = rod.strains(R, m)
            w, x, y, z = q
            # q' = 1/2 q (x) (0, k)
            dq = 0.5 * np.array([
                -x * k[0] - y * k[1] - z * k[2],
                w * k[0] + y * k[2] - z * k[1],
                w * k[1] + z * k[0] - x * k[2],
                w * k[2] + x * k[1] - y * k[0],
            ])
            rp = R @ p
            out[:3, j] = rp
            out[3:7, j] = dq
            out[7:10, j] = -np.cross(rp, rod.F)
        return out

    def bc(ya, yb):
        return np.concatenate([ya[:3], ya[3:7] - [1.0, 0.0, 0.0, 0.0], yb[7:10] - rod.M])

    s = np.linspace(0.0, 1.0, nodes)
    Y = np.zeros((10, nodes))
    Y[0] = s
    Y[3] = 1.0
    Y[7:10] = (rod.M + np.cross([1.0, 0.0, 0.0], rod.F))[:, None] * (1.0 - s)[None, :] + rod.M[:, None] * s
    sol = integrate.solve_bvp(f, bc, s, Y, tol=tol, max_nodes=200000, bc_tol=1e-13)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed: {sol.message}")
    yL = sol.y[:, -1]
    return yL[:3] * rod.L, _quat_to_R(yL[3:7])


# ---------------------------------------------------------------------------
# closed forms used as checks
# ---------------------------------------------------------------------------

def timoshenko_tip(L, A, I, E, nu, P, kappa_shear=1.0) -> float:
    """Linear Timoshenko cantilever tip deflection ``P L^3/(3 E I) + P L/(kappa G A)``."""
    G = E / (2.0 * (1.0 + nu))
    return P * L**3 / (3.0 * E * I) + P * L / (kappa_shear * G * A)


def arc_tip(L, E, Iz, Mz) -> np.ndarray:
    """Exact tip of a rod bent by a pure end moment ``Mz``: ``(sin kL / k, (1 - cos kL) / k, 0)``."""
    k = Mz / (E * Iz)
    return np.array([math.sin(k * L) / k, (1.0 - math.cos(k * L)) / k, 0.0])


# ---------------------------------------------------------------------------
# (c) the cases
# ---------------------------------------------------------------------------

TPU_E, TPU_NU, TPU_RHO = 6.22e6, 0.45, 1200.0


def tpu_joint() -> dict:
    """Stubby TPU joint: L = 10 mm, 10 mm x 10 mm square, E = 6.22 MPa, nu = 0.45."""
    a = 0.010
    return dict(L=0.010, A=a * a, Iy=a**4 / 12.0, Iz=a**4 / 12.0, J=square_torsion_constant(a),
                E=TPU_E, nu=TPU_NU)


def slender_strip() -> dict:
    """Slender strip: L = 100 mm, 15 mm wide (z) x 4 mm thick (y), E = 6.22 MPa, nu = 0.45.

    Bending in the x-y plane (force along +y) uses ``Iz = 0.015 * 0.004^3 / 12 = 8e-11 m^4``.
    """
    return dict(L=0.100, **rectangle_section(0.015, 0.004), E=TPU_E, nu=TPU_NU)


def alpha_force(problem: dict, alpha: float) -> float:
    """End force P with ``P L^2 / (E Iz) = alpha``."""
    return alpha * problem["E"] * problem["Iz"] / problem["L"] ** 2


TPU_FORCES = (1.0, 5.0, 10.0, 20.0)
TPU_MOMENTS = (0.05, 0.2)


def tpu_joint_table(kappa_shear=1.0) -> list[dict]:
    """Tip of the TPU joint for end forces ``P e_y`` and end moments ``Mz e_z``.

    Each row: ``load`` (str), ``full`` (tip with shear + extension, linear law),
    ``euler`` (shear and extension off), ``pyelastica`` (PyElastica's law),
    ``full_angle``/``euler_angle`` (tip rotation about z, rad), ``linear`` (small-
    strain Timoshenko / Euler-Bernoulli prediction of the y deflection).
    """
    p = tpu_joint()
    rows = []
    for P in TPU_FORCES:
        F, M = np.array([0.0, P, 0.0]), np.zeros(3)
        rows.append(_row(p, f"F_y = {P:g} N", F, M, kappa_shear,
                         timoshenko_tip(p["L"], p["A"], p["Iz"], p["E"], p["nu"], P, kappa_shear),
                         P * p["L"] ** 3 / (3.0 * p["E"] * p["Iz"])))
    for Mz in TPU_MOMENTS:
        F, M = np.zeros(3), np.array([0.0, 0.0, Mz])
        lin = Mz * p["L"] ** 2 / (2.0 * p["E"] * p["Iz"])
        rows.append(_row(p, f"M_z = {Mz:g} N m", F, M, kappa_shear, lin, lin))
    return rows


def _angle_z(R):
    return math.atan2(R[1, 0], R[0, 0])


def _row(p, name, F, M, kappa_shear, timo, eb):
    full = cosserat_solve(**p, F=F, M=M, kappa_shear=kappa_shear)
    euler = cosserat_solve(**p, F=F, M=M, shear=False, extension=False)
    pe = cosserat_solve(**p, F=F, M=M, kappa_shear=kappa_shear, law="pyelastica")
    return dict(load=name, full=full.position, euler=euler.position, pyelastica=pe.position,
                full_angle=_angle_z(full.rotation), euler_angle=_angle_z(euler.rotation),
                pyelastica_angle=_angle_z(pe.rotation), timoshenko=timo, euler_bernoulli=eb)


# ---------------------------------------------------------------------------
# verification
# ---------------------------------------------------------------------------

def self_check(verbose=True) -> dict:
    """Run the verifications; returns ``{name: max error}`` (relative unless stated)."""
    out = {}
    # (a) elastica: elliptic vs Bisshopp & Drucker (5 digits) and vs shooting
    bd = max(max(abs(a - b) for a, b in zip(elastica_tip(al), ref)) for al, ref in BISSHOPP_DRUCKER.items())
    out["elastica_vs_bisshopp_drucker_abs"] = bd
    sh = max(max(abs(a - b) for a, b in zip(elastica_tip(al), elastica_tip_shooting(al))) for al in ELASTICA_ALPHAS)
    out["elastica_elliptic_vs_shooting_abs"] = sh

    p = tpu_joint()
    # (b-i) pure end moment with shear + extension on: exact arc
    err = 0.0
    for Mz in (0.05, 0.2, 1.0):
        pos, R = cosserat_tip(**p, F=np.zeros(3), M=[0.0, 0.0, Mz])
        ex = arc_tip(p["L"], p["E"], p["Iz"], Mz)
        kL = Mz * p["L"] / (p["E"] * p["Iz"])
        err = max(err, np.linalg.norm(pos - ex) / np.linalg.norm(ex), abs(_angle_z(R) - kL) / kL)
    out["arc_rel"] = err

    # (b-ii) small loads: Timoshenko + axial. Relative difference -> 0 linearly with the load.
    P = 1e-4
    pos, _ = cosserat_tip(**p, F=[0.0, P, 0.0], M=np.zeros(3))
    timo = timoshenko_tip(p["L"], p["A"], p["Iz"], p["E"], p["nu"], P)
    out["timoshenko_rel_at_1e-4N"] = abs(pos[1] - timo) / timo
    pos, _ = cosserat_tip(**p, F=[P, 0.0, 0.0], M=np.zeros(3))
    out["axial_rel_at_1e-4N"] = abs(pos[0] - p["L"] - P * p["L"] / (p["E"] * p["A"])) / (P * p["L"] / (p["E"] * p["A"]))
    pos, _ = cosserat_tip(**p, F=[5.0, 0.0, 0.0], M=np.zeros(3))  # exact for any axial load
    out["axial_rel_at_5N"] = abs(pos[0] - p["L"] - 5.0 * p["L"] / (p["E"] * p["A"])) / (5.0 * p["L"] / (p["E"] * p["A"]))

    # (b-iii) shear + extension off == elastica
    s = slender_strip()
    err = 0.0
    for al in ELASTICA_ALPHAS:
        Pm = alpha_force(s, al)
        pos, _ = cosserat_tip(**s, F=[0.0, Pm, 0.0], M=np.zeros(3), shear=False, extension=False)
        ex = np.array(elastica_tip(al)) * s["L"]
        err = max(err, np.max(np.abs(pos[:2] - ex)) / s["L"])
    out["cosserat_vs_elastica_abs_over_L"] = err

    # 3-D: shooting vs solve_bvp for a general load (all six strains active)
    F3, M3 = np.array([3.0, -8.0, 6.0]), np.array([0.05, -0.08, 0.12])
    for law in ("linear", "pyelastica"):
        a_pos, a_R = cosserat_tip(**p, F=F3, M=M3, law=law)
        b_pos, b_R = cosserat_tip_bvp(**p, F=F3, M=M3, law=law)
        out[f"shooting_vs_bvp_3d_{law}_rel"] = max(np.linalg.norm(a_pos - b_pos) / np.linalg.norm(a_pos),
                                                  np.linalg.norm(a_R - b_R))
    # shooting at rtol 1e-12 vs 1e-13 (integration error)
    sol12 = cosserat_solve(**p, F=F3, M=M3, rtol=1e-12)
    sol13 = cosserat_solve(**p, F=F3, M=M3, rtol=1e-13)
    out["rtol_1e-12_vs_1e-13_rel"] = float(np.linalg.norm(sol12.position - sol13.position) / np.linalg.norm(sol13.position))
    # global equilibrium: base reaction moment = M + r_L x F
    out["base_moment_balance_rel"] = float(np.linalg.norm(sol13.base_moment - (M3 + np.cross(sol13.position, F3)))
                                           / np.linalg.norm(sol13.base_moment))
    if verbose:
        for k, v in out.items():
            print(f"  {k:40s} {v:.3e}")
    return out


def _fmt(v):
    return "(" + ", ".join(f"{1e3 * x:9.5f}" for x in v) + ")"


def main():
    print("(a) planar elastica, tip (x/L, y/L, theta_tip [rad]) from elliptic integrals")
    for al, (x, y, th) in elastica_table().items():
        print(f"  alpha = {al:5.1f}: x/L = {x:.12f}  y/L = {y:.12f}  theta = {th:.12f}")
    print("  Bisshopp & Drucker: alpha=1 (0.94357, 0.30172), alpha=2 (0.83936, 0.49346)")
    print("\n(b) verification")
    self_check()
    p = tpu_joint()
    print(f"\n(c) stubby TPU joint: L = 10 mm, 10x10 mm, E = {p['E']:.3g} Pa, nu = {p['nu']}, "
          f"J = {p['J']:.6e} m^4 (beta = {p['J'] / 0.01 ** 4:.7f}), kappa_shear = 1")
    print("  tip positions in mm (x, y, z); angle = tip rotation about z in rad")
    for r in tpu_joint_table():
        print(f"  {r['load']:15s} shear+ext {_fmt(r['full'])} angle {r['full_angle']:.6f}")
        print(f"  {'':15s} inext/unsh {_fmt(r['euler'])} angle {r['euler_angle']:.6f}")
        print(f"  {'':15s} pyel. law  {_fmt(r['pyelastica'])} angle {r['pyelastica_angle']:.6f}")
        print(f"  {'':15s} y(shear+ext) / y(inext, unsheared) - 1 = {100 * (r['full'][1] / r['euler'][1] - 1):+.2f} %, "
              f"y(pyelastica law) / y(linear law) - 1 = {100 * (r['pyelastica'][1] / r['full'][1] - 1):+.3f} %")
        print(f"  {'':15s} linear y: Timoshenko {1e3 * r['timoshenko']:.5f} mm, Euler-Bernoulli "
              f"{1e3 * r['euler_bernoulli']:.5f} mm")


if __name__ == "__main__":
    main()
