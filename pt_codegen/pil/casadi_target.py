"""CasADi's generated C of the same discrete step, built and run on the emulated target the
same way as the generated step (same flags, startup code, trace, timer and stack painting), for
the cost comparison of docs/embedded.md.  CasADi's code has no status logic and calls the C
library's functions (double ones, also with ``casadi_real = float``): it is measured, and its
command u compared with the reference's within a tolerance, not bit for bit."""
from __future__ import annotations

import os
import struct
from pathlib import Path

import casadi

from pt_codegen.backends.casadi import step_function
from pt_codegen.backends.c.build import load_manifest
from pt_codegen.lowering.discretize import build_step
from pt_codegen.backends.steppers import PyStepper
from pt_codegen.pil.boards import Board
from pt_codegen.pil.firmware import CALIBRATION, HARNESS_HELPERS, PAINT_BYTES, linker_script, runtime_sources
from pt_codegen.pil.target import OPT, _run, emulate_raw
from pt_codegen.pil.trace import Trace, design_of


def write_casadi(gen_dir: Path, work: Path, real: str) -> dict:
    prog = build_step(design_of(gen_dir))
    f = step_function(prog, "casadi_step")
    cg = casadi.CodeGenerator("casadi_step.c", {"with_header": True, "casadi_real": real})
    cg.add(f)
    cg.generate(str(work) + os.sep)
    return {"nw": int(f.sz_w()), "niw": int(f.sz_iw()), "narg": int(f.sz_arg()), "nres": int(f.sz_res()),
            "nx": len(prog.state), "no": len(prog.outputs), "outputs": [o.name for o in prog.outputs]}


def _arr(vals) -> str:
    return "{" + ", ".join(f"(casadi_real){float(v)!r}" for v in vals) + "}"


def harness_source(gen_dir: Path, ca: dict, n_inputs: int) -> str:
    py = PyStepper(gen_dir)
    m = load_manifest(gen_dir)
    x0 = [float(py.state()[f["name"]]) for f in m["structs"]["state"]["fields"]]
    p = [float(getattr(py.params, f["name"])) for f in m["structs"]["params"]["fields"]]
    n1, n2 = CALIBRATION
    return f"""/* PIL harness of CasADi's generated step, written by pt_codegen.pil.casadi_target. */
#include <stdint.h>
#include <string.h>
#include "pil_rt.h"
#include "casadi_step.h"

#define PAINT_WORDS {PAINT_BYTES // 4}u
static const casadi_real x0[{len(x0)}] = {_arr(x0)};
static const casadi_real par[{max(len(p), 1)}] = {_arr(p or [0.0])};

{HARNESS_HELPERS}
int main(void)
{{
    static casadi_real x[2][{ca['nx']}], outv[{ca['no']}], w[{max(ca['nw'], 1)}];
    static casadi_int iw[{max(ca['niw'], 1)}];
    static const casadi_real *arg[{max(ca['narg'], 3)}];
    static casadi_real *res[{max(ca['nres'], 2)}];
    casadi_real row[{n_inputs}];
    uint8_t rec[512];
    uint32_t n = 0u, k, cal[4], t0, t1, cur = 0u;
    const int fi = pil_open("pil_in.bin", 1);
    const int fo = pil_open("pil_out.bin", 5);
    if (fi < 0 || fo < 0 || pil_read(fi, &n, 4u) != 0) {{
        return 4;
    }}
    pil_timer_start();
    t0 = pil_timer_now(); t1 = pil_timer_now(); cal[0] = t0 - t1;
    t0 = pil_timer_now(); pil_spin({n1}u); t1 = pil_timer_now(); cal[1] = t0 - t1;
    t0 = pil_timer_now(); pil_spin({n2}u); t1 = pil_timer_now(); cal[2] = t0 - t1;
    cal[3] = pil_stack_size();
    if (pil_write(fo, cal, sizeof cal) != 0) {{
        return 6;
    }}
    memcpy(x[0], x0, sizeof x0);
    for (k = 0u; k < n; ++k) {{
        uint32_t w32, *sp, *lo;
        const int32_t status = 0;
        if (pil_read(fi, row, sizeof row) != 0) {{
            return 5;
        }}
        arg[0] = x[cur];
        arg[1] = par;
        arg[2] = row;
        res[0] = outv;
        res[1] = x[1u - cur];
        sp = pil_sp();
        lo = sp - PAINT_WORDS;
        for (w32 = 0u; w32 < PAINT_WORDS - 4u; ++w32) {{
            lo[w32] = PIL_PAINT;
        }}
        t0 = pil_timer_now();
        (void)casadi_step(arg, res, iw, w, 0);
        t1 = pil_timer_now();
        for (w32 = 0u; w32 < PAINT_WORDS - 4u && lo[w32] == PIL_PAINT; ++w32) {{
        }}
        w32 = (PAINT_WORDS - w32) * 4u;
        t1 = t0 - t1;
        cur = 1u - cur;
        memcpy(rec, &status, 4u);
        memcpy(rec + 4, &t1, 4u);
        memcpy(rec + 8, &w32, 4u);
        memcpy(rec + 12, outv, sizeof outv);
        if (pil_write(fo, rec, 12u + (uint32_t)sizeof outv) != 0) {{
            return 6;
        }}
    }}
    pil_close(fi);
    pil_close(fo);
    return 0;
}}
"""


