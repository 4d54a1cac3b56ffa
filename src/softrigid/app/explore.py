"""``softrigid explore``: run a design space locally (one process or a pool) or on a Dask cluster,
resumably, into a Parquet dataset; then a summary and figures.

The chunks of a space (:func:`softrigid.design.explore.chunk_ranges`) are evaluated by
:func:`softrigid.design.explore.evaluate_chunk` wherever the run sends them: in this process
(``workers = 1``), in a local pool of ``workers`` processes, or on the workers of an existing
``dask.distributed`` scheduler. The results come back to this process, which writes each chunk
atomically as it arrives; a run interrupted in any way and started again skips the chunks on disk.
A lost Dask worker's chunks are recomputed by the scheduler on the others. A design's numbers
depend only on its id, so the table is the same whatever the workers and the interruptions.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, wait
from pathlib import Path
from typing import Callable, Optional, Sequence, Union

import numpy as np

from ..design.explore import (CONTACT_SECONDS, DESIGN_ID, INVALID, ChunkStore, chunk_ranges, evaluate_chunk,
                              pareto_front, require_arrow)
from ..errors import DesignError, MissingDependencyError, OutputError
from ..io.space import Space

Progress = Callable[[int, int], None]
"""``progress(designs done, designs in all)``, called as chunks finish."""


def timed_chunk(space: Space, start: int, stop: int, threads: Optional[int] = 1) -> tuple:
    """A chunk's columns, the seconds it took where it ran, the CPU seconds its process spent
    on it and the seconds of them in the contact solver's closings (the task a worker runs, on
    ``threads`` threads: 1 in a pool or Dask worker)."""
    if threads == 1:  # a pool or Dask worker: one core, numba's parallel loops too
        import numba

        numba.set_num_threads(1)
    t, c, k = time.perf_counter(), time.process_time(), list(CONTACT_SECONDS)
    columns = evaluate_chunk(space, start, stop, threads)
    return (start, stop, columns, time.perf_counter() - t, time.process_time() - c,
            (CONTACT_SECONDS[0] - k[0], CONTACT_SECONDS[1] - k[1]))


def pin_to_one_core(index: int) -> None:
    """Bind this process to one core of those it may use (the ``index``-th, cyclically): the
    kernel splits a batch over threads, and N workers on N cores must not run N x N threads."""
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[index % len(cores)]})


def _pool_worker(counter) -> None:
    """A local pool worker: on a core of its own; it leaves Ctrl-C to the parent (which keeps the
    finished chunks)."""
    import signal

    import numba

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    numba.set_num_threads(1)  # one core each: the sweeps run on one thread (EXPLORE_SOLVER.threads)
    with counter.get_lock():
        index = counter.value
        counter.value += 1
    pin_to_one_core(index)


class _InProcess:
    """The executor protocol run in this process (one chunk at a time, on submit)."""

    def submit(self, fn, *args) -> Future:
        f: Future = Future()
        try:
            f.set_result(fn(*args))
        except Exception as err:  # handed to the caller through the future, as a pool does
            f.set_exception(err)
        return f

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        pass


def _dask_executor(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise MissingDependencyError("distributed", "pip install 'softrigid[explore]'",
                                     "softrigid explore --scheduler") from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as err:
        raise DesignError("--scheduler", f"cannot reach a Dask scheduler at {address!r}: {err}") from None
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    return client, client.get_executor(pure=False), workers


def run_exploration(space: Space, out: Union[str, Path], scheduler: Optional[str] = None, workers: int = 1,
                    progress: Optional[Progress] = None, client=None) -> dict:
    """Evaluate every design of ``space`` not yet in ``out``; then write the summary and figures.

    Args:
        out: the results folder (a Parquet dataset in ``out/chunks``, ``manifest.json``,
            ``summary.json``, ``scatter_matrix.png``, ``pareto.png``).
        scheduler: a Dask scheduler address (``tcp://host:8786``); None: run locally.
        workers: local processes (1: this process); ignored with a scheduler or client.
        client: an existing ``distributed.Client`` to use instead of ``scheduler``.

    Returns:
        the summary (also in ``out/summary.json``).

    Raises:
        DesignError: ``out`` holds another space's results, or the scheduler cannot be reached.
        OutputError: ``out`` cannot be written.
        MissingDependencyError: pyarrow (or distributed, for a scheduler) is missing.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise DesignError("--workers", f"must be a whole number >= 1, got {workers!r}")
    require_arrow()
    store = ChunkStore.open(out, space.manifest())
    count = space.design_count
    ranges = chunk_ranges(count, space.chunk_size)
    finished = store.finished()
    todo = [r for r in ranges if r not in finished]
    kept = len(ranges) - len(todo)
    done = sum(b - a for a, b in ranges if (a, b) in finished)
    own_client, threads = None, 1
    if client is not None:
        executor, slots, where = client.get_executor(pure=False), max(1, len(client.scheduler_info()["workers"])), \
            "dask"
    elif scheduler is not None:
        own_client, executor, slots = _dask_executor(scheduler)
        where = "dask"
    elif workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        context = multiprocessing.get_context("spawn")
        executor = ProcessPoolExecutor(workers, mp_context=context, initializer=_pool_worker,
                                       initargs=(context.Value("i", 0),))
        slots, where = workers, "local pool"
    else:  # this process: its sweeps on the cores it may use
        executor, slots, where = _InProcess(), 1, "this process"
        threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    if progress:
        progress(done, count)
    start = time.perf_counter()
    busy = cpu = checking = closing = 0.0
    pending: set[Future] = set()
    queue = list(todo)
    try:
        while queue or pending:
            while queue and len(pending) < 2 * slots:
                a, b = queue.pop(0)
                pending.add(executor.submit(timed_chunk, space, a, b, threads))
            finished_now, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished_now:
                a, b, columns, seconds, cpu_seconds, contact_seconds = f.result()
                store.write(a, b, columns)
                busy += seconds
                checking += contact_seconds[0]
                closing += contact_seconds[1]
                cpu += cpu_seconds
                done += b - a
                if progress:
                    progress(done, count)
    except BaseException:
        for f in pending:
            f.cancel()
        try:
            executor.shutdown(wait=False, cancel_futures=True)
        except TypeError:  # distributed's ClientExecutor has no cancel_futures (the futures are cancelled)
            executor.shutdown(wait=False)
        if own_client is not None:
            own_client.close()
        raise
    executor.shutdown(wait=True)
    if own_client is not None:
        own_client.close()
    elapsed = time.perf_counter() - start
    computed = sum(b - a for a, b in todo)
    run = {"where": where, "workers": slots, "scheduler": scheduler, "elapsed_s": elapsed,
           "designs_computed": computed, "chunks_computed": len(todo), "chunks_kept": kept,
           "designs_per_second": computed / elapsed if computed and elapsed > 0 else None,
           "task_overhead": (1.0 - busy / (elapsed * slots)) if computed and elapsed > 0 else None,
           "compute_cpu_s": cpu,
           "designs_per_cpu_second": computed / cpu if computed and cpu > 0 else None,
           "contact_check_s": checking, "contact_closing_s": closing,
           "contact_share": (checking + closing) / cpu if computed and cpu > 0 else None}
    return finish(space, store, run)


# ----------------------------------------------------------------------------- summary, figures
def scalar_columns(table) -> dict[str, np.ndarray]:
    """The numeric and boolean columns of a results table as numpy arrays."""
    import pyarrow as pa

    out = {}
    for name in table.column_names:
        t = table.schema.field(name).type
        if pa.types.is_floating(t) or pa.types.is_integer(t) or pa.types.is_boolean(t):
            out[name] = table.column(name).to_numpy()
    return out


def _metric_names(space: Space, columns: Sequence[str]) -> list[str]:
    skip = {DESIGN_ID, INVALID, "converged", "physical", *space.fields}
    return [c for c in columns if c not in skip and not c.endswith(".converged") and not c.endswith(".stable")]


def _stats(x: np.ndarray) -> dict:
    x = np.asarray(x, dtype=float)
    ok = x[np.isfinite(x)]
    if not ok.size:
        return {"finite": 0}
    q = np.quantile(ok, [0.05, 0.5, 0.95])
    return {"finite": int(ok.size), "min": float(ok.min()), "p05": float(q[0]), "median": float(q[1]),
            "p95": float(q[2]), "max": float(ok.max()), "mean": float(ok.mean())}


def _default_pareto(metrics: Sequence[str]) -> Optional[tuple[str, str, tuple[str, str]]]:
    if "meeting_tension" in metrics and "meeting_height" in metrics:
        return "meeting_tension", "meeting_height", ("min", "max")
    return (metrics[0], metrics[1], ("min", "min")) if len(metrics) >= 2 else None


def finish(space: Space, store: ChunkStore, run: dict) -> dict:
    """Read the finished table; write ``summary.json`` and the figures; return the summary."""
    import pyarrow.parquet as pq

    first = min(store.finished(), default=None)
    names = None
    if first is not None:  # the scalar columns only: a tip path is ~0.5 kB per design
        schema = pq.read_schema(store.path(*first))
        names = [f.name for f in schema if not str(f.type).startswith("fixed_size_list")]
    table = store.table(space.design_count, names)
    cols = scalar_columns(table)
    metrics = _metric_names(space, list(cols))
    for name in (*space.scatter, *(space.pareto[:2] if space.pareto else ())):
        if name not in cols:
            raise DesignError("figures", f"{name!r} is not a metric column; columns: {', '.join(metrics)}")
    invalid = table.column(INVALID).is_valid() if table.num_rows else None
    n_invalid = int(np.sum(invalid.to_numpy(zero_copy_only=False))) if invalid is not None else 0
    pareto = space.pareto or _default_pareto(metrics)
    valid = physically_valid(cols, invalid.to_numpy(zero_copy_only=False) if invalid is not None else None)
    front = None
    if pareto is not None:
        x, y, goals = pareto
        idx = valid_front(cols, pareto, valid)
        front = {"x": x, "y": y, "goals": list(goals), "size": int(len(idx)), "over": "physical",
                 "design_ids": cols[DESIGN_ID][idx][:1000].tolist()}
    out = Path(store.folder)
    summary = {
        "space": space.source, "design": space.document.source, "sampling": space.sampling, "seed": space.seed,
        "designs": int(table.num_rows), "chunks": len(store.finished()), "chunk_size": space.chunk_size,
        "converged": int(np.sum(cols["converged"])), "invalid": n_invalid,
        "variables": {f: _stats(cols[f]) for f in space.fields},
        "metrics": {m: _stats(cols[m]) for m in metrics},
        "contact": contact_summary(space, cols, valid), "pareto": front, "run": run,
        "files": {"dataset": str(store.chunks), "summary": str(out / "summary.json"),
                  "scatter_matrix": str(out / "scatter_matrix.png"), "pareto": str(out / "pareto.png")},
    }
    plot_scatter_matrix(cols, list(space.scatter) or metrics[:5], out / "scatter_matrix.png")
    if front is not None:
        plot_pareto(cols, pareto, out / "pareto.png", valid)
    else:
        summary["files"].pop("pareto")
    try:
        tmp = out / f"summary.json.{os.getpid()}.tmp"
        tmp.write_text(json.dumps(summary, indent=2), encoding="utf-8")
        os.replace(tmp, out / "summary.json")
    except OSError as err:
        raise OutputError(out / "summary.json", err.strerror or str(err)) from None
    return summary


def _subsample(n: int, at_most: int = 5000) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, at_most)).round().astype(np.int64)) if n else np.zeros(0, int)


