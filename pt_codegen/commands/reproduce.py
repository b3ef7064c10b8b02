"""``pt-codegen reproduce``: the paper's section 4 with the generated code, to a report."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("reproduce", help="reproduce the paper's comparisons (section 4) into a report",
                       description="Run section 4.1 (continuous and 10 kHz sampled, both [T1,T2] sets, both initial "
                                   "states) and the experiment section on a simulated hysteretic stage with the "
                                   "generated C controllers; write report.md, metrics.json and PNG figures to DIR.")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: new, empty, or one reproduce made (created if missing)")
    p.add_argument("--quick", action="store_true", help="reduced form: one preset, one initial state, short horizons, one signal")
    p.add_argument("--seed", type=int, default=None, help="sensor-noise seed (default 1)")
    p.add_argument("--tuned", metavar="DIR", default=None,
                   help="also run the experiment (Table 2, Figure 9) with every scheme's gains read from DIR/<scheme>_exp.toml "
                        "(design files as for generate --design-file, e.g. written by pt-codegen tune); without it the "
                        "report says the tuned table was not run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from pt_codegen.commands import SEED_MAX, check_number
    from pt_codegen.core.spec import shown
    from pt_codegen.reports.reproduce import Config, quick_config, reproduce

    check_number("--seed", args.seed, 0, SEED_MAX, "a whole number")
    cfg = quick_config() if args.quick else Config()
    if args.seed is not None:
        cfg = replace(cfg, seed=args.seed)
    if args.tuned is not None:
        from pt_codegen.reports.reproduce.tuned import check

        check(args.tuned, cfg.exp_schemes, cfg.exp_preset)  # every file read before any run: exit 2 on a bad one
        cfg = replace(cfg, tuned_dir=args.tuned)
    start = time.perf_counter()
    res, paths = reproduce(args.out, cfg, progress=not args.no_progress)
    elapsed = time.perf_counter() - start
    print(f"wrote {shown(Path(args.out) / paths['report'].name, None)} and {len(paths) - 1} more files to {shown(args.out, None)} "
          f"in {elapsed:.1f} s")
    for line in res.skipped:
        print(f"  skipped: {line}")
    for line in res.failures:
        print(f"  FAILED: {line}", file=sys.stderr)
    return 1 if res.failures else 0
