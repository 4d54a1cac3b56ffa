"""Synthesis: joint moduli (and printable infills) that give a wanted behaviour.

Three stages (the paper's route, then the full model, then the printer):

1. *analytic* (refs [10], [11]): the lumped planar model, every joint a pin crossed by
   the tendon at its offset, ``k_i theta_i = T r_i``: the stiffnesses follow from the
   wanted closing angles (``posture`` targets) directly, and from fingertip targets by a
   least-squares fit of that closed-form model; a fast first guess.
2. *continuous*: bounded least squares (scipy) on ``log E`` with the full soft-rigid
   model; the Jacobian of the residuals is analytic where the targets allow it (fingertip
   positions, paths and postures: the equilibrium's sensitivity ``-K_t^-1 K_j (q - q*)``),
   else from one batched solve of the design and its ``n`` perturbations; other design
   fields chosen with the moduli are differentiated exactly too where every target is a
   fingertip target (:mod:`softrigid.design.sensitivity`), else by forward differences.
3. *discrete*: the best combination of printable moduli: exhaustive (batched) when the
   catalogue is small enough, else a neighbourhood search (every single-joint change,
   repeated until none helps) started from every floor/ceiling rounding of the
   continuous optimum. An interrupt (Ctrl-C) keeps the best design found so far.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from typing import Callable, Optional, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..errors import DesignError
from ..model import Gripper, Joint
from .catalogue import SAMPLE_CATALOGUE, Catalogue
from .fields import FieldSpace, FreeField
from .sensitivity import FieldDesign, finger_derivatives, perturb
from .targets import DesignProblem, residual_jacobian, residuals, tip_targets_jacobian

EXHAUSTIVE_LIMIT = 20_000
BATCH = 512
SPRING_RATE_RANGE = 100.0
"""A joint that is not printed (a revolute joint's spring) has no catalogue: its spring rate is
designed within this factor either side of its nominal value, and kept continuous."""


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
    fields: tuple[FreeField, ...] = ()
    """Other design fields chosen with the moduli (see :func:`synthesize`), and their values:"""
    field_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(n_fields,) chosen (rounded to a field's listed values, if it has them)"""
    continuous_field_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(n_fields,) at the continuous optimum"""
    start_field_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(n_fields,) the base design's"""

    @property
    def printed(self) -> np.ndarray:
        """(n_modules,) bool: which joints are printed (their values are catalogue moduli)."""
        return np.array([j.printed for j in self.problem.joints], dtype=bool)

    def infill(self) -> np.ndarray:
        """(n_modules,) print setting of each joint's modulus (the catalogue's ``setting_name``),
        NaN for a joint that is not printed."""
        out = np.full(len(self.discrete), np.nan)
        printed = self.printed
        if printed.any():
            out[printed] = self.catalogue.setting_for(np.asarray(self.discrete)[printed])
        return out

    def to_dict(self) -> dict:
        problem = self.problem
        printed = self.printed

        def mpa(values):  # moduli in MPa, None for a joint that has no modulus
            return [float(v) / 1e6 if p else None for v, p in zip(values, printed)]

        out = {
            "design": problem.source,
            "finger": problem.finger,
            "catalogue": {"name": self.catalogue.name, "note": self.catalogue.note,
                          "printable_moduli_MPa": (self.catalogue.printable_moduli / 1e6).tolist()},
            "analytic_moduli_MPa": mpa(self.initial),
            "continuous_moduli_MPa": mpa(self.continuous),
            "continuous_cost": self.continuous_cost,
            "moduli_MPa": mpa(self.discrete),
            self.catalogue.setting_name: [float(s) if p else None for s, p in zip(np.round(self.infill(), 6), printed)],
            "joint_units": [j.nominal_unit for j in problem.joints],
            "analytic_joint_values": np.asarray(self.initial, dtype=float).tolist(),
            "continuous_joint_values": np.asarray(self.continuous, dtype=float).tolist(),
            "joint_values": np.asarray(self.discrete, dtype=float).tolist(),
            "cost": self.discrete_cost,
            "discrete_method": self.method,
            "designs_evaluated": self.evaluated,
            "interrupted": self.interrupted,
            "targets": [],
        }
        if self.fields:
            out["fields"] = [{"field": f.name, "value": float(v), "continuous": float(c), "start": float(s),
                              "range": [f.low, f.high], "values": None if f.levels is None else list(f.levels)}
                             for f, v, c, s in zip(self.fields, self.field_values, self.continuous_field_values,
                                                   self.start_field_values)]
        for i, t in enumerate(problem.targets):
            got = self.achieved.get(i)
            out["targets"].append({"type": t.kind, "description": t.describe(), "weight": t.weight,
                                   "achieved": None if got is None else np.asarray(got).tolist()})
        return out


def _cost(r: np.ndarray) -> np.ndarray:
    return 0.5 * np.sum(r * r, axis=-1)


def joint_bounds(problem: DesignProblem, catalogue: Catalogue) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (n_modules,) of each joint's nominal value: the catalogue's modulus
    range (Pa) for a printed joint, a factor :data:`SPRING_RATE_RANGE` either side of the spring
    rate (N*m/rad) of one that is not."""
    lo, hi = catalogue.modulus_range
    values = np.array([j.nominal_value for j in problem.joints])
    printed = np.array([j.printed for j in problem.joints], dtype=bool)
    return (np.where(printed, lo, values / SPRING_RATE_RANGE), np.where(printed, hi, values * SPRING_RATE_RANGE))


def analytic_guess(problem: DesignProblem, bounds: tuple) -> np.ndarray:
    """Joint values (n_modules,) from the lumped planar model (refs [10], [11]): each joint a pin
    of planar stiffness ``k_i`` crossed by the tendon at its offset ``r_i``, ``k_i theta_i = T r_i``.

    A target that fixes the angles (posture) gives ``k_i = T r_i / theta_i`` directly; fingertip
    targets are fitted by the closed form. Each ``k_i`` becomes the joint's nominal value: a
    Young's modulus ``E = k L / Iz`` (Pa) for a soft joint, the spring rate (N*m/rad) for a
    revolute one. ``bounds``: (lo, hi), scalars or (n_modules,), in those units.
    """
    chain = problem.chain
    finger = chain.finger
    joints = problem.joints
    n = len(joints)
    per_stiffness = np.array([float(j.nominal_for_planar_stiffness(1.0)) for j in joints])  # value / k (linear)
    r = np.asarray(finger.tendon.offsets)
    lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (n,)) for b in bounds)
    for t in problem.targets:
        k = t.lumped_stiffness(r)
        if k is not None:
            return np.clip(k * per_stiffness, lo, hi)
    # fingertip targets: fit the lumped model's planar closed form
    pairs = [pair for t in problem.targets for pair in t.fingertip_points()]
    if not pairs and problem.targets and all(t.expensive for t in problem.targets):
        # targets the lumped model says nothing of (holding forces): the base design's own values
        return np.clip([float(j.nominal_value) for j in joints], lo, hi)
    if not pairs:
        return np.sqrt(lo * hi)
    tensions = [tension for tension, _ in pairs]
    points = np.array([point for _, point in pairs])
    base = chain.base
    seg = np.array([m.length for m in finger.modules])
    local_pts = (points - base[:3, 3]) @ base[:3, :3]  # in the finger base frame

    def tips(log_value):
        k = np.exp(log_value) / per_stiffness
        out = []
        for tension in tensions:
            angles = np.cumsum(tension * r / k)
            out.append([np.sum(seg * np.cos(angles)), np.sum(seg * np.sin(angles))])
        return np.array(out)

    fit = least_squares(lambda x: (tips(x) - local_pts[:, :2]).ravel(), np.log(np.sqrt(lo * hi)),
                        bounds=(np.log(lo), np.log(hi)))
    return np.exp(fit.x)


def format_joint_values(values: Sequence[float], joints: Sequence[Joint]) -> str:
    """Joint values for people: ``[6.22, 3.02, 3.02] MPa`` when every joint has a modulus,
    else each value with its unit."""
    values = np.asarray(values, dtype=float)
    if all(j.nominal_unit == "Pa" for j in joints):
        return f"{np.round(values / 1e6, 3).tolist()} MPa"
    return "[" + ", ".join(f"{v / 1e6:.3f} MPa" if j.nominal_unit == "Pa" else f"{v:.4g} {j.nominal_unit}"
                           for v, j in zip(values, joints)) + "]"


def synthesize(problem: DesignProblem, catalogue: Catalogue = SAMPLE_CATALOGUE,
               progress: Optional[Callable[[str], None]] = None, fields: Optional[FieldSpace] = None,
               field_jacobian: str = "implicit") -> DesignResult:
    """Design the joint values of ``problem``'s finger, continuous then printable.

    A printed (soft) joint's Young's modulus is bounded by the catalogue and rounded to its
    printable moduli; a revolute joint's spring rate, which no catalogue holds, is bounded by
    :func:`joint_bounds` and kept at its continuous optimum.

    ``fields``: other design fields chosen too (routing, rest curvature, geometry...): each is
    searched continuously within its range together with the moduli (the targets evaluated on
    the gripper ``fields.build`` makes, ``problem``'s targets and length scale kept); a field
    given as a list of values is then rounded to its neighbouring values, every combination of
    those roundings getting its own printable search; the fields given as ranges are then refitted
    with the printable moduli (the geometry makes up for the rounding). The search starts on the gripper ``fields``
    builds at its start values (which replaces ``problem``'s).

    ``field_jacobian``: how the continuous search differentiates the residuals with respect to
    ``fields``: ``"implicit"`` (exact sensitivities of the equilibria where every target is a
    fingertip target, :func:`~softrigid.design.targets.tip_targets_jacobian`; forward
    differences otherwise) or ``"forward"`` (forward differences of the whole model, a solve of
    every target per field).
    """
    if field_jacobian not in ("implicit", "forward"):
        raise DesignError("field_jacobian", f"must be \"implicit\" or \"forward\", got {field_jacobian!r}")
    say = progress or (lambda s: None)
    base = problem
    nf = 0 if fields is None else len(fields.fields)
    rebuilt: dict[bytes, DesignProblem] = {}

    def problem_at(values: np.ndarray) -> DesignProblem:
        """The problem on the gripper of these field values (n_fields,), cached."""
        if nf == 0:
            return base
        key = np.asarray(values, dtype=float).tobytes()
        if key not in rebuilt:
            if len(rebuilt) > 64:
                rebuilt.clear()
            rebuilt[key] = base.on(fields.gripper(values))
        return rebuilt[key]

    u0 = fields.start_u if nf else np.zeros(0)
    field_start = fields.values(u0) if nf else np.zeros(0)
    problem = problem_at(field_start)
    joints = problem.joints
    lo, hi = joint_bounds(problem, catalogue)
    n = problem.chain.n_modules
    evaluated = 0

    def evaluate(moduli, at=None):
        nonlocal evaluated
        evaluated += len(moduli)
        return residuals(problem if at is None else at, moduli)[0]

    initial = analytic_guess(problem, (lo, hi))
    say(f"analytic first guess: {format_joint_values(initial, joints)}")

    step = 1e-4
    field_step = 1e-5  # in the fields' internal variables (log, or the value over its range)
    seen: dict[bytes, np.ndarray] = {}

    def fun(x):
        key = x.tobytes()
        if key not in seen:
            if len(seen) > 64:
                seen.clear()
            seen[key] = evaluate(np.exp(x[:n])[None], problem_at(fields.values(x[n:])) if nf else None)[0]
        return seen[key]

    def implicit_field_columns(at: DesignProblem, moduli: np.ndarray, u: np.ndarray):
        """``d residuals / d (log E, u)`` with the fields' columns from the sensitivities of the
        fingertip equilibria (:mod:`softrigid.design.sensitivity`), or None (other targets, a
        failed solve, an equilibrium that is not differentiable)."""
        values = fields.values(u)
        design = FieldDesign(fields.build, dict(zip(fields.names, values)))
        index = [c.finger.name for c in at.model.chains].index(at.finger)
        try:
            perturbations = [perturb(design, name, at.model) for name in fields.names]
        except DesignError:
            return None
        dvalue_du = np.array([v if f.log else f.high - f.low for f, v in zip(fields.fields, values)])

        def tip_derivatives(q, tensions):
            d = finger_derivatives(index, at.model, q, tensions, at.gravity, perturbations, joint_values=moduli)
            if not np.all(np.isfinite(d.d_tip_position)):
                return None
            return np.swapaxes(d.d_tip_position, 1, 2) * dvalue_du  # (S, 3, F)

        both = tip_targets_jacobian(at, moduli, tip_derivatives)
        return None if both is None else np.hstack(both)

    def jac(x):
        xe = x[:n]
        at = problem_at(fields.values(x[n:])) if nf else problem
        if nf and field_jacobian == "implicit":
            exact = implicit_field_columns(at, np.exp(xe), x[n:])
            if exact is not None:
                return exact
        block = residual_jacobian(at, np.exp(xe))
        if block is None:
            pts = np.exp(np.vstack([xe, xe + step * np.eye(n)]))
            r = evaluate(pts, at)
            block = ((r[1:] - r[0]) / step).T
        if not nf:
            return block
        r0, uhi, cols = fun(x), fields.bounds_u[1], []
        for k in range(nf):
            u = x[n:].copy()
            h = field_step if u[k] + field_step <= uhi[k] else -field_step
            u[k] += h
            cols.append((evaluate(np.exp(xe)[None], problem_at(fields.values(u)))[0] - r0) / h)
        return np.hstack([block, np.stack(cols, axis=1)])

    interrupted = False
    x0 = np.r_[np.log(np.clip(initial, lo, hi)), u0]
    ulo, uhi = fields.bounds_u if nf else (np.zeros(0), np.zeros(0))
    try:
        fit = least_squares(fun, x0, jac=jac, bounds=(np.r_[np.log(lo), ulo], np.r_[np.log(hi), uhi]),
                            x_scale="jac", max_nfev=60)
        x_best, continuous_cost = fit.x, float(fit.cost)  # fit.cost = 1/2 sum r^2, as _cost
    except KeyboardInterrupt:
        interrupted, x_best = True, x0
        continuous_cost = float(_cost(fun(x0)))
    continuous = np.exp(x_best[:n])
    continuous_fields = fields.values(x_best[n:]) if nf else np.zeros(0)
    say(f"continuous optimum: {format_joint_values(continuous, joints)}, cost {continuous_cost:.4g}"
        + "".join(f", {f.name} = {v:.6g}" for f, v in zip(fields.fields if nf else (), continuous_fields)))

    # the values each joint may take: the printable moduli, or its continuous optimum
    levels = [catalogue.printable_moduli if j.printed else np.array([c]) for j, c in zip(joints, continuous)]
    sizes = [len(level) for level in levels]

    def values(index) -> np.ndarray:
        return np.array([levels[j][i] for j, i in enumerate(index)])

    # the field values tried: the continuous optimum, rounded to the neighbouring listed values
    field_candidates = list(itertools.product(*[f.neighbours(v) for f, v in zip(fields.fields, continuous_fields)])
                            ) if nf else [()]
    best, best_cost, method, best_fields = None, np.inf, "", continuous_fields
    total = int(np.prod(sizes))
    try:
        for candidate in field_candidates:
            at = problem_at(np.array(candidate)) if nf else problem
            if len(field_candidates) > 1:
                say(f"  fields at {dict(zip(fields.names, candidate))}")
            if any(t.expensive for t in at.targets) and not interrupted:
                # each design costs a closing and a pull: the floor and ceiling roundings of
                # the continuous optimum (every joint's neighbouring printable values) only
                method = "the roundings of the continuous optimum (a hold target: a closing and a pull a design)"
                near = [sorted({float(level[max(i - 1, 0)]), float(level[min(i, len(level) - 1)])})
                        for level, i in zip(levels, [int(np.searchsorted(level, c)) for level, c in
                                                     zip(levels, continuous)])]
                combos = np.array(list(itertools.product(*near)))
                cost = _cost(evaluate(combos, at))
                # of equal costs (every rounding that holds: 0), the nearest to the optimum (log)
                far = np.sum(np.log(combos / continuous) ** 2, axis=1)
                k = int(np.lexsort((far, cost))[0])
                if cost[k] < best_cost:
                    best, best_cost, best_fields = combos[k], float(cost[k]), np.array(candidate)
                say(f"  {len(combos)} roundings of the continuous optimum, best cost {best_cost:.4g}")
                continue
            if total <= EXHAUSTIVE_LIMIT and not interrupted:
                method = f"exhaustive over {total} combinations"
                combos = np.array(list(itertools.product(*levels)))
                for start in range(0, total, BATCH):
                    chunk = combos[start:start + BATCH]
                    cost = _cost(evaluate(chunk, at))
                    k = int(np.argmin(cost))
                    if cost[k] < best_cost:
                        best, best_cost, best_fields = chunk[k], float(cost[k]), np.array(candidate)
                    say(f"  {min(start + BATCH, total)}/{total} combinations, best cost {best_cost:.4g}")
                continue
            method = "neighbourhood search from the roundings of the continuous optimum"
            idx = [int(np.clip(np.searchsorted(level, c), 1, len(level) - 1)) if len(level) > 1 else 0
                   for level, c in zip(levels, continuous)]
            starts = list(itertools.product(*[(i - 1, i) if size > 1 else (0,) for i, size in zip(idx, sizes)]))
            for s in starts:
                current = np.array(s)
                current_cost = float(_cost(evaluate(values(current)[None], at))[0])
                improved = True
                while improved:
                    improved = False
                    trials = []
                    for j in range(n):
                        for v in range(sizes[j]):
                            if v != current[j]:
                                c = current.copy()
                                c[j] = v
                                trials.append(c)
                    if not trials:
                        break
                    cost = _cost(evaluate(np.array([values(t) for t in trials]), at))
                    k = int(np.argmin(cost))
                    if cost[k] < current_cost - 1e-15:
                        current, current_cost, improved = trials[k], float(cost[k]), True
                if current_cost < best_cost:
                    best, best_cost, best_fields = values(current), current_cost, np.array(candidate)
                say(f"  local search from {format_joint_values(values(s), joints)}: cost {current_cost:.4g}")
    except KeyboardInterrupt:
        interrupted = True
        say("interrupted: keeping the best design found so far")
    free = [k for k, f in enumerate(fields.fields) if f.levels is None] if nf else []
    if free and best is not None and not interrupted:
        # the continuous fields refitted with the printable moduli: geometry makes up for the rounding
        fixed_u = fields.to_u(best_fields)

        def at_moduli(uk):
            u = fixed_u.copy()
            u[free] = uk
            return evaluate(np.asarray(best, dtype=float)[None], problem_at(fields.values(u)))[0]

        try:
            polish = least_squares(at_moduli, fixed_u[free], bounds=(ulo[free], uhi[free]), diff_step=field_step,
                                   x_scale="jac", max_nfev=30)
            if float(polish.cost) < best_cost:
                u = fixed_u.copy()
                u[free] = polish.x
                best_fields, best_cost = fields.values(u), float(polish.cost)
                say(f"  continuous fields refitted with the printable moduli: cost {best_cost:.4g}")
        except KeyboardInterrupt:
            interrupted = True
            say("interrupted: keeping the best design found so far")
    final = problem_at(np.asarray(best_fields, dtype=float)) if nf else problem
    if best is None:
        best = np.array([level[np.abs(np.log(level) - np.log(c)).argmin()] for level, c in zip(levels, continuous)])
        best_cost = float(_cost(evaluate(best[None], final))[0])
    _, achieved = residuals(final, best[None])
    achieved = {i: v[0] for i, v in achieved.items()}
    return DesignResult(final, catalogue, initial, continuous, continuous_cost, np.asarray(best), best_cost,
                        evaluated, method, interrupted, achieved, fields.fields if nf else (),
                        np.asarray(best_fields, dtype=float), continuous_fields, field_start)


def designed_gripper(result: DesignResult) -> tuple[Gripper, list[dict]]:
    """The base gripper with the design applied, and its print settings.

    Every finger gets the printable joint values of ``result`` (module by module, with
    :meth:`~softrigid.model.Finger.with_joint_stiffness`); the gripper is named
    ``<base>-designed``. The rows, one per printed joint of every finger, hold ``finger``,
    ``joint`` (module index), ``youngs_modulus_MPa`` and the catalogue's setting (e.g.
    ``fill_density``), in that order; joints that are not printed (revolute) have none.
    """
    base = result.problem.model.gripper
    designed = replace(base, fingers=tuple(f.with_joint_stiffness(result.discrete) for f in base.fingers),
                       name=(base.name or "design") + "-designed")
    setting = result.catalogue.setting_name
    rows = []
    for f in designed.fingers:
        for i, (m, s) in enumerate(zip(f.modules, result.infill())):
            if m.joint.printed:
                rows.append({"finger": f.name, "joint": i, "youngs_modulus_MPa": m.joint.nominal_value / 1e6,
                             setting: float(s)})
    return designed, rows

__all__ = ["synthesize", "analytic_guess", "joint_bounds", "designed_gripper", "format_joint_values",
           "DesignResult", "SPRING_RATE_RANGE"]
