"""Contact forces of a grasp in MuJoCo against softrigid, on the same lumped gripper.

    python validation/mujoco_contact.py [--scene paper_power_cylinder] [--hinge mid] [--friction MU]
                                        [--timeconst 0.002] [--impedance 0.99] [--timestep 1e-4]
                                        [--ramp 0.5] [--refine]

The model both sides solve: the scene's gripper lumped by
:func:`softrigid.export.lumped.lumped_gripper` (every soft joint a hinge of spring rate
``E Iz / L``, the tendon at its constant moment arm, one motor through the differential), the
scene's objects held in place, its palm, its friction. softrigid closes it with
:func:`softrigid.analysis.grasping.close_on` on a :class:`~softrigid.model.scene.Scene` holding
the lumped gripper; MuJoCo gets the MJCF of that gripper from
:func:`softrigid.export.mjcf.mjcf_string` (``lumped=False``: the gripper is lumped already; its
hinges, masses, tendons and motor are those ``export_mjcf(gripper, hinge=...)`` writes, and its
geoms are the lumped links' boxes, the very solids softrigid's contact solver uses, where the
default export draws the printed joint blocks and phalanges) with the objects and the palm added
as fixed geoms. The motor (``ctrl`` = the tendon tension in N: ``gear = -1`` on the
differential's summed tendon) ramps to the tension of softrigid's last step, then holds, and the
damped dynamics are stepped to rest. Reported per finger: the total normal force on the object
(``mj_contactForce`` summed over the finger's bodies; softrigid's ``ContactRecord.normal_force``),
the total friction force, the fingertip position.

Choices (each with the numbers behind it):

* **Hinge at mid-joint** (``hinge="mid"``, the default here; ``export_mjcf`` takes it too). With
  the hinge at the joint's base (``export_mjcf``'s default) the lumped link 0 is a rigid box
  pivoting about the centre of its bottom face, which lies on the palm: as it turns, a corner
  sinks into the palm by ``h/2 sin(q0)`` (the soft joint it replaces is attached there and does
  not). softrigid then finds no equilibrium from the first load step (0.3 N) and MuJoCo pushes
  back on the corner: a lumping artefact, not a grasp. At mid-joint the lumped link starts
  ``L0/2`` = 5 mm above the palm and the palm stays clear.
* **MuJoCo's soft contact.** A contact is a constraint whose force at rest, with a constant
  impedance ``d`` (``solimp = (d, d, ...)``) and ``solref = (tc, 1)``, leaves the penetration
  ``r = (1 - d) tc^2 A f`` (``A`` the contact's inverse effective mass, MuJoCo's ``efc_diagA``;
  the output checks it against ``contact.dist``). The defaults, ``d = 0.99``, ``tc = 2 ms``,
  give about 1 um at 0.5 N (``A`` ~ 45 /kg in the power grasp): a contact stiffness near
  5e5 N/m, against ~1e2 N/m for the finger seen at the contact, so the normal force is off by
  about ``k_finger r / f`` ~ 1e-4 (measured without friction: -1.2e-4 power, -1e-5 pinch).
  softrigid's own compliance is 1e-9 m/N (0.5 nm at 0.5 N).
* **Friction.** ``condim = 3``, elliptic cone (a Coulomb circle, as softrigid's), friction
  ``(mu, 0, 0)`` on every geom, and the no-slip pass (``noslip_iterations``): without it MuJoCo's
  soft friction creeps under a steady tangential load and the fingers slide, over seconds, to the
  frictionless equilibrium. A frictional equilibrium is not unique (any state whose friction
  stays in the cone): both sides follow the closing, softrigid in quasi-static steps (incremental
  Coulomb friction: in both scenes the fingers slide along the object up to the last step,
  friction on the cone's edge), MuJoCo along a ramp of the motor. The time step must resolve the
  contact: at ``timestep = tc / 20`` (default) MuJoCo ends on the cone's edge in both scenes
  for ramps of 0.5, 1 and 2 s; at ``tc / 10`` the pinch grasp's fingertips chatter on the cube
  (stick-slip, contacts opening and closing) for some ramps and come to rest with 0.26-0.36 of
  their normal force as friction instead of 0.5; at ``tc / 4``, or with ``d = 0.999``, most runs
  do. Between the frictionless and the slipping state the normal force changes by 2.6% (power)
  and 7% (pinch).
* **softrigid's closing steps.** With friction, softrigid's result depends on its load steps
  (incremental friction, tangent planes fixed over a step): the power grasp's normal force is
  1.03441, 1.03559, 1.03618, 1.03647 N at 20, 40, 80, 160 steps, first order (the change halves
  with each doubling; extrapolated 1.03676 N), and MuJoCo's 1.03664 N sits at that limit within
  its softness. At the scene's 40 steps the difference is +1.0e-3; ``--refine`` prints the
  sequence. The pinch grasp (flat faces, the normal does not turn) agrees to 4e-6 at 40 steps.

Needs ``mujoco``; ``tests/test_mujoco_contact.py`` runs it. The timings of both sides are in
``benchmarks/bench_grasp.py``.
"""

