"""Table I at the full motor torque: the nominal prediction and its band.

The paper measured Table I "with the maximum motor torque" (Section IV-C) of a Dynamixel
MX-28T (stall torque about 2.5 N*m at 12 V, its maker's figure). The built-in scenes close at
12 N (power) and 10 N (pinch) so that the tests and tutorials stay fast; Table I applies the
torque drive explicitly instead (:func:`full_torque_scene`): ``[motor] control = "torque"``,
``torque_max = 2.5`` N*m on a pulley of radius ``r`` whose pull a two-output differential
shares equally, so that each tendon carries ``torque / (2 r)`` (125 N at the nominal 10 mm).

What the paper does not give is assumed (:data:`RANGES`): a nominal value, and a stated range
over which each assumption is varied alone, the others nominal (one closing and one pull per
value: a :class:`Variant`). The band of a row is the lowest and highest prediction over its
variants that found one; a variant whose closing or pull found none is reported as failed,
with its reason, not as a number. Nothing is tuned to the measurements.

Each variant is an independent job (:func:`run_variant`, a module-level function of plain
values), so that :func:`run_variants` runs them in order or in a process pool; nothing is
cached on disk.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, replace
from typing import Callable, Optional, Sequence

import numpy as np

from ..errors import DesignError

TORQUE_MAX = 2.5  # N*m: the MX-28T's stall torque at 12 V (its maker's figure)
PULLEY_RADIUS = 0.010  # m: assumed (the paper gives none)
STEPS = 100  # closing steps up to the full torque's tension
NOMINAL_GAP = 0.005  # m: the scenes' gap between the object and each finger's inner face at rest


@dataclass(frozen=True)
class Row:
    """A row of Table I: its key, scene, pull direction (palm frame), measurement (N or None)."""

    key: str
    scene: str
    direction: tuple[float, float, float]
    measured: Optional[float]
    description: str


ROWS = (
    Row("power_payload", "paper_power_cylinder", (0.0, 1.0, 0.0), 43.0, "power grasp, payload (pull away from the palm)"),
    Row("power_horizontal", "paper_power_cylinder", (0.0, 0.0, 1.0), 50.0,
        "power grasp, horizontal resistive force (along palm z)"),
    Row("pinch_horizontal", "paper_pinch_cube", (0.0, 0.0, 1.0), 10.5,
        "pinch grasp, horizontal resistive force (along palm z)"),
)
EXTRA = (Row("power_in_plane", "paper_power_cylinder", (1.0, 0.0, 0.0), None,
             "power grasp, in-plane horizontal force (along palm x, toward a finger)"),)
ROW_BY_KEY = {r.key: r for r in ROWS + EXTRA}


class Assumption(enum.Enum):
    """What the paper does not give and Table I's band varies."""

    PULLEY_RADIUS = "pulley_radius"
    FRICTION = "friction"
    FINGER_SPACING = "finger_spacing"
    JOINT_SECTION = "joint_section"
    TENDON_FRICTION = "tendon_friction"


@dataclass(frozen=True)
class Range:
    """An assumption's nominal value and the values of its band (SI units; ``shown`` scales
    them for people, in ``unit``), and why."""

    assumption: Assumption
    nominal: float
    values: tuple[float, ...]
    unit: str
    shown: float
    why: str

    def text(self, value: float) -> str:
        return f"{value * self.shown:g}{(' ' + self.unit) if self.unit else ''}"


