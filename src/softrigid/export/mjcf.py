"""MuJoCo (MJCF) model of a gripper.

The MJCF is the lumped gripper (:func:`~softrigid.export.lumped.lumped_gripper`): per
finger, a fixed base body at ``finger.base_pose`` in the world (= palm) frame, then one
body per module, nested, each with

* a hinge about its local z at its origin (the module's lumped hinge), ``stiffness`` =
  the spring rate ``k`` (N*m/rad), ``springref`` = the rest angle (rad), ``damping`` =
  ``damping_time * k`` (N*m*s/rad) so that the finger settles when simulated;
* an ``<inertial>`` with the link's mass (kg), centre of mass and full inertia about it
  (kg*m^2, body frame);
* box geoms with the sizes of the parts (the soft joint block and the link) for
  display and contact; finger geoms collide with other objects (``contype=1``
  objects, MuJoCo's default) but not with each other (``contype=2 conaffinity=1``);
* sites at the tendon holes and at the fingertip (``<finger>_tip``).

The body frame of module ``i`` is the frame of link ``i`` in softrigid's chain (its
x along the finger, origin at the hinge), so MuJoCo's ``qpos`` are softrigid's
joint variables ``q``, in the same order (fingers, then modules).

Tendons: per finger a fixed tendon ``<finger>_tendon`` with ``coef = -r_i`` on each
hinge the tendon crosses (modules up to its anchor), so its length is
``-sum r_i q_i``: softrigid's pulley model of a revolute joint. The motor:

* ``actuation = "differential"``: a fixed tendon ``differential`` holding every hinge
  of every finger (the sum of the finger tendons' lengths) and ONE ``<motor>`` on it,
  ``gear = -1`` so that ``ctrl`` is the tension in N. A force ``T`` on the summed
  length puts the generalized force ``T r_i`` on every hinge of every finger: equal
  tension ``T`` in each tendon, an ideal (massless, frictionless) differential. This
  is exact under force control and stays a differential under position control
  (swap the motor for a ``<position>`` actuator on the same tendon: it then fixes the
  sum of the cable lengths, as a whiffletree does). One motor per finger tendon
  driven by the same ``ctrl`` gives the same static forces under force control, but
  under position control it would fix each cable's length separately, which is not
  a differential: that is why the single summed tendon is used.
* ``actuation = "independent"``: one ``<motor>`` per finger tendon
  (``<finger>_motor``), ``ctrl`` = that finger's tension.

Gravity is ``gripper.gravity`` (palm = world frame). The finger names are stored in
``<custom><text name="softrigid.fingers">`` so that a reader of the model can find the
joints and tips (``validation/mujoco_statics.py`` solves its statics in MuJoCo to check the
export against softrigid's lumped model).

MuJoCo rejects moving bodies of zero mass or inertia; a lumped link whose mass is below
``1e-12`` kg gets ``1e-12`` kg (weight ~1e-11 N), and inertia eigenvalues below
``1e-14`` kg*m^2 get ``1e-14`` added: both far below what a static check resolves.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Union
from xml.sax.saxutils import quoteattr

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import DesignError
from ..model import Finger, Gripper, RevoluteJoint
from ..model.solids import joint_section_size
from ._output import output_dir, writing
from .lumped import HINGE_PLACEMENTS, lumped_gripper

__all__ = [
    "FINGERS_TEXT",
    "mjcf_string",
    "export_mjcf",
    "finger_joint_names",
]

FINGERS_TEXT = "softrigid.fingers"
"""Name of the MJCF custom text holding the finger names, separated by ``|``."""
MIN_MASS = 1e-12
MIN_INERTIA = 1e-14

_JOINT_RGBA = "0.95 0.55 0.2 1"
_LINK_RGBA = "0.6 0.62 0.7 1"


def _f(x: float) -> str:
    return f"{float(x):.17g}"


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


def finger_joint_names(finger_name: str, n_modules: int) -> list[str]:
    """MJCF names of a finger's hinges: ``<finger>_hinge<i>``."""
    return [f"{finger_name}_hinge{i}" for i in range(n_modules)]


