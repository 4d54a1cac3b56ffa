"""Exact sensitivities of equilibria to design fields, by implicit differentiation.

At a converged equilibrium ``r(q, p) = 0`` of a finger (:mod:`softrigid.mechanics.statics`,
``r = Q_tendon + Q_gravity + Q_loads - K (q - q*)``), a design field ``p`` (any numeric field
of the design file, by its field path: ``materials.tpu_622.youngs_modulus``,
``fingers[*].tendon_offset``, ``joints.medium.section.thickness``, ``links.phalanx.length``...)
moves the equilibrium by

    dq/dp = -(dr/dq)^-1 dr/dp,

``dr/dq`` the solver's own analytic tangent at ``q``. An output ``y(q, p)`` (the fingertip
position, the tendon travel ``l(q*; p) - l(q; p)``) then changes by

    dy/dp = dy/dq dq/dp + dy/dp|_q                     (direct: one solve per field)
          = -lambda^T dr/dp + dy/dp|_q,  (dr/dq)^T lambda = (dy/dq)^T   (adjoint: one per output)

The two give the same numbers to round-off (the tests check it); ``method="auto"`` picks the
one with fewer solves. ``dr/dp`` is taken at fixed ``q`` on the design rebuilt at ``p +- h``
(its own rules: a refused value is a :class:`~softrigid.errors.DesignError` naming the field),
whose chain must have the same unknowns:

* a field that changes the joint stiffness ``K`` alone (a Young's modulus, an infill setting
  through the catalogue) gives ``dr/dp = -(dK/dp) (q - q*)`` (method ``"stiffness"``). Where
  its joints' rows of ``K`` are in proportion to it (a modulus with a Poisson ratio: ``EI``,
  ``EA``, ``GJ = E J / (2 (1 + nu))`` are linear in ``E``), ``dK/dp = (K(p + h) - K(p)) / h`` is
  exact to round-off (one rebuild); otherwise (an infill through the catalogue's interpolation,
  a modulus beside a fixed shear modulus) it is the central difference of ``K``, ``O(h^2)``;
* any other field (geometry, routing, rest strain, masses) gives the central difference of the
  residual itself, ``(r(q, p + h) - r(q, p - h)) / 2h`` (method ``"residual"``). Its truncation
  error is ``h^2/6 |r'''|``, about ``(h/p)^2 = 1e-8`` relative at the default step
  ``h = STEP * |p|``, ``STEP = 1e-4`` (``h = STEP`` in the field's units for a field at 0);
  its round-off ``eps |r| / h`` is about ``1e-12`` relative. A value the design refuses on one
  side (a range's end) gives the one-sided second-order difference on the other side.

An output is not differentiable, and the result says why instead of giving a number, where
the equilibrium did not converge, where the tangent stiffness ``-dr/dq`` is singular
(condition number above :data:`SINGULAR`) or has an eigenvalue ``<= 0`` (an unstable
equilibrium: it is not the state the finger is in, and the derivative of a branch that
turns back is infinite), or where the field's one-sided differences of ``r`` disagree by more
than :data:`KINK` (a kink: the derivative from the left is not the one from the right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field
from types import MappingProxyType
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from ..analysis.gripper import CompiledGripper, solve_gripper
from ..errors import DesignError
from ..mechanics.chain import Chain
from ..mechanics.kinematics import forward
from ..mechanics.statics import Equilibrium, SolverOptions, Wrench, residual_and_tangent, tendon_gradient, \
    tendon_length
from ..model import Gripper

__all__ = ["field_values", "FieldDesign", "Sensitivity", "Perturbation", "FingerDerivatives", "perturb", "finger_derivatives",
           "equilibrium_sensitivities", "sensitivity_table", "STEP", "SINGULAR", "KINK", "METHODS"]

STEP = 1e-4
"""Relative step of the differences at fixed q: ``h = STEP * |p|`` (``STEP`` in the field's
units for a field at 0)."""

SINGULAR = 1e12
"""A tangent stiffness whose condition number exceeds this is singular: no derivative."""

KINK = 1e-2
"""One-sided differences of the residual differing by more than this fraction of their size
mark a kink (the field's derivative jumps there): no derivative."""

METHODS = ("auto", "direct", "adjoint")

_TOPOLOGY = ("modes", "n_modes", "dof_start", "dof_element", "com_element", "hole_element", "run_start", "run_end",
             "tendon_pulley_dofs", "stiffness_groups", "element_module", "is_revolute")
"""Chain arrays that say what the unknowns are: a rebuilt design must keep them."""


# ============================================================================ the design and its fields
def field_values(values: Mapping[str, float]) -> Mapping[str, float]:
    """``{field path: value}`` checked (each a finite number, else a DesignError naming the
    field) and frozen."""
    out = {}
    for name, v in dict(values).items():
        if not isinstance(v, (int, float, np.floating)) or isinstance(v, bool) or not math.isfinite(v):
            raise DesignError(name, f"its value must be a finite number, got {v!r}")
        out[name] = float(v)
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class FieldDesign:
    """A design addressed by its fields.

    Attributes:
        build: ``{field path: value}`` -> the validated :class:`~softrigid.model.Gripper` (the
            fields not named keep the design's values; raises a DesignError for a value refused),
            e.g. :attr:`softrigid.design.fields.FieldSpace.build`.
        values: the design's value of every field differentiated (field units).
    """

    build: Callable[[Mapping[str, float]], Gripper]
    values: Mapping[str, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", field_values(self.values))

    def gripper(self, changes: Optional[Mapping[str, float]] = None) -> Gripper:
        """The gripper at the design's values, with ``changes`` applied last (a changed field wins
        over another that sets the same number, e.g. a material's modulus and its infill)."""
        changes = dict(changes or {})
        return self.build({**{k: v for k, v in self.values.items() if k not in changes}, **changes})


@dataclass(frozen=True, eq=False)
class Perturbation:
    """One field's design rebuilt around its value, for differences at fixed ``q``.

    The derivative of a quantity ``f`` is ``base_weight * f(p) + sum_i weights[i] * f(p + offsets[i])``.

    Attributes:
        field, value: the field path and the design's value.
        step: h (field units).
        offsets, weights: the stencil (central ``(-h, +h)``, ``(-1/2h, 1/2h)``; one-sided
            second order where the design refuses one side).
        base_weight: the weight of ``f(p)`` (0 for the central difference).
        models: the gripper compiled at each offset.
        method: ``"stiffness"`` (the field changes ``K`` alone) or ``"residual"``.
    """

    field: str
    value: float
    step: float
    offsets: tuple[float, ...]
    weights: tuple[float, ...]
    base_weight: float
    models: tuple[CompiledGripper, ...]
    method: str

    @property
    def central(self) -> bool:
        return self.base_weight == 0.0


def _arrays(c: Chain) -> tuple:
    """Everything of a chain that its residual and outputs read (the layout every backend reads,
    the strain bases and reduction, ``q*``, the fingertip's offset), ``K`` apart."""
    return tuple(c.layout) + (c.padded_bases, c.rest_q, c.element_rest_q, c.tip_frame.offset,
                              np.zeros(0) if c.reduction is None else c.reduction)


def _check_unknowns(name: str, base: CompiledGripper, other: CompiledGripper) -> bool:
    """Refuse a rebuilt design whose chains have other unknowns than the base's; whether only
    ``K`` differs."""
    if len(base.chains) != len(other.chains):
        raise DesignError(name, "changes the number of fingers: no derivative at fixed joint variables")
    only_stiffness = True
    for c, d in zip(base.chains, other.chains):
        same_reduction = (c.reduction is None) == (d.reduction is None) and (
            c.reduction is None or c.reduction.shape == d.reduction.shape)
        if c.dof != d.dof or not same_reduction or c.tip_frame.element != d.tip_frame.element or not all(
                np.array_equal(getattr(c, k), getattr(d, k)) for k in _TOPOLOGY):
            raise DesignError(name, f"changes the unknowns of finger {c.finger.name!r} (their number or layout: a "
                                    "count such as pieces, a strain model, a tendon route): no derivative at fixed "
                                    "joint variables")
        if only_stiffness and not all(x.shape == y.shape and np.array_equal(x, y)
                                      for x, y in zip(_arrays(c), _arrays(d))):
            only_stiffness = False
    return only_stiffness


def perturb(design: FieldDesign, name: str, base: CompiledGripper, step: Optional[float] = None) -> Perturbation:
    """The design rebuilt at ``p +- h`` for field ``name`` (``h`` = ``step``, default
    ``STEP * |p|``), checked to keep the unknowns of ``base`` (the design compiled at its values).

    Raises:
        DesignError: naming the field, when it is not one of ``design.values``, the design refuses
            both sides, or the rebuilt design has other unknowns.
    """
    if name not in design.values:
        raise DesignError(name, f"has no value in the design (fields: {', '.join(design.values) or 'none'})")
    value = design.values[name]
    h = float(step) if step is not None else STEP * (abs(value) if value != 0.0 else 1.0)
    if not h > 0 or not math.isfinite(h):
        raise DesignError(name, f"the difference step must be positive, got {h!r}")

    refused: list[str] = []

    def model(offset: float) -> Optional[CompiledGripper]:
        try:
            return CompiledGripper.from_gripper(design.gripper({name: value + offset}))
        except DesignError as err:
            refused.append(str(err))
            return None

    plus = model(h)
    if plus is not None and _check_unknowns(name, base, plus) and _proportional(base, plus, value, h):
        # K alone changes, in proportion to the field (a modulus with a Poisson ratio): exact
        return Perturbation(name, value, h, (h,), (1.0 / h,), -1.0 / h, (plus,), "stiffness")
    minus = model(-h)
    if plus is not None and minus is not None:
        offsets, weights, w0, models = (-h, h), (-0.5 / h, 0.5 / h), 0.0, (minus, plus)
    else:
        side = 1.0 if plus is not None else -1.0
        far = model(2 * side * h) if (plus or minus) is not None else None
        if far is None:
            raise DesignError(name, f"the design refuses its values {value - h:g} and {value + h:g} (a step of "
                                    f"{h:g} either side): no derivative here ({refused[0]})")
        offsets = (side * h, 2 * side * h)
        weights, w0 = (side * 2.0 / h, -side * 0.5 / h), -side * 1.5 / h
        models = (plus if side > 0 else minus, far)
    stiffness_only = all([_check_unknowns(name, base, m) for m in models])
    return Perturbation(name, value, h, offsets, weights, w0, models, "stiffness" if stiffness_only else "residual")


def _proportional(base: CompiledGripper, other: CompiledGripper, value: float, h: float) -> bool:
    """Whether ``other`` (the field at ``value + h``) has ``K`` in proportion to the field: each
    row of each finger's ``K`` (the rows of a joint that does not use the field unchanged) is
    ``K(p) (p + h) / p`` to round-off, and nothing else differs."""
    if value == 0.0:
        return False
    for c, d in zip(base.chains, other.chains):
        if not all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(_arrays(c), _arrays(d))):
            return False
        scaled = c.stiffness * ((value + h) / value)
        size = np.abs(c.stiffness).max(axis=1, keepdims=True)
        same = np.all(d.stiffness == c.stiffness, axis=1)
        proportional = np.all(np.abs(d.stiffness - scaled) <= 1e-13 * size, axis=1)
        if not np.all(same | proportional):
            return False
    return True


# ============================================================================ one finger, many points
@dataclass(frozen=True, eq=False)
class FingerDerivatives:
    """Derivatives of one finger's outputs at B equilibria with respect to F fields.

    Attributes:
        d_tip_position: (B, F, 3) m per unit of each field (NaN where not differentiable).
        d_tendon_travel: (B, F) m per unit (NaN where not differentiable).
        reason: (B, F) why a derivative does not exist ("" where it does).
        min_eigenvalue: (B,) the smallest eigenvalue of the tangent stiffness (symmetric part).
        condition: (B,) its condition number.
    """

    d_tip_position: np.ndarray
    d_tendon_travel: np.ndarray
    reason: tuple[tuple[str, ...], ...]
    min_eigenvalue: np.ndarray
    condition: np.ndarray


def _loads(chain: Chain, force, moment, size: int) -> list[Wrench]:
    if force is None and moment is None:
        return []
    f = np.broadcast_to(np.zeros(3) if force is None else np.asarray(force, dtype=float), (size, 3))
    m = np.broadcast_to(np.zeros(3) if moment is None else np.asarray(moment, dtype=float), (size, 3))
    return [Wrench(chain.tip_frame, force=f, moment=m)]


def _outputs(chain: Chain, q: np.ndarray) -> np.ndarray:
    """(B, 4): the fingertip position (m) and the tendon travel ``l(q*) - l(q)`` (m) at fixed ``q``."""
    state = forward(chain, np.vstack([q, chain.rest_q]))  # one call: the B states and the rest shape
    tip = state.pose(chain.tip_frame)[:-1, :3, 3]
    length = tendon_length(chain, state)
    return np.concatenate([tip, (length[-1] - length[:-1])[:, None]], axis=-1)


def finger_derivatives(index: int, base: CompiledGripper, q, tension, gravity, perturbations: Sequence[Perturbation],
                       force=None, moment=None, joint_values=None, backend: str = "numpy", method: str = "auto",
                       converged=None) -> FingerDerivatives:
    """Implicit derivatives of finger ``index``'s fingertip position and tendon travel at B
    equilibria ``q`` (B, n) of ``base`` (the tensions (B,) N, ``gravity`` (3,) m/s^2, dead
    fingertip ``force``/``moment`` (B | 1, 3) N, N*m in the palm frame, ``joint_values``
    (n_modules,) overriding the joints' moduli as in :func:`~softrigid.mechanics.statics.solve`),
    with respect to the fields of ``perturbations``.

    ``backend``: the residual's (``"numpy"`` or ``"compiled"``); ``method``: ``"direct"``,
    ``"adjoint"`` or ``"auto"`` (fewer solves); ``converged`` (B,): equilibria known not to be
    converged get no derivative.
    """
    if method not in METHODS:
        raise DesignError("method", f"unknown method {method!r}; use {', '.join(METHODS)}")
    chain = base.chains[index]
    q = np.atleast_2d(np.asarray(q, dtype=float))
    size, nf = q.shape[0], len(perturbations)
    tension = np.broadcast_to(np.asarray(tension, dtype=float), (size,))
    gravity = np.asarray(gravity, dtype=float)
    r0, a = residual_and_tangent(chain, q, tension, gravity, _loads(chain, force, moment, size), joint_values, backend)
    # dr/dp (B, F, n) at fixed q, and the outputs' partials at fixed q (B, F, 4)
    drdp = np.zeros((size, nf, chain.dof))
    partial = np.zeros((size, nf, 4))
    kinked = np.zeros((size, nf), dtype=bool)
    y0 = None
    for k, p in enumerate(perturbations):
        chains = [m.chains[index] for m in p.models]
        if p.method == "stiffness":
            dk = p.base_weight * chain.stiffness_for(joint_values) + sum(
                w * c.stiffness_for(joint_values) for w, c in zip(p.weights, chains))
            drdp[:, k] = -(q - chain.rest_q) @ dk.T
            continue
        rs = [residual_and_tangent(c, q, tension, gravity, _loads(c, force, moment, size), joint_values, backend)[0]
              for c in chains]
        drdp[:, k] = p.base_weight * r0 + sum(w * r for w, r in zip(p.weights, rs))
        if p.central:  # one-sided differences (r0 ~ 0 at the equilibrium) that disagree: a kink
            fwd, bwd = (rs[1] - r0) / p.step, (r0 - rs[0]) / p.step
            scale = np.maximum(np.abs(fwd).max(axis=-1), np.abs(bwd).max(axis=-1))
            kinked[:, k] = np.abs(fwd - bwd).max(axis=-1) > KINK * scale + 1e-300
        if y0 is None and p.base_weight:
            y0 = _outputs(chain, q)
        partial[:, k] = (p.base_weight * y0 if p.base_weight else 0.0) + sum(
            w * _outputs(c, q) for w, c in zip(p.weights, chains))
    # dy/dq (B, 4, n): the fingertip's point Jacobian and minus the tendon's gradient
    g = np.concatenate([forward(chain, q).point_jacobian(chain.tip_frame), -tendon_gradient(chain, q)[:, None, :]],
                       axis=1)
    kt = -a
    sym = 0.5 * (kt + np.swapaxes(kt, -1, -2))
    finite = np.all(np.isfinite(kt), axis=(-2, -1))
    eig = np.full(size, np.nan)
    cond = np.full(size, np.inf)
    if finite.any():
        eig[finite] = np.linalg.eigvalsh(sym[finite])[:, 0]
        cond[finite] = np.linalg.cond(kt[finite])
    adjoint = method == "adjoint" or (method == "auto" and 4 < nf)
    dy = np.full((size, nf, 4), np.nan)
    reasons = []
    for b in range(size):
        why = ""
        if converged is not None and not bool(np.asarray(converged)[b]):
            why = "the equilibrium did not converge"
        elif not finite[b] or cond[b] > SINGULAR:
            why = f"the tangent stiffness is singular (condition number {cond[b]:.3g}): no derivative"
        elif not eig[b] > 0:
            why = (f"the equilibrium is unstable (the tangent stiffness has the eigenvalue {eig[b]:.4g} <= 0): "
                   "no derivative of the state the finger is in")
        if not why:
            if adjoint:  # (dr/dq)^T lambda = (dy/dq)^T, dy/dp = -lambda^T dr/dp
                lam = np.linalg.solve(a[b].T, g[b].T)  # (n, 4)
                dy[b] = -(drdp[b] @ lam) + partial[b]
            else:  # dq/dp = -(dr/dq)^-1 dr/dp
                dq = -np.linalg.solve(a[b], drdp[b].T)  # (n, F)
                dy[b] = (g[b] @ dq).T + partial[b]
        row = []
        for k, p in enumerate(perturbations):
            if why:
                row.append(why)
            elif kinked[b, k]:
                dy[b, k] = np.nan
                row.append(f"{p.field} has a kink at {p.value:g}: the residual's one-sided differences disagree "
                           "(no derivative)")
            else:
                row.append("")
        reasons.append(tuple(row))
    return FingerDerivatives(dy[..., :3], dy[..., 3], tuple(reasons), eig, cond)


# ============================================================================ the gripper's equilibrium
@dataclass(frozen=True, eq=False)
class Sensitivity:
    """The derivatives of a gripper's equilibrium with respect to one design field.

    Attributes:
        field: the field path; ``value``: its value (field units).
        d_tip_position: finger name -> (3,) fingertip position, m per unit of the field (palm
            frame), or None where it is not differentiable (``reasons`` says why).
        d_tendon_travel: finger name -> tendon travel, m per unit, or None.
        reasons: finger name -> why there is no derivative ("" where there is one).
        method: ``"stiffness"`` or ``"residual"`` (how ``dr/dp`` was formed, see the module).
        step: the difference step h (field units).
    """

    field: str
    value: float
    d_tip_position: Mapping[str, Optional[np.ndarray]]
    d_tendon_travel: Mapping[str, Optional[float]]
    reasons: Mapping[str, str] = dataclass_field(default_factory=dict)
    method: str = "residual"
    step: float = 0.0

    def to_dict(self) -> dict:
        """The JSON record: ``field``, ``value``, ``d_tip_position`` {finger: [dx, dy, dz] or null},
        ``d_tendon_travel`` {finger: number or null}, ``differentiable`` {finger: bool},
        ``reasons``, ``method``, ``step``."""
        return {"field": self.field, "value": self.value,
                "d_tip_position": {n: None if v is None else [float(x) for x in v] for n, v in self.d_tip_position.items()},
                "d_tendon_travel": {n: None if v is None else float(v) for n, v in self.d_tendon_travel.items()},
                "differentiable": {n: v is not None for n, v in self.d_tip_position.items()},
                "reasons": dict(self.reasons), "method": self.method, "step": self.step}


def equilibrium_sensitivities(design: FieldDesign, tension, fields: Sequence[str], tip_force=None, tip_moment=None,
                              finger: Optional[str] = None, gravity: bool = True,
                              options: SolverOptions = SolverOptions(), method: str = "auto",
                              equilibria: Optional[Mapping[str, Equilibrium]] = None,
                              steps: Optional[Mapping[str, float]] = None,
                              model: Optional[CompiledGripper] = None) -> list[Sensitivity]:
    """The sensitivities of every finger's (or the named finger's) fingertip position and tendon
    travel at the equilibrium of :func:`~softrigid.analysis.gripper.solve_gripper` (the same
    arguments) to each design field of ``fields`` (field paths with values in ``design.values``).

    ``equilibria``/``model``: the solved equilibria and the design compiled at its values, reused
    if given (else solved here); ``steps``: field -> difference step h (default ``STEP * |p|``).

    Raises:
        DesignError: naming a field that is not in the design, that the design refuses either
            side of its value, or that changes the model's unknowns.
    """
    if not fields:
        raise DesignError("fields", "name at least one field")
    for name in fields:
        if list(fields).count(name) > 1:
            raise DesignError(name, "is named twice")
    model = model or CompiledGripper.from_gripper(design.gripper())
    if equilibria is None:
        equilibria = solve_gripper(model, tension, tip_force, tip_moment, finger, gravity, options)
    perturbations = [perturb(design, name, model, (steps or {}).get(name)) for name in fields]
    g = np.asarray(model.gripper.gravity) if gravity else np.zeros(3)
    backend = "compiled" if options.backend == "compiled" else "numpy"
    per_finger = {}
    for i, chain in enumerate(model.chains):
        name = chain.finger.name
        if name not in equilibria:
            continue
        eq = equilibria[name]
        per_finger[name] = finger_derivatives(i, model, eq.q[None], np.asarray(eq.tension)[None], g, perturbations,
                                              tip_force, tip_moment, backend=backend, method=method,
                                              converged=np.asarray(eq.converged)[None])
    out = []
    for k, p in enumerate(perturbations):
        tips, travels, reasons = {}, {}, {}
        for name, d in per_finger.items():
            why = d.reason[0][k]
            tips[name] = None if why else np.array(d.d_tip_position[0, k])
            travels[name] = None if why else float(d.d_tendon_travel[0, k])
            reasons[name] = why
        out.append(Sensitivity(p.field, p.value, MappingProxyType(tips), MappingProxyType(travels),
                               MappingProxyType(reasons), p.method, p.step))
    return out


def sensitivity_table(sensitivities: Sequence[Sensitivity]) -> str:
    """Sensitivities for people (``softrigid solve --sensitivity``): per field and finger, the
    derivatives per unit of the field, or why there is none."""
    lines = ["sensitivity (per unit of the field; a relative change of 1 % moves the fingertip by value/100 "
             "times these):",
             f"  {'field':<36s} {'value':>11s}  {'finger':<8s} {'d tip x (m)':>12s} {'d tip y (m)':>12s} "
             f"{'d tip z (m)':>12s} {'d travel (m)':>12s}"]
    for s in sensitivities:
        for name, tip in s.d_tip_position.items():
            head = f"  {s.field:<36s} {s.value:>11.5g}  {name:<8s}"
            if tip is None:
                lines.append(f"{head} not differentiable: {s.reasons[name]}")
            else:
                lines.append(f"{head} " + " ".join(f"{x:>12.5g}" for x in tip) + f" {s.d_tendon_travel[name]:>12.5g}")
    return "\n".join(lines)