from __future__ import annotations

import argparse
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
from scipy.spatial.transform import Rotation

from softrigid.analysis.grasping import close_on
from softrigid.errors import DesignError
from softrigid.export.lumped import lumped_gripper
from softrigid.export.mjcf import mjcf_string
from softrigid.geometry import Box, Capsule, Cylinder, Plane, Sphere
from softrigid.io.scene import load_scene
from softrigid.model import RevoluteJoint
from softrigid.model.scene import Scene

__all__ = ["MujocoContactSettings", "GraspForces", "Comparison", "lumped_scene", "scene_mjcf", "finger_body_map",
           "mujoco_grasp", "softrigid_grasp", "compare", "refinement", "report", "main"]


@dataclass(frozen=True)
class MujocoContactSettings:
    """MuJoCo's contact and the settling protocol.

    Attributes:
        timeconst: ``solref[0]`` (s), the contact's time constant, with damping ratio
            ``dampratio`` (``solref[1]``).
        impedance: ``d`` of ``solimp = (d, d, width, 0.5, 2)``: constant, so that the contact
            is a linear spring-damper at rest (penetration ``(1 - d) timeconst^2 A f``).
        timestep: s; the MJCF's ``timestep`` (``timeconst / 20``: see the module docstring).
        ramp_time: s over which the motor goes linearly from 0 to the tension.
        damping_time: joint damping over stiffness (s), as in :func:`mjcf_string`.
        velocity_tolerance: rest is ``max |qvel| <`` this (rad/s), after the ramp.
        max_steps: bound on ``mj_step`` calls (ramp included).
        noslip_iterations: MuJoCo's no-slip post-solve (0 lets friction creep).
        cone: ``"elliptic"`` (Coulomb's circle) or ``"pyramidal"``.
    """

    timeconst: float = 0.002
    dampratio: float = 1.0
    impedance: float = 0.99
    width: float = 0.001
    timestep: float = 1e-4
    ramp_time: float = 0.5
    damping_time: float = 0.02
    velocity_tolerance: float = 1e-8
    max_steps: int = 200_000
    noslip_iterations: int = 100
    cone: str = "elliptic"


@dataclass(frozen=True, eq=False)
class GraspForces:
    """One side's grasp at rest: per finger (scene order) totals on the objects.

    Attributes:
        fingers: finger names.
        normal_force: (F,) N, the sum of the finger's contact normal forces.
        friction_force: (F,) N, the sum of the magnitudes of its contact friction forces.
        tip_positions: (F, 3) m, palm frame.
        q: (F, n) hinge angles (rad).
        bodies: per finger, ``{"link:i": normal force}`` of the bodies that touch.
        contacts: number of contact points with a force.
        penetration: m, the deepest finger-object overlap.
        predicted_penetration: m, MuJoCo only: ``(1 - d) tc^2 A f`` at that contact (MuJoCo's
            soft constraint at rest, exact when the friction is inside the cone or absent).
        tension: N, the motor's.
        steps: closing steps (softrigid) or ``mj_step`` calls (MuJoCo).
        seconds: wall-clock time of the solve.
        settled: softrigid converged / MuJoCo came to rest within its step bound.
        message: why softrigid's closing stopped ("" if it converged).
    """

    fingers: tuple
    normal_force: np.ndarray
    friction_force: np.ndarray
    tip_positions: np.ndarray
    q: np.ndarray
    bodies: tuple
    contacts: int
    penetration: float
    predicted_penetration: float
    tension: float
    steps: int
    seconds: float
    settled: bool
    message: str = ""


