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

from pt_codegen.core.templates import render_template
from pt_codegen.backends.casadi import bare_state, step_function
from pt_codegen.toolchain.build import load_manifest
from pt_codegen.lowering.discretize import build_step
from pt_codegen.toolchain.steppers import PyStepper
from pt_codegen.pil.boards import Board
from pt_codegen.pil.firmware import CALIBRATION, PAINT_BYTES, TEMPLATES, linker_script, runtime_sources
from pt_codegen.pil.target import OPT, _run, emulate_raw
from pt_codegen.pil.trace import Trace, design_of


def write_casadi(gen_dir: Path, work: Path, real: str) -> dict:
    prog = build_step(design_of(gen_dir))
    f = step_function(prog, "casadi_step")
    cg = casadi.CodeGenerator("casadi_step.c", {"with_header": True, "casadi_real": real})
    cg.add(f)
    cg.generate(str(work) + os.sep)
    return {"nw": int(f.sz_w()), "niw": int(f.sz_iw()), "narg": int(f.sz_arg()), "nres": int(f.sz_res()),
            "nx": len(bare_state(prog)), "no": len(prog.outputs), "outputs": [o.name for o in prog.outputs],
            "state": [s.name for s in bare_state(prog)]}


def _arr(vals) -> str:
    return "{" + ", ".join(f"(casadi_real){float(v)!r}" for v in vals) + "}"


def harness_source(gen_dir: Path, ca: dict, n_inputs: int) -> str:
    """C source of the PIL harness of CasADi's step for the design in ``gen_dir``: its initial
    state and parameters are the reference's (see :func:`harness_text`)."""
    py = PyStepper(gen_dir)
    m = load_manifest(gen_dir)
    x0 = [float(py.state()[name]) for name in ca["state"]]
    p = [float(getattr(py.params, f["name"])) for f in m["structs"]["params"]["fields"]]
    return harness_text(x0, p, ca, n_inputs)


def harness_text(x0: list[float], p: list[float], ca: dict, n_inputs: int) -> str:
    """C source of the PIL harness of CasADi's step (templates/casadi_harness.c.j2): initial
    state ``x0``, parameters ``p``, ``ca`` the sizes of :func:`write_casadi`, ``n_inputs`` reals
    per input record."""
    return render_template(
        TEMPLATES, "casadi_harness.c.j2", paint_words=PAINT_BYTES // 4, spin=CALIBRATION, n_inputs=n_inputs,
        n_x0=len(x0), x0=_arr(x0), n_par=max(len(p), 1), par=_arr(p or [0.0]), nx=ca["nx"], no=ca["no"],
        nw=max(ca["nw"], 1), niw=max(ca["niw"], 1), narg=max(ca["narg"], 3), nres=max(ca["nres"], 2),
    )


def build_image(gen_dir: Path, board: Board, work: Path, cc: str, n_inputs: int) -> tuple[Path, dict]:
    m = load_manifest(gen_dir)
    real = m["precision"]  # the manifest holds the C type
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
    real = m["precision"]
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
