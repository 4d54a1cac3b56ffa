"""Built-in design files (the paper's two-finger gripper in its two configurations), design targets, scenes
and (synthetic) measurement files."""

from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).parent


def example_names() -> list[str]:
    """Names of the built-in design files (without ``.toml``)."""
    return sorted(p.stem for p in _HERE.glob("*.toml"))


def example_path(name: str) -> Path:
    """Path of a built-in design file."""
    path = _HERE / f"{name}.toml"
    if not path.exists():
        raise FileNotFoundError(f"no built-in example {name!r}; available: {', '.join(example_names())}")
    return path


def _names(folder: str, suffix: str = ".toml") -> list[str]:
    return sorted(p.stem for p in (_HERE / folder).glob(f"*{suffix}"))


def resolve(value, folder: str, what: str, suffix: str = ".toml") -> Path:
    """The file ``value`` names: an existing path as given (its reader says what is wrong with a
    folder), else the built-in file of that name in ``folder`` (``""``: the built-in designs); a
    DesignError listing them if neither."""
    path = Path(value)
    if path.exists():
        return path
    return _path(folder, str(value), what, suffix)


def _path(folder: str, name: str, what: str, suffix: str = ".toml") -> Path:
    path = _HERE / folder / f"{name}{suffix}"
    if not path.exists():
        from ..errors import DesignError

        raise DesignError("", f"no {what} {name!r} (built-in {what}s: {', '.join(_names(folder, suffix))})")
    return path


def target_names() -> list[str]:
    """Names of the built-in design-target files."""
    return _names("targets")


def target_path(name: str) -> Path:
    """Path of a built-in target file (``paper_power_target``, ``paper_pinch_target``)."""
    return _path("targets", name, "target file")


def scene_names() -> list[str]:
    """Names of the built-in scene files (``paper_power_cylinder``, ``paper_pinch_cube``)."""
    return _names("scenes")


def scene_path(name: str) -> Path:
    """Path of a built-in scene file; its designs are in ``scenes/designs/``."""
    return _path("scenes", name, "scene")


def measurement_names() -> list[str]:
    """Names of the built-in measurement files (CSV; SYNTHETIC, made by the model: see their comments)."""
    return _names("measurements", ".csv")


def measurement_path(name: str) -> Path:
    """Path of a built-in measurement file (``paper_power_camera``, ``tpu_tensile``, ``tpu_bending``)."""
    return _path("measurements", name, "measurement file", ".csv")


def space_names() -> list[str]:
    """Names of the built-in design-space files (``softrigid explore``)."""
    return _names("spaces")


def space_path(name: str) -> Path:
    """Path of a built-in space file."""
    return _path("spaces", name, "space file")
