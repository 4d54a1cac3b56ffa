"""The paper's Fig. 6, predicted: the power and the pinch gripper grasp YCB objects at full motor torque.

Each object of :data:`OBJECTS` is grasped by the gripper its size suits, at the drive of
the paper's tests: a Dynamixel MX-28T at its stall torque (2.5 N m, its maker's figure at
12 V) on a 10 mm pulley (assumed, as in the built-in scenes) through the two-output
differential: 2.5 / (2 x 0.01) = 125 N a tendon (``[motor] control = "torque"``). Per object:

* the closing (:func:`softrigid.analysis.grasping.close_on`, in ``steps`` torque steps,
  limit points passed and reported), the object held in place while the fingers close;
* whether it is **held**: the closing reached full torque, every finger touches the object
  there, and the object let go (free, under its weight) finds an equilibrium in the grasp;
* its **payload** (the largest pull away from the palm, palm +y: the gripper holding the
  object under it) and its **horizontal hold** (the largest pull along palm z, across the
  fingers' closing plane, where friction alone holds), each by
  :func:`softrigid.analysis.grasping.resist` (the motor keeping its torque,
  displacement-controlled pulls through the largest force) from the same closed grasp.

An object the gripper does not hold is a result with its reason (it does not fit between the
open fingers; the closing stopped before full torque, the pulls then made at its last
equilibrium; a finger does not touch it; no equilibrium once let go), never an error.

Placement (stated per object in :data:`OBJECTS`): each object's frame at its convex hull's
centroid (the YCB placement of :mod:`softrigid.io`), turned by its ``rpy`` so that the side
the fingers close on faces them, centred between the fingers (x = z = 0). Power grasp: resting
on the palm, its lowest point 0.1 mm above the palm's top face (y = 0). Pinch grasp: in the air
between the distal phalanges, its centroid at their mid-height at rest (y = 92.5 mm, as the
paper_pinch_cube scene's cube). Masses are the YCB set's published ones (Calli et al. 2015),
where the set gives one. Friction 0.5, rigid contact (the built-in scenes' assumptions).

The objects are independent jobs (:func:`grasp_object`, JSON-ready results), run in a
process pool by :func:`run_gallery`; :func:`plot_gallery` draws the grid of the grasps.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from ..errors import ConvergenceError, DesignError


class Hand(enum.Enum):
    """Which of the paper's grippers grasps an object (its design file among the built-in scenes')."""

    POWER = "power"
    PINCH = "pinch"


DESIGNS = {Hand.POWER: "designs/paper_power_wide.toml", Hand.PINCH: "designs/paper_pinch_cube.toml"}
"""The grippers of the built-in Table I scenes (paper_power_cylinder, paper_pinch_cube)."""

TORQUE = 2.5
"""N m: the Dynamixel MX-28T's stall torque at 12 V (its maker's figure): the full motor torque."""
PULLEY_RADIUS = 0.01
"""m: the motor pulley (assumed, as in the built-in scenes)."""
OUTPUTS = 2
"""Tendons sharing the pulley's pull (the two-finger differential): 125 N a tendon."""
FRICTION = 0.5
PALM_CLEARANCE = 1e-4
"""m between a power-grasp object's lowest point and the palm's top face at the start."""
PINCH_HEIGHT = 0.0925
"""m: the pinch gripper's distal phalanges' mid-height at rest (they span 80-105 mm)."""
PAYLOAD = (0.0, 1.0, 0.0)
"""The payload pull: away from the palm (palm +y), as Table I's (softrigid.app.table1)."""
HORIZONTAL = (0.0, 0.0, 1.0)
"""The horizontal pull: along palm z, across the closing plane, as Table I's."""


