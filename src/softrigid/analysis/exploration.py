"""Closing-sweep metrics of many designs of one topology at once (design-space exploration).

A batch is ``B`` designs of one gripper topology: one :class:`~softrigid.mechanics.chain.Chain`
per finger, each design with its own joint values (Young's moduli of soft joints, spring
rates of revolute ones; ``(B, n_modules)``). Every finger closes along the same motor
tensions ``(S,)`` (the differential puts the motor's tension in every tendon; without an
object the fingers are independent), warm-started step to step, and the metrics are read
off the sweeps (or, with contact, off the contact solver's closing:
:mod:`softrigid.analysis.exploration_contact`):

=====================  =====================================================================
metric                 columns (SI units)
=====================  =====================================================================
``meeting_tension``    ``meeting_tension`` (N): the motor tension at which the fingertips meet
                       (each within ``gap / 2`` of their centroid: for two fingers their distance
                       falls to ``gap``; one finger closed: its fingertip within ``gap / 2`` of
                       the mid-plane between two finger bases, or of the palm-normal axis
                       through the bases' centroid for three or more), linear in the step; NaN
                       if they do not meet (:func:`meeting`)
``meeting_height``     ``meeting_height`` (m): palm-frame y of the fingertips there (their mean)
``tip_position``       ``<finger>.tip_x``, ``.tip_y``, ``.tip_z`` (m): fingertip at the last step
``path_length``        ``<finger>.path_length`` (m): length of the fingertip's polyline path
``tip_path``           ``<finger>.tip_path`` ((S * 3,) m per design: x, y, z of every step)
``curl``               ``<finger>.curl`` (rad): angle of the fingertip axis to its rest axis, last step
``manipulability``     ``<finger>.manipulability_linear_0..2`` (m per rad-equivalent): semi-axes,
                       descending, of the linear manipulability ellipsoid at the last step
                       (``"section"`` joint metric, :mod:`softrigid.analysis.ellipsoids`)
``stiffness``          ``<finger>.stiffness_linear_0..2`` (N/m): principal fingertip stiffnesses,
                       descending, at the last step (joint stiffness alone, the ``"paper"`` model)
``stable``             ``<finger>.stable``: the last step's equilibrium is stable
``limit_tension``      ``<finger>.limit_tension`` (N), opt-in: the finger's limit (buckling)
                       tension (:func:`limit_tensions`); NaN if none up to 125 N
=====================  =====================================================================

and always ``<finger>.converged`` (every step converged) and ``converged`` (every finger).

All batch members are solved independently (no stop at a member's failure, no batch-mean
predictor), so a design's numbers do not depend on the batch it was solved in: the
basis of the bit-identical results of :mod:`softrigid.design.explore` whatever the chunking.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from ..errors import DesignError
from ..mechanics.chain import Chain
from ..mechanics.kinematics import forward
from ..mechanics.statics import SolverOptions, residual_and_tangent
from ..mechanics.sweeps import DesignStack, sweep_designs
from ..model import Finger
from .ellipsoids import joint_metric_factor
from .gripper import ClosingSweep

Array = NDArray[np.float64]

METRICS = ("meeting_tension", "meeting_height", "tip_position", "path_length", "tip_path", "curl",
           "manipulability", "stiffness", "stable")
"""The metrics a closing sweep gives by default (see the module docstring)."""
LIMIT_METRIC = "limit_tension"
"""The opt-in metric of each finger's limit (buckling) tension (~0.2 s a finger per design)."""
LIMIT_TENSION_MAX = 125.0
"""N: where the limit-tension search stops: the tendon tension of the paper's drive at stall
(about 2.5 N*m on a 10 mm pulley shared by two tendons); NaN beyond."""
GRIPPER_METRICS = ("meeting_tension", "meeting_height")
"""Metrics of the gripper (two fingers meeting), the others are per finger."""
GRASP_METRIC = "grasp"
"""The opt-in metric of a closing on a scene's objects (:func:`grasp_metrics`; ~1 s per design)."""
GRASP_COLUMNS = ("grasp_converged", "grasp_tension", "grasp_contacts", "grasp_normal_force")
KNOWN_METRICS = METRICS + (LIMIT_METRIC, GRASP_METRIC)

