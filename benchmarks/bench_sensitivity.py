"""Benchmark of the exact sensitivities of a grasp (prints figures; not a test): ``resist`` on
the built-in power scene alone, and with the derivatives of its largest force with respect to
ten fields carried along the path (design.grasp_sensitivity.resist_sensitivities), in one
process; CPU time (``time.process_time``) and wall clock, the fastest of ``--repeats``.

    python benchmarks/bench_sensitivity.py [--scene paper_power_cylinder] [--repeats 1] [--fields N] [--no-design]

Then the design of the built-in hold target (``softrigid design paper_power_hold``: the power
gripper's joint moduli for 9 N sideways on the cylinder), timed as a whole, and its designed
gripper pulled again by ``resist`` in the scene (the independent check).

Issue 23's targets: the sensitivities for 10 fields in under 2x the time of the resist alone;
the hold-target design in under 2 minutes.

Measured (2026-12-25, 2 cores shared with other jobs, load 5-7), before and after in one
session: resist alone 0.34-0.37 s CPU; with 10 fields 2.88 s CPU before (8.6x: 0.25 s CPU a
field, two residual evaluations and two detections of contact candidates a field and step),
1.21 s CPU after (3.3x: 0.08 s CPU a field, one evaluation a field and step, the step's
active contacts measured again without detection; the 2x target is not met: per field and
step about 0.45 ms of evaluation, 0.27 ms of it the compiled call, and 0.45 ms of measuring
the contacts again in Python). The derivatives agree with the central version's within 3e-5
(but ``scene.objects[0].position[1]``, whose derivative is 0 to the noise of both, -0.017
and 0.012 N/m against 838 N/m sideways; whole pulls give 3e-6 and -2e-5 at two steps). The
hold design 6.5 s CPU (13 s wall; 16.1 s CPU before), 6.22 / 1.75 / 1.75 MPa, 9.254 N
achieved and 9.254 N pulled again.
"""

from __future__ import annotations

import argparse
import time

from softrigid.analysis.grasping import resist
from softrigid.app.scene_fields import scene_fields
from softrigid.design.grasp_sensitivity import resist_sensitivities

FIELDS = ["scene.contact.friction", "materials.tpu_622.youngs_modulus", "materials.tpu_302.youngs_modulus",
          "materials.tpu_175.youngs_modulus", "fingers[*].tendon_offset", "links.phalanx.length",
          "joints.medium.length", "scene.objects[0].position[0]", "scene.objects[0].position[1]",
          "scene.objects[0].mass"]


def _timed(job, repeats):
    best = None
    for _ in range(repeats):
        c, w = time.process_time(), time.perf_counter()
        out = job()
        t = (time.process_time() - c, time.perf_counter() - w)
        best = t if best is None or t[0] < best[0] else best
    return out, best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="paper_power_cylinder")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--fields", type=int, default=len(FIELDS))
    ap.add_argument("--no-design", action="store_true")
    args = ap.parse_args()
    names = FIELDS[:args.fields]
    fields = scene_fields(args.scene, names)
    direction = [1.0, 0.0, 0.0]
    resist(fields.scene(), direction)  # compiles the kernels
    alone, (c0, w0) = _timed(lambda: resist(fields.scene(), direction), args.repeats)
    (result, sens), (c1, w1) = _timed(lambda: resist_sensitivities(fields, names, direction), args.repeats)
    print(f"{args.scene}: resist alone {c0:.2f} s CPU ({w0:.2f} s wall), largest force {alone.max_force:.5g} N")
    print(f"with the sensitivities of {len(names)} fields {c1:.2f} s CPU ({w1:.2f} s wall): {c1 / c0:.1f}x "
          f"(target < 2x); {(c1 - c0) / len(names):.2f} s CPU a field")
    for s in sens:
        d = s.to_dict()
        print(f"  {s.field:<36s} {s.value:>11.5g}  " +
              (f"d max_force {d['d_max_force']:.6g} N per unit" if d["differentiable"] else
               f"not differentiable: {s.reason}"))
    if args.no_design:
        return
    from softrigid.design import designed_gripper, synthesize
    from softrigid.design.hold import designed_scene
    from softrigid.io.targets import load_targets, resolve_target_path

    problem = load_targets(resolve_target_path("paper_power_hold"))
    result, (c2, w2) = _timed(lambda: synthesize(problem), 1)
    designed, _ = designed_gripper(result)
    (target,) = problem.targets
    check = resist(designed_scene(target.scene, designed, [m.joint.nominal_value for m in designed.fingers[0].modules]),
                   target.direction)
    print(f"design paper_power_hold: {c2:.1f} s CPU ({w2:.1f} s wall; target < 2 min), {result.evaluated} designs, "
          f"moduli {[round(float(v) / 1e6, 3) for v in result.discrete]} MPa: achieved {result.achieved[0]:.4g} N "
          f"(asked {target.force:g} N); the designed gripper pulled again: {check.max_force:.4g} N")


if __name__ == "__main__":
    main()