def plot_scatter_matrix(cols: dict, names: Sequence[str], path: Path) -> None:
    """Pairwise scatter plots of metric columns (histograms on the diagonal), at most 5000 designs."""
    from .plotting import _pyplot, save

    plt = _pyplot()
    names = list(names)
    k = max(len(names), 1)
    fig, axes = plt.subplots(k, k, figsize=(2.2 * k + 1, 2.2 * k + 1), squeeze=False)
    pick = _subsample(len(cols[DESIGN_ID]))
    for i, yi in enumerate(names):
        for j, xj in enumerate(names):
            ax = axes[i, j]
            x, y = cols[xj][pick].astype(float), cols[yi][pick].astype(float)
            if i == j:
                ax.hist(x[np.isfinite(x)], bins=30, color="0.5")
            else:
                ax.plot(x, y, ".", ms=1.5, alpha=0.5, color="tab:blue")
            if i == k - 1:
                ax.set_xlabel(xj, fontsize=7)
            if j == 0:
                ax.set_ylabel(yi, fontsize=7)
            ax.tick_params(labelsize=6)
    fig.suptitle(f"metrics of {len(pick)} designs", fontsize=9)
    fig.tight_layout()
    save(fig, path, svg=False, dpi=110)


def physically_valid(cols: dict, invalid: Optional[np.ndarray]) -> np.ndarray:
    """(designs,) bool: the rows that describe a physically valid gripper: accepted by the design,
    converged, and passing through nothing (``physical``: see
    :mod:`softrigid.analysis.exploration_contact`)."""
    n = len(cols[DESIGN_ID])
    ok = np.asarray(cols.get("physical", np.ones(n, dtype=bool)), dtype=bool) & np.asarray(cols["converged"], dtype=bool)
    return ok if invalid is None else ok & ~np.asarray(invalid, dtype=bool)


