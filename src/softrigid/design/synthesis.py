"""Synthesis: joint moduli (and printable infills) that give a wanted behaviour.

Three stages (the paper's route, then the full model, then the printer):

1. *analytic* (refs [10], [11]): the lumped planar model, every joint a pin crossed by
   the tendon at its offset, ``k_i theta_i = T r_i``: the stiffnesses follow from the
   wanted closing angles (``posture`` targets) directly, and from fingertip targets by a
   least-squares fit of that closed-form model; a fast first guess.
2. *continuous*: bounded least squares (scipy) on ``log E`` with the full soft-rigid
   model; the Jacobian of the residuals is analytic where the targets allow it (fingertip
   positions, paths and postures: the equilibrium's sensitivity ``-K_t^-1 K_j (q - q*)``),
   else from one batched solve of the design and its ``n`` perturbations.
3. *discrete*: the best combination of printable moduli: exhaustive (batched) when the
   catalogue is small enough, else a neighbourhood search (every single-joint change,
   repeated until none helps) started from every floor/ceiling rounding of the
   continuous optimum. An interrupt (Ctrl-C) keeps the best design found so far.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.optimize import least_squares

from .catalogue import SAMPLE_CATALOGUE, Catalogue
from .targets import DesignProblem, residual_jacobian, residuals

EXHAUSTIVE_LIMIT = 20_000
BATCH = 512


@dataclass
class DesignResult:
    problem: DesignProblem
    catalogue: Catalogue
    initial: np.ndarray
    continuous: np.ndarray
    continuous_cost: float
    discrete: np.ndarray
    discrete_cost: float
    evaluated: int
    method: str
    interrupted: bool = False
    achieved: dict = field(default_factory=dict)

    def infill(self) -> np.ndarray:
        return self.catalogue.setting_for(self.discrete)

    def to_dict(self) -> dict:
        problem = self.problem
        out = {
            "design": problem.source,
            "finger": problem.finger,
            "catalogue": {"name": self.catalogue.name, "note": self.catalogue.note,
                          "printable_moduli_MPa": (self.catalogue.printable_moduli / 1e6).tolist()},
            "analytic_moduli_MPa": (self.initial / 1e6).tolist(),
            "continuous_moduli_MPa": (self.continuous / 1e6).tolist(),
            "continuous_cost": self.continuous_cost,
            "moduli_MPa": (self.discrete / 1e6).tolist(),
            self.catalogue.setting_name: np.round(self.infill(), 6).tolist(),
            "cost": self.discrete_cost,
            "discrete_method": self.method,
            "designs_evaluated": self.evaluated,
            "interrupted": self.interrupted,
            "targets": [],
        }
        for i, t in enumerate(problem.targets):
            got = self.achieved.get(i)
            out["targets"].append({"type": t.kind, "description": t.describe(), "weight": t.weight,
                                   "achieved": None if got is None else np.asarray(got).tolist()})
        return out


def _cost(r: np.ndarray) -> np.ndarray:
    return 0.5 * np.sum(r * r, axis=-1)


def analytic_guess(problem: DesignProblem, bounds: tuple[float, float]) -> np.ndarray:
    """Moduli from the lumped planar model (refs [10], [11]): ``k_i = T r_i / theta_i``."""
    chain = problem.chain
    finger = chain.finger
    lengths = np.array([m.joint.length for m in finger.modules])
    inertia = np.array([m.joint.section.second_moment_z for m in finger.modules])
    r = np.asarray(finger.tendon.offsets)
    lo, hi = bounds
    for t in problem.targets:
        if t.kind == "posture":
            k = t.params["tension"] * r / np.maximum(np.abs(t.params["angles"]), 1e-6)
            return np.clip(k * lengths / inertia, lo, hi)
    # fingertip targets: fit the lumped model's planar closed form
    points, tensions = [], []
    for t in problem.targets:
        if t.kind == "fingertip_path":
            points += list(t.params["points"])
            tensions += list(t.params["tensions"])
        elif t.kind == "fingertip_position":
            points.append(t.params["point"])
            tensions.append(t.params["tension"])
    if not points:
        return np.full(chain.n_modules, np.sqrt(lo * hi))
    base = chain.base
    seg = np.array([m.length for m in finger.modules])
    local_pts = (np.asarray(points) - base[:3, 3]) @ base[:3, :3]  # in the finger base frame

    def tips(log_e):
        k = np.exp(log_e) * inertia / lengths
        out = []
        for tension in tensions:
            angles = np.cumsum(tension * r / k)
            out.append([np.sum(seg * np.cos(angles)), np.sum(seg * np.sin(angles))])
        return np.array(out)

    fit = least_squares(lambda x: (tips(x) - local_pts[:, :2]).ravel(), np.full(chain.n_modules, np.log(np.sqrt(lo * hi))),
                        bounds=(np.log(lo), np.log(hi)))
    return np.exp(fit.x)


def synthesize(problem: DesignProblem, catalogue: Catalogue = SAMPLE_CATALOGUE,
               progress: Optional[Callable[[str], None]] = None) -> DesignResult:
    """Design the joint moduli of ``problem``'s finger, continuous then printable."""
    say = progress or (lambda s: None)
    lo, hi = catalogue.modulus_range
    n = problem.chain.n_modules
    evaluated = 0

    def evaluate(moduli):
        nonlocal evaluated
        evaluated += len(moduli)
        return residuals(problem, moduli)[0]

    initial = analytic_guess(problem, (lo, hi))
    say(f"analytic first guess: {np.round(initial / 1e6, 3).tolist()} MPa")

    step = 1e-4

    def fun(x):
        return evaluate(np.exp(x)[None])[0]

    def jac(x):
        analytic = residual_jacobian(problem, np.exp(x))
        if analytic is not None:
            return analytic
        pts = np.exp(np.vstack([x, x + step * np.eye(n)]))
        r = evaluate(pts)
        return ((r[1:] - r[0]) / step).T

    interrupted = False
    x0 = np.log(np.clip(initial, lo, hi))
    try:
        fit = least_squares(fun, x0, jac=jac, bounds=(np.log(lo), np.log(hi)), x_scale="jac", max_nfev=60)
        x_best, continuous_cost = fit.x, float(fit.cost)  # fit.cost = 1/2 sum r^2, as _cost
    except KeyboardInterrupt:
        interrupted, x_best = True, x0
        continuous_cost = float(_cost(evaluate(np.exp(x0)[None]))[0])
    continuous = np.exp(x_best)
    say(f"continuous optimum: {np.round(continuous / 1e6, 3).tolist()} MPa, cost {continuous_cost:.4g}")

    levels = catalogue.printable_moduli
    best, best_cost, method = None, np.inf, ""
    total = len(levels) ** n
    try:
        if total <= EXHAUSTIVE_LIMIT and not interrupted:
            method = f"exhaustive over {total} combinations"
            combos = np.array(list(itertools.product(levels, repeat=n)))
            for start in range(0, total, BATCH):
                chunk = combos[start:start + BATCH]
                cost = _cost(evaluate(chunk))
                k = int(np.argmin(cost))
                if cost[k] < best_cost:
                    best, best_cost = chunk[k], float(cost[k])
                say(f"  {min(start + BATCH, total)}/{total} combinations, best cost {best_cost:.4g}")
        else:
            method = "neighbourhood search from the roundings of the continuous optimum"
            idx = np.searchsorted(levels, continuous).clip(1, len(levels) - 1)
            starts = np.array(list(itertools.product(*[(i - 1, i) for i in idx])))
            for s in starts:
                current = s.copy()
                current_cost = float(_cost(evaluate(levels[current][None]))[0])
                improved = True
                while improved:
                    improved = False
                    trials = []
                    for j in range(n):
                        for v in range(len(levels)):
                            if v != current[j]:
                                c = current.copy()
                                c[j] = v
                                trials.append(c)
                    trials = np.array(trials)
                    cost = _cost(evaluate(levels[trials]))
                    k = int(np.argmin(cost))
                    if cost[k] < current_cost - 1e-15:
                        current, current_cost, improved = trials[k], float(cost[k]), True
                if current_cost < best_cost:
                    best, best_cost = levels[current], current_cost
                say(f"  local search from {levels[s] / 1e6} MPa: cost {current_cost:.4g}")
    except KeyboardInterrupt:
        interrupted = True
        say("interrupted: keeping the best design found so far")
    if best is None:
        best = levels[np.abs(np.log(levels)[None, :] - np.log(continuous)[:, None]).argmin(axis=1)]
        best_cost = float(_cost(evaluate(best[None]))[0])
    _, achieved = residuals(problem, best[None])
    achieved = {i: v[0] for i, v in achieved.items()}
    return DesignResult(problem, catalogue, initial, continuous, continuous_cost, np.asarray(best), best_cost,
                        evaluated, method, interrupted, achieved)


__all__ = ["synthesize", "analytic_guess", "DesignResult"]
