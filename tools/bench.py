#!/usr/bin/env python3
"""Benchmark the generated step against CasADi's own C code generation of the same step.

For every generated design (a folder under ``generated/`` with a manifest.json) this script

1. times the generation of the design (``generate``: build the statement list, print, write);
2. records the inputs of one closed-loop run (the Python reference driving the plant
   simulation over the scenario, at least ``--min-steady`` samples past max(T1, T2));
3. generates CasADi's C for the identical discrete step
   (``casadi.Function.generate`` of ``backends.casadi.step_function(build_step(design))``);
4. compiles the design's C, CasADi's C and ``tools/bench_harness.c`` with the same compiler
   and flags (``-O2``) into one program, which replays the recorded inputs through both:
   time per step (median of ``--repeats`` repeats, the two implementations alternating) and
   instructions per step from ``valgrind --tool=callgrind`` (repeatable), for the transient
   phase (t < max(T1, T2)) and the steady phase apart;
5. measures the Python reference's steps per second and the wall time of
   ``pt-codegen verify`` on the design.

It prints the tables and, with ``--doc FILE`` (default docs/benchmark.md), rewrites the part of
FILE between the ``<!-- bench:begin -->`` and ``<!-- bench:end -->`` markers.  It is a
measurement, not a test: it never fails on a ratio; it exits nonzero only when a tool is
missing or a build or run fails.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path


import casadi

from pt_codegen.backends.casadi import bare_state, step_function
from pt_codegen.toolchain.build import load_manifest, load_reference
from pt_codegen.design.design import Design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.codegen.emit import generate
from pt_codegen.toolchain.steppers import PyStepper
from pt_codegen.reports.docblock import replace_block
from tools.bench_trace import Trace, design_of, designs, record_trace  # noqa: F401 (bench_sampled reads them here)

ROOT = Path(__file__).resolve().parent.parent

HARNESS = Path(__file__).resolve().parent / "bench_harness.c"
PHASES = ("early", "transient", "steady")
PHASE_TEXT = {"early": "t < min(T1,T2)", "transient": "t < max(T1,T2)", "steady": "t >= max(T1,T2)"}
IMPLS = ("gen", "casadi")
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"


class ToolMissing(RuntimeError):
    """A compiler or valgrind that the benchmark needs is not installed."""


def need(tool: str) -> str:
    """Absolute path of ``tool`` or :class:`ToolMissing` saying how to get it."""
    path = shutil.which(tool)
    if path is None:
        raise ToolMissing(f"{tool} not found (Debian: apt-get install {'valgrind' if tool == 'valgrind' else tool})")
    return path


def tool_version(cmd: list[str]) -> str:
    """First line of ``cmd``'s version output."""
    res = subprocess.run(cmd, capture_output=True, text=True)
    return (res.stdout or res.stderr).strip().splitlines()[0]


def python_steps_per_second(gen_dir: Path, trace: Trace, repeats: int = 3) -> float:
    """The generated Python reference's ``step`` over the trace: best of ``repeats``."""
    mod = load_reference(gen_dir)
    inputs = [mod.Input(**dict(zip(trace.names, row))) for row in trace.rows]
    best = float("inf")
    for _ in range(repeats):
        st, p, out = mod.State(), mod.Params(), mod.Output()
        mod.init(st, p)
        t0 = time.perf_counter()
        for inp in inputs:
            mod.step(st, p, inp, out)
        best = min(best, time.perf_counter() - t0)
    return len(inputs) / best


