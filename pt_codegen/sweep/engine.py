"""The driver of a sweep: generate and build once per design, hand chunks of runs to Dask, write
each finished chunk as a durable part of the output folder (:mod:`.store`).

At most a few chunks per worker are in flight, so memory stays bounded however many runs there
are.  A chunk is retried (Dask ``retries=``); one that still fails has its range and reason
recorded and the sweep goes on.  Ctrl-C cancels what is pending; every finished chunk is on disk
already.
"""
from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from pt_codegen.toolchain.build import load_manifest
from pt_codegen.design.design import Design
from pt_codegen.core.spec import DesignError, shown
from pt_codegen.toolchain.steppers import generated_dir_for
from pt_codegen.sweep import store
from pt_codegen.sweep.cluster import _client, _shutdown
from pt_codegen.sweep.csim import Sources, build
from pt_codegen.sweep import cstage
from pt_codegen.sweep.outcome import AUTO_MAX_DESIGNS, Verdicts
from pt_codegen.sweep.plan import Plan, design_overrides
from pt_codegen.sweep.worker import Context, run_chunk

RESULTS = store.RESULTS


@dataclass
class Outcome:
    """What the driver did: runs finished, wall time, whether it was interrupted."""

    total: int
    finished: int = 0  # runs present in the results (set after compaction)
    ran: int = 0  # runs run by this invocation
    failed_runs: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    workers: int = 0
    worker_cpu_s: float = float("nan")  # CPU seconds the worker processes used meanwhile
    driver_cpu_s: float = float("nan")  # CPU seconds of this process (writing the results)
    workers_end: int = -1  # workers alive at the end (-1: not known)
    first_submit: float = float("nan")  # time.time() when the first chunk was submitted
    failed: dict[tuple[int, int], str] = field(default_factory=dict)  # chunks that failed after retries -> why
    closing: threading.Thread | None = None  # the cluster's shut-down, under way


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
        try:
            designs[combo] = design = base.with_values(**design_overrides(dict(combo), base, retune))
        except DesignError:  # an infeasible combination of folded keys: its runs are marked (worker._prepare)
            continue
        gen = generated_dir_for(design)
        m = load_manifest(gen)
        names = frozenset(f["name"] for f in m["structs"]["params"]["fields"])
        runtime = names if runtime is None else runtime & names
        if plant == "stage":
            _check_stage(design, m)
        out[combo] = src = Sources.from_dir(gen, m, design, stage=plant == "stage")
        build(src)  # compile here once; local workers find the build
    if not designs:
        point = ", ".join(f"{k}={v!r}" for k, v in combos[0])
        try:
            base.with_values(**design_overrides(dict(combos[0]), base, retune))
        except DesignError as exc:
            raise DesignError(f"--grid: no combination of the folded keys makes a feasible design; at {point}: "
                              f"{str(exc).replace('<override>: ', '')}") from None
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
        substeps = cstage.DEFAULT_SUBSTEPS if plant == "stage" else 10
    gen = generated_dir_for(base)
    runtime0 = frozenset(f["name"] for f in _lm(gen)["structs"]["params"]["fields"])
    classes = Context.classes_of(plan, runtime0, retune)
    builds, runtime, designs = _builds(base, plan, classes, retune, plant)
    classes = Context.classes_of(plan, runtime, retune)
    if conditions == "auto":
        conditions = "all" if distinct_designs(plan, classes) <= AUTO_MAX_DESIGNS else "closed"
    # the true-plant row models the plant (2) apart from the model: not the simulated stage
    true_plant = plant == "model" and any(classes[k] == "plant" for k in plan.keys if k in ("plant.a0", "plant.b0"))
    verdicts = Verdicts(designs, conditions, distinct_designs(plan, classes), true_plant) if conditions != "none" else None
    return Context(base, plan, retune, runtime, builds, substeps, conditions, verdicts, traces, classes, plant)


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


def _chunks(total: int, chunk: int, first: int = 0) -> list[tuple[int, int]]:
    return [(first + s, first + min(s + chunk, total)) for s in range(0, total, chunk)]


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


#: How many times Dask runs a chunk again after it raised (or its worker died) before its runs
#: are marked failed.
RETRIES = 2


def _reason(exc: BaseException) -> str:
    """An exception in one line: its type and its message's first line."""
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {shown(text)}" if text else type(exc).__name__


def _collect(f, futures: dict, result: Outcome, keep: Callable[[int, int, dict], None]) -> None:
    """A finished future: its chunk kept (``keep(start, stop, part)``), or, when it raised after
    its retries, its range and reason in ``result.failed``."""
    s, e = futures.pop(f)
    try:
        part = f.result()
    except Exception as exc:  # noqa: BLE001 (a worker's failure: the chunk's runs are marked, the rest goes on)
        result.failed[(s, e)] = f"chunk of runs {s}..{e - 1} failed on a Dask worker after {RETRIES} retries: " + _reason(exc)
        f.release()
        return
    f.release()
    keep(s, e, part)


