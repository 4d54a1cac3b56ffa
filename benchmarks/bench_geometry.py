"""Time per `softrigid.geometry.distance` call, per shape pair (prints figures; not a test).

    python benchmarks/bench_geometry.py [--calls 2000]

Each pair is posed at random with gaps spread over [-3, 3] mm (near contact, where a
contact solver calls it); the figure is the median over calls of the wall-clock time of one
call, on this machine. ``method`` says how the pair is computed (closed form, coal's
GJK/EPA, or coal then the exact polytope-cylinder candidates).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from softrigid.geometry import Box, Capsule, ConvexMesh, Cylinder, Plane, Sphere, distance, method

PAIRS = {
    "sphere-sphere": (Sphere(0.01), Sphere(0.02)),
    "plane-box": (Plane(), Box((0.03, 0.02, 0.04))),
    "plane-cylinder": (Plane(), Cylinder(0.0425, 0.1)),
    "sphere-box": (Sphere(0.01), Box((0.03, 0.02, 0.04))),
    "capsule-capsule": (Capsule(0.005, 0.02), Capsule(0.01, 0.03)),
    "box-box": (Box((0.025, 0.016, 0.015)), Box((0.025, 0.025, 0.025))),
    "box-capsule": (Box((0.025, 0.016, 0.015)), Capsule(0.01, 0.05)),
    "box-mesh (40 points)": (Box((0.025, 0.016, 0.015)),
                             ConvexMesh.from_points(np.random.default_rng(0).normal(size=(40, 3)) * 0.01)),
    "box-cylinder": (Box((0.025, 0.016, 0.015)), Cylinder(0.0425, 0.1)),
    "cylinder-cylinder": (Cylinder(0.01, 0.03), Cylinder(0.02, 0.05)),
}


def poses(a, b, n, rng):
    """n pose pairs of a and b with gaps in [-3, 3] mm."""
    out = []
    while len(out) < n:
        ga, gb = np.eye(4), np.eye(4)
        ga[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        gb[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        gb[:3, 3] = rng.normal(size=3) * 0.05
        target = rng.uniform(-3e-3, 3e-3)
        for _ in range(4):
            p = distance(a, ga, b, gb)
            gb[:3, 3] += (target - p.gap) * p.normal
        out.append((ga, gb))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    print(f"{'pair':<22} {'method':<12} {'median':>9} {'p90':>9}   (one distance call, {args.calls} calls)")
    for name, (a, b) in PAIRS.items():
        cases = poses(a, b, min(args.calls, 200), rng)
        times = []
        for k in range(args.calls):
            ga, gb = cases[k % len(cases)]
            t0 = time.perf_counter()
            distance(a, ga, b, gb)
            times.append(time.perf_counter() - t0)
        times = np.array(times) * 1e6
        print(f"{name:<22} {method(a, b):<12} {np.median(times):7.1f} us {np.percentile(times, 90):7.1f} us")


if __name__ == "__main__":
    main()
