"""``pt-codegen tune``: the scheme's gains searched on the sweep engine within the gain conditions.

Exit status: 0 a feasible best point was found and written, 1 no candidate met the conditions,
2 bad usage or input (a design, --true, --budget, --seed, --workers, an --out folder the command
did not make), 130 interrupted (the best point so far is written).
"""
from __future__ import annotations

import argparse

from pt_codegen.commands import SEED_MAX, add_design_args, check_number, load_from_args
from pt_codegen.sweep.plan import PLANTS
from pt_codegen.tune.space import SPAN, SPAN_RANGE

#: The most candidates one run may evaluate.
BUDGET_MAX = 100_000
WORKERS_MAX = 1024


def add_parser(sub) -> None:
    p = sub.add_parser(
        "tune", help="search the scheme's gains within the gain conditions (Optuna on the sweep engine)",
        description="Search the scheme's run-time gains (controller and observer; prescribed times with --times) with a "
                    "seeded Optuna TPE sampler; every candidate must meet every checkable gain condition (the gate of "
                    "`generate` and the deployed-loop margins of `conditions`) and is scored on the batch simulator by "
                    "the objective of pt_codegen/tune/objective.py (worst case over the nominal plant, the 27-plant "
                    "grid's corners and noise on y, with TV(u) and saturation penalties). Writes DIR/<scheme>_<preset>.toml "
                    "(loadable by `generate --design-file`; the name `reproduce --tuned` reads), DIR/<scheme>_<preset>.md (the report), "
                    "DIR/<scheme>_<preset>_convergence.png and the robustness scoreboard of the tuned design "
                    "(DIR/<scheme>_<preset>_scoreboard/); the three schemes of a comparison share one DIR.")
    add_design_args(p)
    p.add_argument("--plant", choices=PLANTS, default="model",
                   help="tune on the model plant (2) (default) or on the simulated piezo stage (needs an estimated "
                        "velocity, e.g. --preset exp)")
    p.add_argument("--true", metavar="a0=V,a1=V,b0=V",
                   help="the true plant's a0, a1, b0 where they differ from the controller's model (as `simulate "
                        "--true`): the cases are taken around it")
    p.add_argument("--budget", type=int, default=64, metavar="N", help=f"candidates to evaluate, 1..{BUDGET_MAX} "
                   "(default 64; the start is the first)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the sampler (default 0)")
    p.add_argument("--times", action="store_true", help="also search the prescribed times (T1, T2)")
    p.add_argument("--span", type=float, default=SPAN, metavar="F",
                   help=f"search each gain over [x0/F, x0*F] around its start x0 (default {SPAN:g}; "
                        f"{SPAN_RANGE[0]:g}..{SPAN_RANGE[1]:g})")
    p.add_argument("--require-delay-margin", action="store_true",
                   help="also require the deployed-loop delay-margin row (the loop tolerates the command applied one "
                        "sample later than planned); off by default: the objective leaves the unplanned delay out")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N", help="run the batches on a LocalCluster of N Dask workers "
                   "(default: in this process)")
    g.add_argument("--scheduler", metavar="ADDR", help="address of a running Dask scheduler (tcp://host:port)")
    p.add_argument("--no-scoreboard", action="store_true", help="skip the robustness scoreboard of the result")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: new, empty, or written by an earlier `pt-codegen tune`")
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    check_number("--budget", args.budget, 1, BUDGET_MAX, "an integer")
    check_number("--seed", args.seed, 0, SEED_MAX, "an integer")
    check_number("--workers", args.workers, 1, WORKERS_MAX, "an integer")
    check_number("--span", args.span, *SPAN_RANGE)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.codegen.outfolder import output_folder

    _check(args)
    with output_folder(args.out, "--out") as out:  # refused here, before any work, if not ours
        from pt_codegen.commands.simulate import _true_plant
        from pt_codegen.tune.feasible import ON_REQUEST
        from pt_codegen.tune.run import Options, tune_into

        design = load_from_args(args)
        opts = Options(args.plant, _true_plant(design, args.true), args.budget, args.seed, args.times, args.workers,
                       args.scheduler, not args.no_scoreboard, not args.quiet, command_line(args),
                       ON_REQUEST if args.require_delay_margin else (), args.span)
        return tune_into(out, design, opts)


def command_line(args: argparse.Namespace) -> str:
    """The command as the report shows it (no output path)."""
    parts = ["pt-codegen tune", args.design, "--preset", args.preset]
    for flag in ("design_file", "controller", "delay", "dtilde", "miss_gain", "discretization", "true"):
        if getattr(args, flag, None) is not None:
            parts += [f"--{flag.replace('_', '-')}", str(getattr(args, flag))]
    parts += ["--plant", args.plant, "--budget", str(args.budget), "--seed", str(args.seed), "--span", f"{args.span:g}"]
    flags = [f for f, on in (("--times", args.times), ("--require-delay-margin", args.require_delay_margin)) if on]
    return " ".join(parts + flags)
