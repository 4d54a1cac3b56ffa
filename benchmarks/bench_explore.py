"""Benchmark of ``softrigid explore`` (prints figures; not a test).

    python benchmarks/bench_explore.py [--designs 2048] [--workers 1 2] [--dask] [--out DIR]

Problem: the paper's power gripper, one finger (``left``: 3 soft joints of 6 strain modes and 2
pieces, 36 variables), its three joint moduli free (log-uniform 1.5-8 MPa, sobol) and three tendon
offsets (a layout variable: three chains, built in full), a 20-step closing sweep to 20 N with
every default metric. Each configuration runs the same space into a fresh folder; the designs per
second of one and of several workers are measured in the same run (the machine is shared: compare
the ratios, not the absolute figures), with the task overhead (1 - compute time / (wall time x
workers)) and the time a 10^6-design run would take at that rate.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from softrigid.app.explore import pin_to_one_core, run_exploration
from softrigid.design.explore import evaluate_chunk
from softrigid.io.space import parse_space


def space(designs: int, chunk_size: int = 0):
    return parse_space({
        "design": "paper_power", "finger": "left", "sampling": "sobol", "samples": designs, "seed": 0,
        "chunk_size": chunk_size,
        "variables": [{"field": "materials.tpu_622.youngs_modulus", "range": [1.5e6, 8.0e6], "scale": "log"},
                      {"field": "materials.tpu_302.youngs_modulus", "range": [1.5e6, 8.0e6], "scale": "log"},
                      {"field": "fingers[*].tendon_offset", "values": [0.005, 0.006, 0.007]}],
        "behaviour": {"tension_max": 20.0, "steps": 20}}, source="bench_explore")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--designs", type=int, default=2048)
    p.add_argument("--chunk-size", type=int, default=0, help="designs per chunk (0: the default rule)")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--dask", action="store_true", help="also run on a local Dask cluster (127.0.0.1) of the "
                                                       "largest worker count")
    p.add_argument("--out", type=Path, default=None, help="keep the results here (default: a temporary folder)")
    args = p.parse_args(argv)
    root = args.out or Path(tempfile.mkdtemp(prefix="bench-explore-"))
    sp = space(args.designs, args.chunk_size)
    # warm the kernel (numba's disk cache) and this process's chains outside the timings
    run_exploration(space(16), root / "warm-up")
    rows = []
    for w in args.workers:
        out = root / f"workers-{w}"
        shutil.rmtree(out, ignore_errors=True)
        cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        if w == 1 and cores is not None:
            pin_to_one_core(0)  # one worker is one core, as each pool worker is
        try:
            s = run_exploration(sp, out, workers=w)
        finally:
            if cores is not None:
                os.sched_setaffinity(0, cores)
        rows.append((f"local, {w} worker{'s' if w > 1 else ''}", s["run"]))
    if args.dask:
        from distributed import Client, LocalCluster

        w = max(args.workers)
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster, Client(cluster) as client:
            for i, worker in enumerate(sorted(client.scheduler_info()["workers"])):
                client.run(pin_to_one_core, i, workers=[worker])  # a core each, as the pool's workers
            client.run(lambda: len(evaluate_chunk(space(16), 0, 4)))  # warm the workers' kernel
            out = root / f"dask-{w}"
            shutil.rmtree(out, ignore_errors=True)
            rows.append((f"dask LocalCluster, {w} workers", run_exploration(sp, out, client=client)["run"]))
    print(f"softrigid explore: {args.designs} designs (paper_power, left finger, 36 variables, 21 tensions, "
          f"all metrics), chunks of {sp.chunk_size}; machine loaded (shared), same run")
    print(f"{'configuration':32s} {'wall (s)':>9s} {'designs/s':>10s} {'ms/design':>10s} {'overhead':>9s} "
          f"{'10^6 designs':>13s}")
    base = rows[0][1]["designs_per_second"]
    for label, r in rows:
        rate = r["designs_per_second"]
        print(f"{label:32s} {r['elapsed_s']:9.1f} {rate:10.1f} {1e3 / rate:10.2f} {100 * r['task_overhead']:8.1f}% "
              f"{1e6 / rate / 60:10.0f} min   (x{rate / base:.2f})")
    if args.out is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
