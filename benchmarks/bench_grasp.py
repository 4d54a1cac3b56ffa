"""Benchmark of grasping (prints figures; not a test): softrigid's contact statics and MuJoCo
settling the exported lumped gripper on the same object, in one run.

    python benchmarks/bench_grasp.py [--scene paper_power_cylinder] [--direction 1 0 0] [--repeats 3]
                                     [--no-resist] [--no-mujoco]

softrigid (the scene's gripper, the paper's soft joints: six strain modes, two pieces each):
the time per closing step of ``close_on`` (the scene's 40 steps to 12 N, objects held), the whole
40-step closing, the same with the object let go where both fingers touch it (``release=True``:
the steps with the object free, the fingers' and its unknowns together), and ``resist`` pulls under displacement control (after a closing): along
``--direction`` (default the in-plane horizontal pull) and across the gripper plane (palm z, the paper's 50 N test). Then the lumped gripper (``lumped_gripper(g, "mid")``, hinges) closed by
softrigid, and by MuJoCo (``validation/mujoco_contact.py``: its MJCF from softrigid's export,
the object and palm as fixed geoms, the motor ramped over 0.5 s of simulated time and held
until ``max |qvel| < 1e-8 rad/s``; the whole call timed, model compile from the MJCF text
included as softrigid's set-up is; the stepping alone is printed beside it). MuJoCo
runs with the settings that reproduce softrigid's forces (``tc = 2 ms``, ``d = 0.99``, time step
``tc / 20``) and, for speed, with the export's 1 ms step and a contact that time step can resolve
(``tc = 10 ms``, ``d = 0.9``), whose force error is printed with it. The ratios are MuJoCo's time
over softrigid's for the same job: the grasp at rest. Every figure is given as wall-clock time
and as the CPU time of this process (``time.process_time``: on a machine shared with other
jobs the wall clock also counts the waits for a core; the CPU time is what the job costs),
medians of ``--repeats`` runs, in one process (and the fastest run's, in the notes: a host
that lends its cores to others slows every run alike, by up to 2x on this machine); the ratios
use the same clock on both sides.
Issue 9's targets (2 cores): a closing step <= 5 ms, the 40-step closing < 0.5 s, resist < 2 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # validation/ (not installed)

from softrigid.analysis.grasping import close_on, resist, solver_for  # noqa: E402
from softrigid.io.scene import load_scene  # noqa: E402


class Clock:
    """Wall-clock and process CPU time (s) of a block."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


