"""Position control of free fingers: the motor holds the tendons' travel, the one tension is
solved for.

One solve for every caller without contact (the viewer's travel control, the length-held
ellipsoids' checks): :func:`solve_at_travel` runs the one driver
(:func:`softrigid.mechanics.driver.drive`) on ``x = (q_1, ..., q_F, T)``, every finger's
balance ``r_f(q_f, T) = 0`` under the one tension ``T`` (an ideal differential) bordered by
the travel row

    sum_f (l_f(rest) - l_f(q_f)) = d_0 + lam (d - d_0)

(``d`` the motor's travel, ``d_0`` the travel at the start, ``lam`` the driver's load
factor). A finger's residual is affine in ``T`` (the tendon's forces are ``T`` times a
function of ``q``), so each evaluation is the backend's own at ``T = 0`` and ``T = 1``
combined: ``r = r_0 + T (r_1 - r_0)``, likewise the tangent, and the column
``dr_f/dT = r_1 - r_0`` exact (the holes' friction included); the travel row's gradient is
``-dl_f/dq`` (:func:`~.statics.tendon_gradient`). With contact, the contact solver's
travel row (:meth:`softrigid.contact.ContactSolver.step` with ``travel``) is the same row
bordering the contact problem.

:func:`solve_at_tendon_length` is the one-finger case with the tendon's length held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DesignError
from . import driver
from .chain import Chain
from .kinematics import forward
from .statics import (Equilibrium, SolverOptions, Wrench, _min_real_eigenvalue, backend_for, evaluator, residual_scale,
                      tendon_gradient, tendon_length)

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class HeldTravel:
    """Free fingers at a held motor travel: each finger's :class:`~.statics.Equilibrium`
    (all at ``tension``), the motor tension ``tension`` (N), the travel reached ``travel``
    (m, the sum of the tendon travels), ``converged`` and, if not, ``message``; ``slack``:
    the solution needs a negative tension (the loads alone pull the tendons in further:
    the tendons go slack, no tension holds the travel)."""

    equilibria: tuple[Equilibrium, ...]
    tension: float
    travel: float
    converged: bool
    message: str = ""
    slack: bool = False


def rest_length(chain: Chain) -> float:
    """The tendon's length at the rest shape (in the units of :func:`~.statics.tendon_length`)."""
    return float(tendon_length(chain, forward(chain, chain.rest_q)))


def travel_row(chain: Chain, q: ArrayLike, rest: float) -> tuple[float, Array]:
    """A finger's part of the travel row at ``q`` (n,): its tendon travel ``rest - l(q)`` (m;
    ``rest`` its :func:`rest_length`) and that travel's gradient ``-dl/dq`` (n,), geometric
    (the holes' friction changes the tendon's forces, not its length)."""
    q = np.asarray(q, dtype=float)
    return rest - float(tendon_length(chain, forward(chain, q))), -tendon_gradient(chain, q)


