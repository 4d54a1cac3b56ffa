"""What a designed gripper holds: the ``hold`` target's largest force and its exact gradient.

A hold target (:class:`softrigid.design.targets.Hold`) asks that the designed gripper, put
in a scene (its objects, contact law and motor; the scene's own gripper is replaced by the
design), hold at least a force along a direction: ``resist``'s largest force
(:func:`softrigid.analysis.grasping.resist`, displacement control, the motor holding its
torque). Its gradient with respect to the joints' values (each module's Young's modulus, or
spring rate) is the exact one of :func:`softrigid.design.grasp_sensitivity.resist_sensitivities`
(the derivatives carried along the closing and the pull), not differences of whole pulls.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Optional, Sequence

import numpy as np

from ..analysis.grasping import resist
from ..errors import ConvergenceError, DesignError
from ..model import Gripper
from ..model.scene import Scene
from .grasp_sensitivity import SceneFields, resist_sensitivities

__all__ = ["designed_scene", "hold_force", "hold_gradient"]

_CACHE: dict = {}  # (scene id, direction, object, gripper values) -> (force, gradient or None)
_CACHE_SIZE = 256


def _values(gripper: Gripper, moduli: np.ndarray) -> Gripper:
    return replace(gripper, fingers=tuple(f.with_joint_stiffness(moduli) for f in gripper.fingers))


def designed_scene(scene: Scene, gripper: Gripper, moduli: Sequence[float]) -> Scene:
    """The scene with its gripper replaced by ``gripper``, every finger's joints at ``moduli``
    (n_modules,: Pa for a soft joint, N*m/rad for a revolute one)."""
    names = [f.name for f in scene.gripper.fingers]
    if [f.name for f in gripper.fingers] != names:
        raise DesignError("scene", f"the scene's gripper has the fingers {names}, the design "
                                   f"{[f.name for f in gripper.fingers]}: a hold target's scene must be one of the design")
    return replace(scene, gripper=_values(gripper, np.asarray(moduli, dtype=float)))


def _key(scene, gripper, moduli, direction, object_name):
    return (id(scene), id(gripper), np.asarray(moduli, dtype=float).tobytes(),
            np.asarray(direction, dtype=float).tobytes(), object_name)


def _keep(key, value):
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.clear()
    _CACHE[key] = value
    return value


def hold_force(scene: Scene, gripper: Gripper, moduli: Sequence[float], direction: Sequence[float],
               object_name: Optional[str] = None) -> Optional[float]:
    """``resist``'s largest force (N) of the design at ``moduli`` in ``scene``, or None where the
    closing finds no grasp."""
    key = _key(scene, gripper, moduli, direction, object_name)
    if key not in _CACHE:
        try:
            force = float(resist(designed_scene(scene, gripper, moduli), direction, object_name=object_name).max_force)
        except ConvergenceError:
            force = None
        _keep(key, (force, None))
    return _CACHE[key][0]


def hold_gradient(scene: Scene, gripper: Gripper, moduli: Sequence[float], direction: Sequence[float],
                  object_name: Optional[str] = None) -> tuple[Optional[float], Optional[np.ndarray]]:
    """The largest force (N) and its derivative with respect to each module's joint value
    (n_modules,: N per Pa, or per N*m/rad); the gradient None where it is not differentiable
    (the reason is that of :class:`~.grasp_sensitivity.ResistSensitivity`)."""
    key = _key(scene, gripper, moduli, direction, object_name)
    kept = _CACHE.get(key)
    if kept is not None and kept[1] is not None:
        return kept
    moduli = np.asarray(moduli, dtype=float)
    names = [f"modules[{i}].joint" for i in range(len(moduli))]

    def build(changes):
        values = np.array([changes.get(n, v) for n, v in zip(names, moduli)])
        return designed_scene(scene, gripper, values)

    try:
        result, sens = resist_sensitivities(SceneFields(build, dict(zip(names, moduli))), names, direction,
                                            object_name=object_name)
    except ConvergenceError:
        return _keep(key, (None, None))
    grad = None if any(s.d_max_force is None for s in sens) else np.array([s.d_max_force for s in sens])
    return _keep(key, (float(result.max_force), grad))
