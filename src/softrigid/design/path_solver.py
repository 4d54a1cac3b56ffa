"""The contact solver that carries the derivatives of its state along its path
(:class:`PathSolver`), and the scene addressed by its fields (:class:`SceneFields`): the
machinery of :mod:`softrigid.design.grasp_sensitivity` (whose docstring states the method,
its checks and its assumptions)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Optional, Sequence

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from scipy.linalg.lapack import dgecon

from ..analysis.grasping import solver_for
from ..contact import Candidate, ContactSolver, Solid, StepResult
from ..contact.load import Pull, StepLoad
from ..contact.records import candidate_key
from ..errors import DesignError
from ..mechanics.kernels import forward
from ..model.scene import Scene
from .sensitivity import KINK, SINGULAR, STEP, field_values

__all__ = ["SceneFields", "PathSolver", "StepDerivative"]

_ACTIVE = 1e-9  # N: a contact with a smaller normal force is open (the solver's records)
ZERO_STEP = 1e-6
"""The difference step of a field at 0, in its units (it has no scale of its own: 1 um of an
object's position, 1 urad of an angle): below the gaps of the contacts kept open within the
detection's margin, which a step of ``STEP`` (0.1 mm) crosses at most steps of a grasp (the
power cylinder's sideways position: 61 of 68)."""
FINER = (1e-2, 1e-4)
"""Where the residual's one-sided differences at the field's step disagree, they are taken
again at these fractions of it: a contact that closed within the step carries a small normal
force, and a step of the field that moves its gap by more than that force's share of it
crosses the law's kink at the fixed state (not a state change of the path). A disagreement
at the finest is a state change."""


@dataclass(frozen=True, eq=False)
class SceneFields:
    """A scene addressed by its fields: ``build({field: value})`` -> the validated
    :class:`~softrigid.model.scene.Scene` (design fields by their field paths, scene fields as
    ``scene.contact.friction``, ``scene.objects[0].position[1]``...; the fields not named keep
    their values), ``values``: the scene's value of every field differentiated."""

    build: Callable[[Mapping[str, float]], Scene]
    values: Mapping[str, float]

    def __post_init__(self) -> None:
        values = field_values(self.values)
        if not values:
            raise DesignError("sensitivity", "name at least one field")
        object.__setattr__(self, "values", values)

    def scene(self, changes: Optional[Mapping[str, float]] = None) -> Scene:
        return self.build(dict(changes or {}))


def _angle(rot: np.ndarray, axis: np.ndarray) -> float:
    """The angle (rad) of a rotation ``rot`` (3, 3) about the unit ``axis``:
    ``vee(R - R^T) / 2 = sin(t) axis``, ``trace(R) - axis^T R axis = 2 cos(t)``."""
    s = 0.5 * float(axis @ np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]]))
    return math.atan2(s, 0.5 * (float(np.trace(rot)) - float(axis @ rot @ axis)))


