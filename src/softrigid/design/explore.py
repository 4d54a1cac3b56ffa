"""Design-space exploration: sampling by design id, evaluation of a chunk, the chunk store.

A *space* (read by :mod:`softrigid.io.space`) names a design, variables (design fields with a
range or a list of values), a sampling and a behaviour (a closing sweep and its metrics,
:mod:`softrigid.analysis.exploration`). Design ``i`` (``design_id``, 0-based) has its values
from ``i`` alone, never from a worker or a chunk:

* ``grid``: the Cartesian product of the variables' levels, the last variable fastest;
* ``random``: uniform unit coordinates from numpy's counter-based Philox generator keyed by the
  seed, design ``i`` drawing counter blocks ``i * ceil(d / 4)`` on (4 draws per block);
* ``sobol``: scipy's scrambled Sobol' sequence seeded by the seed, point ``i``
  (``fast_forward``); balanced for sample counts that are powers of two.

A variable maps a unit coordinate to its value (``Variable.at``: linear or log range, or a list).

Evaluation of a chunk of designs ``[start, stop)`` (:func:`evaluate_chunk`): designs that differ
only in *modulus variables* (a material's Young's modulus or infill, a revolute joint's spring
rate: each scales the stiffness rows of the modules using it) share one compiled chain and are
solved in one batch with per-design joint values (one ``sweeps.sweep_designs`` call per finger,
:func:`softrigid.analysis.exploration.sweep_batch`); any other variable changes the layout, and
each distinct combination of such values is built in full (design document -> validated gripper
-> chains of its fingers). A combination the design refuses marks its designs ``invalid`` with
the reason. Every finger is swept (the others are bodies of a finger's closing); along the free
paths the posed bodies are checked for contact, and with ``behaviour.contact`` the designs that
touch are closed again by the contact solver
(:mod:`softrigid.analysis.exploration_contact`).

The chunk store (:class:`ChunkStore`) keeps one Parquet file per finished chunk, named by its
design-id range and written atomically (a temporary name, then a rename), next to a manifest of
the space; a rerun skips finished chunks and refuses a folder holding another space's results.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Optional, Protocol, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from ..analysis.exploration import GRASP_METRIC, Behaviour, closing_metrics, free_sweeps, grasp_metrics, metric_columns
from ..analysis.exploration_contact import CONTACT_COLUMNS, contact_metrics
from ..errors import DesignError, MissingDependencyError, OutputError
from ..mechanics.chain import Chain
from ..model import Gripper
from ..model.scene import Scene, check_clear

Array = NDArray[np.float64]

SAMPLINGS = ("grid", "random", "sobol")
CHUNK_FILE = re.compile(r"designs-(\d{12})-(\d{12})\.parquet$")
INVALID = "invalid"
"""Column holding why the design refused a design's values (null for valid designs)."""
DESIGN_ID = "design_id"


