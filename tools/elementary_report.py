#!/usr/bin/env python3
"""Measure the generated elementary functions against mpmath and rewrite the table of
docs/elementary.md (between ``<!-- elementary:begin -->`` and ``<!-- elementary:end -->``)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from pt_codegen.reports.docblock import replace_block
from pt_codegen.lowering.elementary.accuracy import measure
from pt_codegen.lowering.elementary.expand import ACCURACY
from pt_codegen.lowering.elementary.fit import DEGREES
from pt_codegen.lowering.elementary.functions import build
from pt_codegen.lowering.elementary.names import NAMES

ROOT = Path(__file__).resolve().parent.parent

BEGIN, END = "<!-- elementary:begin -->", "<!-- elementary:end -->"
#: The arguments the committed designs pass: exp(rho*r*Ts), expm1(rho*r*Ts) and cos(rho*b*Ts) with rho up to
#: rho0/mu1 (|x| < 1 for every preset), tanh(s/k0) (any value): the sweeps below cover them.
STEP_SPANS = {"exp": (-1.0, 0.0), "expm1": (-1.0, 0.0), "cos": (-1.0, 1.0), "sin": (-1.0, 1.0), "tanh": (-10.0, 10.0)}
#: The kernel a function evaluates (expm1 shares exp's).
KERNEL = {"expm1": "exp"}


def table() -> str:
    out = ["| function | format | kernel degree | operations | domain of the sweep | points | max error [ulp] | stated bound [ulp] | "
           "max error on the step's arguments [ulp] |", "|---|---|---:|---:|---|---:|---:|---:|---:|"]
    for precision in ("single", "double"):
        for name in NAMES:
            full = measure(name, precision)
            step = measure(name, precision, span=STEP_SPANS[name])
            ops, _ = build(name, precision)
            out.append(f"| {name} | {'float32' if precision == 'single' else 'float64'} | {DEGREES[precision][KERNEL.get(name, name)]} | {len(ops)} | "
                       f"[{full.lo:.7g}, {full.hi:.7g}] | {full.points:,} | {full.max_ulp:.3f} | {ACCURACY[precision][name]} | "
                       f"{step.max_ulp:.3f} on [{step.lo:g}, {step.hi:g}] |")
            print(out[-1], flush=True)
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "elementary.md")
    args = ap.parse_args(argv)
    replace_block(args.doc, BEGIN, END, table(), "Generated elementary functions")
    print(f"updated {args.doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
