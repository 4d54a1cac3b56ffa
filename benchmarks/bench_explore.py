"""Benchmark of ``softrigid explore`` (prints figures; not a test).

    python benchmarks/bench_explore.py [--designs 8192] [--workers 1 2] [--no-dask] [--space issue moduli]
                                       [--contact-designs 16] [--grasp-designs 4] [--only-contact]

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
that rate. The machine is shared: compare ratios of one run, not absolute figures. These runs
are contact-free (``behaviour.contact = false``, the ``--no-contact`` exploration), with its
first-contact check of every step.

With contact (the default of ``softrigid explore``), on the built-in spaces ``paper_power_moduli``
(36 variables a finger, both fingers closed) and ``paper_model_million`` (9 variables a finger), their
first ``--contact-designs`` designs one chunk of one design at a time, on one core: the CPU seconds of
each design, split into the free sweep and metrics, the first-contact check of the free path and the
contact solver's closing (:data:`softrigid.design.explore.CONTACT_SECONDS`); the designs per CPU
second and the extrapolated wall time of 10^6 designs on 2 cores (2 x that rate, no overhead). And the
opt-in ``grasp`` metric (a closing on the built-in power scene's cylinder, no pull) per design.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from softrigid.app.explore import pin_to_one_core, run_exploration
from softrigid.design.explore import CONTACT_SECONDS, evaluate_chunk
from softrigid.io.space import parse_space, resolve_space_path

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
        "behaviour": {"tension_max": 20.0, "steps": 20, "contact": False}}, source=f"bench_explore:{name}")


def built_in(name: str, designs: int, **behaviour):
    """A built-in space with its first ``designs`` designs (and ``behaviour`` keys replaced)."""
    path = resolve_space_path(name)
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["samples"] = designs
    data["behaviour"] = {**data.get("behaviour", {}), **behaviour}
    return parse_space(data, path.parent, f"bench_explore:{name}")


def per_design(sp, designs: int) -> tuple[np.ndarray, np.ndarray]:
    """(designs, 3) CPU seconds of each design (the rest, the first-contact check, the contact
    closings), each evaluated alone on this core, and whether each touched along its free path."""
    evaluate_chunk(sp, 0, 1)  # the chains of this process, numba's disk cache
    out, touched = np.zeros((designs, 3)), np.zeros(designs, dtype=bool)
    for i in range(designs):
        k, c = list(CONTACT_SECONDS), time.process_time()
        cols = evaluate_chunk(sp, i, i + 1)
        total = time.process_time() - c
        check, closing = CONTACT_SECONDS[0] - k[0], CONTACT_SECONDS[1] - k[1]
        out[i] = (max(total - check - closing, 0.0), check, closing)
        touched[i] = np.isfinite(cols["contact_tension"][0])
        print(f"  design {i}: {total:7.2f} CPU s (check {check:.3f} s, contact closing {closing:.2f} s)",
              file=sys.stderr, flush=True)
    return out, touched


def contact_report(designs: int, grasp_designs: int) -> None:
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if cores is not None:
        pin_to_one_core(0)
    try:
        rows = []
        for name in ("paper_power_moduli", "paper_model_million"):
            rows.append((name, *per_design(built_in(name, designs), designs)))
        grasp = None
        if grasp_designs:
            from softrigid.examples import scene_path

            folder = scene_path("paper_power_cylinder").parent / "designs"
            sp = parse_space({"design": "paper_power_wide.toml", "sampling": "sobol", "samples": grasp_designs,
                              "seed": 0, "finger": "left",
                              "variables": [{"field": "materials.tpu_302.youngs_modulus", "range": [2.0e6, 4.0e6]}],
                              "behaviour": {"tension_max": 12.0, "steps": 12, "metrics": ["grasp"],
                                            "contact": False, "scene": "paper_power_cylinder"}}, folder)
            evaluate_chunk(sp, 0, 1)
            c = time.process_time()
            got = [evaluate_chunk(sp, i, i + 1) for i in range(grasp_designs)]
            grasp = (time.process_time() - c) / grasp_designs
            held = sum(bool(g["grasp_converged"][0]) and g["grasp_contacts"][0] > 0 for g in got)
            force = np.mean([g["grasp_normal_force"][0] for g in got])
    finally:
        if cores is not None:
            os.sched_setaffinity(0, cores)
    print(f"softrigid explore with contact: the first {designs} designs of each built-in space, one at a time on one "
          f"core (CPU seconds; 21 tensions to 20 N, the space's metrics)")
    print(f"{'space':20s} {'touched':>8s} {'CPU s/design':>13s} {'median':>8s} {'max':>8s} {'designs/CPU s':>14s} "
          f"{'contact share':>14s} {'(check':>7s} {'closing)':>9s} {'10^6 on 2 cores':>16s}")
    for name, t, touched in rows:
        per = t.sum(axis=1)
        rate = 1.0 / per.mean()
        share = t[:, 1:].sum() / t.sum()
        wall = 1e6 / (2 * rate)
        print(f"{name:20s} {int(touched.sum()):4d}/{len(per):<3d} {per.mean():13.3f} {np.median(per):8.3f} "
              f"{per.max():8.2f} {rate:14.3f} {100 * share:13.1f}% {100 * t[:, 1].sum() / t.sum():6.1f}% "
              f"{100 * t[:, 2].sum() / t.sum():8.1f}% {wall / 86400:11.1f} days")
    print("target (issue 23): 10^6 designs of the 36-variable finger in 10 min on 2 cores, i.e. 833 designs/CPU s")
    if grasp is not None:
        print(f"grasp metric (closing on the power scene's cylinder, 12 steps to 12 N, no pull): {grasp:.3f} CPU "
              f"s/design, {2 / grasp:.1f} designs/s on 2 cores (target: 20 designs/s with one pull); "
              f"{held}/{grasp_designs} closed converged on the cylinder, mean normal force {force:.2f} N")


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
    p.add_argument("--contact-designs", type=int, default=16, help="designs of each built-in space with contact")
    p.add_argument("--grasp-designs", type=int, default=4, help="designs of the grasp metric (0: skip)")
    p.add_argument("--only-contact", action="store_true", help="only the runs with contact and the grasp metric")
    args = p.parse_args(argv)
    if args.contact_designs:
        contact_report(args.contact_designs, args.grasp_designs)
    if args.only_contact:
        return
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
    print(f"softrigid explore --no-contact: {args.designs} designs per configuration (paper_power, left finger, 36 variables, "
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
