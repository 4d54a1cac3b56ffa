"""Target files: what a finger design should do, in TOML (format: :mod:`softrigid.design.targets`).

A target file names its base design (``design = "paper_power"`` or a design file, relative
to the target file's folder if it is there) and lists the targets; reading it loads that
design (:func:`softrigid.io.design.load_design`) and hands both to
:meth:`softrigid.design.targets.DesignProblem.from_dict`. Errors name the field.

Other fields of the base design that the synthesis chooses with the moduli (routing, rest
curvature, geometry) are ``[[variables]]`` tables, read by :func:`load_target_fields`::

    [[variables]]
    field = "joints.medium.rest_strain[2]"     # a field path of the base design
    range = [-20.0, 20.0]                      # searched continuously within it
    [[variables]]
    field = "fingers[*].tendon_offset"
    values = [0.004, 0.005, 0.006]             # searched over its span, then rounded to these
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

from ..design.catalogue import SAMPLE_CATALOGUE, Catalogue
from ..design.fields import FieldSpace
from ..design.targets import DesignProblem, check_target_keys
from ..errors import DesignError
from .design import load_design
from .vary import field_space, parse_vary
from .variables import DesignDocument, Variable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_targets", "parse_targets", "resolve_target_path", "load_target_fields"]


def resolve_target_path(target: Union[str, Path]) -> Path:
    """A target file path, or the path of a built-in target given by name
    (``paper_power_target``, ``paper_pinch_target``)."""
    from ..examples import resolve

    return resolve(target, "targets", "target file")


def _base_design(data: Mapping[str, Any], source: str) -> str:
    """The base design a target file names (a file beside it, or a path or built-in name)."""
    if "design" not in data:
        raise DesignError("design", "is required: the base design file (or built-in example) to design")
    design = data["design"]
    beside = Path(source).parent / design if source else None
    return str(beside if beside is not None and not Path(design).exists() and beside.exists() else design)


def parse_targets(data: Mapping[str, Any], source: str = "<targets>") -> DesignProblem:
    """The design problem of a target file's contents; ``source`` is the file's path (its
    folder is searched for the base design)."""
    check_target_keys(data)
    return DesignProblem.from_dict(load_design(_base_design(data, source)), _with_scenes(data, source), source)


def _with_scenes(data: Mapping[str, Any], source: str) -> Mapping[str, Any]:
    """The file's contents with each ``hold`` target's ``scene`` read (a scene file beside the
    target file, or a path or built-in scene name; or a list of them)."""
    items = data.get("targets")
    if not isinstance(items, list) or not any(isinstance(t, Mapping) and t.get("type") == "hold" for t in items):
        return data
    from .scene import load_scene

    targets = []
    for i, t in enumerate(items):
        names = t.get("scene") if isinstance(t, Mapping) and t.get("type") == "hold" else None
        if isinstance(names, str) or (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
            scenes = []
            for name in [names] if isinstance(names, str) else names:
                beside = Path(source).parent / name if source else None
                try:
                    scenes.append(load_scene(beside if beside is not None and beside.is_file() else name))
                except DesignError as err:
                    raise DesignError(f"targets[{i}].scene", f"{name}: {err}") from None
            t = {**t, "scene": scenes[0] if isinstance(names, str) else scenes}
        targets.append(t)
    return {**data, "targets": targets}


def _read(path: Path) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except OSError as err:
        raise DesignError("", f"cannot read {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise DesignError("", f"{path} is not valid TOML: {err}") from None


def load_targets(path: Union[str, Path]) -> DesignProblem:
    """Read and check a target file."""
    path = Path(path)
    return parse_targets(_read(path), str(path))


DESIGNED_FIELDS = re.compile(r"materials\.[^.]+\.(youngs_modulus|infill)$")
"""Fields the synthesis designs already (each joint's modulus, printed through the catalogue)."""


def load_target_fields(path: Union[str, Path], vary: Sequence[str] = (),
                       catalogue: Catalogue = SAMPLE_CATALOGUE) -> Optional[FieldSpace]:
    """The other design fields a synthesis chooses: the target file's ``[[variables]]`` tables
    (``{field = "...", range = [low, high] | values = [...], scale = "log"}``) and ``--vary``
    options (:func:`softrigid.io.vary.parse_vary`), on its base design; None if there are none.

    Raises:
        DesignError: naming the field, for a bad path, a value the design refuses, or a joint
            modulus (the synthesis designs those already).
    """
    path = Path(path)
    data = _read(path)
    doc = DesignDocument.load(_base_design(data, str(path)), catalogue)
    tables = data.get("variables", [])
    if not isinstance(tables, list):
        raise DesignError("variables", "must be an array of tables ([[variables]])")
    variables = [Variable.from_table(t, f"variables[{i}]") for i, t in enumerate(tables)]
    doc.check(variables)
    variables += [parse_vary(doc, v) for v in vary]
    if not variables:
        return None
    for v in variables:
        if DESIGNED_FIELDS.match(v.field):
            raise DesignError(v.field, "the synthesis designs every joint's modulus (and its infill) already; "
                                       "vary routing, rest curvature or geometry")
    return field_space(doc, variables, levels=True)
