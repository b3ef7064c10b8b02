"""``pt-codegen sweep``: gain grids and Monte Carlo studies on Dask, through the batch simulator.

Exit status: 0 done, 2 bad usage or input (grid spec, key, value, scheduler), 130 interrupted
(the finished runs are kept).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pt_codegen.commands import add_design_args, load_from_args
from pt_codegen.sweep.plan import PLANTS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep", help="gain sweeps and Monte Carlo runs of the sampled closed loop (Dask)",
        description="Run the generated step in closed loop with the plant for every point of a grid (or a Monte Carlo "
                    "sample) of design keys, in C, on a Dask cluster; one row per run in DIR/results.csv and "
                    "DIR/results.parquet, DIR/summary.md and plots. Keys as in design files (controller.k0, plant.a0, "
                    "scenario.d_amplitude, ...), plus scenario.x0.1, scenario.x0.2 and sim.noise_std. Plant keys change "
                    "the true plant only (the controller keeps its model) unless --retune.")
    add_design_args(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=SPEC",
                   help="KEY=V1,V2,... or KEY=lo:hi:n[:log] (repeatable; with --samples, lo:hi[:n][:log] is a range to "
                        "draw from)")
    p.add_argument("--samples", type=int, metavar="N", help="Monte Carlo: N runs drawn uniformly over the ranges")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the Monte Carlo draws and sensor noise")
    p.add_argument("--retune", action="store_true", help="plant keys change the controller's model too (one build each)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N", help="LocalCluster of N worker processes (default: one per core)")
    g.add_argument("--scheduler", metavar="ADDR", help="address of a running Dask scheduler (tcp://host:port)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S", help="seconds to reach --scheduler (default 10)")
    p.add_argument("--chunk", type=int, metavar="N",
                   help="runs per Dask task (default: about 16 tasks per worker, 64 to 1024 runs; 64 with --traces)")
    p.add_argument("--plant", choices=PLANTS, default="model",
                   help="the true plant: model (default: the plant (2), with the scenario's disturbance and "
                        "sim.noise_std) or stage (the simulated piezo stage of pt_codegen/model/stage.py: Bouc-Wen hysteresis, "
                        "x10 amplifier clipped to -20..120 V, noisy quantized sensor; plant.* keys set its mechanics, "
                        "stage.amp_gain, v_min, v_max, bw_alpha, bw_B, bw_G, noise_rms, quantum, dv_max the rest; needs "
                        "a design that estimates the velocity, e.g. --preset exp)")
    p.add_argument("--substeps", type=int, metavar="N",
                   help="RK4 sub-steps per sample (default 10; with --plant stage the stage's own 4)")
    p.add_argument("--traces", action="store_true", help="also keep every run's trace (DIR/traces/*.npz)")
    p.add_argument("--conditions", choices=("auto", "all", "closed", "none"), default="auto",
                   help="verdicts of the gain conditions per run: all (a full report per distinct controller design, "
                        "~0.3 s each), closed (the closed-form rows only, per run), none; auto (default): all up to 16 "
                        "distinct designs, else closed")
    p.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (must not hold results already)")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    from pt_codegen.core.spec import DesignError
    from pt_codegen.sweep.engine import RESULTS

    for name, lo in (("samples", 1), ("workers", 1), ("chunk", 1), ("substeps", 1)):
        v = getattr(args, name)
        if v is not None and v < lo:
            raise DesignError(f"--{name} {v}: must be at least {lo}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise DesignError(f"--out {args.out!r}: exists and is not a folder")
    taken = [f for f in (*RESULTS, "summary.md") if (out / f).exists()]
    if taken:
        raise DesignError(f"--out {args.out!r}: already holds {', '.join(taken)}; give a new folder (nothing is overwritten)")


def run(args: argparse.Namespace) -> int:
    from pt_codegen.sweep.engine import TaskFailed, make_context, run_sweep
    from pt_codegen.sweep.plan import Plan, check_plant_keys, check_values, key_kinds, parse_axis
    from pt_codegen.sweep.report import Totals, write_report

    _check_args(args)
    base = load_from_args(args)
    check_plant_keys(args.grid, args.plant)
    kinds = key_kinds(base, args.plant)
    axes = tuple(parse_axis(g, kinds, args.samples is not None) for g in args.grid)
    dup = {a.key for a in axes if sum(b.key == a.key for b in axes) > 1}
    if dup:
        from pt_codegen.core.spec import DesignError
        raise DesignError(f"--grid: key {sorted(dup)[0]!r} given twice")
    plan = Plan(axes, args.samples, args.seed)
    check_values(plan, base, args.retune)
    ctx = make_context(base, plan, args.retune, args.substeps, args.conditions, args.traces, args.plant)
    print(f"{base.name}: {len(plan)} runs ({'Monte Carlo, seed ' + str(args.seed) if args.samples else 'grid'}) "
          f"over {', '.join(plan.keys)}; plant: {ctx.plant}; {len(ctx.builds)} build(s); conditions: {ctx.conditions}", file=sys.stderr)
    totals = Totals(ctx)
    try:
        res = run_sweep(ctx, Path(args.out), args.workers, args.scheduler, args.chunk, not args.quiet, args.timeout,
                        on_chunk=totals.add)
    except TaskFailed as exc:
        print(f"pt-codegen: error: {exc} (the runs written so far are in {args.out})", file=sys.stderr)
        return 1
    write_report(ctx, Path(args.out), res, totals, plots=not args.no_plots, argv=sys.argv[1:])
    rate = res.finished / res.wall_s if res.wall_s > 0 else 0.0
    print(f"{res.finished} of {res.total} runs in {res.wall_s:.1f} s ({rate:.0f} runs/s, {res.workers} worker(s)); "
          f"wrote {args.out}/results.csv, results.parquet, summary.md", file=sys.stderr)
    if res.interrupted:
        print("interrupted: the finished runs are kept", file=sys.stderr)
        return 130
    return 0
