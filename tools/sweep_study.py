#!/usr/bin/env python3
"""A 10^5-run Monte Carlo study of sim-a's deployed loop (issue 23, item 7): the 27-plant grid
(true a0, a1, b0 at x0.8, x1, x1.2 of the model) with the true b0 continued to x1.4, x1.6, x1.8
(where the boundary predicted from the generated step lies), sensor noise drawn in [0, 1e-3] um,
and the gains k0, k1 drawn from lists, through ``pt-codegen sweep`` itself (under ``nice``).

It copies the sweep's ``deployed_b0.png`` (the predicted boundary, margins.py, over the observed
one) and ``scatter.png`` to docs/sweep/study/ and rewrites the part of docs/sweep.md between
``<!-- sweep-study:begin -->`` and ``<!-- sweep-study:end -->``: the command, runs/s, the load
(``uptime``) before and after, and the summary's tables.  A measurement, not a test.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

from pt_codegen.design.design import load_design
from pt_codegen.reports.docblock import replace_block

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- sweep-study:begin -->", "<!-- sweep-study:end -->"
PLANT = {"a0": (0.8, 1.0, 1.2), "a1": (0.8, 1.0, 1.2), "b0": (0.8, 1.0, 1.2, 1.4, 1.6, 1.8)}
GAINS = ("controller.k0=300,3000,30000", "controller.k1=5,20,80,320")
NOISE = "sim.noise_std=0:0.001"
_LAST = re.compile(r"(\d+) run now in ([0-9.]+) s \((\d+) runs/s")


def grid() -> list[str]:
    """The --grid options: the gains, the true plant's factors of sim-a's model, the noise."""
    design = load_design("pteso_ptsmc", "sim-a")
    plant = [f"plant.{k}=" + ",".join(repr(round(f * design.param(k), 6)) for f in fs) for k, fs in PLANT.items()]
    return [*GAINS, *plant, NOISE]


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "sweep-study")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "sweep.md")
    args = ap.parse_args(argv)
    shutil.rmtree(args.out, ignore_errors=True)
    opts = ["sweep", "pteso_ptsmc", "--preset", "sim-a", *[x for g in grid() for x in ("--grid", g)],
            "--samples", str(args.samples), "--seed", "1", "--workers", str(args.workers), "--quiet"]
    before = uptime()
    t = time.perf_counter()
    p = subprocess.run(["nice", "-n", "10", sys.executable, "-m", "pt_codegen.cli", *opts, "--out", str(args.out)],
                       cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = uptime()
    m = _LAST.search(p.stderr)
    if p.returncode != 0 or not m:
        raise SystemExit(f"the study failed ({p.returncode}): {p.stderr[-600:]}")
    figs = args.doc.parent / "sweep" / "study"
    figs.mkdir(parents=True, exist_ok=True)
    for png in ("deployed_b0.png", "scatter.png"):
        shutil.copyfile(args.out / png, figs / png)
    summary = (args.out / "summary.md").read_text(encoding="utf-8")
    body = summary.split("## What the runs showed", 1)[1].split("## Plots", 1)[0].strip()
    body = body.replace("### `", "#### `").replace("## Gain conditions", "#### Gain conditions")
    cmd = "nice -n 10 pt-codegen " + " ".join(f"'{o}'" if "=" in o else o for o in opts) + " --out out/sweep-study"
    text = (f"`{cmd}` (`make sweep-study`, `tools/sweep_study.py`): {m[1]} runs in {m[2]} s of runs, "
            f"**{m[3]} runs/s** on {args.workers} workers; {wall:.0f} s from the command to its exit (design, "
            f"conditions, cluster, runs, compaction, plots). Load: `{before}` before, `{after}` after (2 cores "
            "shared with other sessions).\n\n"
            "#### What the runs showed\n\n" + body + "\n\n"
            "The boundary predicted from the generated step (margins.py, the line) over the runs (colour) -- per "
            "k1, against k0 and the true b0:\n\n![deployed b0](sweep/study/deployed_b0.png)\n\n"
            "![scatter](sweep/study/scatter.png)\n")
    replace_block(args.doc, BEGIN, END, text, "Sweeps and Monte Carlo runs")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
