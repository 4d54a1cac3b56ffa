"""Path-following quasi-static contact solves: :class:`ContactSolver` steps the motor and the
loads, keeps the path (friction depends on it) and reports each step."""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
from typing import Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import DesignError
from ..mechanics import driver
from ..mechanics.gripper import CompiledGripper
from ..mechanics.kernels import forward, tendon_length
from . import friction
from ._fused_kernel import drive, gauss_solve
from .bodies import Body, ContactOptions, Solid
from .load import Pull, StepLoad
from .kinds import BodyKind
from .problem import ContactProblem
from .records import Candidate, ContactRecord, candidate_key

Array = NDArray[np.float64]


# ============================================================================ stepping
@dataclass(frozen=True, eq=False)
class StepResult:
    """One solved step: motor tension, per-finger tension and travel, contacts, solid poses."""

    tension: float
    converged: bool
    message: str
    finger_tensions: Array
    tendon_travel: Array
    q: tuple[Array, ...]
    tip_positions: Array
    contacts: tuple[ContactRecord, ...]
    solid_poses: tuple[Array, ...]
    max_penetration: float
    pull_force: float = 0.0  # N: the force of a displacement-controlled pull (ContactSolver.step's ``pull``)
    solved_by: str = "newton"  # "newton" (the semismooth Newton) or "exact" (the exact inner solve)


