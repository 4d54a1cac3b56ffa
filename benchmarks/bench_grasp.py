"""Benchmark of grasping (prints figures; not a test): softrigid's contact statics and MuJoCo
settling the exported lumped gripper on the same object, in one run.

    python benchmarks/bench_grasp.py [--scene paper_power_cylinder] [--direction 1 0 0] [--repeats 3]
                                     [--no-resist] [--no-mujoco]

softrigid (the scene's gripper, the paper's soft joints: six strain modes, two pieces each):
the time per closing step of ``close_on`` (the scene's 40 steps to 12 N, objects held), the whole
40-step closing, and a ``resist`` search (after a closing; by default the horizontal pull, the
paper's 50 N test). Then the lumped gripper (``lumped_gripper(g, "mid")``, hinges) closed by
softrigid, and by MuJoCo (``validation/mujoco_contact.py``: its MJCF from softrigid's export,
the object and palm as fixed geoms, the motor ramped over 0.5 s of simulated time and held
until ``max |qvel| < 1e-8 rad/s``; wall-clock time to rest, model compile excluded). MuJoCo
runs with the settings that reproduce softrigid's forces (``tc = 2 ms``, ``d = 0.99``, time step
``tc / 20``) and, for speed, with the export's 1 ms step and a contact that time step can resolve
(``tc = 10 ms``, ``d = 0.9``), whose force error is printed with it. The ratios are MuJoCo's time
over softrigid's for the same job: the grasp at rest. All wall-clock, on this machine, one process.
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


def timed(fun, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def step_times(scene) -> list[float]:
    """Each step of the scene's closing, timed alone (the loop of ``close_on``, tension control)."""
    solver = solver_for(scene)
    solver.hold(True)
    motor = scene.motor
    out = []
    for t in np.linspace(motor.tension_max / motor.steps, motor.tension_max, motor.steps):
        t0 = time.perf_counter()
        res = solver.step(tensions=scene.gripper.tensions(t))
        out.append(time.perf_counter() - t0)
        if not res.converged:
            raise RuntimeError(f"the closing failed at {t:g} N: {res.message}")
    return out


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

    t0 = time.perf_counter()
    close_on(scene)  # loads (or compiles) the numba kernel
    rows.append(("softrigid: first closing (loads the compiled kernel)", time.perf_counter() - t0,
                 "~20 s more the very first time: numba compiles into its disk cache"))

    steps = step_times(scene)
    rows.append((f"softrigid: one closing step (median of {len(steps)})", statistics.median(steps),
                 f"min {min(steps) * 1e3:.1f} ms, max {max(steps) * 1e3:.1f} ms; contacts from the first touch on"))
    t_close, (_, grasp) = timed(lambda: close_on(scene), args.repeats)
    last = grasp.steps[-1]
    normal = [sum(c.normal_force for c in last.contacts if c.finger == f.name) for f in scene.gripper.fingers]
    rows.append((f"softrigid: {len(grasp.steps)}-step closing to {last.tension:g} N (whole)", t_close,
                 f"{'converged' if grasp.converged else 'FAILED'}; per step {t_close / len(grasp.steps) * 1e3:.1f} ms; "
                 f"normal force per finger {', '.join(f'{v:.4f}' for v in normal)} N"))

    if not args.no_resist:
        closing = close_on(scene)
        t0 = time.perf_counter()
        r = resist(scene, args.direction, closing=closing)
        t_resist = time.perf_counter() - t0
        rows.append((f"softrigid: resist search along {tuple(args.direction)} (after a closing)", t_resist,
                     f"holds {r.max_force:g} N, fails by {r.failure}; {len(r.history)} held load steps"))

    t_lumped = None
    mujoco_rows = []
    try:
        from validation.mujoco_contact import MujocoContactSettings, lumped_scene, mujoco_grasp, softrigid_grasp
    except ImportError as err:  # pragma: no cover
        print(f"(validation/mujoco_contact.py not importable: {err})")
        args.no_mujoco = True
    if not args.no_mujoco:
        lumped = lumped_scene(scene, "mid")
        t_lumped, ours = timed(lambda: softrigid_grasp(lumped), args.repeats)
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
                runs = [mujoco_grasp(lumped, ours.tension, settings) for _ in range(args.repeats)]
                t_mj = statistics.median(r.seconds for r in runs)
                m = runs[-1]
                err = m.normal_force / ours.normal_force - 1  # per finger
                mujoco_rows.append((label, t_mj, m, err, settings.timestep))

    print(f"\ngrasp benchmark: scene {scene.name} ({os.cpu_count()} cores)")
    for name, t, note in rows:
        print(f"  {name:66s} {t * 1e3:10.1f} ms   {note}")
    if mujoco_rows:
        print("\nMuJoCo on the same lumped gripper and object (ratio = MuJoCo time / softrigid time)")
        for name, t, m, err, dt in mujoco_rows:
            print(f"  {name:66s} {t * 1e3:10.1f} ms   {m.steps} steps, {m.steps * dt:.3f} s simulated, "
                  f"{'at rest' if m.settled else 'NOT at rest'}; normal force vs softrigid lumped "
                  f"{', '.join(f'{e:+.1e}' for e in err)}, "
                  f"friction/normal {np.mean(m.friction_force / m.normal_force):.3f}; "
                  f"ratio {t / t_lumped:.3f} vs softrigid lumped, {t / t_close:.3f} vs softrigid soft")


if __name__ == "__main__":
    main()
