"""Grasping a scene: close the gripper on its objects, then load a held object until the
grasp fails (:mod:`softrigid.analysis.contact` does the statics of each step).

* :func:`close_on` follows the motor along the scene's closing: in tension control every
  tendon carries the motor's tension through the differential (a finger that meets the
  object stops, the other goes on closing); in position control the motor holds the sum
  of the tendon travels and the fingers share it by equilibrium under one tension.
* :func:`resist` then holds the motor (its torque, or its position for a
  non-backdrivable drive) and raises an external force on the object along a direction,
  step by step with bisection at the first failure, and says how the grasp failed.
* :func:`friction_capacity` bounds what friction can hold at a held state: the largest
  load along a direction that the contact forces, their normal components kept, can
  balance inside their Coulomb cones (a linear program over inscribed and circumscribed
  polygons of the cones: a lower and an upper bound of the cone's answer). Along a
  direction in which the contact normals do no work (a pull across the closing plane),
  a load above the upper bound has no equilibrium at those normal forces: ``resist``
  then reports the failure as certified; otherwise a failed load step is reported as
  not certified (the Newton solve did not converge, which proves nothing).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from scipy.optimize import linprog

from ..errors import ConvergenceError, DesignError
from ..model.scene import Scene
from ..contact import (BodyKind, ContactOptions, ContactRecord, ContactSolver, Solid, StepResult, body_geometry,
                       finger_bodies)
from ..mechanics.kernels import forward
from .limits import LimitEvent, through_limit
from .gripper import CompiledGripper

Array = NDArray[np.float64]


def solver_for(scene: Scene, friction: Optional[float] = None, options: Optional[ContactOptions] = None) -> ContactSolver:
    """A :class:`ContactSolver` for the scene: its gripper, objects and palm, its contact law."""
    contact = scene.contact
    mu = contact.friction if friction is None else float(friction)
    if not np.isfinite(mu) or mu < 0:
        raise DesignError("friction", f"must be finite and >= 0, got {mu!r}")
    base = options or ContactOptions()
    compliance = base.compliance
    if contact.model == "compliant":
        compliance = 1.0 / float(contact.stiffness)
    options = replace(base, friction=mu, compliance=compliance)
    solids = []
    for o in scene.objects:
        solids.append(Solid(o.name, o.shape, o.pose, o.fixed, float(o.mass or 0.0), np.asarray(o.center_of_mass)))
    palm = getattr(scene.gripper, "palm", None)
    if palm is not None:
        solids.append(Solid("palm", palm.shape, palm.pose, True))
    return ContactSolver(CompiledGripper.from_gripper(scene.gripper), solids, options)


@dataclass(frozen=True, eq=False)
class Grasp:
    """The steps of a closing (or of a load history) on a scene. ``released``: with
    ``close_on(release=True)``, the free objects let go and the step (its index) of each;
    ``held``: those that never found an equilibrium free (held to the end); ``events``: the
    limit points the closing passed under tension control (:class:`~.limits.LimitEvent`)."""

    finger_names: tuple[str, ...]
    object_names: tuple[str, ...]
    control: str
    steps: tuple[StepResult, ...]
    released: tuple[tuple[str, int], ...] = ()
    held: tuple[str, ...] = ()
    events: tuple[LimitEvent, ...] = ()

    @property
    def converged(self) -> bool:
        return all(s.converged for s in self.steps)

    def as_dict(self, chains=None) -> dict:
        """The JSON layout of ``softrigid grasp --json`` (with the fingers' ``chains``: each
        finger's phalanx boxes, ``links``, at every step)."""
        out = {"steps": [step_dict(self, s, chains) for s in self.steps],
               "events": [e.as_dict() for e in self.events]}
        if self.released or self.held:
            out["released"] = [{"name": name, "step": k} for name, k in self.released]
            out["held"] = list(self.held)
        return out


def link_boxes(chain, q) -> list[dict]:
    """Each phalanx of a finger at ``q`` as its posed box, the contact solver's body
    (:func:`softrigid.contact.body_geometry`): ``center`` (3,) m, ``rotation`` (3, 3) and
    ``size`` (full edge lengths: length, height, width; m), palm frame."""
    state = forward(chain, np.asarray(q, dtype=float))
    out = []
    for body in finger_bodies([chain]):
        if body.kind != BodyKind.LINK:
            continue
        shape, pose = body_geometry(body, chain, state, None)
        out.append({"center": [float(v) for v in pose[:3, 3]], "rotation": [[float(v) for v in row] for row in pose[:3, :3]],
                    "size": [float(v) for v in shape.size]})
    return out


def step_dict(grasp: Grasp, s: StepResult, chains=None) -> dict:
    """One step of ``softrigid grasp --json``; with the fingers' ``chains``, each finger's
    posed phalanx boxes (``links``: :func:`link_boxes`)."""
    return {
        "tension": float(s.tension),
        "converged": bool(s.converged),
        **({"message": s.message} if s.message else {}),
        "fingers": [{"name": name, "tension": float(s.finger_tensions[f]), "tendon_travel": float(s.tendon_travel[f]),
                     "q": [float(v) for v in s.q[f]], "tip_position": [float(v) for v in s.tip_positions[f]],
                     **({} if chains is None else {"links": link_boxes(chains[f], s.q[f])})}
                    for f, name in enumerate(grasp.finger_names)],
        "contacts": [c.as_dict() for c in s.contacts],
        "objects": [{"name": name, "position": [float(v) for v in s.solid_poses[i][:3, 3]],
                     "rotation": [[float(v) for v in row] for row in s.solid_poses[i][:3, :3]]}
                    for i, name in enumerate(grasp.object_names)],
    }


def close_on(scene: Scene, tension_max: Optional[float] = None, steps: Optional[int] = None,
             friction: Optional[float] = None, travel_max: Optional[float] = None,
             solver: Optional[ContactSolver] = None, release: bool = False,
             through_limits: bool = True) -> tuple[ContactSolver, Grasp]:
    """Close the scene's gripper along its motor (or the given ``tension_max`` N /
    ``travel_max`` m, in ``steps``); stops at the first step without equilibrium (which
    is reported, the state staying at the last good one).

    The objects are held in place while the fingers close on them (as a hand places them
    for a test: before the fingers hold it, a cylinder on the palm has no unique rest, as
    it may roll); with ``release``, each free object of the scene is let go at the first
    step where every finger touches it and it finds an equilibrium free (a cube pinched in
    the air needs enough grip to carry its weight: tried again once the normal forces on it
    have grown by half), and the fingers close on with it free
    (that step's result is its state after the release: :meth:`ContactSolver.release`).

    Under tension control a step without equilibrium nearby is followed in travel control
    to its tension on the branch the gripper snaps to (``through_limits``:
    :func:`.limits.through_limit`); each limit point passed is a :class:`~.limits.LimitEvent`
    of the result (``Grasp.events``)."""
    motor = scene.motor
    steps = int(motor.steps if steps is None else steps)
    if not 1 <= steps <= 10_000:
        raise DesignError("steps", f"must be in 1..10000, got {steps}")
    solver = solver or solver_for(scene, friction)
    # the objects are held in place while the fingers close on them; resist() releases the
    # scene's free objects
    solver.hold(True)
    names = tuple(f.name for f in scene.gripper.fingers)
    objects = tuple(o.name for o in scene.objects)
    held = [o.name for o in scene.objects if not o.fixed] if release else []
    position = (travel_max is not None) or (tension_max is None and motor.control == "position")
    if position:
        top = float(motor.travel_max if travel_max is None else travel_max)
        if not np.isfinite(top) or top <= 0:
            raise DesignError("travel_max", f"must be a positive travel in m, got {top!r}")
    else:
        top = float(motor.tension_max if tension_max is None else tension_max)
        if not np.isfinite(top) or top <= 0:
            raise DesignError("tension_max", f"must be a positive tension in N, got {top!r}")
    results = []
    retry: dict = {}  # an object's grip (N) at which to try its release again
    let_go: list = []  # (object, step index) of each release
    events: list = []  # the limit points passed (tension control)
    travels = [solver.travel]  # the motor's travel at each state (the first travel step through a limit)
    for value in np.linspace(top / steps, top, steps):
        before = solver.mark()
        res = solver.step(travel=value) if position else \
            solver.step(tensions=scene.gripper.tensions(value), budget=STEP_BUDGET if through_limits else None)
        if not position and through_limits:
            last = travels[-1] - travels[-2] if len(travels) > 1 else 1e-4
            jumped = res.converged and len(travels) > 1 and solver.travel - travels[-1] > JUMP * max(last, 1e-9)
            if not res.converged or jumped:
                # no equilibrium nearby, or one Newton reached far away: a limit point? follow
                # the path in travel control to this step's tension (limits.through_limit)
                after = solver.mark()
                if jumped:
                    solver.back(before)
                landed, event, why = through_limit(solver, scene.gripper.tensions(value), len(results), last,
                                                   results[-1].contacts if results else ())
                if landed is not None and (event is not None or not jumped):
                    res = landed
                    if event is not None:
                        events.append(event)
                elif jumped:  # the travel path found no limit point: Newton's step was a plain one
                    solver.back(after)
                else:
                    # no way round in travel control either: the step once more with the solver's
                    # whole budget (a step Newton solves slowly, not one it cycles on)
                    again = solver.step(tensions=scene.gripper.tensions(value))
                    res = again if again.converged else replace(res, message=f"{res.message}; {why}")
        if res.converged:
            travels.append(solver.travel)
        grip = {n: sum(c.normal_force for c in res.contacts if c.object == n) for n in held}
        gripped = [n for n in held if {c.finger for c in res.contacts if c.object == n} >= set(names)
                   and grip[n] >= retry.get(n, 0.0)]
        released = _let_go(solver, gripped) if res.converged and gripped else None
        if released is not None:
            res = released
            held = [n for n in held if n not in gripped]
            let_go += [(n, len(results)) for n in gripped]
        elif res.converged and gripped:  # not held firmly enough yet (a pinched cube would drop):
            retry.update({n: 1.5 * grip[n] for n in gripped})  # let go once the grip has grown by half
        results.append(res)
        if not res.converged:
            break
    return solver, Grasp(names, objects, "position" if position else "tension", tuple(results), tuple(let_go),
                         tuple(held), tuple(events))


def _let_go(solver: ContactSolver, names: Sequence[str]) -> Optional[StepResult]:
    """An attempt to release the solids ``names`` during a closing: Newton on a short budget
    (a grip too weak to carry the object fails fast), then the exact solve (an off-centre
    object rolls millimetres in a step). Returns the released state, or None with the
    solver back at its state before the attempt (the objects still held)."""
    kept, options = solver.snapshot(), solver.problem.options
    solver.problem.options = replace(options, solver=replace(options.solver, max_evaluations=_RELEASE_BUDGET))
    try:
        released = solver.release(names)
    finally:
        solver.problem.options = options
    if released.converged:
        return released
    solver.restore(kept)
    return None


STEP_BUDGET = 100
"""The residual evaluations each Newton attempt of a closing's tension step may use
(``ContactSolver.step``'s ``budget``) where a failed step is followed in travel control
(``through_limits``): a step Newton has not solved within this many is one it cycles on (a
stick/slip kink, a limit point), and the exact solve, then the travel path, take it over at
once (the solver's own 1,500 evaluations cost 3 s there and gain nothing); where neither
gets past, the step is tried once more with the whole budget before the closing stops."""

JUMP = 4.0
"""A tension step whose tendon travel grows by more than this many times the last step's is
checked for a limit point passed within it (``close_on``): Newton may land on the far branch
at once, past the fold, where the travel path must go over it."""

_RELEASE_BUDGET = 150  # Newton evaluations per step of an object's release in a closing (3 to 11; ~60 where it lands on the palm)

FAILURES = ("slip", "finger opening", "ejected", "loss of equilibrium", "none")


@dataclass(frozen=True, eq=False)
class Resistance:
    """How much a grasp holds along a direction, and how it failed.

    ``max_force`` N: the largest external force held (on top of the object's weight);
    ``failure``: one of :data:`FAILURES` (``"none"``: held up to the search's limit, its
    largest force or, for a pull whose force still rises at its end, its largest
    displacement: ``max_force`` is then a lower bound);
    ``history``: the force, the object's displacement (m, palm frame) and the contacts at
    every held step. ``failed_at`` N: the smallest load above ``max_force`` that was not
    held (None if none failed); ``capacity`` N: :func:`friction_capacity` (lower, upper)
    at the last held state along the direction (None where the contact normals do work
    along it, or no friction can balance the load at fixed normal forces);
    ``certified``: the load at ``failed_at`` exceeds the upper bound, so that the
    failure is physical (no equilibrium at the held normal forces), not a stalled solve.
    """

    direction: Array
    hold: str
    max_force: float
    failure: str
    message: str
    history: tuple[dict, ...]
    failed_at: Optional[float] = None
    capacity: Optional[tuple[float, float]] = None
    certified: bool = False
    control: str = "force"
    peak_displacement: Optional[float] = None

    def as_dict(self) -> dict:
        return {"direction": [float(v) for v in self.direction], "hold": self.hold, "control": self.control,
                "max_force": float(self.max_force), "failure": self.failure, "certified": bool(self.certified),
                "failed_at": None if self.failed_at is None else float(self.failed_at),
                "peak_displacement": None if self.peak_displacement is None else float(self.peak_displacement),
                "capacity": None if self.capacity is None else [float(v) for v in self.capacity],
                "message": self.message, "history": list(self.history)}


def friction_capacity(contacts: Sequence[ContactRecord], target: str, pose: Array, direction: Array, axis: Array, load: Array,
                      center: Array, mu: float, sides: int = 64) -> Optional[tuple[float, float, float]]:
    """What friction can add along ``direction`` at a held state, the normal forces kept.

    ``contacts``: those of a converged state (:class:`ContactRecord`, forces on the
    ``object`` side); ``target``: the object's name; ``pose`` (4, 4) its pose
    (palm frame); ``direction`` (3,) unit; ``axis`` (3,) unit: the object's free rotation
    (the gripper plane's normal; the tilts are held); ``load`` (3,) N: the other loads on
    the object at ``center`` (3,) m (its weight); ``mu``: Coulomb's coefficient.

    Unknowns: the extra load ``F`` (N) along ``direction`` at ``center`` and each contact's
    friction force ``f_t`` (2,) N in its tangent plane; the normal forces are the state's.
    The object's balance (three forces and the moment about ``axis``) is linear in them;
    each cone ``|f_t| <= mu lambda_n`` is replaced by the polygon of ``sides`` sides
    inscribed in it (the lower bound) or circumscribed about it (the upper bound), and
    ``F`` is maximised by linear programming (HiGHS). Returns ``(lower, upper, work)``:
    the two bounds (N; ``upper / lower <= 1 / cos(pi / sides)^2``: each polygon's support
    function is within ``cos(pi / sides)`` of the circle's) and ``work = max |n . direction|`` over the contacts, the share of the
    load the normal forces take along the direction; None if the object has no contact
    or the program has no solution (no friction forces balance the loads).
    """
    d = np.asarray(direction, dtype=float)
    rows = []  # (sign, point, normal, normal force)
    for c in contacts:
        if c.object == target:
            rows.append((1.0, np.asarray(c.point), np.asarray(c.normal), c.normal_force))
        elif c.body == target and not c.finger:
            rows.append((-1.0, np.asarray(c.point), np.asarray(c.normal), c.normal_force))
    if not rows:
        return None
    origin = pose[:3, 3]
    n_var = 1 + 2 * len(rows)
    a_eq = np.zeros((4, n_var))
    b_eq = np.zeros(4)
    a_eq[:3, 0] = d
    a_eq[3, 0] = axis @ np.cross(center - origin, d)
    b_eq[:3] -= load
    b_eq[3] -= axis @ np.cross(center - origin, load)
    angles = 2 * np.pi * np.arange(sides) / sides
    facets = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (sides, 2): outward facet normals
    work = 0.0
    for k, (sign, point, normal, lam_n) in enumerate(rows):
        helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(normal, helper)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(normal, t1)
        arm = point - origin
        for j, t in enumerate((t1, t2)):
            a_eq[:3, 1 + 2 * k + j] = sign * t
            a_eq[3, 1 + 2 * k + j] = sign * (axis @ np.cross(arm, t))
        b_eq[:3] -= sign * lam_n * normal
        b_eq[3] -= sign * lam_n * (axis @ np.cross(arm, normal))
        work = max(work, abs(float(normal @ d)))
    # a balance row the unknowns do not enter (coefficients below 1e-6 of a unit force: a
    # pull across the normals, friction in their tangent planes, up to round-off) holds the
    # normal forces' own residual, the state's: within the solver's tolerance (1e-6 of the
    # normal forces) it is met (the row dropped); beyond it no friction balances it
    scale = max(1.0, sum(abs(r[3]) for r in rows))
    idle = np.max(np.abs(a_eq), axis=1) <= 1e-6
    if np.any(np.abs(b_eq[idle]) > 1e-6 * scale):
        return None
    a_eq, b_eq = a_eq[~idle], b_eq[~idle]
    out = []
    for radius in (np.cos(np.pi / sides), 1.0):  # inscribed polygon: facets at cos(pi/m) of the radius
        a_ub = np.zeros((sides * len(rows), n_var))
        b_ub = np.zeros(sides * len(rows))
        for k, row in enumerate(rows):
            a_ub[k * sides:(k + 1) * sides, 1 + 2 * k:3 + 2 * k] = facets
            b_ub[k * sides:(k + 1) * sides] = radius * mu * row[3]
        cost = np.zeros(n_var)
        cost[0] = -1.0
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=[(None, None)] * n_var, method="highs")
        if res.status != 0:
            return None
        out.append(float(res.x[0]))
    return out[0], out[1], work


