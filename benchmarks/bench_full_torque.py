"""Benchmark of closings at the paper's full motor torque (prints figures; not a test).

    python benchmarks/bench_full_torque.py [--scenes paper_power_cylinder paper_pinch_cube] [--steps 100]

Each built-in Table I scene closed at 125 N a tendon (the Dynamixel MX-28T's 2.5 N*m through
a 10 mm pulley shared by the differential's two outputs) in ``--steps`` tension steps, limit
points followed in travel control (``close_on``'s default), self-contact on: wall-clock and
CPU time (``time.process_time``: on a shared machine the wall clock counts the waits for a
core), the residual evaluations, how many of them ran in one compiled call (the fused
evaluation) and which steps the exact contact solve took, the limit points passed and the
last tension reached. Issue 22's target: the power closing in under 1 s on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from softrigid.analysis.grasping import close_on, solver_for  # noqa: E402
from softrigid.io.scene import load_scene  # noqa: E402

FULL_TORQUE_TENSION = 2.5 / (2 * 0.010)  # N: 2.5 N*m, 10 mm pulley, two outputs


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scenes", nargs="+", default=["paper_power_cylinder", "paper_pinch_cube"])
    parser.add_argument("--steps", type=int, default=100)
    args = parser.parse_args()
    print(f"full-torque closings: {FULL_TORQUE_TENSION:.0f} N a tendon in {args.steps} steps "
          f"({os.cpu_count()} cores)")
    print(f"  {'scene':24s} {'wall s':>8s} {'CPU s':>8s} {'evals':>7s} {'fused':>7s} {'exact':>6s} "
          f"{'last N':>8s}  limit points")
    for name in args.scenes:
        scene = load_scene(name)
        close_on(scene, tension_max=2.0, steps=2)  # warm: numba's cache, first-call specialisations
        solver = solver_for(scene)
        wall, cpu = time.perf_counter(), time.process_time()
        solver, grasp = close_on(scene, tension_max=FULL_TORQUE_TENSION, steps=args.steps, solver=solver)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        p = solver.problem
        exact = sum(s.solved_by == "exact" for s in grasp.steps)
        last = grasp.steps[-1]
        events = ", ".join(f"{e.tension:.2f} N (step {e.step})" for e in grasp.events) or "none"
        print(f"  {name:24s} {wall:8.2f} {cpu:8.2f} {p.evaluations:7d} {p.fused_evaluations:7d} {exact:6d} "
              f"{last.tension if last.converged else float('nan'):8.2f}  {events}"
              + ("" if last.converged else f"; stopped: {last.message[:160]}"))
    print(f"  load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