def _pieces(original: Finger, hinge: str) -> tuple[list[float], list[tuple[int, float, float, float, float, str]]]:
    """Hinge positions along the (straight, rest) finger and the printed pieces cut at them.

    Returns ``(s, boxes)``: ``s[i]`` the abscissa (m) of hinge ``i`` from the finger base;
    each box ``(body, x0, length, height, width, name)`` with ``body = -1`` for the base,
    ``x0`` measured from that body's origin (the base body sits at hinge 0), and ``name``
    the part's (``joint<i>``, ``link<i>``, with ``_proximal``/``_distal`` for the halves of
    a joint cut by its hinge).
    """
    mods = original.modules
    starts, a = [], 0.0
    s = []
    for m in mods:
        lj = m.joint.rest_length  # 0 for a revolute joint
        split = 0.5 * lj if hinge == "mid" else 0.0
        starts.append(a)
        s.append(a + split)
        a += m.length
    raw = []
    for i, m in enumerate(mods):
        lj = m.joint.rest_length
        size = joint_section_size(m.joint)  # the one model of the solids (None for a revolute joint)
        if lj > 0 and size is not None:
            raw.append((starts[i], lj, size[0], size[1], f"joint{i}"))
        if m.link is not None:
            raw.append((starts[i] + lj, m.link.length, m.link.height, m.link.width, f"link{i}"))
    boxes = []
    for x0, length, h, w, part in raw:
        cuts = [x0] + [c for c in s if x0 < c < x0 + length] + [x0 + length]
        halves = ("_proximal", "_distal") if len(cuts) == 3 else ("",) * (len(cuts) - 1)
        for p, q, half in zip(cuts[:-1], cuts[1:], halves):
            mid = 0.5 * (p + q)
            body = max([k for k, c in enumerate(s) if c <= mid + 1e-15], default=-1)
            origin = s[body] if body >= 0 else s[0]
            boxes.append((body, p - origin, q - p, h, w, part + half))
    return s, boxes


def _inertial(link) -> str:
    mass = max(float(link.mass), MIN_MASS)
    inertia = np.asarray(link.inertia, dtype=float)
    eig = np.linalg.eigvalsh(inertia)
    if eig.min() < MIN_INERTIA:
        inertia = inertia + MIN_INERTIA * np.eye(3)
    full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
    return f'<inertial pos="{_v(link.center_of_mass)}" mass="{_f(mass)}" fullinertia="{_v(full)}"/>'


def _check_revolute(gripper: Gripper) -> None:
    for f, finger in enumerate(gripper.fingers):
        for i, m in enumerate(finger.modules):
            if m.joint.kind != RevoluteJoint.kind:  # only pins map to MJCF hinges as they are
                raise DesignError(f"fingers[{f}].modules[{i}].joint",
                                  f"is a {m.joint.kind} joint: the MJCF holds hinges only; export with lumped=True")