RANGES = (
    Range(Assumption.PULLEY_RADIUS, PULLEY_RADIUS, (0.0075, 0.015), "mm", 1e3,
          "the motor pulley's radius, a spool on the MX-28T's horn (the paper gives none): 7.5-15 mm; the tendon "
          "tension at full torque is 2.5 N*m / (2 r), 167-83 N"),
    Range(Assumption.FRICTION, 0.5, (0.3, 0.8), "", 1.0,
          "Coulomb friction between the TPU/ABS phalanges and the object (not measured): 0.3-0.8"),
    Range(Assumption.FINGER_SPACING, NOMINAL_GAP, (0.002, 0.010), "mm", 1e3,
          "the gap at rest between the object and each finger's inner face (the finger bases moved apart "
          "along palm x; the paper gives no spacing): 2-10 mm"),
    Range(Assumption.JOINT_SECTION, 0.008, (0.006, 0.010), "mm", 1e3,
          "every soft joint's section thickness (its bending dimension; width 15 mm kept; the paper gives no "
          "section): 6-10 mm, a bending stiffness 0.42-1.95 times the nominal"),
    Range(Assumption.TENDON_FRICTION, 0.0, (0.2,), "", 1.0,
          "Coulomb friction of the tendon in its holes (capstan law, `tendon_friction`; the paper's model has "
          "none): 0-0.2, a braided line in printed holes"),
)
RANGE_OF = {r.assumption: r for r in RANGES}


@dataclass(frozen=True)
class Variant:
    """One closing and its pulls: the rows (of one scene) pulled from the same closing, an
    assumption changed from its nominal value (None: all nominal) and, where given, a tendon
    tension (N) in place of the full torque's."""

    rows: tuple[str, ...]
    assumption: Optional[Assumption] = None
    value: Optional[float] = None
    tension: Optional[float] = None

    def __post_init__(self) -> None:
        rows = (self.rows,) if isinstance(self.rows, str) else tuple(self.rows)
        if not rows:
            raise DesignError("rows", "a variant pulls at least one row")
        for i, key in enumerate(rows):
            if key not in ROW_BY_KEY:
                raise DesignError(f"rows[{i}]", f"unknown Table I row {key!r}; rows: {', '.join(ROW_BY_KEY)}")
        if len({ROW_BY_KEY[k].scene for k in rows}) > 1:
            raise DesignError("rows", "the rows of one variant share its closing: they must be of one scene")
        object.__setattr__(self, "rows", rows)
        if (self.assumption is None) != (self.value is None):
            raise DesignError("value", "an assumption and its value go together")
        if self.assumption is not None and not isinstance(self.assumption, Assumption):
            raise DesignError("assumption", f"must be an Assumption, got {self.assumption!r}")
        if self.tension is not None and not (np.isfinite(self.tension) and self.tension > 0):
            raise DesignError("tension", f"must be a positive tension in N, got {self.tension!r}")

    @property
    def scene(self) -> str:
        return ROW_BY_KEY[self.rows[0]].scene

    def label(self) -> str:
        what = "nominal" if self.assumption is None else \
            f"{self.assumption.value} = {RANGE_OF[self.assumption].text(self.value)}"
        return what + ("" if self.tension is None else f", at {self.tension:.4g} N")


def full_torque_scene(scene, steps: int = STEPS, assumption: Optional[Assumption] = None,
                      value: Optional[float] = None, tension: Optional[float] = None):
    """The scene with the full-torque drive (``control = "torque"``, :data:`TORQUE_MAX` on a
    :data:`PULLEY_RADIUS` pulley; the scene's outputs: one per finger) in ``steps``, and one
    assumption changed to ``value``; with ``tension`` (N) tension control to it instead, the
    pulley kept (so that the motor torque it needs is known)."""
    from ..model.scene import Motor
    from ..model.parts import Section

    radius = value if assumption is Assumption.PULLEY_RADIUS else PULLEY_RADIUS
    stall = scene.motor.stall_torque
    if tension is None:
        motor = Motor("torque", torque_max=TORQUE_MAX, pulley_radius=radius, stall_torque=stall, steps=steps)
    else:
        motor = Motor("tension", tension_max=tension, pulley_radius=radius, stall_torque=stall, steps=steps)
    scene = replace(scene, motor=motor)
    gripper = scene.gripper
    if assumption is Assumption.FRICTION:
        scene = replace(scene, contact=replace(scene.contact, friction=value))
    elif assumption is Assumption.FINGER_SPACING:
        shift = value - NOMINAL_GAP
        fingers = tuple(replace(f, base_position=(f.base_position[0] + np.sign(f.base_position[0]) * shift,
                                                  *f.base_position[1:])) for f in gripper.fingers)
        scene = replace(scene, gripper=replace(gripper, fingers=fingers))
    elif assumption is Assumption.JOINT_SECTION:
        def thinner(m):  # a joint with a rectangular section (a soft one) gets the thickness
            section = getattr(m.joint, "section", None)
            if section is None or section.half_width is None:
                return m
            return replace(m, joint=replace(m.joint, section=Section.rectangle(2.0 * section.half_width, value)))
        fingers = tuple(replace(f, modules=tuple(thinner(m) for m in f.modules)) for f in gripper.fingers)
        scene = replace(scene, gripper=replace(gripper, fingers=fingers))
    elif assumption is Assumption.TENDON_FRICTION:
        fingers = tuple(replace(f, tendon=replace(f.tendon, friction=value)) for f in gripper.fingers)
        scene = replace(scene, gripper=replace(gripper, fingers=fingers))
    return scene


