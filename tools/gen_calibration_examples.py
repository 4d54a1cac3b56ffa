"""Generate the built-in SYNTHETIC measurement files of ``src/softrigid/examples/measurements/``:

    PYTHONPATH=src python tools/gen_calibration_examples.py src/softrigid/examples/measurements

The seed paper shows its fingertip paths (Fig. 5 b) as photographs without numbers, so these
files are made by the model from designs with known values plus Gaussian noise (fixed seeds),
and say so in their comments; ``tests/test_calibration.py`` checks that ``softrigid calibrate``
and ``softrigid catalogue fit`` give those values back within their intervals.

* ``paper_power_camera.csv``: both fingers of ``paper_power`` printed softer than nominal (the
  medium joints' material at 2.7 MPa, not 3.02) and with 5.5 mm tendon offsets (not 6), closing
  at 2..12 N, fingertips seen by a camera in the gripper plane (x, y; no z), 0.2 mm noise.
* ``tpu_tensile.csv``: tensile tests at 20, 40, 70 and 100 % infill (the sample catalogue's 1.75,
  3.02, 4.65 and 6.22 MPa), linear to 5 % strain then softening, 5 kPa noise.
* ``tpu_bending.csv``: three-point bending of 40 x 10 x 4 mm specimens at the same infills,
  F = 48 E I d / L^3, 0.5 % noise on the force.
"""

import sys
from pathlib import Path

import numpy as np

from softrigid.design.calibration import Measurements, predict
from softrigid.io.variables import DesignDocument

TRUTH = {"materials.tpu_302.youngs_modulus": 2.7e6, "fingers[*].tendon_offset": 0.0055}
SETTINGS = (20.0, 40.0, 70.0, 100.0)
MODULI = (1.75e6, 3.02e6, 4.65e6, 6.22e6)


def camera() -> str:
    tensions = np.array([2.0, 4.0, 6.0, 8.0, 10.0, 12.0] * 2)
    fingers = ("left",) * 6 + ("right",) * 6
    pos, ok = predict(DesignDocument.load("paper_power").assign(TRUTH).gripper(),
                      Measurements(fingers, tensions, np.zeros((12, 3)), np.zeros((12, 3))))
    assert ok.all()
    pos += np.random.default_rng(2026).normal(0.0, 2e-4, pos.shape)
    head = ["# SYNTHETIC, not measured: made by softrigid (tools/gen_calibration_examples.py) from paper_power with",
            "# materials.tpu_302.youngs_modulus = 2.7e6 Pa and fingers[*].tendon_offset = 0.0055 m, plus 0.2 mm",
            "# Gaussian noise; a camera in the gripper plane: no z column. Units: N and m, palm frame.",
            "finger,tension,x,y"]
    return "\n".join(head + [f"{f},{t:g},{p[0]:.5f},{p[1]:.5f}" for f, t, p in zip(fingers, tensions, pos)]) + "\n"


def tensile() -> str:
    rng = np.random.default_rng(7)
    rows = ["# SYNTHETIC tensile tests (tools/gen_calibration_examples.py): E = 1.75, 3.02, 4.65, 6.22 MPa at",
            "# 20, 40, 70, 100 % infill, linear to 5 % strain then softening, 20 kPa preload, 5 kPa noise.",
            "# strain dimensionless, stress Pa.", "infill,strain,stress"]
    for s, e in zip(SETTINGS, MODULI):
        strain = np.linspace(0.0, 0.10, 21)
        stress = np.where(strain > 0.05, e * 0.05 + 0.2 * e * (strain - 0.05), e * strain) + 2e4
        stress += rng.normal(0.0, 5e3, strain.shape)
        rows += [f"{s:g},{a:.4f},{b:.1f}" for a, b in zip(strain, stress)]
    return "\n".join(rows) + "\n"


def bending() -> str:
    rng = np.random.default_rng(8)
    span, width, thickness = 0.04, 0.01, 0.004
    rows = ["# SYNTHETIC three-point bending (tools/gen_calibration_examples.py): 40 mm span, 10 x 4 mm section,",
            "# E = 1.75, 3.02, 4.65, 6.22 MPa at 20, 40, 70, 100 % infill, F = 48 E I d / L^3, 0.5 % force noise.",
            "# m and N.", "infill,span,width,thickness,force,deflection"]
    for s, e in zip(SETTINGS, MODULI):
        d = np.linspace(2e-4, 2e-3, 8)
        force = 48 * e * (width * thickness**3 / 12) * d / span**3
        force *= 1 + rng.normal(0.0, 0.005, d.shape)
        rows += [f"{s:g},{span},{width},{thickness},{f:.5f},{dd:.5f}" for f, dd in zip(force, d)]
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "src/softrigid/examples/measurements")
    out.mkdir(parents=True, exist_ok=True)
    for name, text in [("paper_power_camera", camera()), ("tpu_tensile", tensile()), ("tpu_bending", bending())]:
        (out / f"{name}.csv").write_text(text)
        print(f"wrote {out / (name + '.csv')}")
