"""Built-in design files (the paper's two-finger gripper in its two configurations), design targets and scenes."""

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


def target_names() -> list[str]:
    """Names of the built-in design-target files."""
    return sorted(p.stem for p in (_HERE / "targets").glob("*.toml"))


def target_path(name: str) -> Path:
    """Path of a built-in target file (``paper_power_target``, ``paper_pinch_target``)."""
    path = _HERE / "targets" / f"{name}.toml"
    if not path.exists():
        from ..errors import DesignError

        raise DesignError("", f"no target file {name!r} (built-in targets: {', '.join(target_names())})")
    return path


def scene_names() -> list[str]:
    """Names of the built-in scene files (``paper_power_cylinder``, ``paper_pinch_cube``)."""
    return sorted(p.stem for p in (_HERE / "scenes").glob("*.toml"))


def scene_path(name: str) -> Path:
    """Path of a built-in scene file; its designs are in ``scenes/designs/``."""
    path = _HERE / "scenes" / f"{name}.toml"
    if not path.exists():
        from ..errors import DesignError

        raise DesignError("", f"no built-in scene {name!r} (built-in scenes: {', '.join(scene_names())})")
    return path
