"""Time of the YCB gallery (`softrigid gallery`): every object grasped at full motor torque.

    python benchmarks/bench_gallery.py [--jobs 2] [--steps 40] [--objects 007,055] [--no-pulls]
    python benchmarks/bench_gallery.py --meshes [--steps 10] [--tension 12]

Printed: each object's time (closing, release and the two pulls, in its own process) and
result, the gallery's wall time against the issue's target (under 5 minutes on 2 cores).

``--meshes``: the closing of the power gripper on a fine convex "scan" (an icosphere of 40,962
vertices, 73 mm across: the baseball's size) against its 1k-vertex simplification (the hull of
1,000 of its vertices), the same scene, placement and steps; the target: the fine mesh's
closing within 2x the time of the coarse one's (the mesh index and coal's geometry are built
once per mesh, the detection is local).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np


def gallery(args) -> None:
    from softrigid.app.gallery import gallery_objects, object_line, run_gallery

    objects = gallery_objects([n for n in args.objects.split(",") if n] if args.objects else None)
    data = run_gallery(objects, steps=args.steps, pulls=not args.no_pulls, jobs=args.jobs, echo=print)
    print(f"\n{len(objects)} objects, {args.steps} steps, jobs {args.jobs}: {data['held']} held, "
          f"wall time {data['seconds']:.1f} s (target: under 300 s on 2 cores)")
    for r in sorted(data["objects"], key=lambda r: -r["seconds"]):
        print(f"  {r['seconds']:7.1f} s  {object_line(r)}")


def meshes(args) -> None:
    import trimesh

    from softrigid.analysis.grasping import close_on
    from softrigid.geometry import ConvexMesh
    from softrigid.io.scene import load_scene

    s = trimesh.creation.icosphere(subdivisions=6, radius=0.0365)
    fine = ConvexMesh(np.asarray(s.vertices), np.asarray(s.faces))
    rng = np.random.default_rng(0)
    coarse = ConvexMesh.from_points(fine.vertices[rng.choice(len(fine.vertices), 1000, replace=False)])
    base = load_scene("paper_power_cylinder")
    close_on(base, tension_max=1.0, steps=1)  # the kernels loaded before timing (not counted)
    times = {}
    for label, mesh in (("coarse", coarse), ("fine", fine)):
        lowest = float(mesh.vertices[:, 1].min())
        obj = replace(base.objects[0], shape=mesh, position=(0.0, 1e-4 - lowest, 0.0))
        scene = replace(base, objects=(obj,))
        t = time.perf_counter()
        _, grasp = close_on(scene, tension_max=args.tension, steps=args.steps)
        times[label] = time.perf_counter() - t
        last = [x for x in grasp.steps if x.converged][-1]
        print(f"{label}: {len(mesh.vertices)} vertices, closing to {last.tension:.4g} N of {args.tension:g} N in "
              f"{times[label]:.2f} s ({'converged' if grasp.converged else 'stopped: ' + grasp.steps[-1].message})")
    print(f"ratio fine / coarse {times['fine'] / times['coarse']:.2f} (target <= 2)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--steps", type=int, default=None, help="40 for the gallery, 10 for --meshes")
    parser.add_argument("--objects", default="")
    parser.add_argument("--no-pulls", action="store_true")
    parser.add_argument("--meshes", action="store_true", help="fine (40k) against coarse (1k) mesh closings")
    parser.add_argument("--tension", type=float, default=12.0, help="--meshes: the closing's last tension (N)")
    args = parser.parse_args()
    if args.meshes:
        args.steps = args.steps or 10
        meshes(args)
    else:
        args.steps = args.steps or 40
        gallery(args)


if __name__ == "__main__":
    main()