EXPLORE_SOLVER = SolverOptions(backend="compiled", predictor=False, threads=1, max_evaluations=40)
"""Solver settings of explorations: the compiled kernel whatever the batch size (one backend:
the same bits for a design in a chunk of 1 or of 10^4), no batch-mean predictor (it would
make a member's start depend on its batch), one thread (a worker is one core; the
parallelism is the workers') and a budget of 40 residual evaluations per step (a step takes
2-3; the default 2000 makes a design with no equilibrium past some tension cost ~1000
Newton iterations per remaining step, 30x a whole converged design). The budget decides only
when a failing step gives up: the designs that converge and their bits are those of the
default budget (``tests/test_explore.py``); ``softrigid close`` gives a failed design's full
diagnosis."""


def sweep_batch(chain: Chain, tensions: Array, gravity: Array, joint_values: Optional[Array],
                options: SolverOptions = EXPLORE_SOLVER, stability: bool = True) -> ClosingSweep:
    """Closing sweeps of a batch of designs of one chain: tensions (S,) N (non-decreasing),
    gravity (3,) m/s^2, joint_values (B, n_modules) or None (the chain's own; no batch axis).

    One :func:`~softrigid.mechanics.sweeps.sweep_designs` call (a
    :class:`~softrigid.mechanics.sweeps.DesignStack` of the chain and the joint values): each
    member is warm-started step to step on the compiled driver and goes on past its own
    failure from its last converged state. ``stable`` is evaluated at the last step only
    (:func:`last_step_stable`; the earlier steps' flags are False): it is the one step the
    metrics read; ``stability=False`` leaves it False too (no ``stable`` metric asked).
    """
    tensions = np.asarray(tensions, dtype=float)
    gravity = np.asarray(gravity, dtype=float)
    single = joint_values is None
    stack = DesignStack.from_chains([chain]) if single else DesignStack.from_joint_values(chain, joint_values)
    sw = sweep_designs(stack, tensions, gravity, options, threads=options.threads)
    q = np.swapaxes(sw.q, 0, 1)  # (S, B, n)
    stable = np.zeros(sw.converged.shape[::-1], dtype=bool)
    if stability:
        stable[-1] = last_step_stable(chain, q[-1], tensions[-1], gravity,
                                      None if single else np.asarray(joint_values))
    messages = tuple("" if np.all(c) else sw.message for c in sw.converged.T)
    out = ClosingSweep(chain, tensions, q, sw.converged.T.copy(), stable, sw.iterations.T.copy(),
                       np.swapaxes(sw.tip_position, 0, 1), messages)
    if single:
        return ClosingSweep(chain, tensions, out.q[:, 0], out.converged[:, 0], out.stable[:, 0],
                            out.iterations[:, 0], out.tip_positions[:, 0], messages)
    return out


def last_step_stable(chain: Chain, q: Array, tension: float, gravity: Array, joint_values: Optional[Array]) -> Array:
    """(B,) bool: the equilibria ``q`` (B, n) at ``tension`` N are stable, i.e. the smallest
    eigenvalue (real part) of the tangent stiffness ``-dr/dq`` (compiled evaluator) is positive.

    Each member is decided alone (its own symmetry test: ``|K - K^T| <= 1e-9 max |K|`` gives the
    symmetric eigenvalues, else the general ones), so a design's flag does not depend on its batch;
    a non-finite tangent is not stable."""
    q = np.ascontiguousarray(q, dtype=float)
    _, a = residual_and_tangent(chain, q, tension, gravity, (), joint_values, backend="compiled")
    kt = -a
    out = np.zeros(q.shape[0], dtype=bool)
    finite = np.all(np.isfinite(kt), axis=(-2, -1))
    if not np.all(finite):
        kt = np.where(finite[:, None, None], kt, 0.0)
    sym = finite & (np.abs(kt - np.swapaxes(kt, -1, -2)).max(axis=(-2, -1))
                    <= (1e-12 + 1e-9) * np.abs(kt).max(axis=(-2, -1)))
    general = finite & ~sym
    if np.any(sym):  # numpy's stacked eigvalsh runs LAPACK on each matrix: a member's bits are its own
        m = kt[sym]
        out[sym] = np.linalg.eigvalsh(0.5 * (m + np.swapaxes(m, -1, -2)))[:, 0] > 0
    if np.any(general):
        out[general] = np.linalg.eigvals(kt[general]).real.min(axis=-1) > 0
    return out