def mjcf_string(gripper: Gripper, lumped: bool = True, hinge: str = "base", include_joint_mass: bool = False,
                damping_time: float = 0.02, timestep: float = 1e-3, max_tension: float = 100.0) -> str:
    """The MJCF text of the gripper (see the module docstring for its contents).

    Args:
        gripper: the design (SI units).
        lumped: lump its soft joints first (:func:`lumped_gripper` with ``hinge`` and
            ``include_joint_mass``); ``False`` exports a gripper that already has only
            revolute joints (a soft joint is then an error).
        hinge: ``"base"`` or ``"mid"`` (see :mod:`softrigid.export.lumped`).
        include_joint_mass: add the soft joints' weight to the lumped links.
        damping_time: joint damping over stiffness (s): ``damping = damping_time * k``;
            0 for none. It does not change static equilibria.
        timestep: simulation step (s), with the ``implicitfast`` integrator.
        max_tension: upper end of the motor's ``ctrlrange`` (N); tendons only pull,
            so the lower end is 0.

    Raises:
        DesignError: naming the field, for a design MJCF cannot hold.
    """
    if hinge not in HINGE_PLACEMENTS:
        raise DesignError("hinge", f"unknown hinge placement {hinge!r}; use one of {', '.join(HINGE_PLACEMENTS)}")
    for name, value in (("damping_time", damping_time), ("timestep", timestep), ("max_tension", max_tension)):
        if not (math.isfinite(value) and value >= 0) or (name != "damping_time" and value == 0):
            raise DesignError(name, f"must be {'non-negative' if name == 'damping_time' else 'positive'}, got {value!r}")
    for f, finger in enumerate(gripper.fingers):
        if "|" in finger.name or not finger.name.strip():
            raise DesignError(f"fingers[{f}].name", f"{finger.name!r}: MJCF names here must be non-blank and free of '|'")
    model = lumped_gripper(gripper, hinge, include_joint_mass) if lumped else gripper
    if not lumped:
        _check_revolute(model)
    originals = gripper.fingers if lumped else model.fingers
    worldbody, tendons, actuators, rest = [], [], [], []
    all_joints = []
    for finger, original in zip(model.fingers, originals):
        name = finger.name
        _, boxes = _pieces(original, hinge if lumped else "base")
        pose = finger.base_pose
        quat = Rotation.from_matrix(pose[:3, :3]).as_quat()  # x y z w
        lines = [f'<body name={quoteattr(name + "_base")} pos="{_v(pose[:3, 3])}" '
                 f'quat="{_v((quat[3], quat[0], quat[1], quat[2]))}">',
                 f'<site name={quoteattr(name + "_guide")} pos="{_v(finger.tendon.guide)}" size="0.001"/>']
        lines += _geoms(name, -1, boxes)
        names = finger_joint_names(name, len(finger.modules))
        anchor = finger.tendon.anchor_module
        x_prev = 0.0
        for i, module in enumerate(finger.modules):
            j = module.joint
            lines.append(f'<body name={quoteattr(f"{name}_link{i}")} pos="{_f(x_prev)} 0 0">')
            lines.append(f'<joint name={quoteattr(names[i])} type="hinge" axis="0 0 1" pos="0 0 0" '
                         f'stiffness="{_f(j.stiffness)}" springref="{_f(j.rest_angle)}" '
                         f'damping="{_f(damping_time * j.stiffness)}"/>')
            rest.append(j.rest_angle)
            length = module.link.length if module.link is not None else 0.0
            if module.link is not None:
                lines.append(_inertial(module.link))
            else:
                lines.append(f'<inertial pos="0 0 0" mass="{_f(MIN_MASS)}" diaginertia="{_v([MIN_INERTIA] * 3)}"/>')
            lines += _geoms(name, i, boxes)
            if i <= anchor:
                r = finger.tendon.offsets[i]
                lines.append(f'<site name={quoteattr(f"{name}_hole{i}_proximal")} pos="0 {_f(r)} 0" size="0.0008"/>')
                lines.append(f'<site name={quoteattr(f"{name}_hole{i}_distal")} pos="{_f(length)} {_f(r)} 0" '
                             'size="0.0008"/>')
            if i == len(finger.modules) - 1:
                lines.append(f'<site name={quoteattr(name + "_tip")} pos="{_f(length)} 0 0" size="0.0015"/>')
            x_prev = length
        lines += ["</body>"] * (len(finger.modules) + 1)
        worldbody.append("\n".join(lines))
        crossed = [(names[i], finger.tendon.offsets[i]) for i in range(anchor + 1)]
        all_joints += crossed
        tendons.append(f'<fixed name={quoteattr(name + "_tendon")}>'
                       + "".join(f'<joint joint={quoteattr(jn)} coef="{_f(-r)}"/>' for jn, r in crossed) + "</fixed>")
        if model.actuation == "independent":
            actuators.append(f'<motor name={quoteattr(name + "_motor")} tendon={quoteattr(name + "_tendon")} '
                             f'gear="-1" ctrlrange="0 {_f(max_tension)}"/>')
    if model.actuation == "differential":
        tendons.append('<fixed name="differential">'
                       + "".join(f'<joint joint={quoteattr(jn)} coef="{_f(-r)}"/>' for jn, r in all_joints) + "</fixed>")
        actuators.append(f'<motor name="differential" tendon="differential" gear="-1" ctrlrange="0 {_f(max_tension)}"/>')
    fingers_text = "|".join(f.name for f in model.fingers)
    title = gripper.name or "gripper"
    return "\n".join([
        f"<mujoco model={quoteattr(title)}>",
        "<!-- written by softrigid.export.mjcf: lumped soft-rigid gripper, SI units, palm = world frame -->",
        '<compiler angle="radian" autolimits="true"/>',
        f'<option timestep="{_f(timestep)}" gravity="{_v(model.gravity)}" integrator="implicitfast"/>',
        f"<custom><text name={quoteattr(FINGERS_TEXT)} data={quoteattr(fingers_text)}/>"
        f'<text name="softrigid.actuation" data={quoteattr(model.actuation)}/></custom>',
        '<default><geom contype="2" conaffinity="1" group="1"/><site group="3" rgba="0.2 0.4 1 1"/></default>',
        "<worldbody>", *worldbody, "</worldbody>",
        "<tendon>", *tendons, "</tendon>",
        "<actuator>", *actuators, "</actuator>",
        f'<keyframe><key name="rest" qpos="{_v(rest)}"/></keyframe>',
        "</mujoco>", ""])


def _geoms(name: str, body: int, boxes) -> list[str]:
    out = []
    for b, x0, length, h, w, part in boxes:
        if b != body or length <= 0:
            continue
        out.append(f'<geom name={quoteattr(f"{name}_{part}")} type="box" '
                   f'size="{_v((length / 2, h / 2, w / 2))}" pos="{_f(x0 + length / 2)} 0 0" '
                   f'rgba="{_JOINT_RGBA if part.startswith("joint") else _LINK_RGBA}"/>')
    return out


def export_mjcf(gripper: Gripper, path: Union[str, Path], lumped: bool = True, hinge: str = "base",
                include_joint_mass: bool = False, damping_time: float = 0.02, timestep: float = 1e-3,
                max_tension: float = 100.0) -> Path:
    """Write :func:`mjcf_string` (same arguments) to ``path`` (folders created); returns the path.

    The file loads with ``mujoco.MjModel.from_xml_path(str(path))``.
    """
    text = mjcf_string(gripper, lumped, hinge, include_joint_mass, damping_time, timestep, max_tension)
    p = Path(path)
    output_dir(p.parent)
    with writing(p):
        p.write_text(text)
    return p
