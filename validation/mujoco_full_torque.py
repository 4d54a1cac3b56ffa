"""MuJoCo on the exported lumped gripper at the full motor torque: contact forces and the largest pull.

    python validation/mujoco_full_torque.py [--scene paper_power_cylinder] [--tension 125] [--steps 100]
                                            [--direction 0 0 1] [--soft] [--speed 0.005]

Issue 22's check: "MuJoCo on the exported lumped gripper at the same full-torque tendon tension
and object: its contact forces and the largest pull it holds beside softrigid's, with the
differences explained". The full motor torque of the built-in scenes is 2.5 N*m through a 10 mm
pulley shared by the differential's two outputs: 125 N per tendon.

Three results per scene, printed side by side (the numbers and their explanation are in
``validation/NOTES.md``, section 4):

1. **softrigid, lumped** (:func:`softrigid.analysis.grasping.close_on` at ``tension_max`` in
   ``steps``, then :func:`~softrigid.analysis.grasping.resist` along ``direction``) on the scene
   whose gripper is lumped (:func:`validation.mujoco_contact.lumped_scene`: each soft joint a
   hinge of rate ``E Iz / L`` at mid-joint);
2. **MuJoCo, lumped**: the same lumped gripper exported by :func:`softrigid.export.mjcf.mjcf_string`
   (:func:`validation.mujoco_contact.scene_mjcf`), the motor ramped to the tension with the
   object held (a weld), then the object let go (it keeps softrigid's free motions: three
   translations and the rotation about the fingers' plane normal) and pulled along the direction
   by a stiff position servo on its slide joint, at a slow constant speed: the largest servo
   force on the way is the largest pull held (a pull test on a testing machine, as ``resist``'s
   default displacement control);
3. **softrigid, soft** (``--soft``): the scene's own gripper (Cosserat soft joints), closed and
   pulled the same way: what the lumping leaves out.

1 and 2 solve the same model and must agree (to MuJoCo's contact softness and softrigid's
incremental friction); 3 differs by the physics the lumped hinge does not have (the joints'
shear, stretch and buckling under the tendon's compression, the tendon's chord across a bent
joint).

Needs ``mujoco``; ``tests/test_checks_full_torque.py`` runs the lumped comparison.
"""

from __future__ import annotations

import argparse
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation

from softrigid.analysis.grasping import close_on, resist
from softrigid.io.scene import load_scene
from softrigid.model.scene import Scene

try:  # imported as the package (the tests), or run as a script (its folder on sys.path)
    from .mujoco_contact import MujocoContactSettings, finger_body_map, lumped_scene, scene_mjcf
except ImportError:  # pragma: no cover - python validation/mujoco_full_torque.py
    from mujoco_contact import MujocoContactSettings, finger_body_map, lumped_scene, scene_mjcf

__all__ = ["FULL_TORQUE_TENSION", "PullSettings", "SideResult", "at_tension", "softrigid_side", "mujoco_side",
           "pull_mjcf", "report", "main"]

FULL_TORQUE_TENSION = 125.0
"""N per tendon: 2.5 N*m (MX-28T stall) / 10 mm pulley / 2 outputs of the differential."""


@dataclass(frozen=True)
class PullSettings:
    """MuJoCo's pull test.

    Attributes:
        speed: m/s of the servo's target (slow against the fingers' damping time, 0.02 s:
            their lag ``speed * 0.02`` is 0.05 um at the default). The force overshoots at the
            breakaway, more the faster the pull: the power grasp's largest raw force is 28.74,
            28.99 and 30.03 N at 2.5, 5 and 10 mm/s, the filtered one (``window``) 28.09, 28.40
            and 28.55 N.
        window: samples (taken every 50 um of the object's travel) of the running median
            whose largest value is the largest pull held: sliding, MuJoCo's friction
            sticks and slips (single samples dip by up to 15 %); the median over 7 samples
            (0.35 mm) drops those dips and the breakaway's overshoot.
        max_displacement: m, the test's end (``resist``'s default, 30 mm).
        stiffness: N/m of the position servo (its compliance shifts the object by F/kp:
            25 um at 50 N, far below the pull's millimetres).
        settle_tolerance: rest (m/s and rad/s) after the closing and after the release.
        settle_steps: bound on each settling.
        drop: the test stops once the force has fallen to this share of its largest value
            (and the object moved 2 mm past the peak).
    """

    speed: float = 0.0025
    max_displacement: float = 0.03
    stiffness: float = 2e5
    settle_tolerance: float = 1e-6
    settle_steps: int = 100_000
    drop: float = 0.5
    window: int = 7


