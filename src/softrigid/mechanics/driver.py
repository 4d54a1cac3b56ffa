"""The one equilibrium driver: load stepping, Newton with line search, the failure codes.

Written once, in the subset of Python that numba compiles, and run two ways:

* compiled (``numba.njit``) with a compiled evaluator, by the ``"compiled"`` backend;
* interpreted (the plain Python functions below: importing this module imports no
  numba) with any Python evaluator: the
  ``"numpy"`` reference backend, and problems assembled in Python on top of the
  finger forces (contact, position control).

A problem is a flat batch of members. The driver asks an *evaluator*
``evaluate(data, member, x, lam, r, a) -> None`` for the residual ``r`` (n,) and its
Jacobian ``a = dr/dx`` (n, n) of one member at unknowns ``x`` (n,) and load factor
``lam`` in [0, 1], and solves ``r = 0`` at ``lam = 1``, following the load from the
start point when the full load fails. ``linsolve(a, b, work, out) -> bool`` solves
``a out = b`` and says whether ``a`` was invertible; ``work`` is (n, n + 1).

Every member ends with one status (``STATUS_*``); :func:`status_message` turns it into
the words every backend reports.

Convergence is ``max_i |r_i scale_i| <= tolerance``; ``scale`` (n,) turns each
residual entry into a deformation (see :class:`softrigid.mechanics.statics.SolverOptions`).
The work is bounded: at most ``max_load_steps`` load steps of at most
``max_iterations`` Newton iterations, each with at most ``line_steps`` halvings, and
at most ``max_evaluations`` evaluations in all.
"""

from __future__ import annotations

import numpy as np


STATUS_CONVERGED = 0
STATUS_STEP_UNDERFLOW = 1
STATUS_MAX_LOAD_STEPS = 2
STATUS_MAX_EVALUATIONS = 3
STATUS_NOT_FINITE = 4

# what went wrong in the last failed load step
CAUSE_NONE = 0
CAUSE_SINGULAR = 1
CAUSE_NOT_FINITE = 2
CAUSE_ITERATIONS = 3


def scaled_norm(r, scale):
    """``max |r_i scale_i|``, NaN-safe: a NaN anywhere gives NaN (a residual the evaluator
    could not compute is never small)."""
    out = 0.0
    for i in range(r.shape[0]):
        v = abs(r[i] * scale[i])
        if v != v:
            return v
        if v > out:
            out = v
    return out


def gauss_solve(a, b, work, out):
    """Solve ``a out = b`` by Gaussian elimination with partial pivoting.

    Small dense systems (LAPACK's per-call overhead dominates at these sizes inside a
    parallel loop). ``work`` (n, n + 1). Returns False if ``a`` is singular or not finite.
    """
    n = b.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = a[i, j]
        work[i, n] = b[i]
    for c in range(n):
        p = c
        big = abs(work[c, c])
        for i in range(c + 1, n):
            if abs(work[i, c]) > big:
                big, p = abs(work[i, c]), i
        if not big > 0.0 or not np.isfinite(big):
            return False
        if p != c:
            for j in range(c, n + 1):
                tmp = work[c, j]
                work[c, j] = work[p, j]
                work[p, j] = tmp
        inv = 1.0 / work[c, c]
        for i in range(c + 1, n):
            f = work[i, c] * inv
            if f != 0.0:
                for j in range(c + 1, n + 1):
                    work[i, j] -= f * work[c, j]
    for i in range(n - 1, -1, -1):
        acc = work[i, n]
        for j in range(i + 1, n):
            acc -= work[i, j] * out[j]
        out[i] = acc / work[i, i]
    return True


def lapack_solve(a, b, work, out):
    """As :func:`gauss_solve`, with LAPACK (interpreted use: the reference backend)."""
    if not np.all(np.isfinite(a)):
        return False
    try:
        out[:] = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.isfinite(out)))