def build_image(gen_dir: Path, board: Board, work: Path, cc: str, n_inputs: int) -> tuple[Path, dict]:
    m = load_manifest(gen_dir)
    real = "float" if m["precision"] == "float" else "double"
    work.mkdir(parents=True, exist_ok=True)
    ca = write_casadi(gen_dir, work, real)
    for name, text in runtime_sources().items():
        (work / name).write_text(text, encoding="utf-8")
    (work / "ca_harness.c").write_text(harness_source(gen_dir, ca, n_inputs), encoding="utf-8")
    (work / "link.ld").write_text(linker_script(board), encoding="utf-8")
    cpu = list(board.cflags)
    objs = []
    for src, extra in (("casadi_step.c", ["-fstack-usage"]), ("ca_harness.c", []), ("startup.c", [])):
        obj = work / (src[:-2] + ".o")
        _run([cc, *cpu, "-std=c99", *OPT, *extra, f"-I{work}", "-w", "-c", str(work / src), "-o", str(obj)],
             f"{m['name']}: compile {src}")
        objs.append(obj)
    elf = work / "ca.elf"
    _run([cc, *cpu, *OPT, "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", f"-T{work / 'link.ld'}",
          "-Wl,--gc-sections", *map(str, objs), "-lm", "-o", str(elf)], f"{m['name']}: link CasADi")
    return elf, ca


def run(gen_dir: Path, board: Board, work: Path, cc: str, trace: Trace, timeout: float) -> dict:
    """Ticks, stack and outputs per sample of CasADi's step on ``trace``."""
    m = load_manifest(gen_dir)
    real = "float" if m["precision"] == "float" else "double"
    elf, ca = build_image(gen_dir, board, work, cc, len(trace.names))
    fmt = "f" if real == "float" else "d"
    data = struct.pack("<I", len(trace.rows)) + b"".join(struct.pack(f"<{len(r)}{fmt}", *r) for r in trace.rows)
    blob = emulate_raw(elf, board, work, data, timeout)
    cal = struct.unpack_from("<4I", blob, 0)
    size = 12 + ca["no"] * struct.calcsize(fmt)
    ticks, stack, outs = [], [], []
    for off in range(16, len(blob) - size + 1, size):
        _, t, s = struct.unpack_from("<iII", blob, off)
        ticks.append(t)
        stack.append(s)
        outs.append(dict(zip(ca["outputs"], struct.unpack_from(f"<{ca['no']}{fmt}", blob, off + 12))))
    return {"calibration": cal, "ticks": ticks, "stack": stack, "outputs": outs, "elf": elf,
            "object": work / "casadi_step.o"}