def _drive(motor, tension: float) -> dict:
    return {"tension": float(tension), "torque": motor.torque_for(tension), "pulley_radius": motor.pulley_radius,
            "outputs": motor.outputs}


def _pull(scene, row: Row, closing) -> dict:
    """The pull of one row from a converged closing: ``max_force`` N and how it failed, or
    None with the reason."""
    from ..analysis.grasping import resist
    from ..errors import ConvergenceError

    try:
        held = resist(scene, row.direction, closing=closing)
    except ConvergenceError as e:  # resist's own check of the closing (not expected here)
        return {"max_force": None, "failure": "closing failed", "message": str(e)}
    if held.failure == "loss of equilibrium" and not held.history:
        return {"max_force": None, "failure": "release failed", "message": held.message}
    return pull_record(held)


def pull_record(held) -> dict:
    """What a row reports of a pull (:class:`~softrigid.analysis.grasping.Resistance`)."""
    return {"max_force": float(held.max_force), "failure": held.failure, "certified": bool(held.certified),
            "control": held.control, "peak_displacement": held.peak_displacement, "failed_at": held.failed_at,
            "capacity": None if held.capacity is None else [float(c) for c in held.capacity], "message": held.message}


def run_variant(variant: Variant, steps: int = STEPS) -> list[dict]:
    """Close the variant's scene at full torque (or its tension) once and pull its object
    along each row's direction from a copy of that closing (:meth:`ContactSolver.snapshot`).

    Returns, per row, a JSON-ready dict: the drive (``tension`` N per tendon, the motor
    ``torque`` N*m, ``pulley_radius``, ``outputs``), the ``closing`` (the tension and torque it
    reached, the limit points it passed with their torque, each free finger's limit tension),
    and the pull (``max_force`` N, ``failure``, ``certified``, ``control`` of the pull...) or,
    where the closing or the pull found no equilibrium, ``max_force`` None and ``failure`` and
    ``message`` saying why."""
    from ..analysis.grasping import close_on
    from ..io.scene import load_scene
    from ..mechanics.limits import limit_tension

    start = time.perf_counter()
    scene = full_torque_scene(load_scene(variant.scene), steps, variant.assumption, variant.value, variant.tension)
    motor = scene.motor
    common = {"assumption": None if variant.assumption is None else variant.assumption.value,
              "value": variant.value, "label": variant.label(), "steps": int(steps),
              "friction": scene.contact.friction, "motor_control": motor.control, **_drive(motor, motor.tension_max)}
    solver, grasp = close_on(scene)
    good = [s for s in grasp.steps if s.converged]
    reached = good[-1].tension if good else 0.0
    limits = []
    for chain in solver.problem.chains:
        lp = limit_tension(chain, scene.gripper.gravity, tension_max=motor.tension_max)
        limits.append(None if lp is None else float(lp.tension))
    common["closing"] = {"converged": grasp.converged, "reached": _drive(motor, reached),
                         "events": [dict(e.as_dict(), torque=motor.torque_for(e.tension)) for e in grasp.events],
                         "free_finger_limit_tensions": limits,
                         "message": "" if grasp.converged else grasp.steps[-1].message,
                         "seconds": time.perf_counter() - start}
    out = []
    kept = solver.snapshot() if grasp.converged else None
    for key in variant.rows:
        began = time.perf_counter()
        if kept is None:
            pull = {"max_force": None, "failure": "closing failed",
                    "message": f"the closing stopped at {reached:.4g} N ({motor.torque_for(reached):.3g} N*m) of "
                               f"{motor.tension_max:.4g} N: {grasp.steps[-1].message}"}
        else:
            pull = _pull(scene, ROW_BY_KEY[key], (kept.snapshot(), grasp))
        out.append({"row": key, **common, **pull, "pull_seconds": time.perf_counter() - began})
    return out


