"""``pt-codegen sweep``: gain grids and Monte Carlo studies on Dask, through the batch simulator.

Exit status: 0 done, 1 some runs failed on their workers (marked in ``error``; ``--resume`` runs
them again), 2 bad usage or input (grid spec, key, value, scheduler, output folder), 130
interrupted (the finished runs are kept; ``--resume`` continues).
"""
from __future__ import annotations

import argparse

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
    p.add_argument("--grid", action="append", metavar="KEY=SPEC",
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
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: new or empty, or a sweep's own folder with --resume (nothing else is overwritten)")
    p.add_argument("--rerun", type=int, metavar="RUN",
                   help="print the `pt-codegen simulate` command of run RUN of the sweep in --out, replay it and "
                        "compare its metrics with the row's (exit 1 if one differs)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted or failed sweep in --out: run only its missing runs (the command "
                        "and design must be the recorded ones)")
    p.set_defaults(func=run)


#: Scheduler address schemes a sweep accepts (Dask's TCP and TLS comms; UCX needs ucx-py).
SCHEMES = ("tcp", "tls")
#: Largest --timeout [s] and --workers.
TIMEOUT_MAX, WORKERS_MAX = 3600.0, 256
#: numpy's seed range (SeedSequence takes non-negative integers; the noise seeds are 64-bit).
SEED_MAX = 2**64 - 1


def _check_args(args: argparse.Namespace) -> None:
    """Every option in range before any work (one line naming the option and the allowed range)."""
    import math
    from urllib.parse import urlsplit

    from pt_codegen.core.spec import DesignError, shown
    from pt_codegen.sweep.plan import MAX_RUNS

    for name, lo, hi in (("samples", 1, MAX_RUNS), ("workers", 1, WORKERS_MAX), ("chunk", 1, MAX_RUNS),
                         ("substeps", 1, 1000)):
        v = getattr(args, name)
        if v is not None and not lo <= v <= hi:
            raise DesignError(f"--{name} {v}: out of range; allowed: {lo} to {hi}")
    if not (math.isfinite(args.timeout) and 0 < args.timeout <= TIMEOUT_MAX):
        raise DesignError(f"--timeout {args.timeout!r}: out of range; allowed: 0 < S <= {TIMEOUT_MAX:g} (seconds)")
    if not 0 <= args.seed <= SEED_MAX:
        raise DesignError(f"--seed {args.seed}: out of range; allowed: 0 to 2**64 - 1 (numpy's seeds)")
    if args.scheduler is not None:
        try:
            u = urlsplit(args.scheduler)
            ok = u.scheme in SCHEMES and bool(u.hostname) and u.port is not None and not u.path.strip("/")
        except ValueError:
            ok = False
        if not ok:
            raise DesignError(f"--scheduler {shown(repr(args.scheduler))}: not a scheduler address; allowed: "
                              f"{' or '.join(s + '://HOST:PORT' for s in SCHEMES)}")


def _plan(args: argparse.Namespace, base):
    """The runs (axes parsed, values and size checked)."""
    from pt_codegen.core.spec import DesignError
    from pt_codegen.sweep.plan import MAX_RUNS, Plan, check_plant_keys, check_values, key_kinds, parse_axis

    check_plant_keys(args.grid, args.plant)
    kinds = key_kinds(base, args.plant)
    axes = tuple(parse_axis(g, kinds, args.samples is not None) for g in args.grid)
    dup = {a.key for a in axes if sum(b.key == a.key for b in axes) > 1}
    if dup:
        raise DesignError(f"--grid: key {sorted(dup)[0]!r} given twice")
    plan = Plan(axes, args.samples, args.seed)
    if len(plan) > MAX_RUNS:
        raise DesignError(f"--grid: {len(plan)} grid points; allowed: at most {MAX_RUNS} runs (use --samples for a "
                          "Monte Carlo study of a large space)")
    check_values(plan, base, args.retune)
    return plan


def run(args: argparse.Namespace) -> int:
    from pt_codegen.core.spec import DesignError
    from pt_codegen.sweep import session

    if args.rerun is not None:
        from pt_codegen.commands.sweep_rerun import rerun
        return rerun(args)
    if not args.grid:
        raise DesignError("--grid KEY=SPEC is needed (or --rerun RUN with the --out of a sweep)")
    _check_args(args)
    base = load_from_args(args)
    plan = _plan(args, base)
    return session.run(args, base, plan)
