"""One ``pt-codegen sweep`` from its checked options to its files: the output folder opened and
locked, the record written (or, with ``--resume``, compared), the missing runs run, the parts
compacted into the result files, the summary written."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from pt_codegen.sweep import store
from pt_codegen.sweep.outcome import UNITS


def _annotate(ctx):
    """The schema with each column's unit in its field metadata (``unit``)."""
    from pt_codegen.design.design import specs_for

    specs = specs_for(ctx.base.scheme)

    def unit(name: str) -> str:
        if name in UNITS:
            return UNITS[name]
        if name.startswith("holds:") or name in ("run", "error"):
            return ""
        spec = specs.get(name)
        return spec.unit if spec is not None else UNITS.get(name.rsplit(".", 1)[0], "")

    def annotate(schema: pa.Schema) -> pa.Schema:
        return pa.schema([f.with_metadata({"unit": unit(f.name)}) for f in schema])
    return annotate


def _pieces(ctx, out: Path, failed: dict) -> list:
    """Every chunk present, in run order: the parts on disk and the rows of failed chunks."""
    from pt_codegen.sweep.worker import failed_chunk

    pieces = [(s, out / store.PARTS / f"runs_{s:09d}_{e:09d}.parquet") for s, e in store.done_ranges(out)]
    for (s, e), why in failed.items():
        part = failed_chunk(ctx, s, e, why)
        pieces.append((s, (part["table"], part["csv"])))
    return sorted(pieces, key=lambda p: p[0])


def run(args: argparse.Namespace, base, plan) -> int:
    """The sweep of ``plan`` over ``base`` (``args``: the command's options), with the output
    folder locked throughout."""
    from pt_codegen.codegen.outfolder import output_folder
    from pt_codegen.core.spec import DesignError, shown

    if args.resume and not Path(args.out).is_dir():
        raise DesignError(f"--resume: '{shown(args.out, None)}' holds no sweep to continue (no such folder)")
    with output_folder(args.out, "--out") as folder:
        record = store.read_record(folder.root)
        store.check_resume(folder, record, args.resume)
        return _run(args, base, plan, record, folder)


def startup_s(res) -> float:
    """Seconds from the start of this process to the first chunk submitted (nan: none was)."""
    import psutil

    return res.first_submit - psutil.Process().create_time()


def _context(args: argparse.Namespace, base, plan, record: dict | None, folder, start):
    """The sweep's context (every build made), its design checked against the record (or the
    record written)."""
    from pt_codegen.sweep.engine import make_context

    ctx = make_context(base, plan, args.retune, args.substeps, args.conditions, args.traces, args.plant)
    if start is not None and start.failed():
        raise start.failed()
    print_ = store.fingerprint(ctx)
    if record is not None:
        store.check_design(record, print_, folder.root)
    else:
        store.write_record(folder, store.recorded_options(args), print_, len(plan))
    return ctx


def _preload(module: str) -> None:
    """Import ``module`` in a background thread: the plots' matplotlib (1 to 2 s of imports) is
    loaded while the driver waits for its workers, not after the runs."""
    import importlib
    import threading

    threading.Thread(target=importlib.import_module, args=(module,), name="pt-codegen preload", daemon=True).start()


def _run(args: argparse.Namespace, base, plan, record: dict | None, folder) -> int:
    from pt_codegen.sweep.cluster import ClusterStart
    from pt_codegen.sweep.engine import Outcome, close_cluster, run_sweep
    from pt_codegen.core.spec import shown
    from pt_codegen.sweep.report import Totals, driver_peak_mb, write_report

    out = folder.root
    options = store.recorded_options(args)
    if record is not None:
        store.check_same(record, options, out)
    todo = store.missing(len(plan), store.done_ranges(out))
    # the workers start while the designs are generated and built
    start = ClusterStart(args.workers, args.scheduler, args.timeout) if todo else None
    if not args.no_plots:
        _preload("pt_codegen.sweep.plots")
    try:
        ctx = _context(args, base, plan, record, folder, start)
        print(f"{base.name}: {len(plan)} runs ({'Monte Carlo, seed ' + str(args.seed) if args.samples else 'grid'}) "
              f"over {', '.join(plan.keys)}; plant: {ctx.plant}; {len(ctx.builds)} build(s); conditions: "
              f"{ctx.conditions}" + (f"; resuming: {sum(e - s for s, e in todo)} runs missing" if record else ""),
              file=sys.stderr)
        if todo:
            res = run_sweep(ctx, folder, todo, chunk=args.chunk, progress=not args.quiet, client_cluster=start.result())
        else:
            res = Outcome(len(plan))
    finally:
        if start is not None:
            start.close()
    totals = Totals(ctx)
    rows = store.compact(folder, _pieces(ctx, out, res.failed), _annotate(ctx),
                         lambda t: totals.add({"columns": t.to_pydict()}))
    failed = sum(e - s for s, e in res.failed)
    res.finished = rows - failed
    res.failed_runs = failed
    schema = pq.read_schema(out / store.RESULTS[1]) if rows else None
    units = {f.name: f.metadata[b"unit"].decode() for f in schema} if schema is not None else {}
    write_report(ctx, folder, res, totals, plots=not args.no_plots, argv=sys.argv[1:], units=units)
    close_cluster(res)
    rate = res.ran / res.wall_s if res.wall_s > 0 else 0.0
    live = res.workers if res.workers_end < 0 or res.workers_end == res.workers else \
        f"{res.workers} at the start, {res.workers_end} at the end"
    print(f"{res.finished} of {res.total} runs present; {res.ran} run now in {res.wall_s:.1f} s ({rate:.0f} runs/s, "
          f"{live} worker(s); first chunk submitted {startup_s(res):.1f} s after the command; driver peak memory "
          f"{driver_peak_mb():.0f} MB); wrote "
          f"{shown(args.out, None)}/results.csv, results.parquet, summary.md", file=sys.stderr)
    if res.interrupted:
        print("interrupted: the finished runs are kept (--resume continues)", file=sys.stderr)
        return 130
    if failed:
        print(f"pt-codegen: error: {failed} run(s) failed on the Dask workers after retries (marked in the error "
              f"column; first: {next(iter(res.failed.values()))}); --resume runs them again", file=sys.stderr)
        return 1
    return 0