def _dispatch(client, ctx: Context, todo: list[tuple[int, int]], chunk: int | None, result: Outcome, cpu0: dict,
              futures: dict, keep: Callable[[int, int, dict], None]) -> None:
    """Submit the runs of the ranges ``todo`` in chunks, with at most a few per worker in flight,
    ``keep`` each finished one.  Fills ``result.workers``, ``cpu0`` (the workers' CPU clocks at
    the start) and ``futures`` (the chunks on the cluster)."""
    from distributed import as_completed

    result.workers = len(client.scheduler_info()["workers"])
    n = sum(e - s for s, e in todo)
    size = chunk or auto_chunk(n, result.workers, ctx.traces)
    pending = list(reversed([c for s, e in todo for c in _chunks(e - s, size, s)]))
    cpu0.update(client.run(time.process_time))
    ctx_f = client.scatter(ctx, broadcast=True)
    inflight = max(2, 3 * max(result.workers, 1))
    ac = as_completed()

    def submit() -> None:
        while pending and len(futures) < inflight:
            s, e = pending.pop()
            f = client.submit(run_chunk, ctx_f, s, e, pure=False, retries=RETRIES)
            futures[f] = (s, e)
            ac.add(f)

    submit()
    result.first_submit = time.time()
    for f in ac:
        _collect(f, futures, result, keep)
        submit()
    result.workers_end = len(client.scheduler_info()["workers"])

def _worker_cpu(client, cpu0: dict) -> float:
    """CPU seconds the workers used since ``cpu0`` (nan if they are gone)."""
    try:
        cpu1 = client.run(time.process_time)
        return sum(cpu1[w] - cpu0[w] for w in cpu1 if w in cpu0)
    except Exception:  # noqa: BLE001 (workers gone: the figure is simply unknown)
        return float("nan")


def _keeper(ctx: Context, out, guard: _Guard, result: Outcome, bar) -> Callable[[int, int, dict], None]:
    """What becomes of a finished chunk: its traces and its part written durably, counted."""
    def keep(s: int, e: int, part: dict) -> None:
        with guard:
            if part["traces"]:
                store.write(out, f"traces/runs_{s:09d}.npz", lambda p: _savez(p, part["traces"]))
            store.write_part(out, s, e, part["table"], part["csv"])
            result.ran += e - s
        bar.update(e - s)
    return keep


def _savez(path: Path, traces: dict) -> None:
    with open(path, "wb") as f:
        np.savez_compressed(f, **{f"run_{i}": tr for i, tr in traces.items()})


def run_sweep(ctx: Context, out, todo: list[tuple[int, int]], workers: int | None = None,
              scheduler: str | None = None, chunk: int | None = None, progress: bool = True, timeout: float = 10.0,
              client_cluster=None) -> Outcome:
    """Run the runs of the ranges ``todo`` of ``ctx.plan`` on Dask, each finished chunk a part
    in the output folder ``out`` (:class:`pt_codegen.codegen.outfolder.OutputFolder`,
    :func:`.store.write_part`).  ``chunk``: runs per task (default
    :func:`auto_chunk`); ``client_cluster``: a (client, cluster) already made (else one is)."""
    from tqdm import tqdm

    result = Outcome(len(ctx.plan))
    client, cluster = client_cluster or _client(workers, scheduler, timeout)
    n = sum(e - s for s, e in todo)
    t0, c0 = time.perf_counter(), time.process_time()
    bar = tqdm(total=n, unit="run", disable=not progress, dynamic_ncols=True, smoothing=0.1)
    futures: dict = {}
    cpu0: dict = {}
    guard = _Guard()
    old_handler = signal.signal(signal.SIGINT, guard.handler) if signal.getsignal(signal.SIGINT) is signal.default_int_handler else None
    try:
        _dispatch(client, ctx, todo, chunk, result, cpu0, futures, _keeper(ctx, out, guard, result, bar))
    except KeyboardInterrupt:
        guard.critical = True  # a second Ctrl-C no longer interrupts the clean-up
        result.interrupted = True
        for f in list(futures):
            f.cancel()
    finally:
        result.worker_cpu_s = _worker_cpu(client, cpu0)
        if old_handler is not None:
            signal.signal(signal.SIGINT, old_handler)
        bar.close()
        result.wall_s = time.perf_counter() - t0
        result.driver_cpu_s = time.process_time() - c0
        # closed in the background while the driver compacts and reports (joined by close_cluster)
        result.closing = threading.Thread(target=_shutdown, args=(client, cluster), name="pt-codegen cluster close")
        result.closing.start()
    return result


def close_cluster(result: Outcome) -> None:
    """Wait until the cluster of ``result`` is shut down."""
    if result.closing is not None:
        result.closing.join()
