"""Benchmark of the soft-rigid statics core (prints figures; not a test).

    python benchmarks/bench_core.py [--batch 10000] [--sweep-designs 10000] [--no-peers]

Problem: one finger of the built-in ``paper_power`` gripper with the paper's model
(3 modules, one constant-strain piece each, torsion and both bendings: 9 variables),
tendon tension 2 N, gravity; the peers solve the same finger (benchmarks/peers; their
geometry is that of the peers' scripts, 15 x 4 mm joints, within 1e-9 m of softrigid).
Also the built-in default model (six modes, two pieces: 36 variables). All timings are wall-clock on this machine, in one
run, so that the ratios compare like with like. The batched rows solve 10^4 designs (random moduli) at once with 1 and
2 threads; the sweep rows run the exploration's kernel (:func:`softrigid.mechanics.sweeps.sweep_designs`): 10^4 designs
x 20 tension steps, each step warm-started, and extrapolate its rate to 10^6 designs. On a machine shared with other
work the wall-clock rates fall; the bracketed figures use the process CPU time instead (what the rate would be with
the cores free).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "peers"))

from softrigid.mechanics import statics, sweeps  # noqa: E402
from softrigid.mechanics.chain import Chain  # noqa: E402
from softrigid.analysis.gripper import closing_sweep  # noqa: E402
from softrigid.io.design import load_design  # noqa: E402

TENSION = 2.0


def timed(fun, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=10_000)
    parser.add_argument("--sweep-designs", type=int, default=10_000)
    parser.add_argument("--no-peers", action="store_true")
    args = parser.parse_args()

    from dataclasses import replace

    gripper = load_design("paper_power")
    default = gripper.fingers[0]
    # the paper's model (torsion and both bendings, one piece: 9 variables), as the peers solve it
    # with the peers' joint section (15 x 4 mm, benchmarks/peers), so that all solve one problem
    from softrigid.model import Section

    peer_section = Section.rectangle(0.015, 0.004)
    paper = replace(default, modules=tuple(replace(m, joint=replace(m.joint, strain_modes=("kx", "ky", "kz"), pieces=1,
                                                                    section=peer_section))
                                           for m in default.modules))
    chain = Chain.from_finger(paper)
    # the peers' finger lies along +x and closes toward +y: same finger, base at the origin
    finger_x = replace(paper, base_position=(0.0, 0.0, 0.0), base_rpy=(0.0, 0.0, 0.0))
    chain_x = Chain.from_finger(finger_x)
    chain_default = Chain.from_finger(default)
    g = np.asarray(gripper.gravity)
    rows = []

    fast = statics.SolverOptions(backend="compiled")
    reference = statics.SolverOptions(backend="numpy")
    t0 = time.perf_counter()
    statics.solve(chain_x, TENSION, g, options=fast)  # loads (or compiles) the kernel
    rows.append(("softrigid: loading the compiled kernel (once per process)", time.perf_counter() - t0,
                 "~20 s the very first time: numba compiles it into its disk cache"))
    t_rest, eq = timed(lambda: statics.solve(chain_x, TENSION, g, options=fast).raise_if_failed(), 30)
    rows.append(("softrigid: one equilibrium from rest", t_rest, f"{int(eq.iterations)} Newton iterations"))
    q_prev = eq.q
    t_warm, eq_w = timed(lambda: statics.solve(chain_x, TENSION * 1.01, g, q0=q_prev, options=fast)
                         .raise_if_failed(), 30)
    rows.append(("softrigid: warm-started equilibrium (T + 1%)", t_warm, f"{int(eq_w.iterations)} iterations"))
    t_np, _ = timed(lambda: statics.solve(chain_x, TENSION, g, options=reference).raise_if_failed(), 10)
    rows.append(("softrigid, numpy reference backend: from rest", t_np, f"{t_np / t_rest:.0f}x the compiled time"))

    t_def, eq_d = timed(lambda: statics.solve(chain_default, TENSION, g, options=fast).raise_if_failed(), 30)
    rows.append((f"softrigid: built-in default model ({chain_default.dof} variables), from rest", t_def,
                 f"{int(eq_d.iterations)} iterations"))

    rng = np.random.default_rng(0)
    moduli = rng.uniform(1.5e6, 7.0e6, size=(args.batch, 3))
    statics.solve(chain, TENSION, g, joint_values=moduli[:64], options=fast)  # the batch path's threads
    for threads in (1, 2):
        c0 = time.process_time()
        t_batch, batch = timed(lambda: statics.solve(chain, TENSION, g, joint_values=moduli,
                                                     options=replace(fast, threads=threads)), 3)
        cpu = (time.process_time() - c0) / 3
        rows.append((f"softrigid: {args.batch} designs batched, {threads} thread(s) (per equilibrium)",
                     t_batch / args.batch,
                     f"{args.batch / t_batch:,.0f} equilibria/s, {batch.converged.mean() * 100:.2f}% converged "
                     f"[CPU time {cpu:.3f} s: {threads * args.batch / cpu:,.0f}/s on {threads} free core(s)]"))

    # the exploration's kernel: designs x a 20-step tension sweep, each step warm-started
    sweep_tensions = np.linspace(TENSION / 20, TENSION, 20)
    designs = rng.uniform(1.5e6, 7.0e6, size=(args.sweep_designs, 3))
    stack = sweeps.DesignStack.from_joint_values(chain, designs)
    sweeps.sweep_designs(sweeps.DesignStack.from_joint_values(chain, designs[:8]), sweep_tensions, g)
    for threads in (1, 2):
        t0, c0 = time.perf_counter(), time.process_time()
        swept = sweeps.sweep_designs(stack, sweep_tensions, g, threads=threads)
        t_sw, cpu = time.perf_counter() - t0, time.process_time() - c0
        rate = args.sweep_designs / t_sw
        free = threads * args.sweep_designs / cpu
        rows.append((f"softrigid: {args.sweep_designs} designs x 20-step sweep, {threads} thread(s) (per design)",
                     t_sw / args.sweep_designs,
                     f"{rate:,.0f} designs/s ({20 * rate:,.0f} equilibria/s, {swept.iterations.mean():.2f} "
                     f"iterations/step, {swept.converged.mean() * 100:.2f}% converged); 10^6 designs: "
                     f"{1e6 / rate / 60:.1f} min (extrapolated) [CPU time: {free:,.0f} designs/s, "
                     f"{1e6 / free / 60:.1f} min on {threads} free core(s)]"))

    tensions = np.linspace(0.0, 2.5, 101)
    t0 = time.perf_counter()
    sweep = closing_sweep(chain, tensions, g, options=fast)
    t_sweep = time.perf_counter() - t0
    rows.append(("softrigid: 100-step closing sweep (whole)", t_sweep,
                 f"{'all converged' if sweep.all_converged else 'FAILED'}, "
                 f"{sweep.iterations.mean():.1f} iterations per step"))

    env = dict(os.environ)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "softrigid.app.cli", "solve", "paper_power", "--json"], check=True,
                   capture_output=True, env=env)
    t_cli = time.perf_counter() - t0
    rows.append(("command line: `softrigid solve paper_power --json`", t_cli, "process start to exit"))

    peers = []
    if not args.no_peers:
        try:
            import mujoco_finger

            mujoco_finger.solve(TENSION, tuple(g))  # build and cache the model
            t_mj, r = timed(lambda: mujoco_finger.solve(TENSION, tuple(g), hinge="mid", tendon="spatial"), 30)
            t_mjw, _ = timed(lambda: mujoco_finger.solve(TENSION * 1.01, tuple(g), q0=r["q"]), 30)
            peers.append(("MuJoCo lumped hinges (3 dof, FD Newton), from rest", t_mj, t_rest))
            peers.append(("MuJoCo lumped hinges, warm-started", t_mjw, t_warm))
        except ImportError as err:
            print(f"(MuJoCo not installed: {err})")
        try:
            import soromox_finger

            t0 = time.perf_counter()
            r = soromox_finger.solve(TENSION, tuple(g), routing="holes")
            t_first = time.perf_counter() - t0
            t_sx, r = timed(lambda: soromox_finger.solve(TENSION, tuple(g), routing="holes"), 20)
            t_sxw, _ = timed(lambda: soromox_finger.solve(TENSION * 1.01, tuple(g), routing="holes", q0=r["q"]), 20)
            err = np.abs(np.asarray(r["tip_position"]) - eq.tip_position).max()
            peers.append((f"soromox PCS (same model, jit Newton), from rest [first call {t_first:.1f} s; "
                          f"tips agree to {err:.1e} m]", t_sx, t_rest))
            peers.append(("soromox PCS, warm-started", t_sxw, t_warm))
        except ImportError as err:
            print(f"(soromox not installed: {err})")

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\nsoftrigid statics benchmark ({os.cpu_count()} cores; load average {load:.2f} at the end: "
          "above ~0.5 other processes share the cores and the figures are slower)")
    for name, t, note in rows:
        print(f"  {name:58s} {t * 1e3:10.3f} ms   {note}")
    if peers:
        print("\npeers on the same finger (ratio = peer time / softrigid time; > 1: softrigid faster)")
        for name, t, ours in peers:
            print(f"  {name:58s} {t * 1e3:10.3f} ms   ratio {t / ours:6.2f}")


if __name__ == "__main__":
    main()
