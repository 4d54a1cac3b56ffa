"""Printable catalogue: the calibration of a print setting (infill density) to Young's modulus.

The table is the user's measurement for their printer, material and joint geometry; it
is interpolated monotonically (PCHIP, which preserves monotonicity and never overshoots
the data) in both directions. Requests outside the table are errors, not extrapolations.
Catalogue files are read by :func:`softrigid.io.catalogue.load_catalogue`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..errors import DesignError

__all__ = ["Catalogue", "SAMPLE_CATALOGUE"]


@dataclass(frozen=True, eq=False)
class Catalogue:
    """Print setting -> Young's modulus of the joint material.

    Attributes:
        setting: (k,) print settings, strictly increasing (e.g. infill density, %).
        youngs_modulus: (k,) measured moduli (Pa), strictly monotone in the setting.
        printable: (k,) or None: the settings the printer can really use; default the table's own.
        name, setting_name, note: labels (``note`` says where the numbers come from).
    """

    setting: np.ndarray
    youngs_modulus: np.ndarray
    printable: np.ndarray | None = None
    name: str = "catalogue"
    setting_name: str = "fill_density"
    note: str = ""

    def __post_init__(self) -> None:
        s = np.asarray(self.setting, dtype=float)
        e = np.asarray(self.youngs_modulus, dtype=float)
        if s.ndim != 1 or s.shape != e.shape or s.size < 2:
            raise DesignError("catalogue", "needs two equal-length lists (settings and moduli) of at least 2 entries")
        if not np.all(np.isfinite(s)) or not np.all(np.isfinite(e)) or np.any(e <= 0):
            raise DesignError("catalogue.youngs_modulus", "moduli must be finite and positive")
        if np.any(np.diff(s) <= 0):
            raise DesignError("catalogue.setting", "settings must be strictly increasing")
        if not (np.all(np.diff(e) > 0) or np.all(np.diff(e) < 0)):
            raise DesignError("catalogue.youngs_modulus", "moduli must be strictly monotone in the setting")
        object.__setattr__(self, "setting", s)
        object.__setattr__(self, "youngs_modulus", e)
        p = s if self.printable is None else np.asarray(self.printable, dtype=float)
        if np.any(p < s[0]) or np.any(p > s[-1]):
            raise DesignError("catalogue.printable", f"printable settings must lie within the table, {s[0]:g}..{s[-1]:g}")
        object.__setattr__(self, "printable", np.unique(p))

    @property
    def modulus_range(self) -> tuple[float, float]:
        return float(self.youngs_modulus.min()), float(self.youngs_modulus.max())

    def modulus(self, setting: Union[float, np.ndarray]) -> np.ndarray:
        """Young's modulus (Pa) at print settings within the table."""
        x = np.asarray(setting, dtype=float)
        if np.any(x < self.setting[0] - 1e-9) or np.any(x > self.setting[-1] + 1e-9):
            raise DesignError(self.setting_name, f"{x} lies outside the calibrated range "
                                                 f"{self.setting[0]:g}..{self.setting[-1]:g}; no extrapolation")
        return PchipInterpolator(self.setting, self.youngs_modulus)(x)

    def setting_for(self, modulus: Union[float, np.ndarray]) -> np.ndarray:
        """The print setting that gives a modulus (Pa) within the table."""
        e = np.asarray(modulus, dtype=float)
        lo, hi = self.modulus_range
        if np.any(e < lo * (1 - 1e-9)) or np.any(e > hi * (1 + 1e-9)):
            raise DesignError("youngs_modulus", f"{e / 1e6} MPa lies outside the printable range "
                                                f"{lo / 1e6:g}..{hi / 1e6:g} MPa; no extrapolation")
        order = np.argsort(self.youngs_modulus)
        return PchipInterpolator(self.youngs_modulus[order], self.setting[order])(np.clip(e, lo, hi))

    @property
    def printable_moduli(self) -> np.ndarray:
        """Moduli (Pa) of the printable settings: the discrete values a design may use."""
        return self.modulus(self.printable)


SAMPLE_CATALOGUE = Catalogue(
    setting=np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0]),
    youngs_modulus=np.array([1.10, 1.75, 2.40, 3.02, 3.60, 4.15, 4.65, 5.15, 5.70, 6.22]) * 1e6,
    name="sample TPU infill calibration",
    setting_name="fill_density",
    note=("A SAMPLE, not a measurement: it holds the paper's three moduli (1.75, 3.02 and 6.22 MPa at "
          "20, 40 and 100% infill) and plausible values in between. Calibrate your own printer."),
)

