"""A scene addressed by its fields, for the sensitivities of ``grasp`` and ``resist`` (and the
hold targets of ``design``): design fields by the field paths ``explore`` uses (the scene's
gripper, ``materials.tpu_622.youngs_modulus``, ``fingers[*].tendon_offset``...), scene fields
as ``scene.`` and the scene file's path (``scene.contact.friction``,
``scene.objects[0].position[1]``, ``scene.objects[0].mass``, the motor's
``scene.motor.tension_max``, or ``scene.motor.torque_max`` and ``scene.motor.pulley_radius``)."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import replace
from typing import Any, Sequence

from ..design.grasp_sensitivity import SceneFields
from ..errors import DesignError
from ..io.scene import parse_scene, resolve_scene_path
from ..io.variables import parse_field

__all__ = ["scene_fields", "SCENE"]

SCENE = "scene."


def _at(data: Any, keys: tuple, name: str) -> tuple[Any, Any]:
    """The container of the last key of ``keys`` in the scene's tables, and that key."""
    node = data
    for k in keys[:-1]:
        try:
            node = node[k]
        except (KeyError, IndexError, TypeError):
            raise DesignError(name, "no such field in the scene file") from None
    last = keys[-1]
    try:
        value = node[last]
    except (KeyError, IndexError, TypeError):
        raise DesignError(name, "no such field in the scene file") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DesignError(name, f"is not a number in the scene file (it is {value!r})")
    return node, last


def scene_fields(scene: str, names: Sequence[str]) -> SceneFields:
    """The :class:`SceneFields` of a scene file (or a built-in scene) for the fields ``names``."""
    from .cli import _field_design

    path = resolve_scene_path(scene)
    data = tomllib.loads(path.read_text())
    design = data.get("design")
    design_ref = str(path.parent / design) if isinstance(design, str) and (path.parent / design).is_file() else design
    scene_names = [n for n in names if n.startswith(SCENE)]
    design_names = [n for n in names if not n.startswith(SCENE)]
    keys = {}
    values = {}
    for n in scene_names:
        if "*" in n:
            raise DesignError(n, "a scene field names one number (no [*])")
        keys[n] = parse_field(n[len(SCENE):])
        try:
            node, last = _at(data, keys[n], n)
        except DesignError as err:
            motor = data.get("motor")
            if keys[n][:1] == ("motor",) and isinstance(motor, dict):
                have = [k for k, v in motor.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
                raise DesignError(n, f"{err.reason}: the scene's [motor] (control = {motor.get('control')!r}) has "
                                     f"{', '.join(have)} (torque_max and pulley_radius set the tension under "
                                     "control = 'torque', tension_max under 'tension', travel_max under "
                                     "'position')") from None
            raise
        values[n] = float(node[last])
    designed = _field_design(design_ref, design_names) if design_names else None
    if designed is not None:
        values.update(designed.values)
    base = parse_scene(data, path.parent)

    def build(changes):
        table = data
        scene_changes = {k: v for k, v in changes.items() if k in keys}
        if scene_changes:
            table = copy.deepcopy(data)
            for n, v in scene_changes.items():
                node, last = _at(table, keys[n], n)
                node[last] = float(v)
        made = base if not scene_changes else parse_scene(table, path.parent, check_start=False)
        design_changes = {k: v for k, v in changes.items() if k not in keys}
        if designed is not None and design_changes:
            made = replace(made, gripper=designed.gripper(design_changes))
        elif design_changes:
            raise DesignError(next(iter(design_changes)), "is not one of the fields differentiated")
        return made

    return SceneFields(build, values)
