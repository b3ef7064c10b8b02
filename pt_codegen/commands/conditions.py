"""``pt-codegen conditions``: the Lyapunov gain conditions of a design, checked.

Exit status: 0 when every checkable condition holds, 1 when one fails, 2 on bad input.
"""
from __future__ import annotations

import argparse

from pt_codegen.codegen.outdir import write_file
from pt_codegen.commands import add_design_args, load_from_args

_CHOICES = ("sampled", "continuous", "both")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "conditions", help="check the Lyapunov gain conditions of a design",
        description="Derive the gain conditions of the design's scheme from its symbolic definitions, evaluate them "
                    "for this design (and at its sample time), print each with its symbolic form, its numbers and "
                    "holds / fails / cannot be checked. Exit 0 when every checkable condition holds, 1 when one fails.")
    add_design_args(p)
    p.add_argument("--from-simulation", nargs="?", const="sampled", choices=_CHOICES, metavar="RATE",
                   help="take sup |d - d_hat|, s(T2), ... from a simulation of the design's scenario: "
                        "sampled (the generated step at Ts, default), continuous, or both")
    p.add_argument("--markdown", metavar="FILE", help="also write the report as Markdown with LaTeX to FILE")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.analysis.conditions import check_design
    from pt_codegen.analysis.conditions.report import markdown, text

    from pt_codegen.codegen.outfolder import resolve
    from pt_codegen.core.spec import shown

    if args.markdown:
        resolve(args.markdown, "--markdown", want_dir=False)  # a folder or a loop: refused before any work
    design = load_from_args(args)
    sim = args.from_simulation
    rates = () if sim is None else (("sampled", "continuous") if sim == "both" else (sim,))
    report = check_design(design, rates)
    print(text(report), end="")
    if args.markdown:
        write_file(args.markdown, markdown(report))
        print(f"wrote {shown(args.markdown, None)}")
    return report.exit_status