@dataclass(frozen=True)
class GalleryObject:
    """One object of the gallery: the YCB name, the gripper, its turn ``rpy`` (rad, the scene
    file's convention) from the YCB model's axes, its mass (kg), whether it is decomposed into
    convex parts (CoACD), how it is placed and why (``placement``), and ``across`` (m): the palm z
    of its hull's centroid (0: the centroid between the fingers; else the part the fingers close
    on is, such as a mug's body beside its handle)."""

    ycb: str
    hand: Hand
    rpy: tuple[float, float, float]
    mass: float
    placement: str
    decompose: bool = False
    across: float = 0.0


_H = math.pi / 2
OBJECTS = (
    GalleryObject("007_tuna_fish_can", Hand.POWER, (0.0, 0.0, 0.0), 0.171,
                  "on its side, axis along palm z (as the ycb_tuna_can scene): 85.6 mm across, the paper's cylinder"),
    GalleryObject("005_tomato_soup_can", Hand.POWER, (0.0, 0.0, 0.0), 0.349,
                  "on its side, axis along palm z: a 68 mm cylinder 102 mm long, the paper's cylinder thinner"),
    GalleryObject("010_potted_meat_can", Hand.POWER, (0.0, -_H, -_H), 0.370,
                  "standing, its 60 mm side between the fingers, its 102 mm length along palm z: a rounded box"),
    GalleryObject("025_mug", Hand.POWER, (0.0, -_H, -_H), 0.118,
                  "standing on its bottom, the handle along palm z (out of the fingers' plane), the 93 mm body "
                  "between the fingers, its axis in their plane (the hull's centroid 5.3 mm from it toward the "
                  "handle: the middle of the body's extents along palm z at its bottom and at its rim); its convex "
                  "hull: the hull's fill between handle and body lies beyond the fingers' 15 mm width (decompose = "
                  "true would make the handle a part of its own, but CoACD takes minutes on this 8k-vertex scan)",
                  across=0.0053),
    GalleryObject("077_rubiks_cube", Hand.POWER, (0.0, 0.0, 1.1), 0.252,
                  "turned 63 deg about its z so that its faces meet the fingers: a 58 mm cube"),
    GalleryObject("061_foam_brick", Hand.POWER, (0.0, 0.0, 0.0), 0.028,
                  "standing on its 52 x 51 mm end, 78 mm high: a tall box"),
    GalleryObject("055_baseball", Hand.POWER, (0.0, 0.0, 0.0), 0.148, "resting on the palm: a 73 mm sphere"),
    GalleryObject("056_tennis_ball", Hand.POWER, (0.0, 0.0, 0.0), 0.058, "resting on the palm: a 67 mm sphere"),
    GalleryObject("017_orange", Hand.POWER, (0.0, 0.0, 0.0), 0.047,
                  "resting on the palm: a 72 mm fruit, a fine hull (5,528 vertices)"),
    GalleryObject("013_apple", Hand.POWER, (0.0, 0.0, 0.0), 0.068,
                  "resting on the palm: a 75 mm fruit, a fine hull (4,374 vertices)"),
    GalleryObject("070-b_colored_wood_blocks", Hand.PINCH, (0.0, 0.0, 0.576), 0.0108,
                  "a 26 mm block turned 33 deg about its z so that two faces meet the fingertips, pinched in the air"),
    GalleryObject("062_dice", Hand.PINCH, (0.0, 0.0, 0.0), 0.0052, "a 17 mm rounded cube pinched in the air"),
    GalleryObject("040_large_marker", Hand.PINCH, (_H, 0.0, 0.0), 0.0158,
                  "its axis along palm z, pinched across its 19-21 mm barrel"),
    GalleryObject("072-c_toy_airplane", Hand.PINCH, (0.0, 0.0, 0.0), 0.020,
                  "a 31 mm round part (the YCB table gives no mass for it: 20 g assumed), axis along palm z, "
                  "pinched across"),
)
"""The gallery's objects: ten power grasps (cans, a box, a mug, a cube, balls, fruit) and four
pinches (a block, a die, a marker, a round part): shapes that fit the open fingers (95 mm between
the power gripper's phalanges, 35 mm between the pinch gripper's fingertips at rest)."""


