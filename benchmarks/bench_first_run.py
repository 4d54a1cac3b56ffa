"""Benchmark of a command's start (prints figures; not a test): the first ``softrigid demo`` of a
fresh install, the next one, and ``softrigid solve paper_power --json`` as a process.

    python benchmarks/bench_first_run.py [--no-cold] [--repeats 5] [--kernels] [--cache DIR]

Each command runs as its own process (``python -m softrigid ...``, the softrigid this script
imports), with numba's disk cache in a temporary folder (``NUMBA_CACHE_DIR``):

* cold demo: ``softrigid demo --out DIR`` with that folder empty, as on a fresh install: every
  kernel the demo calls is compiled (issue 21's target: within 60 s on 2 cores);
* warm demo: the same command again, its kernels loaded from the cache;
* solve: ``softrigid solve paper_power --json``, ``--repeats`` times, with the cache warm
  (issue 21's target: under 0.4 s); it loads no compiled kernel (one equilibrium per finger
  runs on the numpy reference, :func:`softrigid.mechanics.statics.backend_for`).

Every figure is the wall-clock time and the CPU time of the child process (user + system,
from ``os.wait4``): on a machine shared with other jobs the wall clock also counts the waits
for a core; the CPU time is what the command costs. The load average is printed before and
after. Python's own bytecode cache is on for the children (as after ``pip install``) even
where ``PYTHONDONTWRITEBYTECODE`` is set for this process.

``--cache DIR``: numba's cache in ``DIR`` (emptied first) instead of a temporary folder, kept
warm for later runs (of ``benchmarks/bench_grasp.py``, say: ``NUMBA_CACHE_DIR=DIR``).

``--kernels``: the cold demo's compilations, the kernels taking the longest first (numba's
``numba:compile`` events recorded in the child: each kernel's own time, its callees' not).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import softrigid

# run in the child with --kernels: softrigid's CLI under a recorder of numba's compile events
_RECORDER = r"""
import json, sys, time
from numba.core import event
stack, out = [], []
class Recorder(event.Listener):
    def on_start(self, ev):
        stack.append([time.perf_counter(), 0.0])
    def on_end(self, ev):
        start, inner = stack.pop()
        took = time.perf_counter() - start
        if stack:
            stack[-1][1] += took
        f = getattr((ev.data or {}).get("dispatcher"), "py_func", None)
        out.append([f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', '?')}", took - inner])
event.register("numba:compile", Recorder())
from softrigid.app.cli import main
try:
    main(sys.argv[2:], prog_name="softrigid")
finally:
    json.dump(out, open(sys.argv[1], "w"))
"""


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def run(args: list, cache: Path, record: Path | None = None) -> tuple[float, float, int, str]:
    """Wall and CPU (user + system) seconds of ``python -m softrigid ARGS`` (or, with
    ``record``, of the recorder), its exit code and its stderr."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    command = [sys.executable, "-c", _RECORDER, str(record)] if record else [sys.executable, "-m", "softrigid"]
    start = time.perf_counter()
    child = subprocess.Popen(command + args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = child.stderr.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_utime + usage.ru_stime, child.returncode, err


def report(label: str, wall: float, cpu: float, code: int) -> None:
    print(f"  {label:<34s} {wall:8.2f} s wall {cpu:8.2f} s CPU" + ("" if code == 0 else f"   (exit {code})"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-cold", action="store_true", help="skip the cold demo (minutes)")
    parser.add_argument("--repeats", type=int, default=5, help="runs of the solve process")
    parser.add_argument("--kernels", action="store_true", help="list the cold demo's compilations")
    parser.add_argument("--cache", type=Path, default=None, help="numba's cache folder (emptied first, kept)")
    a = parser.parse_args()
    print(f"softrigid {Path(softrigid.__file__).parent}, {os.cpu_count()} cores, load average {load()}")
    with tempfile.TemporaryDirectory(prefix="softrigid-first-run-") as tmp:
        cache, out = a.cache or Path(tmp) / "numba-cache", Path(tmp) / "demo-output"
        if cache.exists():
            shutil.rmtree(cache)
        cache.mkdir(parents=True)
        demo = ["demo", "--out", str(out)]
        if not a.no_cold:
            record = Path(tmp) / "compilations.json" if a.kernels else None
            wall, cpu, code, err = run(demo, cache, record)
            report("cold demo (empty numba cache)", wall, cpu, code)
            notices = [line for line in err.splitlines() if line.startswith("softrigid: compiling")]
            print(f"    {len(notices)} compile notices on stderr" + "".join(f"\n      {n}" for n in notices))
            if record is not None:
                times = {}
                for name, took in json.loads(record.read_text()):
                    n, t = times.get(name, (0, 0.0))
                    times[name] = (n + 1, t + took)
                total = sum(t for _, t in times.values())
                print(f"    {sum(n for n, _ in times.values())} compilations of {len(times)} functions, "
                      f"{total:.1f} s (wall) in all; the longest:")
                for name, (n, t) in sorted(times.items(), key=lambda kv: -kv[1][1])[:15]:
                    print(f"      {t:6.2f} s  x{n}  {name}")
        else:  # the cache warmed by one demo, not timed
            run(demo, cache)
        wall, cpu, code, err = run(demo, cache)
        report("warm demo", wall, cpu, code)
        if "softrigid: compiling" in err:
            print("    (it compiled again: the cache did not hold every kernel)")
        solve = ["solve", "paper_power", "--json"]
        run(solve, cache)  # Python's bytecode cache written
        runs = [run(solve, cache) for _ in range(a.repeats)]
        walls, cpus = [r[0] for r in runs], [r[1] for r in runs]
        report(f"solve paper_power --json (median of {a.repeats})", statistics.median(walls),
               statistics.median(cpus), max(r[2] for r in runs))
        print(f"    fastest {min(walls):.3f} s wall, {min(cpus):.3f} s CPU; a bare interpreter "
              f"({sys.executable} -c pass): {run_bare():.3f} s wall")
    print(f"load average after: {load()}")


def run_bare() -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
