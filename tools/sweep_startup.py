#!/usr/bin/env python3
"""Start-up of ``pt-codegen sweep``: the seconds from the command to the first chunk submitted
(the sweep's own last line reports it: this process's start time to the first ``submit``), and
the wall time of a whole 2-run sweep, each with a fresh LocalCluster (``--workers 1``) and on a
warm scheduler (a running ``dask scheduler`` with one ``dask worker``, ``--scheduler``).  The
design's generated code, its batch simulator and its condition rows are in the user's caches
(one warm-up run first), as for every sweep after the first of a design.

It rewrites the part of docs/sweep.md between ``<!-- sweep-startup:begin -->`` and
``<!-- sweep-startup:end -->``.  A measurement, not a test.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pt_codegen.reports.docblock import replace_block

ROOT = Path(__file__).resolve().parent.parent

SWEEP = [sys.executable, "-m", "pt_codegen.cli", "sweep", "pteso_ptsmc", "--preset", "sim-a",
         "--grid", "controller.k0=300,3e4", "--quiet"]
_FIRST = re.compile(r"first chunk submitted ([0-9.]+) s after the command")


def one(out: Path, extra: list[str]) -> tuple[float, float]:
    """(seconds to the first chunk, wall seconds) of one 2-run sweep."""
    shutil.rmtree(out, ignore_errors=True)
    t = time.time()
    p = subprocess.run([*SWEEP, "--out", str(out), *extra], cwd=ROOT, capture_output=True, text=True)
    wall = time.time() - t
    m = _FIRST.search(p.stderr)
    if p.returncode != 0 or not m:
        raise SystemExit(f"sweep failed ({p.returncode}): {p.stderr[-400:]}")
    return float(m[1]), wall


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def warm_scheduler() -> tuple[str, list[subprocess.Popen]]:
    port = _port()
    bin_ = Path(sys.executable).parent
    sched = subprocess.Popen([str(bin_ / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--dashboard-address", ":0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(3)
    worker = subprocess.Popen([str(bin_ / "dask"), "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1",
                               "--nthreads", "1", "--preload", "pt_codegen.sweep.worker"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    time.sleep(8)
    return f"tcp://127.0.0.1:{port}", [worker, sched]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--doc", default=str(ROOT / "docs" / "sweep.md"))
    args = ap.parse_args()
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "s"
        one(out, ["--workers", "1"])  # warm the caches (design, build, condition rows)
        fresh = [one(out, ["--workers", "1"]) for _ in range(args.repeats)]
        addr, procs = warm_scheduler()
        try:
            one(out, ["--scheduler", addr])  # the worker builds (or finds) the simulator once
            warm = [one(out, ["--scheduler", addr]) for _ in range(args.repeats)]
        finally:
            for p in procs:
                p.terminate()
                p.wait(timeout=30)
    load1 = os.getloadavg()

    def med(xs, i):
        return statistics.median(x[i] for x in xs)

    def all_(xs, i):
        return ", ".join(f"{x[i]:.1f}" for x in xs)

    text = (f"Measured by `tools/sweep_startup.py` (`make sweep-startup`), {args.repeats} repeats each, caches warm; "
            f"load average (1/5/15 min) {load0[0]:.1f}/{load0[1]:.1f}/{load0[2]:.1f} before, "
            f"{load1[0]:.1f}/{load1[1]:.1f}/{load1[2]:.1f} after, on {os.cpu_count()} cores"
            f"{' shared with other jobs: pessimistic' if load0[0] > 1.5 else ''}.\n\n"
            "| cluster | command to first chunk submitted [s] | whole 2-run sweep [s] | each (first chunk) | each (whole) |\n"
            "|---|---|---|---|---|\n"
            f"| fresh LocalCluster, `--workers 1` | {med(fresh, 0):.1f} | {med(fresh, 1):.1f} | {all_(fresh, 0)} | "
            f"{all_(fresh, 1)} |\n"
            f"| warm scheduler, `--scheduler` | {med(warm, 0):.1f} | {med(warm, 1):.1f} | {all_(warm, 0)} | "
            f"{all_(warm, 1)} |\n")
    replace_block(Path(args.doc), "<!-- sweep-startup:begin -->", "<!-- sweep-startup:end -->", text,
                  "Sweeps and Monte Carlo runs")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
