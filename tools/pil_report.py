#!/usr/bin/env python3
"""Processor-in-the-loop of every committed design, and its cost on the emulated targets.

For each folder under ``generated/`` and each CPU (Cortex-M4F on mps2-an386, Cortex-M7 on
mps2-an500) it runs ``pt-codegen pil`` (2000 closed-loop samples, bit for bit) and builds
CasADi's generated C of the same discrete step the same way (flags, startup code, trace), then
reports per phase the instructions per step (QEMU ``-icount``: every instruction advances the
virtual clock by 2^6 ns and the 25 MHz APB timer is read around the call; the timer is
calibrated on a two-instruction loop of known length in the same image), the stack one step
used (painted before each call, scanned after), the worst-case stack from the call graph of the
image (``-fstack-usage`` frames checked against the disassembly, as tools/cross_report.py
does) and the code and data sizes of the object.  It rewrites the part of ``docs/embedded.md``
between ``<!-- pil:begin -->`` and ``<!-- pil:end -->``.  Exit 1 when a design fails its PIL, 2
when a tool is missing.
"""
from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


from tools import cross_report

from pt_codegen.toolchain.build import load_manifest
from pt_codegen.reports.docblock import replace_block
from pt_codegen.pil import casadi_target
from pt_codegen.pil.boards import BOARDS
from pt_codegen.pil.check import run_pil
from pt_codegen.pil.target import ICOUNT_SHIFT, OPT, PilError, tools
from pt_codegen.pil.trace import PHASES, phase_of, record

ROOT = Path(__file__).resolve().parent.parent

BEGIN, END = "<!-- pil:begin -->", "<!-- pil:end -->"
STEPS = 2000


def size_of(obj: Path) -> tuple[int, int, int]:
    return cross_report.berkeley_size("arm-none-eabi-size", obj)


def static_stack(elf: Path, root: str) -> tuple[int, str]:
    funcs = cross_report.call_graph("arm-none-eabi-objdump", elf)
    depth, path, indirect = cross_report.worst_stack(funcs, root)
    return depth, " > ".join(path) + (" (indirect call: incomplete)" if indirect else "")


def phase_medians(ticks: list[int], cal, bounds) -> dict[str, float]:
    per = (cal[2] - cal[1]) / (2 * 10000)
    out = {}
    for ph in PHASES:
        xs = [(t - cal[0]) / per for k, t in enumerate(ticks) if phase_of(k, bounds) == ph]
        out[ph] = statistics.median(xs) if xs else math.nan
    return out


def one(gen_dir: Path, cpu: str, trace, work: Path, cc: str) -> list[dict]:
    m = load_manifest(gen_dir)
    ours = run_pil(gen_dir, cpu, STEPS, 600.0, work=work / "ours", trace=trace)
    st, _ = static_stack(work / "ours" / "pil.elf", m["functions"]["step"])
    rows = [{"design": m["name"], "cpu": cpu, "impl": "pt-codegen", "insn": {k: v["median"] for k, v in ours.instructions.items()},
             "paint": ours.stack_max, "static": st, "size": size_of(work / "ours" / "step.o"),
             "check": ("bit for bit" if ours.mismatched_samples == 0 else f"within {max(ours.max_rel_diff.values()):.1g} of range")
             if ours.ok else f"FAIL at sample {ours.first.sample} ({ours.first.field})", "ok": ours.ok, "libm": ours.libm}]
    ca = casadi_target.run(gen_dir, BOARDS[cpu], work / "casadi", cc, trace, 600.0)
    cst, _ = static_stack(ca["elf"], "casadi_step")
    u_ref = [r["out.u"] for r in trace.records]
    span = (max(u_ref) - min(u_ref)) or 1.0
    du = max(abs(o["u"] - r) for o, r in zip(ca["outputs"], u_ref)) / span
    rows.append({"design": m["name"], "cpu": cpu, "impl": "CasADi", "insn": phase_medians(ca["ticks"], ca["calibration"], trace.bounds),
                 "paint": max(ca["stack"]), "static": cst, "size": size_of(ca["object"]),
                 "check": f"max \\|du\\| {du:.1g} of range", "ok": True, "libm": []})
    return rows


def table(rows: list[dict], versions: list[str]) -> str:
    out = ["Tools:", "", *[f"- {v}" for v in versions], "",
           f"Flags: `{' '.join(BOARDS['cortex-m4f'].cflags)}` (M4F) and `{' '.join(BOARDS['cortex-m7'].cflags)}` (M7), "
           f"`{' '.join(OPT)}` for both implementations, newlib (`--specs=nano.specs`), startup code and linker script of "
           f"pt_codegen/pil. QEMU `-icount shift={ICOUNT_SHIFT}`; {STEPS} closed-loop samples per run.", "",
           "Median instructions per step in each phase (early: t < min(T1, T2); transient: min(T1, T2) <= t < max(T1, T2); steady: "
           "after), the stack one step used (painted), the worst-case stack of the step from the image's call graph, "
           "and the object's sizes (.text includes constants; .data + .bss):", "",
           "| design | CPU | code | early | transient | steady | stack painted [B] | stack worst case [B] | .text [B] | .data+.bss [B] | check |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        i = {ph: r["insn"].get(ph, math.nan) for ph in PHASES}
        fmt = lambda v: "-" if math.isnan(v) else f"{v:,.0f}"  # noqa: E731
        out.append(f"| {r['design']} | {r['cpu']} | {r['impl']} | {fmt(i['early'])} | {fmt(i['transient'])} | {fmt(i['steady'])} | "
                   f"{r['paint']} | {r['static']} | {r['size'][0]} | {r['size'][1] + r['size'][2]} | {r['check']} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--generated", type=Path, default=ROOT / "generated")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "embedded.md")
    ap.add_argument("--no-doc", action="store_true")
    ap.add_argument("--designs", nargs="*", help="only these folder names")
    args = ap.parse_args(argv)
    try:
        cc = tools()["arm-none-eabi-gcc"]
    except PilError as exc:
        print(f"pil: error: {exc}", file=sys.stderr)
        return 2
    versions = [cross_report.version(cc), subprocess.run(["qemu-system-arm", "--version"], capture_output=True, text=True).stdout.splitlines()[0]]
    designs = sorted(p for p in args.generated.iterdir() if (p / "manifest.json").is_file() and (not args.designs or p.name in args.designs))
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="ptc-pilrep-") as tmp:
        for d in designs:
            trace = record(d, STEPS)
            for cpu in BOARDS:
                new = one(d, cpu, trace, Path(tmp) / d.name / cpu, cc)
                rows += new
                print(f"  {d.name} {cpu}: {new[0]['check']}; steady {new[0]['insn'].get('steady', math.nan):.0f} instructions "
                      f"(CasADi {new[1]['insn'].get('steady', math.nan):.0f})", flush=True)
    section = table(rows, versions)
    print()
    print(section)
    if not args.no_doc:
        replace_block(args.doc, BEGIN, END, section, "Embedded builds")
        print(f"updated {args.doc}")
    failed = [f"{r['design']} ({r['cpu']})" for r in rows if not r["ok"]]
    if failed:
        print(f"pil: FAILED: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