def generation_seconds(design: Design, repeats: int = 3) -> float:
    """Median wall time of ``generate(design)`` into a scratch folder."""
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t0 = time.perf_counter()
            generate(design, tmp)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def verify_seconds(gen_dir: Path) -> tuple[float, bool]:
    """Wall time of ``pt-codegen verify DIR`` (a fresh interpreter, default 10,000 steps)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pt_codegen.cli", "verify", str(gen_dir)],
                         capture_output=True, text=True, env=env, cwd=ROOT)
    return time.perf_counter() - t0, res.returncode == 0


def _c_array(values: list[float]) -> str:
    return "{" + ", ".join("NAN" if math.isnan(float(v)) else repr(float(v)) for v in values) + "}"


def write_casadi(design: Design, build: Path) -> dict:
    """CasADi's C of the step into ``build``; returns the facts the harness config needs."""
    prog = build_step(design)
    f = step_function(prog, "casadi_step")
    cg = casadi.CodeGenerator("casadi_step.c", {"with_header": True})
    cg.add(f)
    cg.generate(str(build) + os.sep)
    return {"nw": int(f.sz_w()), "niw": int(f.sz_iw()), "nx": len(bare_state(prog)), "no": len(prog.outputs),
            "state": [s.name for s in bare_state(prog)],
            "u_index": [o.name for o in prog.outputs].index("u"), "instructions": int(f.n_instructions())}


def write_config(gen_dir: Path, build: Path, trace: Trace, ca: dict) -> None:
    """bench_config.h: the design's names, the trace (struct and row form), CasADi's start."""
    m = load_manifest(gen_dir)
    py = PyStepper(gen_dir)
    x0 = [float(py.state()[name]) for name in ca["state"]]
    p = [float(getattr(py.params, f["name"])) for f in m["structs"]["params"]["fields"]]
    s = m["structs"]
    lines = [
        "/* Written by tools/bench.py. */",
        f'#define DESIGN_HEADER "{m["files"]["header"]}"',
        f"#define D_STATE {s['state']['type']}",
        f"#define D_PARAMS {s['params']['type']}",
        f"#define D_OUTPUT {s['output']['type']}",
        f"#define D_INPUT {s['input']['type']}",
        f"#define D_DEFAULT_PARAMS {s['params']['default']}",
        f"#define D_INIT {m['functions']['init']}",
        f"#define D_STEP {m['functions']['step']}",
        f"#define TRACE_N {len(trace.rows)}",
        f"#define TRACE_K {trace.transient}",
        f"#define TRACE_K1 {trace.early}",
        f"#define CA_NX {ca['nx']}",
        f"#define CA_NO {ca['no']}",
        f"#define CA_NW {ca['nw']}",
        f"#define CA_NIW {ca['niw']}",
        f"#define CA_U_INDEX {ca['u_index']}",
        f'#include "{m["files"]["header"]}"',
        '#include "casadi_step.h"',
        f"static const double ca_x0[{len(x0)}] = {_c_array(x0)};",
        f"static const double ca_p[{len(p)}] = {_c_array(p)};",
        f"static const double trace_rows[TRACE_N][{len(trace.names)}] = {{",
        *("    " + _c_array(r) + "," for r in trace.rows),
        "};",
        "static const D_INPUT trace_in[TRACE_N] = {",
        *("    {" + ", ".join(f".{n} = {v!r}" for n, v in zip(trace.names, r)) + "}," for r in trace.rows),
        "};",
    ]
    (build / "bench_config.h").write_text("\n".join(lines) + "\n", encoding="utf-8")


