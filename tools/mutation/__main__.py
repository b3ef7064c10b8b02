"""Run the mutation suite and write docs/mutants.md (``make test-mutants``).

Every mutant of :data:`tools.mutation.mutants_table.MUTANTS` is planted in a temporary copy and
checked in a fresh process (see :mod:`tools.mutation.harness`).  Exit 1 when a mutant survives that
is not explained; the report names every survivor.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from tools.mutation.mutants_table import MUTANTS
from tools.mutation.harness import report, run_mutant

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="mutant names (default: all)")
    ap.add_argument("--steps", type=int, default=500, help="verify steps per run (default 500)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "mutants.md"), help="report file ('-': none)")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]
    outcomes = []
    for i, m in enumerate(chosen, 1):
        o = run_mutant(m, steps=args.steps)
        outcomes.append(o)
        print(f"[{i}/{len(chosen)}] {m.name}: {'killed' if o.killed else 'SURVIVED'} ({o.detail}) {o.seconds:.0f} s", flush=True)
    killed = sum(o.killed for o in outcomes)
    print(f"score: {killed} of {len(outcomes)} killed")
    if args.out != "-" and not args.only:
        Path(args.out).write_text(report(outcomes), encoding="utf-8")
        print(f"wrote {args.out}")
    unexplained = [o.name for o in outcomes if not o.killed and not next(m for m in chosen if m.name == o.name).why]
    return 1 if unexplained else 0


if __name__ == "__main__":
    sys.exit(main())
