"""Printable meshes of a gripper's parts, from the dimensions of the model (trimesh).

Every part is meshed in its own *part frame*, in **millimetres** (slicers read STL and
3MF in mm): x along the finger from the part's proximal end (``0 <= x <= L``), y to the
closing side, z across the width, both centred on the finger axis. These are the
finger's local axes, so the part's design dimensions read directly off the mesh.

* Soft joint (:class:`~softrigid.model.SoftJoint`): a clean prism ``L x thickness x
  width`` for a rectangle section, or a cylinder of the section's diameter along x
  for a circle section. A custom section has no shape and is an error. Revolute joints
  are pins, not printed parts: they get no mesh.
* Rigid link (:class:`~softrigid.model.RigidLink`): a box ``length x height x width``
  with the tendon channel, a cylindrical hole (diameter ``hole_diameter``, default
  1.5 mm) along x through the whole link at local ``y = tendon offset`` of its module,
  ``z = 0``. Links past the tendon's anchor carry no tendon and get no hole. The hole
  is cut with trimesh's boolean difference on the ``manifold3d`` engine (a dependency of
  softrigid; if it is missing the export refuses with a
  :class:`~softrigid.errors.MissingDependencyError`). With ``cut_holes=False`` the box
  is left whole and the hole is only recorded in :attr:`PartMesh.holes` with
  ``cut=False`` (to be drilled).

Cylinders are regular ``sections``-gons inscribed in the circle (trimesh's
``creation.cylinder``), so a cylinder of radius ``r`` and length ``L`` has the volume
``(n/2) r^2 sin(2 pi / n) L``, short of ``pi r^2 L`` by
``dV = r^2 L (pi - (n/2) sin(2 pi / n)) ~ (2 pi^3 / 3) r^2 L / n^2``: 0.16 % of the
cylinder for ``n = 64``. :attr:`PartMesh.volume_tolerance` is this ``dV`` plus
``1e-9`` of the part's volume for round-off, and :meth:`PartMesh.check` asserts
``|mesh.volume - analytic_volume| <= volume_tolerance`` and watertightness.
"""

from __future__ import annotations

import math
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Optional, Sequence, Union
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import DesignError, MissingDependencyError
from ._output import output_dir, writing
from ..model import Gripper, RigidLink, SoftJoint

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

__all__ = [
    "DEFAULT_HOLE_DIAMETER",
    "DEFAULT_SECTIONS",
    "PartMesh",
    "TendonHole",
    "boolean_engine_available",
    "cylinder_volume_deficit",
    "soft_joint_mesh",
    "link_mesh",
    "part_meshes",
    "export_stl",
    "resolve_infill",
    "export_3mf",
    "PRUSA_CONFIG_FILE",
    "MODEL_FILE",
]

DEFAULT_HOLE_DIAMETER = 1.5e-3
"""Diameter of the tendon channel through the links (m)."""
DEFAULT_SECTIONS = 64
"""Number of sides of the polygons that stand for circles."""
MM = 1000.0
"""Millimetres per metre: meshes are in mm."""

MODEL_FILE = "3D/3dmodel.model"
PRUSA_CONFIG_FILE = "Metadata/Slic3r_PE_model.config"
_CORE_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
_SLIC3RPE_NS = "http://schemas.slic3r.org/3mf/2017/06"
_ROUND_OFF = 1e-9
_BOOLEAN_ROUND_OFF = 3 * 2.0**-23
"""Relative volume error of a boolean result: manifold3d returns float32 vertices, each
coordinate rounded by up to 2^-24 of itself, so each extent of a part by up to 2^-23 of
its size and the volume by up to 3 * 2^-23 (3.6e-7) of itself."""


def _trimesh():
    try:
        import trimesh
    except ImportError:
        raise MissingDependencyError("trimesh", "pip install trimesh manifold3d", "the mesh export") from None
    return trimesh


def boolean_engine_available() -> bool:
    """Whether trimesh can cut holes: its ``manifold`` boolean engine (``manifold3d``) is installed."""
    from importlib.util import find_spec

    return find_spec("manifold3d") is not None


