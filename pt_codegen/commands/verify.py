"""``pt-codegen verify DIR``: C against the Python reference, and CasADi as a second oracle.

Exit 0 when every comparison passes, 1 when a check fails (the C does not compile cleanly, or
an implementation disagrees), 2 on bad input (no or a malformed manifest, a manifest that does
not match its design, a compiler that does not work, a bad option).
"""
from __future__ import annotations

import argparse
import sys

from pt_codegen.design.design import SIM_SAMPLES_MAX


def _steps(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of steps, got {text!r}") from None
    if not 1 <= n <= SIM_SAMPLES_MAX:
        raise argparse.ArgumentTypeError(f"{n} is outside the allowed range [1, {SIM_SAMPLES_MAX}]")
    return n


def add_parser(sub) -> None:
    p = sub.add_parser("verify", help="check a generated design back to back",
                       description="Compile DIR's C with cffi, run it against DIR's Python reference in closed loop and "
                                   "on random inputs, and against CasADi's evaluation of the same symbolic step. "
                                   "Prints max abs and rel error per field; exit 1 on failure, 2 on bad input.")
    p.add_argument("dir", metavar="DIR", help="a generated design folder (with manifest.json)")
    p.add_argument("--steps", type=_steps, default=10_000,
                   help=f"steps per run, 1..{SIM_SAMPLES_MAX} (default 10000 = 1 s at 10 kHz)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random input sequence")
    p.add_argument("--compiler", default="gcc", help="C compiler (gcc or clang)")
    p.add_argument("--no-casadi", action="store_true", help="skip the CasADi oracle")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pt_codegen.toolchain.build import CompileFailed, CompilerMissing, working_compiler
    from pt_codegen.codegen.manifest import load_checked
    from pt_codegen.verify.backtoback import verify

    load_checked(args.dir)  # ManifestError / DesignError: exit 2, before compiling anything
    try:
        working_compiler(args.compiler)
        results = verify(args.dir, args.steps, args.seed, args.compiler, with_casadi=not args.no_casadi)
    except CompilerMissing as exc:
        print(f"pt-codegen: error: --compiler {args.compiler}: {exc}", file=sys.stderr)
        return 2
    except CompileFailed as exc:
        print(str(exc).rstrip(), file=sys.stderr)
        print("verify: FAIL (the generated C does not compile cleanly under the strict flags)")
        return 1
    for r in results:
        print(r.table())
        print()
    ok = all(r.ok for r in results)
    print("verify:", "PASS" if ok else "FAIL")
    return 0 if ok else 1