def _rotate(pose: np.ndarray, axis: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """``pose`` moved by ``dx`` = (translation (3,), rotation about ``axis`` (rad)), as the
    solver's displacement of a free solid (rotation about its origin)."""
    out = pose.copy()
    c, s = math.cos(dx[3]), math.sin(dx[3])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    out[:3, :3] = (np.eye(3) + s * k + (1 - c) * k @ k) @ pose[:3, :3]
    out[:3, 3] = pose[:3, 3] + dx[:3]
    return out


def _rebodied(c: Candidate, bodies: Mapping[int, object]) -> Candidate:
    """The candidate ``c`` on the bodies ``bodies[id(c.a)]``, ``bodies[id(c.b)]`` (another
    scene's same bodies; a shallow copy: its arrays are shared, never written)."""
    out = object.__new__(Candidate)
    out.__dict__.update(c.__dict__)
    out.__dict__["a"], out.__dict__["b"] = bodies[id(c.a)], bodies[id(c.b)]
    return out


@dataclass(frozen=True, eq=False)
class StepDerivative:
    """One converged step's derivatives (F fields): ``x`` its unknowns, ``dx`` (F, n) their
    derivatives (NaN rows where ``reasons`` says why not), the candidates' keys and which
    are active, per finger the fingertip's derivative ``d_tips`` (F, fingers, 3; made on first
    use by ``tips``); ``base``: the index of the first multiplier in ``x``."""

    x: np.ndarray
    dx: np.ndarray
    base: int
    keys: tuple
    active: tuple[bool, ...]
    bodies: tuple
    tips: Callable[[], np.ndarray]
    reasons: tuple[str, ...]

    @functools.cached_property
    def d_tips(self) -> np.ndarray:
        return self.tips()


@functools.lru_cache(maxsize=1)
def _threads():
    """The process's thread pools (threadpoolctl): the algebra of a step (a few hundred
    unknowns) runs on one BLAS thread, where more only wait on each other (on a loaded
    machine a threaded solve of ten columns took 11 ms instead of 0.2 ms)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _factor(a: np.ndarray):
    """The LU factors of ``a`` and its condition number (1-norm, LAPACK's estimate), or
    (None, inf) where it is singular."""
    try:
        factors = lu_factor(a, check_finite=False)
    except (ValueError, np.linalg.LinAlgError):
        return None, np.inf
    rcond, info = dgecon(factors[0], float(np.linalg.norm(a, 1)), norm="1")
    cond = 1.0 / rcond if info == 0 and rcond > 0 else np.inf
    return (factors if cond < SINGULAR else None), cond


def _motor_top(motor) -> float:
    """What a motor's closing scales its steps' tensions (or travels) by: its largest tension
    (N; derived ``torque_max / (outputs * pulley_radius)`` under torque control) or travel (m)."""
    return float(motor.tension_max if motor.tension_controlled else motor.travel_max)


@dataclass(frozen=True, eq=False)
class _Shadow:
    """A field's scene at ``p + h``: its contact problem (its state set by
    :meth:`PathSolver._shadow_residual`) and ``motor``: ``d ln(top) / dp`` of the motor's
    largest tension (or travel), which every given tension (travel) of the path follows."""

    h: float
    problem: object
    motor: float
    fingers_same: bool = False  # the fingers' own rows the same as the reference's (the field not theirs)


def _same_fingers(a, b) -> bool:
    """Whether two contact problems' fingers have the same rows at every state (their chains'
    arrays as the evaluation reads them, the gravity): a field that changes neither changes
    a step without contacts nor free solids."""
    if not np.array_equal(a.gravity, b.gravity) or len(a.chains) != len(b.chains):
        return False
    for c, d in zip(a.chains, b.chains):
        mine, theirs = c.layout + (c.stiffness, c.rest_q), d.layout + (d.stiffness, d.rest_q)
        if (c.reduction is None) != (d.reduction is None) or not all(np.array_equal(u, v) for u, v in zip(mine, theirs)):
            return False
        if c.reduction is not None and not np.array_equal(c.reduction, d.reduction):
            return False
    return True


class PathSolver(ContactSolver):
    """A :class:`~softrigid.contact.ContactSolver` that carries the derivatives of its state with
    respect to the fields of ``fields`` along its path (see the module docstring): after each
    converged step, ``derivative(result)`` gives that step's :class:`StepDerivative`.

    ``motor``: whether the path's given tensions (or travels) follow the scene's motor (its
    largest tension, as ``close_on`` and ``resist`` step them); False where the closing's
    largest tension is given instead (the motor's fields then change nothing).
    ``mark``/``back`` and ``snapshot``/``restore`` carry the derivatives with the state."""

    def __init__(self, fields: SceneFields, names: Sequence[str], steps: Optional[Mapping[str, float]] = None,
                 motor: bool = True):
        scene = fields.scene()
        base = solver_for(scene)
        super().__init__(base.problem.gripper, base.problem.solids, base.problem.options)
        p = self.problem
        self.names = tuple(names)
        self.values = tuple(fields.values.get(n, 0.0) for n in self.names)
        for n in self.names:
            if n not in fields.values:
                raise DesignError(n, f"has no value in the scene (fields: {', '.join(fields.values)})")
            if list(self.names).count(n) > 1:
                raise DesignError(n, "is named twice")
        self._fields = fields
        self._top = _motor_top(scene.motor)
        self._motor_position = not scene.motor.tension_controlled
        self._motor = bool(motor)
        self.steps_h = [float((steps or {}).get(n, STEP * abs(v) if v != 0.0 else ZERO_STEP))
                        for n, v in zip(self.names, self.values)]
        self._shadows = tuple(self._shadow_at(j, h) for j, h in enumerate(self.steps_h))
        # the scene at the fields' values, evaluated as the shadows are: what they are differenced against
        self._here = _Shadow(0.0, solver_for(fields.scene()).problem, 0.0)
        self._finer: dict = {}  # (field, level) -> its _Shadow at a finer step: _shadow
        self._minus: dict = {}  # field -> its scene's chains at p - h (the fingertips' central differences)
        self._body_maps: dict = {}  # id(a shadow's problem) -> (it, _bodies_of)
        nf = len(self.names)
        # the state's derivatives: the fingers' q (F, n_q), each solid's pose (F, O, 4): translation, angle
        self.d_q = np.zeros((nf, p.n_q))
        self.d_pose = np.zeros((nf, len(p.solids), 4))
        for j, shadow in enumerate(self._shadows):
            for i, (a, b) in enumerate(zip(p.solids, shadow.problem.solids)):
                self.d_pose[j, i, :3] = (b.pose[:3, 3] - a.pose[:3, 3]) / shadow.h
                self.d_pose[j, i, 3] = _angle(b.pose[:3, :3] @ a.pose[:3, :3].T, p.axis) / shadow.h
        self.why = [""] * nf  # why a field has no derivative from here on ("" where it has)
        self.d_external = np.zeros((nf, len(p.solids), 3))
        self.d_moment = np.zeros((nf, len(p.solids)))
        self._release = None  # while releasing: [the reaction's derivative (F, O, 4), steps, steps done]
        self._last: Optional[StepDerivative] = None  # the last converged step's
        self.derivatives: dict = {}  # id(StepResult) -> (it, StepDerivative)

    def _shadow_at(self, j: int, h: float) -> _Shadow:
        """Field ``j``'s scene at ``p + h``, checked to keep the unknowns."""
        n, v = self.names[j], self.values[j]
        try:
            scene = self._fields.scene({n: v + h})
            other = solver_for(scene).problem
        except DesignError as err:
            raise DesignError(n, f"the scene refuses its value {v + h:g} (a step of {h:g}): no derivative "
                                 f"here ({err})") from None
        p = self.problem
        if other.dof != p.dof or len(other.solids) != len(p.solids):
            raise DesignError(n, "changes the unknowns (the fingers' variables or the solids): no derivative at "
                                 "fixed unknowns")
        if (not scene.motor.tension_controlled) != self._motor_position:
            raise DesignError(n, "changes the motor's control: no derivative")
        motor = (_motor_top(scene.motor) - self._top) / (h * self._top) if self._motor else 0.0
        return _Shadow(h, other, motor, not motor and _same_fingers(p, other))

    # ------------------------------------------------------------------ the state's bookkeeping
    def mark(self) -> tuple:
        return super().mark() + (self.d_q, self.d_pose, tuple(self.why), self.d_external, self.d_moment)

    def back(self, mark: tuple) -> None:
        super().back(mark[:-5])
        self.d_q, self.d_pose, why, self.d_external, self.d_moment = mark[-5:]
        self.why = list(why)

    def snapshot(self) -> "PathSolver":
        # shared, not copied: the scenes and what was derived (immutable; a step's derivative
        # makes its fingertips' from the scenes)
        names = ("_shadows", "derivatives", "_finer", "_fields", "_minus", "_body_maps", "_last", "_here")
        kept = [getattr(self, n) for n in names]
        for n, empty in zip(names, ((), {}, {}, None, {}, {}, None, None)):
            setattr(self, n, empty)
        try:
            out = super().snapshot()
        finally:
            for n, v in zip(names, kept):
                setattr(self, n, v)
        for n, v in zip(names, kept):
            setattr(out, n, v)
        return out

    def derivative(self, result: StepResult) -> Optional[StepDerivative]:
        kept = self.derivatives.get(id(result))
        return None if kept is None or kept[0] is not result else kept[1]

    # ------------------------------------------------------------------ steps
    def release(self, names: Sequence[str], steps: int = 8) -> StepResult:
        """:meth:`ContactSolver.release`, with the derivative of the fixture's reaction (the
        release ramps it to zero over ``steps`` steps, ``(1 - k / steps)`` of it at the k-th:
        those loads depend on the field). The reaction is the held solids' imbalance at the
        held state with the fixture gone; its derivative that of the residual's rows."""
        p = self.problem
        before = p.n_u
        held = self._held_load()
        x = self._x(p.candidates, held)
        last = self._last
        reaction = np.zeros((len(self.names), len(p.solids), 4))
        mark = self.mark()
        try:
            self.hold(False, names)
            xr = np.concatenate([x[:p.n_q], np.zeros(p.n_u), x[p.n_q + before:]])
            start = (self.q, p.start_poses, p.solids)
            r0 = None
            for j, shadow in enumerate(self._shadows):
                if self.why[j]:
                    continue
                if last is None or last.dx.shape[1] != x.size:
                    self.why[j] = "the state before the release has no derivative"
                    continue
                dxr = np.concatenate([last.dx[j, :p.n_q], np.zeros(p.n_u), last.dx[j, p.n_q + before:]])
                r, _, why = self._shadow_residual(j, shadow, held, xr + shadow.h * dxr, start, p.candidates)
                if why:
                    self.why[j] = why
                    continue
                if r0 is None:
                    r0 = self._reference(held, xr, start, p.candidates)
                if isinstance(r0, str):
                    self.why[j] = r0
                    continue
                dr = (r - r0[0]) / shadow.h
                for k, i in enumerate(p.free):
                    reaction[j, i, :3] = self.d_external[j, i] - dr[p.n_q + 4 * k:p.n_q + 4 * k + 3]
                    reaction[j, i, 3] = self.d_moment[j, i] - dr[p.n_q + 4 * k + 3]
            why = list(self.why)
        finally:
            self.back(mark)
        self.why = why
        self._release = [reaction, int(steps), 0]
        try:
            return super().release(names, steps)
        finally:
            self._release = None

    def step(self, tensions=None, external=None, travel=None, external_moment=None, pull=None,
             budget=None) -> StepResult:
        """:meth:`ContactSolver.step`, then (where it converged) the derivatives of its end."""
        before = self.mark()
        ext_from, mom_from, tens_from = self.external, self.external_moment, self.finger_tensions.copy()
        res = super().step(tensions, external, travel, external_moment, pull, budget)
        if self._release is not None:
            self._release[2] += 1
        if not res.converged:
            return res
        with _threads().limit(limits=1, user_api="blas"):
            self._after_step(res, before, ext_from, mom_from, tens_from, tensions, external, travel,
                             external_moment, pull)
        return res

    def _after_step(self, res, before, ext_from, mom_from, tens_from, tensions, external, travel, external_moment,
                    pull) -> None:
        """The derivatives of a converged step's end (:meth:`step`'s arguments)."""
        p = self.problem
        if self._release is not None:  # the release's ramp: (1 - k / steps) of the reaction
            reaction, steps, k = self._release
            d_ext, d_mom = (1.0 - k / steps) * reaction[..., :3], (1.0 - k / steps) * reaction[..., 3]
        elif external is None:  # the loads on the solids kept
            d_ext, d_mom = self.d_external, self.d_moment
        else:  # given: the same for every value of the field
            d_ext, d_mom = np.zeros_like(self.d_external), np.zeros_like(self.d_moment)
        pulled = None if pull is None else Pull(int(pull[0]), np.asarray(pull[1], float) /
                                               np.linalg.norm(pull[1]), float(pull[2]))
        end_t = tens_from if travel is not None else np.broadcast_to(np.asarray(tensions, float), (len(p.chains),))
        load = StepLoad(tens_from, np.array(end_t, dtype=float), ext_from,
                        ext_from if external is None else np.asarray(external, dtype=float), mom_from,
                        mom_from if external_moment is None else np.asarray(external_moment, dtype=float),
                        0.0, None if travel is None else float(travel), pulled)
        self.d_external, self.d_moment = d_ext, d_mom
        if load.position != self._motor_position:  # a limit point followed in travel under tension control
            for j, shadow in enumerate(self._shadows):
                if shadow.motor and not self.why[j]:
                    self.why[j] = (f"{self.names[j]}: a step in the other control than the motor's (a limit point "
                                   "followed): the motor field's derivative is not carried")
        self._propagate(before, res, load)

    def _base_residual(self, load: StepLoad, x: np.ndarray):
        p = self.problem
        size = p.size(load)
        r, a = np.zeros(size), np.zeros((size, size))
        data = p.data(load)
        p.evaluate(data, 0, x, 1.0, r, a)
        return r, a, data

    def _shadow(self, j: int, level: int) -> _Shadow:
        """Field ``j``'s scene at ``p + h``: the field's own step (level 0), or ``FINER[level -
        1]`` times it (made on first use)."""
        if level == 0:
            return self._shadows[j]
        key = (j, level)
        if key not in self._finer:
            self._finer[key] = self._shadow_at(j, FINER[level - 1] * self.steps_h[j])
        return self._finer[key]

    def _bodies_of(self, shadow) -> dict:
        """id(a body of this solver's problem) -> the same body of ``shadow`` (a problem)."""
        known = self._body_maps.get(id(shadow))
        if known is not None and known[0] is shadow:
            return known[1]
        p = self.problem
        mine, theirs = p.fingers + p.solid_bodies, shadow.fingers + shadow.solid_bodies
        if len(mine) != len(theirs) or any(a.label != b.label for a, b in zip(mine, theirs)):
            raise DesignError(self.names[0], "changes the gripper's or the scene's bodies: no derivative")
        out = {id(a): b for a, b in zip(mine, theirs)}
        self._body_maps[id(shadow)] = (shadow, out)
        return out

    def _shadow_residual(self, j: int, shadow: _Shadow, load: StepLoad, x: np.ndarray, start: tuple,
                         cands: Sequence, prior: Optional[Sequence] = None):
        """The residual of the step ``load`` at ``x`` with the candidates ``cands`` (the
        step's: its contact set held) on the scene at ``p + h`` (``shadow``), from the start
        ``start`` = (q list, start poses, solids) moved by ``h`` times the derivatives: the
        candidates measured again there one to one (``ContactProblem.remeasured``: no search),
        or where that does not hold found by the solver's detection (from ``prior``, the
        candidates before the step) and matched by their keys. Returns (r, the evaluation's
        data, "") or (None, None, why)."""
        p = self.problem
        other, h = shadow.problem, shadow.h
        q0, poses0, solids0 = start
        q_start = np.concatenate(q0) + h * self.d_q[j]
        poses = [g if not d.any() else _rotate(g, p.axis, h * d) for g, d in zip(poses0, self.d_pose[j])]
        other.solids = [Solid(s.name, s.shape, g, b.fixed, s.mass, s.center_of_mass)
                        for s, g, b in zip(other.solids, poses, solids0)]
        other.start_poses = poses
        other.free = [i for i, s in enumerate(other.solids) if not s.fixed]
        other.n_u = 4 * len(other.free)
        bodies = self._bodies_of(other)
        here = [_rebodied(c, bodies) for c in cands]
        x_start = np.concatenate([q_start, np.zeros(other.n_u)])
        base = p.n_q + p.n_u
        mult = x[base:base + 3 * len(cands)].reshape(-1, 3)
        # the active contacts measured again (an open one's rows read its multipliers and its
        # gap at x, not its start: it stays the step's)
        active = [k for k, m in enumerate(mult) if m[0] > _ACTIVE]
        measured = other.remeasured(x_start, [here[k] for k in active])
        if measured is not None:
            for k, c in zip(active, measured):
                here[k] = c
            measured = here
        else:
            sticking = [bool(m[0] > _ACTIVE and float(np.linalg.norm(m[1:])) < p.options.friction * m[0] * (1 - 1e-6))
                        for m in mult]
            before = list(cands) if prior is None else prior
            measured, why = self._by_detection(j, other, x_start, cands, sticking, before, bodies)
            if why:
                return None, None, why
        other.candidates = measured
        if shadow.motor:  # the given tensions (or travel) follow the motor's largest
            if load.position:
                load = replace(load, travel=load.travel * (1.0 + h * shadow.motor))
            else:
                load = replace(load, tensions=load.tensions * (1.0 + h * shadow.motor))
        if np.any(self.d_external[j]) or np.any(self.d_moment[j]):
            load = replace(load, external=load.external + h * self.d_external[j],
                           moment=load.moment + h * self.d_moment[j])
        size = other.size(load)
        r, a = np.zeros(size), np.zeros((size, size))
        data = other.data(load)
        other.evaluate(data, 0, x, 1.0, r, a)
        if not np.all(np.isfinite(r)):
            return None, None, f"{self.names[j]}: the perturbed step cannot be evaluated: no derivative"
        return r, data, ""

    def _reference(self, load: StepLoad, x: np.ndarray, start: tuple, cands: Sequence,
                   prior: Optional[Sequence] = None):
        """:meth:`_shadow_residual` at the fields' values (the scene built and its candidates
        measured again at the start as the shadows' are): what the shadows' residuals are
        differenced against, so that a field that changes nothing gives exactly 0 and the
        differences hold no mismatch between a measurement and the step's own detection.
        Returns (r, data) or why not."""
        r, data, why = self._shadow_residual(0, self._here, load, x, start, cands, prior)
        return why if why else (r, data)

    def _by_detection(self, j: int, other, x_start: np.ndarray, cands: Sequence, sticking: Sequence[bool],
                  prior: Sequence, bodies: dict):
        """The step's candidates ``cands`` as the solver's detection finds them on ``other`` at
        ``x_start`` (a line contact's ends polished from their detection points: those points
        enter the residual): from the candidates ``prior`` (the ends from their face points),
        wider (a later round's), else afresh; of two with a key, the one nearer the step's
        own (``sticking``: which of ``cands`` stick). Returns (the candidates, "") or (None, why)."""
        p = self.problem
        options: dict = {}
        prior_here = [_rebodied(c, bodies) for c in prior]
        for margin, fresh in ((1.0, False), (4.0, False), (4.0, True)):
            other.candidates = [] if fresh else prior_here
            for c in other.detect(x_start, margin * p.options.margin):
                options.setdefault(candidate_key(c), []).append(c)
            if all(candidate_key(c) in options for c in cands):
                break
        out = []
        for c, stuck in zip(cands, sticking):
            near = options.get(candidate_key(c))
            if near:
                out.append(min(near, key=lambda d: float(np.sum((d.start_a - c.start_a) ** 2))))
                continue
            if stuck:
                return None, (f"{self.names[j]}: a sticking contact of the step ({c.a.label} on {c.b.label}) is not "
                              "found at the perturbed start (a change of the contact set): no derivative")
            # an open or sliding contact not found so (a line contact's end at its face's edge
            # is found as one point there): the step's own candidate, its start points
            # unperturbed (a sliding contact's force is mu lambda_n along its slip, whose
            # direction in the closing plane they do not change; an open one's rows read its gap)
            out.append(_rebodied(c, bodies))
        return out, ""

    def _kinked(self, shadow: _Shadow, values: np.ndarray, shifted: np.ndarray, x: np.ndarray) -> bool:
        """Whether the contact law has a kink between ``p - h`` and ``p + h`` at ``x`` (a
        contact opening or closing, or at the stick/slip limit): its rows' one-sided
        differences disagree, the rows at ``p + h`` from the records ``shifted`` (C, 3) of the
        shadow's evaluation, those at ``p - h`` from the records extrapolated to there
        (``2 v - v+``: the records, gaps and slips, are smooth in the field at a fixed
        contact set; the law is not)."""
        if not len(values):
            return False
        p, o = self.problem, self.problem.options
        po = shadow.problem.options
        here = p.law_residual(values, x, o.friction, o.compliance)
        plus = p.law_residual(shifted, x, po.friction, po.compliance)
        minus = p.law_residual(2.0 * values - shifted, x, 2.0 * o.friction - po.friction,
                               2.0 * o.compliance - po.compliance)
        h = shadow.h
        fwd, bwd = (plus - here) / h, (here - minus) / h
        scale = max(float(np.abs(fwd).max()), float(np.abs(bwd).max()))
        noise = 1e-9 * max(1.0, float(np.abs(plus).max()), float(np.abs(minus).max())) / h
        return bool(float(np.abs(fwd - bwd).max()) > KINK * scale + noise)  # (a field the law does not read: 0)

    def _propagate(self, before: tuple, res: StepResult, load: StepLoad) -> None:
        p = self.problem
        after = self.mark()
        q0, start_poses, solids0, free0, n_u0 = before[0], before[10], before[11], before[12], before[13]
        cands = list(p.candidates)
        # the step's unknowns at its end, from the state the step recorded
        u = np.zeros((len(free0), 4))
        for k, i in enumerate(free0):
            u[k, :3] = res.solid_poses[i][:3, 3] - start_poses[i][:3, 3]
            u[k, 3] = _angle(res.solid_poses[i][:3, :3] @ start_poses[i][:3, :3].T, p.axis)
        lam = [self.multipliers.get(candidate_key(c), np.zeros(3)) for c in cands]
        tail = [[float(np.max(res.finger_tensions))]] if load.position else []
        if load.pull is not None:
            tail.append([res.pull_force])
        x = np.concatenate([np.concatenate(res.q), u.ravel()] + [np.asarray(v, float) for v in lam] +
                           [np.asarray(t, float) for t in tail])
        p.start_poses, p.solids, p.free, p.n_u = start_poses, solids0, free0, n_u0
        try:
            r, a, _ = self._base_residual(load, x)
            finite = bool(np.all(np.isfinite(r)) and np.all(np.isfinite(a)))
            factors, cond = _factor(a) if finite else (None, np.inf)
            if factors is not None and float(np.max(np.abs(r) / p.scale(load), initial=0.0)) > 1e-8:
                # one Newton step: an open contact's multipliers (kept from before) to zero
                x = x - lu_solve(factors, r)
                r, a, _ = self._base_residual(load, x)
                finite = bool(np.all(np.isfinite(r)) and np.all(np.isfinite(a)))
                factors, cond = _factor(a) if finite else (None, np.inf)
            n_f = len(self.names)
            dx = np.full((n_f, x.size), np.nan)
            reasons = list(self.why)
            rhs = {}  # field -> dr/dp (its forward difference)
            base = p.n_q + p.n_u
            mult = x[base:base + 3 * len(cands)].reshape(-1, 3)
            active = tuple(bool(m[0] > _ACTIVE) for m in mult)
            start = (q0, start_poses, solids0)
            reference = None  # the residual at the field's value with the candidates measured as the shadows'
            for j in range(n_f):
                if reasons[j]:
                    continue
                if not cond < SINGULAR:
                    reasons[j] = f"the contact Jacobian is singular (condition number {cond:.3g}): no derivative"
                    continue
                if not cands and not p.n_u and self._shadows[j].fingers_same:
                    rhs[j] = np.zeros(x.size)  # the residual is the fingers' alone, which the field leaves
                    continue
                if reference is None:
                    reference = self._reference(load, x, start, cands, before[14])
                if isinstance(reference, str):
                    reasons[j] = reference
                    continue
                for level in range(len(FINER) + 1):  # the field's step, then finer ones past a kink of the step
                    shadow = self._shadow(j, level)
                    rj, shifted, why = self._shadow_residual(j, shadow, load, x, start, cands, before[14])
                    if why:
                        reasons[j] = why
                        break
                    if not self._kinked(shadow, reference[1].values, shifted.values, x):
                        break
                else:
                    reasons[j] = (f"{self.names[j]}: a state change within {shadow.h:g} of its value at tension "
                                  f"{res.tension:.4g} N (a contact opening or closing, or at the stick/slip limit: "
                                  "the residual's one-sided differences disagree): no derivative")
                if reasons[j]:
                    continue
                rhs[j] = (rj - reference[0]) / shadow.h
            if rhs:  # dx/dp = -J^-1 dr/dp, every field at once on the one factorisation
                columns = list(rhs)
                dx[columns] = -lu_solve(factors, np.stack([rhs[j] for j in columns], axis=1)).T
        finally:
            self.back(after)
        # the state's derivatives for the next step
        d_q = self.d_q.copy()
        d_pose = self.d_pose.copy()
        for j in range(n_f):
            self.why[j] = reasons[j]
            if reasons[j]:
                continue
            d_q[j] = dx[j, :p.n_q]
            for k, i in enumerate(free0):
                d_pose[j, i] += dx[j, p.n_q + 4 * k:p.n_q + 4 * k + 4]
        self.d_q, self.d_pose = d_q, d_pose
        bodies = tuple((c.a, c.b) for c in cands)
        q = [np.array(v, dtype=float) for v in res.q]
        d = StepDerivative(x, dx, base, tuple(candidate_key(c) for c in cands), active, bodies,
                           functools.partial(self._tips, q, dx, tuple(reasons)), tuple(reasons))
        self._last = d
        self.derivatives[id(res)] = (res, d)

    def _tips(self, q: Sequence[np.ndarray], dx: np.ndarray, reasons: tuple) -> np.ndarray:
        """The fingertips' derivatives (F, fingers, 3) at a step's end ``q`` (per finger) of the
        unknowns' derivatives ``dx``: the central difference of the fingertip along
        ``(q + t dq, p + t)`` (the chains of the scenes at ``p +- h``; NaN where no derivative)."""
        p = self.problem
        out = np.full((len(self.names), len(p.chains), 3), np.nan)
        for j, shadow in enumerate(self._shadows):
            if reasons[j]:
                continue
            h = shadow.h
            if j not in self._minus:
                try:
                    self._minus[j] = solver_for(self._fields.scene({self.names[j]: self.values[j] - h})).problem.chains
                except DesignError:  # the field at a bound of its values: the forward difference
                    self._minus[j] = None
            minus, back = (self._minus[j], -1.0) if self._minus[j] is not None else (p.chains, 0.0)
            for f in range(len(p.chains)):
                s, e = p.q_start[f], p.q_start[f + 1]
                ends = [forward(c, q[f] + side * h * dx[j, s:e]).pose(c.tip_frame)[:3, 3]
                        for side, c in ((back, minus[f]), (1.0, shadow.problem.chains[f]))]
                out[j, f] = (ends[1] - ends[0]) / ((1.0 - back) * h)
        return out
