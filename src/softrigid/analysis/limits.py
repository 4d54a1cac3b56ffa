"""Closing through limit points: where a tension-controlled closing has no equilibrium nearby,
follow the path in the tendon travel and land on the branch the gripper snaps to.

Under tension (or torque) control the equilibrium path of a closing can turn back: a soft
joint buckling under the tendon's compression, a finger snapping over an object. Past such a
limit point the tension has no equilibrium nearby and Newton fails; the real gripper, its
motor holding the torque, jumps to another equilibrium at the same tension. The tendon
travel goes on through a limit of the tension (the path's other parameter: a fold in the
tension is no fold in the travel), so :func:`through_limit` follows the path from the last
equilibrium in travel control (the one tension an unknown of the contact solver), watches the
tension rise to its largest value and fall, and stops once it is back at the step's tension,
on the far branch; a step in tension control then lands there exactly. The jump is reported
as a :class:`LimitEvent`: the limit tension (the largest on the path), the travels before and
after, the fingertips' jump and what changed most (a joint's closing angle, the contacts).
Where the tension never falls on the way, the failure was no limit point (the travel control
only got past Newton's trouble) and no event is reported. Where the travel path fails too (a
limit in the travel as well: a snap-back), the step fails as before, with that reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..contact import ContactSolver, StepResult
from ..mechanics.kinematics import closing_angles, forward

TRAVEL_STEPS = 400
"""The most travel steps tried through one limit point."""

HALVINGS = 4
"""How many times in a row a travel step is halved before the path is given up: in travel
control the path has no fold to creep up to, so a step of a sixteenth of the last one tried
that finds no equilibrium from the last state (Newton failing at its load factor 0: a
stick/slip kink, not a limit point) gains nothing from still smaller ones, each costing a whole
Newton budget and an exact solve (the demo's power closing spent 40 s of 54 s in 14 such
halvings before this cap; the step then converged in tension control with the whole budget)."""

REFINEMENTS = 2
"""How many times the steps around the largest tension are walked again, each time a tenth as
long, once the tension falls (the limit tension is then the parabola's vertex through the
finest samples)."""


@dataclass(frozen=True)
class LimitEvent:
    """A limit point of a closing under tension control, and the jump past it.

    ``step``: the closing's step (index) at whose tension the gripper jumped; ``tension`` N:
    the limit tension (the largest on the path before the jump); ``target`` N: the step's
    tension, where the gripper lands; ``travel_before`` / ``travel_after`` m: the motor's
    travel (the sum of the tendon travels) at the limit and after the jump; ``tip_jump`` m:
    the largest fingertip displacement from the limit to the landing; ``cause``: what changed
    most (the joint whose closing angle jumped most, and the contacts that came or went)."""

    step: int
    tension: float
    target: float
    travel_before: float
    travel_after: float
    tip_jump: float
    cause: str

    def as_dict(self) -> dict:
        return {"kind": "limit point", "step": self.step, "tension": self.tension, "target": self.target,
                "travel_before": self.travel_before, "travel_after": self.travel_after, "tip_jump": self.tip_jump,
                "cause": self.cause}


def through_limit(solver: ContactSolver, tensions: Sequence[float], step: int, last_travel_step: float,
                  contacts: Sequence = ()) -> tuple[Optional[StepResult], Optional[LimitEvent], str]:
    """From the solver's state (the last equilibrium of a closing whose next tension step,
    to ``tensions`` (F,) N, found none), follow the path in travel control and land at
    ``tensions`` (see the module docstring). ``step``: that step's index in the closing;
    ``last_travel_step`` m: the last step's travel increment (the first travel step's size);
    ``contacts``: the contacts at the solver's state (the closing's last step's).

    Returns ``(result, event, why)``: the landed state (None where the path could not be
    followed: the solver is then back at its state) and the limit point passed (None where the
    tension never fell: no limit point), and why it failed (``""`` otherwise)."""
    target = float(np.max(tensions))
    kept = solver.snapshot()
    p = solver.problem
    travel0 = solver.travel
    h = max(abs(float(last_travel_step)), 1e-6)
    smallest, largest = 1e-4 * h, 8.0 * h
    growth = largest  # the steps' largest once past the fold
    peak, fell, refined = float(np.max(solver.finger_tensions)), False, 0
    # (travel m, tension N, q, fingertips, contacts) along the path, up to the fall; the first
    # is the solver's state (its fingertips and contacts: those of the closing's last step)
    tips0 = np.array([forward(c, q).pose(c.tip_frame)[:3, 3] for c, q in zip(p.chains, solver.q)])
    samples = [(travel0, peak, [q.copy() for q in solver.q], tips0, tuple(contacts))]
    states = [solver.mark()]  # the solver at each sample (by reference: solver.mark)
    why = f"no equilibrium past tension {peak:.4g} N in travel control either"
    landed = None
    halved = 0  # the halvings since the last equilibrium on the path
    for _ in range(TRAVEL_STEPS):
        res = solver.step(travel=solver.travel + h)
        if not res.converged:
            h *= 0.5
            halved += 1
            if h < smallest or halved > HALVINGS:
                why = f"no equilibrium past tension {peak:.4g} N in travel control either: {res.message}"
                break
            continue
        halved = 0
        tension = float(res.tension)
        if not fell:
            samples.append((solver.travel, tension, [q.copy() for q in res.q], res.tip_positions.copy(), res.contacts))
            states.append(solver.mark())
            if tension > peak:
                peak = tension
            elif tension < peak * (1 - 1e-6):
                if refined < REFINEMENTS and len(samples) >= 2:
                    # the fold lies within the steps around the largest sample: walk them again,
                    # in steps a tenth as long, from the sample before it
                    k = max(range(len(samples)), key=lambda i: samples[i][1])
                    start = max(k - 1, 0)
                    h = 0.1 * (samples[min(k + 1, len(samples) - 1)][0] - samples[start][0]) / 2
                    solver.back(states[start])
                    samples, states = samples[:start + 1], states[:start + 1]
                    peak = max(s[1] for s in samples)
                    refined += 1
                    largest = h
                    continue
                fell, largest = True, growth
        if tension >= target and (fell or tension > peak * (1 - 1e-12)):
            landed = solver.step(tensions=np.asarray(tensions, dtype=float))
            if not landed.converged:
                why = f"the far branch at {target:.4g} N found in travel control, but not in tension control: " \
                      f"{landed.message}"
                landed = None
            break
        if tension < 0.0:
            why = "the tendons went slack along the travel path"
            break
        h = min(2.0 * h, largest)
    else:
        why = f"the tension did not come back to {target:.4g} N in {TRAVEL_STEPS} travel steps"
    if landed is None:
        solver.restore(kept)
        return None, None, why
    if not fell:
        return landed, None, ""
    _, _, peak_q, peak_tips, peak_contacts = max(samples, key=lambda s: s[1])
    peak, peak_travel = _vertex([s[:2] for s in samples], peak, travel0)
    names = [c.finger.name for c in p.chains]
    tips = landed.tip_positions if peak_tips is None else peak_tips
    jump = float(np.max(np.linalg.norm(landed.tip_positions - tips, axis=1)))
    turns = [(abs(a1 - a0), names[f], m) for f, chain in enumerate(p.chains)
             for m, (a0, a1) in enumerate(zip(closing_angles(chain, peak_q[f]), closing_angles(chain, landed.q[f])))]
    turn, finger, module = max(turns)
    cause = f"joint {module} of finger {finger!r} (its closing angle jumped by {np.degrees(turn):.3g} deg)"
    keys = lambda cs: {(c.finger, c.body, c.object) for c in (cs or ())}  # noqa: E731
    came, went = keys(landed.contacts) - keys(peak_contacts), keys(peak_contacts) - keys(landed.contacts)
    if came or went:
        cause += "; contacts " + ", ".join([f"+{f} {b} on {o}" for f, b, o in sorted(came)] +
                                           [f"-{f} {b} on {o}" for f, b, o in sorted(went)])
    event = LimitEvent(step, peak, target, peak_travel, solver.travel, jump, cause)
    return landed, event, ""


def _vertex(samples, peak: float, at: float) -> tuple[float, float]:
    """The largest tension of a sampled path and its travel: the vertex of the parabola through
    the largest sample and its two neighbours (``samples``: (travel, tension) in order; a fold is
    smooth, its error third order in the step), or the largest sample where it has no two."""
    k = max(range(len(samples)), key=lambda i: samples[i][1])
    if not 0 < k < len(samples) - 1:
        return peak, at
    (x0, y0), (x1, y1), (x2, y2) = samples[k - 1:k + 2]
    d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    curve = (d12 - d01) / (x2 - x0)  # half the second derivative
    if not curve < 0.0:
        return peak, at
    x = 0.5 * (x0 + x1) - d01 / (2.0 * curve)  # where the derivative of the parabola vanishes
    if not x0 <= x <= x2:
        return peak, at
    y = y0 + d01 * (x - x0) + curve * (x - x0) * (x - x1)
    return max(float(y), peak), float(x)
