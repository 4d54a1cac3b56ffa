"""Calibration timings: one fit of ``softrigid calibrate`` on the built-in synthetic camera data
(paper_power, 12 points, 2 fields), with the compiled kernel and with the numpy backend; and
the Jacobian's cost (n + 1 full-model evaluations). Prints figures; run on a quiet machine:

    PYTHONPATH=src python benchmarks/bench_calibration.py
"""

import time

from softrigid.design.calibration import CALIBRATION_SOLVER, calibrate, residual_vector
from softrigid.io.fields import field_space, parse_vary
from softrigid.io.measurements import read_measurements
from softrigid.io.variables import DesignDocument
from softrigid.mechanics.statics import SolverOptions


def main() -> None:
    doc = DesignDocument.load("paper_power")
    data = read_measurements("paper_power_camera")
    space = field_space(doc, [parse_vary(doc, "materials.tpu_302.youngs_modulus"),
                              parse_vary(doc, "fingers[*].tendon_offset=0.004:0.0075")])
    residual_vector(space, data, space.start_u)  # compile / load the kernel's cache
    times = {}
    for name, options in [("compiled", CALIBRATION_SOLVER), ("numpy", SolverOptions(backend="numpy"))]:
        t = time.perf_counter()
        for _ in range(3):
            residual_vector(space, data, space.start_u, options)
        per_eval = (time.perf_counter() - t) / 3
        t = time.perf_counter()
        fit = calibrate(space, data, options=options)
        times[name] = time.perf_counter() - t
        print(f"{name:8s}: one model evaluation (2 fingers x 7-step sweep) {per_eval * 1e3:8.1f} ms; "
              f"fit {times[name]:6.2f} s ({fit.evaluations} evaluations + Jacobians), "
              f"values {[f'{v:.5g}' for v in fit.values]}")
    print(f"numpy / compiled fit time: {times['numpy'] / times['compiled']:.1f}x")


if __name__ == "__main__":
    main()