def valid_front(cols: dict, pareto: tuple, valid: np.ndarray) -> np.ndarray:
    """Row indices of the Pareto front of two metrics over the physically valid rows only."""
    x, y, goals = pareto
    rows = np.flatnonzero(valid)
    return rows[pareto_front(cols[x][rows], cols[y][rows], goals)]


def contact_summary(space: Space, cols: dict, valid: np.ndarray) -> dict:
    """What the summary says of contact: the mode, how many rows touched and how many are valid."""
    on = space.behaviour.contact
    touched = int(np.sum(np.isfinite(cols["contact_tension"]))) if "contact_tension" in cols else 0
    note = ("closed with contact (palm, other fingers, own parts)" if on else
            "closed contact-free (behaviour.contact = false / --no-contact): rows whose fingers touch are "
            "not physical and left out of the Pareto front")
    return {"mode": "contact" if on else "contact-free", "touched": touched, "physical": int(np.sum(valid)),
            "note": note}


def plot_pareto(cols: dict, pareto: tuple, path: Path, valid: Optional[np.ndarray] = None) -> None:
    """Every design (at most 5000 shown) and the Pareto front of two metrics over the physically
    valid rows (``valid``; default all)."""
    from .plotting import _pyplot, save

    plt = _pyplot()
    x, y, goals = pareto
    pick = _subsample(len(cols[DESIGN_ID]))
    valid = np.ones(len(cols[DESIGN_ID]), dtype=bool) if valid is None else valid
    front = valid_front(cols, pareto, valid)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ok = pick[valid[pick]]
    bad = pick[~valid[pick]]
    ax.plot(cols[x][ok], cols[y][ok], ".", ms=2, color="0.6", label="designs")
    if len(bad):
        ax.plot(cols[x][bad], cols[y][bad], "x", ms=2, color="0.85", label="not physical (left out)")
    ax.plot(cols[x][front], cols[y][front], "o-", ms=3, color="tab:red", label=f"Pareto front ({len(front)})")
    ax.set_xlabel(f"{x} ({goals[0]})")
    ax.set_ylabel(f"{y} ({goals[1]})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, path, svg=False, dpi=110)
