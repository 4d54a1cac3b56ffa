"""Benchmark of ``softrigid explore`` (prints figures; not a test).

    python benchmarks/bench_explore.py [--designs 8192] [--workers 1 2] [--no-dask] [--space issue moduli]

Problem: the paper's finger (the built-in ``paper_power`` design's ``left`` finger: 3 soft joints
of 6 strain modes and 2 pieces, 36 variables), a 20-step closing sweep to 20 N with every default
metric, in two spaces (sobol sampling):

* ``issue``: the example space of the issue: ``materials.tpu_622.youngs_modulus`` log-uniform
  1-8 MPa and ``fingers[*].tendon_offset`` in [0.004, 0.005, 0.006] (a layout variable: three
  chains per chunk, each swept as one batch);
* ``moduli``: the moduli of the built-in ``paper_power_moduli`` space (``tpu_622`` and ``tpu_302``
  log-uniform 1.5-8 MPa), the layout fixed: one chain, one batch per chunk.

Each configuration (a local pool of 1 and 2 workers, a Dask LocalCluster on 127.0.0.1 of 1 and 2
workers) runs the same space into a fresh folder, in the same run. Printed: wall time, designs per
second (wall), designs per CPU second of the workers (what the machine's load does not change),
the task overhead (1 - compute time / (wall time x workers)) and the wall time of 10^6 designs at
that rate. The machine is shared: compare ratios of one run, not absolute figures.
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

SPACES = {
    "issue": [{"field": "materials.tpu_622.youngs_modulus", "range": [1.0e6, 8.0e6], "scale": "log"},
              {"field": "fingers[*].tendon_offset", "values": [0.004, 0.005, 0.006]}],
    "moduli": [{"field": "materials.tpu_622.youngs_modulus", "range": [1.5e6, 8.0e6], "scale": "log"},
               {"field": "materials.tpu_302.youngs_modulus", "range": [1.5e6, 8.0e6], "scale": "log"}],
}


def space(name: str, designs: int, chunk_size: int = 0):
    return parse_space({
        "design": "paper_power", "finger": "left", "sampling": "sobol", "samples": designs, "seed": 0,
        "chunk_size": chunk_size, "variables": SPACES[name],
        "behaviour": {"tension_max": 20.0, "steps": 20}}, source=f"bench_explore:{name}")


def _warm() -> int:
    """Load the compiled kernel in a Dask worker (numba's disk cache) outside the timings."""
    return len(evaluate_chunk(space("issue", 16), 0, 4))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--designs", type=int, default=8192)
    p.add_argument("--chunk-size", type=int, default=0, help="designs per chunk (0: the default rule)")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--space", nargs="+", choices=sorted(SPACES), default=["issue", "moduli"])
    p.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster runs")
    p.add_argument("--out", type=Path, default=None, help="keep the results here (default: a temporary folder)")
    args = p.parse_args(argv)
    root = args.out or Path(tempfile.mkdtemp(prefix="bench-explore-"))
    run_exploration(space("issue", 16), root / "warm-up")  # numba's disk cache, this process's chains
    rows = []
    for name in args.space:
        sp = space(name, args.designs, args.chunk_size)
        for w in args.workers:
            out = root / f"{name}-local-{w}"
            shutil.rmtree(out, ignore_errors=True)
            cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
            if w == 1 and cores is not None:
                pin_to_one_core(0)  # one worker is one core, as each pool worker is
            try:
                s = run_exploration(sp, out, workers=w)
            finally:
                if cores is not None:
                    os.sched_setaffinity(0, cores)
            rows.append((name, f"local, {w} worker{'s' if w > 1 else ''}", w, s["run"]))
        if not args.no_dask:
            from distributed import Client, LocalCluster

            for w in args.workers:
                with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, Client(cluster) as client:
                    for i, worker in enumerate(sorted(client.scheduler_info()["workers"])):
                        client.run(pin_to_one_core, i, workers=[worker])  # a core each, as the pool's workers
                    client.run(_warm)
                    out = root / f"{name}-dask-{w}"
                    shutil.rmtree(out, ignore_errors=True)
                    r = run_exploration(sp, out, client=client)["run"]
                    rows.append((name, f"dask LocalCluster, {w} worker{'s' if w > 1 else ''}", w, r))
        print(f"{name}: done", file=sys.stderr, flush=True)
    print(f"softrigid explore: {args.designs} designs per configuration (paper_power, left finger, 36 variables, "
          f"21 tensions to 20 N, all metrics), chunks of {space('issue', args.designs, args.chunk_size).chunk_size}; "
          f"machine loaded (2 cores shared with other jobs), every row of one run")
    print(f"{'space':7s} {'configuration':30s} {'wall (s)':>9s} {'designs/s':>10s} {'/CPU s':>8s} {'overhead':>9s} "
          f"{'10^6 designs':>13s}")
    for name in args.space:
        mine = [r for r in rows if r[0] == name]
        base = mine[0][3]["designs_per_second"]
        for _, label, w, r in mine:
            rate = r["designs_per_second"]
            print(f"{name:7s} {label:30s} {r['elapsed_s']:9.1f} {rate:10.1f} {r['designs_per_cpu_second'] * w:8.1f} "
                  f"{100 * r['task_overhead']:8.1f}% {1e6 / rate / 60:9.1f} min   (x{rate / base:.2f})")
    print("/CPU s: designs per CPU second of a worker, times the workers (the rate of the workers on idle cores)")
    if args.out is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