def _entry(name: str) -> GalleryObject:
    for o in OBJECTS:
        if o.ycb == name:
            return o
    known = ", ".join(o.ycb for o in OBJECTS)
    raise DesignError("objects", f"{name!r} is not in the gallery (objects: {known})")


def gallery_objects(names: Optional[Sequence[str]] = None) -> tuple[GalleryObject, ...]:
    """The entries of ``names`` (YCB names, or their number prefix such as ``"007"``); all without names."""
    if not names:
        return OBJECTS
    out = []
    for n in names:
        hits = [o for o in OBJECTS if o.ycb == n or o.ycb.split("_", 1)[0] == n]
        out.append(hits[0] if len(hits) == 1 else _entry(n))
    return tuple(out)


def _scene_data(entry: GalleryObject, position, steps: int) -> dict:
    obj = {"name": entry.ycb.split("_", 1)[1] if "_" in entry.ycb else entry.ycb, "ycb": entry.ycb,
           "position": [float(v) for v in position], "rpy": list(entry.rpy), "fixed": False, "mass": entry.mass}
    if entry.decompose:
        obj["decompose"] = True
    return {"name": f"gallery-{entry.ycb}", "description": f"{entry.hand.value} grasp of the YCB {entry.ycb}",
            "design": DESIGNS[entry.hand], "objects": [obj], "contact": {"friction": FRICTION, "model": "rigid"},
            "motor": {"control": "torque", "torque_max": TORQUE, "steps": int(steps), "pulley_radius": PULLEY_RADIUS,
                      "outputs": OUTPUTS, "stall_torque": TORQUE}}


def gallery_scene(entry: GalleryObject, steps: int = 40):
    """The scene of one gallery object (placed as the module says): a :class:`~softrigid.model.scene.Scene`.

    Raises DesignError (``objects[0]``) where the object, so placed, starts inside the gripper."""
    from ..io.scene import parse_scene, resolve_scene_path

    base = resolve_scene_path("paper_power_cylinder").parent
    probe = parse_scene(_scene_data(entry, (0.0, 1.0, 0.0), steps), base, check_start=False).objects[0]
    if entry.hand == Hand.POWER:
        lowest = min(_lowest(shape, probe.rotation) for shape in _convex_parts(probe.shape))
        position = (0.0, PALM_CLEARANCE - lowest, entry.across)
    else:
        position = (0.0, PINCH_HEIGHT, entry.across)
    return parse_scene(_scene_data(entry, position, steps), base)


def _convex_parts(shape):
    return getattr(shape, "parts", None) or (shape,)


def _lowest(shape, rotation) -> float:
    return float(np.min(np.asarray(shape.vertices) @ np.asarray(rotation)[1]))


