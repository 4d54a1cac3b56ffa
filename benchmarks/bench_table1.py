"""Benchmark of Table I at the full motor torque (prints figures; not a test).

    python benchmarks/bench_table1.py [--steps 100] [--compare 50 25] [--band] [--workers 2]

1. The three rows at full torque (2.5 N*m, 10 mm pulley, 2 outputs: 125 N per tendon): one
   closing of the power scene (its payload and horizontal pulls from it) and one of the pinch
   scene, each followed by its pulls (issue 22's target: under 30 s for the three rows).
2. The step count: the same at each ``--compare`` step count, the prediction's change from
   the ``--steps`` one beside the stated tolerance (:data:`TOLERANCE`), so that a smaller
   step count (tests, a quick look) is known to give the same prediction.
3. ``--band``: every variant of the band (:func:`softrigid.app.table1_band.band_variants`),
   in ``--workers`` processes.

Wall-clock and process CPU times (numba's cache warmed by a short closing first); on this
shared machine the wall clock is the larger.

Measured 2026-12-25 on this 2-core machine shared by about ten processes (load 8-10), numba's
cache warm: the three rows at 100 steps in 1017 s wall, 294 s CPU (power closing 123 s, its
pulls 3.4 s payload and 165 s horizontal; the pinch closing stopped at 82.5 N after 726 s);
at 25 steps 243 s wall, 91 s CPU. The power predictions at 25 steps are those at 100 within
0.01 % (38.44 N payload, 20.54 N horizontal); the pinch closing stops at 90 N at 25 steps.
Issue 22's target (three rows under 30 s) waits on the faster contact evaluation.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from softrigid.app import table1_band as band  # noqa: E402

ROWS = tuple(r.key for r in band.ROWS)
TOLERANCE = 0.02  # relative change of a prediction from the --steps one accepted for fewer steps


def run(variants, steps, workers=1):
    wall, cpu = time.perf_counter(), time.process_time()
    out = band.run_variants(variants, steps, workers, echo=lambda _: None)
    return out, time.perf_counter() - wall, time.process_time() - cpu


def show(results) -> None:
    for r in results:
        c = r["closing"]
        events = ", ".join(f"{e['tension']:.4g} N ({e['torque']:.3g} N*m)" for e in c["events"]) or "none"
        force = "failed" if r["max_force"] is None else f"{r['max_force']:.4g} N"
        print(f"  {r['row']:18s} {r['label']:28s} {r['torque']:.3g} N*m {r['tension']:7.4g} N/tendon  "
              f"held {force:>9s} ({r['failure']})  limit points: {events}; closing {c['seconds']:.1f} s, "
              f"pull {r['pull_seconds']:.1f} s\n    {r.get('message', '')}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=band.STEPS)
    parser.add_argument("--compare", type=int, nargs="*", default=[50, 25])
    parser.add_argument("--band", action="store_true")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    run([band.Variant(("pinch_horizontal",), tension=2.0)], 2)  # warm numba's cache
    nominal = band.nominal_variants(ROWS)
    base, wall, cpu = run(nominal, args.steps)
    print(f"Table I, three rows at full torque, {args.steps} steps: {wall:.1f} s wall, {cpu:.1f} s CPU "
          f"(target < 30 s)")
    show(base)
    for steps in args.compare:
        other, wall, cpu = run(nominal, steps)
        print(f"the same in {steps} steps: {wall:.1f} s wall, {cpu:.1f} s CPU")
        show(other)
        for a, b in zip(base, other):
            if a["max_force"] is None or b["max_force"] is None:
                print(f"  {a['row']}: {a['failure']} at {args.steps} steps, {b['failure']} at {steps}")
                continue
            change = abs(b["max_force"] - a["max_force"]) / a["max_force"]
            print(f"  {a['row']}: {b['max_force']:.4g} N vs {a['max_force']:.4g} N, change {100 * change:.2f} % "
                  f"({'within' if change <= TOLERANCE else 'BEYOND'} the {100 * TOLERANCE:g} % tolerance)")
    if args.band:
        variants = band.band_variants(ROWS)
        out, wall, cpu = run(variants, args.steps, args.workers)
        print(f"the band: {len(variants)} closings with their pulls, {args.steps} steps, {args.workers} "
              f"process(es): {wall:.1f} s wall, {cpu:.1f} s CPU of this process")
        show(out)


if __name__ == "__main__":
    main()
