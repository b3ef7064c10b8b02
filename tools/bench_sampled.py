#!/usr/bin/env python3
"""The cost of the sampled-data law and of the observer's discretization: tools/bench.py on
sim-a with the implicit law (the default) and the explicit law (26), each with the zoh observer
(the default) and the rk4 one, in double and (the implicit law) float32, each against CasADi's
generated code of the same step.  Writes the block between ``<!-- bench-sampled:begin -->`` and
``<!-- bench-sampled:end -->`` of docs/benchmark.md (``make bench-sampled``).  A measurement:
it prints ratios against the peer measured in the same run and never fails on one."""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path


from tools import bench

from pt_codegen.design.design import load_design
from pt_codegen.reports.docblock import replace_block
from pt_codegen.codegen.emit import generate

ROOT = Path(__file__).resolve().parent.parent

BEGIN, END = "<!-- bench-sampled:begin -->", "<!-- bench-sampled:end -->"
#: (discretization, controller, precision) of the variants measured.
VARIANTS = (("zoh", "implicit", "double"), ("zoh", "explicit", "double"), ("rk4", "implicit", "double"),
            ("rk4", "explicit", "double"), ("zoh", "implicit", "single"), ("rk4", "implicit", "single"))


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
        for method, law, precision in VARIANTS:
            name = f"pteso_ptsmc_sim_a_{method}_{law}" + ("_f32" if precision == "single" else "")
            d = base.with_values(design__discretization=method, design__controller=law, design__precision=precision,
                                 design__name=name)
            gen_dir = generate(d, Path(tmp) / "gen")
            r, t = bench.bench_design(gen_dir, compilers, args.repeats, 2000, False, Path(tmp))
            results += r
            times.append(t)
    intro = ("sim-a, the sampled-data law (`implicit`, the default) and the paper's (26) (`explicit`), with the "
             "`zoh` observer (the default) and the `rk4` one, each against CasADi's generated code of the same "
             "step (CasADi's is double precision also for the float32 designs, `_f32`); measured by "
             "`make bench-sampled` (`tools/bench_sampled.py`, the tables of `tools/bench.py`).\n\n")
    section = intro + bench.tables(results, times, args.repeats, header)
    print(section)
    replace_block(args.doc, BEGIN, END, section, "Benchmark")
    print(f"updated {args.doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
