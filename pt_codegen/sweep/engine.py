"""The driver of a sweep: generate and build once per design, hand chunks of runs to Dask, stream
the rows to ``results.csv`` and ``results.parquet`` in run order.

At most a few chunks per worker are in flight and finished chunks wait only until the ones
before them are written, so memory stays bounded however many runs there are.  Ctrl-C cancels
what is pending, writes every chunk that finished and closes both files (valid, with the
finished runs only).
"""
from __future__ import annotations

import logging
import math
import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pt_codegen.toolchain.build import load_manifest
from pt_codegen.design.design import Design
from pt_codegen.core.spec import DesignError
from pt_codegen.toolchain.steppers import generated_dir_for
from pt_codegen.sweep.csim import Sources, build
from pt_codegen.sweep.cstage import DEFAULT_SUBSTEPS
from pt_codegen.sweep.outcome import AUTO_MAX_DESIGNS, Verdicts
from pt_codegen.sweep.plan import Plan, design_overrides
from pt_codegen.sweep.worker import Context, run_chunk

RESULTS = ("results.csv", "results.parquet")


@dataclass
class Outcome:
    """What the driver did: runs finished, wall time, whether it was interrupted."""

    total: int
    finished: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    workers: int = 0
    worker_cpu_s: float = float("nan")  # CPU seconds the worker processes used meanwhile
    driver_cpu_s: float = float("nan")  # CPU seconds of this process (writing the results)
    files: list[Path] = field(default_factory=list)


def _check_stage(design: Design, m: dict) -> None:
    """Refuse a design the simulated stage cannot run (as simulate_on_stage refuses it)."""
    if any(f["name"] == "v" for f in m["structs"]["input"]["fields"]):
        raise DesignError(f"--plant stage: {design.name}'s step needs a measured velocity 'v' (design.velocity = "
                          f"{design.velocity!r}); the stage measures position only: use a design with design.velocity = "
                          "\"estimated\" (e.g. --preset exp)")
    if design.delay:
        raise DesignError(f"--plant stage: design.delay = {design.delay}; the stage applies the command in the sample "
                          "it is computed (as pt_codegen.sim.experiment does): allowed design.delay = 0")


def _builds(base: Design, plan: Plan, classes: dict[str, str], retune: bool,
            plant: str = "model") -> tuple[dict[tuple, Sources], frozenset[str], dict[tuple, Design]]:
    """Generate and build every design the runs need (one per distinct value of the folded keys)."""
    keys = [k for k in plan.keys if classes[k] == "build"]
    axes = {a.key: a for a in plan.axes}
    for k in keys:
        if plan.samples is not None and axes[k].is_range:
            raise DesignError(f"--grid {k}: this key is folded into the generated code (one build per value); "
                              "a Monte Carlo sweep needs a list of values for it, not a range")
    combos: list[tuple] = [()]
    for k in keys:
        combos = [c + ((k, v),) for c in combos for v in axes[k].values]
    out: dict[tuple, Sources] = {}
    designs: dict[tuple, Design] = {}
    runtime: frozenset[str] | None = None
    for combo in combos:
        designs[combo] = design = base.with_values(**design_overrides(dict(combo), base, retune))
        gen = generated_dir_for(design)
        m = load_manifest(gen)
        names = frozenset(f["name"] for f in m["structs"]["params"]["fields"])
        runtime = names if runtime is None else runtime & names
        if plant == "stage":
            _check_stage(design, m)
        out[combo] = src = Sources.from_dir(gen, m, design, stage=plant == "stage")
        build(src)  # compile here once; local workers find the build
    return out, runtime or frozenset(), designs


def distinct_designs(plan: Plan, classes: dict[str, str]) -> float:
    """How many distinct controller designs the runs have (inf: a Monte Carlo range of a key the
    controller sees)."""
    seen = [a for a in plan.axes if classes[a.key] not in ("plant", "noise", "stage")]
    if plan.samples is not None:
        if any(a.is_range for a in seen):
            return float("inf")
        return min(plan.samples, math.prod(len(a.values) for a in seen))
    return math.prod(len(a.values) for a in seen)


def make_context(base: Design, plan: Plan, retune: bool, substeps: int | None = None, conditions: str = "auto",
                 traces: bool = False, plant: str = "model") -> Context:
    """Everything the chunks need, with every build made; ``conditions``: a mode of
    :class:`~.outcome.Verdicts` or ``auto`` (``all`` up to AUTO_MAX_DESIGNS distinct designs);
    ``plant``: ``model`` (the plant (2)) or ``stage`` (the simulated stage of pt_codegen.model.stage);
    ``substeps``: RK4 sub-steps per sample (default 10 for the model, the stage's own 4)."""
    from pt_codegen.toolchain.build import load_manifest as _lm

    if substeps is None:
        substeps = DEFAULT_SUBSTEPS if plant == "stage" else 10
    gen = generated_dir_for(base)
    runtime0 = frozenset(f["name"] for f in _lm(gen)["structs"]["params"]["fields"])
    classes = Context.classes_of(plan, runtime0, retune)
    builds, runtime, designs = _builds(base, plan, classes, retune, plant)
    classes = Context.classes_of(plan, runtime, retune)
    if conditions == "auto":
        conditions = "all" if distinct_designs(plan, classes) <= AUTO_MAX_DESIGNS else "closed"
    verdicts = Verdicts(designs, conditions) if conditions != "none" else None
    return Context(base, plan, retune, runtime, builds, substeps, conditions, verdicts, traces, classes, plant)