def band_variants(rows: Sequence[str] = tuple(r.key for r in ROWS),
                  assumptions: Sequence[Assumption] = tuple(Assumption)) -> list[Variant]:
    """The band's jobs: each assumption at each of its range's values, one closing per
    scene of ``rows`` (its rows pulled from it)."""
    return [Variant(keys, a, v) for keys in _by_scene(rows) for a in assumptions for v in RANGE_OF[a].values]


def nominal_variants(rows: Sequence[str]) -> list[Variant]:
    """The nominal closings: one per scene of ``rows``."""
    return [Variant(keys) for keys in _by_scene(rows)]


def _by_scene(rows: Sequence[str]) -> list[tuple[str, ...]]:
    """The rows grouped by their scene (in order): the rows of a group share a closing."""
    scenes: dict = {}
    for key in rows:
        scenes.setdefault(ROW_BY_KEY[key].scene, []).append(key)
    return [tuple(keys) for keys in scenes.values()]


def _job(args):
    variant, steps = args
    return run_variant(variant, steps)


def run_variants(variants: Sequence[Variant], steps: int = STEPS, workers: int = 1,
                 echo: Callable[[str], None] = print) -> list[dict]:
    """Run the jobs, in order (``workers`` 1) or in a pool of that many processes; the
    per-row results of every job, in the jobs' order."""
    if not (isinstance(workers, int) and workers >= 1):
        raise DesignError("workers", f"must be a positive number of processes, got {workers!r}")
    jobs = [(v, int(steps)) for v in variants]
    if workers == 1 or len(jobs) <= 1:
        done = []
        for v, s in jobs:
            echo(f"Table I at full torque: {', '.join(v.rows)}, {v.label()} ...")
            done.append(run_variant(v, s))
    else:
        from concurrent.futures import ProcessPoolExecutor

        echo(f"Table I at full torque: {len(jobs)} closings in {workers} processes ...")
        with ProcessPoolExecutor(max_workers=workers) as pool:
            done = list(pool.map(_job, jobs))
    return [r for rows in done for r in rows]