def cylinder_volume_deficit(radius: float, length: float, sections: int) -> float:
    """``pi r^2 L`` minus the volume of the inscribed ``sections``-gon prism (same units cubed)."""
    return radius * radius * length * (math.pi - 0.5 * sections * math.sin(2.0 * math.pi / sections))


@dataclass(frozen=True)
class TendonHole:
    """A tendon channel along x through a part (mm, part frame).

    Attributes:
        y: local y of its axis (the module's tendon offset).
        z: local z of its axis.
        diameter: nominal diameter (the mesh has the inscribed polygon).
        length: its length (the part's).
        cut: ``True`` if it is cut into the mesh, ``False`` if only recorded here.
    """

    y: float
    z: float
    diameter: float
    length: float
    cut: bool


@dataclass(frozen=True, eq=False)
class PartMesh:
    """One printable part, its mesh in mm in the part frame, and what it should be.

    Attributes:
        name: unique and file-safe, ``<finger>_joint<i>`` or ``<finger>_link<i>``.
        kind: ``"joint"`` or ``"link"``.
        finger: the finger's name.
        module: index of the module it belongs to.
        mesh: the ``trimesh.Trimesh`` (mm).
        analytic_volume: the exact volume of the designed solid (mm^3): box (or
            cylinder) minus ``pi r^2 L`` for every hole cut.
        volume_tolerance: bound on ``|mesh.volume - analytic_volume|`` (mm^3): the
            polygon deficit of every cylinder plus 1e-9 of the volume.
        tessellated_volume: the volume the mesh must have exactly (mm^3, up to
            round-off): the analytic one with every circle replaced by its polygon.
        holes: the tendon channels, cut or not.
        youngs_modulus: of a joint's material (Pa); ``None`` for links.
        material: the joint material's name; ``""`` for links.
    """

    name: str
    kind: str
    finger: str
    module: int
    mesh: "trimesh.Trimesh"
    analytic_volume: float
    volume_tolerance: float
    tessellated_volume: float
    holes: tuple[TendonHole, ...] = ()
    youngs_modulus: Optional[float] = None
    material: str = ""

    @property
    def volume_error(self) -> float:
        """``mesh.volume - analytic_volume`` (mm^3)."""
        return float(self.mesh.volume) - self.analytic_volume

    @property
    def _round_off(self) -> float:
        """Relative round-off of the mesh volume: float64, or float32 where a boolean cut it."""
        return _ROUND_OFF + (_BOOLEAN_ROUND_OFF if any(h.cut for h in self.holes) else 0.0)

    def check(self) -> "PartMesh":
        """Raise ``ValueError`` (naming the part) unless the mesh is a watertight solid of the analytic volume."""
        m = self.mesh
        if not (m.is_watertight and m.is_winding_consistent and m.volume > 0):
            raise ValueError(f"{self.name}: mesh is not a closed, consistently wound solid "
                             f"(watertight={m.is_watertight}, winding consistent={m.is_winding_consistent})")
        if abs(self.volume_error) > self.volume_tolerance or \
                abs(float(m.volume) - self.tessellated_volume) > self._round_off * abs(self.tessellated_volume):
            raise ValueError(f"{self.name}: mesh volume {float(m.volume):.6f} mm^3 differs from the analytic "
                             f"{self.analytic_volume:.6f} mm^3 by more than {self.volume_tolerance:.3g} mm^3")
        return self


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "part"


def _sections(sections: int) -> int:
    if isinstance(sections, bool) or not isinstance(sections, (int, np.integer)) or sections < 8:
        raise DesignError("sections", f"must be a whole number >= 8 (sides of a circle's polygon), got {sections!r}")
    return int(sections)


