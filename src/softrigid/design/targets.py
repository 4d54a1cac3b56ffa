"""Behavioural targets of a finger design, and their residuals for a batch of joint moduli.

A target file (TOML) names a base design and the finger whose joint moduli are the
unknowns, and lists weighted targets:

```toml
design = "paper_power"          # a design file or a built-in example
finger = "left"                 # the finger designed; every finger of the gripper gets its moduli
[[targets]]
type = "fingertip_path"         # the fingertip passes through points as the tension rises
tensions = [2.0, 4.0, 6.0]      # N
points = [[-0.03, 0.10, 0.0], [-0.02, 0.09, 0.0], [-0.01, 0.08, 0.0]]   # m, palm frame
weight = 1.0
[[targets]]
type = "fingertip_position"     # or "posture": angles = [...] rad, the joints' closing angles
tension = 8.0
point = [0.0, 0.09, 0.0]
[[targets]]
type = "pinch"                  # the fingertip reaches the palm's mid-plane x = midline at this height,
height = 0.095                  # m, with no point of the finger beyond the fingertip
[[targets]]
type = "power"                  # at `tension`, the phalanges' middles and the fingertip pad lie on a
radius = 0.0425                 # circle of this radius (m) around `center` (default: the best-fitting
tension = 10.0                  # centre), the fingertip below the centre (reaching toward the palm)
[[targets]]
type = "stiffness"              # fingertip linear stiffness at `tension`: principal values (N/m)
tension = 8.0
principal = [5000.0, 30.0, 30.0]
[[targets]]
type = "hold"                   # in this scene (its gripper replaced by the design), resist holds at
scene = "scene.toml"            # least `force` N along `direction` (palm frame): softrigid.design.hold
direction = [1.0, 0.0, 0.0]
force = 9.0
```

Each target turns a batch of designs into dimensionless residuals (..., r): lengths over
``length_scale`` (default the finger length / 100), angles in rad over 0.1 rad,
stiffnesses as log ratios. The design cost is the weighted sum of squares.

Each ``type`` is a :class:`Target` subclass registered in :data:`TARGETS` (kind -> class):
it parses its table, computes its residuals and, where it has one, their analytic
sensitivity. Reading target files (and the base design they name) is
:mod:`softrigid.io.targets`; :meth:`DesignProblem.from_dict` builds a problem from a
file's contents and a gripper.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import Any, Callable, ClassVar, Mapping, Optional, Union

import numpy as np

from ..analysis.gripper import CompiledGripper, closing_sweep
from ..errors import DesignError
from ..mechanics.chain import Chain
from ..mechanics.kinematics import closing_angles, forward
from ..mechanics.statics import SolverOptions, solve
from ..model import Gripper, Joint

DESIGN_SOLVER = SolverOptions(max_iterations=15, max_load_steps=12, min_load_step=1e-2, backend="compiled")
"""Designs that do not converge quickly are penalised, not chased: a failed solve costs
at most a few dozen iterations."""


def _vec(t: Mapping, key: str, path: str, size: Optional[int] = None) -> np.ndarray:
    if key not in t:
        raise DesignError(f"{path}.{key}", "is required")
    a = np.asarray(t[key], dtype=float)
    if size is not None and a.shape[-1:] != (size,):
        raise DesignError(f"{path}.{key}", f"must hold {size}-vectors, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DesignError(f"{path}.{key}", "must be finite")
    return a


def _tension(t: Mapping, path: str) -> float:
    tension = float(_vec(t, "tension", path))
    if tension < 0:
        raise DesignError(f"{path}.tension", "a tendon can only pull: must be >= 0 N")
    return tension


# ============================================================================ the target kinds
@dataclass(frozen=True, eq=False)
class Target(ABC):
    """One behavioural target. A subclass per kind (its ``kind`` is the file's ``type``), each
    registered in :data:`TARGETS`, knows how to read itself from a file table (:meth:`parse`),
    its residuals for a batch of designs (:meth:`residual`), their analytic sensitivity to the
    moduli where it has one (:meth:`sensitivity`, ``has_sensitivity``), and its description
    (:meth:`describe`). Numbers are SI; ``weight`` multiplies its squared residuals.
    """

    weight: float = field(default=1.0, kw_only=True)

    kind: ClassVar[str] = ""
    has_sensitivity: ClassVar[bool] = False
    expensive: ClassVar[bool] = False
    """Each design evaluated costs whole runs (a closing and a pull): the printable search tries
    the roundings of the continuous optimum only."""
    display_unit: ClassVar[tuple[float, str]] = (1.0, "")
    """``(scale, unit)``: what was achieved (SI) times ``scale`` is in ``unit``, the unit the
    description uses."""

    @classmethod
    @abstractmethod
    def parse(cls, table: Mapping[str, Any], path: str, chain: Chain, weight: float = 1.0) -> "Target":
        """The target of a ``[[targets]]`` table (``path`` names it in errors: ``targets[0]``)."""

    @abstractmethod
    def residual(self, problem: "DesignProblem", moduli: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unweighted dimensionless residuals ``r`` (B, k) of a batch of designs ``moduli``
        (B, n_modules), which designs' solves converged ``ok`` (B,), and what was achieved (B, ...)."""

    def sensitivity(self, problem: "DesignProblem", moduli: np.ndarray) -> Optional[np.ndarray]:
        """``d residual / d log E`` (k, n_modules) of one design (n_modules,), unweighted, or
        ``None`` when this kind has none (see ``has_sensitivity``) or a solve fails."""
        return None

    @abstractmethod
    def describe(self) -> str:
        """One line for people."""

    def lumped_stiffness(self, offsets: np.ndarray) -> Optional[np.ndarray]:
        """Planar joint stiffnesses (N*m/rad, (n_modules,)) the lumped planar model reads off this
        target directly, given the tendon offsets (m), or ``None`` (refs [10], [11])."""
        return None

    def fingertip_points(self) -> list[tuple[float, np.ndarray]]:
        """``(tension (N), fingertip point (3,) m, palm frame)`` pairs this target asks for, for the
        lumped model's fit; empty for targets that ask for no fingertip position."""
        return []


TARGETS: dict[str, type[Target]] = {}
"""The target kinds by their file ``type``."""


def register(cls: type[Target]) -> type[Target]:
    """Class decorator: add a target kind to :data:`TARGETS` under its ``kind``."""
    if not cls.kind or cls.kind in TARGETS:
        raise ValueError(f"target kind {cls.kind!r} is empty or already registered")
    TARGETS[cls.kind] = cls
    return cls


def _tip_sensitivities(problem: "DesignProblem", moduli: np.ndarray, tensions) -> Optional[list]:
    """``(equilibrium, dq/dlog E)`` along ``tensions`` (each warm-started from the last), or
    ``None`` if a solve fails."""
    chain, g = problem.chain, problem.gravity
    out, q = [], None
    for tension in tensions:
        eq = solve(chain, tension, g, joint_values=moduli, q0=q, options=DESIGN_SOLVER)
        if not eq.converged:
            return None
        q = eq.q
        out.append((eq, equilibrium_sensitivity(eq, chain)))
    return out


def _tip_jacobian_blocks(problem: "DesignProblem", moduli: np.ndarray, tensions) -> Optional[np.ndarray]:
    steps = _tip_sensitivities(problem, moduli, tensions)
    if steps is None:
        return None
    chain = problem.chain
    return np.vstack([forward(chain, eq.q).point_jacobian(chain.tip_frame) @ dq / problem.length_scale
                      for eq, dq in steps])


@register
@dataclass(frozen=True, eq=False)
class FingertipPath(Target):
    """The fingertip passes through ``points`` (S, 3) m at the increasing ``tensions`` (S,) N."""

    tensions: np.ndarray
    points: np.ndarray

    kind: ClassVar[str] = "fingertip_path"
    display_unit: ClassVar[tuple[float, str]] = (1e3, "mm")
    has_sensitivity: ClassVar[bool] = True

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        tensions = _vec(table, "tensions", path)
        points = _vec(table, "points", path, 3)
        if points.shape[0] != tensions.shape[0]:
            raise DesignError(f"{path}.points", "needs one point per tension")
        if np.any(np.diff(tensions) <= 0) or tensions[0] < 0:
            raise DesignError(f"{path}.tensions", "must be positive and increasing")
        return cls(tensions, points, weight=weight)

    def residual(self, problem, moduli):
        sweep = closing_sweep(problem.chain, np.r_[0.0, self.tensions], problem.gravity, joint_values=moduli,
                              options=DESIGN_SOLVER, stop_on_failure=False)
        tips = np.swapaxes(sweep.tip_positions[1:], 0, 1)  # (B, S, 3)
        ok = np.all(sweep.converged[1:], axis=0)
        return ((tips - self.points) / problem.length_scale).reshape(len(moduli), -1), ok, tips

    def sensitivity(self, problem, moduli):
        return _tip_jacobian_blocks(problem, moduli, self.tensions)

    def describe(self):
        return (f"fingertip through {np.round(np.asarray(self.points) * 1e3, 1).tolist()} mm at "
                f"{np.asarray(self.tensions).tolist()} N")

    def fingertip_points(self):
        return list(zip(self.tensions, self.points))


@register
@dataclass(frozen=True, eq=False)
class FingertipPosition(Target):
    """The fingertip at ``point`` (3,) m at ``tension`` N."""

    tension: float
    point: np.ndarray

    kind: ClassVar[str] = "fingertip_position"
    display_unit: ClassVar[tuple[float, str]] = (1e3, "mm")
    has_sensitivity: ClassVar[bool] = True

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        return cls(_tension(table, path), _vec(table, "point", path, 3), weight=weight)

    def residual(self, problem, moduli):
        eq = solve(problem.chain, self.tension, problem.gravity, joint_values=moduli, options=DESIGN_SOLVER)
        return (eq.tip_position - self.point) / problem.length_scale, eq.converged, eq.tip_position

    def sensitivity(self, problem, moduli):
        return _tip_jacobian_blocks(problem, moduli, [self.tension])

    def describe(self):
        return f"fingertip at {np.round(np.asarray(self.point) * 1e3, 1).tolist()} mm at {self.tension:g} N"

    def fingertip_points(self):
        return [(self.tension, self.point)]


ANGLE_SCALE = 0.1
"""Angles (rad) in residuals are over this."""


@register
@dataclass(frozen=True, eq=False)
class Posture(Target):
    """The joints' closing angles ``angles`` (n_modules,) rad at ``tension`` N."""

    tension: float
    angles: np.ndarray

    kind: ClassVar[str] = "posture"
    display_unit: ClassVar[tuple[float, str]] = (1.0, "rad")
    has_sensitivity: ClassVar[bool] = True

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        tension = _tension(table, path)
        angles = _vec(table, "angles", path)
        if angles.shape != (chain.n_modules,):
            raise DesignError(f"{path}.angles", f"needs {chain.n_modules} angles (one per joint)")
        return cls(tension, angles, weight=weight)

    def residual(self, problem, moduli):
        eq = solve(problem.chain, self.tension, problem.gravity, joint_values=moduli, options=DESIGN_SOLVER)
        ang = closing_angles(problem.chain, eq.q)
        return (ang - self.angles) / ANGLE_SCALE, eq.converged, ang

    def sensitivity(self, problem, moduli):
        steps = _tip_sensitivities(problem, moduli, [self.tension])
        if steps is None:
            return None
        chain = problem.chain
        (eq, dq), = steps
        # the kinematic map q -> closing angles by central differences (no solves)
        eps = 1e-7
        dang = np.stack([(closing_angles(chain, eq.q + eps * e) - closing_angles(chain, eq.q - eps * e)) / (2 * eps)
                         for e in np.eye(chain.dof)], axis=-1)
        return dang @ dq / ANGLE_SCALE

    def describe(self):
        return f"joint closing angles {self.angles} rad at {self.tension:g} N"

    def lumped_stiffness(self, offsets):
        # k_i theta_i = T r_i
        return self.tension * np.asarray(offsets, dtype=float) / np.maximum(np.abs(self.angles), 1e-6)


@register
@dataclass(frozen=True, eq=False)
class Pinch(Target):
    """Closing from 0 to the problem's ``tension_max``, the fingertip reaches the palm's mid-plane
    ``x = midline`` (m) at ``height`` (m), with no point of the finger beyond the fingertip."""

    height: float
    midline: float = 0.0

    kind: ClassVar[str] = "pinch"
    display_unit: ClassVar[tuple[float, str]] = (1e3, "mm")

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        return cls(float(_vec(table, "height", path)), float(table.get("midline", 0.0)), weight=weight)

    def residual(self, problem, moduli):
        # close until every design's fingertip has reached the mid-plane
        chain, g, batch = problem.chain, problem.gravity, len(moduli)
        inward = np.sign(chain.base[0, 1]) or 1.0  # the closing side's palm-x direction
        heights = np.full(batch, np.nan)
        beyond = np.zeros(batch)
        q = None
        prev_travel = prev_y = None
        pending = np.ones(batch, dtype=bool)
        for tension in np.linspace(0.0, problem.tension_max, 81):
            eq = solve(chain, tension, g, joint_values=moduli, q0=q, options=DESIGN_SOLVER)
            q = np.where(eq.converged[:, None], eq.q, q if q is not None else eq.q)
            pending &= eq.converged  # a design that fails before reaching the mid-plane misses it
            travel = (eq.tip_position[:, 0] - self.midline) * inward  # < 0 before the mid-plane
            if prev_travel is not None:
                for b in np.flatnonzero(pending & (travel >= 0)):
                    f = -prev_travel[b] / (travel[b] - prev_travel[b])
                    heights[b] = (1 - f) * prev_y[b] + f * eq.tip_position[b, 1]
                    line = forward(chain, eq.q[b]).centerline()
                    beyond[b] = max(0.0, float(line[:, 1].max() - eq.tip_position[b, 1]))
                    pending[b] = False
            if not pending.any():
                break
            prev_travel, prev_y = travel, eq.tip_position[:, 1]
        ok = np.isfinite(heights)
        r = np.stack([(np.where(ok, heights, 0.0) - self.height) / problem.length_scale,
                      beyond / problem.length_scale], axis=-1)
        return r, ok, heights

    def describe(self):
        return f"fingertip meets the mid-plane x = {self.midline * 1e3:g} mm at {self.height * 1e3:g} mm height"


@register
@dataclass(frozen=True, eq=False)
class Power(Target):
    """At ``tension`` N the phalanges' middles and the fingertip pad lie on a circle of ``radius``
    m around ``center`` (3,) m (``None``: the best-fitting centre), the fingertip below the centre."""

    tension: float
    radius: float
    center: Optional[np.ndarray] = None

    kind: ClassVar[str] = "power"
    display_unit: ClassVar[tuple[float, str]] = (1e3, "mm")

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        tension = _tension(table, path)
        radius = float(_vec(table, "radius", path))
        center = _vec(table, "center", path, 3) if "center" in table else None
        return cls(tension, radius, center, weight=weight)

    def residual(self, problem, moduli):
        chain, batch = problem.chain, len(moduli)
        eq = solve(chain, self.tension, problem.gravity, joint_values=moduli, options=DESIGN_SOLVER)
        pts = contact_points(chain, eq.q)
        if self.center is None:  # the circle that fits the contact points best
            center = np.stack([_fit_circle(pts[b, :, :2]) for b in range(batch)])
            center = np.concatenate([center, pts[:, :1, 2]], axis=-1)
        else:
            center = np.broadcast_to(self.center, (batch, 3))
        dist = np.linalg.norm(pts - center[:, None, :], axis=-1)
        tip_above = np.maximum(0.0, eq.tip_position[:, 1] - center[:, 1])
        r = np.concatenate([(dist - self.radius) / problem.length_scale, tip_above[:, None] / problem.length_scale],
                           axis=-1)
        return r, eq.converged, dist

    def describe(self):
        return f"envelop a circle of radius {self.radius * 1e3:g} mm at {self.tension:g} N"


@register
@dataclass(frozen=True, eq=False)
class Stiffness(Target):
    """Principal values ``principal`` (3,) N/m, decreasing, of the fingertip's linear stiffness
    (tension-held model) at ``tension`` N; residuals are log ratios."""

    tension: float
    principal: np.ndarray

    kind: ClassVar[str] = "stiffness"
    display_unit: ClassVar[tuple[float, str]] = (1.0, "N/m")

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        tension = _tension(table, path)
        principal = np.sort(_vec(table, "principal", path, 3))[::-1]
        if np.any(principal <= 0):
            raise DesignError(f"{path}.principal", "stiffnesses must be positive (N/m)")
        return cls(tension, principal, weight=weight)

    def residual(self, problem, moduli):
        from ..analysis.ellipsoids import fingertip_ellipsoids

        eq = solve(problem.chain, self.tension, problem.gravity, joint_values=moduli, options=DESIGN_SOLVER)
        vals = np.full((len(moduli), 3), np.nan)
        for b in np.flatnonzero(eq.converged & eq.stable):
            vals[b] = fingertip_ellipsoids(eq.member(b), "tension-held").stiffness_linear.semi_axes
        finite = np.isfinite(vals)
        r = np.where(finite, np.log(np.where(finite, vals, 1.0) / self.principal), 10.0)
        return r, eq.converged, vals

    def describe(self):
        return f"fingertip stiffness {self.principal} N/m at {self.tension:g} N"


@register
@dataclass(frozen=True, eq=False)
class Hold(Target):
    """The design, in ``scene`` (a :class:`~softrigid.model.scene.Scene`: its objects, contact
    law and motor; its gripper replaced by the design), holds at least ``force`` N along
    ``direction`` (palm frame) on ``object`` (default: the scene's first free object):
    ``resist``'s largest force (:mod:`softrigid.design.hold`). Residual ``max(0, 1 - F /
    force)``: zero once held. Given several scenes (``scene = [...]``: one gripper for a set
    of objects) the residual is the worst hold's, ``max(0, 1 - min F / force)``; a weighted sum
    is several ``hold`` targets. The scenes are read from the file's ``scene`` (scene files
    beside the target file, or built-in scenes) by :mod:`softrigid.io.targets`.
    """

    scenes: tuple = ()
    direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    force: float = 1.0
    object: Optional[str] = None

    kind: ClassVar[str] = "hold"
    has_sensitivity: ClassVar[bool] = True
    expensive: ClassVar[bool] = True
    display_unit: ClassVar[tuple[float, str]] = (1.0, "N")

    @property
    def scene(self):
        """The first scene."""
        return self.scenes[0]

    @classmethod
    def parse(cls, table, path, chain, weight=1.0):
        from ..model.scene import Scene

        scenes = table.get("scene")
        scenes = tuple(scenes) if isinstance(scenes, (list, tuple)) else (scenes,)
        if not scenes or not all(isinstance(s, Scene) for s in scenes):
            raise DesignError(f"{path}.scene", "is required: a scene file (beside the target file) or a built-in "
                                               "scene, or a list of them, whose gripper is the design being designed")
        d = _vec(table, "direction", path, 3)
        if not np.linalg.norm(d) > 0:
            raise DesignError(f"{path}.direction", "must not be zero")
        force = float(_vec(table, "force", path))
        if not force > 0:
            raise DesignError(f"{path}.force", f"must be a positive force in N, got {force:g}")
        name = table.get("object")
        if name is not None and any(name not in [o.name for o in s.objects] for s in scenes):
            raise DesignError(f"{path}.object", f"no object {name!r} in every scene")
        return cls(scenes, d / np.linalg.norm(d), force, name, weight=weight)

    def _forces(self, problem, moduli) -> list:
        from .hold import hold_force

        return [hold_force(s, problem.model.gripper, moduli, self.direction, self.object) for s in self.scenes]

    def residual(self, problem, moduli):
        moduli = np.atleast_2d(moduli)
        forces = np.array([[np.nan if f is None else f for f in self._forces(problem, m)] for m in moduli])
        ok = np.all(np.isfinite(forces), axis=1)
        worst = np.min(np.nan_to_num(forces), axis=1)
        r = np.where(ok, np.maximum(0.0, 1.0 - worst / self.force), 1.0)
        return r[:, None], ok, worst

    def sensitivity(self, problem, moduli):
        from .hold import hold_gradient

        forces = self._forces(problem, moduli)
        if any(f is None for f in forces):
            return None
        k = int(np.argmin(forces))  # the worst hold's
        if forces[k] >= self.force:  # held everywhere: the residual is zero around
            return np.zeros((1, len(moduli)))
        force, grad = hold_gradient(self.scenes[k], problem.model.gripper, moduli, self.direction, self.object)
        if force is None or grad is None:
            return None
        return (-grad * np.asarray(moduli, dtype=float) / self.force)[None]

    def describe(self):
        where = f" on {self.object}" if self.object else ""
        names = ", ".join(s.name or "(unnamed)" for s in self.scenes)
        return (f"hold at least {self.force:g} N along {np.round(self.direction, 4).tolist()}{where} in "
                f"{'scene' if len(self.scenes) == 1 else 'every scene of'} {names}")


TARGET_TYPES: tuple[str, ...] = tuple(TARGETS)
"""The file ``type`` of every target kind."""

SENSITIVE_TARGETS: tuple[str, ...] = tuple(k for k, cls in TARGETS.items() if cls.has_sensitivity)
"""Targets whose residuals have analytic sensitivities to the moduli (through the tangent
stiffness of the equilibrium); the others are differentiated by finite differences."""


def parse_target(table: Mapping[str, Any], path: str, chain: Chain) -> Target:
    """One ``[[targets]]`` table: its ``type`` picks the kind in :data:`TARGETS`, ``weight`` > 0."""
    kind = table.get("type")
    cls = TARGETS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DesignError(f"{path}.type", f"unknown target type {kind!r}; use one of {', '.join(TARGETS)}")
    w = float(table.get("weight", 1.0))
    if not w > 0:
        raise DesignError(f"{path}.weight", f"must be positive, got {w:g}")
    return cls.parse(table, path, chain, w)


TARGET_FILE_KEYS = frozenset({"design", "finger", "targets", "length_scale", "tension_max", "description",
                              "variables"})
"""The top-level keys of a target file (``[[variables]]``: other design fields the synthesis
chooses, read by :func:`softrigid.io.targets.load_target_fields`)."""


def check_target_keys(data: Mapping[str, Any]) -> None:
    """Raise a :class:`DesignError` naming the first unknown top-level key of a target file."""
    extra = sorted(set(data) - TARGET_FILE_KEYS)
    if extra:
        raise DesignError(extra[0], f"unknown key; allowed: {', '.join(sorted(TARGET_FILE_KEYS))}")


@dataclass(frozen=True, eq=False)
class DesignProblem:
    """A base gripper, the finger designed, and the targets."""

    model: CompiledGripper
    finger: str
    targets: tuple[Target, ...]
    length_scale: float
    tension_max: float = 40.0
    source: str = ""

    @classmethod
    def from_dict(cls, gripper: Union[Gripper, CompiledGripper], data: Mapping[str, Any],
                  source: str = "") -> "DesignProblem":
        """The problem of a target file's contents (a TOML table) on the base ``gripper``; the
        file's ``design`` key, which names that gripper, is read by :mod:`softrigid.io.targets`."""
        check_target_keys(data)
        model = gripper if isinstance(gripper, CompiledGripper) else CompiledGripper.from_gripper(gripper)
        finger = data.get("finger", model.chains[0].finger.name)
        chain = model.chain(finger)
        items = data.get("targets", [])
        if not isinstance(items, list) or not items:
            raise DesignError("targets", "needs at least one [[targets]] table")
        targets = tuple(parse_target(t, f"targets[{i}]", chain) for i, t in enumerate(items))
        scale = float(data.get("length_scale", chain.finger.length / 100))
        return cls(model, finger, targets, scale, float(data.get("tension_max", 40.0)), source)

    def on(self, gripper: Gripper) -> "DesignProblem":
        """The same targets (and length scale) on another gripper, e.g. with other design field
        values; it must have the designed finger."""
        return replace(self, model=CompiledGripper.from_gripper(gripper))

    @property
    def chain(self) -> Chain:
        return self.model.chain(self.finger)

    @property
    def joints(self) -> tuple[Joint, ...]:
        """The joints of the designed finger, in module order (their nominal values are the unknowns)."""
        return tuple(m.joint for m in self.model.gripper.finger(self.finger).modules)

    @property
    def gravity(self) -> np.ndarray:
        return np.asarray(self.model.gripper.gravity)


def contact_points(chain: Chain, q: np.ndarray) -> np.ndarray:
    """Inner-surface middles of the phalanges and the fingertip pad, (..., P, 3)."""
    state = forward(chain, q)
    pts = []
    for i, module in enumerate(chain.finger.modules):
        if module.link is not None:
            pose = state.pose(chain.link_frames[i])
            local = np.array([module.link.length / 2, module.link.height / 2, 0.0])
            pts.append(pose[..., :3, :3] @ local + pose[..., :3, 3])
    tip = state.pose(chain.tip_frame)
    last = chain.finger.modules[-1].link
    pad = np.array([0.0, last.height / 2 if last is not None else 0.0, 0.0])
    pts.append(tip[..., :3, :3] @ pad + tip[..., :3, 3])
    return np.stack(pts, axis=-2)


def _fit_circle(points: np.ndarray) -> np.ndarray:
    """Centre (2,) of the least-squares circle through planar points (Kasa's linear fit)."""
    a = np.column_stack([2 * points, np.ones(len(points))])
    sol, *_ = np.linalg.lstsq(a, np.sum(points**2, axis=1), rcond=None)
    return sol[:2]


def equilibrium_sensitivity(eq, chain: Chain) -> np.ndarray:
    """``dq/dlog E_j`` (n, n_modules) of one equilibrium, by the implicit function theorem.

    ``r(q, E) = Q(q) - K(E) (q - q*) = 0`` with ``K`` linear in each joint's modulus ``E_j``
    (rows of module ``j``): ``dr/dlog E_j = -K_j (q - q*)`` and ``dr/dq = -K_t``, so
    ``dq/dlog E_j = -K_t^-1 K_j (q - q*)``.
    """
    dq = eq.q - chain.rest_q
    k = eq.joint_stiffness
    cols = []
    for j in range(chain.n_modules):
        rows = chain.stiffness_groups == j
        cols.append(-(k * rows[:, None]) @ dq)
    return np.linalg.solve(eq.tangent_stiffness, np.stack(cols, axis=1))


def tip_targets_jacobian(problem: DesignProblem, moduli: np.ndarray,
                         field_derivatives: Optional[Callable[[np.ndarray, np.ndarray], Optional[np.ndarray]]] = None
                         ) -> Optional[tuple[np.ndarray, Optional[np.ndarray]]]:
    """Analytic Jacobians of a problem whose targets are all fingertip targets (paths and
    positions), at one design (n_modules,): ``d residuals / d log E`` (r, n_modules) and, given
    ``field_derivatives`` (joint variables (S, n), tensions (S,) -> d fingertip / d field
    (S, 3, F), or None), ``d residuals / d field`` (r, F) from the same equilibria; ``None``
    when another kind of target is present, a solve fails or ``field_derivatives`` gives None."""
    if not all(isinstance(t, (FingertipPath, FingertipPosition)) for t in problem.targets):
        return None
    moduli = np.asarray(moduli, dtype=float)
    chain = problem.chain
    blocks, field_blocks = [], []
    for t in problem.targets:
        tensions = np.asarray(t.tensions if isinstance(t, FingertipPath) else [t.tension], dtype=float)
        steps = _tip_sensitivities(problem, moduli, tensions)
        if steps is None:
            return None
        w = np.sqrt(t.weight) / problem.length_scale
        blocks.append(w * np.vstack([forward(chain, eq.q).point_jacobian(chain.tip_frame) @ dq for eq, dq in steps]))
        if field_derivatives is not None:
            d = field_derivatives(np.stack([eq.q for eq, _ in steps]), tensions)
            if d is None:
                return None
            field_blocks.append(w * d.reshape(-1, d.shape[-1]))
    return np.vstack(blocks), (np.vstack(field_blocks) if field_derivatives is not None else None)


def residuals(problem: DesignProblem, moduli: np.ndarray) -> tuple[np.ndarray, dict]:
    """Weighted residuals (B, r) of a batch of designs (B, n_modules), and what was achieved
    (target index -> (B, ...)).

    Designs whose solves fail get large residuals (1e3 per component), not errors.
    """
    moduli = np.atleast_2d(np.asarray(moduli, dtype=float))
    parts, achieved = [], {}
    for i, t in enumerate(problem.targets):
        r, ok, achieved[i] = t.residual(problem, moduli)
        r = np.where(np.asarray(ok)[:, None], r, 1e3)
        parts.append(np.sqrt(t.weight) * r)
    return np.concatenate(parts, axis=-1), achieved


def residual_jacobian(problem: DesignProblem, moduli: np.ndarray) -> Optional[np.ndarray]:
    """Analytic ``d residuals / d log E`` (r, n_modules) of one design, or ``None`` when a
    target has no analytic sensitivity (or a solve fails)."""
    if not all(t.has_sensitivity for t in problem.targets):
        return None
    moduli = np.asarray(moduli, dtype=float)
    blocks = []
    for t in problem.targets:
        block = t.sensitivity(problem, moduli)
        if block is None:
            return None
        blocks.append(np.sqrt(t.weight) * block)
    return np.vstack(blocks)