def build_harness(gen_dir: Path, build: Path, out: Path, cc: str, cflags: list[str]) -> Path:
    """Compile the three translation units separately (no cross-unit inlining) into ``out``."""
    m = load_manifest(gen_dir)
    objs = []
    out.mkdir(exist_ok=True)
    for src in (gen_dir / m["files"]["source"], build / "casadi_step.c", HARNESS):
        obj = out / (src.stem + ".o")
        cmd = [cc, *cflags, "-std=c99", f"-I{build}", f"-I{gen_dir}", "-c", str(src), "-o", str(obj)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
        objs.append(str(obj))
    exe = out / "harness"
    res = subprocess.run([cc, *objs, "-o", str(exe), "-lm"], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"link failed:\n{res.stderr}")
    return exe


def run_time(exe: Path, repeats: int, runs: int = 3) -> tuple[dict, dict]:
    """ns per step for each (implementation, phase): the median over ``runs`` runs of the harness
    of its median over ``repeats`` repeats, and the minimum over all repeats of all runs."""
    medians: dict[tuple[str, str], list[float]] = {}
    minima: dict[tuple[str, str], float] = {}
    for _ in range(runs):
        out = subprocess.run([str(exe), "time", str(repeats)], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            impl, phase, _, median, _, low = line.split()
            medians.setdefault((impl, phase), []).append(float(median))
            minima[(impl, phase)] = min(minima.get((impl, phase), float("inf")), float(low))
    return {k: statistics.median(v) for k, v in medians.items()}, minima


def run_callgrind(exe: Path, impl: str, phase: str) -> float:
    """Instructions per step of ``impl`` in ``phase`` (callgrind, collection inside the phase)."""
    valgrind = need("valgrind")
    with tempfile.TemporaryDirectory() as tmp:
        outf = Path(tmp) / "cg.out"
        res = subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={outf}",
                              f"--toggle-collect=phase_{impl}_{phase}", str(exe), "count", impl, phase],
                             capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"callgrind failed:\n{res.stderr}")
        steps = int(re.search(r"steps (\d+)", res.stdout).group(1))
        total = int(re.search(r"^summary:\s+(\d+)", outf.read_text(), re.M).group(1))
    return total / steps


def run_check(exe: Path) -> tuple[float, float]:
    out = subprocess.run([str(exe), "check"], capture_output=True, text=True, check=True).stdout.split()
    return float(out[1]), float(out[3])


@dataclass
class Result:
    """All measurements of one design with one compiler."""

    design: str
    compiler: str
    steps: tuple[int, int, int]
    ns: dict = field(default_factory=dict)
    ns_min: dict = field(default_factory=dict)
    ir: dict = field(default_factory=dict)
    du: tuple[float, float] = (0.0, 0.0)


@dataclass
class DesignTimes:
    design: str
    gen_s: float
    verify_s: float | None
    verify_ok: bool | None
    py_sps: float
    casadi_instructions: int


def bench_design(gen_dir: Path, compilers: list[str], repeats: int, min_steady: int,
                 with_verify: bool, workdir: Path) -> tuple[list[Result], DesignTimes]:
    design = design_of(gen_dir)
    trace = record_trace(design, gen_dir, min_steady)
    build = workdir / gen_dir.name
    build.mkdir(parents=True, exist_ok=True)
    ca = write_casadi(design, build)
    write_config(gen_dir, build, trace, ca)
    results = []
    for cc in compilers:
        exe = build_harness(gen_dir, build, build / cc, need(cc), ["-O2", "-ffp-contract=off"])
        r = Result(gen_dir.name, cc, (trace.early, trace.transient, len(trace.rows) - trace.transient))
        r.du = run_check(exe)
        r.ns, r.ns_min = run_time(exe, repeats)
        r.ir = {(i, ph): run_callgrind(exe, i, ph) for i in IMPLS for ph, n in zip(PHASES, r.steps) if n}
        results.append(r)
        print(f"  {gen_dir.name} [{cc}]: " + ", ".join(
            f"{ph} ir {r.ir[('gen', ph)] / r.ir[('casadi', ph)]:.3f}x time {r.ns[('gen', ph)] / r.ns[('casadi', ph)]:.3f}x"
            for ph, n in zip(PHASES, r.steps) if n), flush=True)
    v_s, v_ok = verify_seconds(gen_dir) if with_verify else (None, None)
    times = DesignTimes(gen_dir.name, generation_seconds(design), v_s, v_ok,
                        python_steps_per_second(gen_dir, trace), ca["instructions"])
    return results, times


def machine() -> list[str]:
    """Lines describing the machine and the tools."""
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "n/a"
    lines = [f"- CPU: {cpu}, {os.cpu_count()} logical cores, load average at start {load}",
             f"- OS: {platform.system()} {platform.release()} ({platform.machine()})",
             f"- Python {platform.python_version()}, CasADi {casadi.__version__}"]
    for tool in ("gcc", "clang", "valgrind"):
        if shutil.which(tool):
            lines.append(f"- {tool_version([tool, '--version'])}")
    return lines


