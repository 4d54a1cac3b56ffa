"""What ``softrigid view`` shows, without a browser: from the page's controls to the bodies'
poses and meshes (:class:`ViewModel`); :mod:`softrigid.app.viewer` puts them on the page.

A *design* closes with contact by default (:attr:`Controls.contact`), as ``softrigid
close`` does: it is the scene of the design and no object (the palm a fixed solid, the
fingers' phalanges and soft-joint pieces bodies of each other and of their own finger;
friction :data:`~softrigid.analysis.closing.DEFAULT_FRICTION`, in
:data:`CONTACT_STEPS` motor steps up to :attr:`ViewModel.tension_max`), followed as a scene
is. With contact off the fingers are solved alone and may pass through each other and the
palm (the readout says so): finger by finger (:func:`softrigid.mechanics.statics.solve`,
warm-started from the last shape) in tension control, every tendon at the motor's tension
(the differential); in travel control by the one position-control solve of free fingers
(:func:`softrigid.mechanics.position.solve_at_travel`: the fingers and the one tension with
the sum of the tendon travels held). A *scene* (and a design with contact) follows the
motor with the contact solver (:class:`softrigid.contact.ContactSolver`, its own travel row
in travel control) from its current state to the new command, in steps no larger than the
scene's own (friction depends on the path); a change of the design (a joint's modulus, the
strain model) closes it again from rest.

Units: SI everywhere (m, N, Pa), palm frame. The meshes are in metres.

Bodies (named ``"<finger>/link<i>"``, ``"<finger>/joint<i>"``, ``"palm"``, object names):

* a phalanx is the printable part (:func:`softrigid.export.meshes.link_mesh`, with its
  tendon channel) in its part frame, posed by its link frame: its vertices in the palm
  frame are ``g_link @ v``;
* a soft joint is its cross-section (rectangle, circle as a polygon, a custom section as
  the square of its area) swept along the solved rod: rings of section corners at the
  cross-sections ``g(X)`` of every element, closed by end caps; new vertices every update,
  faces fixed while the strain model is;
* the tendon is the polyline through its holes (palm guide, the proximal and distal hole of
  every module up to the anchor); palm and objects are their shapes at their poses.

A control that is refused (a :class:`~softrigid.errors.DesignError`, with the same field
and reason as the command line) or a solve that does not converge leaves the last good
shape in place; the frame says which (:attr:`ViewFrame.status`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from ..contact import ContactRecord, ContactSolver
from ..analysis.ellipsoids import Ellipsoid, fingertip_ellipsoids
from ..analysis.gripper import CompiledGripper, tip_loads
from ..design.catalogue import Catalogue
from ..errors import DesignError
from ..geometry import Box, Capsule, ConvexMesh, Cylinder, Plane, Shape, Sphere
from ..mechanics.chain import Chain
from ..mechanics.kinematics import KinematicState, forward
from ..mechanics.kernels import tendon_points as _tendon_points
from ..mechanics.position import rest_length, solve_at_travel
from ..mechanics.statics import SolverOptions, solve, tendon_length
from ..model import Gripper, SoftJoint
from ..model.scene import ContactSettings, Motor, Scene
from ..model.solids import joint_section_size
from ..se3 import lie

Array = NDArray[np.float64]

MOTOR_CONTROLS = ("tension", "travel")
STRAIN_MODELS = ("as designed", "pcs", "polynomial")
ELLIPSOIDS = ("stiffness_linear", "manipulability_linear", "force_linear")
CIRCLE_SIDES = 24
"""Sides of the polygon that draws a circular section."""
RINGS_PER_ELEMENT = 4
"""Cross-sections drawn per rod element (plus the element's base)."""
DEFAULT_TENSION_MAX = 30.0
"""Top of the tension control for a design (N): the demo's closing."""
ELLIPSOID_SIZE = 0.02
"""Drawn length (m) of an ellipsoid's largest finite semi-axis; the others in proportion."""
CONTACT_STEPS = 60
"""Motor steps from zero to :attr:`ViewModel.tension_max` of a design's closing with contact
(the demo's; 0.5 N each at its 30 N)."""
CONTACT_OFF = ("contact off: each finger alone; the fingers may pass through each other, "
               "the palm and their own parts")
"""What the readout says of a design's closing without contact."""
_OPTIONS = SolverOptions(backend="compiled")


# ============================================================================ controls
@dataclass(frozen=True)
class Controls:
    """The page's controls. Checked when applied (:meth:`ViewModel.update`), so that a bad
    value is refused with its field's name instead of never reaching the model.

    Attributes:
        control: ``"tension"`` or ``"travel"`` (the motor's command).
        tension: N, the motor's tension (tension control).
        travel: m, the motor's travel: the sum of the tendon travels (travel control).
        joint_values: per finger, per module, the joint's nominal value (Young's modulus,
            Pa, of a soft joint; spring rate, N*m/rad, of a revolute one); ``()``: the design's.
        tip_force: (3,) N, a dead force at every fingertip, palm frame (designs only).
        strain_model: ``"as designed"``, ``"pcs"`` (``strain_order`` constant-strain pieces
            per soft joint) or ``"polynomial"`` (Legendre strain of degree ``strain_order``).
        strain_order: pieces or degree, as above.
        ellipsoid: ``""`` (none) or one of :data:`ELLIPSOIDS`, at every fingertip.
        contact: a design's closing with contact (the default: the palm, the other fingers
            and the finger's own parts are bodies, as ``softrigid close``); ``False``: every
            finger alone (the contact-free closing, which may pass through them; the only one
            that takes a ``tip_force``). A scene always has contact.
    """

    control: str = "tension"
    tension: float = 0.0
    travel: float = 0.0
    joint_values: tuple[tuple[float, ...], ...] = ()
    tip_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    strain_model: str = "as designed"
    strain_order: int = 2
    ellipsoid: str = ""
    contact: bool = True


def _number(field_name: str, value, unit: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignError(field_name, f"must be a number ({unit}), got {value!r}") from None
    if not math.isfinite(v):
        raise DesignError(field_name, f"must be finite, got {v!r} {unit}")
    return v


def _check_choices(controls: Controls) -> None:
    if controls.control not in MOTOR_CONTROLS:
        raise DesignError("control", f"unknown motor control {controls.control!r}; use tension or travel")
    if controls.ellipsoid and controls.ellipsoid not in ELLIPSOIDS:
        raise DesignError("ellipsoid", f"unknown ellipsoid {controls.ellipsoid!r}; use {', '.join(ELLIPSOIDS)}")


def _travel_command(controls: Controls) -> float:
    """The motor's travel command (m), checked."""
    target = _number("travel", controls.travel, "m")
    if target < 0:
        raise DesignError("travel", f"a tendon can only be pulled in: the travel must be >= 0 m, got {target:g}")
    return target


def edited_gripper(gripper: Gripper, controls: Controls) -> Gripper:
    """The gripper with the controls' joint values and strain model (a design the model checks).

    Raises:
        DesignError: naming ``fingers[f].modules[m].joint.<field>``, ``strain_model`` or
            ``strain_order``.
    """
    if controls.strain_model not in STRAIN_MODELS:
        raise DesignError("strain_model", f"unknown strain model {controls.strain_model!r}; use "
                                          f"{', '.join(STRAIN_MODELS)}")
    order = controls.strain_order
    if controls.strain_model != "as designed" and (isinstance(order, bool) or not isinstance(order, (int, np.integer))):
        raise DesignError("strain_order", f"must be a whole number, got {order!r}")
    values = controls.joint_values
    if values and len(values) != len(gripper.fingers):
        raise DesignError("joint_values", f"needs one row per finger ({len(gripper.fingers)}), got {len(values)}")
    fingers = []
    for f, finger in enumerate(gripper.fingers):
        if values and len(values[f]) != len(finger.modules):
            raise DesignError(f"joint_values[{f}]", f"needs one value per module ({len(finger.modules)}), "
                                                    f"got {len(values[f])}")
        modules = []
        for m, module in enumerate(finger.modules):
            joint = module.joint
            where = f"fingers[{f}].modules[{m}].joint"
            try:
                if values:
                    joint = joint.with_nominal_value(_number(joint.nominal_quantity, values[f][m], joint.nominal_unit))
                if joint.kind == "soft" and controls.strain_model == "pcs":
                    joint = replace(joint, strain_model="pcs", pieces=int(order))
                elif joint.kind == "soft" and controls.strain_model == "polynomial":
                    joint = replace(joint, strain_model="polynomial", order=int(order))
            except DesignError as err:
                raise err.within(where) from None
            modules.append(replace(module, joint=joint))
        fingers.append(replace(finger, modules=tuple(modules)))
    return replace(gripper, fingers=tuple(fingers))


# ============================================================================ meshes
def shape_mesh(shape: Shape, plane_size: float = 0.2) -> tuple[Array, NDArray[np.int64]]:
    """A triangle mesh of a shape in its own frame: ``(vertices (V, 3) m, faces (F, 3))``.

    Spheres, cylinders and capsules are drawn as polygons of :data:`CIRCLE_SIDES` sides (a
    sphere as an icosphere of 3 subdivisions); a plane as a square of ``plane_size`` on its
    surface ``z = 0``.
    """
    import trimesh

    if isinstance(shape, Box):
        m = trimesh.creation.box(extents=shape.size)
    elif isinstance(shape, Sphere):
        m = trimesh.creation.icosphere(subdivisions=3, radius=shape.radius)
    elif isinstance(shape, Cylinder):
        m = trimesh.creation.cylinder(radius=shape.radius, height=shape.length, sections=CIRCLE_SIDES)
    elif isinstance(shape, Capsule):
        m = trimesh.creation.capsule(height=shape.length, radius=shape.radius, count=(CIRCLE_SIDES, CIRCLE_SIDES))
    elif isinstance(shape, ConvexMesh):
        m = trimesh.Trimesh(np.asarray(shape.vertices), process=False).convex_hull
    elif isinstance(shape, Plane):
        h = plane_size / 2
        v = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        return v, np.array([[0, 1, 2], [0, 2, 3]])
    else:  # pragma: no cover - check_shape admits only the shapes above
        raise DesignError("shape", f"cannot draw a {type(shape).__name__}")
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def section_outline(joint: SoftJoint) -> Array:
    """Corners ``(K, 2)`` (local y, z; m) of a soft joint's section, counter-clockwise about +x.

    A circle (the printed solid) as a :data:`CIRCLE_SIDES`-gon inscribed in it; otherwise the
    section of the one model of a finger's solids
    (:func:`softrigid.model.solids.joint_section_size`): a rectangle's four corners, a custom
    section (no outline) as the square of its area.
    """
    s = joint.section
    if s.shape == "circle":
        a = 2.0 * np.pi * np.arange(CIRCLE_SIDES) / CIRCLE_SIDES
        return s.half_height * np.column_stack([np.cos(a), np.sin(a)])
    h, w = (0.5 * x for x in joint_section_size(joint))
    return np.array([[-h, -w], [h, -w], [h, w], [-h, w]])


def _soft_elements(chain: Chain, module: int) -> list[int]:
    return [int(e) for e in chain.joint_elements(module) if not chain.is_revolute[e]]


def sweep_faces(rings: int, sides: int) -> NDArray[np.int64]:
    """Faces (F, 3) of a closed tube of ``rings`` rings of ``sides`` vertices (ring-major),
    outward for an outline counter-clockwise about the tube's direction, with fan end caps."""
    faces = []
    for r in range(rings - 1):
        a, b = r * sides, (r + 1) * sides
        for k in range(sides):
            k1 = (k + 1) % sides
            faces += [[a + k, a + k1, b + k1], [a + k, b + k1, b + k]]
    last = (rings - 1) * sides
    for k in range(1, sides - 1):
        faces.append([0, k + 1, k])  # the base cap faces -x
        faces.append([last, last + k, last + k + 1])
    return np.asarray(faces, dtype=np.int64)


def joint_abscissae(chain: Chain, module: int) -> list[tuple[int, Array]]:
    """``(element, abscissae (G,) m)`` of the cross-sections drawn for a soft joint: the base
    of its first element and :data:`RINGS_PER_ELEMENT` sections along every element."""
    out = []
    for i, e in enumerate(_soft_elements(chain, module)):
        x = np.linspace(0.0, chain.lengths[e], RINGS_PER_ELEMENT + 1)
        out.append((e, x if i == 0 else x[1:]))
    return out


def joint_sweep(chain: Chain, state: KinematicState, module: int) -> Array:
    """Vertices (R * K, 3) in the palm frame (m) of a soft joint's section swept along the
    solved rod: ring ``r`` is :func:`section_outline` placed on the ``r``-th cross-section
    of :func:`joint_abscissae`. Faces: :func:`sweep_faces` ``(R, K)``."""
    outline = section_outline(chain.finger.modules[module].joint)
    local = np.column_stack([np.zeros(len(outline)), outline])  # (K, 3) in the section frame
    rings = []
    for e, x in joint_abscissae(chain, module):
        poses = state.element_bases[e] @ lie.exp(state.twists[e][None, :], x)  # (G, 4, 4), as state.section

        rings.append(np.einsum("gij,kj->gki", poses[:, :3, :3], local) + poses[:, None, :3, 3])
    return np.concatenate(rings).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class BodyMesh:
    """A body drawn on the page: its mesh (m) in its own frame and how it is posed.

    ``kind``: ``"link"``, ``"joint"``, ``"palm"``, ``"object"``. A link, the palm and an
    object keep ``vertices`` and move by a pose; a joint's ``vertices`` are the rest sweep
    (palm frame) and are replaced every update (its ``faces`` stay).
    """

    name: str
    kind: str
    vertices: Array
    faces: NDArray[np.int64]


# ============================================================================ frames
@dataclass(frozen=True, eq=False)
class FingerReadout:
    """One finger's numbers on the page: tension (N), tendon travel (m), fingertip position
    (3,) m palm frame, Newton iterations and ``max |r|`` of its balance (N*m, N)."""

    name: str
    tension: float
    travel: float
    tip_position: Array
    iterations: int
    residual: float


@dataclass(frozen=True, eq=False)
class ViewFrame:
    """A shape to show and what it is.

    Attributes:
        status: ``"ok"``, ``"no equilibrium"`` (the solve did not converge: the shape is the
            last good one) or ``"bad input"`` (a control was refused: idem).
        message: why, for the two last (a DesignError's ``field: reason``).
        controls: the controls this shape belongs to (the last good ones unless ``ok``).
        fingers: the readouts.
        link_poses: body name -> (4, 4) pose of the phalanx's part frame (palm frame).
        joint_vertices: body name -> (V, 3) swept vertices (palm frame, m).
        tendons: finger name -> (P, 3) the tendon's polyline.
        object_poses: object name -> (4, 4).
        contacts: a scene's contacts (forces on the objects).
        ellipsoids: finger name -> the fingertip ellipsoid asked for.
        seconds: the time of the update (solve and meshes).
        motor_travel: m, the sum of the tendon travels.
        contact: whether the shape was solved with contact (a scene's, a design's by
            default); ``False``: the fingers alone (:data:`CONTACT_OFF`).
    """

    status: str
    message: str
    controls: Controls
    fingers: tuple[FingerReadout, ...]
    link_poses: dict[str, Array]
    joint_vertices: dict[str, Array]
    tendons: dict[str, Array]
    object_poses: dict[str, Array] = field(default_factory=dict)
    contacts: tuple[ContactRecord, ...] = ()
    ellipsoids: dict[str, Ellipsoid] = field(default_factory=dict)
    seconds: float = 0.0
    motor_travel: float = 0.0
    contact: bool = True

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def but(self, status: str, message: str, seconds: float) -> "ViewFrame":
        """This shape, reported with another status."""
        return replace(self, status=status, message=message, seconds=seconds)


# ============================================================================ the model
class ViewModel:
    """The state behind the page: a design or a scene, the last good shape, and
    :meth:`update` from controls to a :class:`ViewFrame`.

    Args:
        source: a :class:`~softrigid.model.Gripper` or a :class:`~softrigid.model.scene.Scene`.
        catalogue: the infill calibration for the joints' infill controls and the 3MF.
        options: solver settings for a design (default: the compiled backend).
        contact: a design's closing starts with contact (the default) or without
            (:attr:`Controls.contact` of the first shape; the page's switch changes it). A
            scene always has contact.
    """

    def __init__(self, source: Union[Gripper, Scene], catalogue: Optional[Catalogue] = None,
                 options: SolverOptions = _OPTIONS, contact: bool = True):
        from ..design import SAMPLE_CATALOGUE

        if isinstance(source, Scene) and not contact:
            raise DesignError("contact", "a scene's objects are touched through contact: a scene always has contact "
                                         "(contact off is for a design)")
        self.contact = bool(contact)

        self.scene: Optional[Scene] = source if isinstance(source, Scene) else None
        self.gripper: Gripper = source.gripper if isinstance(source, Scene) else source
        self.catalogue = catalogue or SAMPLE_CATALOGUE
        self.options = options
        self._compiled: dict[tuple, CompiledGripper] = {}
        self._q: dict[tuple, list[Array]] = {}
        self._solver: Optional[ContactSolver] = None
        self._solver_key: Optional[tuple] = None
        self._command = (self.motor_control, 0.0)
        self._rest_lengths: dict[int, float] = {}
        self._step = None  # a scene's last converged step
        self._design_scene: Optional[Scene] = None
        self._unreached: Optional[tuple] = None  # (key, control, command, reached, why): no equilibrium there
        self.frame: ViewFrame = self._rest_frame()

    # ------------------------------------------------------------------ what the page needs
    @property
    def is_scene(self) -> bool:
        return self.scene is not None

    @property
    def motor_control(self) -> str:
        """The motor's command at start: a scene's own, ``"tension"`` for a design."""
        if self.scene is not None and self.scene.motor.control == "position":
            return "travel"
        return "tension"

    @property
    def tension_max(self) -> float:
        """Top of the tension control (N): a scene's ``tension_max``, else :data:`DEFAULT_TENSION_MAX`."""
        if self.scene is not None and self.scene.motor.tension_max is not None:
            return float(self.scene.motor.tension_max)
        return DEFAULT_TENSION_MAX

    @property
    def travel_max(self) -> float:
        """Top of the travel control (m): a scene's ``travel_max``, else the motor's travel in
        free closing (no tip load) at :attr:`tension_max`, or at the largest of its halvings
        with an equilibrium (0 if none has one)."""
        if self.scene is not None and self.scene.motor.travel_max is not None:
            return float(self.scene.motor.travel_max)
        if not hasattr(self, "_travel_max"):
            model = self._model(Controls())
            self._travel_max = 0.0
            for k in range(8):  # the largest tension of the range with an equilibrium (halving down)
                _, travel, _ = self._solve_tension(model, Controls(), self.tension_max * 0.5 ** k,
                                                   [c.rest_q for c in model.chains])
                if np.isfinite(travel):
                    self._travel_max = float(travel)
                    break
        return self._travel_max

    def design_values(self) -> tuple[tuple[float, ...], ...]:
        """Each joint's nominal value in the design (Pa or N*m/rad), per finger, per module."""
        return tuple(tuple(float(m.joint.nominal_value) for m in f.modules) for f in self.gripper.fingers)

    def bodies(self, controls: Controls = Controls()) -> list[BodyMesh]:
        """Every body to draw, for the strain model of ``controls`` (see :class:`BodyMesh`)."""
        from ..export.meshes import link_mesh

        out = []
        if self.gripper.palm is not None:
            v, f = shape_mesh(self.gripper.palm.shape)
            out.append(BodyMesh("palm", "palm", v, f))
        out += self.joint_bodies(controls)
        for finger in self.gripper.fingers:
            for m, module in enumerate(finger.modules):
                if module.link is not None:
                    hole = finger.tendon.offsets[m] if m <= finger.tendon.anchor_module else None
                    mesh, *_ = link_mesh(module.link, hole, name=f"fingers[{finger.name}].link{m}")
                    out.append(BodyMesh(f"{finger.name}/link{m}", "link", np.asarray(mesh.vertices) / 1000.0,
                                        np.asarray(mesh.faces, dtype=np.int64)))
        for o in (self.scene.objects if self.scene is not None else ()):
            v, f = shape_mesh(o.shape)
            out.append(BodyMesh(o.name, "object", v, f))
        return out

    def joint_bodies(self, controls: Controls = Controls()) -> list[BodyMesh]:
        """The soft joints' sweeps at rest, for the strain model of ``controls`` (its elements)."""
        out = []
        for chain in self._model(controls).chains:
            state = forward(chain, chain.rest_q)
            for m, module in enumerate(chain.finger.modules):
                elements = joint_abscissae(chain, m) if module.joint.kind == "soft" else []
                if elements:
                    rings = sum(len(x) for _, x in elements)
                    sides = len(section_outline(module.joint))
                    out.append(BodyMesh(f"{chain.finger.name}/joint{m}", "joint", joint_sweep(chain, state, m),
                                        sweep_faces(rings, sides)))
        return out

    def reset(self) -> None:
        """Start the next update from rest: a scene's contact solver anew, a design's solves cold."""
        self._solver = self._solver_key = self._step = None
        self._command = (self.motor_control, 0.0)
        self._q = {key: [c.rest_q.copy() for c in model.chains] for key, model in self._compiled.items()}

    def static_poses(self) -> dict[str, Array]:
        """Poses (4, 4) of the palm and, at the start, of the objects."""
        out = {}
        if self.gripper.palm is not None:
            out["palm"] = self.gripper.palm.pose
        for o in (self.scene.objects if self.scene is not None else ()):
            out[o.name] = o.pose
        return out

    # ------------------------------------------------------------------ the update
    def update(self, controls: Controls) -> ViewFrame:
        """The shape for ``controls``; the last good one (with the reason) if they are refused
        or the solve does not converge. Never raises for bad input."""
        start = time.perf_counter()
        try:
            frame = self._scene_frame(controls) if self._with_contact(controls) else self._design_frame(controls)
        except DesignError as err:
            return self.frame.but("bad input", str(err), time.perf_counter() - start)
        if frame.ok:
            self.frame = replace(frame, seconds=time.perf_counter() - start)
            return self.frame
        return self.frame.but(frame.status, frame.message, time.perf_counter() - start)

    def _with_contact(self, controls: Controls) -> bool:
        """Whether ``controls`` close with contact: a scene always, a design unless switched off."""
        if not isinstance(controls.contact, (bool, np.bool_)):
            raise DesignError("contact", f"must be true or false, got {controls.contact!r}")
        return self.scene is not None or bool(controls.contact)

    def contact_scene(self) -> Scene:
        """The scene closed with contact: a scene's own; for a design, the design with no
        object (the palm and the fingers the bodies, as ``softrigid close``), friction
        :data:`~softrigid.analysis.closing.DEFAULT_FRICTION`, :data:`CONTACT_STEPS` motor
        steps up to :attr:`tension_max`."""
        if self.scene is not None:
            return self.scene
        if self._design_scene is None:
            from ..analysis.closing import DEFAULT_FRICTION

            self._design_scene = Scene(self.gripper, (), ContactSettings(DEFAULT_FRICTION),
                                       Motor("tension", self.tension_max, steps=CONTACT_STEPS))
        return self._design_scene

    def edited(self, controls: Optional[Controls] = None) -> Gripper:
        """The design with the (last good, by default) controls' joint values and strain model."""
        return edited_gripper(self.gripper, self.frame.controls if controls is None else controls)

    # ------------------------------------------------------------------ designs
    def _model(self, controls: Controls) -> CompiledGripper:
        key = self._key(controls)
        if key not in self._compiled:
            model = CompiledGripper.from_gripper(edited_gripper(self.gripper, replace(controls, joint_values=())))
            self._compiled[key] = model
            self._q[key] = [c.rest_q.copy() for c in model.chains]
        return self._compiled[key]

    def _key(self, controls: Controls) -> tuple:
        return (controls.strain_model, controls.strain_order if controls.strain_model != "as designed" else None)

    def _values(self, controls: Controls) -> list[Optional[Array]]:
        edited_gripper(self.gripper, controls)  # checks every value, names the field
        if not controls.joint_values:
            return [None] * len(self.gripper.fingers)
        return [np.asarray(v, dtype=float) for v in controls.joint_values]

    def _travel(self, chain: Chain, state: KinematicState) -> float:
        """A finger's tendon travel (m): its tendon's rest length minus the length in ``state``."""
        if id(chain) not in self._rest_lengths:
            self._rest_lengths[id(chain)] = rest_length(chain)
        return self._rest_lengths[id(chain)] - float(tendon_length(chain, state))

    def _tip_loads(self, model: CompiledGripper, controls: Controls) -> list:
        force = tuple(_number(f"tip_force[{i}]", v, "N") for i, v in enumerate(controls.tip_force))
        return [tip_loads(chain, force, None) if any(force) else [] for chain in model.chains]

    def _solve_tension(self, model: CompiledGripper, controls: Controls, tension: float, q0: Sequence[Array]):
        """Every finger at the motor tension: ``(equilibria, motor travel m, message)``."""
        tensions = model.gripper.tensions(tension)
        g = np.asarray(model.gripper.gravity)
        eqs, travel, message = [], 0.0, ""
        for chain, t, q, values, loads in zip(model.chains, tensions, q0, self._values(controls),
                                              self._tip_loads(model, controls)):
            eq = solve(chain, t, g, loads, joint_values=values, q0=q, options=self.options)
            if not bool(eq.converged):  # warm start from far away: from rest instead
                eq = solve(chain, t, g, loads, joint_values=values, options=self.options)
            if not bool(eq.converged):
                message = message or f"finger {chain.finger.name!r}: {eq.message}"
            eqs.append(eq)
            travel += self._travel(chain, eq.state)
        return eqs, (travel if not message else np.nan), message

    def _solve_travel(self, model: CompiledGripper, controls: Controls, q0: Sequence[Array]):
        """The fingers with the motor holding ``controls.travel``: ``(equilibria, tension,
        message)``, by the one position-control solve of free fingers
        (:func:`~softrigid.mechanics.position.solve_at_travel`), warm-started from the last
        shape and tension (from rest where that fails). Where the loads alone pull the tendons
        in further (no tension holds the travel: they go slack) the shape is the one at
        tension 0."""
        target = _travel_command(controls)
        loads, values = self._tip_loads(model, controls), self._values(controls)
        g = model.gripper.gravity
        last = float(self.frame.fingers[0].tension) if self.frame.fingers and self.frame.ok else 0.0
        held = solve_at_travel(model.chains, target, g, loads, values, q0, last, self.options)
        if not held.converged and not held.slack:
            held = solve_at_travel(model.chains, target, g, loads, values, None, 0.0, self.options)
        if held.slack:
            eqs, _, message = self._solve_tension(model, controls, 0.0, q0)
            return eqs, 0.0, message
        if not held.converged:
            return [], np.nan, held.message
        return list(held.equilibria), held.tension, ""

    def _design_frame(self, controls: Controls) -> ViewFrame:
        _check_choices(controls)
        model = self._model(controls)
        key = self._key(controls)
        if controls.control == "tension":
            tension = _number("tension", controls.tension, "N")
            eqs, _, message = self._solve_tension(model, controls, tension, self._q[key])
        else:
            eqs, tension, message = self._solve_travel(model, controls, self._q[key])
        if message:
            return replace(self.frame, status="no equilibrium", message=message)
        self._q[key] = [e.q.copy() for e in eqs]
        tensions = model.gripper.tensions(tension)
        frame = self._shape(model.chains, [e.q for e in eqs], tensions, controls,
                            iterations=[int(e.iterations) for e in eqs], residuals=[float(e.residual) for e in eqs],
                            states=[e.state for e in eqs])
        frame = replace(frame, contact=False)
        if controls.ellipsoid:
            frame = replace(frame, ellipsoids={e.chain.finger.name: getattr(fingertip_ellipsoids(e), controls.ellipsoid)
                                               for e in eqs})
        return frame

    def _shape(self, chains: Sequence[Chain], qs: Sequence[Array], tensions, controls: Controls,
               iterations=None, residuals=None, states: Optional[Sequence[KinematicState]] = None) -> ViewFrame:
        links, joints, tendons, fingers = {}, {}, {}, []
        motor_travel = 0.0
        for f, (chain, q) in enumerate(zip(chains, qs)):
            state = forward(chain, q) if states is None else states[f]
            name = chain.finger.name
            for m, module in enumerate(chain.finger.modules):
                if module.link is not None:
                    links[f"{name}/link{m}"] = state.pose(chain.link_frames[m])
                if module.joint.kind == "soft" and _soft_elements(chain, m):
                    joints[f"{name}/joint{m}"] = joint_sweep(chain, state, m)
            tendons[name] = np.array([p for p, _ in _tendon_points(chain, state)])
            travel = self._travel(chain, state)
            motor_travel += travel
            fingers.append(FingerReadout(name, float(tensions[f]), travel, state.pose(chain.tip_frame)[:3, 3].copy(),
                                         0 if iterations is None else iterations[f],
                                         0.0 if residuals is None else residuals[f]))
        return ViewFrame("ok", "", controls, tuple(fingers), links, joints, tendons, motor_travel=motor_travel)

    def _rest_frame(self) -> ViewFrame:
        model = self._model(Controls())
        frame = self._shape(model.chains, [c.rest_q for c in model.chains], np.zeros(len(model.chains)),
                            replace(Controls(), control=self.motor_control, contact=self.contact))
        return replace(frame, object_poses={o.name: o.pose for o in (self.scene.objects if self.scene else ())},
                       contact=self.contact)

    # ------------------------------------------------------------------ scenes
    def _scene_frame(self, controls: Controls) -> ViewFrame:
        from ..analysis.grasp import step_equilibria
        from ..analysis.grasping import solver_for

        scene = self.contact_scene()
        _check_choices(controls)
        force = [_number(f"tip_force[{i}]", v, "N") for i, v in enumerate(controls.tip_force)]
        if any(force):
            raise DesignError("tip_force", "a scene's fingers are loaded by their contacts: a fingertip load applies "
                                           "when viewing a design" if self.scene is not None else
                              "with contact the fingers are loaded by their contacts: a fingertip load applies "
                              "with contact off")
        if controls.control == "tension":
            target = _number("tension", controls.tension, "N")
            scene.gripper.tensions(target)  # the command line's check and message
            size = self.tension_max / scene.motor.steps
        else:
            target = _travel_command(controls)
            size = self.travel_max / scene.motor.steps
        gripper = edited_gripper(scene.gripper, controls)
        key = (controls.joint_values, self._key(controls))

        def from_rest():
            solver = solver_for(replace(scene, gripper=gripper))
            solver.hold(True)  # the objects are held while the fingers close on them (as `softrigid grasp`)
            return solver

        if self._solver is None or key != self._solver_key:
            solver, start, rebuilt = from_rest(), (controls.control, 0.0), True
        else:
            solver, start, rebuilt = self._solver, self._command, False
        mode, now = start
        if mode != controls.control:  # the motor's other command, at the current state
            now = solver.travel if controls.control == "travel" else float(np.max(solver.finger_tensions))
        beyond = self._unreached is not None and self._unreached[:2] == (key, controls.control) \
            and target >= self._unreached[2] and now >= self._unreached[3]
        if beyond:  # no equilibrium there from rest nor on from here (a failed step costs seconds)
            return replace(self.frame, status="no equilibrium",
                           message=f"{self._unreached[4]}; the shape is the last equilibrium")
        result, good, now = _follow(solver, scene, controls.control, now, target, size)
        if result is not None and not result.converged and not rebuilt:
            # no equilibrium on from the current state (a path of the page's own steps): the
            # closing from rest in the scene's steps, as `softrigid close` / `grasp` do
            fresh = from_rest()
            retried = _follow(fresh, scene, controls.control, 0.0, target, size)
            if retried[0] is None or retried[0].converged:
                solver, (result, good, now), rebuilt = fresh, retried, True
        if result is not None and not result.converged:  # neither from rest nor on from here
            self._unreached = (key, controls.control, target, now, result.message)
        self._solver, self._solver_key, self._command = solver, key, (controls.control, now)
        if result is not None and not result.converged:
            if good is not None:  # the last good shape is the solver's: the last step that converged
                reached = replace(controls, **{controls.control: now})
                self.frame = self._scene_step_frame(scene, solver, good, reached, rebuilt)
                self._step = good
            return replace(self.frame, status="no equilibrium",
                           message=f"{result.message}; the shape is the last equilibrium, "
                                   f"{'tension' if controls.control == 'tension' else 'travel'} "
                                   f"{now if controls.control == 'tension' else 1e3 * now:.4g} "
                                   f"{'N' if controls.control == 'tension' else 'mm'}")
        frame = self._scene_step_frame(scene, solver, result, controls, rebuilt)
        self._step = result if result is not None else (None if rebuilt else self._step)
        if controls.ellipsoid and self._step is not None:
            eqs, _ = step_equilibria(solver, self._step)
            frame = replace(frame, ellipsoids={n: getattr(fingertip_ellipsoids(e), controls.ellipsoid)
                                               for n, e in eqs.items()})
        return frame

    def _scene_step_frame(self, scene: Scene, solver: ContactSolver, result, controls: Controls,
                          rebuilt: bool) -> ViewFrame:
        p = solver.problem
        if result is None:  # the command did not move: the solver's current state
            frame = self._shape(p.chains, solver.q, solver.finger_tensions, controls)
            names = [s.name for s in p.solids]
            return replace(frame, object_poses={o.name: p.solids[names.index(o.name)].pose for o in scene.objects},
                           contacts=() if rebuilt else self.frame.contacts)
        frame = self._shape(p.chains, result.q, result.finger_tensions, controls)
        objects = {o.name: result.solid_poses[i] for i, o in enumerate(scene.objects)}
        return replace(frame, object_poses=objects, contacts=result.contacts)


def _follow(solver: ContactSolver, scene: Scene, control: str, now: float, target: float, size: float):
    """Step ``solver`` from the motor command ``now`` to ``target`` (N or m, ``control``) in
    steps no larger than ``size``; stops at the first step without equilibrium. Returns
    ``(the last step's result or None, the last converged one or None, the command reached)``."""
    count = max(1, int(math.ceil(abs(target - now) / size - 1e-9)))
    result = good = None
    for value in np.linspace(now, target, count + 1)[1:]:
        if control == "tension":
            result = solver.step(tensions=scene.gripper.tensions(value))
        else:
            result = solver.step(travel=value)
        if not result.converged:
            break
        now, good = float(value), result
    return result, good, now


# ============================================================================ camera
def camera_framing(points: Array, fov: float = math.radians(75.0), direction=(0.35, 0.35, 1.0),
                   margin: float = 1.15) -> tuple[Array, Array]:
    """A camera ``(position (3,), look_at (3,))`` that sees every point (N, 3): it looks at the
    centre of their bounding sphere from along ``direction``, at the distance where the
    sphere (times ``margin``) fits in the vertical field of view ``fov`` (rad)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(float(np.linalg.norm(points - centre, axis=1).max()), 1e-3) * margin
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    distance = radius / math.sin(0.5 * fov)
    return centre + distance * d, centre


def ellipsoid_drawing(e: Ellipsoid, size: float = ELLIPSOID_SIZE) -> tuple[Array, Array]:
    """``(scale (3,), rotation (3, 3))`` of a unit sphere drawing ``e`` at its centre, its
    largest finite semi-axis ``size`` m long (an infinite one drawn 3 times that)."""
    axes = np.asarray(e.semi_axes, dtype=float)
    finite = np.isfinite(axes) & (axes > 0)
    top = float(axes[finite].max()) if finite.any() else 1.0
    scale = np.where(finite, axes / top * size, 3.0 * size)
    scale = np.maximum(scale, 1e-3 * size)
    rotation = np.asarray(e.axes, dtype=float)
    if np.linalg.det(rotation) < 0:
        rotation = rotation * np.array([1.0, 1.0, -1.0])
    return scale, rotation


def load_view_source(source: str) -> tuple[Union[Gripper, Scene], str]:
    """A design or a scene by file or built-in name, and its name: a built-in scene, or a
    TOML file with a top-level ``design`` key, is a scene; anything else a design."""
    from pathlib import Path

    from ..examples import scene_names
    from ..io.design import load_design
    from ..io.scene import load_scene

    path = Path(source)
    is_scene = source in scene_names()
    if not is_scene and path.is_file():
        try:
            import tomllib
        except ImportError:  # pragma: no cover - Python 3.10
            import tomli as tomllib
        try:
            is_scene = "design" in tomllib.loads(path.read_text(encoding="utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError):
            is_scene = False  # load_design says what is wrong with it
    if is_scene:
        scene = load_scene(source)
        return scene, scene.name or path.stem
    gripper = load_design(source)
    return gripper, gripper.name or path.stem


__all__ = ["Controls", "ViewModel", "load_view_source", "ViewFrame", "FingerReadout", "BodyMesh", "edited_gripper",
           "shape_mesh", "section_outline", "sweep_faces", "joint_sweep", "joint_abscissae", "camera_framing",
           "ellipsoid_drawing", "MOTOR_CONTROLS", "STRAIN_MODELS", "ELLIPSOIDS"]