def grasp_object(entry: GalleryObject, steps: int = 40, pulls: bool = True) -> dict:
    """Grasp one gallery object at full torque; a JSON-ready dict (see ``docs/gallery.md``).

    ``steps``: the closing's torque steps; ``pulls``: also find the payload and the horizontal
    hold (else only whether it is held)."""
    from ..analysis.grasping import close_on, resist

    start = time.perf_counter()
    out = {"ycb": entry.ycb, "gripper": entry.hand.value, "placement": entry.placement, "mass": entry.mass,
           "decompose": entry.decompose, "torque": TORQUE, "tension": TORQUE / (OUTPUTS * PULLEY_RADIUS),
           "steps": int(steps), "held": False, "payload": None, "horizontal": None}
    try:
        scene = gallery_scene(entry, steps)
    except DesignError as err:
        out.update(fits=False, why=f"does not fit the open gripper as placed: {err}", seconds=time.perf_counter() - start)
        return out
    obj = scene.objects[0]
    out.update(fits=True, object=obj.name, position=[float(v) for v in obj.position],
               rpy=[float(v) for v in obj.rpy], parts=len(_convex_parts(obj.shape)),
               vertices=int(sum(len(p.vertices) for p in _convex_parts(obj.shape))))
    solver, grasp = close_on(scene)
    good = [s for s in grasp.steps if s.converged]
    out.update(converged=grasp.converged, events=[e.as_dict() for e in grasp.events],
               closing_message="" if grasp.converged else grasp.steps[-1].message)
    if not good:
        out.update(why=f"no equilibrium at the first step: {grasp.steps[-1].message}",
                   seconds=time.perf_counter() - start)
        return out
    last = good[-1]
    fingers = [f.name for f in scene.gripper.fingers]
    out["reached"] = {"tension": float(last.tension), "torque": scene.motor.torque_for(last.tension)}
    out["fingers"] = _finger_rows(fingers, last, obj.name)
    out["figure"] = _panel(scene, last)
    closed = grasp if grasp.converged else type(grasp)(grasp.finger_names, grasp.object_names, grasp.control,
                                                       tuple(good), grasp.released, grasp.held, grasp.events)
    kept = solver.snapshot()
    released = solver.release([obj.name])
    touching = [f for f in fingers if any(c.finger == f and c.object == obj.name for c in released.contacts)] \
        if released.converged else []
    reasons = []
    if not grasp.converged:
        reasons.append(f"the closing stopped at {last.tension:.4g} N of {out['tension']:.4g} N: "
                       f"{grasp.steps[-1].message}")
    if not released.converged:
        reasons.append(f"let go, the object finds no equilibrium in the grasp: {released.message}")
    elif len(touching) < len(fingers):
        reasons.append(f"finger(s) {', '.join(f for f in fingers if f not in touching)} do not touch it")
    out["balance"] = _balance(scene, released if released.converged else last, obj)
    out["held"] = not reasons
    out["why"] = "; ".join(reasons) if reasons else "every finger touches it at full torque, in equilibrium free"
    if released.converged:
        out["figure"] = _panel(scene, released)
        out["fingers"] = _finger_rows(fingers, released, obj.name)
    if pulls and released.converged:
        for key, direction in (("payload", PAYLOAD), ("horizontal", HORIZONTAL)):
            solver.restore(kept)
            try:
                r = resist(scene, direction, closing=(solver, closed))
            except ConvergenceError as err:
                out[key] = {"max_force": None, "failure": "loss of equilibrium", "message": str(err)}
                continue
            out[key] = {"direction": list(direction), "max_force": float(r.max_force), "failure": r.failure,
                        "certified": bool(r.certified), "peak_displacement": r.peak_displacement,
                        "tension": float(last.tension), "message": r.message}
    out["seconds"] = time.perf_counter() - start
    return out


def _balance(scene, step, obj) -> dict:
    """The object's balance at a step, from the contact records alone: the sum of the contact
    forces on it and its weight (``residual``, N, palm frame; zero at an equilibrium of the free
    object, to the solver's tolerance) and the largest of those forces (``scale``, N)."""
    weight = float(obj.mass or 0.0) * np.asarray(scene.gripper.gravity, dtype=float)
    total, scale = weight.copy(), float(np.linalg.norm(weight))
    for c in step.contacts:
        sign = 1.0 if c.object == obj.name else (-1.0 if c.body == obj.name and not c.finger else 0.0)
        total += sign * np.asarray(c.force, dtype=float)
        scale = max(scale, float(np.linalg.norm(c.force)) if sign else scale)
    return {"residual": total.tolist(), "scale": scale}


def _finger_rows(fingers, step, name: str) -> list[dict]:
    rows = []
    for f, finger in enumerate(fingers):
        on = [c for c in step.contacts if c.finger == finger and c.object == name]
        rows.append({"name": finger, "tension": float(step.finger_tensions[f]),
                     "tendon_travel": float(step.tendon_travel[f]), "contacts": len(on),
                     "normal_force": float(sum(c.normal_force for c in on)),
                     "bodies": sorted({c.body for c in on})})
    return rows