class ContactSolver:
    """Path-following quasi-static solves of a gripper with its solids (see the module docstring).

    Keeps the state between steps: the fingers' ``q``, the solids' poses, the
    candidates and their multipliers (warm start), so that friction follows the path.
    """

    def __init__(self, gripper: CompiledGripper, solids: Sequence[Solid], options: ContactOptions = ContactOptions()):
        if options.friction < 0 or not np.isfinite(options.friction):
            raise DesignError("contact.friction", "must be finite and >= 0")
        if not options.compliance > 0:
            raise DesignError("contact.compliance", "must be > 0 m/N")
        self.problem = ContactProblem(gripper, solids, options)
        p = self.problem
        self.q = [c.rest_q.copy() for c in p.chains]
        self.multipliers: dict = {}
        self.finger_tensions = np.zeros(len(p.chains))
        # the loads on the solids at the current state (the last step's end): forces at their
        # centres of mass (O, 3) N and moments about the plane's normal (O,) N*m
        self.external = np.zeros((len(p.solids), 3))
        self.external_moment = np.zeros(len(p.solids))
        self._detected = None  # (state signature, candidates) found at the end of the last step
        self._load = np.zeros(0)  # the load parameters of the current state (StepLoad.vector)
        self._increment = None  # the last step's (load, q, multiplier, solid displacement) increments: the predictor's secant
        self._previous = None  # the increments of the step before it: with them the predictor's curvature
        self.pull_force = 0.0  # N: the last pull's force (the next pull's warm start)

    def hold(self, held: bool, names: Optional[Sequence[str]] = None) -> None:
        """Hold the named solids in place (``held=True``, as a hand placing an object for
        the closing) or release them (free to move, as the scene says), at their current pose."""
        p = self.problem
        chosen = set(names) if names is not None else {s.name for s in p.solids if s.name != "palm"}
        p.solids = [replace(s, fixed=held) if s.name in chosen else s for s in p.solids]
        p.free = [i for i, s in enumerate(p.solids) if not s.fixed]
        p.n_u = 4 * len(p.free)

    def snapshot(self) -> "ContactSolver":
        """A copy of the solver's state (its path: q, poses, multipliers, loads), to go back
        to with :meth:`restore`; it shares the gripper, chains, options and bodies
        (immutable) and does not copy the caches."""
        p = self.problem
        memo = {id(p.gripper): p.gripper, id(p.options): p.options}
        memo.update({id(c): c for c in p.chains})
        memo.update({key: body for key, body in p._bodies.items()})  # the bodies: keys of the caches are their ids
        # the caches: the body pairs shared (replaced, never changed), the last geometry and
        # kinematics made again on use
        memo.update({id(p._pairs_for): p._pairs_for, id(p._last_geometry): None, id(p._kinematics): {},
                     id(p._swaps): {}})
        if p._posed is not None:
            memo[id(p._posed)] = None
        for cache in (p._plan, p._plan_static, p._fused_last):  # made again on use
            if cache is not None:
                memo[id(cache)] = None
        return copy.deepcopy(self, memo)

    def restore(self, snapshot: "ContactSolver") -> None:
        """Go back to the state of ``snapshot`` (:meth:`snapshot`; kept reusable), counting
        on from this solver's evaluations."""
        evaluations = self.problem.evaluations
        self.__dict__.update(snapshot.snapshot().__dict__)
        self.problem.evaluations = evaluations

    def mark(self) -> tuple:
        """The solver's state (its path) by reference, to go back to with :meth:`back`: cheap,
        as a step replaces what the state holds and never changes it in place (a
        :meth:`snapshot` copies it all)."""
        p = self.problem
        return (self.q, self.multipliers, self.finger_tensions, self.external, self.external_moment, self._detected,
                self._load, self._increment, self._previous, self.pull_force, p.start_poses, p.solids, p.free, p.n_u,
                p.candidates)

    def back(self, mark: tuple) -> None:
        """Go back to the state of ``mark`` (:meth:`mark`)."""
        p = self.problem
        (self.q, self.multipliers, self.finger_tensions, self.external, self.external_moment, self._detected,
         self._load, self._increment, self._previous, self.pull_force, p.start_poses, p.solids, p.free, p.n_u,
         p.candidates) = mark

    def release(self, names: Sequence[str], steps: int = 8) -> StepResult:
        """Release held solids: the fixture's reaction (what held them, found from their
        balance at the current state) is ramped to zero over one step, so that each finds
        its equilibrium in the grasp continuously."""
        p = self.problem
        held = self._held_load()
        before = p.n_u
        x = self._x(p.candidates, held)
        self.hold(False, names)  # (a solid already free stays so)
        x = np.concatenate([x[:p.n_q], np.zeros(p.n_u), x[p.n_q + before:]])
        size = p.size(held)
        r, a = np.zeros(size), np.zeros((size, size))
        p._evaluate(p.data(held), x, 1.0, r, a)
        external, moment = self.external.copy(), self.external_moment.copy()
        for k, i in enumerate(p.free):
            rows = r[p.n_q + 4 * k:p.n_q + 4 * k + 4]
            external[i] -= rows[:3]
            moment[i] -= rows[3]
        self.external, self.external_moment = external, moment
        reaction, reaction_moment = external.copy(), moment.copy()
        result = None
        for k in range(1, steps + 1):  # the fixture lets go gradually: the object may slide to its equilibrium
            target, goal_moment = reaction.copy(), reaction_moment.copy()
            for i in p.free:
                target[i] *= 1.0 - k / steps
                goal_moment[i] *= 1.0 - k / steps
            result = self.step(tensions=self.finger_tensions.copy(), external=target, external_moment=goal_moment)
            if not result.converged:
                break
        return result

    def _held_load(self) -> StepLoad:
        """The current state's loads held over a step (both ends the same, tension control)."""
        tensions = self.finger_tensions.copy()
        return StepLoad(tensions, tensions, self.external, self.external, self.external_moment, self.external_moment)

    def _x(self, candidates, load: StepLoad) -> Array:
        """The unknowns at the current state for a step under ``load`` at ``candidates``: the
        fingers' q, no displacement of the free solids, the multipliers kept from the last
        steps (zero for new candidates), the tension (position control), the pull's force."""
        p = self.problem
        lam = [self.multipliers.get(candidate_key(c), np.zeros(3)) for c in candidates]
        tail = [np.array([float(np.max(self.finger_tensions))])] if load.position else []
        if load.pull is not None:
            tail.append(np.array([self.pull_force]))
        return np.concatenate(self.q + [np.zeros(p.n_u)] + [np.asarray(l) for l in lam] + tail)

    @property
    def travel(self) -> float:
        """Sum of the fingers' tendon travels (m) at the current state: what a position-
        controlled motor holds through the differential."""
        p = self.problem
        return float(np.sum(p.rest_lengths - [tendon_length(forward(c, q)) for c, q in zip(p.chains, self.q)]))

    def step(self, tensions: Optional[Array] = None, external: Optional[Array] = None,
             travel: Optional[float] = None, external_moment: Optional[Array] = None,
             pull: Optional[tuple[int, Sequence[float], float]] = None,
             budget: Optional[int] = None) -> StepResult:
        """Go from the current state to new motor and load values; returns the new state
        (also kept as the start of the next step).

        Tension control: ``tensions`` (F,) N, each finger's tendon tension (with the
        differential all equal: a finger that meets the object stops, the others go on
        closing). Position control: ``travel`` (m), the sum of the tendon travels that the
        motor holds; the fingers share it by equilibrium under one tension, solved for.
        ``external`` (O, 3) N: forces on the solids at their centres of mass.
        ``pull``: ``(solid, direction, displacement)``: a force along the unit ``direction``
        (3,) at the centre of mass of the free solid of index ``solid``, under displacement
        control: the step moves that centre of mass by ``displacement`` (m) along the
        direction, and the force is solved for (``StepResult.pull_force``, N; added to
        ``external``). A pull goes through the largest force a grasp holds, where a
        rising force has no equilibrium beyond.

        ``budget``: the residual evaluations each Newton attempt of this step may use (None:
        the solver settings' ``max_evaluations``): a caller that has a better way on where
        Newton struggles (a closing under tension control: travel control through a limit
        point) makes the step fail fast.
        """
        p, o = self.problem, self.problem.options
        if budget is not None and not (isinstance(budget, (int, np.integer)) and budget >= 1):
            raise DesignError("budget", f"must be a whole number of evaluations >= 1, got {budget!r}")
        if (tensions is None) == (travel is None):
            raise DesignError("motor", "give either the tensions (tension control) or the travel (position control)")
        if pull is not None:
            index, direction, displacement = pull
            d = np.asarray(direction, dtype=float)
            if index not in p.free:
                raise DesignError("pull", f"solid {index} is not a free solid")
            if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0 or not np.isfinite(displacement):
                raise DesignError("pull", "needs a finite direction (3,), not zero, and a finite displacement (m)")
            pull = Pull(int(index), d / np.linalg.norm(d), float(displacement))
        start_tensions = self.finger_tensions.copy()
        if travel is not None:
            end_tensions, travel_from, travel = start_tensions, self.travel, float(travel)
        else:
            end_tensions, travel_from = np.broadcast_to(np.asarray(tensions, dtype=float), (len(p.chains),)).copy(), 0.0
        load = StepLoad(start_tensions, end_tensions, self.external,
                        self.external if external is None else np.asarray(external, dtype=float),
                        self.external_moment,
                        self.external_moment if external_moment is None else np.asarray(external_moment, dtype=float),
                        travel_from, travel, pull)
        margin = o.margin
        message = ""
        ok = False
        solved_by = "newton"
        x = None
        vector = load.vector()
        what = (f"travel {1e3 * load.travel:.4g} mm" if load.position else f"tension {float(np.max(load.tensions)):.4g} N")
        overlapped: frozenset = frozenset()  # the last round's overlaps between bodies already paired
        # the candidates found at the end of the last step, at this state: kept for a step tried
        # again from it (a shorter one, after this one fails), which must start from the same
        # candidates (detected afresh, without the line contacts' face points to go on from,
        # a phalanx's line contact on a tilted face would become one point)
        detected = self._detected
        for round_ in range(o.max_rounds):
            p.candidates = []
            solved_by = "newton"
            if round_ == 0 and detected is not None and detected[0] == self._signature():
                p.candidates = detected[1]  # found at the end of the last step, at this state
            else:
                p.candidates = p.detect(np.concatenate(self.q + [np.zeros(p.n_u)]), margin)
            self._detected = None
            start = self._x(p.candidates, load)
            ok, x, solved_by, message = self._solve(start, load, vector, what, budget)
            if not ok:
                break
            if load.position and x[p.tension_index(load)] < 0.0:
                ok, message = False, f"the tendons would go slack (tension {x[p.tension_index(load)]:.4g} N) at {what}"
                break
            # the bodies at the solution: overlaps the candidates missed, and the next step's candidates
            found = p.detect(x, o.margin)
            worst = self._overlap(found)
            if worst >= -1e-6:
                after = (x, found)
                break
            missed, over = self._missed_features(found)
            if missed and over == overlapped:  # the wider margin changed nothing there: fail now
                ok, message = False, (f"no equilibrium found at {what}: at the step's solution {missed}, at features "
                                      "other than those its contacts hold, again with a wider margin (a second "
                                      "contact between the same two bodies, which the candidates of a pair do not "
                                      "include)")
                break
            overlapped = over
            margin *= 2.0  # something the candidates missed closed in the step: look wider
        else:
            ok, message = False, f"new overlaps kept appearing after {o.max_rounds} rounds of contact detection"
        if not ok:  # keep the last good state and its candidates; report it
            self._detected = detected
            p.candidates = []
            kept = StepLoad(start_tensions, start_tensions, self.external, self.external, self.external_moment,
                            self.external_moment, travel_from, travel_from if load.position else None, load.pull)
            return self._result(self._x([], kept), kept, False, message, record=False)
        tensions = np.full(len(p.chains), x[p.tension_index(load)]) if load.position else load.tensions
        if load.pull is not None:
            self.pull_force = float(x[p.pull_index(load)])
        before_q, before_m = [q.copy() for q in self.q], dict(self.multipliers)
        ended = replace(load, tensions_from=tensions, tensions=tensions)
        result = replace(self._result(x, ended, True, "", record=True), solved_by=solved_by)
        self.external, self.external_moment = load.external, load.moment
        self._detected = (self._signature(), after[1])
        self._previous = self._increment
        self._increment = None if self._load.shape != vector.shape else (
            vector - self._load, [q1 - q0 for q1, q0 in zip(self.q, before_q)],
            {k: m - before_m[k] for k, m in self.multipliers.items() if k in before_m},
            x[p.n_q:p.n_q + p.n_u].copy())
        self._load = vector
        return result

    def _solve(self, start: Array, load: StepLoad, vector: Array, what: str,
               budget: Optional[int] = None) -> tuple[bool, Array, str, str]:
        """One solve of the step at its candidates, from ``start`` (the last state's
        unknowns): the semismooth Newton (from the predicted state, then from ``start``),
        then, where it fails, the exact inner solve (first with ``exact_first``). Returns
        (converged, x, "newton" or "exact", why not: every failed attempt's reason). ``load``:
        the step's loads; ``vector``: its end as numbers (the predictor's)."""
        p, o = self.problem, self.problem.options
        exact = o.exact
        data = p.data(load)
        if exact and o.exact_first:
            ok, x, why = friction.solve(p, data, start)
            if ok:
                return True, x, "exact", ""
        guess = self._predicted(start, vector)
        settings = o.solver.settings
        if budget is not None:  # the step's own budget of evaluations for each Newton attempt
            settings = settings[:6] + (min(settings[6], int(budget)),) + settings[7:]
        # the prediction, else the last state (without a prediction Newton works on ``start``
        # itself: the exact solve then starts where Newton's load steps got to)
        for x in ([start] if guess is None else [guess, start.copy()]):
            lam, its, steps, status, cause, r, a = driver.drive_batch(
                drive, p.evaluate, gauss_solve, data, x[None], p.scale(load)[None], settings, 0)
            if status[0] == driver.STATUS_CONVERGED:
                return True, x, "newton", ""
        message = driver.status_message(status, cause, lam, settings, what)
        if not exact:
            return False, start, "newton", message
        if not o.exact_first:
            ok, x, why = friction.solve(p, data, start)
            if ok:
                return True, x, "exact", ""
        return False, start, "newton", f"{message}; the exact contact solve: {why}"

    def _predicted(self, start: Array, load: Array) -> Optional[Array]:
        """A predictor of the step's solution along a closing: the last step's increment of
        ``q``, of the multipliers (per contact) and of the free solids' displacements,
        scaled to this step's motor increment when both steps moved the motor alone, the
        same way (a secant); with the step before it, moved the same way too, the quadratic
        through the three states (the secant's error is second order in the step, the
        quadratic's third: Newton then starts close enough to converge in one iteration
        where the secant's start needs two). The curvature is dropped where it is not small
        beside the secant (a contact that came or went between the steps). None otherwise (a
        load on a solid: near the limit of a grasp a predicted start costs more Newton
        iterations than it saves). It only moves Newton's start: the equations (and the
        slip, measured from the step's start) are those of the step."""
        h = self._along(self._increment, load)
        if h is None:
            return None
        p = self.problem
        _, dq, dm, du = self._increment
        # the step before, in units of the last one (h0), where it too moved the motor alone
        before = self._along(self._previous, self._increment[0] + self._load)
        h0 = None if before is None else 1.0 / before
        q1 = np.concatenate(dq)
        q0 = None if h0 is None else np.concatenate(self._previous[1])
        # the quadratic's second divided difference (d1 / h1 - d0 / h0) / (h0 + h1), h1 = 1
        # (Newton's form of the interpolant through the states at -h0, 0 and 1 step,
        # extrapolated to h), kept where its term is at most half the secant's
        if h0 is not None and (h + 1.0) * np.linalg.norm((q1 - q0 / h0) / (h0 + 1.0)) > 0.5 * np.linalg.norm(q1):
            h0 = q0 = None
        previous = self._previous if h0 is not None else (None, None, {}, None)

        def extrapolated(d1, d0):
            if d0 is None or d0.shape != d1.shape:
                return h * d1
            return h * d1 + h * (h + 1.0) * (d1 - d0 / h0) / (h0 + 1.0)

        x = start.copy()
        x[:p.n_q] += extrapolated(q1, q0)
        if du.shape == (p.n_u,):  # the free solids' displacements over the last step (from its start)
            x[p.n_q:p.n_q + p.n_u] = extrapolated(du, previous[3])
        base = p.n_q + p.n_u
        for c, cand in enumerate(p.candidates):
            key = candidate_key(cand)
            change = dm.get(key)
            if change is not None:
                x[base + 3 * c:base + 3 * c + 3] += extrapolated(change, previous[2].get(key))
        return x

    def _along(self, increment, load: Array) -> Optional[float]:
        """The ratio of the step from the current load parameters to ``load`` (the
        :meth:`StepLoad.vector` layout) over ``increment``'s load increment, where both moved
        the motor alone, the same way (0 < ratio <= 2); else None."""
        if increment is None or self._load.shape != load.shape or len(increment[1]) != len(self.q):
            return None
        d_load = increment[0]
        if d_load.shape != load.shape:
            return None
        step = load - self._load
        motor = 1 if load[-3] else len(self.problem.chains)  # (StepLoad.vector: position control's flag)
        if step[motor:].any() or d_load[motor:].any():
            return None
        size = float(d_load @ d_load)
        if size <= 0.0:
            return None
        ratio = float(step @ d_load) / size
        off = step - ratio * d_load  # not along the last increment by more than 1e-9 of the step
        if not 0.0 < ratio <= 2.0 or float(off @ off) > 1e-18 * float(step @ step):
            return None
        return ratio

    def _signature(self) -> tuple:
        """What the candidates found at a state depend on: the fingers' q, the solids' poses
        and which of them are fixed (bytes, compared exactly)."""
        p = self.problem
        return (tuple(q.tobytes() for q in self.q), tuple(g.tobytes() for g in p.start_poses),
                tuple(s.fixed for s in p.solids), p.options.margin)

    def _missed_features(self, found: Sequence[Candidate]) -> tuple[str, frozenset]:
        """Where every overlap at a solved state (``found``: its candidates) is between two
        bodies that the step's candidates already paired (other features of them), a
        description of the deepest one (which bodies, by how much) and the overlapping
        candidates' keys; else ``("", {})`` (a pair the margin missed). A wider margin may
        still add those features (a corner within the margin of a face): the step fails only
        where the same overlap comes back after one."""
        p = self.problem
        keys = {candidate_key(c) for c in p.candidates}
        paired = {(id(c.a), id(c.b)) for c in p.candidates}
        over = [c for c in found if c.gap < -1e-6 and candidate_key(c) not in keys]
        if not over or any((id(c.a), id(c.b)) not in paired for c in over):
            return "", frozenset()
        c = min(over, key=lambda c: c.gap)
        names = [chain.finger.name for chain in p.chains]

        def who(body: Body) -> str:
            return body.label if body.kind == BodyKind.SOLID else f"{body.label} of {names[body.finger]}"

        return f"{who(c.a)} and {who(c.b)} overlap by {-1e3 * c.gap:.3g} mm", frozenset(candidate_key(c) for c in over)

    def _overlap(self, found: Sequence[Candidate]) -> float:
        """The most negative gap over the pairs ``found`` at a solved state (0 if none
        overlaps), but for the step's own candidates within the compliance's 1e-6 m."""
        p = self.problem
        worst = 0.0
        keys = {candidate_key(c) for c in p.candidates}
        for c in found:
            if c.gap > 0.0 or (candidate_key(c) in keys and c.gap >= -1e-6):
                continue
            worst = min(worst, c.gap)
        return worst

    def _result(self, x: Array, load: StepLoad, converged: bool, message: str, record: bool) -> StepResult:
        """The step's result at ``x`` under ``load`` (its end: ``load.tensions`` the tensions
        there); ``record``: keep it as the solver's state."""
        p = self.problem
        qs, u, mult = p.split(x)
        poses, solids = p.posed(u)
        states = [p.kinematics(f, q) for f, q in enumerate(qs)]
        geo = p._geometry(states, solids)
        contacts = []
        worst = 0.0
        names = [c.finger.name for c in p.chains]
        kept = dict(self.multipliers)
        for c, cand in enumerate(p.candidates if record else []):
            lam_n, lam_t = float(mult[c, 0]), mult[c, 1:]
            prox = geo.contact(cand)
            worst = min(worst, prox.gap)
            if lam_n <= 1e-9:
                continue
            ft = float(np.linalg.norm(lam_t))
            state = "slip" if ft >= p.options.friction * lam_n * (1 - 1e-6) and p.options.friction > 0 else "stick"
            if cand.a.kind == BodyKind.SOLID:
                finger, body = "", cand.a.label
            else:
                finger, body = names[cand.a.finger], cand.a.label
            other = names[cand.b.finger] if cand.b.kind != BodyKind.SOLID else cand.b.label
            basis = np.empty((3, 3))  # columns n, t1, t2
            basis[:, 0], basis[:, 1:] = prox.normal, cand.tangents.T
            contacts.append(ContactRecord(finger, body, other, tuple(prox.point_a.tolist()),
                                          tuple(prox.normal.tolist()), float(prox.gap), lam_n, ft, state,
                                          tuple((basis @ mult[c]).tolist())))
            kept[candidate_key(cand)] = mult[c].copy()
        if record:  # (what a step holds is replaced, never changed: see mark)
            keys = {candidate_key(c) for c in p.candidates}
            self.multipliers = {k: v for k, v in kept.items() if k in keys}
            self.q = [q.copy() for q in qs]
            self.finger_tensions = load.tensions.copy()
            p.start_poses = [g.copy() for g in poses]
            p.solids = p.with_poses(poses)
        travel = p.rest_lengths - np.array([tendon_length(s) for s in states])
        tips = np.array([s.pose(c.tip_frame)[:3, 3] for c, s in zip(p.chains, states)])
        tensions = load.tensions
        return StepResult(float(np.max(tensions)) if len(tensions) else 0.0, converged, message, tensions.copy(),
                          travel, tuple(q.copy() for q in qs), tips, tuple(contacts), tuple(g.copy() for g in poses),
                          float(-worst), float(x[p.pull_index(load)]) if load.pull is not None else 0.0)