def timed(fun, repeats):
    """Median wall and CPU times (s) of ``repeats`` calls, the last result, and the fastest
    call's CPU time (s)."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        with Clock() as c:
            out = fun()
        walls.append(c.wall)
        cpus.append(c.cpu)
    return (statistics.median(walls), statistics.median(cpus)), out, min(cpus)


def step_times(scene, release: bool = False) -> tuple[list[float], list[float], int]:
    """Each step of the scene's closing (``close_on``), timed alone: wall and CPU times (s)
    per step, and the evaluations of those steps. With ``release`` (the object let go where
    both fingers touch it), the steps taken with the object free only (its release, eight
    steps of the fixture letting go, not counted)."""
    solver = solver_for(scene)
    walls, cpus, spent = [], [], [0]
    step = solver.step

    def timed_step(*args, **kwargs):
        free, before = bool(solver.problem.free), solver.problem.evaluations
        with Clock() as c:
            res = step(*args, **kwargs)
        if (free or not release) and kwargs.get("external") is None:
            walls.append(c.wall)
            cpus.append(c.cpu)
            spent[0] += solver.problem.evaluations - before
        return res

    solver.step = timed_step
    _, grasp = close_on(scene, solver=solver, release=release)
    if not grasp.converged:
        raise RuntimeError(f"the closing failed at {grasp.steps[-1].tension:g} N: {grasp.steps[-1].message}")
    return walls, cpus, spent[0]


def step_row(label: str, runs) -> tuple:
    """The row of closing steps timed in ``runs`` (each :func:`step_times`' output): the
    median over the runs of each run's median step, wall and CPU, and the fastest run's."""
    walls = [statistics.median(w) for w, _, _ in runs]
    cpus = [statistics.median(c) for _, c, _ in runs]
    steps = sum(len(c) for _, c, _ in runs)
    evaluations = sum(e for _, _, e in runs)
    every = [t for _, c, _ in runs for t in c]
    return (f"softrigid: {label} (median of {len(runs[0][1])}, {len(runs)} runs)",
            (statistics.median(walls), statistics.median(cpus)),
            f"fastest run {min(cpus) * 1e3:.1f} ms CPU; steps CPU min {min(every) * 1e3:.1f} ms, max "
            f"{max(every) * 1e3:.1f} ms; {evaluations / steps:.2f} evaluations per step; target <= 5 ms")


def ms(t) -> str:
    return f"{t[0] * 1e3:9.1f} {t[1] * 1e3:9.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", default="paper_power_cylinder")
    parser.add_argument("--direction", type=float, nargs=3, default=(1.0, 0.0, 0.0),
                        help="resist: the pull on the object (palm frame); default horizontal")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-resist", action="store_true")
    parser.add_argument("--no-mujoco", action="store_true")
    args = parser.parse_args()

    scene = load_scene(args.scene)
    if scene.motor.control != "tension":
        raise SystemExit("this benchmark drives the motor in tension: give a tension-controlled scene")
    rows = []

    with Clock() as c:
        close_on(scene)  # loads (or compiles) the numba kernel
    rows.append(("softrigid: first closing (loads the compiled kernels)", (c.wall, c.cpu),
                 "~30 s more the very first time: numba compiles into its disk cache"))

    rows.append(step_row("one closing step", [step_times(scene) for _ in range(args.repeats)]))
    t_close, (_, grasp), fastest = timed(lambda: close_on(scene), args.repeats)
    last = grasp.steps[-1]
    normal = [sum(c.normal_force for c in last.contacts if c.finger == f.name) for f in scene.gripper.fingers]
    rows.append((f"softrigid: {len(grasp.steps)}-step closing to {last.tension:g} N (whole)", t_close,
                 f"{'converged' if grasp.converged else 'FAILED'}; fastest {fastest * 1e3:.0f} ms CPU; CPU per step "
                 f"{t_close[1] / len(grasp.steps) * 1e3:.1f} ms; normal force per finger {', '.join(f'{v:.4f}' for v in normal)} N; target < 500 ms"))
    # the object free (issue 9's "free cylinder": the fingers' and the object's unknowns
    # together), let go where both fingers touch it
    rows.append(step_row("one closing step, the object free",
                         [step_times(scene, release=True) for _ in range(args.repeats)]))
    t_free, (_, grasp_free), fastest_free = timed(lambda: close_on(scene, release=True), args.repeats)
    last = grasp_free.steps[-1]
    normal = [sum(c.normal_force for c in last.contacts if c.finger == f.name) for f in scene.gripper.fingers]
    rows.append((f"softrigid: {len(grasp_free.steps)}-step closing to {last.tension:g} N, the object let go (whole)",
                 t_free, f"{'converged' if grasp_free.converged else 'FAILED'}; fastest {fastest_free * 1e3:.0f} ms CPU; "
                 f"normal force per finger "
                 f"{', '.join(f'{v:.4f}' for v in normal)} N; target < 500 ms"))

    if not args.no_resist:
        directions = [tuple(args.direction)] + ([(0.0, 0.0, 1.0)] if tuple(args.direction) != (0.0, 0.0, 1.0) else [])
        for direction in directions:  # the pull asked for, and the pull across the plane (a certified failure)
            walls, cpus = [], []
            for _ in range(args.repeats):  # each after its own closing (not timed)
                closing = close_on(scene)
                before = closing[0].problem.evaluations
                with Clock() as c:
                    r = resist(scene, direction, closing=closing)
                spent = closing[0].problem.evaluations - before
                walls.append(c.wall)
                cpus.append(c.cpu)
            rows.append((f"softrigid: resist search along {direction} (after a closing)",
                         (statistics.median(walls), statistics.median(cpus)),
                         f"fastest {min(cpus) * 1e3:.0f} ms CPU; largest force {r.max_force:.4g} N at "
                         f"{1e3 * (r.peak_displacement or 0.0):.3g} mm, {r.failure} "
                         f"({'certified' if r.certified else 'not certified'}); {len(r.history)} pull steps; "
                         f"{spent} evaluations ({statistics.median(cpus) / max(spent, 1) * 1e3:.2f} ms CPU each); "
                         f"target < 2000 ms"))

    t_lumped = None
    mujoco_rows = []
    try:
        from validation.mujoco_contact import MujocoContactSettings, lumped_scene, mujoco_grasp, softrigid_grasp
    except ImportError as err:  # pragma: no cover
        print(f"(validation/mujoco_contact.py not importable: {err})")
        args.no_mujoco = True
    if not args.no_mujoco:
        lumped = lumped_scene(scene, "mid")
        t_lumped, ours, _ = timed(lambda: softrigid_grasp(lumped), args.repeats)
        rows.append((f"softrigid: the lumped gripper (hinges), {ours.steps}-step closing", t_lumped,
                     f"normal force per finger {', '.join(f'{v:.4f}' for v in ours.normal_force)} N"))
        try:
            import mujoco  # noqa: F401
        except ImportError as err:
            print(f"(MuJoCo not installed: {err}; pip install mujoco)")
        else:
            for label, settings in (
                    ("MuJoCo: lumped MJCF settled to rest (tc 2 ms, d 0.99, step 0.1 ms)", MujocoContactSettings()),
                    ("MuJoCo: the same at the export's 1 ms step (tc 10 ms, d 0.9)",
                     MujocoContactSettings(timeconst=0.01, impedance=0.9, timestep=1e-3))):
                mujoco_grasp(lumped, ours.tension, settings)  # warm up
                runs = []
                t_mj, m, _ = timed(lambda: runs.append(mujoco_grasp(lumped, ours.tension, settings)) or runs[-1],
                                args.repeats)
                stepping = statistics.median(r.seconds for r in runs)
                err = m.normal_force / ours.normal_force - 1  # per finger
                mujoco_rows.append((label, t_mj, m, err, settings.timestep, stepping))

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\ngrasp benchmark: scene {scene.name} ({os.cpu_count()} cores, load average {load:.2f} at the end)")
    print(f"  {'':66s} {'wall ms':>9s} {'CPU ms':>9s}")
    for name, t, note in rows:
        print(f"  {name:66s} {ms(t)}   {note}")
    if mujoco_rows:
        print("\nMuJoCo on the same lumped gripper and object (ratio = MuJoCo time / softrigid time, CPU)")
        for name, t, m, err, dt, stepping in mujoco_rows:
            print(f"  {name:66s} {ms(t)}   {m.steps} steps ({stepping * 1e3:.1f} ms wall stepping), "
                  f"{m.steps * dt:.3f} s simulated, "
                  f"{'at rest' if m.settled else 'NOT at rest'}; normal force vs softrigid lumped "
                  f"{', '.join(f'{e:+.1e}' for e in err)}, "
                  f"friction/normal {np.mean(m.friction_force / m.normal_force):.3f}; "
                  f"ratio {t[1] / t_lumped[1]:.3f} vs softrigid lumped, {t[1] / t_close[1]:.3f} vs softrigid soft "
                  f"(wall {t[0] / t_lumped[0]:.3f}, {t[0] / t_close[0]:.3f})")


if __name__ == "__main__":
    main()