def _panel(scene, step) -> dict:
    """What a panel of the grid draws, projected in the gripper's view (mm): each finger's
    solids, the object's convex parts, the palm, the contact points and forces on the object."""
    from ..analysis.view import gripper_view
    from ..mechanics.chain import Chain
    from .plotting import finger_outlines, shape_outline

    chains = [Chain.from_finger(f) for f in scene.gripper.fingers]
    view = gripper_view(chains, [step.tip_positions[f][None] for f in range(len(chains))])
    fingers = [[(1e3 * o.polygon).tolist() for o in finger_outlines(c, step.q[f], view)] for f, c in enumerate(chains)]
    parts = [(1e3 * shape_outline(p, step.solid_poses[0], view)).tolist() for p in _convex_parts(scene.objects[0].shape)]
    palm = scene.gripper.palm
    palm_outline = [] if palm is None else (1e3 * shape_outline(palm.shape, palm.pose, view)).tolist()
    contacts = [{"point": (1e3 * view.project(np.array(c.point))).tolist(),
                 "direction": (view.basis @ np.array(c.normal)).tolist(), "normal_force": float(c.normal_force)}
                for c in step.contacts if c.finger]
    return {"fingers": fingers, "object": parts, "palm": palm_outline, "contacts": contacts,
            "across": view.across_label, "up": view.up_label}


def run_gallery(objects: Sequence[GalleryObject] = OBJECTS, steps: int = 40, pulls: bool = True, jobs: int = 1,
                echo: Callable[[str], None] = lambda s: None) -> dict:
    """Every object's :func:`grasp_object`, in ``jobs`` processes; a JSON-ready dict with the
    objects in the order given (``"objects"``), the drive, and the wall time (``"seconds"``)."""
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 10_000:
        raise DesignError("steps", f"must be a whole number in 1..10000, got {steps!r}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise DesignError("jobs", f"must be a whole number >= 1, got {jobs!r}")
    start = time.perf_counter()
    results: list = [None] * len(objects)
    if jobs == 1 or len(objects) <= 1:
        for i, entry in enumerate(objects):
            results[i] = grasp_object(entry, steps, pulls)
            echo(object_line(results[i]))
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=min(jobs, len(objects))) as pool:
            futures = {pool.submit(grasp_object, entry, steps, pulls): i for i, entry in enumerate(objects)}
            for done in as_completed(futures):
                results[futures[done]] = done.result()
                echo(object_line(results[futures[done]]))
    return {"torque": TORQUE, "pulley_radius": PULLEY_RADIUS, "outputs": OUTPUTS,
            "tension": TORQUE / (OUTPUTS * PULLEY_RADIUS), "friction": FRICTION, "steps": steps, "pulls": pulls,
            "jobs": jobs, "objects": results, "held": sum(1 for r in results if r["held"]),
            "seconds": time.perf_counter() - start}


def _force(pull: Optional[dict]) -> str:
    if not pull or pull.get("max_force") is None:
        return "-"
    return f"{pull['max_force']:.4g} N ({pull['failure']})"


def object_line(r: dict) -> str:
    """One object's result in words."""
    head = f"{r['ycb']} ({r['gripper']}): {'held' if r['held'] else 'not held'}"
    if r["held"] or r.get("payload"):
        head += f"; payload {_force(r.get('payload'))}, horizontal {_force(r.get('horizontal'))}"
    if not r["held"]:
        head += f"; {r['why']}"
    return head + f" [{r['seconds']:.1f} s]"


