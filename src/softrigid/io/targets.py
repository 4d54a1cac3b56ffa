"""Target files: what a finger design should do, in TOML (format: :mod:`softrigid.design.targets`).

A target file names its base design (``design = "paper_power"`` or a design file, relative
to the target file's folder if it is there) and lists the targets; reading it loads that
design (:func:`softrigid.io.design.load_design`) and hands both to
:meth:`softrigid.design.targets.DesignProblem.from_dict`. Errors name the field.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Mapping, Union

from ..design.targets import DesignProblem, check_target_keys
from ..errors import DesignError
from .design import load_design

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_targets", "parse_targets", "resolve_target_path"]


def resolve_target_path(target: Union[str, Path]) -> Path:
    """A target file path, or the path of a built-in target given by name
    (``paper_power_target``, ``paper_pinch_target``)."""
    from ..examples import target_path

    return Path(target) if Path(target).exists() else target_path(str(target))


def parse_targets(data: Mapping[str, Any], source: str = "<targets>") -> DesignProblem:
    """The design problem of a target file's contents; ``source`` is the file's path (its
    folder is searched for the base design)."""
    check_target_keys(data)
    if "design" not in data:
        raise DesignError("design", "is required: the base design file (or built-in example) to design")
    design = data["design"]
    beside = Path(source).parent / design if source else None
    base = beside if beside is not None and not Path(design).exists() and beside.exists() else design
    return DesignProblem.from_dict(load_design(str(base)), data, source)


def load_targets(path: Union[str, Path]) -> DesignProblem:
    """Read and check a target file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as err:
        raise DesignError("", f"cannot read {path}: {err}") from None
    except tomllib.TOMLDecodeError as err:
        raise DesignError("", f"{path} is not valid TOML: {err}") from None
    return parse_targets(data, str(path))