@dataclass(frozen=True, eq=False)
class Comparison:
    """MuJoCo and softrigid on the same lumped scene."""

    scene: Scene
    friction: float
    settings: MujocoContactSettings
    softrigid: GraspForces
    mujoco: GraspForces

    @property
    def normal_relative(self) -> np.ndarray:
        """(F,) ``(N_mujoco - N_softrigid) / N_softrigid`` per finger."""
        return (self.mujoco.normal_force - self.softrigid.normal_force) / self.softrigid.normal_force

    @property
    def friction_relative(self) -> np.ndarray:
        """(F,) the same for the friction force (relative to ``mu N`` if softrigid's is zero)."""
        ref = np.where(self.softrigid.friction_force > 0, self.softrigid.friction_force,
                       np.maximum(self.friction * self.softrigid.normal_force, 1e-300))
        return (self.mujoco.friction_force - self.softrigid.friction_force) / ref

    @property
    def tip_distance(self) -> np.ndarray:
        """(F,) m, fingertip distance between the two."""
        return np.linalg.norm(self.mujoco.tip_positions - self.softrigid.tip_positions, axis=1)


# ----------------------------------------------------------------------------- the model
def lumped_scene(scene: Scene, hinge: str = "mid", friction: Optional[float] = None) -> Scene:
    """The scene with its gripper lumped (:func:`lumped_gripper`), optionally another friction."""
    out = replace(scene, gripper=lumped_gripper(scene.gripper, hinge))
    if friction is not None:
        out = replace(out, contact=replace(scene.contact, friction=float(friction)))
    return out


def _f(x) -> str:
    return repr(float(x))


def _shape_attributes(shape) -> dict:
    """MJCF ``type`` and ``size`` of a softrigid shape (same local frame conventions)."""
    if isinstance(shape, Sphere):
        return {"type": "sphere", "size": _f(shape.radius)}
    if isinstance(shape, Cylinder):  # axis along local z, full length
        return {"type": "cylinder", "size": f"{_f(shape.radius)} {_f(shape.length / 2)}"}
    if isinstance(shape, Capsule):  # segment along local z
        return {"type": "capsule", "size": f"{_f(shape.radius)} {_f(shape.length / 2)}"}
    if isinstance(shape, Box):
        return {"type": "box", "size": " ".join(_f(s / 2) for s in shape.size)}
    if isinstance(shape, Plane):  # the half-space z <= 0 of its frame: MuJoCo's plane
        return {"type": "plane", "size": "0 0 1"}
    raise DesignError("objects", f"{type(shape).__name__}: no MJCF geom for this shape here")