def gallery_markdown(data: dict) -> str:
    """The gallery as a Markdown report: the drive, a table of the objects, how each was placed."""
    lines = ["# YCB gallery: the paper's Fig. 6 at full motor torque", "",
             f"Motor torque {data['torque']:g} N m on a {1e3 * data['pulley_radius']:g} mm pulley, {data['outputs']} "
             f"tendons: {data['tension']:g} N a tendon; friction {data['friction']:g}; {data['steps']} torque steps. "
             f"{data['held']} of {len(data['objects'])} objects held; {data['seconds']:.0f} s.", "",
             "| object | gripper | held | payload (N) | horizontal (N) | finger forces (N) | why |",
             "|---|---|---|---|---|---|---|"]
    for r in data["objects"]:
        forces = ", ".join(f"{f['normal_force']:.3g}" for f in r.get("fingers", ()))
        lines.append(f"| {r['ycb']} | {r['gripper']} | {'yes' if r['held'] else 'no'} | {_force(r.get('payload'))} | "
                     f"{_force(r.get('horizontal'))} | {forces or '-'} | {r['why']} |")
    lines += ["", "![grasps](gallery.png)", "", "Placement:", ""]
    lines += [f"- {r['ycb']}: {r['placement']}" + (f" (centroid at {[round(1e3 * v, 2) for v in r['position']]} mm)"
                                                   if r.get("position") else "") for r in data["objects"]]
    return "\n".join(lines) + "\n"


def plot_gallery(data: dict, path: Path, columns: int = 5) -> list[Path]:
    """The grid of the grasps (one panel per object: the gripper at its last equilibrium, the
    object's convex parts, the contact forces on the object as arrows); PNG and SVG."""
    from .plotting import _pyplot, finger_color, save

    plt = _pyplot()
    results = data["objects"]
    rows = max(1, math.ceil(len(results) / columns))
    cols = min(columns, max(1, len(results)))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.6 * rows), squeeze=False)
    biggest = max((c["normal_force"] for r in results if r.get("figure") for c in r["figure"]["contacts"]),
                  default=0.0)
    scale = 20.0 / biggest if biggest > 0 else 0.0  # mm per N: the largest force 20 mm long
    for ax, r in zip(axes.ravel(), results):
        panel = r.get("figure")
        if panel is None:
            ax.text(0.5, 0.5, r["why"], ha="center", va="center", wrap=True, fontsize=7, transform=ax.transAxes)
        else:
            if panel["palm"]:
                p = np.array(panel["palm"])
                ax.fill(p[:, 0], p[:, 1], fc="0.82", ec="0.45", lw=0.8, zorder=1)
            for part in panel["object"]:
                p = np.array(part)
                if len(p):
                    ax.fill(p[:, 0], p[:, 1], fc="#f2d7a0", ec="#a0783c", lw=0.8, zorder=1.5)
            for f, solids in enumerate(panel["fingers"]):
                for poly in solids:
                    p = np.array(poly)
                    ax.fill(p[:, 0], p[:, 1], fc=finger_color(f), ec="0.2", lw=0.5, alpha=0.75, zorder=2)
            for c in panel["contacts"]:
                tail = np.array(c["point"])
                head = tail + scale * c["normal_force"] * np.array(c["direction"])
                ax.annotate("", xy=head, xytext=tail, zorder=30, annotation_clip=False,
                            arrowprops=dict(arrowstyle="->", color="crimson", lw=1.0))
            ax.set_aspect("equal")
            ax.set_xlabel(panel["across"], fontsize=7)
            ax.set_ylabel(panel["up"], fontsize=7)
            ax.tick_params(labelsize=6)
        status = "held" if r["held"] else "NOT held"
        ax.set_title(f"{r['ycb']} ({r['gripper']})\n{status}; payload {_force(r.get('payload'))}\n"
                     f"horizontal {_force(r.get('horizontal'))}", fontsize=7)
    for ax in axes.ravel()[len(results):]:
        ax.set_axis_off()
    fig.suptitle(f"YCB objects at {data['torque']:g} N m ({data['tension']:g} N a tendon); arrows: contact forces "
                 f"on the objects ({biggest:.3g} N drawn 20 mm long)", fontsize=9)
    fig.tight_layout()
    return save(fig, Path(path))


__all__ = ["Hand", "GalleryObject", "OBJECTS", "DESIGNS", "TORQUE", "PULLEY_RADIUS", "OUTPUTS", "PAYLOAD", "HORIZONTAL",
           "gallery_objects", "gallery_scene", "grasp_object", "run_gallery", "object_line", "gallery_markdown",
           "plot_gallery"]
