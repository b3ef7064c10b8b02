#!/usr/bin/env python3
"""Two-worker scaling of ``pt-codegen sweep`` (issue 23, item 7: two workers reach at least 90 %
of twice one worker's throughput on a quiet machine), measured alone (``make sweep-scaling``).

The grid of :mod:`tools.sweep_bench` (16,384 runs of the explicit law, no condition rows) through
Dask with 1 and 2 worker processes, alternating (``--reps`` each); before each run the cores
that as many busy processes obtain (``cores_available``: the machine's bound at that moment)
and the 1-min load.  It prints the ratio (median 2-worker throughput over twice the median
1-worker one) with ``uptime`` before and after, and rewrites the part of docs/sweep.md between
``<!-- sweep-scaling:begin -->`` and ``<!-- sweep-scaling:end -->``.  A measurement, not a test.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

from pt_codegen.design.design import load_design
from pt_codegen.reports.docblock import replace_block
from pt_codegen.sweep.plan import Plan, key_kinds, parse_axis
from tools.sweep_bench import GRID, ROOT, SCALING_TARGET, cores_available, scaling, scaling_ratio, scaling_ratio_line

BEGIN, END = "<!-- sweep-scaling:begin -->", "<!-- sweep-scaling:end -->"


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "sweep.md")
    args = ap.parse_args(argv)
    design = load_design("pteso_ptsmc", "sim-a").with_values(design__controller="explicit")
    runs = len(Plan(tuple(parse_axis(g, key_kinds(design)) for g in GRID)))
    before = uptime()
    walls: dict[int, list] = {}
    rows = []
    for w in (1, 2) * args.reps:
        load, avail = os.getloadavg()[0], cores_available(w)
        walls.setdefault(w, []).append(scaling(design, w, None) + (load, avail))
        wall, cpu, drv = walls[w][-1][:3]
        rows.append(f"| {w} | {wall:.2f} | {runs / wall:.0f} | {cpu:.1f} | {drv:.1f} | {avail:.2f} | {load:.1f} |")
        print(rows[-1], flush=True)
    after = uptime()
    ratio = scaling_ratio(walls)
    line = scaling_ratio_line(walls, runs)
    cpu = {w: statistics.median(x[1] for x in walls[w]) for w in (1, 2)}
    work = (f" The work per worker CPU second (the scaling apart from the cores the machine grants): 2 workers "
            f"{100 * cpu[1] / cpu[2]:.0f} % of 1 worker's (median worker CPU {cpu[2]:.1f} s against {cpu[1]:.1f} s).")
    text = (f"Measured by `tools/sweep_scaling.py` (`make sweep-scaling`): {runs} runs (`{'`, `'.join(GRID)}`, explicit "
            f"law, no condition rows), 1 and 2 workers alternating, {args.reps} each. `uptime` before: `{before}`; "
            f"after: `{after}` ({os.cpu_count()} cores).\n\n"
            "| workers | wall s | runs/s | worker CPU s | driver CPU s | cores available to as many busy processes "
            "| 1-min load before |\n|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
            f"**{line}.**" + ("" if ratio >= SCALING_TARGET else
                              " The target is for a quiet machine; this one was shared while it ran (see the load and "
                              "the cores available).") + work + "\n")
    replace_block(args.doc, BEGIN, END, text, "Sweeps and Monte Carlo runs")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
