"""Space files: a design space to explore, in TOML (format in ``docs/space-file.md``).

```toml
design = "paper_power"          # a design file (relative to this file) or a built-in name
finger = "left"                 # optional: close one finger; default every finger
sampling = "random"             # grid | random | sobol (seeded)
samples = 100000                # designs (grid: the largest grid of at most this many)
seed = 0
# chunk_size = 4096             # optional: designs per chunk (default from the sample count)
# catalogue = "my_tpu.toml"     # optional: the infill catalogue of materials.<name>.infill
[[variables]]
field = "materials.tpu_622.youngs_modulus"
range = [1.0e6, 8.0e6]
scale = "log"                   # or "linear"
[[variables]]
field = "fingers[*].tendon_offset"
values = [0.004, 0.005, 0.006]
[behaviour]
tension_max = 20.0              # N
steps = 20
# metrics = [...]               # optional; default: softrigid.analysis.exploration.METRICS
# contact = true                # default: closings with contact; false: contact-free (the old exploration)
[figures]                       # optional
# scatter = ["meeting_tension", "meeting_height", "left.curl"]
# pareto = { x = "meeting_tension", y = "meeting_height", goals = ["min", "max"] }
```
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field as dataclass_field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping, Optional, Union

import numpy as np

from ..analysis.exploration import GRASP_METRIC, METRICS, Behaviour
from ..design.catalogue import SAMPLE_CATALOGUE
from ..design.explore import SAMPLINGS, default_chunk_size, grid_points, unit_points
from ..errors import DesignError
from ..mechanics.chain import Chain
from ..model import Gripper
from ..model.scene import Scene
from ._fields import check_keys, kind, read_toml, require
from .catalogue import load_catalogue
from .variables import DesignDocument, Variable, parse_field

__all__ = ["Space", "load_space", "parse_space", "resolve_space_path"]

_TOP = {"design", "finger", "sampling", "samples", "seed", "chunk_size", "catalogue", "variables", "behaviour",
        "figures", "description"}
MAX_SAMPLES = 10**9


@dataclass(frozen=True, eq=False)
class Space:
    """A design space: a design, variables, a sampling and a behaviour (see the module docstring).

    Attributes:
        document: the design's document (field paths address it).
        variables: the variables, in file order (later ones win where they overlap).
        sampling: ``"grid"``, ``"random"`` or ``"sobol"``.
        samples: the requested number of designs (grid: an upper bound).
        seed: of the random and sobol samplings.
        finger: the finger to close, or None for every finger.
        behaviour: the closing sweep and its metrics.
        chunk_size: designs per chunk of the results.
        scatter: metric columns of the scatter-matrix figure (empty: chosen from the metrics).
        pareto: ``(x, y, (goal_x, goal_y))`` metric columns of the Pareto figure, or None.
        scene: the objects, contact law and motor of the opt-in ``"grasp"`` metric (its design is
            replaced by each design of the space), or None.
        tables: the file's tables as read (for the fingerprint).
        source: where it came from.
    """

    document: DesignDocument
    variables: tuple[Variable, ...]
    sampling: str = "random"
    samples: int = 1000
    seed: int = 0
    finger: Optional[str] = None
    behaviour: Behaviour = Behaviour()
    chunk_size: int = 0
    scatter: tuple[str, ...] = ()
    pareto: Optional[tuple[str, str, tuple[str, str]]] = None
    scene: Optional[Scene] = None
    tables: Mapping[str, Any] = dataclass_field(default_factory=dict)
    source: str = "<space>"

    def __post_init__(self) -> None:
        if self.sampling not in SAMPLINGS:
            raise DesignError("sampling", f"must be one of {', '.join(SAMPLINGS)}, got {self.sampling!r}")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or not 1 <= self.samples <= MAX_SAMPLES:
            raise DesignError("samples", f"must be a whole number from 1 to {MAX_SAMPLES:.0e}, got {self.samples!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise DesignError("seed", f"must be a whole number >= 0, got {self.seed!r}")
        if not self.variables:
            raise DesignError("variables", "give at least one variable ([[variables]] with field and range or values)")
        fields = [v.field for v in self.variables]
        for i, f in enumerate(fields):
            if f in fields[:i]:
                raise DesignError(f"variables[{i}].field", f"{f} is already a variable")
        gripper = self.document.gripper()
        if self.finger is not None:
            gripper.finger(self.finger)  # a DesignError naming the fingers
        self.document.check(self.variables)  # bad paths and refused values, by name
        if GRASP_METRIC in self.behaviour.metrics and self.scene is None:
            raise DesignError("behaviour.scene", "the grasp metric needs a scene (its objects, contact and motor)")
        if self.sampling == "grid" and self.sampling_levels is None:
            raise DesignError("samples", f"a grid of these variables needs at least {self._grid_minimum} designs "
                                         f"(2 levels per range), got {self.samples}")
        if self.chunk_size == 0:
            object.__setattr__(self, "chunk_size", default_chunk_size(self.design_count))
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, int) or self.chunk_size < 1:
            raise DesignError("chunk_size", f"must be a whole number >= 1, got {self.chunk_size!r}")

    # --- sampling --------------------------------------------------------------------
    @property
    def fields(self) -> tuple[str, ...]:
        """The variables' field paths, in order (the result columns)."""
        return tuple(v.field for v in self.variables)

    @property
    def _grid_minimum(self) -> int:
        return int(np.prod([2 if v.values is None else len(v.values) for v in self.variables], dtype=np.int64))

    @cached_property
    def sampling_levels(self) -> Optional[tuple[np.ndarray, ...]]:
        """Grid levels of each variable (grid sampling): a list's values, or ``n`` points per range
        with ``n`` the largest that keeps the grid within ``samples``; None if even 2 do not."""
        if self.sampling != "grid":
            return None
        fixed = int(np.prod([len(v.values) for v in self.variables if v.values is not None], dtype=np.int64))
        ranges = sum(v.values is None for v in self.variables)
        if fixed > self.samples:
            return None
        n = 0
        if ranges:
            n = int(math.floor((self.samples / fixed) ** (1.0 / ranges) + 1e-9))
            while n > 2 and fixed * n ** ranges > self.samples:
                n -= 1
            if n < 2 or fixed * n ** ranges > self.samples:
                return None
        return tuple(v.grid(n) for v in self.variables)

    @property
    def design_count(self) -> int:
        """Number of designs (ids ``0 .. design_count - 1``)."""
        if self.sampling == "grid":
            return int(np.prod([len(x) for x in self.sampling_levels], dtype=np.int64))
        return self.samples

    def values(self, start: int, stop: int) -> np.ndarray:
        """(stop - start, d) the variables' values of designs ``start .. stop - 1``."""
        if not 0 <= start <= stop <= self.design_count:
            raise DesignError("design_id", f"range {start}..{stop} is outside 0..{self.design_count}")
        if self.sampling == "grid":
            return grid_points(self.sampling_levels, start, stop)
        u = unit_points(self.sampling, self.seed, len(self.variables), start, stop)
        return np.stack([v.at(u[:, j]) for j, v in enumerate(self.variables)], axis=-1)

    # --- the model of a design -------------------------------------------------------------
    @cached_property
    def base(self) -> tuple[Gripper, tuple[Chain, ...]]:
        """(gripper, chains) of the design's own values."""
        g = self.document.gripper()
        return g, tuple(Chain.from_finger(f) for f in g.fingers)

    def gripper_for(self, assignments: Mapping[str, float]) -> Gripper:
        """The validated gripper with ``{field: value}`` set (a DesignError naming the field)."""
        return self.document.assign(assignments).gripper()

    @cached_property
    def modulus_targets(self) -> tuple[Optional[tuple[tuple[int, int], ...]], ...]:
        """Per variable, the joints ``(finger index, module index)`` whose nominal value (Young's
        modulus, or a revolute joint's spring rate) it sets and nothing else; None for a variable
        that changes anything else (the layout: built in full per combination).

        A material's ``youngs_modulus`` (or ``infill``) is a modulus variable when the material
        gives a Poisson ratio (then the shear modulus follows E and every entry of the joints'
        stiffness scales with it) and only soft joints use it."""
        gripper = self.base[0]
        out = []
        for v in self.variables:
            paths = self.document.resolve(v.field)
            joints = []
            for path in paths:
                hit = self._modulus_joints(gripper, path)
                if hit is None:
                    joints = None
                    break
                joints += hit
            out.append(None if joints is None or not joints else tuple(sorted(set(joints))))
        return tuple(out)

    def _modulus_joints(self, gripper: Gripper, path: tuple) -> Optional[list[tuple[int, int]]]:
        tables = self.document.tables
        if len(path) == 3 and path[0] == "materials" and path[2] == "youngs_modulus":
            if "shear_modulus" in tables["materials"][path[1]]:
                return None
            return [(f, m) for f, finger in enumerate(gripper.fingers) for m, mod in enumerate(finger.modules)
                    if mod.joint.nominal_quantity == "youngs_modulus" and mod.joint.material.name == path[1]]
        if len(path) == 3 and path[0] == "joints" and path[2] == "stiffness":
            return [(f, m) for f, finger in enumerate(gripper.fingers) for m, mod in enumerate(finger.modules)
                    if mod.joint.kind == "revolute" and mod.joint.name == path[1]]
        return None

    def modulus_values(self, j: int, values: np.ndarray) -> np.ndarray:
        """Variable ``j``'s values as joint nominal values: an infill setting through the
        catalogue (Pa), a modulus or spring rate as it is."""
        keys = parse_field(self.variables[j].field)
        if len(keys) == 3 and keys[0] == "materials" and keys[2] == "infill":
            return np.asarray(self.document.catalogue.modulus(values), dtype=float)
        return np.asarray(values, dtype=float)

    # --- identity ------------------------------------------------------------------------
    @cached_property
    def fingerprint(self) -> str:
        """SHA-256 of what the results depend on: the space's tables (figures aside), the design's
        tables, the catalogue and the softrigid version."""
        from .. import __version__

        space = {k: v for k, v in self.tables.items() if k not in ("figures", "description")}
        cat = self.document.catalogue
        data = {"space": space, "design": self.document.tables, "softrigid": __version__,
                "resolved": {"sampling": self.sampling, "samples": self.samples, "seed": self.seed,
                             "finger": self.finger, "chunk_size": self.chunk_size,
                             "variables": [[v.field, v.low, v.high, v.values, v.scale] for v in self.variables],
                             "behaviour": [self.behaviour.tension_max, self.behaviour.steps,
                                           list(self.behaviour.metrics), self.behaviour.contact]},
                "catalogue": [cat.setting.tolist(), cat.youngs_modulus.tolist()],
                "scene": None if self.scene is None else repr((self.scene.objects, self.scene.contact, self.scene.motor))}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()

    def manifest(self) -> dict:
        """What a results folder records of its space (a rerun must match it)."""
        return {"fingerprint": self.fingerprint, "designs": self.design_count, "chunk_size": self.chunk_size,
                "sampling": self.sampling, "seed": self.seed, "variables": list(self.fields),
                "design": self.document.source, "space": self.source, "contact": self.behaviour.contact}

    def without_contact(self) -> "Space":
        """This space closed contact-free (``behaviour.contact = false``: ``explore --no-contact``)."""
        return replace(self, behaviour=replace(self.behaviour, contact=False),
                       tables={**self.tables, "behaviour": {**self.tables.get("behaviour", {}), "contact": False}})