def scene_mjcf(scene: Scene, settings: MujocoContactSettings = MujocoContactSettings(),
               max_tension: float = 100.0) -> str:
    """The MJCF of a scene whose gripper has revolute joints only (:func:`lumped_scene`).

    :func:`mjcf_string` (``lumped=False``) writes the gripper; then the objects and the palm
    become fixed geoms of the world body (``contype = conaffinity = 1``: they touch the
    fingers, whose geoms are ``contype=2 conaffinity=1``, and not each other), every geom gets
    the scene's friction and the contact settings, and ``<option>`` the time step, cone and
    no-slip pass.
    """
    gripper = scene.gripper
    for f, finger in enumerate(gripper.fingers):
        for i, m in enumerate(finger.modules):
            if not isinstance(m.joint, RevoluteJoint):
                raise DesignError(f"fingers[{f}].modules[{i}].joint", "is not a hinge: lump the scene first "
                                                                     "(lumped_scene)")
    s = settings
    root = ET.fromstring(mjcf_string(gripper, lumped=False, damping_time=s.damping_time, timestep=s.timestep,
                                     max_tension=max_tension))
    option = root.find("option")
    option.set("cone", s.cone)
    option.set("noslip_iterations", str(int(s.noslip_iterations)))
    option.set("tolerance", "1e-12")
    option.set("iterations", "100")
    # several contact points on a flat face (a box's face on a cylinder's side: the line's two
    # ends, as softrigid's line contacts): default in MuJoCo 4, an opt-in flag before
    ET.SubElement(option, "flag", multiccd="enable")
    mu = float(scene.contact.friction)
    contact = {
        "friction": f"{_f(mu)} 0 0",
        "condim": "3" if mu > 0 else "1",
        "solref": f"{_f(s.timeconst)} {_f(s.dampratio)}",
        "solimp": f"{_f(s.impedance)} {_f(s.impedance)} {_f(s.width)} 0.5 2",
    }
    default_geom = root.find("default").find("geom")
    for key, value in contact.items():
        default_geom.set(key, value)
    world = root.find("worldbody")
    solids = [(o.name, o.shape, o.pose) for o in scene.objects]
    if gripper.palm is not None:
        solids.append(("palm", gripper.palm.shape, gripper.palm.pose))
    for name, shape, pose in solids:
        x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
        ET.SubElement(world, "geom", name=name, pos=" ".join(_f(v) for v in pose[:3, 3]),
                      quat=" ".join(_f(v) for v in (w, x, y, z)), contype="1", conaffinity="1",
                      rgba="0.3 0.7 0.3 0.6", group="0", **_shape_attributes(shape), **contact)
    return ET.tostring(root, encoding="unicode")


# ----------------------------------------------------------------------------- the two sides
def finger_body_map(model, scene: Scene) -> dict:
    """MuJoCo body id -> (finger index, softrigid body label ``link:i``)."""
    import mujoco

    out = {}
    for f, finger in enumerate(scene.gripper.fingers):
        for i in range(len(finger.modules)):
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{finger.name}_link{i}")
            if bid >= 0:
                out[bid] = (f, f"link:{i}")
    return out


def mujoco_grasp(scene: Scene, tension, settings: MujocoContactSettings = MujocoContactSettings()) -> GraspForces:
    """MuJoCo's rest state of the lumped scene under the motor tension (N; one value with the
    differential, else one per finger): ramp, hold, step to rest, read the contact forces."""
    import mujoco

    s = settings
    tensions = np.atleast_1d(np.asarray(tension, dtype=float))
    model = mujoco.MjModel.from_xml_string(scene_mjcf(scene, s, max_tension=max(100.0, 2 * float(tensions.max()))))
    data = mujoco.MjData(model)
    names = tuple(f.name for f in scene.gripper.fingers)
    diff = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "differential")
    if diff >= 0:  # gear = -1 on the summed tendon: ctrl is the tension (N) in every tendon
        actuators, targets = [diff], [float(tensions.max())]
    else:
        actuators = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_motor") for n in names]
        targets = list(np.broadcast_to(tensions, (len(names),)))
    ramp = max(1, int(round(s.ramp_time / model.opt.timestep)))
    steps, settled = 0, False
    t0 = time.perf_counter()
    while steps < s.max_steps:
        share = min(1.0, (steps + 1) / ramp)
        for a, t in zip(actuators, targets):
            data.ctrl[a] = share * t
        mujoco.mj_step(model, data)
        steps += 1
        if steps > ramp and np.max(np.abs(data.qvel)) < s.velocity_tolerance:
            settled = True
            break
    seconds = time.perf_counter() - t0
    mujoco.mj_forward(model, data)
    bodies = finger_body_map(model, scene)
    normal = np.zeros(len(names))
    friction = np.zeros(len(names))
    per_body = [dict() for _ in names]
    force = np.zeros(6)
    deepest, predicted, count = 0.0, 0.0, 0
    for k in range(data.ncon):
        c = data.contact[k]
        owners = [bodies.get(int(model.geom_bodyid[g])) for g in c.geom]
        touching = [o for o in owners if o is not None]
        if len(touching) != 1:  # not a finger on an object or the palm
            continue
        mujoco.mj_contactForce(model, data, k, force)  # contact frame: normal first
        if force[0] <= 0.0:
            continue
        f, label = touching[0]
        normal[f] += force[0]
        friction[f] += float(np.linalg.norm(force[1:3]))
        per_body[f][label] = per_body[f].get(label, 0.0) + float(force[0])
        count += 1
        if -c.dist > deepest:
            a = c.efc_address
            deepest = -float(c.dist)
            predicted = (1.0 - s.impedance) * s.timeconst ** 2 * float(data.efc_diagA[a]) * float(force[0])
    tips = np.array([data.site(f"{n}_tip").xpos.copy() for n in names])
    q = []
    for n, finger in zip(names, scene.gripper.fingers):
        q.append([data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{n}_hinge{i}")]]
                  for i in range(len(finger.modules))])
    return GraspForces(names, normal, friction, tips, np.array(q), tuple(per_body), count, deepest, predicted,
                       float(tensions.max()), steps, seconds, settled)