@dataclass(frozen=True, eq=False)
class SideResult:
    """One side's grasp and pull.

    ``normal_force``/``friction_force`` (F,) N per finger on the object at the end of the
    closing (object held); ``bodies`` per finger ``{"link:i": normal force}``; ``tip_positions``
    (F, 3) m; ``q`` (F, n) rad; ``max_force`` N the largest pull held (None if not run);
    ``peak_displacement`` m where; ``failure`` (softrigid's ``resist`` failure, or MuJoCo's
    "force fell"/"end of test"); ``seconds`` the wall time (closing, pull);
    ``settled``/``message``: the closing converged (or came to rest); ``events`` softrigid's
    limit points; ``history`` MuJoCo's pull, ``(displacement m, force N, total normal force N)``
    every 50 um; ``raw_max_force`` N its largest force unfiltered; ``penetration`` m MuJoCo's
    deepest overlap of the object's contacts at the end of the closing (its soft contact)."""

    label: str
    normal_force: np.ndarray
    friction_force: np.ndarray
    bodies: tuple
    tip_positions: np.ndarray
    q: np.ndarray
    max_force: Optional[float]
    peak_displacement: Optional[float]
    failure: str
    seconds: tuple
    settled: bool
    message: str = ""
    events: tuple = ()
    history: tuple = ()
    raw_max_force: Optional[float] = None
    penetration: float = 0.0


def at_tension(scene: Scene, tension: float = FULL_TORQUE_TENSION, steps: int = 100) -> Scene:
    """The scene whose motor closes to ``tension`` N (per tendon) in ``steps``."""
    return replace(scene, motor=replace(scene.motor, control="tension", tension_max=float(tension), steps=int(steps)))


def _object_totals(contacts, names, target: str):
    normal, friction = np.zeros(len(names)), np.zeros(len(names))
    bodies = [dict() for _ in names]
    for c in contacts:
        if not c.finger or c.object != target:
            continue
        f = names.index(c.finger)
        normal[f] += c.normal_force
        friction[f] += c.friction_force
        bodies[f][c.body] = bodies[f].get(c.body, 0.0) + c.normal_force
    return normal, friction, tuple(bodies)


def softrigid_side(scene: Scene, direction=None, label: str = "softrigid", displacement_step: float = 1e-3) -> SideResult:
    """softrigid's closing of ``scene`` (its motor), then ``resist`` along ``direction`` (None: no
    pull) in displacement steps of ``displacement_step`` m to start with (1 mm: the lumped power
    grasp's largest pull is 28.280 N, against 28.246 N at resist's default 0.2 mm, in 4 s
    instead of over a minute)."""
    target = next(o.name for o in scene.objects if not o.fixed)
    t0 = time.perf_counter()
    closing = close_on(scene)
    t1 = time.perf_counter()
    _, grasp = closing
    last = grasp.steps[-1]
    normal, friction, bodies = _object_totals(last.contacts, grasp.finger_names, target)
    max_force = peak = None
    failure = ""
    if direction is not None and grasp.converged:
        held = resist(scene, direction, closing=closing, displacement_step=displacement_step)
        max_force, peak, failure = held.max_force, held.peak_displacement, held.failure
    t2 = time.perf_counter()
    return SideResult(label, normal, friction, bodies, np.array(last.tip_positions),
                      np.array([np.asarray(q) for q in last.q]), max_force, peak, failure, (t1 - t0, t2 - t1),
                      bool(grasp.converged), last.message, tuple(grasp.events))


# ----------------------------------------------------------------------------- MuJoCo
_AXES = ("x", "y", "z")


