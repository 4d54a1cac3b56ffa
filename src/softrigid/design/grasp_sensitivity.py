"""Exact sensitivities of a grasp and of its holding force, along the contact solver's path.

A grasp is a path: the contact solver (:class:`~softrigid.contact.ContactSolver`) goes from
one converged step to the next, and each step's residual ``r_k(x_k; s_k, p) = 0`` depends on
its start ``s_k`` (the fingers' ``q``, the solids' poses and the contact points at the end of
the step before: Coulomb friction acts on the slip over the step, so the path matters) and on
a field ``p`` of the design or of the scene. Differentiating the converged step with its
active contact set and its stick/slip states held (the solver's own semismooth Jacobian
``J_k = dr_k/dx_k`` at ``x_k``):

    dx_k/dp = -J_k^-1 (dr_k/dp + dr_k/ds_k ds_k/dp),     ds_k/dp from dx_{k-1}/dp,

one linear solve per step and field (forward mode: the derivative follows the path as the
state does, so a closing's last step, a release and every sample of a pull get theirs; every
field's on the one factorisation of ``J_k``). The bracket is the derivative of the residual
alone, by a forward difference of its evaluation (never of a solve) at the step's end ``x_k``:
the same step evaluated on the scene rebuilt at ``p + h`` (``h = STEP * |p|``), started from
``s_k + h ds_k/dp`` (:data:`~.path_solver.ZERO_STEP` for a field at 0), its active
contacts measured again there one to one (``ContactProblem.remeasured``: the contact set
held, no search over the body pairs; where a contact is not of the kinds measured so, the
solver's detection, matched by the candidates' keys), against the same evaluation at ``p`` (its contacts measured the same way at ``s_k``, so
that a field that changes nothing gives exactly 0). One evaluation a field and step. Its
truncation error is ``O(h)``: measured within 3e-5 (relative) of the central difference at
``p +- h`` on the ten fields of ``benchmarks/bench_sensitivity.py``; smaller steps lose more
to the evaluation's own rounding (1e-5: 2e-4, 1e-6: 1e-3).

Where the output is not differentiable, the result says so instead of giving a number: a
singular Jacobian (condition above :data:`~.sensitivity.SINGULAR`), a state change within
``+-h`` of the field's value (the contact law's one-sided differences disagree by more than
:data:`~.sensitivity.KINK`: its rows at ``p + h`` from the shadow's records (gaps, slips), at
``p - h`` from the records extrapolated there, which are smooth at a fixed contact set where
the law is not: a contact opening or closing, a contact at the stick/slip limit), a contact
of the step that detection does not find at the perturbed start, a limit point passed by the
closing (the path jumps there), a step that did not converge.

Assumptions stated where the user reads the result: the pull's displacements are the same
for every value of the field; the motor's fields (``scene.motor.tension_max``, or
``torque_max`` and ``pulley_radius`` under torque control: ``torque_max / (outputs *
pulley_radius)``; ``travel_max`` under position control) change every tension (travel) the
path is given in proportion to the motor's largest, as ``close_on`` steps it and ``resist``
holds it (a closing given its own largest tension leaves them out: 0); a pull's largest
force is the largest sampled force along the pull (``resist``), whose derivative is that
sample's at its displacement (at a smooth largest force ``dF/du = 0``, so the sample's own
displacement does not enter to first order; at a cusp, a state change at the peak, it is
the derivative of the branch the sample lies on).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from ..analysis.grasping import Grasp, Resistance, close_on, resist
from ..contact import BodyKind
from ..errors import DesignError
from ..model.scene import Scene
from .path_solver import PathSolver, SceneFields, StepDerivative

__all__ = ["SceneFields", "PathSolver", "StepDerivative", "GraspSensitivity", "ResistSensitivity", "grasp_sensitivities",
           "resist_sensitivities"]


# ============================================================================ the results
@dataclass(frozen=True, eq=False)
class GraspSensitivity:
    """The derivatives of a grasp's last step with respect to one field: ``d_normal_force``
    {object: N per unit} (the fingers' total normal force on it), ``d_tip_position`` {finger:
    (3,) m per unit}, or None with ``reason`` where not differentiable."""

    field: str
    value: float
    step: float
    normal_force: Mapping[str, float]
    d_normal_force: Optional[Mapping[str, float]]
    d_tip_position: Optional[Mapping[str, np.ndarray]]
    reason: str = ""

    def to_dict(self) -> dict:
        ok = self.d_normal_force is not None
        return {"field": self.field, "value": self.value, "step": self.step,
                "normal_force": dict(self.normal_force),
                "d_normal_force": dict(self.d_normal_force) if ok else None,
                "d_tip_position": {n: [float(v) for v in t] for n, t in self.d_tip_position.items()} if ok else None,
                "differentiable": ok, "reason": self.reason}


def _object_forces(d: StepDerivative, objects: Sequence[str], j: Optional[int]) -> dict:
    """Per object, the fingers' total normal force on it at the step (``j`` None) or its
    derivative for field ``j``."""
    out = {o: 0.0 for o in objects}
    for c, ((a, b), on) in enumerate(zip(d.bodies, d.active)):
        if not on or b.kind != BodyKind.SOLID or a.kind == BodyKind.SOLID or b.label not in out:
            continue
        v = d.x[d.base + 3 * c] if j is None else d.dx[j, d.base + 3 * c]
        out[b.label] += float(v)
    return out


def grasp_sensitivities(fields: SceneFields, names: Sequence[str], *, closing: Optional[dict] = None,
                        steps: Optional[Mapping[str, float]] = None) -> tuple[Grasp, PathSolver, list[GraspSensitivity]]:
    """Close the scene (``close_on``, its arguments in ``closing``) carrying the derivatives with
    respect to ``names``; the grasp, its solver and each field's :class:`GraspSensitivity` at
    the last step."""
    scene = fields.scene()
    closing = dict(closing or {})
    given = closing.get("tension_max") is not None or closing.get("travel_max") is not None
    solver = PathSolver(fields, names, steps, motor=not given)
    solver, grasp = close_on(scene, solver=solver, **closing)
    return grasp, solver, _grasp_records(scene, grasp, solver)


def _grasp_records(scene: Scene, grasp: Grasp, solver: PathSolver) -> list[GraspSensitivity]:
    last = grasp.steps[-1] if grasp.steps else None
    d = solver.derivative(last) if last is not None and last.converged else None
    objects = [o.name for o in scene.objects]
    out = []
    for j, name in enumerate(solver.names):
        value, h = solver.values[j], solver.steps_h[j]
        if d is None:
            out.append(GraspSensitivity(name, value, h, {}, None, None,
                                        "the grasp's last step did not converge: no derivative"))
            continue
        forces = _object_forces(d, objects, None)
        why = d.reasons[j] or ("the closing passed a limit point (the path jumps there): no derivative"
                               if grasp.events else "")
        if why:
            out.append(GraspSensitivity(name, value, h, forces, None, None, why))
            continue
        out.append(GraspSensitivity(name, value, h, forces, _object_forces(d, objects, j),
                                    {f: d.d_tips[j, k].copy() for k, f in enumerate(grasp.finger_names)}))
    return out


@dataclass(frozen=True, eq=False)
class ResistSensitivity:
    """The derivative of ``resist``'s largest force (displacement control) with respect to one
    field: ``d_max_force`` N per unit of the field, or None with ``reason``. ``at``: what was
    differentiated (the largest sampled force along the pull, at its displacement)."""

    field: str
    value: float
    step: float
    max_force: float
    d_max_force: Optional[float]
    reason: str = ""
    at: str = ""

    def to_dict(self) -> dict:
        return {"field": self.field, "value": self.value, "step": self.step, "max_force": self.max_force,
                "d_max_force": self.d_max_force, "differentiable": self.d_max_force is not None,
                "reason": self.reason, "at": self.at}


def resist_sensitivities(fields: SceneFields, names: Sequence[str], direction: Sequence[float], *,
                         hold: str = "torque", object_name: Optional[str] = None,
                         steps: Optional[Mapping[str, float]] = None,
                         **options) -> tuple[Resistance, list[ResistSensitivity]]:
    """``resist`` (displacement control; ``options`` its other arguments) on the scene, carrying
    the derivatives with respect to ``names``; the result and each field's
    :class:`ResistSensitivity` of its largest force.

    The largest force is the largest sampled pull force; its derivative is that sample's at
    its displacement, by the derivatives carried along the closing, the release and the pull
    (see the module docstring). Not differentiable where the path to that sample is not (a
    state change, a limit point of the closing), where the pull found no force (0 N), or
    where the search stopped at its limit (``failure == "none"``: ``max_force`` is then the
    search's bound, not the grasp's).

    Raises:
        DesignError: for ``hold="position"`` (the held travel depends on the field: not
            carried) or a force-controlled search (its largest force is a bisection's load).
    """
    if hold != "torque":
        raise DesignError("hold", "sensitivities of resist are carried with the motor holding its torque only")
    if options.get("control", "displacement") != "displacement":
        raise DesignError("control", "sensitivities of resist need displacement control (a force-controlled "
                                     "search's largest force is the bisection's load, not a state's)")
    scene = fields.scene()
    solver = PathSolver(fields, names, steps)
    closing = close_on(scene, solver=solver)
    result = resist(scene, direction, hold=hold, object_name=object_name, closing=closing, **options)
    peak = None
    for res, d in solver.derivatives.values():
        if res.converged and res.pull_force == result.max_force and d.x.size and result.max_force > 0:
            peak = d
    at = ("the largest sampled pull force, at "
          f"{1e3 * (result.peak_displacement or 0.0):.4g} mm along the pull (its displacement held)")
    out = []
    for j, name in enumerate(solver.names):
        value, h = solver.values[j], solver.steps_h[j]
        why = ""
        if closing[1].events:
            why = "the closing passed a limit point (the path jumps there): no derivative"
        elif result.failure == "none":
            why = "the search stopped at its limit (max_force or max_displacement), not at the grasp's: no derivative"
        elif peak is None:
            why = "no pull step holds the largest force: no derivative"
        elif peak.reasons[j]:
            why = peak.reasons[j]
        d = None if why else float(peak.dx[j, -1])  # the pull's force: the last unknown
        out.append(ResistSensitivity(name, value, h, float(result.max_force), d, why, at))
    return result, out