def _x_cylinder(radius: float, length: float, centre, sections: int, overshoot: float = 0.0):
    """A cylinder along x (mm) from ``-overshoot`` to ``length + overshoot``, axis through ``centre`` (y, z)."""
    trimesh = _trimesh()
    transform = trimesh.transformations.rotation_matrix(math.pi / 2.0, (0.0, 1.0, 0.0))  # z -> x
    transform[:3, 3] = (length / 2.0, centre[0], centre[1])
    return trimesh.creation.cylinder(radius=radius, height=length + 2.0 * overshoot, sections=sections,
                                     transform=transform)


def soft_joint_mesh(joint: SoftJoint, sections: int = DEFAULT_SECTIONS, name: str = "joint"):
    """Mesh of a soft joint (mm, part frame), its analytic volume and tolerance (mm^3).

    A rectangle section gives the prism ``L x thickness x width`` (thickness along y);
    a circle section the cylinder of its diameter along x. The length is the rest
    length ``L * stretch``.

    Returns:
        ``(mesh, analytic_volume, volume_tolerance, tessellated_volume)``.

    Raises:
        DesignError: ``section.shape`` for a custom section (no outer shape to mesh).
    """
    trimesh = _trimesh()
    sections = _sections(sections)
    s = joint.section
    length = joint.length * joint.rest_strain[3] * MM
    if s.shape == "rectangle":
        t, w = 2.0 * s.half_height * MM, 2.0 * s.half_width * MM
        mesh = trimesh.creation.box(extents=(length, t, w))
        mesh.apply_translation((length / 2.0, 0.0, 0.0))
        volume = length * t * w
        return mesh, volume, _ROUND_OFF * volume, volume
    if s.shape == "circle":
        r = s.half_height * MM
        mesh = _x_cylinder(r, length, (0.0, 0.0), sections)
        volume = math.pi * r * r * length
        deficit = cylinder_volume_deficit(r, length, sections)
        return mesh, volume, deficit + _ROUND_OFF * volume, volume - deficit
    raise DesignError(f"{name}.section.shape", f"is {s.shape!r}: a printable joint needs a rectangle or a circle section")


def link_mesh(link: RigidLink, hole_offset: Optional[float], hole_diameter: float = DEFAULT_HOLE_DIAMETER,
              sections: int = DEFAULT_SECTIONS, cut_holes: Optional[bool] = None, name: str = "link"):
    """Mesh of a rigid link (mm, part frame) with its tendon channel.

    Args:
        link: the link (m).
        hole_offset: local y of the tendon channel (m), ``None`` for no channel.
        hole_diameter: channel diameter (m).
        sections: sides of the channel's polygon.
        cut_holes: ``True`` or ``None`` (default): cut the channel (needs ``manifold3d``),
            ``False``: only record it.
        name: part name used in errors.

    Returns:
        ``(mesh, analytic_volume, volume_tolerance, tessellated_volume, holes)``.

    Raises:
        DesignError: a channel that breaks through the link's side, or a bad diameter.
        MissingDependencyError: (an ``ImportError``) cutting without ``manifold3d``.
    """
    trimesh = _trimesh()
    sections = _sections(sections)
    length, height, width = link.length * MM, link.height * MM, link.width * MM
    mesh = trimesh.creation.box(extents=(length, height, width))
    mesh.apply_translation((length / 2.0, 0.0, 0.0))
    volume = length * height * width
    tolerance = _ROUND_OFF * volume
    if hole_offset is None:
        return mesh, volume, tolerance, volume, ()
    if not (math.isfinite(hole_diameter) and hole_diameter > 0):
        raise DesignError("hole_diameter", f"must be a positive length in m, got {hole_diameter!r}")
    r, y = hole_diameter / 2.0 * MM, hole_offset * MM
    if abs(y) + r >= height / 2.0:
        raise DesignError(f"{name}.tendon_offset", f"a {2 * r:g} mm channel at y = {y:g} mm breaks through the side of "
                                                   f"the link (half height {height / 2:g} mm)")
    if r >= width / 2.0:
        raise DesignError("hole_diameter", f"{2 * r:g} mm is wider than link {name} ({width:g} mm)")
    if cut_holes is None:
        cut_holes = True
    if cut_holes and not boolean_engine_available():  # never a link without its channel, silently
        raise MissingDependencyError("manifold3d", "pip install manifold3d",
                                     "cutting the tendon channels (trimesh's boolean engine)")
    hole = TendonHole(y, 0.0, 2 * r, length, bool(cut_holes))
    if not cut_holes:
        return mesh, volume, tolerance, volume, (hole,)
    # the drill pokes 1 mm out of both end faces: no coplanar faces, a hole of exactly the link's length
    drill = _x_cylinder(r, length, (y, 0.0), sections, overshoot=1.0)
    cut = trimesh.boolean.difference([mesh, drill], engine="manifold")
    deficit = cylinder_volume_deficit(r, length, sections)
    analytic = volume - math.pi * r * r * length
    tolerance += _BOOLEAN_ROUND_OFF * volume  # the boolean's float32 vertices
    return cut, analytic, tolerance + deficit, analytic + deficit, (hole,)