def summarize_band(row: Row, nominal: dict, variants: Sequence[dict]) -> dict:
    """A row's band (``low``, ``high`` N over the nominal and the variants that found a
    prediction), its ratio to the measurement, and per assumption the predictions at its
    range's values and their swing (the tornado chart's bars, largest first)."""
    mine = [v for v in variants if v["row"] == row.key]
    found = [p["max_force"] for p in [nominal, *mine] if p["max_force"] is not None]
    low, high = (min(found), max(found)) if found else (None, None)
    bars = []
    for r in RANGES:
        at = [v for v in mine if v["assumption"] == r.assumption.value]
        if not at:
            continue
        forces = [v["max_force"] for v in at if v["max_force"] is not None]
        base = nominal["max_force"]
        swing = (max(forces + [base]) - min(forces + [base])) if forces and base is not None else None
        bars.append({"assumption": r.assumption.value, "nominal": r.nominal, "unit": r.unit,
                     "values": [{"value": v["value"], "text": r.text(v["value"]), "max_force": v["max_force"],
                                 "failure": v["failure"], "tension": v["tension"], "torque": v["torque"]} for v in at],
                     "swing": swing})
    bars.sort(key=lambda b: -1.0 if b["swing"] is None else b["swing"], reverse=True)

    def ratio(x):
        return None if (x is None or not row.measured) else x / row.measured

    return {"low": low, "high": high, "ratio": ratio(nominal["max_force"]), "ratio_low": ratio(low),
            "ratio_high": ratio(high), "failed": [v["label"] for v in mine if v["max_force"] is None],
            "tornado": bars}


def plot_tornado(table: dict, path) -> list:
    """The tornado chart: per row, each assumption's bar from its lowest to its highest
    prediction over its range (largest swing on top), the nominal prediction and the
    measurement as lines; a value whose closing or pull failed is marked with an x at the
    nominal and named. Returns the written paths."""
    from .plotting import _pyplot, save

    plt = _pyplot()
    rows = [r for r in table["rows"] if r.get("band")]
    fig, axes = plt.subplots(len(rows), 1, figsize=(9.0, 2.2 + 1.6 * len(rows)), squeeze=False,
                             constrained_layout=True)
    for ax, row in zip(axes[:, 0], rows):
        nominal = row["predicted"]["max_force"]
        bars = list(reversed(row["band"]["tornado"]))  # largest swing at the top
        for y, bar in enumerate(bars):
            failed = 0
            for v in bar["values"]:
                if v["max_force"] is None or nominal is None:
                    at = nominal or 0.0
                    ax.plot([at], [y], "x", color="k")
                    what = v["failure"] if v["max_force"] is None else f"{v['max_force']:.3g} N"
                    ax.annotate(f"{v['text']}: {what}", (at, y), fontsize=7, xytext=(6, 4 - 10 * failed),
                                textcoords="offset points")
                    failed += 1
                    continue
                left, width = min(v["max_force"], nominal), abs(v["max_force"] - nominal)
                color = "tab:blue" if v["value"] < bar["nominal"] else "tab:orange"
                ax.barh(y, max(width, 1e-3 * max(nominal, 1.0)), left=left, height=0.6, color=color, alpha=0.8)
                ax.annotate(v["text"], (v["max_force"], y), fontsize=7, ha="left" if v["max_force"] >= nominal
                            else "right", va="center", xytext=(3 if v["max_force"] >= nominal else -3, 0),
                            textcoords="offset points")
        ax.set_yticks(range(len(bars)), [b["assumption"].replace("_", " ") for b in bars], fontsize=8)
        if nominal is not None:
            ax.axvline(nominal, color="k", lw=1.0, label=f"predicted, nominal: {nominal:.3g} N")
        else:
            ax.text(0.5, 0.85, f"nominal: {row['predicted']['failure']} (no prediction at full torque)",
                    transform=ax.transAxes, ha="center", fontsize=8)
        if row["measured"]:
            ax.axvline(row["measured"], color="tab:red", lw=1.2, ls="--", label=f"measured: {row['measured']:.3g} N")
        ax.set_xlabel("force held (N)")
        shown = [v["max_force"] for b in bars for v in b["values"] if v["max_force"] is not None]
        ax.set_xlim(0.0, 1.15 * max(shown + [nominal or 0.0, row["measured"] or 0.0, 1.0]))
        ax.grid(alpha=0.3, axis="x")
        ax.legend(fontsize=7, loc="lower right")
        drive = row["predicted"]
        ax.set_title(f"{row['description']}: at {drive['torque']:.3g} N*m, {drive['tension']:.4g} N per tendon "
                     "(blue: the range's low value, orange: its high value)", fontsize=8)
    return save(fig, path)
