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

from pt_codegen.pil.boards import Board

HERE = Path(__file__).resolve().parent
CALIBRATION = (1000, 11000)  # iterations of the two-instruction loop (subs; bne)
PAINT_BYTES = 8192  # stack region painted below main's sp before each step
#: C helpers of every timed harness (ours and CasADi's): a calibration loop of known length
#: (2 instructions per turn) and the stack pointer, for painting.
HARNESS_HELPERS = r'''static void __attribute__((noinline)) pil_spin(uint32_t n)
{
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
}

static inline __attribute__((always_inline)) uint32_t *pil_sp(void)
{
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}
'''

STACK_BYTES = 0x8000


def _api(m: dict) -> dict:
    s = m["structs"]
    real = "float" if m["precision"] == "float" else "double"
    return {"hdr": m["files"]["header"], "st": s["state"]["type"], "pa": s["params"]["type"],
            "in": s["input"]["type"], "out": s["output"]["type"], "def": s["params"]["default"],
            "init": m["functions"]["init"], "step": m["functions"]["step"], "real": real,
            "inputs": [f["name"] for f in s["input"]["fields"]],
            "outputs": [(f["name"], f["type"]) for f in s["output"]["fields"]],
            "state": [(f["name"], f["type"]) for f in s["state"]["fields"]]}


def record_layout(m: dict) -> list[tuple[str, str, str]]:
    """(kind, name, type) of every value in one output record after status/ticks/stack."""
    a = _api(m)
    return [("out", n, t) for n, t in a["outputs"]] + [("st", n, t) for n, t in a["state"]]


def harness_source(m: dict) -> str:
    a = _api(m)
    set_in = "\n".join(f"        in.{n} = rec[{i}];" for i, n in enumerate(a["inputs"]))
    puts = []
    for kind, n, _ in record_layout(m):
        puts.append(f"        memcpy(res + off, &{kind}.{n}, sizeof {kind}.{n});\n        off += (uint32_t)sizeof {kind}.{n};")
    n1, n2 = CALIBRATION
    return f"""/* PIL replay harness of {m['name']}, written by pt_codegen.pil.firmware. */
#include <stdint.h>
#include <string.h>
#include "pil_rt.h"
#include "{a['hdr']}"

#define PAINT_WORDS {PAINT_BYTES // 4}u

{HARNESS_HELPERS}
int main(void)
{{
    {a['st']} st;
    {a['pa']} p = {a['def']};
    {a['in']} in;
    {a['out']} out;
    {a['real']} rec[{len(a['inputs'])}];
    uint8_t res[512];
    uint32_t n = 0u, k, cal[4], t0, t1;
    const int fi = pil_open("pil_in.bin", 1);
    const int fo = pil_open("pil_out.bin", 5);
    if (fi < 0 || fo < 0) {{
        return 4;
    }}
    if (pil_read(fi, &n, 4u) != 0) {{
        return 5;
    }}
    pil_timer_start();
    t0 = pil_timer_now();
    t1 = pil_timer_now();
    cal[0] = t0 - t1;
    t0 = pil_timer_now();
    pil_spin({n1}u);
    t1 = pil_timer_now();
    cal[1] = t0 - t1;
    t0 = pil_timer_now();
    pil_spin({n2}u);
    t1 = pil_timer_now();
    cal[2] = t0 - t1;
    cal[3] = pil_stack_size();
    if (pil_write(fo, cal, sizeof cal) != 0) {{
        return 6;
    }}
    {a['init']}(&st, &p);
    for (k = 0u; k < n; ++k) {{
        uint32_t off = 12u, w, *sp, *lo;
        int32_t status;
        if (pil_read(fi, rec, sizeof rec) != 0) {{
            return 5;
        }}
{set_in}
        sp = pil_sp();
        lo = sp - PAINT_WORDS;
        for (w = 0u; w < PAINT_WORDS - 4u; ++w) {{
            lo[w] = PIL_PAINT;
        }}
        t0 = pil_timer_now();
        status = (int32_t){a['step']}(&st, &p, &in, &out);
        t1 = pil_timer_now();
        for (w = 0u; w < PAINT_WORDS - 4u && lo[w] == PIL_PAINT; ++w) {{
        }}
        w = (PAINT_WORDS - w) * 4u;
        t1 = t0 - t1;
        memcpy(res, &status, 4u);
        memcpy(res + 4, &t1, 4u);
        memcpy(res + 8, &w, 4u);
{chr(10).join(puts)}
        if (pil_write(fo, res, off) != 0) {{
            return 6;
        }}
    }}
    pil_close(fi);
    pil_close(fo);
    return 0;
}}
"""


def linker_script(board: Board) -> str:
    text = (HERE / "link.ld.in").read_text(encoding="utf-8")
    for key, val in {"FLASH_ORIGIN": board.flash[0], "FLASH_LENGTH": board.flash[1], "RAM_ORIGIN": board.ram[0],
                     "RAM_LENGTH": board.ram[1], "STACK": STACK_BYTES}.items():
        text = text.replace(f"@{key}@", f"0x{val:08X}")
    return text


def runtime_sources() -> dict[str, str]:
    """startup.c and pil_rt.h, as shipped with the package."""
    return {n: (HERE / n).read_text(encoding="utf-8") for n in ("startup.c", "pil_rt.h")}