def part_meshes(gripper: Gripper, hole_diameter: float = DEFAULT_HOLE_DIAMETER, sections: int = DEFAULT_SECTIONS,
                cut_holes: Optional[bool] = None, check: bool = True) -> list[PartMesh]:
    """Every printable part of a gripper: per finger, per module, the joint then the link.

    Args:
        gripper: the design (SI units).
        hole_diameter: tendon channel diameter (m), default 1.5 mm.
        sections: sides of the polygons standing for circles.
        cut_holes: see :func:`link_mesh`.
        check: run :meth:`PartMesh.check` on every part (watertight, volume).

    Returns:
        the parts in finger order, meshes in mm in their part frames. Names are
        ``<finger>_joint<i>`` / ``<finger>_link<i>`` with the finger name made file-safe.
    """
    parts: list[PartMesh] = []
    for f, finger in enumerate(gripper.fingers):
        prefix = _safe(finger.name)
        anchor = finger.tendon.anchor_module
        for i, module in enumerate(finger.modules):
            path = f"fingers[{f}].modules[{i}]"
            joint = module.joint
            if joint.printed:  # a soft joint; a revolute one (a pin) is not printed
                try:
                    mesh, volume, tol, exact = soft_joint_mesh(joint, sections, "joint")
                except DesignError as err:
                    raise err.within(path) from None
                parts.append(PartMesh(f"{prefix}_joint{i}", "joint", finger.name, i, mesh, volume, tol, exact,
                                      youngs_modulus=joint.material.youngs_modulus, material=joint.material.name))
            if module.link is not None:
                offset = finger.tendon.offsets[i] if i <= anchor else None
                try:
                    mesh, volume, tol, exact, holes = link_mesh(module.link, offset, hole_diameter, sections, cut_holes,
                                                         f"link {i} of finger {finger.name!r}")
                except DesignError as err:
                    field_name = (f"fingers[{f}].tendon_offset[{i}]" if err.field.endswith("tendon_offset")
                                  else err.field)
                    raise DesignError(field_name, err.reason) from None
                parts.append(PartMesh(f"{prefix}_link{i}", "link", finger.name, i, mesh, volume, tol, exact, holes))
    names = [p.name for p in parts]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise DesignError("fingers.name", f"two parts would both be named {n!r}: give the fingers distinct, "
                                              "file-safe names")
    if check:
        for p in parts:
            p.check()
    return parts


def export_stl(gripper: Gripper, out_dir: Union[str, Path], hole_diameter: float = DEFAULT_HOLE_DIAMETER,
               sections: int = DEFAULT_SECTIONS, cut_holes: Optional[bool] = None) -> list[Path]:
    """Write one binary STL per part (``<part name>.stl``, millimetres) into ``out_dir``.

    The parts are those of :func:`part_meshes`, each in its part frame (x along the
    finger from 0 to its length, y to the closing side, z across). Returns the paths in
    part order; ``out_dir`` is created if needed.
    """
    parts = part_meshes(gripper, hole_diameter, sections, cut_holes)
    out = output_dir(out_dir)
    paths = []
    for part in parts:
        path = out / f"{part.name}.stl"
        with writing(path):
            part.mesh.export(str(path), file_type="stl")
        paths.append(path)
    return paths


