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
    for opt in ("design_file", "discretization", "controller", "delay", "precision"):
        if getattr(args, opt, None):
            words += ["--" + opt.replace("_", "-"), getattr(args, opt)]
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
        generate(design, root)
    print(f"wrote {shown(output_dir(design, args.out), None)}/")
    return 0
