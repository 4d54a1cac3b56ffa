"""The pinch closing's limit point at full torque against position-controlled closings.

    python validation/limit_path_pinch.py [--scene paper_pinch_cube] [--tension 125] [--steps 100]
                                          [--travel-step 2e-4]

Issue 22's check "the continuation's path against position-controlled closings on both sides of a
limit point: the same equilibria", on the built-in pinch scene at the full motor torque (125 N per
tendon in 100 steps), whose closing passes a limit point (the soft joints under the tendon's
compression): :func:`softrigid.analysis.grasping.close_on` under tension control follows the path
through it (:func:`softrigid.analysis.limits.through_limit`) and reports a
:class:`~softrigid.analysis.limits.LimitEvent`.

The independent side: a position-controlled closing of the same scene from the open gripper
(:meth:`ContactSolver.step` with ``travel=``, the motor's travel in steps of at most
``travel_step``), through the travels of the tension closing's steps around each event (the two
steps before it, on the near branch, and the two after, on the far branch). At each it prints
the tension the position control needs, against the tension closing's, the joints' largest
difference and the normal forces on the object. Where the two agree the tension-controlled
path is an equilibrium path of the gripper on both sides; where the position control cannot
pass (a snap-back: a limit in the travel too) it says so.

Where the tension closing stops without an event (at this commit the pinch's 125 N closing stops
at 83.75 N: no equilibrium past 82.5 N in travel control either), the rows are its last converged
steps, and position control goes on past its last travel in ``travel_step`` steps for 5 mm: a
tension that falls there is a limit point the continuation did not pass; a position control that
fails too is a limit in the travel as well (or a failure of the contact solve).

A frictional closing is path dependent (incremental Coulomb friction: the tension and the
travel closings take different load steps): expect agreement to the friction's step error
(1e-3 of the forces at 40 steps on the power grasp, validation/mujoco_contact.py), not to the
solver's tolerance. ``tests/test_checks_limit_path.py`` checks the same on a frictionless
finger with a closed form, to 1e-6.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from softrigid.analysis.grasping import close_on, solver_for
from softrigid.io.scene import load_scene

__all__ = ["compare_paths", "main"]


def _normal(step) -> float:
    return float(sum(c.normal_force for c in step.contacts if c.finger and c.object))


def compare_paths(scene_name: str = "paper_pinch_cube", tension: float = 125.0, steps: int = 100,
                  travel_step: float = 2e-4, around: int = 2, beyond_travel: float = 5e-3) -> dict:
    """Close in tension, then in position through the travels around each event (and, where the
    tension closing stopped, its last ``around`` steps, then on for ``beyond_travel`` m past
    them: ``beyond``, (travel m, tension N, normal force N) per travel step); returns the rows."""
    scene = load_scene(scene_name)
    scene = replace(scene, motor=replace(scene.motor, control="tension", tension_max=float(tension), steps=int(steps)))
    t0 = time.perf_counter()
    _, grasp = close_on(scene)
    seconds = time.perf_counter() - t0
    travels = [float(np.sum(s.tendon_travel)) for s in grasp.steps if s.converged]
    chosen = sorted({i for e in grasp.events for i in range(e.step - around, e.step + around)
                     if 0 <= i < len(travels)})
    if not grasp.converged:  # the closing's last converged steps, the near side of where it stopped
        chosen = sorted(set(chosen) | set(range(max(0, len(travels) - around), len(travels))))
    solver = solver_for(scene)
    solver.hold(True)
    rows, at, failed = [], 0.0, ""
    t1 = time.perf_counter()
    for i in chosen:
        target = travels[i]
        res = None
        for t in np.linspace(at, target, max(1, int(np.ceil((target - at) / travel_step))) + 1)[1:]:
            res = solver.step(travel=float(t))
            if not res.converged:
                failed = f"position control found no equilibrium at travel {1e3 * t:.4f} mm: {res.message[:160]}"
                break
        if failed:
            break
        at = target
        a = grasp.steps[i]
        dq = max(float(np.max(np.abs(np.asarray(qa) - np.asarray(qb)))) for qa, qb in zip(a.q, res.q))
        event = next((e.step for e in grasp.events if e.step - around <= i < e.step + around), len(travels))
        rows.append({"step": i, "travel": target, "tension_closing": float(a.tension), "position_tension": float(res.tension),
                     "max_dq": dq, "normal_tension_closing": _normal(a), "normal_position": _normal(res),
                     "side": "near" if i < event else "far"})
    beyond = []  # where the tension closing stopped: position control on past its last travel
    if not grasp.converged and not failed:
        for t in at + travel_step * np.arange(1, int(round(beyond_travel / travel_step)) + 1):
            res = solver.step(travel=float(t))
            if not res.converged:
                failed = f"position control past the tension closing's end: no equilibrium at {1e3 * t:.4f} mm: " \
                         f"{res.message[:160]}"
                break
            beyond.append((float(t), float(res.tension), _normal(res)))
    return {"events": [e.as_dict() for e in grasp.events], "converged": grasp.converged,
            "message": grasp.steps[-1].message, "rows": rows, "beyond": beyond, "failed": failed,
            "seconds": (seconds, time.perf_counter() - t1)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="paper_pinch_cube")
    parser.add_argument("--tension", type=float, default=125.0)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--travel-step", type=float, default=2e-4)
    args = parser.parse_args(argv)
    out = compare_paths(args.scene, args.tension, args.steps, args.travel_step)
    print(f"scene {args.scene}, tension closing to {args.tension:g} N in {args.steps} steps: "
          f"{'converged' if out['converged'] else 'FAILED: ' + out['message']} ({out['seconds'][0]:.1f} s); "
          f"position closing {out['seconds'][1]:.1f} s")
    for e in out["events"]:
        print(f"  limit point at {e['tension']:.6g} N (step {e['step']}, to {e['target']:g} N): travel "
              f"{1e3 * e['travel_before']:.4f} -> {1e3 * e['travel_after']:.4f} mm, tip jump "
              f"{1e3 * e['tip_jump']:.3f} mm; {e['cause']}")
    print(f"  {'step':>4s} {'side':>4s} {'travel mm':>10s} {'T tension':>10s} {'T position':>10s} {'dT/T':>9s} "
          f"{'max |dq|':>9s} {'N tension':>10s} {'N position':>10s} {'dN/N':>9s}")
    for r in out["rows"]:
        print(f"  {r['step']:4d} {r['side']:>4s} {1e3 * r['travel']:10.4f} {r['tension_closing']:10.4f} "
              f"{r['position_tension']:10.4f} {r['position_tension'] / r['tension_closing'] - 1:+9.2e} "
              f"{r['max_dq']:9.2e} {r['normal_tension_closing']:10.4f} {r['normal_position']:10.4f} "
              f"{(r['normal_position'] / r['normal_tension_closing'] - 1) if r['normal_tension_closing'] else 0.0:+9.2e}")
    if out["beyond"]:
        print("  position control past the tension closing's end (travel mm, tension N, normal N on the object):")
        for t, tension, normal in out["beyond"][::5]:
            print(f"    {1e3 * t:10.4f} {tension:10.4f} {normal:10.4f}")
        peak = max(out["beyond"], key=lambda b: b[1])
        print(f"  largest tension there {peak[1]:.6g} N at {1e3 * peak[0]:.4f} mm")
    if out["failed"]:
        print("  " + out["failed"])


if __name__ == "__main__":
    main()