def resist(scene: Scene, direction: Sequence[float], hold: str = "torque", object_name: Optional[str] = None,
           friction: Optional[float] = None, force_step: float = 1.0, resolution: float = 0.05,
           relative: float = 0.01,
           max_force: float = 500.0, max_steps: int = 400, closing: Optional[tuple[ContactSolver, Grasp]] = None,
           budget: int = 30, certain_budget: int = 30, control: str = "displacement",
           displacement_step: float = 2e-4, max_displacement: float = 0.03) -> Resistance:
    """Close on the scene, hold the motor, pull the object along ``direction`` until the grasp fails.

    ``hold``: ``"torque"`` (the motor keeps its tension) or ``"position"`` (it keeps the
    sum of the travels: a non-backdrivable drive).

    ``control="displacement"`` (the default, as a pull test on a testing machine): the
    object's centre of mass is moved along ``direction`` in steps (``displacement_step``
    m to start with, doubled after a step that Newton solves in few evaluations or after
    two steps solved, up to 8 times it, halved after one without equilibrium, down to 1e-3
    of it) and the force along the direction
    that holds it there is solved for at each step (:meth:`ContactSolver.step`'s
    ``pull``). The path goes through the largest force, where a rising force has no
    equilibrium beyond: ``max_force`` is the largest force on the path and
    ``peak_displacement`` (m) where it was. The pull stops when the force has fallen past its
    largest value (by more than ``resolution`` N and ``relative`` of it, and over the last
    two steps or by 10 %), when no finger touches the object any more, when every
    contact on the object slips, the force has not grown by ``relative`` over the
    last three steps and it is what friction holds at the state's normal forces
    (:func:`friction_capacity`, where the normals do no work along the pull: a sliding
    plateau), at ``max_displacement`` m, or when a step finds
    no equilibrium at the smallest step. ``certified``: the path went past its largest
    force (it fell by more than ``resolution`` N and ``relative`` of it after it) or
    reached a sliding plateau: the answer is the grasp's limit, not a stalled solve.
    Where the force fell past its largest value and a step into or out of that sample was
    longer than ``displacement_step``, the path is walked again from the sample before it
    in steps of ``displacement_step`` (the state there kept), growing again past the old
    sample after it: the largest force is resolved to that step (a peak is often a cusp,
    where the contacts change). A step gets ``budget`` evaluations of the semismooth Newton
    before the exact inner solve (which a sliding pull needs: Newton cycles there).

    ``control="force"``: the force rises by ``force_step`` N, doubled after each load
    held and halved after each one not held, until the step is below ``resolution`` N or
    ``relative`` of the force held: the largest force held is then known to within that
    step. At most ``max_steps`` solves and ``max_force`` N. A load step gets at most
    ``budget`` residual evaluations; one above the upper bound of
    :func:`friction_capacity` at the last held state, along a direction in which the
    contact normals do no work (``work <= 1e-3``), is expected to fail and gets
    ``certain_budget`` and no exact inner solve (an equilibrium found anyway is kept: the
    search only ever reports loads it has solved). ``certified``: the failure just above
    the largest load held is certified by that bound.
    """
    if not (isinstance(budget, (int, np.integer)) and budget >= 1):
        raise DesignError("budget", f"must be a positive number of evaluations, got {budget!r}")
    if not (isinstance(certain_budget, (int, np.integer)) and certain_budget >= 1):
        raise DesignError("certain_budget", f"must be a positive number of evaluations, got {certain_budget!r}")
    if control not in ("displacement", "force"):
        raise DesignError("control", f"must be displacement or force, got {control!r}")
    for name, value in (("displacement_step", displacement_step), ("max_displacement", max_displacement)):
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise DesignError(name, f"must be a positive length in m, got {value!r}")
    d = np.asarray(direction, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise DesignError("direction", "must be three finite numbers, not all zero")
    d = d / np.linalg.norm(d)
    if hold not in ("torque", "position"):
        raise DesignError("hold", f"must be torque or position, got {hold!r}")
    free = [i for i, o in enumerate(scene.objects) if not o.fixed]
    names = [o.name for o in scene.objects]
    if object_name is not None:
        if object_name not in names:
            raise DesignError("object", f"no object {object_name!r} in the scene (objects: {', '.join(names)})")
        target = names.index(object_name)
        if target not in free:
            raise DesignError("object", f"object {object_name!r} is fixed: only a free object can be pulled")
    elif free:
        target = free[0]
    else:
        raise DesignError("objects", "the scene has no free object to load")
    solver, grasp = closing or close_on(scene, friction=friction)
    if not grasp.steps or not grasp.steps[-1].converged:
        # no grasp to pull: the closing's failure, not a holding force of zero
        last = grasp.steps[-1].message if grasp.steps else "no step"
        raise ConvergenceError(f"the closing before the pull found no equilibrium: {last}", grasp)
    released = solver.release([o.name for o in scene.objects if not o.fixed])
    if not released.converged:
        return Resistance(d, hold, 0.0, "loss of equilibrium", f"the released object finds no equilibrium: "
                          f"{released.message}", (), control=control)
    options = solver.problem.options
    limits = dict(resolution=float(resolution), relative=float(relative), max_force=float(max_force),
                  max_steps=int(max_steps), budget=int(budget))
    try:
        if control == "displacement":
            return _pull_search(scene, solver, released, d, hold, target, first_step=float(displacement_step),
                                max_displacement=float(max_displacement), **limits)
        return _force_search(scene, solver, released, d, hold, target, force_step=float(force_step),
                             certain_budget=int(certain_budget), **limits)
    finally:
        solver.problem.options = options


def _capacity(scene: Scene, solver: ContactSolver, target: int, d: Array):
    """:func:`friction_capacity` at a held state (once per state); None unless friction
    alone holds along ``d`` (the contact normals do no work along it)."""
    obj = scene.objects[target]
    weight = float(obj.mass or 0.0) * solver.problem.gravity
    name = scene.objects[target].name
    mu = solver.problem.options.friction
    cache: dict = {}

    def capacity(state: StepResult):
        key = id(state)
        if key not in cache:
            pose = state.solid_poses[target]
            center = pose[:3, :3] @ np.asarray(obj.center_of_mass, dtype=float) + pose[:3, 3]
            cap = friction_capacity(state.contacts, name, pose, d, solver.problem.axis, weight, center, mu)
            cache[key] = (state, cap if cap is not None and cap[2] <= 1e-3 else None)
        return cache[key][1]

    return capacity


def _record(force: float, state: StepResult, target: int, start: Array) -> dict:
    return {"force": float(force), "object_displacement": [float(v) for v in state.solid_poses[target][:3, 3] - start],
            "contacts": [c.as_dict() for c in state.contacts]}


_GROWTH = 8.0  # a pull's steps grow up to this many times its first step


def _pull_search(scene: Scene, solver: ContactSolver, released: StepResult, d: Array, hold: str, target: int, *,
                 first_step: float, max_displacement: float, resolution: float, relative: float, max_force: float,
                 max_steps: int, budget: int) -> Resistance:
    """:func:`resist` under displacement control (its arguments of the same names; ``first_step``
    its ``displacement_step``)."""
    name = scene.objects[target].name
    fingers = {f.name for f in scene.gripper.fingers}
    start = released.solid_poses[target][:3, 3].copy()
    travel, tensions = solver.travel, solver.finger_tensions.copy()
    options = solver.problem.options
    base = replace(options, solver=replace(options.solver, max_evaluations=budget))
    solver.problem.options = base
    step, smallest, largest = first_step, 1e-3 * first_step, _GROWTH * first_step
    moved, peak, peak_state, peak_at, streak, falls = 0.0, -np.inf, released, 0.0, 0, 0
    capacity = _capacity(scene, solver, target, d)
    history: list[dict] = []
    forces: list[float] = []
    results: list[tuple[StepResult, float]] = []  # each sample's state and displacement (m)
    stop, message, certified, held_to_limit = "", "", False, False
    # the peak's refinement: the state at the sample before the largest force (its solver,
    # and the path's length there), the steps into and out of the largest force, and
    # whether the path past it has been walked again in steps of ``first_step``
    here, before_peak, into, out_of, refined = solver.snapshot(), None, 0.0, 0.0, False
    bracket_end = np.inf
    for _ in range(max_steps):
        if moved >= max_displacement * (1 - 1e-12):
            stop = f"the pull reached its largest displacement, {1e3 * max_displacement:.4g} mm"
            held_to_limit = peak_at >= moved * (1 - 1e-12)  # the force still rising there: nothing failed
            break
        h = min(step, max_displacement - moved)
        before = solver.problem.evaluations
        pull = (target, d, h)
        res = solver.step(travel=travel, pull=pull) if hold == "position" else solver.step(tensions=tensions, pull=pull)
        if not res.converged:
            step *= 0.5
            streak = 0
            if step < smallest or certified:  # past the largest force, the rest of the path is not needed
                stop = f"no equilibrium {1e3 * h:.3g} mm further along the pull: {res.message}"
                break
            continue
        # a path on which Newton needed the exact inner solve goes on with it first
        solver.problem.options = replace(base, exact_first=res.solved_by == "exact")
        moved += h
        force = float(res.pull_force)
        if force > peak:
            before_peak, into, out_of = (here, len(history), moved - h), h, 0.0
        elif forces and forces[-1] == peak:
            out_of = h
        forces.append(force)
        results.append((res, moved))
        history.append(_record(force, res, target, start))
        here = solver.snapshot()
        if force > peak:
            peak, peak_state, peak_at = force, res, moved
        if moved >= bracket_end * (1 - 1e-12):
            largest = _GROWTH * first_step
        streak += 1
        if streak >= 2 or solver.problem.evaluations - before <= 20:  # two steps solved, or one solved at once
            step, streak = min(2.0 * step, largest), 0
        touching = [c for c in res.contacts if c.object == name and c.finger in fingers]
        if not touching:
            stop, certified = "no finger touches the object any more", True
            break
        if peak > 0 and force < peak - max(resolution, relative * peak):
            certified = True  # past the largest force
        falls = falls + 1 if len(forces) > 1 and force < forces[-2] else 0
        if certified and (falls >= 2 or force <= 0.9 * peak):
            if not refined and max(into, out_of) > first_step * (1 + 1e-9):
                # the largest force is known at the samples only, up to the steps around it:
                # walk the path again from the sample before it, in steps of first_step
                snap, kept, moved = before_peak
                bracket_end = moved + into + out_of  # past it, the steps may grow again
                solver.restore(snap)
                del history[kept:], forces[kept:], results[kept:]
                step = largest = first_step
                refined, certified, falls, streak = True, False, 0, 0
                peak, peak_state, peak_at = -np.inf, released, 0.0
                if forces:
                    k = int(np.argmax(forces))
                    peak, (peak_state, peak_at) = forces[k], results[k]
                here = solver.snapshot()
                continue
            stop = "the force fell past its largest value"
            break
        on_object = [c for c in res.contacts if c.object == name or (c.body == name and not c.finger)]
        if len(forces) >= 4 and all(c.state == "slip" for c in on_object) and \
                forces[-1] - forces[-4] <= relative * max(abs(peak), 1e-12):
            cap = capacity(res)  # where the normals do no work along d: friction's bound at these normal forces
            if cap is not None and force >= cap[0] * (1 - relative):
                stop, certified = ("every contact on the object slips, the force no longer grows and it is what "
                                   f"friction holds at the normal forces ({cap[0]:.4g} ... {cap[1]:.4g} N)"), True
                break
        if force >= max_force:
            stop = (f"the force reached {force:.4g} N, past the search's limit of {max_force:.4g} N (max_force): "
                    "the grasp holds at least that")
            break
    else:
        stop = f"{max_steps} steps"
    if not history:
        return Resistance(d, hold, 0.0, "loss of equilibrium", f"the pull found no equilibrium: {stop}", (),
                          control="displacement")
    bounds = capacity(peak_state)
    failure = "none" if peak >= max_force or held_to_limit else _failure(peak_state, name, scene, start, target)
    if stop == "no finger touches the object any more" and failure != "slip":
        failure = "ejected"
    message = (f"the largest force, {peak:.4g} N, {1e3 * peak_at:.4g} mm along the pull; the pull stopped: {stop}" +
               ("" if certified else " (not certified: the path did not go past its largest force)"))
    return Resistance(d, hold, float(max(peak, 0.0)), failure, message, tuple(history), None,
                      None if bounds is None else (bounds[0], bounds[1]), bool(certified), "displacement",
                      float(peak_at))


def _force_search(scene: Scene, solver: ContactSolver, released: StepResult, d: Array, hold: str, target: int, *,
                  force_step: float, certain_budget: int, resolution: float, relative: float, max_force: float,
                  max_steps: int, budget: int) -> Resistance:
    """:func:`resist` under force control (its arguments of the same names)."""
    names = [o.name for o in scene.objects]
    travel, tensions = solver.travel, solver.finger_tensions.copy()
    start = released.solid_poses[target][:3, 3].copy()
    options = solver.problem.options

    def budgeted(evaluations: int, exact: bool):
        solver.problem.options = replace(options, exact=options.exact and exact,
                                         solver=replace(options.solver, max_evaluations=int(evaluations)))

    n_obj = len(solver.problem.solids)
    capacity = _capacity(scene, solver, target, d)
    history: list[dict] = []
    force, step, last_ok = 0.0, force_step, released
    failed: dict = {}  # trial load -> the solve's message
    message = ""
    for _ in range(max_steps):
        if force >= max_force or step < max(resolution, relative * force):
            break
        trial = min(force + step, max_force)
        cap = capacity(last_ok)
        beyond = cap is not None and trial > cap[1]  # expected to fail: no exact solve, a small budget
        budgeted(certain_budget if beyond else budget, exact=not beyond)
        external = np.zeros((n_obj, 3))
        external[target] = trial * d
        res = solver.step(travel=travel, external=external) if hold == "position" else \
            solver.step(tensions=tensions, external=external)
        if res.converged:
            force, last_ok = trial, res
            step *= 2.0  # the force grows geometrically until the grasp fails, then bisects
            history.append(_record(trial, res, target, start))
        else:
            failed[trial] = res.message
            step *= 0.5
    above = [t for t in failed if t > force]
    failed_at = min(above) if above else None
    cap = capacity(last_ok)
    certified = failed_at is not None and cap is not None and failed_at > cap[1]
    if failed_at is not None:
        message = failed[failed_at]
        message = (f"{failed_at:.4g} N is above the {cap[1]:.4g} N that friction can hold at the normal forces "
                   f"of {force:.4g} N (certified); the solve: {message}") if certified else \
            f"{failed_at:.4g} N: not certified (no bound excludes an equilibrium there); the solve: {message}"
    failure = "none" if force >= max_force else _failure(last_ok, names[target], scene, start, target)
    return Resistance(d, hold, force, failure, message, tuple(history), failed_at,
                      None if cap is None else (cap[0], cap[1]), bool(certified), "force")


def _failure(last: StepResult, target: str, scene: Scene, start: Array, index: int) -> str:
    """How the grasp failed, judged from the last state it held."""
    fingers = [f.name for f in scene.gripper.fingers]
    touching = [c for c in last.contacts if c.object == target and c.finger]
    if not touching:
        return "ejected"
    if any(not any(c.finger == f for c in touching) for f in fingers):
        return "finger opening"
    mu = scene.contact.friction
    if any(c.state == "slip" or c.friction_force >= 0.95 * mu * c.normal_force for c in touching):
        return "slip"
    return "loss of equilibrium"
