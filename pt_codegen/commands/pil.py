"""``pt-codegen pil DIR``: processor-in-the-loop on an emulated Cortex-M (QEMU)."""
from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path

from pt_codegen.core.spec import shown


def add_parser(sub) -> None:
    p = sub.add_parser("pil", help="run a generated design on an emulated Cortex-M, compare with the reference",
                       description="Cross-compile DIR's step with a replay harness of its own (startup code, linker "
                                   "script, semihosting; no vendor SDK), run it under qemu-system-arm on a closed-loop "
                                   "input trace recorded from the Python reference, and compare every status, output "
                                   "and state field bit for bit. Exit 1 on a mismatch (naming the first sample and "
                                   "field), 2 on bad input, a missing tool or an emulator timeout.")
    p.add_argument("dir", metavar="DIR", help="a generated design folder (with manifest.json)")
    p.add_argument("--cpu", default="cortex-m4f", help="cortex-m4f (mps2-an386) or cortex-m7 (mps2-an500)")
    p.add_argument("--steps", type=int, default=2000, help="samples of the closed-loop trace, 1 to 2000000 (default 2000)")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds the emulator may run, in (0, 86400] (default 300)")
    p.add_argument("--json", metavar="F", help="write the result (mismatches, instructions, stack) as JSON (a new file, or one pil wrote)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.codegen.outfolder import output_file
    from pt_codegen.pil.check import check_options, is_pil_json, json_text, run_pil
    from pt_codegen.pil.target import PilError

    try:
        with ExitStack() as stack:  # an exception leaves no --json file and no temporary
            check_options(args.cpu, args.steps, args.timeout)
            tmp = stack.enter_context(output_file(args.json, "--json", ours=is_pil_json)) if args.json else None
            r = run_pil(Path(args.dir), args.cpu, args.steps, args.timeout)
            _print(r)
            if tmp is not None:
                tmp.write_text(json_text(r), encoding="utf-8")
    except PilError as exc:
        print(f"pt-codegen: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a build that fails, a target that stops early
        print(f"pil: FAILED: {shown(exc, 4000)}", file=sys.stderr)
        return 1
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


def _print(r) -> None:
    """The summary lines of a PIL result."""
    print(f"pil {shown(r.design)} on {r.cpu} ({r.precision}): {r.steps} samples, {r.mismatched_samples} mismatched")
    for ph, s in r.instructions.items():
        print(f"  {ph:9s} instructions per step: median {s['median']:.0f}, min {s['min']:.0f}, max {s['max']:.0f} ({s['samples']} samples)")
    print(f"  stack of one step (painted): max {r.stack_max} B")