def softrigid_grasp(scene: Scene, steps: Optional[int] = None) -> GraspForces:
    """softrigid's closing of the scene (:func:`close_on`, the scene's motor; ``steps`` load
    steps instead of the scene's), its last step."""
    t0 = time.perf_counter()
    _, grasp = close_on(scene, steps=steps)
    seconds = time.perf_counter() - t0
    last = grasp.steps[-1]
    names = grasp.finger_names
    normal = np.zeros(len(names))
    friction = np.zeros(len(names))
    per_body = [dict() for _ in names]
    deepest = 0.0
    for c in last.contacts:
        if not c.finger:
            continue
        f = names.index(c.finger)
        normal[f] += c.normal_force
        friction[f] += c.friction_force
        per_body[f][c.body] = per_body[f].get(c.body, 0.0) + c.normal_force
        deepest = max(deepest, -c.gap)
    return GraspForces(names, normal, friction, np.array(last.tip_positions), np.array([np.asarray(q) for q in last.q]),
                       tuple(per_body), sum(1 for c in last.contacts if c.finger), deepest, float("nan"),
                       float(last.tension), len(grasp.steps), seconds, bool(grasp.converged), last.message)


def compare(scene="paper_power_cylinder", hinge: str = "mid", friction: Optional[float] = None,
            settings: MujocoContactSettings = MujocoContactSettings()) -> Comparison:
    """Close the lumped scene (a Scene, or a scene name or file) in softrigid, then settle MuJoCo
    at softrigid's final tension. Raises RuntimeError if softrigid's closing fails."""
    base = load_scene(scene) if isinstance(scene, str) else scene
    lumped = lumped_scene(base, hinge, friction)
    ours = softrigid_grasp(lumped)
    if not ours.settled:
        raise RuntimeError(f"softrigid's closing of the lumped scene (hinge={hinge!r}) failed at step {ours.steps}: "
                           f"{ours.message}")
    # close_on drives every tendon at the motor's tension (the differential, or each motor of
    # an independent actuation at the same value): MuJoCo's ctrl is that tension in N
    theirs = mujoco_grasp(lumped, ours.tension, settings)
    return Comparison(lumped, float(lumped.contact.friction), settings, ours, theirs)