@dataclass(frozen=True)
class Behaviour:
    """What an exploration computes for each design.

    Attributes:
        tension_max: N, the last motor tension of the closing sweep (> 0).
        steps: number of tension steps after the unloaded state: the sweep solves at
            ``linspace(0, tension_max, steps + 1)``.
        metrics: names from :data:`METRICS` (default: all of them), and the opt-in
            ``"limit_tension"`` and ``"grasp"`` (with a scene).
        contact: close each design with contact (the palm, the other fingers and the finger's own
            parts as bodies: :mod:`softrigid.analysis.exploration_contact`); False: the
            contact-free closing of every design (fingers may pass through the palm and each
            other; such rows are flagged not ``physical``).
    """

    tension_max: float = 20.0
    steps: int = 20
    metrics: tuple[str, ...] = METRICS
    contact: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.tension_max, (int, float)) and not isinstance(self.tension_max, bool)
                and np.isfinite(self.tension_max) and self.tension_max > 0):
            raise DesignError("behaviour.tension_max", f"must be a positive number of N, got {self.tension_max!r}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or not 1 <= self.steps <= 10_000:
            raise DesignError("behaviour.steps", f"must be a whole number from 1 to 10000, got {self.steps!r}")
        metrics = tuple(self.metrics)
        for i, m in enumerate(metrics):
            if m not in KNOWN_METRICS:
                raise DesignError(f"behaviour.metrics[{i}]", f"unknown metric {m!r}; known: "
                                                             f"{', '.join(KNOWN_METRICS)}")
        if not metrics:
            raise DesignError("behaviour.metrics", "must name at least one metric")
        if not isinstance(self.contact, bool):
            raise DesignError("behaviour.contact", f"must be true or false, got {self.contact!r}")
        object.__setattr__(self, "metrics", metrics)

    @property
    def tensions(self) -> Array:
        """(steps + 1,) N."""
        return np.linspace(0.0, float(self.tension_max), self.steps + 1)


FingerLike = Union[Chain, Finger]
"""A gripper's finger as a compiled chain or as its model (the meeting metrics read only its name,
base pose and phalanges: an exploration compiles only the fingers it closes)."""


def _model(finger: FingerLike) -> Finger:
    return finger.finger if isinstance(finger, Chain) else finger


def meeting_gap(chains: Sequence[FingerLike]) -> float:
    """The distance (m) at which two fingertips meet: the largest phalanx height (their pads touch)."""
    heights = [m.link.height for c in chains for m in _model(c).modules if m.link is not None]
    return float(max(heights)) if heights else 0.0


def _interpolate_meeting(distance: Array, gap: float, ok: Array, tensions: Array, heights: Array):
    """Tension and height (B,) where ``distance`` (S, B) first falls to ``gap`` at converged
    steps (``ok`` (S, B), cumulative), linear in the step; NaN where it never does."""
    met = (distance <= gap) & ok
    hit = met.any(axis=0)
    k = np.argmax(met, axis=0)
    cols = np.arange(distance.shape[1])
    prev = np.maximum(k - 1, 0)
    d0, d1 = distance[prev, cols], distance[k, cols]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(k > 0, (d0 - gap) / (d0 - d1), 1.0)
    w = np.clip(np.nan_to_num(w, nan=1.0), 0.0, 1.0)
    tension = tensions[prev] + w * (tensions[k] - tensions[prev])
    height = heights[prev, cols] + w * (heights[k, cols] - heights[prev, cols])
    return np.where(hit, tension, np.nan), np.where(hit, height, np.nan)


def meeting(sweeps: Sequence[ClosingSweep], all_chains: Sequence[FingerLike], gap: float) -> tuple[Array, Array]:
    """Meeting tension (B,) N and height (B,) m of the fingertips (see the module docstring).

    ``sweeps``: the closed fingers' sweeps (one, or every finger), ``all_chains``: every finger
    of the gripper (two or more). Every finger closed: the fingertips meet when each is within
    ``gap / 2`` of their centroid (for two: their distance falls to ``gap``). One finger closed:
    its fingertip within ``gap / 2`` of the mid-plane between the two finger bases, or, of three
    or more fingers, of the palm-normal (y) axis through the bases' centroid (the other fingers
    taken as its images). NaN where the fingertips do not meet.
    """
    n = len(all_chains)
    if n < 2 or len(sweeps) not in (1, n):
        raise DesignError("behaviour.metrics", "the meeting metrics need a gripper of two or more fingers, "
                                               "closed one or all")
    tensions = sweeps[0].tensions
    ok = np.cumprod(np.all([s.converged for s in sweeps], axis=0), axis=0).astype(bool)
    if len(sweeps) == 2:
        a, b = sweeps[0].tip_positions, sweeps[1].tip_positions
        distance = _norm3(a - b)
        heights = 0.5 * (a[..., 1] + b[..., 1])
        return _interpolate_meeting(distance, gap, ok, tensions, heights)
    if len(sweeps) == n:  # three or more, all closed: twice the farthest fingertip's distance to the centroid
        tips = [s.tip_positions for s in sweeps]
        centre = tips[0]
        for t in tips[1:]:
            centre = centre + t
        centre = centre / n
        distance = 2.0 * _norm3(tips[0] - centre)
        heights = tips[0][..., 1]
        for t in tips[1:]:
            distance = np.maximum(distance, 2.0 * _norm3(t - centre))
            heights = heights + t[..., 1]
        return _interpolate_meeting(distance, gap, ok, tensions, heights / n)
    tip = sweeps[0].tip_positions
    bases = np.array([_model(c).base_pose[:3, 3] for c in all_chains])
    if n == 2:
        b0, b1 = bases
        normal = (b1 - b0) / np.linalg.norm(b1 - b0)
        mid = 0.5 * (b0 + b1)
        own_side = 1.0 if sweeps[0].chain.finger.name == _model(all_chains[0]).name else -1.0
        # twice the distance to the mid-plane: the fingertip distance of a mirror-image pair
        distance = 2.0 * own_side * ((mid - tip) @ normal)
    else:  # twice the distance to the axis: the fingertips' distance to their centroid, by symmetry
        off = tip - bases.mean(axis=0)
        distance = 2.0 * np.sqrt(off[..., 0] * off[..., 0] + off[..., 2] * off[..., 2])
    return _interpolate_meeting(distance, gap, ok, tensions, tip[..., 1])


def tip_curl(chain: Chain, q: Array, state=None) -> Array:
    """(B,) rad: angle between the fingertip's x axis at ``q`` (B, n) and at the rest shape
    (``state``: ``forward(chain, q)`` if the caller has it)."""
    pose = (forward(chain, q) if state is None else state).pose(chain.tip_frame)
    rest = forward(chain, chain.rest_q).pose(chain.tip_frame)
    return np.arccos(np.clip(pose[..., :3, 0] @ rest[:3, 0], -1.0, 1.0))


def linear_ellipsoid_axes(chain: Chain, q: Array, joint_values: Optional[Array], state=None) -> tuple[Array, Array]:
    """Semi-axes (B, 3), descending, of the fingertip's linear manipulability ellipsoid
    (``"section"`` metric; m per rad-equivalent) and principal linear stiffnesses (B, 3) N/m
    (joint stiffness alone, ``C_q = K^-1``) at ``q`` (B, n): the batched
    ``fingertip_ellipsoids(eq, "paper")`` ``manipulability_linear`` and ``stiffness_linear``
    (``state``: ``forward(chain, q)`` if the caller has it)."""
    state = forward(chain, q) if state is None else state
    jv = state.hybrid_jacobian(chain.tip_frame)[..., 3:, :]  # (B, 3, n)
    jm = jv @ joint_metric_factor(chain, "section")
    lam = np.clip(np.linalg.eigvalsh(jm @ np.swapaxes(jm, -1, -2))[..., ::-1], 0.0, None)
    k = chain.stiffness_for(joint_values) if joint_values is not None else chain.stiffness
    k = np.broadcast_to(k, q.shape[:-1] + k.shape[-2:])
    compliance = jv @ np.linalg.solve(k, np.swapaxes(jv, -1, -2))
    lam_c = np.linalg.eigvalsh(0.5 * (compliance + np.swapaxes(compliance, -1, -2)))
    with np.errstate(divide="ignore"):
        stiff = np.where(lam_c > 1e-14 * np.abs(lam_c).max(axis=-1, keepdims=True), 1.0 / lam_c, np.inf)
    return np.sqrt(lam), -np.sort(-stiff, axis=-1)


def sweep_metrics(chains: Sequence[Chain], all_chains: Sequence[FingerLike], behaviour: Behaviour, gravity: Array,
                  joint_values: Sequence[Optional[Array]], size: int, threads: Optional[int] = 1) -> dict[str, Array]:
    """The behaviour's metric columns of ``size`` designs closed free (contact-free batched sweeps).

    Args:
        chains: the fingers to close (a subset of ``all_chains``, the gripper's fingers: chains or
            their models).
        gravity: (3,) m/s^2, palm frame.
        joint_values: per selected finger, (size, n_modules) joint values or None (the chain's own;
            then ``size`` must be 1).
        threads: the sweeps' threads (None: the machine's cores); the numbers do not depend on it.

    Returns:
        ``{column: (size,) or (size, S * 3) array}`` (see the module docstring for the names).
    """
    return closing_metrics(free_sweeps(chains, behaviour, gravity, joint_values, threads), all_chains, behaviour,
                           gravity, joint_values, size)


def free_sweeps(chains: Sequence[Chain], behaviour: Behaviour, gravity: Array, joint_values: Sequence[Optional[Array]],
                threads: Optional[int] = 1) -> list[ClosingSweep]:
    """The contact-free closing sweep of each chain (:func:`sweep_batch`, the exploration's solver)."""
    options = replace(EXPLORE_SOLVER, threads=threads)
    return [sweep_batch(c, behaviour.tensions, np.asarray(gravity, dtype=float), jv, options,
                        "stable" in behaviour.metrics) for c, jv in zip(chains, joint_values)]


def closing_metrics(sweeps: Sequence[ClosingSweep], all_chains: Sequence[FingerLike], behaviour: Behaviour,
                    gravity: Array, joint_values: Sequence[Optional[Array]], size: int) -> dict[str, Array]:
    """The behaviour's metric columns read off closing sweeps of ``size`` designs (one sweep per
    closed finger, in the order of ``joint_values``): free sweeps or the states of closings with
    contact (:func:`softrigid.analysis.closing.as_sweeps`)."""
    out: dict[str, Array] = {}
    want = set(behaviour.metrics)
    if want & set(GRIPPER_METRICS) and len(all_chains) >= 2:
        t, h = meeting([_flat(s, size) for s in sweeps], all_chains, meeting_gap(all_chains))
        if "meeting_tension" in want:
            out["meeting_tension"] = t
        if "meeting_height" in want:
            out["meeting_height"] = h
    converged = np.ones(size, dtype=bool)
    for sweep, jv in zip(sweeps, joint_values):
        chain = sweep.chain
        s = _flat(sweep, size)
        name = chain.finger.name
        ok = np.all(s.converged, axis=0)
        converged &= ok
        out[f"{name}.converged"] = ok
        tip = s.tip_positions
        q_last = s.q[-1]
        if "tip_position" in want:
            for i, axis in enumerate("xyz"):
                out[f"{name}.tip_{axis}"] = tip[-1, :, i]
        if "path_length" in want:
            segments = _norm3(np.diff(tip, axis=0))
            total = np.zeros(size)
            for seg in segments:  # in step order, element by element (the same bits in any batch)
                total = total + seg
            out[f"{name}.path_length"] = total
        if "tip_path" in want:
            out[f"{name}.tip_path"] = np.ascontiguousarray(np.swapaxes(tip, 0, 1).reshape(size, -1))
        ellipsoids = "manipulability" in want or "stiffness" in want
        state = forward(chain, q_last) if ellipsoids or "curl" in want else None  # one kinematics for both
        if "curl" in want:
            out[f"{name}.curl"] = tip_curl(chain, q_last, state)
        if ellipsoids:
            m_axes, k_axes = linear_ellipsoid_axes(chain, q_last, None if jv is None else np.asarray(jv), state)
            for i in range(3):
                if "manipulability" in want:
                    out[f"{name}.manipulability_linear_{i}"] = m_axes[:, i]
                if "stiffness" in want:
                    out[f"{name}.stiffness_linear_{i}"] = k_axes[:, i]
        if "stable" in want:
            out[f"{name}.stable"] = s.stable[-1].astype(bool)
        if LIMIT_METRIC in want:
            out[f"{name}.limit_tension"] = limit_tensions(chain, gravity, None if jv is None else np.asarray(jv), size)
    out["converged"] = converged
    return out


def limit_tensions(chain: Chain, gravity: Array, joint_values: Optional[Array], size: int) -> Array:
    """(size,) N: the finger's limit (buckling) tension of each design
    (:func:`softrigid.mechanics.limits.limit_tension` of its free closing, searched up to
    :data:`LIMIT_TENSION_MAX`); NaN where the tangent stays positive definite up to there."""
    from ..mechanics.limits import limit_tension

    out = np.full(size, np.nan)
    for b in range(size):
        point = limit_tension(chain, gravity, LIMIT_TENSION_MAX, None if joint_values is None else joint_values[b])
        if point is not None:
            out[b] = float(point.tension)
    return out


def _norm3(v: Array) -> Array:
    """Euclidean norm over the last axis (3,), elementwise: numpy's reductions may sum in an order
    that depends on the array's size, and a design's numbers must not depend on its batch."""
    return np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2])