# ----------------------------------------------------------------------------- sampling
def unit_points(sampling: str, seed: int, dims: int, start: int, stop: int) -> Array:
    """(stop - start, dims) unit coordinates in [0, 1) of designs ``start .. stop - 1``, for
    ``"random"`` or ``"sobol"`` sampling; each row depends only on its design id and the seed."""
    count = stop - start
    if sampling == "random":
        blocks = -(-dims // 4)
        gen = np.random.Philox(key=int(seed)).advance(int(start) * blocks)
        return np.random.Generator(gen).random((count, 4 * blocks))[:, :dims]
    if sampling == "sobol":
        from scipy.stats import qmc

        import warnings

        engine = qmc.Sobol(dims, scramble=True, seed=int(seed))
        if start:
            engine.fast_forward(int(start))
        with warnings.catch_warnings():  # a chunk is any part of the sequence; balance is the whole's
            warnings.filterwarnings("ignore", "The balance properties", UserWarning)
            return engine.random(count)
    raise DesignError("sampling", f"unknown sampling {sampling!r}; use {', '.join(SAMPLINGS)}")


def grid_points(levels: Sequence[Array], start: int, stop: int) -> Array:
    """(stop - start, d) values of grid designs ``start .. stop - 1``: the Cartesian product of
    ``levels`` (d arrays), the last variable varying fastest."""
    ids = np.arange(start, stop, dtype=np.int64)
    out = np.empty((len(ids), len(levels)))
    for j in range(len(levels) - 1, -1, -1):
        n = len(levels[j])
        out[:, j] = np.asarray(levels[j], dtype=float)[ids % n]
        ids = ids // n
    return out


def chunk_ranges(count: int, chunk_size: int) -> list[tuple[int, int]]:
    """Design-id ranges ``[(start, stop), ...]`` of ``chunk_size`` designs (the last shorter)."""
    return [(a, min(a + chunk_size, count)) for a in range(0, count, chunk_size)]


def default_chunk_size(count: int) -> int:
    """Designs per chunk for ``count`` designs: 4096 (a few seconds of work on one core, so that
    scheduling and a Parquet write, ~10-50 ms, stay well under 5 % of it), fewer for small runs
    (at least 8 chunks, at least 16 designs each)."""
    return int(max(16, min(4096, -(-count // 8))))


# ----------------------------------------------------------------------------- evaluation
class ExplorationSpace(Protocol):
    """What :func:`evaluate_chunk` needs of a space (:class:`softrigid.io.space.Space`)."""

    behaviour: Behaviour
    finger: Optional[str]
    scene: Optional[Scene]  # the objects, contact law and motor of the "grasp" metric

    @property
    def fields(self) -> tuple[str, ...]: ...  # the variables' field paths, in order

    @property
    def modulus_targets(self) -> tuple[Optional[tuple[tuple[int, int], ...]], ...]: ...
    # per variable: the (finger, module) joints whose nominal value it sets, or None (a layout variable)

    def modulus_values(self, j: int, values: Array) -> Array: ...  # variable j's values as moduli (Pa)

    def values(self, start: int, stop: int) -> Array: ...  # (B, d) variable values of designs

    def gripper_for(self, assignments: Mapping[str, float]) -> Gripper: ...  # a validated gripper

    @property
    def fingerprint(self) -> str: ...  # a hash of the space and its design

    @property
    def base(self) -> tuple: ...  # (gripper, chains) of the design's own values


_CHAINS: dict[tuple, Any] = {}
_CHAINS_MAX = 256


def _compiled(space: ExplorationSpace, key: tuple, assignments: Mapping[str, float]):
    """(gripper, chains) of a layout combination, cached per process: every finger's chain (the
    other fingers are bodies of a finger's closing, and their free paths are checked for contact
    with it)."""
    k = (space.fingerprint, key)
    hit = _CHAINS.get(k)
    if hit is None:
        gripper = space.gripper_for(assignments)
        hit = (gripper, tuple(Chain.from_finger(f) for f in gripper.fingers))
        if len(_CHAINS) >= _CHAINS_MAX:
            _CHAINS.pop(next(iter(_CHAINS)))
        _CHAINS[k] = hit
    return hit


def _empty_columns(names: Sequence[str], size: int, path_width: int) -> dict[str, np.ndarray]:
    out = {}
    for n in names:
        if n.endswith(".tip_path"):
            out[n] = np.full((size, path_width), np.nan)
        elif n in ("converged", "grasp_converged", "physical") or n.endswith(".converged") or n.endswith(".stable"):
            out[n] = np.zeros(size, dtype=bool)
        elif n == "contact_bodies":
            out[n] = np.full(size, None, dtype=object)
        else:
            out[n] = np.full(size, np.nan)
    return out


CONTACT_SECONDS = [0.0, 0.0]
"""CPU seconds this process has spent checking free paths for contact and in the contact solver's
closings (the run's contact share of its CPU seconds, ``summary.json`` ``run``)."""


def _columns(space: ExplorationSpace, selected, all_chains) -> list[str]:
    names = metric_columns(selected, all_chains, space.behaviour)
    return names[:-1] + list(CONTACT_COLUMNS) + names[-1:]


def evaluate_chunk(space: ExplorationSpace, start: int, stop: int, threads: Optional[int] = 1) -> dict[str, np.ndarray]:
    """The result columns of designs ``start .. stop - 1``: ``design_id``, one column per variable
    (its field path), the metric columns (:func:`softrigid.analysis.exploration.closing_metrics`,
    with contact :func:`softrigid.analysis.exploration_contact.contact_metrics`) and ``invalid`` (why the design refused the values; None for valid designs). ``threads``: of
    the sweeps (1: a worker is one core; None: the machine's cores).

    A design's numbers depend on its id alone, not on the chunk (see the module docstring)."""
    values = space.values(start, stop)
    size = values.shape[0]
    fields = space.fields
    targets = space.modulus_targets
    layout = [j for j, t in enumerate(targets) if t is None]
    moduli = [j for j, t in enumerate(targets) if t is not None]
    keys, inverse = np.unique(values[:, layout], axis=0, return_inverse=True) if layout else \
        (np.zeros((1, 0)), np.zeros(size, dtype=np.int64))
    inverse = np.asarray(inverse).reshape(-1)
    columns: dict[str, np.ndarray] = {DESIGN_ID: np.arange(start, stop, dtype=np.int64)}
    for j, f in enumerate(fields):
        columns[f] = values[:, j].copy()
    invalid = np.full(size, None, dtype=object)
    metrics: Optional[dict[str, np.ndarray]] = None
    width = (space.behaviour.steps + 1) * 3
    for g, key in enumerate(keys):
        rows = np.flatnonzero(inverse == g)
        assignments = {fields[j]: float(v) for j, v in zip(layout, key)}
        try:
            gripper, chains = _compiled(space, tuple(float(v) for v in key), assignments)
        except DesignError as err:
            invalid[rows] = str(err)
            continue
        grasping = GRASP_METRIC in space.behaviour.metrics
        if grasping:
            try:
                check_clear(Scene(gripper, space.scene.objects, space.scene.contact, space.scene.motor))
            except DesignError as err:
                invalid[rows] = f"behaviour.scene: {err}"
                continue
        joint_values = []  # (rows, n_modules) of every finger
        for f, finger in enumerate(gripper.fingers):
            nominal = [m.joint.nominal_value for m in finger.modules]  # Chain.nominal_joint_values
            jv = np.repeat(np.asarray(nominal, dtype=float)[None, :], len(rows), axis=0)
            for j in moduli:
                mod = space.modulus_values(j, values[rows, j])
                for finger_index, module in targets[j]:
                    if finger_index == f:
                        jv[:, module] = mod
            joint_values.append(jv)
        chosen = [f for f, finger in enumerate(gripper.fingers) if space.finger in (None, finger.name)]
        gravity = np.asarray(gripper.gravity)
        sweeps = free_sweeps(chains, space.behaviour, gravity, joint_values, threads)
        free = closing_metrics([sweeps[f] for f in chosen], gripper.fingers, space.behaviour, gravity,
                               [joint_values[f] for f in chosen], len(rows))
        got, checking, spent = contact_metrics(gripper, chains, chosen, space.behaviour, joint_values, sweeps, free,
                                               len(rows))
        CONTACT_SECONDS[0] += checking
        CONTACT_SECONDS[1] += spent
        if metrics is None:
            metrics = _empty_columns(_columns(space, [chains[f] for f in chosen], gripper.fingers), size, width)
        for name, col in got.items():
            metrics[name][rows] = col
        if grasping:
            for k, r in enumerate(rows):  # one contact solve per design (~1 s each)
                fingers = tuple(f.with_joint_stiffness(jv[k]) for f, jv in zip(gripper.fingers, joint_values))
                scene = Scene(replace(gripper, fingers=fingers), space.scene.objects, space.scene.contact,
                              space.scene.motor)
                for name, value in grasp_metrics(scene, space.behaviour.tension_max, space.behaviour.steps).items():
                    metrics[name][r] = value
    if metrics is None:  # every design refused: the columns of the base design, empty
        gripper, chains = space.base
        selected = [c for c in chains if space.finger is None or c.finger.name == space.finger]
        metrics = _empty_columns(_columns(space, selected, chains), size, width)
    columns.update(metrics)
    columns[INVALID] = invalid
    return columns


# ----------------------------------------------------------------------------- Pareto front
def pareto_front(x: Array, y: Array, goals: Sequence[str] = ("min", "min")) -> np.ndarray:
    """Indices of the non-dominated points of (x, y) (NaN points left out), sorted by x.

    ``goals``: ``"min"`` or ``"max"`` per axis. A point is dominated when another is at least as
    good on both axes and better on one."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    sx = 1.0 if goals[0] == "min" else -1.0
    sy = 1.0 if goals[1] == "min" else -1.0
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    a, b = sx * x[ok], sy * y[ok]
    order = np.lexsort((b, a))  # by a, then by b
    front, best = [], np.inf
    for i in order:
        if b[i] < best:
            if front and a[front[-1]] == a[i]:  # pragma: no cover - lexsort puts the best b first
                continue
            front.append(i)
            best = b[i]
    return ok[np.asarray(front, dtype=np.int64)]


# ----------------------------------------------------------------------------- the store
def require_arrow() -> None:
    """Raise the MissingDependencyError of pyarrow before any work is done."""
    _arrow()


def _arrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise MissingDependencyError("pyarrow", "pip install 'softrigid[explore]'", "softrigid explore") from None
    return pa, pq


def to_table(columns: Mapping[str, np.ndarray]):
    """A pyarrow Table of result columns ((B,) arrays; (B, w) arrays as fixed-size lists)."""
    pa, _ = _arrow()
    arrays, names = [], []
    for name, col in columns.items():
        col = np.asarray(col)
        if col.ndim == 2:
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(col.reshape(-1), pa.float64()), col.shape[1]))
        elif col.dtype == object:
            arrays.append(pa.array(list(col), pa.string()))
        else:
            arrays.append(pa.array(col))
        names.append(name)
    return pa.table(arrays, names=names)


@dataclass(frozen=True)
class ChunkStore:
    """The results folder of one space: ``manifest.json`` and ``chunks/designs-A-B.parquet``
    (designs ``A .. B - 1``, ids zero-padded to 12 digits), a Parquet dataset.

    Build it with :meth:`open`."""

    folder: Path

    @property
    def chunks(self) -> Path:
        return self.folder / "chunks"

    @classmethod
    def open(cls, folder: Union[str, Path], manifest: Mapping[str, Any]) -> "ChunkStore":
        """The store in ``folder`` (made if needed) for a space of this ``manifest``.

        Raises:
            DesignError: field ``out``, when the folder holds the results of another space.
            OutputError: when the folder cannot be made or written.
        """
        folder = Path(folder)
        store = cls(folder)
        try:
            if folder.exists() and not folder.is_dir():
                raise OutputError(folder, "is a file, not a folder")
            store.chunks.mkdir(parents=True, exist_ok=True)
            path = folder / "manifest.json"
            if path.exists():
                try:
                    old = json.loads(path.read_text(encoding="utf-8"))
                except (ValueError, UnicodeDecodeError):
                    old = None
                if old != json.loads(json.dumps(dict(manifest))):
                    what = "another space" if not isinstance(old, dict) else \
                        ", ".join(k for k in sorted(set(old) | set(manifest)) if old.get(k) != manifest.get(k))
                    raise DesignError("out", f"{folder} holds the results of another exploration (differs in: "
                                             f"{what}); choose another folder or delete it")
            else:
                store._atomic_text(path, json.dumps(dict(manifest), indent=2, sort_keys=True))
            for stale in store.chunks.glob("*.tmp"):  # a write cut short by a killed run
                stale.unlink()
        except OutputError:
            raise
        except OSError as err:
            raise OutputError(getattr(err, "filename", None) or folder, err.strerror or str(err)) from None
        return store

    def _atomic_text(self, path: Path, text: str) -> None:
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)

    def finished(self) -> set[tuple[int, int]]:
        """The design-id ranges of the chunks on disk."""
        out = set()
        for p in self.chunks.iterdir():
            m = CHUNK_FILE.match(p.name)
            if m:
                out.add((int(m.group(1)), int(m.group(2))))
        return out

    def path(self, start: int, stop: int) -> Path:
        return self.chunks / f"designs-{start:012d}-{stop:012d}.parquet"

    def write(self, start: int, stop: int, columns: Mapping[str, np.ndarray]) -> Path:
        """Write a chunk atomically (a temporary file, flushed, then renamed)."""
        _, pq = _arrow()
        final = self.path(start, stop)
        tmp = final.with_name(final.name + f".{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as fh:
                pq.write_table(to_table(columns), fh, compression="zstd")
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except OSError as err:
            raise OutputError(final, err.strerror or str(err)) from None
        return final

    def table(self, count: Optional[int] = None, columns: Optional[Sequence[str]] = None):
        """Every finished chunk as one pyarrow Table sorted by ``design_id`` (only ``columns``, if given).

        With ``count``: check that the chunks hold designs ``0 .. count - 1`` once each."""
        pa, pq = _arrow()
        ranges = sorted(self.finished())
        if count is not None:
            at = 0
            for a, b in ranges:
                if a != at:
                    raise OutputError(self.chunks, f"designs {at}..{a - 1} are missing")
                at = b
            if at != count:
                raise OutputError(self.chunks, f"designs {at}..{count - 1} are missing")
        tables = [pq.read_table(self.path(a, b), columns=None if columns is None else list(columns))
                  for a, b in ranges]
        return pa.concat_tables(tables) if tables else None
