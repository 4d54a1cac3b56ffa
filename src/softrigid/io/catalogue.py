"""Catalogue files: a printer's infill -> Young's modulus calibration, in TOML.

```toml
name = "my TPU at 0.2 mm layers"      # optional, default the file name
setting_name = "fill_density"         # optional (default); the print setting calibrated
setting = [20.0, 40.0, 100.0]         # strictly increasing
youngs_modulus = [1.75e6, 3.02e6, 6.22e6]   # Pa, strictly monotone in the setting
printable = [20.0, 40.0, 100.0]       # optional: the settings the printer can use
note = "measured on ..."              # optional
```
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Union

import numpy as np

from ..design.catalogue import Catalogue
from ..errors import DesignError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_catalogue"]


def load_catalogue(path: Union[str, Path]) -> Catalogue:
    """A catalogue from TOML: ``setting = [...]``, ``youngs_modulus = [...]`` (Pa), optional
    ``printable = [...]``, ``name``, ``setting_name`` (default ``fill_density``), ``note``."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise DesignError("catalogue", f"cannot read {path}: {err}") from None
    allowed = {"setting", "youngs_modulus", "printable", "name", "setting_name", "note"}
    extra = sorted(set(data) - allowed)
    if extra:
        raise DesignError(f"catalogue.{extra[0]}", f"unknown key; allowed: {', '.join(sorted(allowed))}")
    for key in ("setting", "youngs_modulus"):
        if key not in data:
            raise DesignError(f"catalogue.{key}", "is required")
    return Catalogue(np.asarray(data["setting"], dtype=float), np.asarray(data["youngs_modulus"], dtype=float),
                     data.get("printable"), data.get("name", Path(path).stem), data.get("setting_name", "fill_density"),
                     data.get("note", ""))
