"""Benchmark of `softrigid view` updates (prints figures; not a test): the time from a control's
new value to the page's new shape, for the paper's gripper.

    python benchmarks/bench_view.py [--design paper_power] [--updates 200] [--scene paper_power_cylinder]

Per update, as the page does it (:meth:`softrigid.app.viewer.Viewer._apply`): the solve and the
meshes (:meth:`ViewModel.update`: every finger warm-started from the last shape, the compiled
backend; the phalanx poses, the swept soft joints, the tendons, the readouts), then the scene
update (:meth:`Viewer._show`: poses, joint vertices and tendon points packed into viser's
messages, the readout). Cases, contact off (each finger alone): a tension slider dragged in
small steps (0 to 30 N), the same with the fingertip ellipsoids shown, the travel control
dragged (the one position-control solve, mechanics.position.solve_at_travel: Newton on the
fingers and the tension), a joint's modulus changed at 10 N, and the strain model switched (a
new chain, new joint meshes); with contact (a design's default: the palm and the fingers are
bodies, the contact solver in the design's 0.5 N steps): the tension and the travel dragged. A
scene (``--scene``): the motor moved by one of the scene's steps (the contact solver). The server listens on
127.0.0.1 with no browser connected (the messages are packed and queued as for a client).
Wall-clock medians and 90th percentiles, one process, this machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from softrigid.app.view_model import Controls, ViewModel, load_view_source
from softrigid.app.viewer import Viewer


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def measure(viewer: Viewer, controls: list[Controls]) -> tuple[list[float], list[float], int]:
    """(update ms, scene ms, frames not ok) for each control in turn."""
    solve_ms, scene_ms, bad = [], [], 0
    for c in controls:
        t0 = time.perf_counter()
        frame = viewer.model.update(c)
        t1 = time.perf_counter()
        viewer._show(frame)
        t2 = time.perf_counter()
        solve_ms.append(1e3 * (t1 - t0))
        scene_ms.append(1e3 * (t2 - t1))
        bad += not frame.ok
    return solve_ms, scene_ms, bad


def report(name: str, solve_ms, scene_ms, bad: int) -> None:
    total = [a + b for a, b in zip(solve_ms, scene_ms)]
    q = lambda x, p: float(np.percentile(x, p))
    print(f"{name:<38} {len(total):5d}  model {statistics.median(solve_ms):7.2f} ms (p90 {q(solve_ms, 90):7.2f})  "
          f"scene {statistics.median(scene_ms):6.2f} ms  total {statistics.median(total):7.2f} ms "
          f"(p90 {q(total, 90):7.2f})" + (f"  [{bad} not converged]" if bad else ""))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="paper_power")
    parser.add_argument("--updates", type=int, default=200)
    parser.add_argument("--scene", default="paper_power_cylinder", help="'' to skip the scene")
    args = parser.parse_args()

    source, name = load_view_source(args.design)
    viewer = Viewer(ViewModel(source), "127.0.0.1", _free_port(), name)
    try:
        viewer.model.update(Controls(tension=1.0, contact=False))  # the compiled kernel loaded from its cache
        n = args.updates
        tensions = np.linspace(0.0, 30.0, n)
        print(f"softrigid view updates, design {args.design} ({len(source.fingers)} fingers); wall-clock per update")
        print(f"{'case':<38} {'count':>5}")
        report("contact off: tension dragged 0..30 N",
               *measure(viewer, [Controls(tension=t, contact=False) for t in tensions]))
        report("  with the stiffness ellipsoids",
               *measure(viewer, [Controls(tension=t, ellipsoid="stiffness_linear", contact=False) for t in tensions]))
        top = viewer.model.travel_max
        travels = np.linspace(0.0, top, n // 2)
        report(f"  travel dragged 0..{1e3 * top:.1f} mm",
               *measure(viewer, [Controls(control="travel", travel=x, contact=False) for x in travels]))
        values = viewer.model.design_values()
        moduli = np.linspace(1.75e6, 6.22e6, n // 4)
        edits = [Controls(tension=10.0, joint_values=tuple((v[0], e, v[2]) for v in values), contact=False)
                 for e in moduli]
        report("  joint 1 modulus 1.75..6.22 MPa at 10 N", *measure(viewer, edits))
        switch = [Controls(tension=10.0, strain_model=m, strain_order=k, contact=False)
                  for _ in range(5) for m, k in (("pcs", 3), ("polynomial", 2), ("as designed", 2))]
        report("  strain model switched at 10 N", *measure(viewer, switch))
        viewer.model.reset()
        report("with contact: tension dragged 0..30 N", *measure(viewer, [Controls(tension=t) for t in tensions]))
        viewer.model.reset()
        report(f"  travel dragged 0..{1e3 * top:.1f} mm",
               *measure(viewer, [Controls(control="travel", travel=x) for x in travels]))
    finally:
        viewer.close()
    if args.scene:
        source, name = load_view_source(args.scene)
        viewer = Viewer(ViewModel(source), "127.0.0.1", _free_port(), name)
        try:
            motor = source.motor
            size = motor.tension_max / motor.steps
            steps = [Controls(tension=size * k) for k in range(1, motor.steps + 1)]
            print(f"scene {args.scene}: the motor moved by one of its {motor.steps} steps ({size:.3g} N)")
            report("  scene closing, one step per update", *measure(viewer, steps))
        finally:
            viewer.close()


if __name__ == "__main__":
    main()
