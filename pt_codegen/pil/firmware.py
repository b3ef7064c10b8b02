"""The PIL firmware of one design: a replay harness, the startup code and a linker script.

The harness reads the input trace from the host through semihosting (``pil_in.bin``: a
uint32 count, then per sample the inputs in the manifest's order, as the step's real type),
runs the step on each sample and writes per sample (``pil_out.bin``): int32 status, uint32
timer ticks of the call, uint32 bytes of stack the call used (measured by painting a region
below main's stack pointer before the call and scanning it after), then the outputs and the
state, field by field, as their bit patterns.  It first writes a calibration block: the ticks
of an empty timed region and of two loops of known length (2*N1 and 2*N2 instructions).
"""
from __future__ import annotations

from pathlib import Path

from pt_codegen.core.templates import render_template, templates_dir
from pt_codegen.toolchain.harness import c_api
from pt_codegen.pil.boards import Board

HERE = Path(__file__).resolve().parent
CALIBRATION = (1000, 11000)  # iterations of the two-instruction loop (subs; bne)
PAINT_BYTES = 8192  # stack region painted below main's sp before each step
#: The C templates of the harnesses (ours and CasADi's); both include ``pil_helpers.c.j2``, a
#: calibration loop of known length (2 instructions per turn) and the stack pointer, for painting.
TEMPLATES = templates_dir("pil")

STACK_BYTES = 0x8000


def record_layout(m: dict) -> list[tuple[str, str, str]]:
    """(kind, name, type) of every value in one output record after status/ticks/stack."""
    a = c_api(m)
    return [("out", n, t) for n, t in a["outputs"]] + [("st", n, t) for n, t in a["state"]]


def harness_source(m: dict) -> str:
    """C source of the PIL replay harness of manifest ``m`` (templates/harness.c.j2)."""
    return render_template(TEMPLATES, "harness.c.j2", **c_api(m), name=m["name"], record=record_layout(m),
                           paint_words=PAINT_BYTES // 4, spin=CALIBRATION)


def linker_script(board: Board) -> str:
    text = (HERE / "link.ld.in").read_text(encoding="utf-8")
    for key, val in {"FLASH_ORIGIN": board.flash[0], "FLASH_LENGTH": board.flash[1], "RAM_ORIGIN": board.ram[0],
                     "RAM_LENGTH": board.ram[1], "STACK": STACK_BYTES}.items():
        text = text.replace(f"@{key}@", f"0x{val:08X}")
    return text


def runtime_sources() -> dict[str, str]:
    """startup.c and pil_rt.h, as shipped with the package."""
    return {n: (HERE / n).read_text(encoding="utf-8") for n in ("startup.c", "pil_rt.h")}