def pull_mjcf(scene: Scene, direction, settings: MujocoContactSettings, pull: PullSettings,
              max_tension: float) -> str:
    """:func:`scene_mjcf` with the scene's free object a body of its own: slide joints along the
    palm axes (``<name>_x``, ``_y``, ``_z``) and a hinge about palm z (``<name>_rz``, the
    fingers' plane normal: softrigid's free motions of a released solid), its mass on its
    geom (MuJoCo's uniform-solid inertia), a weld to the world that holds it while the
    fingers close, and a position servo (``pull``) on the slide joint along ``direction``
    (a palm axis), off until the pull starts."""
    d = np.asarray(direction, dtype=float)
    axis = int(np.argmax(np.abs(d)))
    if not (np.count_nonzero(d) == 1 and d[axis] > 0):
        raise ValueError("direction must be a positive palm axis, e.g. (0, 0, 1)")
    obj = next(o for o in scene.objects if not o.fixed)
    root = ET.fromstring(scene_mjcf(scene, settings, max_tension=max_tension))
    world = root.find("worldbody")
    geom = next(g for g in world.findall("geom") if g.get("name") == obj.name)
    world.remove(geom)
    pose = obj.pose
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    body = ET.SubElement(world, "body", name=obj.name, pos=" ".join(repr(float(v)) for v in pose[:3, 3]),
                         quat=" ".join(repr(float(v)) for v in (w, x, y, z)))
    rot = pose[:3, :3]
    for i, a in enumerate(_AXES):  # joint axes are in the body frame: the palm's axes seen from it
        ET.SubElement(body, "joint", name=f"{obj.name}_{a}", type="slide",
                      axis=" ".join(repr(float(v)) for v in rot.T[:, i]), damping="0")
    ET.SubElement(body, "joint", name=f"{obj.name}_rz", type="hinge", axis=" ".join(repr(float(v)) for v in rot.T[:, 2]))
    geom.set("pos", "0 0 0")
    geom.set("quat", "1 0 0 0")
    geom.set("mass", repr(float(obj.mass)))
    body.append(geom)
    equality = ET.SubElement(root, "equality")
    ET.SubElement(equality, "weld", name="hold", body1=obj.name, solref=f"{settings.timeconst!r} 1")
    actuators = root.find("actuator")
    kv = 2.0 * np.sqrt(pull.stiffness * float(obj.mass))  # critically damped servo
    ET.SubElement(actuators, "position", name="pull", joint=f"{obj.name}_{_AXES[axis]}", kp=repr(pull.stiffness),
                  kv=repr(float(kv)), ctrllimited="false", forcelimited="false")
    return ET.tostring(root, encoding="unicode")


def _mujoco_totals(mujoco, model, data, obj_body: int, fingers: dict, count: int):
    """Per finger (normal, friction) totals (N) and ``{"link:i": normal}`` of the contacts on the object."""
    normal, friction = np.zeros(count), np.zeros(count)
    bodies = [dict() for _ in range(count)]
    force = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        owners = [int(model.geom_bodyid[g]) for g in c.geom]
        if obj_body not in owners:
            continue
        other = fingers.get(owners[1] if owners[0] == obj_body else owners[0])
        if other is None:
            continue
        mujoco.mj_contactForce(model, data, k, force)  # contact frame: the normal first
        if force[0] <= 0:
            continue
        f, label = other
        normal[f] += force[0]
        friction[f] += float(np.linalg.norm(force[1:3]))
        bodies[f][label] = bodies[f].get(label, 0.0) + float(force[0])
    return normal, friction, tuple(bodies)


def _settle(mujoco, model, data, tolerance: float, bound: int) -> int:
    for k in range(bound):
        mujoco.mj_step(model, data)
        if np.max(np.abs(data.qvel)) < tolerance:
            return k + 1
    return -bound


