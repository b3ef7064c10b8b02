#!/usr/bin/env python3
"""The cost of the sampled-data law: scripts/bench.py on sim-a with the implicit law (the
default), the same design with the explicit law (26), each against CasADi's generated code of
the same step.  Writes the block between ``<!-- bench-sampled:begin -->`` and
``<!-- bench-sampled:end -->`` of docs/benchmark.md (``make bench-sampled``).  A measurement:
it prints ratios against the peer measured in the same run and never fails on one."""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import bench  # noqa: E402

from pt_codegen.design.design import load_design  # noqa: E402
from pt_codegen.analysis.docblock import replace_block  # noqa: E402
from pt_codegen.backends.emit import generate  # noqa: E402

BEGIN, END = "<!-- bench-sampled:begin -->", "<!-- bench-sampled:end -->"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=101)
    ap.add_argument("--compilers", default="gcc")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "benchmark.md")
    args = ap.parse_args(argv)
    compilers = [c for c in args.compilers.split(",") if c]
    for tool in [*compilers, "valgrind"]:
        bench.need(tool)
    header = bench.machine()
    base = load_design("pteso_ptsmc", "sim-a")
    results, times = [], []
    with tempfile.TemporaryDirectory(prefix="ptc-bench-sampled-") as tmp:
        for law in ("implicit", "explicit"):
            d = base.with_values(design__controller=law, design__name=f"pteso_ptsmc_sim_a_{law}")
            gen_dir = generate(d, Path(tmp) / "gen")
            r, t = bench.bench_design(gen_dir, compilers, args.repeats, 2000, False, Path(tmp))
            results += r
            times.append(t)
    intro = ("sim-a, the sampled-data law (`implicit`, the default) and the paper's (26) (`explicit`), each "
             "against CasADi's generated code of the same step; measured by `make bench-sampled` "
             "(`scripts/bench_sampled.py`, the tables of `scripts/bench.py`).\n\n")
    section = intro + bench.tables(results, times, args.repeats, header)
    print(section)
    replace_block(args.doc, BEGIN, END, section, "Benchmark")
    print(f"updated {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