def resolve_space_path(space: Union[str, Path]) -> Path:
    """A space file path, or the path of a built-in space by name."""
    from ..examples import resolve

    return resolve(space, "spaces", "space file")


def load_space(space: Union[str, Path]) -> Space:
    """Read and check a space file (or a built-in space by name)."""
    path = resolve_space_path(space)
    return parse_space(read_toml(path), path.parent, str(path))


def _whole(t: Mapping, key: str, default: int) -> int:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise DesignError(key, f"must be a whole number, got {kind(v)}")
    return v


def parse_space(data: Mapping[str, Any], folder: Union[str, Path] = ".", source: str = "<space>") -> Space:
    """A :class:`Space` from the tables of a space file; relative paths are from ``folder``."""
    check_keys(data, _TOP, "")
    design = require(data, "design", "")
    if not isinstance(design, str):
        raise DesignError("design", f"must be a design file or a built-in design name, got {kind(design)}")
    catalogue = SAMPLE_CATALOGUE
    if "catalogue" in data:
        if not isinstance(data["catalogue"], str):
            raise DesignError("catalogue", f"must be a catalogue file, got {kind(data['catalogue'])}")
        catalogue = load_catalogue(Path(folder) / data["catalogue"])
    local = Path(folder) / design
    try:
        document = DesignDocument.load(local if local.exists() else design, catalogue)
    except DesignError as err:
        raise DesignError("design", f"{design}: {err}") from None
    variables = data.get("variables")
    if not isinstance(variables, list) or not variables:
        raise DesignError("variables", "give at least one [[variables]] table (field and range or values)")
    parsed = tuple(Variable.from_table(t, f"variables[{i}]") for i, t in enumerate(variables))
    b = data.get("behaviour", {})
    check_keys(b, {"tension_max", "steps", "metrics", "scene", "contact"}, "behaviour")
    scene = None
    if "scene" in b:
        from .scene import load_scene

        if not isinstance(b["scene"], str):
            raise DesignError("behaviour.scene", f"must be a scene file or a built-in scene name, got {kind(b['scene'])}")
        local = Path(folder) / b["scene"]
        try:
            scene = load_scene(local if local.exists() else b["scene"], check_start=False)
        except DesignError as err:
            raise DesignError("behaviour.scene", f"{b['scene']}: {err}") from None
    metrics = b.get("metrics", list(METRICS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise DesignError("behaviour.metrics", f"must be a list of metric names, got {kind(metrics)}")
    behaviour = Behaviour(b.get("tension_max", 20.0), b.get("steps", 20), tuple(metrics), b.get("contact", True))
    finger = data.get("finger")
    if finger is not None and not isinstance(finger, str):
        raise DesignError("finger", f"must be a finger name, got {kind(finger)}")
    sampling = data.get("sampling", "random")
    if not isinstance(sampling, str):
        raise DesignError("sampling", f"must be one of {', '.join(SAMPLINGS)}, got {kind(sampling)}")
    figures = data.get("figures", {})
    check_keys(figures, {"scatter", "pareto"}, "figures")
    scatter = figures.get("scatter", [])
    if not isinstance(scatter, list) or not all(isinstance(s, str) for s in scatter):
        raise DesignError("figures.scatter", "must be a list of metric column names")
    pareto = None
    if "pareto" in figures:
        p = check_keys(figures["pareto"], {"x", "y", "goals"}, "figures.pareto")
        x, y = require(p, "x", "figures.pareto"), require(p, "y", "figures.pareto")
        goals = p.get("goals", ["min", "min"])
        if not isinstance(x, str) or not isinstance(y, str):
            raise DesignError("figures.pareto", "x and y must be metric column names")
        if not isinstance(goals, list) or len(goals) != 2 or any(g not in ("min", "max") for g in goals):
            raise DesignError("figures.pareto.goals", f"must be two of \"min\" or \"max\", got {goals!r}")
        pareto = (x, y, (goals[0], goals[1]))
    return Space(document, parsed, sampling, _whole(data, "samples", 1000), _whole(data, "seed", 0), finger, behaviour,
                 _whole(data, "chunk_size", 0), tuple(scatter), pareto, scene, dict(data), source)