# ============================================================================ 3MF
InfillKey = Union[int, str]


def _percent(field_name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignError(field_name, f"must be an infill percentage (0-100), got {value!r}") from None
    if not (math.isfinite(v) and 0.0 <= v <= 100.0):
        raise DesignError(field_name, f"{v:g}% is outside 0-100%")
    return v


def resolve_infill(parts: Sequence[PartMesh], infill: Optional[Mapping[InfillKey, float]] = None,
                   joint_infill: Optional[Callable[[float], float]] = None,
                   link_infill: float = 100.0) -> dict[str, float]:
    """Infill percentage (0-100) of every part, by part name.

    Precedence, for each part:

    1. ``infill[part name]`` (e.g. ``"left_joint0"``, ``"right_link2"``);
    2. for a joint, ``infill[module index]`` (an ``int``: that joint in every finger);
    3. for a joint, ``joint_infill(E)`` with ``E`` its Young's modulus in Pa: the
       caller's calibration of printed stiffness against infill;
    4. ``100`` for a joint, ``link_infill`` for a link.

    Raises:
        DesignError: ``infill[key]`` naming no part or joint, or any percentage outside 0-100.
    """
    link_infill = _percent("link_infill", link_infill)
    infill = dict(infill or {})
    names = {p.name for p in parts}
    joint_modules = {p.module for p in parts if p.kind == "joint"}
    for key, value in infill.items():
        if isinstance(key, bool) or not isinstance(key, (int, np.integer, str)):
            raise DesignError(f"infill[{key!r}]", "keys are part names (str) or joint module indices (int)")
        if isinstance(key, str) and key not in names:
            raise DesignError(f"infill[{key!r}]", f"names no part; parts: {', '.join(sorted(names))}")
        if not isinstance(key, str) and int(key) not in joint_modules:
            raise DesignError(f"infill[{key!r}]", f"names no soft joint; joint modules: "
                                                  f"{', '.join(map(str, sorted(joint_modules))) or 'none'}")
        _percent(f"infill[{key!r}]", value)
    out = {}
    for p in parts:
        if p.name in infill:
            out[p.name] = _percent(f"infill[{p.name!r}]", infill[p.name])
        elif p.kind == "joint" and p.module in infill:
            out[p.name] = _percent(f"infill[{p.module}]", infill[p.module])
        elif p.kind == "joint" and joint_infill is not None:
            out[p.name] = _percent(f"joint_infill({p.youngs_modulus:g} Pa) for {p.name}", joint_infill(p.youngs_modulus))
        else:
            out[p.name] = 100.0 if p.kind == "joint" else link_infill
    return out


def _layout(parts: Sequence[PartMesh], spacing: float, bed_center: tuple[float, float]) -> list[np.ndarray]:
    """Build-item translations (mm): one row per finger, parts side by side, all on z = 0, centred on the bed."""
    rows: dict[str, list[int]] = {}
    for i, p in enumerate(parts):
        rows.setdefault(p.finger, []).append(i)
    shifts = [np.zeros(3)] * len(parts)
    y0 = 0.0
    for indices in rows.values():
        x0, depth = 0.0, 0.0
        for i in indices:
            lo, hi = parts[i].mesh.bounds
            shifts[i] = np.array([x0 - lo[0], y0 - lo[1], -lo[2]])
            x0 += hi[0] - lo[0] + spacing
            depth = max(depth, hi[1] - lo[1])
        y0 += depth + spacing
    lo = np.min([parts[i].mesh.bounds[0] + s for i, s in enumerate(shifts)], axis=0)
    hi = np.max([parts[i].mesh.bounds[1] + s for i, s in enumerate(shifts)], axis=0)
    centre = np.array([bed_center[0] - (lo[0] + hi[0]) / 2, bed_center[1] - (lo[1] + hi[1]) / 2, 0.0])
    return [s + centre for s in shifts]


def _num(x: float) -> str:
    return f"{float(x):.9g}"


def _model_xml(parts: Sequence[PartMesh], shifts: Sequence[np.ndarray], title: str) -> str:
    from .. import __version__ as version

    out = ['<?xml version="1.0" encoding="UTF-8"?>\n',
           f'<model unit="millimeter" xml:lang="en-US" xmlns="{_CORE_NS}" xmlns:slic3rpe="{_SLIC3RPE_NS}">\n',
           ' <metadata name="slic3rpe:Version3mf">1</metadata>\n',
           f' <metadata name="Title">{_escape(title)}</metadata>\n',
           f' <metadata name="Application">softrigid-{_escape(str(version))}</metadata>\n',
           ' <resources>\n']
    for k, p in enumerate(parts, start=1):
        out.append(f'  <object id="{k}" name={quoteattr(p.name)} type="model">\n   <mesh>\n    <vertices>\n')
        out.extend(f'     <vertex x="{_num(v[0])}" y="{_num(v[1])}" z="{_num(v[2])}"/>\n' for v in p.mesh.vertices)
        out.append('    </vertices>\n    <triangles>\n')
        out.extend(f'     <triangle v1="{a}" v2="{b}" v3="{c}"/>\n' for a, b, c in p.mesh.faces)
        out.append('    </triangles>\n   </mesh>\n  </object>\n')
    out.append(' </resources>\n <build>\n')
    for k, s in enumerate(shifts, start=1):
        transform = " ".join(_num(x) for x in (1, 0, 0, 0, 1, 0, 0, 0, 1, *s))
        out.append(f'  <item objectid="{k}" transform="{transform}" printable="1"/>\n')
    out.append(' </build>\n</model>\n')
    return "".join(out)


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _config_xml(parts: Sequence[PartMesh], infill: Mapping[str, float],
                settings: Mapping[str, Mapping[str, str]]) -> str:
    """``Metadata/Slic3r_PE_model.config``: per object its name, fill_density and settings, and its one volume."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>\n<config>\n']
    for k, p in enumerate(parts, start=1):
        out.append(f' <object id="{k}" instances_count="1">\n')
        out.append(f'  <metadata type="object" key="name" value={quoteattr(p.name)}/>\n')
        out.append(f'  <metadata type="object" key="fill_density" value="{infill[p.name]:g}%"/>\n')
        for key, value in settings.get(p.name, {}).items():
            out.append(f'  <metadata type="object" key={quoteattr(key)} value={quoteattr(value)}/>\n')
        out.append(f'  <volume firstid="0" lastid="{len(p.mesh.faces) - 1}">\n')
        out.append(f'   <metadata type="volume" key="name" value={quoteattr(p.name)}/>\n')
        out.append('   <metadata type="volume" key="volume_type" value="ModelPart"/>\n')
        out.append('   <mesh edges_fixed="0" degenerate_facets="0" facets_removed="0" facets_reversed="0" '
                   'backwards_edges="0"/>\n')
        out.append('  </volume>\n </object>\n')
    out.append('</config>\n')
    return "".join(out)


_CONTENT_TYPES = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                  '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">\n'
                  ' <Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>\n'
                  ' <Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>\n'
                  '</Types>\n')
_RELS = ('<?xml version="1.0" encoding="UTF-8"?>\n'
         '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">\n'
         f' <Relationship Target="/{MODEL_FILE}" Id="rel-1" '
         'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>\n'
         '</Relationships>\n')


def _object_settings(parts: Sequence[PartMesh], settings) -> dict[str, dict[str, str]]:
    """Per part name, extra PrusaSlicer object settings from keys ``"joint"``, ``"link"`` or part names."""
    out: dict[str, dict[str, str]] = {p.name: {} for p in parts}
    if not settings:
        return out
    names = {p.name for p in parts}
    for key in settings:
        if key not in ("joint", "link") and key not in names:
            raise DesignError(f"settings[{key!r}]", "keys are \"joint\", \"link\" or part names")
        for opt, value in settings[key].items():
            if opt == "fill_density":
                raise DesignError(f"settings[{key!r}].fill_density", "set infill through the infill arguments")
            if not isinstance(opt, str) or not re.fullmatch(r"[a-z0-9_]+", opt):
                raise DesignError(f"settings[{key!r}]", f"{opt!r} is not a PrusaSlicer option key")
    for p in parts:
        for key in (p.kind, p.name):  # part names override kinds
            out[p.name].update({k: str(v) for k, v in settings.get(key, {}).items()})
    return out


def export_3mf(gripper: Gripper, out_dir: Union[str, Path], infill: Optional[Mapping[InfillKey, float]] = None,
               joint_infill: Optional[Callable[[float], float]] = None, link_infill: float = 100.0,
               settings: Optional[Mapping[str, Mapping[str, object]]] = None,
               hole_diameter: float = DEFAULT_HOLE_DIAMETER, sections: int = DEFAULT_SECTIONS,
               cut_holes: Optional[bool] = None, filename: Optional[str] = None, spacing: float = 5.0,
               bed_center: tuple[float, float] = (125.0, 105.0)) -> Path:
    """Write a 3MF holding every part as a separate object with its infill, for PrusaSlicer.

    Args:
        gripper: the design.
        out_dir: folder to write into (created if needed).
        infill: percentages by part name or joint module index (see :func:`resolve_infill`).
        joint_infill: maps a joint's Young's modulus (Pa) to its infill percentage
            (the caller's print calibration); joints not covered get 100 %.
        link_infill: infill of the links (%).
        settings: further PrusaSlicer object settings, ``{"joint" | "link" | part name:
            {option key: value}}``, e.g. ``{"joint": {"fill_pattern": "gyroid",
            "perimeters": "2"}}`` (written as given, not checked against PrusaSlicer).
        hole_diameter, sections, cut_holes: see :func:`part_meshes`.
        filename: default ``<gripper name>.3mf``.
        spacing: gap between parts on the bed (mm).
        bed_center: where the layout is centred (mm, PrusaSlicer bed coordinates;
            the default is the middle of a 250 x 210 mm bed).

    The package holds ``3D/3dmodel.model`` (``unit="millimeter"``, one ``<object>`` per
    part with its mesh in the part frame, one build ``<item>`` per object laying the
    parts out flat, one row per finger, width (local z) vertical) and
    ``Metadata/Slic3r_PE_model.config``, PrusaSlicer's per-object settings: for object
    ``id``, ``<metadata type="object" key="fill_density" value="40%"/>`` and its single
    volume (``firstid``/``lastid`` triangle range, ``volume_type = ModelPart``).

    Every part with an infill below 100 % also gets ``solid_infill_below_area = 0``
    (unless ``settings`` gives it): PrusaSlicer otherwise fills layers whose infill
    area is below 70 mm^2 (its default) solid, which the joints' 10 x 8 mm layers are,
    and the requested infill would be silently ignored.

    Returns:
        the path of the 3MF.
    """
    parts = part_meshes(gripper, hole_diameter, sections, cut_holes)
    fill = resolve_infill(parts, infill, joint_infill, link_infill)
    extra = _object_settings(parts, settings)
    for p in parts:  # else PrusaSlicer fills small sections solid, whatever their fill_density
        if fill[p.name] < 100.0:
            extra[p.name].setdefault("solid_infill_below_area", "0")
    if not (math.isfinite(spacing) and spacing >= 0):
        raise DesignError("spacing", f"must be a non-negative gap in mm, got {spacing!r}")
    shifts = _layout(parts, float(spacing), bed_center)
    title = gripper.name or "gripper"
    out = output_dir(out_dir)
    path = out / (filename or f"{_safe(title)}.3mf")
    with writing(path), zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", _CONTENT_TYPES)
        z.writestr("_rels/.rels", _RELS)
        z.writestr(MODEL_FILE, _model_xml(parts, shifts, title))
        z.writestr(PRUSA_CONFIG_FILE, _config_xml(parts, fill, extra))
    return path