def drive(evaluate, linsolve, data, member, x, scale, settings, r, a):
    """Solve one member from ``x`` (n,), updated in place to the last accepted state.

    ``settings`` = (tolerance, max_iterations, max_load_steps, first_step, min_step,
    line_steps, max_evaluations, memory). The line search accepts a step that lowers the
    scaled residual below the largest of the last ``memory`` ones (1: monotone; more:
    the non-monotone rule of Grippo, Lampariello and Lucidi, which lets semismooth
    Newton cross the kinks of complementarity residuals). On return ``r``, ``a`` hold the residual and
    Jacobian at ``x`` and the full load. Returns ``(lam, iterations, load_steps,
    status, cause)``: the load factor reached, Newton iterations and load steps used,
    a ``STATUS_*`` code and the ``CAUSE_*`` of the last failed step.
    """
    tol, max_iter, max_steps, first_step, min_step, line_steps, max_evals, memory = settings
    n = x.shape[0]
    lam, step, its, steps, evals = 0.0, first_step, 0, 0, 0
    status, cause = STATUS_CONVERGED, CAUSE_NONE
    xn = x.copy()
    x_try = np.empty(n)
    r_try = np.empty(n)
    a_try = np.empty((n, n))
    dx = np.empty(n)
    minus_r = np.empty(n)
    work = np.empty((n, n + 1))
    history = np.empty(max(memory, 1))
    while lam < 1.0:
        if steps >= max_steps:
            status = STATUS_MAX_LOAD_STEPS
            break
        if evals >= max_evals:
            status = STATUS_MAX_EVALUATIONS
            break
        target = min(lam + step, 1.0)
        steps += 1
        xn[:] = x  # slice copies and ufuncs into buffers: one call each when interpreted, loops when compiled
        evaluate(data, member, xn, target, r, a)
        evals += 1
        norm = scaled_norm(r, scale)
        ok = norm <= tol
        k = 0
        step_cause = CAUSE_NONE
        for i in range(history.shape[0]):
            history[i] = norm
        while not ok:
            if not np.isfinite(norm):
                step_cause = CAUSE_NOT_FINITE
                break
            if k >= max_iter or evals >= max_evals:
                step_cause = CAUSE_ITERATIONS
                break
            np.negative(r, minus_r)
            if not linsolve(a, minus_r, work, dx):
                step_cause = CAUSE_SINGULAR
                break
            alpha = 1.0
            n_try = np.inf
            reference = history.max()
            for ls in range(line_steps + 1):
                np.multiply(dx, alpha, x_try)
                np.add(x_try, xn, x_try)
                evaluate(data, member, x_try, target, r_try, a_try)
                evals += 1
                n_try = scaled_norm(r_try, scale)
                if n_try <= reference * (1 - 1e-4 * alpha) + tol:
                    break
                alpha *= 0.5
            xn[:] = x_try
            r[:] = r_try
            a[:, :] = a_try
            norm = n_try
            history[k % history.shape[0]] = norm
            k += 1
            its += 1
            ok = norm <= tol
        if ok:
            x[:] = xn
            lam = target
            step = min(step * 2.0, 1.0)
        else:
            cause = step_cause
            step *= 0.5
            if step < min_step:
                status = STATUS_STEP_UNDERFLOW
                break
    if lam < 1.0:  # report the residual of the last accepted state at the full load
        evaluate(data, member, x, 1.0, r, a)
        if status == STATUS_CONVERGED:  # pragma: no cover - every exit above sets one
            status = STATUS_STEP_UNDERFLOW
    elif not np.all(np.isfinite(x)):
        status = STATUS_NOT_FINITE
    return lam, its, steps, status, cause


def drive_batch(drive_one, evaluate, linsolve, data, x, scale, settings, first):
    """:func:`drive` over members ``first, ..., first + B - 1``: ``x`` (B, n) updated in
    place, ``scale`` (B, n).

    ``drive_one`` is :func:`drive` (interpreted) or its compiled twin; the compiled
    backend runs chunks of a batch on threads (it releases the GIL). Returns the load
    factor (B,), iterations (B,), load steps (B,), status (B,), cause (B,), and the
    residual (B, n) and Jacobian (B, n, n) at the returned state and the full load.
    """
    batch, n = x.shape
    lam = np.zeros(batch)
    its = np.zeros(batch, dtype=np.int64)
    steps = np.zeros(batch, dtype=np.int64)
    status = np.zeros(batch, dtype=np.int64)
    cause = np.zeros(batch, dtype=np.int64)
    r = np.zeros((batch, n))
    a = np.zeros((batch, n, n))
    for k in range(batch):
        lam[k], its[k], steps[k], status[k], cause[k] = drive_one(evaluate, linsolve, data, first + k, x[k], scale[k],
                                                                  settings, r[k], a[k])
    return lam, its, steps, status, cause, r, a


_CAUSES = {
    CAUSE_NONE: "",
    CAUSE_SINGULAR: "; the last failed step met a singular tangent",
    CAUSE_NOT_FINITE: "; the last failed step met a non-finite residual",
    CAUSE_ITERATIONS: "; the last failed step ran out of Newton iterations",
}


def status_message(status: np.ndarray, cause: np.ndarray, lam: np.ndarray, settings, what: str = "load") -> str:
    """The one failure message for a batch (empty when every member converged).

    ``what`` names the load that is stepped (e.g. "tension 12 N").
    """
    status = np.asarray(status).reshape(-1)
    bad = np.flatnonzero(status != STATUS_CONVERGED)
    if bad.size == 0:
        return ""
    first = int(bad[0])
    s, c, l = int(status[first]), int(np.asarray(cause).reshape(-1)[first]), float(np.asarray(lam).reshape(-1)[first])
    _, max_iter, max_steps, _, min_step, _, max_evals, _ = settings
    where = f"at load factor {l:.4g}" + (f" ({what})" if what else "")
    if s == STATUS_STEP_UNDERFLOW:
        text = f"Newton did not converge: the load step fell below {min_step:g} {where}"
    elif s == STATUS_MAX_LOAD_STEPS:
        text = f"Newton did not converge: the full load was not reached in {max_steps} load steps, stopped {where}"
    elif s == STATUS_MAX_EVALUATIONS:
        text = f"Newton did not converge: it gave up after {max_evals} residual evaluations {where}"
    else:
        text = f"Newton did not converge: it reached a non-finite state {where}"
    text += _CAUSES.get(c, "")
    if bad.size > 1 or status.size > 1:
        text = f"{bad.size} of {status.size} problems did not converge; the first: " + text
    return text
