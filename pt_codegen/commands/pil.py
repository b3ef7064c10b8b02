"""``pt-codegen pil DIR``: processor-in-the-loop on an emulated Cortex-M (QEMU)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("pil", help="run a generated design on an emulated Cortex-M, compare with the reference",
                       description="Cross-compile DIR's step with a replay harness of its own (startup code, linker "
                                   "script, semihosting; no vendor SDK), run it under qemu-system-arm on a closed-loop "
                                   "input trace recorded from the Python reference, and compare every status, output "
                                   "and state field bit for bit. Exit 1 on a mismatch (naming the first sample and "
                                   "field), 2 on bad input, a missing tool or an emulator timeout.")
    p.add_argument("dir", metavar="DIR", help="a generated design folder (with manifest.json)")
    p.add_argument("--cpu", default="cortex-m4f", help="cortex-m4f (mps2-an386) or cortex-m7 (mps2-an500)")
    p.add_argument("--steps", type=int, default=2000, help="samples of the closed-loop trace (default 2000)")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds the emulator may run (default 300)")
    p.add_argument("--json", metavar="F", help="write the result (mismatches, instructions, stack) as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.pil.check import run_pil, write_json
    from pt_codegen.pil.target import PilError

    try:
        r = run_pil(Path(args.dir), args.cpu, args.steps, args.timeout)
    except PilError as exc:
        print(f"pt-codegen: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a build that fails, a target that stops early
        print(f"pil: FAILED: {exc}", file=sys.stderr)
        return 1
    print(f"pil {r.design} on {r.cpu} ({r.precision}): {r.steps} samples, {r.mismatched_samples} mismatched")
    for ph, s in r.instructions.items():
        print(f"  {ph:9s} instructions per step: median {s['median']:.0f}, min {s['min']:.0f}, max {s['max']:.0f} ({s['samples']} samples)")
    print(f"  stack of one step (painted): max {r.stack_max} B")
    if args.json:
        write_json(r, Path(args.json))
    if r.first is not None:
        f = r.first
        print(f"pil: first mismatch at sample {f.sample}, field {f.field}: target {f.target}, reference {f.reference}"
              f" ({', '.join(f'{k} {v}' for k, v in sorted(r.fields_mismatched.items()))} samples)")
    if not r.bit_exact_required:
        from pt_codegen.pil.check import LIBM_TOL
        worst = max(r.max_rel_diff, key=r.max_rel_diff.get)
        print(f"  the step calls the C library's {', '.join(r.libm)}: not bit-exact across C libraries; largest "
              f"difference {r.max_rel_diff[worst]:.3g} of the range ({worst}), tolerance {LIBM_TOL:g}")
    if not r.ok:
        print("pil: FAIL")
        return 1
    print("pil: PASS (bit for bit)" if r.mismatched_samples == 0 else "pil: PASS (within the tolerance)")
    return 0