def tables(results: list[Result], times: list[DesignTimes], repeats: int, header: list[str]) -> str:
    """The markdown of the measured section."""
    out = ["Machine and tools:", "", *header, "",
           f"Both implementations compiled with `-O2` (no other flags), each in its own translation unit, "
           f"linked into one harness; the recorded closed-loop inputs are replayed through both. "
           f"Time: median over {repeats} repeats of the whole phase (the two implementations alternating), "
           "median of 3 runs of the harness; the last column is the ratio of the fastest repeats of all runs. "
           "Instructions: callgrind, counting inside the phase only (the step and the libm calls it makes). "
           "Ratios are generated/CasADi. The early phase is part of the transient one; it is the path where "
           "nothing is constant (both Gammas vary, the observer gains are computed every sample).", "",
           "| design | compiler | phase | steps | instr/step gen | instr/step CasADi | ratio | ns/step gen | ns/step CasADi | ratio | ratio of minima |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        for i, ph in enumerate(PHASES):
            if not r.steps[i]:
                continue  # no such phase (gains that do not depend on time)
            ig, ic = r.ir[("gen", ph)], r.ir[("casadi", ph)]
            tg, tc = r.ns[("gen", ph)], r.ns[("casadi", ph)]
            label = f"{ph}: {PHASE_TEXT[ph]}" if r.steps[1] else "all samples (no gain varies in time)"
            out.append(f"| {r.design} | {r.compiler} | {label} | {r.steps[i]} | {ig:.1f} | {ic:.1f} | **{ig / ic:.3f}** | "
                       f"{tg:.1f} | {tc:.1f} | **{tg / tc:.3f}** | {r.ns_min[('gen', ph)] / r.ns_min[('casadi', ph)]:.3f} |")
    out += ["", "Agreement of the two on the replayed trace (a sanity check of the harness, not the verification):", "",
            "| design | compiler | max abs(u_gen - u_CasADi) | max abs(u) |", "|---|---|---:|---:|"]
    for r in results:
        out.append(f"| {r.design} | {r.compiler} | {r.du[0]:.3e} | {r.du[1]:.3e} |")
    out += ["", "| design | generation [s] | `pt-codegen verify` [s] | verify result | Python reference [steps/s] | CasADi SX instructions |",
            "|---|---:|---:|---|---:|---:|"]
    for t in times:
        v = f"{t.verify_s:.1f}" if t.verify_s is not None else "not run"
        ok = {True: "PASS", False: "FAIL", None: "-"}[t.verify_ok]
        out.append(f"| {t.design} | {t.gen_s:.2f} | {v} | {ok} | {t.py_sps:,.0f} | {t.casadi_instructions} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generated", type=Path, default=ROOT / "generated", help="folder of generated designs")
    ap.add_argument("--compilers", default="gcc,clang", help="comma-separated (default gcc,clang)")
    ap.add_argument("--repeats", type=int, default=301, help="timing repeats per phase (default 301)")
    ap.add_argument("--min-steady", type=int, default=2000, help="at least this many steady samples")
    ap.add_argument("--no-verify", action="store_true", help="do not time pt-codegen verify")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "benchmark.md", help="markdown file to update")
    ap.add_argument("--no-doc", action="store_true", help="print only")
    args = ap.parse_args(argv)
    try:
        compilers = [c for c in args.compilers.split(",") if c]
        for tool in [*compilers, "valgrind"]:
            need(tool)
        header = machine()
        print("\n".join(header), flush=True)
        results, times = [], []
        with tempfile.TemporaryDirectory(prefix="ptc-bench-") as tmp:
            for gen_dir in designs(args.generated):
                r, t = bench_design(gen_dir, compilers, args.repeats, args.min_steady, not args.no_verify, Path(tmp))
                results += r
                times.append(t)
    except ToolMissing as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2
    section = tables(results, times, args.repeats, header)
    print()
    print(section)
    if not args.no_doc:
        replace_block(args.doc, BEGIN, END, section, "Benchmark")
        print(f"updated {args.doc.relative_to(ROOT) if args.doc.is_relative_to(ROOT) else args.doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
