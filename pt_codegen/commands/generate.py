"""``pt-codegen generate``: write the C99 step, the Python reference and the manifest."""
from __future__ import annotations

import argparse
import os
import shlex
import sys

from pt_codegen.core.spec import shown
from pt_codegen.commands import add_design_args, load_from_args


def add_parser(sub) -> None:
    p = sub.add_parser("generate", help="generate C99 + Python reference for a design",
                       description="Write DIR/<design>_<preset>/ with <name>.h, <name>.c, <name>_ref.py, manifest.json.")
    add_design_args(p)
    p.add_argument("--out", default="generated", metavar="DIR", help="output folder (default: generated)")
    p.add_argument("--strict", action="store_true",
                   help="refuse (exit 1) when a checkable gain condition fails (see `pt-codegen conditions`)")
    p.set_defaults(func=run)


def conditions_command(args: argparse.Namespace) -> str:
    """The ``pt-codegen conditions`` command line of the same design (every design option kept)."""
    words = ["pt-codegen", "conditions", args.design, "--preset", args.preset]
    for opt in ("design_file", "discretization", "controller", "delay", "precision", "dtilde", "miss_gain"):
        if getattr(args, opt, None) is not None:
            words += ["--" + opt.replace("_", "-"), str(getattr(args, opt))]
    return shown(" ".join(shlex.quote(w) for w in words), None)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.analysis.conditions import failing_conditions
    from pt_codegen.codegen.emit import generate, output_dir
    from pt_codegen.codegen.outdir import owned_entries
    from pt_codegen.codegen.outfolder import locked, made_folder, resolve

    design = load_from_args(args)
    root = resolve(args.out, "--out", want_dir=True)  # a loop or a file in the way: refused before any work
    target = output_dir(design, root)
    if os.path.lexists(target):
        owned_entries(target)  # a folder pt-codegen did not make: refused before any work
    with made_folder(root), locked(root / f".{design.name}.lock", str(output_dir(design, args.out))):  # one writer
        failing = failing_conditions(design)
        for c in failing:
            print(f"pt-codegen: warning: gain condition fails: {c.summary()}", file=sys.stderr)
        if failing and args.strict:
            print(f"pt-codegen: error: {len(failing)} gain condition(s) fail; not generating (--strict). "
                  f"Details: {conditions_command(args)}", file=sys.stderr)
            return 1
        summary = margin_summary(design)
        generate(design, root, notes=margin_notes(summary))
    if summary:  # a note beside the warnings: stdout stays the one line naming what was written
        print(f"pt-codegen: note: {summary}", file=sys.stderr)
    print(f"wrote {shown(output_dir(design, args.out), None)}/")
    return 0


def margin_notes(summary: str) -> list[str] | None:
    """The header's line from :func:`margin_summary` (None: no line)."""
    return [f"Predicted margins: {summary}."] if summary else None


def margin_summary(design) -> str:
    """One line on the generated loop's predicted margins (pteso_ptsmc's implicit law; else ''):
    the true-b0 interval and the delay margin of ``sampled.generated.*``, and whether the loop
    tolerates the command applied one sample off the planned delay."""
    from pt_codegen.analysis.conditions.margins import margins
    from pt_codegen.lowering.discretize import build_step

    if design.scheme != "pteso_ptsmc" or design.controller != "implicit":
        return ""
    m = margins(design, build_step(design))
    lo, hi = (_bound(x) for x in m.b0)
    a_lo, a_hi = (_bound(x) for x in m.a0)
    late = "> 3" if m.delay_late == float("inf") else f"{m.delay_late:.2f}"
    early = "" if design.delay == 0 else (", earlier: > 1" if m.delay_early == float("inf") else f", earlier: {m.delay_early:.2f}")
    ok = m.delay_late > 1 and (design.delay == 0 or m.delay_early >= 1)
    return (f"predicted from the generated step (rho < 1): stable for true b0 / model b0 in ({lo}, {hi}), "
            f"true a0 / model a0 in ({a_lo}, {a_hi}); delay margin "
            f"[samples] later than planned: {late}{early}; the command applied one sample off design.delay = "
            f"{design.delay}: {'tolerated' if ok else 'NOT tolerated (the command alternates or the loop runs away)'}")


def _bound(x: float) -> str:
    """A predicted factor: 0 and inf say none in the searched range."""
    return "0" if x == 0.0 else ("inf" if x == float("inf") else f"{x:.3g}")