def _flat(sweep: ClosingSweep, size: int) -> ClosingSweep:
    """The sweep with its batch axis (size,) made explicit (a single design has none)."""
    if sweep.converged.ndim == 2:
        return sweep
    return ClosingSweep(sweep.chain, sweep.tensions, sweep.q[:, None], sweep.converged[:, None],
                        sweep.stable[:, None], sweep.iterations[:, None], sweep.tip_positions[:, None],
                        sweep.messages)


def metric_columns(chains: Sequence[Chain], all_chains: Sequence[FingerLike], behaviour: Behaviour) -> list[str]:
    """The column names :func:`sweep_metrics` gives, in its order."""
    want = set(behaviour.metrics)
    names = []
    if want & set(GRIPPER_METRICS) and len(all_chains) >= 2:
        names += [m for m in GRIPPER_METRICS if m in want]
    for c in chains:
        n = c.finger.name
        names.append(f"{n}.converged")
        if "tip_position" in want:
            names += [f"{n}.tip_{a}" for a in "xyz"]
        if "path_length" in want:
            names.append(f"{n}.path_length")
        if "tip_path" in want:
            names.append(f"{n}.tip_path")
        if "curl" in want:
            names.append(f"{n}.curl")
        for i in range(3):
            if "manipulability" in want:
                names.append(f"{n}.manipulability_linear_{i}")
            if "stiffness" in want:
                names.append(f"{n}.stiffness_linear_{i}")
        if "stable" in want:
            names.append(f"{n}.stable")
        if LIMIT_METRIC in want:
            names.append(f"{n}.limit_tension")
    if GRASP_METRIC in want:
        names += list(GRASP_COLUMNS)
    return names + ["converged"]


def grasp_metrics(scene, tension_max: float, steps: int) -> dict[str, float]:
    """The closing of one design on a scene's objects (``softrigid grasp``,
    :func:`softrigid.analysis.grasping.close_on`, to ``tension_max`` N in ``steps`` steps):

    ``grasp_converged`` (every step), ``grasp_tension`` (N, the last converged step's motor
    tension), ``grasp_contacts`` (closed contacts of the fingers with the objects there) and
    ``grasp_normal_force`` (N, the sum of their normal forces: the grasp force of Table I)."""
    from .grasping import close_on

    _, grasp = close_on(scene, tension_max=tension_max, steps=steps)
    good = [s for s in grasp.steps if s.converged]
    objects = set(grasp.object_names)
    last = good[-1] if good else None
    touching = [] if last is None else [c for c in last.contacts if c.finger and c.object in objects
                                        and c.state != "open"]
    return {"grasp_converged": bool(grasp.converged and len(grasp.steps) == steps),
            "grasp_tension": float(last.tension) if last is not None else np.nan,
            "grasp_contacts": float(len(touching)),
            "grasp_normal_force": float(sum(c.normal_force for c in touching)) if last is not None else np.nan}