# ----------------------------------------------------------------------------- report
def report(c: Comparison) -> str:
    s, m = c.softrigid, c.mujoco
    st = c.settings
    lines = [f"scene {c.scene.name or '?'} (lumped, objects held), friction {c.friction:g}, motor {s.tension:g} N",
             f"  MuJoCo: solref ({st.timeconst:g} s, {st.dampratio:g}), solimp d = {st.impedance:g}, "
             f"timestep {st.timestep:g} s, {st.cone} cone, noslip {st.noslip_iterations}, ramp {st.ramp_time:g} s; "
             f"{'at rest' if m.settled else 'NOT at rest'} after {m.steps} steps "
             f"({m.steps * st.timestep:.3f} s simulated, {m.seconds * 1e3:.0f} ms)",
             f"  softrigid: {s.steps} closing steps, {'converged' if s.settled else 'FAILED'} ({s.seconds:.2f} s)",
             f"  {'finger':8s} {'N softrigid':>12s} {'N MuJoCo':>12s} {'dN/N':>9s}   {'Ft softrigid':>12s} "
             f"{'Ft MuJoCo':>12s} {'dFt/Ft':>9s}   {'tip softrigid (mm)':>26s} {'tip MuJoCo (mm)':>26s} {'|d tip|':>9s}"]
    for f, name in enumerate(s.fingers):
        lines.append(f"  {name:8s} {s.normal_force[f]:12.6f} {m.normal_force[f]:12.6f} "
                     f"{c.normal_relative[f]:+9.2e}   "
                     f"{s.friction_force[f]:12.6f} {m.friction_force[f]:12.6f} "
                     f"{(f'{c.friction_relative[f]:+9.2e}' if c.friction > 0 else '-'):>9s}   "
                     f"{_mm(s.tip_positions[f]):>26s} {_mm(m.tip_positions[f]):>26s} "
                     f"{c.tip_distance[f] * 1e6:7.2f} um")
    lines.append(f"  bodies touching: softrigid {[sorted(b) for b in s.bodies]}, "
                 f"MuJoCo {[sorted(b) for b in m.bodies]}")
    lines.append(f"  penetration: softrigid {s.penetration * 1e9:.2f} nm; MuJoCo {m.penetration * 1e6:.3f} um "
                 f"((1-d) tc^2 A f predicts {m.predicted_penetration * 1e6:.3f} um: exact without friction; "
                 "on the cone's edge the elliptic cone couples the normal and friction rows)")
    lines.append(f"  hinge angles max |dq| {np.max(np.abs(m.q - s.q)):.2e} rad")
    return "\n".join(lines)


def _mm(p) -> str:
    return "(" + ", ".join(f"{1e3 * v:7.3f}" for v in p[:2]) + ")"


def refinement(scene: Scene, steps=(20, 40, 80, 160)) -> list[tuple[int, np.ndarray]]:
    """softrigid's per-finger normal force of the closing at several step counts."""
    return [(n, softrigid_grasp(scene, steps=n).normal_force) for n in steps]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", action="append", help="scene name or file (default: both built-ins)")
    parser.add_argument("--hinge", default="mid", choices=("base", "mid"))
    parser.add_argument("--friction", type=float, action="append",
                        help="Coulomb coefficient(s) (default: 0 and the scene's)")
    parser.add_argument("--timeconst", type=float, default=MujocoContactSettings.timeconst)
    parser.add_argument("--impedance", type=float, default=MujocoContactSettings.impedance)
    parser.add_argument("--timestep", type=float, default=None, help="default timeconst / 20")
    parser.add_argument("--ramp", type=float, default=MujocoContactSettings.ramp_time)
    parser.add_argument("--refine", action="store_true",
                        help="also softrigid's normal forces at 20, 40, 80, 160 closing steps (with friction)")
    args = parser.parse_args(argv)
    settings = MujocoContactSettings(timeconst=args.timeconst, impedance=args.impedance,
                                     timestep=args.timestep or args.timeconst / 20, ramp_time=args.ramp)
    for name in args.scene or ["paper_power_cylinder", "paper_pinch_cube"]:
        base = load_scene(name)
        for mu in args.friction or [0.0, None]:
            try:
                c = compare(base, args.hinge, mu, settings)
            except RuntimeError as err:
                print(f"scene {name}, friction {mu if mu is not None else base.contact.friction:g}: {err}\n")
                continue
            print(report(c))
            if args.refine and c.friction > 0:
                rows = refinement(c.scene)
                for n, normal in rows:
                    print(f"  softrigid at {n:4d} steps: N = {', '.join(f'{v:.6f}' for v in normal)} N")
                (_, a), (_, b) = rows[-2:]
                limit = 2 * b - a  # first order in the step: Richardson
                print(f"  extrapolated (2 N_160 - N_80): {', '.join(f'{v:.6f}' for v in limit)} N; MuJoCo - limit: "
                      f"{', '.join(f'{v:+.2e}' for v in (c.mujoco.normal_force - limit) / limit)}")
            print()


if __name__ == "__main__":
    main()