def mujoco_side(scene: Scene, tension: float, direction=None, settings: MujocoContactSettings = MujocoContactSettings(),
                pull: PullSettings = PullSettings()) -> SideResult:
    """MuJoCo's closing of the lumped ``scene`` at ``tension`` N (ramped over ``settings.ramp_time``,
    the object welded in place), its contact forces at rest, then (``direction``) the release and
    the pull test (see :class:`PullSettings`)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(pull_mjcf(scene, direction if direction is not None else (0, 0, 1),
                                                     settings, pull, max_tension=max(100.0, 2 * tension)))
    data = mujoco.MjData(model)
    names = tuple(f.name for f in scene.gripper.fingers)
    obj = next(o for o in scene.objects if not o.fixed)
    motor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "differential")
    servo = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "pull")
    gains = model.actuator_gainprm[servo].copy(), model.actuator_biasprm[servo].copy()
    model.actuator_gainprm[servo, :] = 0.0  # the servo off until the pull
    model.actuator_biasprm[servo, :] = 0.0
    ramp = max(1, int(round(settings.ramp_time / model.opt.timestep)))
    t0 = time.perf_counter()
    for k in range(ramp):
        data.ctrl[motor] = tension * (k + 1) / ramp
        mujoco.mj_step(model, data)
    rest = _settle(mujoco, model, data, pull.settle_tolerance, pull.settle_steps)
    mujoco.mj_forward(model, data)
    bodies_map = finger_body_map(model, scene)
    obj_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.name)
    normal, friction, bodies = _mujoco_totals(mujoco, model, data, obj_body, bodies_map, len(names))
    deepest = max([-float(data.contact[k].dist) for k in range(data.ncon)
                   if obj_body in (int(model.geom_bodyid[g]) for g in data.contact[k].geom)] + [0.0])
    tips = np.array([data.site(f"{n}_tip").xpos.copy() for n in names])
    q = [[data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{n}_hinge{i}")]]
          for i in range(len(finger.modules))] for n, finger in zip(names, scene.gripper.fingers)]
    t1 = time.perf_counter()
    max_force = peak = raw = None
    failure = ""
    history = []
    if direction is not None:
        data.eq_active[0] = 0  # let go
        released = _settle(mujoco, model, data, pull.settle_tolerance, pull.settle_steps)
        axis = int(np.argmax(np.abs(np.asarray(direction, dtype=float))))
        jnt = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{obj.name}_{_AXES[axis]}")
        adr = model.jnt_qposadr[jnt]
        start = float(data.qpos[adr])
        model.actuator_gainprm[servo], model.actuator_biasprm[servo] = gains
        dx = pull.speed * model.opt.timestep
        best, best_at, failure = -np.inf, 0.0, "end of test"
        target = start
        while target - start < pull.max_displacement:
            target += dx
            data.ctrl[servo] = target
            mujoco.mj_step(model, data)
            f_pull = float(data.actuator_force[servo])
            moved = float(data.qpos[adr]) - start
            if len(history) == 0 or moved - history[-1][0] > 5e-5:
                history.append((moved, f_pull, _mujoco_totals(mujoco, model, data, obj_body, bodies_map, len(names))[0].sum()))
            if f_pull > best:
                best, best_at = f_pull, moved
            elif f_pull < pull.drop * best and moved > best_at + 2e-3:
                failure = "force fell"
                break
        forces = np.array([h[1] for h in history])
        half = pull.window // 2
        median = np.array([np.median(forces[max(0, i - half):i + half + 1]) for i in range(len(forces))])
        k = int(np.argmax(median))
        max_force, peak, raw = float(median[k]), float(history[k][0]), best
        failure += f" (released in {released} steps; raw largest {best:.4g} N at {1e3 * best_at:.3g} mm)"
    t2 = time.perf_counter()
    return SideResult("MuJoCo", normal, friction, bodies, tips, np.array(q), max_force, peak, failure,
                      (t1 - t0, t2 - t1), rest > 0, "" if rest > 0 else f"not at rest after {-rest} steps",
                      history=tuple(history), raw_max_force=raw, penetration=deepest)


# ----------------------------------------------------------------------------- report
def report(scene_name: str, tension: float, direction, sides) -> str:
    lines = [f"scene {scene_name} at {tension:g} N per tendon, pull along {tuple(float(v) for v in direction)}"]
    lines.append(f"  {'side':18s} {'N per finger (N)':>22s} {'Ft per finger (N)':>22s} {'bodies touching':>40s} "
                 f"{'max pull (N)':>12s} {'at (mm)':>8s}  times (s)  note")
    for s in sides:
        lines.append(f"  {s.label:18s} {', '.join(f'{v:9.4f}' for v in s.normal_force):>22s} "
                     f"{', '.join(f'{v:9.4f}' for v in s.friction_force):>22s} "
                     f"{str([sorted(b) for b in s.bodies]):>40s} "
                     f"{(f'{s.max_force:12.4f}' if s.max_force is not None else '-'):>12s} "
                     f"{(f'{1e3 * s.peak_displacement:8.3f}' if s.peak_displacement is not None else '-'):>8s}  "
                     f"{s.seconds[0]:.1f}, {s.seconds[1]:.1f}  {s.failure}"
                     f"{'' if s.settled else ' CLOSING FAILED: ' + s.message}"
                     f"{'; ' + str(len(s.events)) + ' limit point(s): ' + '; '.join(f'{e.tension:.4g} N, {e.cause}' for e in s.events) if s.events else ''}")
    ref = sides[0]
    for s in sides[1:]:
        if ref.settled and s.settled:
            rel = (s.normal_force - ref.normal_force) / ref.normal_force
            pull_rel = (s.max_force / ref.max_force - 1) if (s.max_force is not None and ref.max_force) else None
            lines.append(f"  {s.label} vs {ref.label}: dN/N {', '.join(f'{v:+.2e}' for v in rel)}; "
                         f"|d tip| max {1e6 * np.max(np.linalg.norm(s.tip_positions - ref.tip_positions, axis=1)):.1f} um"
                         f"{'' if pull_rel is None else f'; d(max pull)/max pull {pull_rel:+.2e}'}")
    lines += _explanations(sides)
    return "\n".join(lines)


def _explanations(sides) -> list[str]:
    """Why the sides differ (validation/NOTES.md section 4 has the numbers behind each)."""
    by = {s.label: s for s in sides}
    ours, theirs, soft = by.get("softrigid lumped"), by.get("MuJoCo"), by.get("softrigid soft")
    out = ["  why they differ:"]
    if theirs is not None:
        out.append(f"    MuJoCo's contact is soft: the object's deepest overlap is {1e6 * theirs.penetration:.1f} um "
                   "((1 - d) tc^2 A f at rest), which the fingertips' difference shows; softrigid's is rigid (nm)")
        if theirs.raw_max_force is not None:
            out.append(f"    MuJoCo's pull is a slow dynamic test: its breakaway overshoots (raw largest "
                       f"{theirs.raw_max_force:.4g} N) and sliding it sticks and slips; its largest running median "
                       "(7 samples, 0.35 mm) is compared")
    if ours is not None:
        out.append("    softrigid's Coulomb friction is incremental, first order in its load steps (1e-3 of the normal "
                   "force at 40 steps on the power grasp); its largest pull is resolved to its displacement step")
    if soft is not None and ours is not None and soft.settled and ours.settled:
        tips = 1e3 * np.max(np.linalg.norm(soft.tip_positions - ours.tip_positions, axis=1))
        out.append(f"    the soft gripper against its lumping: normal force {soft.normal_force.sum() / ours.normal_force.sum() - 1:+.1%}"
                   + (f", largest pull {soft.max_force / ours.max_force - 1:+.1%}" if soft.max_force and ours.max_force else "")
                   + f", fingertips {tips:.1f} mm apart: under the tendon the soft joints shorten (axial compression) and "
                   "the proximal ones bend outward, which a hinge of fixed length does not; the soft joints also bend "
                   "sideways and twist with the object")
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", action="append", help="scene name or file (default: paper_power_cylinder)")
    parser.add_argument("--tension", type=float, default=FULL_TORQUE_TENSION)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--direction", type=float, nargs=3, default=(0.0, 0.0, 1.0))
    parser.add_argument("--speed", type=float, default=PullSettings.speed)
    parser.add_argument("--soft", action="store_true", help="also softrigid on the scene's soft gripper")
    args = parser.parse_args(argv)
    for name in args.scene or ["paper_power_cylinder"]:
        base = at_tension(load_scene(name), args.tension, args.steps)
        lumped = lumped_scene(base, "mid")
        sides = [softrigid_side(lumped, args.direction, "softrigid lumped"),
                 mujoco_side(lumped, args.tension, args.direction, pull=PullSettings(speed=args.speed))]
        if args.soft:
            sides.append(softrigid_side(base, args.direction, "softrigid soft"))
        print(report(name, args.tension, args.direction, sides))
        print()


if __name__ == "__main__":
    main()
