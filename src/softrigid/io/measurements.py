"""Measurement files (CSV): fingertip positions for ``softrigid calibrate``, material tests for
``softrigid catalogue fit``. Errors name the file, the row (the line number, the header being
line 1) and the column.

Fingertip positions (one point a row; lines starting with ``#`` are comments)::

    finger,tension,x,y,z          # names the design's fingers; N; m, palm frame
    left,4.0,-0.02656,0.10248,0.0

A coordinate column may be missing (a camera in the gripper plane gives no ``z``), or a cell
empty (that coordinate not measured at that point). Optional ``fx,fy,fz`` columns give a dead
force (N, palm frame) on the fingertip during the measurement: force-deflection points.

Material tests: ``tensile`` ``infill,strain,stress`` (strain dimensionless, stress Pa) or
``bending`` (three-point) ``infill,span,width,thickness,force,deflection`` (m, N); the first
column may be named ``setting`` (or the catalogue's setting name) instead of ``infill``.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Sequence, Union

import numpy as np

from ..design.calibration import Measurements
from ..errors import DesignError

__all__ = ["read_measurements", "parse_measurements", "read_material_tests", "resolve_measurement_path", "TEST_COLUMNS"]

POSITION_COLUMNS = ("x", "y", "z")
FORCE_COLUMNS = ("fx", "fy", "fz")
TEST_COLUMNS = {"tensile": ("strain", "stress"), "bending": ("span", "width", "thickness", "force", "deflection")}
SETTING_COLUMNS = ("infill", "setting")


def _rows(text: str, source: str) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header and ``(line number, cells)`` of the data rows (comments and blank lines skipped)."""
    lines = []
    for n, line in enumerate(io.StringIO(text), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            lines.append((n, line))
    if not lines:
        raise DesignError(source, "is empty: it needs a header row and data rows")
    parsed = list(csv.reader([line for _, line in lines], skipinitialspace=True))
    header = [h.strip().lower() for h in parsed[0]]
    for h in header:
        if header.count(h) > 1:
            raise DesignError(f"{source} column {h!r}", "appears twice in the header")
    rows = []
    for (n, _), cells in zip(lines[1:], parsed[1:]):
        cells = [c.strip() for c in cells]
        if len(cells) != len(header):
            raise DesignError(f"{source} row {n}", f"has {len(cells)} cells; the header has {len(header)} columns "
                                                  f"({','.join(header)})")
        rows.append((n, cells))
    if not rows:
        raise DesignError(source, "has a header but no data rows")
    return header, rows


def _number(cell: str, source: str, row: int, column: str, optional: bool = False) -> float:
    if cell == "" and optional:
        return math.nan
    try:
        v = float(cell)
    except ValueError:
        raise DesignError(f"{source} row {row}, column {column}", f"must be a number, got {cell!r}") from None
    if not math.isfinite(v):
        raise DesignError(f"{source} row {row}, column {column}", f"must be finite, got {cell!r}")
    return v


def resolve_measurement_path(path: Union[str, Path]) -> Path:
    """A measurement file's path, or a built-in one's by name (``paper_power_camera``, ``tpu_tensile``)."""
    from ..examples import measurement_names, measurement_path

    if not Path(path).exists() and str(path) in measurement_names():
        return measurement_path(str(path))
    return Path(path)


def _read(path: Union[str, Path]) -> str:
    path = resolve_measurement_path(path)
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise DesignError(str(path), f"is not a text (UTF-8) file: {err.reason}") from None
    except OSError as err:
        raise DesignError(str(path), f"cannot be read: {err.strerror or err}") from None


def parse_measurements(text: str, source: str = "measurements") -> Measurements:
    """Measured fingertip positions from CSV text (format: the module docstring)."""
    header, rows = _rows(text, source)
    allowed = ("finger", "tension") + POSITION_COLUMNS + FORCE_COLUMNS
    for h in header:
        if h not in allowed:
            raise DesignError(f"{source} column {h!r}", f"unknown column; allowed: {', '.join(allowed)}")
    for need in ("finger", "tension"):
        if need not in header:
            raise DesignError(f"{source} column {need!r}", "is required (header finger,tension,x,y,z)")
    coords = [c for c in POSITION_COLUMNS if c in header]
    if not coords:
        raise DesignError(f"{source} columns x, y, z", "at least one fingertip coordinate column is required")
    col = {h: i for i, h in enumerate(header)}
    finger, tension, position, force, lines = [], [], [], [], []
    for n, cells in rows:
        name = cells[col["finger"]]
        if not name:
            raise DesignError(f"{source} row {n}, column finger", "is empty: name the finger")
        finger.append(name)
        tension.append(_number(cells[col["tension"]], source, n, "tension"))
        position.append([_number(cells[col[c]], source, n, c, optional=True) if c in col else math.nan
                         for c in POSITION_COLUMNS])
        force.append([_number(cells[col[c]], source, n, c, optional=True) if c in col else 0.0
                      for c in FORCE_COLUMNS])
        force[-1] = [0.0 if math.isnan(v) else v for v in force[-1]]
        lines.append(n)
    return Measurements(tuple(finger), np.array(tension), np.array(position), np.array(force), tuple(lines), source)


def read_measurements(path: Union[str, Path]) -> Measurements:
    """Measured fingertip positions from a CSV file."""
    return parse_measurements(_read(path), str(path))


def read_material_tests(path: Union[str, Path], kind: str, setting_names: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """The columns (P,) of a tensile or bending test file: ``{"setting": ..., "strain": ..., ...}``."""
    if kind not in TEST_COLUMNS:
        raise DesignError("kind", f"must be one of {', '.join(TEST_COLUMNS)}, got {kind!r}")
    source = str(path)
    header, rows = _rows(_read(path), source)
    settings = tuple(SETTING_COLUMNS) + tuple(s.lower() for s in setting_names)
    first = [h for h in header if h in settings]
    if len(first) != 1:
        raise DesignError(f"{source} column 'infill'", "is required: the print setting of each test point "
                                                       f"(named one of {', '.join(settings)})")
    need = TEST_COLUMNS[kind]
    for c in need:
        if c not in header:
            raise DesignError(f"{source} column {c!r}", f"is required for {kind} tests "
                                                        f"({','.join((first[0],) + need)})")
    for h in header:
        if h not in need and h != first[0]:
            raise DesignError(f"{source} column {h!r}", f"unknown column for {kind} tests; allowed: "
                                                        f"{', '.join((first[0],) + need)}")
    col = {h: i for i, h in enumerate(header)}
    out = {"setting": np.array([_number(cells[col[first[0]]], source, n, first[0]) for n, cells in rows])}
    for c in need:
        out[c] = np.array([_number(cells[col[c]], source, n, c) for n, cells in rows])
    return out
