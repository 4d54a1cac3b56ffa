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
```

Each target turns a batch of designs into dimensionless residuals (..., r): lengths over
``length_scale`` (default the finger length / 100), angles in rad over 0.1 rad,
stiffnesses as log ratios. The design cost is the weighted sum of squares.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np

from ..mechanics.chain import Chain
from ..errors import DesignError
from ..analysis.gripper import CompiledGripper, closing_sweep
from ..io.design import load_design
from ..mechanics.kinematics import closing_angles, forward
from ..mechanics.statics import SolverOptions, solve

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DESIGN_SOLVER = SolverOptions(max_iterations=15, max_load_steps=12, min_load_step=1e-2)
"""Designs that do not converge quickly are penalised, not chased: a failed solve costs
at most a few dozen iterations."""

TARGET_TYPES = ("fingertip_path", "fingertip_position", "posture", "pinch", "power", "stiffness")


@dataclass(frozen=True, eq=False)
class Target:
    """One behavioural target; ``params`` holds its numbers (SI)."""

    kind: str
    params: dict
    weight: float = 1.0

    def describe(self) -> str:
        p = self.params
        if self.kind == "fingertip_path":
            return f"fingertip through {len(p['points'])} points at {p['tensions']} N"
        if self.kind == "fingertip_position":
            return f"fingertip at {np.round(np.asarray(p['point']) * 1e3, 1).tolist()} mm at {p['tension']:g} N"
        if self.kind == "posture":
            return f"joint closing angles {p['angles']} rad at {p['tension']:g} N"
        if self.kind == "pinch":
            return f"fingertip meets the mid-plane x = {p['midline'] * 1e3:g} mm at {p['height'] * 1e3:g} mm height"
        if self.kind == "power":
            return f"envelop a circle of radius {p['radius'] * 1e3:g} mm at {p['tension']:g} N"
        return f"fingertip stiffness {p['principal']} N/m at {p['tension']:g} N"


@dataclass(frozen=True, eq=False)
class DesignProblem:
    """A base gripper, the finger designed, and the targets."""

    model: CompiledGripper
    finger: str
    targets: tuple[Target, ...]
    length_scale: float
    tension_max: float = 40.0
    source: str = ""

    @property
    def chain(self) -> Chain:
        return self.model.chain(self.finger)

    @property
    def gravity(self) -> np.ndarray:
        return np.asarray(self.model.gripper.gravity)


def _vec(t: dict, key: str, path: str, size: Optional[int] = None) -> np.ndarray:
    if key not in t:
        raise DesignError(f"{path}.{key}", "is required")
    a = np.asarray(t[key], dtype=float)
    if size is not None and a.shape[-1:] != (size,):
        raise DesignError(f"{path}.{key}", f"must hold {size}-vectors, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DesignError(f"{path}.{key}", "must be finite")
    return a


def parse_targets(data: dict, source: str = "<targets>") -> DesignProblem:
    allowed = {"design", "finger", "targets", "length_scale", "tension_max", "description"}
    extra = sorted(set(data) - allowed)
    if extra:
        raise DesignError(extra[0], f"unknown key; allowed: {', '.join(sorted(allowed))}")
    if "design" not in data:
        raise DesignError("design", "is required: the base design file (or built-in example) to design")
    design = data["design"]
    base = Path(source).parent / design if source and not Path(design).exists() and (Path(source).parent / design).exists() else design
    model = CompiledGripper.from_gripper(load_design(str(base)))
    finger = data.get("finger", model.chains[0].finger.name)
    chain = model.chain(finger)
    items = data.get("targets", [])
    if not isinstance(items, list) or not items:
        raise DesignError("targets", "needs at least one [[targets]] table")
    targets = []
    for i, t in enumerate(items):
        path = f"targets[{i}]"
        kind = t.get("type")
        if kind not in TARGET_TYPES:
            raise DesignError(f"{path}.type", f"unknown target type {kind!r}; use one of {', '.join(TARGET_TYPES)}")
        w = float(t.get("weight", 1.0))
        if not w > 0:
            raise DesignError(f"{path}.weight", f"must be positive, got {w:g}")
        p: dict = {}
        if kind == "fingertip_path":
            p["tensions"] = _vec(t, "tensions", path)
            p["points"] = _vec(t, "points", path, 3)
            if p["points"].shape[0] != p["tensions"].shape[0]:
                raise DesignError(f"{path}.points", "needs one point per tension")
            if np.any(np.diff(p["tensions"]) <= 0) or p["tensions"][0] < 0:
                raise DesignError(f"{path}.tensions", "must be positive and increasing")
        elif kind in ("fingertip_position", "posture", "stiffness", "power"):
            p["tension"] = float(_vec(t, "tension", path))
            if p["tension"] < 0:
                raise DesignError(f"{path}.tension", "a tendon can only pull: must be >= 0 N")
            if kind == "fingertip_position":
                p["point"] = _vec(t, "point", path, 3)
            elif kind == "posture":
                p["angles"] = _vec(t, "angles", path)
                if p["angles"].shape != (chain.n_modules,):
                    raise DesignError(f"{path}.angles", f"needs {chain.n_modules} angles (one per joint)")
            elif kind == "stiffness":
                p["principal"] = np.sort(_vec(t, "principal", path, 3))[::-1]
                if np.any(p["principal"] <= 0):
                    raise DesignError(f"{path}.principal", "stiffnesses must be positive (N/m)")
            else:
                p["radius"] = float(_vec(t, "radius", path))
                p["center"] = _vec(t, "center", path, 3) if "center" in t else None
        elif kind == "pinch":
            p["height"] = float(_vec(t, "height", path))
            p["midline"] = float(t.get("midline", 0.0))
        targets.append(Target(kind, p, w))
    scale = float(data.get("length_scale", chain.finger.length / 100))
    return DesignProblem(model, finger, tuple(targets), scale, float(data.get("tension_max", 40.0)), source)


def load_targets(path: Union[str, Path]) -> DesignProblem:
    """Read and check a target file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as err:
        raise DesignError("", f"cannot read {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise DesignError("", f"{path} is not valid TOML: {err}") from None
    return parse_targets(data, str(path))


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


def residuals(problem: DesignProblem, moduli: np.ndarray) -> tuple[np.ndarray, dict]:
    """Weighted residuals (B, r) of a batch of designs (B, n_modules), and what was achieved.

    Designs whose solves fail get large residuals (1e3 per component), not errors.
    """
    from ..analysis.ellipsoids import fingertip_ellipsoids

    chain, g = problem.chain, problem.gravity
    moduli = np.atleast_2d(np.asarray(moduli, dtype=float))
    batch = moduli.shape[0]
    parts, achieved = [], {}
    for i, t in enumerate(problem.targets):
        p = t.params
        w = np.sqrt(t.weight)
        if t.kind == "fingertip_path":
            sweep = closing_sweep(chain, np.r_[0.0, p["tensions"]], g, joint_values=moduli, options=DESIGN_SOLVER,
                                  stop_on_failure=False)
            tips = np.swapaxes(sweep.tip_positions[1:], 0, 1)  # (B, S, 3)
            ok = np.all(sweep.converged[1:], axis=0)
            r = ((tips - p["points"]) / problem.length_scale).reshape(batch, -1)
            achieved[i] = tips
        elif t.kind in ("fingertip_position", "posture", "stiffness", "power"):
            eq = solve(chain, p["tension"], g, joint_values=moduli, options=DESIGN_SOLVER)
            ok = eq.converged
            if t.kind == "fingertip_position":
                r = (eq.tip_position - p["point"]) / problem.length_scale
                achieved[i] = eq.tip_position
            elif t.kind == "posture":
                ang = closing_angles(chain, eq.q)
                r = (ang - p["angles"]) / 0.1
                achieved[i] = ang
            elif t.kind == "power":
                pts = contact_points(chain, eq.q)
                if p["center"] is None:  # the circle that fits the contact points best
                    center = np.stack([_fit_circle(pts[b, :, :2]) for b in range(batch)])
                    center = np.concatenate([center, pts[:, :1, 2]], axis=-1)
                else:
                    center = np.broadcast_to(p["center"], (batch, 3))
                dist = np.linalg.norm(pts - center[:, None, :], axis=-1)
                tip_above = np.maximum(0.0, eq.tip_position[:, 1] - center[:, 1])
                r = np.concatenate([(dist - p["radius"]) / problem.length_scale,
                                    tip_above[:, None] / problem.length_scale], axis=-1)
                achieved[i] = dist
            else:
                vals = np.full((batch, 3), np.nan)
                for b in np.flatnonzero(eq.converged & eq.stable):
                    vals[b] = fingertip_ellipsoids(eq.member(b), "tension-held").stiffness_linear.semi_axes
                finite = np.isfinite(vals)
                r = np.where(finite, np.log(np.where(finite, vals, 1.0) / p["principal"]), 10.0)
                achieved[i] = vals
        else:  # pinch: close until every design's fingertip has reached the mid-plane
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
                travel = (eq.tip_position[:, 0] - p["midline"]) * inward  # < 0 before the mid-plane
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
            r = np.stack([(np.where(ok, heights, 0.0) - p["height"]) / problem.length_scale,
                          beyond / problem.length_scale], axis=-1)
            achieved[i] = heights
        r = np.where(ok[:, None], r, 1e3)
        parts.append(w * r)
    return np.concatenate(parts, axis=-1), achieved


SENSITIVE_TARGETS = ("fingertip_path", "fingertip_position", "posture")
"""Targets whose residuals have analytic sensitivities to the moduli (through the tangent
stiffness of the equilibrium); the others are differentiated by finite differences."""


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


def residual_jacobian(problem: DesignProblem, moduli: np.ndarray) -> Optional[np.ndarray]:
    """Analytic ``d residuals / d log E`` (r, n_modules) of one design, or ``None`` when a
    target has no analytic sensitivity (or a solve fails)."""
    if any(t.kind not in SENSITIVE_TARGETS for t in problem.targets):
        return None
    chain, g = problem.chain, problem.gravity
    moduli = np.asarray(moduli, dtype=float)
    blocks = []
    for t in problem.targets:
        p = t.params
        w = np.sqrt(t.weight)
        tensions = p["tensions"] if t.kind == "fingertip_path" else [p["tension"]]
        q = None
        for tension in tensions:
            eq = solve(chain, tension, g, joint_values=moduli, q0=q, options=DESIGN_SOLVER)
            if not eq.converged:
                return None
            q = eq.q
            dq = equilibrium_sensitivity(eq, chain)
            if t.kind == "posture":
                # the kinematic map q -> closing angles by central differences (no solves)
                eps = 1e-7
                dang = np.stack([(closing_angles(chain, q + eps * e) - closing_angles(chain, q - eps * e)) / (2 * eps)
                                 for e in np.eye(chain.dof)], axis=-1)
                blocks.append(w * dang @ dq / 0.1)
            else:
                jp = forward(chain, q).point_jacobian(chain.tip_frame)
                blocks.append(w * jp @ dq / problem.length_scale)
    return np.vstack(blocks)
