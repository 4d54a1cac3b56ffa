"""Explorations that respect contact: each design's closing with the palm, the other fingers and
the finger's own parts as bodies (the contact layer's default, as ``softrigid close``).

A design is closed in two stages:

1. the batched contact-free sweep of every finger (:func:`~.exploration.free_sweeps`): exact
   as long as no two bodies touch, since then the contact solver's equilibrium is the free
   one;
2. along it, the posed bodies of each step are checked for contact (:func:`first_contact`: the
   contact layer's own detection, :meth:`softrigid.contact.ContactProblem.detect`, of the same
   body pairs as the solver). A design whose free path touches nothing up to the last tension
   keeps its free sweep. A design whose path touches at step ``k`` is closed again with the
   frictional contact solver (:func:`softrigid.analysis.closing.close_with_contact`, the
   closing of ``softrigid close``, friction :data:`~.closing.DEFAULT_FRICTION`), and its
   metrics are read off those states (:func:`~.closing.as_sweeps`).

Columns added to the metrics (in both modes, :attr:`~.exploration.Behaviour.contact` on or off):

* ``contact_tension`` (N): the motor tension of the first sweep step at which two bodies touch
  along the free path (the step at which the contact solver's closing finds its first
  contact); NaN when nothing touches up to ``tension_max``;
* ``contact_bodies``: the two bodies of that contact, most overlapping first
  (``"left.link:2 / right.link:2"``, ``"left.link:2 / palm"``); null when none;
* ``penetration`` (m): the largest overlap of two bodies along the reported path (the contact
  solver's ``max_penetration``; 0 on a free path that touches nothing; in the contact-free
  mode, the free path's overlap at its first touching step, a lower bound);
* ``physical``: the row describes a gripper that passes through nothing: its path overlaps by
  at most :data:`PENETRATION_TOLERANCE` (contact-free mode: its free path touches nothing).

With contact the closing's ``stable`` flag is its convergence (the contact solver does not
assess stability, :func:`~.closing.as_sweeps`) and a closing stopped by a failed step reports
its last equilibrium (``converged`` False); the meeting metrics read the fingertips' distance
along the contact path (:func:`~.exploration.meeting`) or, where that comes later or never, the
first state where every finger's last phalanx touches another finger (corner to corner the tips
stay apart by more than the gap).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from ..mechanics.chain import Chain
from ..model import Gripper
from ..model.scene import ContactSettings, Motor, Scene
from .closing import DEFAULT_FRICTION, as_sweeps, close_with_contact
from .exploration import Behaviour, closing_metrics, meeting_gap
from .gripper import ClosingSweep
from .grasping import solver_for

Array = NDArray[np.float64]

CONTACT_COLUMNS = ("contact_tension", "contact_bodies", "penetration", "physical")
PENETRATION_TOLERANCE = 1e-5
"""m: the largest overlap of a physical row (the contact law's compliance, 1e-9 m/N, gives
nanometres at the closing's forces; a free path through a body overlaps by millimetres)."""


def _names(problem, gripper: Gripper, body) -> str:
    if body.finger >= 0:
        return f"{gripper.fingers[body.finger].name}.{body.label}"
    return problem.solids[body.solid].name


def first_contact(problem, gripper: Gripper, sweeps: Sequence[ClosingSweep], member: int) -> tuple[int, float, str]:
    """The first step ``k`` of the free ``sweeps`` (one per finger, batch member ``member``) at
    which two bodies of ``problem`` (a :class:`softrigid.contact.ContactProblem` of the gripper
    and its palm) touch or overlap, the overlap there (m, >= 0) and the two bodies; ``(-1, 0, "")``
    when none touch at any step."""
    for k in range(sweeps[0].q.shape[0]):
        x = np.concatenate([np.asarray(s.q[k, member] if s.q.ndim == 3 else s.q[k], dtype=float) for s in sweeps])
        found = [c for c in problem.detect(x, 0.0) if c.gap <= 0.0]
        if found:
            worst = min(found, key=lambda c: c.gap)
            return k, float(-worst.gap), f"{_names(problem, gripper, worst.a)} / {_names(problem, gripper, worst.b)}"
    return -1, 0.0, ""


def _padded(sweeps: list[ClosingSweep], size: int) -> list[ClosingSweep]:
    """Sweeps of a closing stopped before its last step, the last state repeated (not converged)
    up to ``size`` states."""
    def longer(a: np.ndarray, extra: int, fill=None) -> np.ndarray:
        tail = np.repeat(a[-1:], extra, axis=0) if fill is None else np.full((extra,) + a.shape[1:], fill, a.dtype)
        return np.concatenate([a, tail])

    out = []
    for s in sweeps:
        n = size - s.q.shape[0]
        out.append(s if n <= 0 else ClosingSweep(
            s.chain, longer(s.tensions, n), longer(s.q, n), longer(s.converged, n, False), longer(s.stable, n, False),
            longer(s.iterations, n, 0), longer(s.tip_positions, n), s.messages + ("",) * n))
    return out


def _touch_meeting(closing, gripper: Gripper, tensions: Array, gap: float) -> tuple[float, float]:
    """Meeting tension and height on a contact closing's states: the first state where every
    fingertip is within ``gap / 2`` of the fingertips' centroid or every finger's last phalanx
    touches another finger; NaN if none."""
    names = [f.name for f in gripper.fingers]
    last = {f.name: f"link:{max((m for m, mod in enumerate(f.modules) if mod.link is not None), default=-1)}"
            for f in gripper.fingers}
    for k, state in enumerate(closing.states):
        if not state.converged:
            break
        tips = np.asarray(state.tip_positions, dtype=float)
        centre = tips.mean(axis=0)
        near = np.sqrt(np.sum((tips - centre) ** 2, axis=1)) <= 0.5 * gap
        touching = {c.finger for c in state.contacts if c.state != "open" and c.object in names
                    and c.object != c.finger and c.body == last[c.finger]}
        touching |= {c.object for c in state.contacts if c.state != "open" and c.object in names
                     and c.object != c.finger and c.body == last[c.finger]}
        if all(near[i] or n in touching for i, n in enumerate(names)):
            return float(tensions[min(k, len(tensions) - 1)]), float(tips[:, 1].mean())
    return float("nan"), float("nan")


def contact_metrics(gripper: Gripper, chains: Sequence[Chain], chosen: Sequence[int], behaviour: Behaviour,
                    joint_values: Sequence[Array], sweeps: Sequence[ClosingSweep], free: dict[str, Array],
                    size: int) -> tuple[dict[str, Array], float, float]:
    """The metric columns of ``size`` designs of one layout (``gripper``, the compiled ``chains``
    of every finger, ``joint_values`` (size, n_modules) of each), given the free ``sweeps`` of
    every finger and the free metrics ``free`` of the ``chosen`` fingers (from
    :func:`~.exploration.closing_metrics`): rows whose free path touches are closed again with
    contact when ``behaviour.contact`` (see the module docstring). Returns the columns (the
    free ones replaced where closed with contact, and :data:`CONTACT_COLUMNS`), the seconds spent
    checking the free paths for contact and those spent in the contact solver's closings (CPU
    seconds of this process)."""
    import time

    tensions = behaviour.tensions
    scene = Scene(gripper, (), ContactSettings(DEFAULT_FRICTION), Motor("tension", float(behaviour.tension_max),
                                                                         steps=int(behaviour.steps)))
    problem = solver_for(scene).problem
    out = {k: np.array(v, copy=True) for k, v in free.items()}
    contact_tension = np.full(size, np.nan)
    bodies = np.full(size, None, dtype=object)
    penetration = np.zeros(size)
    physical = np.ones(size, dtype=bool)
    gap = meeting_gap(chains)
    spent = checking = 0.0
    for b in range(size):
        t0 = time.process_time()
        k, overlap, who = first_contact(problem, gripper, sweeps, b)
        checking += time.process_time() - t0
        if k < 0:
            continue
        contact_tension[b], bodies[b] = tensions[k], who
        if not behaviour.contact:
            penetration[b], physical[b] = overlap, False
            continue
        t0 = time.process_time()
        fingers = tuple(f.with_joint_stiffness(jv[b]) for f, jv in zip(gripper.fingers, joint_values))
        closing = close_with_contact(replace(gripper, fingers=fingers), float(behaviour.tension_max),
                                     int(behaviour.steps), DEFAULT_FRICTION)
        spent += time.process_time() - t0
        states = closing.states
        path = _padded(as_sweeps(chains, states, tensions[:len(states)]), len(tensions))
        got = closing_metrics([path[f] for f in chosen], chains, behaviour, np.asarray(gripper.gravity),
                              [np.asarray(joint_values[f][b:b + 1]) for f in chosen], 1)
        for name, col in got.items():
            if name in out:
                out[name][b] = col[0]
        if len(chains) >= 2 and ("meeting_tension" in got or "meeting_height" in got):
            t, h = _touch_meeting(closing, gripper, tensions, gap)  # the fingertips stopped by each other
            t_geo = got.get("meeting_tension", [np.nan])[0]
            if np.isfinite(t) and not t_geo <= t:
                if "meeting_tension" in out:
                    out["meeting_tension"][b] = t
                if "meeting_height" in out:
                    out["meeting_height"][b] = h
        penetration[b] = max(float(s.max_penetration) for s in states)
        physical[b] = penetration[b] <= PENETRATION_TOLERANCE
    out.update(contact_tension=contact_tension, contact_bodies=bodies, penetration=penetration, physical=physical)
    return out, checking, spent
