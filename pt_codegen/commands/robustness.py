"""``pt-codegen robustness``: the fixed robustness scoreboard of the deployed loop (issue 18).

Exit status: 0 every row with a target passes, 1 a row fails its target, 2 bad usage or input
(a design, or an --out folder the command did not make).
"""
from __future__ import annotations

import argparse
import sys

from pt_codegen.commands import add_design_args, load_from_args


def add_parser(sub) -> None:
    p = sub.add_parser(
        "robustness", help="robustness scoreboard of the sampled loop (noise, delay, model error)",
        description="Run the fixed robustness cases on the batch simulator (the generated C at Ts, the plant "
                    "integrated between samples, the command held): both initial states, the 27-plant grid, b0 and "
                    "a0 scans to the observed boundary (0.5 %), noise on y (3 seeds), planned and unplanned delays, "
                    "the simulated stage; write DIR/robustness.md, DIR/scoreboard.json and PNGs.")
    add_design_args(p)
    p.add_argument("--tradeoff", action="store_true",
                   help="also run the law's options (design.dtilde x design.miss_gain) on the scoreboard's nominal, "
                        "late-command and noise cases, and design.estimate x design.noise_std on the nominal and "
                        "noise cases (nominal error against noise gain): rows tradeoff.* and tradeoff.png")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder: new, empty, or written by an earlier `pt-codegen robustness`")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.codegen.outfolder import output_folder
    from pt_codegen.sweep import scoreboard_report as rep
    from pt_codegen.sweep.scoreboard import scoreboard

    with output_folder(args.out, "--out") as out:  # refused here, before any work, if not ours
        return _run(args, out, rep, scoreboard)


def _run(args: argparse.Namespace, out, rep, scoreboard) -> int:
    """The scoreboard of the design ``args`` name, written into the output folder ``out``."""
    design = load_from_args(args)
    cases = scoreboard(design)
    images = rep.plots(cases)
    if args.tradeoff and design.scheme == "pteso_ptsmc" and design.controller == "implicit":
        from pt_codegen.sweep.tradeoff import noise_tradeoff_cases, plot, tradeoff_cases

        extra = tradeoff_cases(design) + noise_tradeoff_cases(design)
        cases += extra
        images["tradeoff.png"] = plot(extra)
    rows = rep.rows(cases, design.scheme, design.preset)
    meta = {"design": design.name, "scheme": design.scheme, "preset": design.preset, "Ts": design.Ts,
            "controller": design.controller, "delay": design.delay,
            "files": sorted([rep.MD_NAME, rep.JSON_NAME, *images])}
    files: dict[str, str | bytes] = {**images, rep.MD_NAME: rep.page(meta, rows, sorted(images)),
                                     rep.JSON_NAME: rep.document(meta, rows)}
    for name in sorted(files, key=lambda n: n == rep.JSON_NAME):
        data = files[name]
        (out.write_bytes if isinstance(data, bytes) else out.write_text)(name, data)
    failed = [r["id"] for r in rows if r["pass"] is False]
    judged = sum(r["pass"] is not None for r in rows)
    print(f"{design.name}: {judged - len(failed)} of {judged} rows with a target pass"
          + (f"; failing: {', '.join(failed)}" if failed else "") + f"; wrote {args.out}/{rep.MD_NAME}, "
          f"{rep.JSON_NAME}, {', '.join(sorted(images))}", file=sys.stderr)
    return 1 if failed else 0
