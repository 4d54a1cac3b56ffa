"""Scenes: a gripper, the objects around it, the contact law and the drive.

Immutable, validated descriptions (the solver that uses them is elsewhere). Every
constructor raises :class:`softrigid.errors.DesignError` naming the field.

:func:`rest_bodies` poses the gripper's solids (palm, soft-joint and phalanx boxes, the one
model of :mod:`softrigid.model.solids`) at the rest shape, and :func:`start_overlaps` /
:func:`check_clear` find objects that start inside one of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..se3.lie import exp as _exp
from ..errors import DesignError
from ..geometry import Box, Plane, Shape, centroid, check_shape, distance, inertia as solid_inertia
from ._checks import (
    MAX_LENGTH, MAX_MASS, MAX_ORIENTATION, matrix, name as _name, non_negative, positive, text, vector, whole,
)
from .assembly import Gripper, rotation_from_rpy
from .parts import RevoluteJoint, SoftJoint
from .solids import joint_pieces, joint_section_size, link_box_pose, piece_box

RESERVED_NAMES = ("palm",)
CONTACT_MODELS = ("rigid", "compliant")
CONTROLS = ("tension", "torque", "position")
MAX_FRICTION = 10.0
MAX_STEPS = 100_000
OVERLAP_TOLERANCE = 1e-9
"""Overlap (m) below which an object merely touches a body at the start."""


def _within_motor(build):
    try:
        return build()
    except DesignError as err:
        raise err.within("motor") from None


def _pose(position, rotation) -> np.ndarray:
    g = np.eye(4)
    g[:3, :3] = rotation
    g[:3, 3] = position
    return g


@dataclass(frozen=True)
class SceneObject:
    """A rigid object in the scene.

    Attributes:
        name: unique in the scene, not a finger's name, not ``"palm"``.
        shape: a :mod:`softrigid.geometry` shape in the object's frame.
        position: of the object frame in the palm frame (m).
        rpy: its orientation, ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (rad); see :attr:`rotation`.
        fixed: held in place (``True``) or free.
        mass: kg; required (> 0) for a free object, default 0 for a fixed one.
        center_of_mass: object frame (m); default the shape's centroid.
        inertia: 3x3 about the centre of mass, object axes (kg m^2); default the uniform solid
            of the shape and mass (about its centroid).
    """

    name: str
    shape: Shape
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fixed: bool = True
    mass: Optional[float] = None
    center_of_mass: Optional[tuple[float, float, float]] = None
    inertia: Optional[tuple[tuple[float, float, float], ...]] = None

    def __post_init__(self) -> None:
        _name("name", self.name, "an object name")
        check_shape(self.shape, "shape")
        object.__setattr__(self, "position", vector("position", self.position, 3, MAX_LENGTH, " m"))
        object.__setattr__(self, "rpy", vector("rpy", self.rpy, 3, MAX_ORIENTATION, " rad"))
        if not isinstance(self.fixed, (bool, np.bool_)):
            raise DesignError("fixed", f"must be true or false, got {self.fixed!r}")
        object.__setattr__(self, "fixed", bool(self.fixed))
        plane = isinstance(self.shape, Plane)
        if plane and not self.fixed:
            raise DesignError("fixed", "a plane (a half-space) cannot be free: it has no finite mass")
        if self.fixed:
            mass = 0.0 if self.mass is None else non_negative("mass", self.mass, " kg", MAX_MASS)
        elif self.mass is None:
            raise DesignError("mass", "is required for a free object (fixed = false): its mass in kg, > 0")
        else:
            mass = positive("mass", self.mass, " kg", upper=MAX_MASS)
        object.__setattr__(self, "mass", mass)
        if self.center_of_mass is None:
            com = (0.0, 0.0, 0.0) if plane else tuple(float(x) for x in centroid(self.shape))
        else:
            com = vector("center_of_mass", self.center_of_mass, 3, MAX_LENGTH, " m")
        object.__setattr__(self, "center_of_mass", com)
        if self.inertia is None:
            i = np.zeros((3, 3)) if plane else solid_inertia(self.shape, mass)
        else:
            i = matrix("inertia", self.inertia, (3, 3))
            scale = max(float(np.abs(i).max()), 1e-300)
            if not np.allclose(i, i.T, rtol=0.0, atol=1e-9 * scale):
                raise DesignError("inertia", "must be symmetric")
            i = 0.5 * (i + i.T)
            eig = np.linalg.eigvalsh(i)
            if eig.min() < -1e-12 * scale:
                raise DesignError("inertia", f"must be positive semi-definite (principal moments {eig.tolist()} kg m^2)")
            if not self.fixed and eig.min() <= 0.0:
                raise DesignError("inertia", "must be positive definite for a free object")
            if eig[2] > eig[0] + eig[1] + 1e-9 * scale:
                raise DesignError("inertia", f"principal moments {eig.tolist()} kg m^2 break the triangle inequality "
                                             "(I3 <= I1 + I2): no body has them")
        object.__setattr__(self, "inertia", tuple(tuple(float(x) for x in row) for row in i))

    @property
    def rotation(self) -> np.ndarray:
        """3x3 rotation of the object frame in the palm frame."""
        return rotation_from_rpy(self.rpy)

    @property
    def pose(self) -> np.ndarray:
        """4x4 pose of the object frame in the palm frame."""
        return _pose(self.position, self.rotation)

    @property
    def inertia_matrix(self) -> np.ndarray:
        return np.array(self.inertia)


@dataclass(frozen=True)
class ContactSettings:
    """The contact law between every pair of bodies.

    Attributes:
        friction: Coulomb coefficient, >= 0.
        model: ``"rigid"`` (exact complementarity: no penetration) or ``"compliant"``
            (a normal spring of ``stiffness``).
        stiffness: N/m, the compliant model only.
    """

    friction: float
    model: str = "rigid"
    stiffness: Optional[float] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "friction", non_negative("friction", self.friction, "", MAX_FRICTION))
        if not isinstance(self.model, str) or self.model not in CONTACT_MODELS:
            raise DesignError("model", f"unknown contact model {self.model!r}; use one of {', '.join(CONTACT_MODELS)}")
        if self.model == "compliant":
            if self.stiffness is None:
                raise DesignError("stiffness", "is required for the compliant model (N/m, > 0)")
            object.__setattr__(self, "stiffness", positive("stiffness", self.stiffness, " N/m", upper=1e12))
        elif self.stiffness is not None:
            raise DesignError("stiffness", "is used by the compliant model only (model = \"compliant\")")


@dataclass(frozen=True)
class Motor:
    """The drive of the tendons and the loading path of a closing.

    Attributes:
        control: ``"tension"`` (the tendon tension is commanded, up to ``tension_max``),
            ``"torque"`` (the motor torque is commanded, up to ``torque_max``: the tension of
            each tendon follows from the drive, see :meth:`tension_for`) or ``"position"``
            (the tendon travel is commanded, up to ``travel_max``).
        tension_max: N, the largest tendon tension. Given with tension control; derived with
            torque control (``torque_max / (outputs * pulley_radius)``).
        travel_max: m of tendon pulled in, position control.
        steps: load steps from rest to the maximum (quasi-static: friction depends on the path).
        pulley_radius: m, the motor pulley's. Required with torque control; otherwise
            optional, documenting the drive.
        stall_torque: N m, optional; with ``pulley_radius``, the largest torque (and so
            tension) the drive gives: ``tension_max`` may not exceed the stall tension, nor
            ``torque_max`` the stall torque.
        torque_max: N m, the largest motor torque, torque control only.
        outputs: how many tendons the differential shares the pulley's pull among (>= 1).
            ``None`` until the motor is put in a :class:`Scene`, which sets it to the
            gripper's number of fingers when ``pulley_radius`` is given.

    A pulley of radius ``r`` pulls the differential's input with ``torque / r``; a
    differential with ``n`` equal outputs shares that pull, so each tendon carries
    ``torque / (n r)`` (Dynamixel MX-28T: 2.5 N m stall, r = 10 mm, 2 tendons: 125 N).
    Solvers treat torque control as tension control (:attr:`tension_controlled`) up to
    :attr:`tension_max`.
    """

    control: str
    tension_max: Optional[float] = None
    travel_max: Optional[float] = None
    steps: int = 40
    pulley_radius: Optional[float] = None
    stall_torque: Optional[float] = None
    torque_max: Optional[float] = None
    outputs: Optional[int] = None

    def __post_init__(self) -> None:
        if not isinstance(self.control, str) or self.control not in CONTROLS:
            raise DesignError("control", f"unknown control {self.control!r}; use one of {', '.join(CONTROLS)}")
        own = {"tension": "tension_max", "torque": "torque_max", "position": "travel_max"}[self.control]
        for other in ("tension_max", "torque_max", "travel_max"):
            if other == own or getattr(self, other) is None:
                continue
            if self.control == "torque" and other == "tension_max":
                continue  # derived: checked below
            raise DesignError(other, f"is not used with control = \"{self.control}\" (give {own})")
        if getattr(self, own) is None:
            raise DesignError(own, f"is required with control = \"{self.control}\"")
        if self.outputs is not None:
            object.__setattr__(self, "outputs", whole("outputs", self.outputs, 1, 1000))
        if self.control == "tension":
            object.__setattr__(self, "tension_max", positive("tension_max", self.tension_max, " N", upper=1e6))
        elif self.control == "position":
            object.__setattr__(self, "travel_max", positive("travel_max", self.travel_max, " m", upper=MAX_LENGTH))
        object.__setattr__(self, "steps", whole("steps", self.steps, 1, MAX_STEPS))
        if self.pulley_radius is not None:
            object.__setattr__(self, "pulley_radius", positive("pulley_radius", self.pulley_radius, " m", upper=MAX_LENGTH))
        if self.stall_torque is not None:
            object.__setattr__(self, "stall_torque", positive("stall_torque", self.stall_torque, " N*m", upper=1e6))
        if self.control == "torque":
            self._check_torque()
        stall = self.stall_tension
        if stall is not None and self.control == "tension" and self.tension_max > stall:
            raise DesignError("tension_max", f"{self.tension_max:g} N exceeds the drive's stall tension "
                                             f"stall_torque / pulley_radius = {stall:g} N")

    def _check_torque(self) -> None:
        torque = positive("torque_max", self.torque_max, " N*m", upper=1e6)
        object.__setattr__(self, "torque_max", torque)
        if self.pulley_radius is None:
            raise DesignError("pulley_radius", "is required with control = \"torque\" (m: tension = torque / radius)")
        if self.stall_torque is not None and torque > self.stall_torque:
            raise DesignError("torque_max", f"{torque:g} N*m exceeds the drive's stall torque {self.stall_torque:g} N*m")
        if self.outputs is None:
            if self.tension_max is not None:
                raise DesignError("tension_max", "is derived with control = \"torque\": "
                                                 "torque_max / (outputs * pulley_radius)")
            return
        derived = self.tension_for(torque)
        if self.tension_max is not None and not math.isclose(float(self.tension_max), derived, rel_tol=1e-12):
            raise DesignError("tension_max", f"is derived with control = \"torque\": torque_max / (outputs * "
                                             f"pulley_radius) = {derived:g} N, got {self.tension_max!r}")
        object.__setattr__(self, "tension_max", derived)

    @property
    def tension_controlled(self) -> bool:
        """Whether the tendon tension is a load (tension or torque control), not a constraint (position)."""
        return self.control in ("tension", "torque")

    @property
    def stall_tension(self) -> Optional[float]:
        """``stall_torque / pulley_radius`` (N), if both are given: the pulley's pull at stall.

        The differential's input; each of ``n`` outputs carries ``stall_tension / n``.
        """
        if self.stall_torque is None or self.pulley_radius is None:
            return None
        return self.stall_torque / self.pulley_radius

    def _drive(self) -> tuple[float, int]:
        if self.pulley_radius is None:
            raise DesignError("pulley_radius", "is needed to convert between motor torque and tendon tension")
        n = self.outputs
        if n is None:
            raise DesignError("outputs", "is not set: put the motor in a Scene (default: the number of fingers) "
                                         "or give outputs")
        return self.pulley_radius, n

    def tension_for(self, torque: float) -> float:
        """The tension (N) of each tendon when the motor gives ``torque`` (N m): ``torque / (outputs * r)``."""
        r, n = self._drive()
        return float(torque) / (n * r)

    def torque_for(self, tension: float) -> float:
        """The motor torque (N m) that holds each tendon at ``tension`` (N): ``tension * outputs * r``."""
        r, n = self._drive()
        return float(tension) * n * r


@dataclass(frozen=True)
class Scene:
    """A gripper, the objects, the contact law and the drive.

    Object names are unique and differ from the fingers' names and ``"palm"``.
    """

    gripper: Gripper
    objects: tuple[SceneObject, ...]
    contact: ContactSettings
    motor: Motor
    name: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.gripper, Gripper):
            raise DesignError("design", f"must be a Gripper, got {type(self.gripper).__name__}")
        objects = tuple(self.objects)
        for i, o in enumerate(objects):
            if not isinstance(o, SceneObject):
                raise DesignError(f"objects[{i}]", f"must be a SceneObject, got {type(o).__name__}")
        object.__setattr__(self, "objects", objects)
        fingers = [f.name for f in self.gripper.fingers]
        names = [o.name for o in objects]
        for i, n in enumerate(names):
            if names.index(n) != i:
                raise DesignError(f"objects[{i}].name", f"{n!r} is used by another object")
            if n in fingers:
                raise DesignError(f"objects[{i}].name", f"{n!r} is the name of a finger")
            if n in RESERVED_NAMES:
                raise DesignError(f"objects[{i}].name", f"{n!r} is reserved for the gripper's palm")
        if not isinstance(self.contact, ContactSettings):
            raise DesignError("contact", f"must be ContactSettings, got {type(self.contact).__name__}")
        if not isinstance(self.motor, Motor):
            raise DesignError("motor", f"must be a Motor, got {type(self.motor).__name__}")
        if self.motor.pulley_radius is not None and self.motor.outputs is None:  # one output per finger
            object.__setattr__(self, "motor", _within_motor(lambda: replace(self.motor, outputs=len(fingers))))
        text("name", self.name)
        text("description", self.description)

    def object(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise DesignError("object", f"no object named {name!r}; objects: {', '.join(o.name for o in self.objects) or 'none'}")


# ----------------------------------------------------------------------------- rest shape


@dataclass(frozen=True)
class Body:
    """A solid of the gripper at its rest shape, in the palm frame.

    ``kind`` is ``"palm"``, ``"joint"`` or ``"link"``; ``finger`` and ``module`` say whose
    (``None`` for the palm); ``label`` names it for people (``finger "left" link 0``).
    """

    label: str
    kind: str
    finger: Optional[str]
    module: Optional[int]
    shape: Shape
    pose: np.ndarray


def rest_bodies(gripper: Gripper) -> tuple[Body, ...]:
    """The palm and every finger's soft-joint and phalanx solids at the rest shape, palm frame.

    The one model of a finger's solids (:mod:`softrigid.model.solids`), the bodies contact
    sees (``softrigid.contact.body_geometry``) at the rest state: a phalanx is a box
    ``length x height x width`` from its proximal end along local x; a soft joint is cut into
    the pieces its rod is solved in (:func:`~.solids.joint_pieces`), each a box of the
    joint's section size (:func:`~.solids.joint_section_size`) along the piece's chord on its
    mid-section frame, the pieces following the rest arc ``exp(X rest_strain)``. Revolute
    joints turn by their rest angle and have no solid.
    """
    bodies: list[Body] = []
    if gripper.palm is not None:
        bodies.append(Body("palm", "palm", None, None, gripper.palm.shape, gripper.palm.pose))
    for finger in gripper.fingers:
        g = finger.base_pose
        for m, module in enumerate(finger.modules):
            joint = module.joint
            if isinstance(joint, RevoluteJoint):
                g = g @ _exp(np.array([0.0, 0.0, joint.rest_angle, 0.0, 0.0, 0.0]))
            elif isinstance(joint, SoftJoint):
                rest = np.asarray(joint.rest_strain, dtype=float)
                pieces = joint_pieces(joint)
                step = joint.length / pieces
                section = joint_section_size(joint)
                for k in range(pieces):
                    tip = g @ _exp(rest, step)
                    size, pose = piece_box(g, tip, g @ _exp(rest, 0.5 * step), section)
                    bodies.append(Body(f'finger "{finger.name}" joint {m}' + (f" piece {k}" if pieces > 1 else ""),
                                       "joint", finger.name, m, Box(size), pose))
                    g = tip
            link = module.link
            if link is not None:
                bodies.append(Body(f'finger "{finger.name}" link {m}', "link", finger.name, m,
                                   Box((link.length, link.height, link.width)), link_box_pose(g, link.length)))
                g = g.copy()
                g[:3, 3] += g[:3, 0] * link.length
    return tuple(bodies)


def start_overlaps(scene: Scene, tolerance: float = OVERLAP_TOLERANCE) -> list[tuple[int, str, float]]:
    """``(object index, what it overlaps, overlap in m)`` of every object that starts inside a body.

    The bodies are the gripper's at rest (:func:`rest_bodies`) and the objects listed
    before it; an overlap is a signed distance below ``-tolerance``.
    """
    bodies = [(b.label, b.shape, b.pose) for b in rest_bodies(scene.gripper)]
    found = []
    for i, o in enumerate(scene.objects):
        g = o.pose
        for label, shape, pose in bodies:
            if isinstance(shape, Plane) and isinstance(o.shape, Plane):
                continue  # two half-spaces always overlap unless parallel: not a start error
            gap = distance(shape, pose, o.shape, g).gap
            if gap < -tolerance:
                found.append((i, label, -gap))
        bodies.append((f'object "{o.name}"', o.shape, g))
    return found


def check_clear(scene: Scene, tolerance: float = OVERLAP_TOLERANCE) -> Scene:
    """``scene`` if no object starts inside a body; else a DesignError naming both (the deepest overlap)."""
    overlaps = start_overlaps(scene, tolerance)
    if overlaps:
        first = min(i for i, _, _ in overlaps)
        i, label, depth = max((x for x in overlaps if x[0] == first), key=lambda x: x[2])
        raise DesignError(f"objects[{i}]", f'"{scene.objects[i].name}" starts inside {label} '
                                           f"(overlap {depth * 1e3:.3g} mm)")
    return scene


__all__ = ["SceneObject", "ContactSettings", "Motor", "Scene", "Body", "rest_bodies", "start_overlaps",
           "check_clear", "CONTACT_MODELS", "CONTROLS", "RESERVED_NAMES"]