def _client(workers: int | None, scheduler: str | None, timeout: float):
    """A Dask client: on ``scheduler``, else on a LocalCluster of ``workers`` processes."""
    import dask
    from distributed import Client, LocalCluster

    dask.config.set({"distributed.worker.daemon": False, "distributed.admin.tick.limit": "10s"})
    if scheduler:
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise DesignError(f"--scheduler {scheduler!r}: cannot reach a Dask scheduler there ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else 'no answer'}); give tcp://HOST:PORT of a "
                              "running `dask scheduler`") from None
    n = workers or os.cpu_count() or 1
    # The worker processes inherit an ignored SIGINT: Ctrl-C in a terminal signals the whole
    # process group, and only the driver is to stop (it cancels the work and closes the cluster).
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


class _Writer:
    """Appends chunks, in run order, to results.csv and results.parquet (and traces/ if asked).
    The rows come formatted from the workers (:func:`.rows.chunk_rows`): the driver appends."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.schema: pa.Schema | None = None
        self.pq: pq.ParquetWriter | None = None
        self.csv = open(out / RESULTS[0], "w", encoding="utf-8", newline="")
        self.rows = 0

    def write(self, part: dict, start: int) -> None:
        table = part["table"]
        if self.pq is None:
            self.schema = table.schema
            self.pq = pq.ParquetWriter(self.out / RESULTS[1], self.schema)
        elif table.schema != self.schema:  # e.g. a column that is all empty in this chunk
            table = table.cast(self.schema)
        self.pq.write_table(table)
        text = part["csv"]
        self.csv.write(text if self.rows == 0 else text[text.index("\n") + 1:])
        self.rows += table.num_rows
        if part["traces"]:
            tdir = self.out / "traces"
            tdir.mkdir(exist_ok=True)
            np.savez_compressed(tdir / f"runs_{start:09d}.npz", **{f"run_{i}": tr for i, tr in part["traces"].items()})

    def close(self) -> None:
        self.csv.close()
        if self.pq is not None:
            self.pq.close()


class _Guard:
    """Ctrl-C while a chunk is being written waits until the files are consistent again."""

    def __init__(self) -> None:
        self.requested = False
        self.critical = False

    def handler(self, signum, frame) -> None:  # noqa: ARG002 (signal handler signature)
        self.requested = True
        if not self.critical:
            raise KeyboardInterrupt

    def __enter__(self) -> "_Guard":
        self.critical = True
        return self

    def __exit__(self, *exc) -> None:
        self.critical = False
        if self.requested and exc[0] is None:
            raise KeyboardInterrupt


def _chunks(total: int, chunk: int) -> list[tuple[int, int]]:
    return [(s, min(s + chunk, total)) for s in range(0, total, chunk)]


class TaskFailed(RuntimeError):
    """A chunk raised on a worker (the finished runs are kept)."""


def _drain(done_parts: dict, next_start: int, writer: "_Writer", guard: "_Guard", on_chunk, result: Outcome,
           bar) -> int:
    """Write the finished chunks that continue the written ones; the next run to write."""
    while next_start in done_parts:
        with guard:
            part = done_parts.pop(next_start)
            writer.write(part, next_start)
            if on_chunk:
                on_chunk(part)
            n = len(part["columns"]["run"])
            result.finished += n
            next_start += n
        bar.update(n)
    return next_start


#: Chunks per worker when the chunk size is automatic: few enough that Dask's per-task cost and
#: the driver's per-chunk writes stay small beside the work, enough to balance the workers.
CHUNKS_PER_WORKER = 16
#: Bounds of the automatic chunk size (runs); with traces kept the lower one (they are big).
CHUNK_MIN, CHUNK_MAX = 64, 1024


def auto_chunk(total: int, workers: int, traces: bool) -> int:
    """Runs per task when ``--chunk`` is not given."""
    if traces:
        return CHUNK_MIN
    return max(CHUNK_MIN, min(CHUNK_MAX, math.ceil(total / (CHUNKS_PER_WORKER * max(workers, 1)))))


def _collect(f, futures: dict, done_parts: dict[int, dict]) -> None:
    """Move a finished future's chunk from ``futures`` to ``done_parts`` (keyed by its first run);
    TaskFailed, in one line, if the chunk raised on its worker."""
    s, e = futures.pop(f)
    try:
        done_parts[s] = f.result()
    except Exception as exc:  # noqa: BLE001 (a worker's failure, reported in one line)
        raise TaskFailed(f"runs {s}..{e - 1} failed on a Dask worker: {type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''}") from None
    f.release()


def _dispatch(client, ctx: Context, chunk: int | None, result: Outcome, cpu0: dict, futures: dict,
              done_parts: dict[int, dict], drain: Callable[[int], int]) -> None:
    """Submit the chunks of ``ctx.plan`` with at most a few per worker in flight or waiting, and
    ``drain`` (the next run to write -> the next after writing) after each finished one.
    Fills ``result.workers``, ``cpu0`` (the workers' CPU clocks at the start), ``futures`` (the
    chunks on the cluster) and ``done_parts`` (finished chunks not yet written)."""
    from distributed import as_completed

    result.workers = len(client.scheduler_info()["workers"])
    total = result.total
    pending = list(reversed(_chunks(total, chunk or auto_chunk(total, result.workers, ctx.traces))))
    cpu0.update(client.run(time.process_time))
    ctx_f = client.scatter(ctx, broadcast=True)
    inflight = max(2, 3 * max(result.workers, 1))
    ac = as_completed()

    def submit() -> None:
        while pending and len(futures) + len(done_parts) < inflight:  # waiting chunks count too
            s, e = pending.pop()
            f = client.submit(run_chunk, ctx_f, s, e, pure=False)
            futures[f] = (s, e)
            ac.add(f)

    next_start = 0
    submit()
    for f in ac:
        _collect(f, futures, done_parts)
        next_start = drain(next_start)
        submit()


def _keep_finished(futures: dict, done_parts: dict[int, dict], writer: _Writer, on_chunk, result: Outcome) -> None:
    """After Ctrl-C: cancel the pending chunks and write the finished ones, even after a gap."""
    for f in list(futures):
        f.cancel()
    for s in sorted(done_parts):  # finished, but after a gap: kept all the same
        writer.write(done_parts[s], s)
        if on_chunk:
            on_chunk(done_parts[s])
        result.finished += len(done_parts[s]["columns"]["run"])


def _worker_cpu(client, cpu0: dict) -> float:
    """CPU seconds the workers used since ``cpu0`` (nan if they are gone)."""
    try:
        cpu1 = client.run(time.process_time)
        return sum(cpu1[w] - cpu0[w] for w in cpu1 if w in cpu0)
    except Exception:  # noqa: BLE001 (workers gone: the figure is simply unknown)
        return float("nan")


def _shutdown(client, cluster) -> None:
    """Close the client and the local cluster, if any."""
    try:
        client.close()
        if cluster is not None:
            cluster.close()
    except Exception:  # noqa: BLE001 (a cluster torn down by Ctrl-C: nothing left to keep)
        pass


def run_sweep(ctx: Context, out: Path, workers: int | None = None, scheduler: str | None = None,
              chunk: int | None = None, progress: bool = True, timeout: float = 10.0, on_chunk=None) -> Outcome:
    """Run every run of ``ctx.plan`` on Dask; rows to ``out``.  ``chunk``: runs per task (default
    :func:`auto_chunk`); ``on_chunk(part)`` sees each chunk once written (the summary's running
    totals)."""
    from tqdm import tqdm

    total = len(ctx.plan)
    result = Outcome(total)
    client, cluster = _client(workers, scheduler, timeout)
    out.mkdir(parents=True, exist_ok=True)
    writer = _Writer(out)
    t0, c0 = time.perf_counter(), time.process_time()
    bar = tqdm(total=total, unit="run", disable=not progress, dynamic_ncols=True, smoothing=0.1)
    futures: dict = {}
    cpu0: dict = {}
    done_parts: dict[int, dict] = {}
    guard = _Guard()
    old_handler = signal.signal(signal.SIGINT, guard.handler) if signal.getsignal(signal.SIGINT) is signal.default_int_handler else None
    try:
        _dispatch(client, ctx, chunk, result, cpu0, futures, done_parts,
                  lambda start: _drain(done_parts, start, writer, guard, on_chunk, result, bar))
    except KeyboardInterrupt:
        guard.critical = True  # a second Ctrl-C no longer interrupts the clean-up
        result.interrupted = True
        _keep_finished(futures, done_parts, writer, on_chunk, result)
    finally:
        result.worker_cpu_s = _worker_cpu(client, cpu0)
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)
        bar.close()
        writer.close()
        result.wall_s = time.perf_counter() - t0
        result.driver_cpu_s = time.process_time() - c0
        _shutdown(client, cluster)
    result.files = [out / f for f in RESULTS]
    return result