def solve_at_travel(chains: Sequence[Chain], travel: float, gravity: ArrayLike = (0.0, 0.0, 0.0),
                    loads: Optional[Sequence[Sequence[Wrench]]] = None,
                    joint_values: Optional[Sequence[Optional[ArrayLike]]] = None,
                    q0: Optional[Sequence[ArrayLike]] = None, tension0: float = 0.0,
                    options: SolverOptions = SolverOptions()) -> HeldTravel:
    """The fingers ``chains`` with the motor holding the sum of their tendon travels at
    ``travel`` (m) under one tension (see the module docstring).

    Args:
        chains: the fingers (one for a single tendon).
        travel: m, the motor's travel: the sum over the fingers of the rest length minus the length.
        gravity: (3,) m/s^2, palm frame (at its full value from the start, as ``loads``).
        loads: per finger, its wrenches (unbatched); default none.
        joint_values: per finger, the joints' moduli or spring rates (``None``: its own).
        q0: per finger, the start (a nearby equilibrium is a good one); default the rest shape.
        tension0: N, the tension at the start.
        options: the driver's settings; ``backend`` picks each finger's evaluation.
    """
    chains = list(chains)
    if not chains:
        raise DesignError("chains", "position control needs at least one finger")
    travel = float(travel)
    if not np.isfinite(travel):
        raise DesignError("travel", f"must be finite, got {travel!r} m")
    count = len(chains)
    loads = [list(x) for x in (loads if loads is not None else [()] * count)]
    values = list(joint_values if joint_values is not None else [None] * count)
    starts = [c.rest_q if q0 is None or q0[f] is None else q0[f] for f, c in enumerate(chains)]
    if len(loads) != count or len(values) != count or len(starts) != count:
        raise DesignError("chains", f"loads, joint values and starts need one entry per finger ({count})")
    gravity = np.asarray(gravity, dtype=float)
    if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
        raise DesignError("gravity", f"must be finite with shape (3,), got {gravity.shape}")
    sizes = [c.dof for c in chains]
    edges = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    n = int(edges[-1])
    rests = np.array([rest_length(c) for c in chains])
    kscales, evaluators = [], []
    for chain, finger_loads, v in zip(chains, loads, values):
        kscale = chain.stiffness_scale(None if v is None else np.asarray(v, dtype=float))[None]
        flat = [Wrench(w.frame, np.asarray(w.force, dtype=float)[None], np.asarray(w.moment, dtype=float)[None],
                       w.point, w.follower) for w in finger_loads]
        backend = backend_for(options.backend, 1, chain.n_element_dof)
        g = gravity[None]
        evaluators.append(tuple(evaluator(chain, backend, np.array([t]), g, flat, kscale) for t in (0.0, 1.0)))
        kscales.append(kscale[0])
    x = np.concatenate([np.asarray(q, dtype=float) for q in starts] + [[float(tension0)]])
    if x.shape != (n + 1,) or not np.all(np.isfinite(x)):
        raise DesignError("q0", "must be finite, one (n,) start per finger")
    lengths = [float(tendon_length(c, forward(c, x[edges[f]:edges[f + 1]]))) for f, c in enumerate(chains)]
    travel_from = float(np.sum(rests - lengths))
    target_length = float(np.sum(rests)) - travel
    scale = np.concatenate([residual_scale(c, k) for c, k in zip(chains, kscales)]
                           + [[1e-10 / (1e-12 * max(abs(target_length), 1e-3))]])
    work = [(np.zeros(s), np.zeros((s, s)), np.zeros(s), np.zeros((s, s))) for s in sizes]

    def evaluate(data, k, x, lam, r, a):
        t = x[n]
        a[:] = 0.0
        r[n] = -(travel_from + lam * (travel - travel_from))
        for f, chain in enumerate(chains):
            s = slice(edges[f], edges[f + 1])
            q = x[s]
            r0, a0, r1, a1 = work[f]
            (e0, d0), (e1, d1) = evaluators[f]
            e0(d0, 0, q, 1.0, r0, a0)
            e1(d1, 0, q, 1.0, r1, a1)
            unit = r1 - r0
            r[s] = r0 + t * unit
            a[s, s] = a0 + t * (a1 - a0)
            a[s, n] = unit
            moved, a[n, s] = travel_row(chain, q, rests[f])
            r[n] += moved

    xs = x[None].copy()
    settings = options.settings
    lam, its, steps, status, cause, r, a = driver.drive_batch(driver.drive, evaluate, driver.lapack_solve, None, xs,
                                                              scale[None], settings, 0)
    x, r, a = xs[0], r[0], a[0]
    tension = float(x[n])
    rs = float(np.abs(r * scale).max())
    solved = bool(status[0] == driver.STATUS_CONVERGED) and rs <= options.tolerance and bool(np.all(np.isfinite(x)))
    slack = solved and tension < 0.0
    converged = solved and not slack
    message = ""
    if slack:
        message = "the tendons would go slack (negative tension): the loads alone pull them in further"
    elif not converged:
        message = driver.status_message(status, cause, lam, settings, f"travel {1e3 * travel:.6g} mm")
    reached = float(np.sum(rests - [tendon_length(c, forward(c, x[edges[f]:edges[f + 1]]))
                                    for f, c in enumerate(chains)]))
    eqs = []
    for f, chain in enumerate(chains):
        s = slice(edges[f], edges[f + 1])
        kt = -a[s, s]
        eig = _min_real_eigenvalue(kt)
        eqs.append(Equilibrium(chain, x[s].copy(), np.asarray(converged), np.asarray(its[0]), np.asarray(steps[0]),
                               np.asarray(np.abs(r[s]).max()), np.asarray(rs), np.asarray(eig), np.asarray(eig > 0),
                               np.asarray(tension), message, kt, chain.stiffness * kscales[f][:, None]))
    return HeldTravel(tuple(eqs), tension, reached, converged, message, slack)


def solve_at_tendon_length(chain: Chain, length: float, gravity: ArrayLike = (0.0, 0.0, 0.0),
                           loads: Sequence[Wrench] = (), q0: Optional[ArrayLike] = None, tension0: float = 0.0,
                           options: SolverOptions = SolverOptions()) -> Equilibrium:
    """Equilibrium of one finger with the motor holding its tendon's length (position
    control): :func:`solve_at_travel` of the one finger at the travel ``rest length - length``.

    ``length`` is in the units of :func:`~.statics.tendon_length` (the straight runs plus
    pulley terms); start from ``q0`` and ``tension0`` (a nearby tension-held equilibrium is
    a good start). The result's ``tension`` is the tension the motor must hold; a negative
    one means the tendon would go slack, and is reported as not converged.
    """
    held = solve_at_travel([chain], rest_length(chain) - float(length), gravity, [loads], None,
                           None if q0 is None else [q0], tension0, options)
    return held.equilibria[0]


__all__ = ["HeldTravel", "rest_length", "travel_row", "solve_at_travel", "solve_at_tendon_length"]
