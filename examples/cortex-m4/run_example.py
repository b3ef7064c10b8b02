#!/usr/bin/env python3
"""Build and run the interrupt-driven example (main.c) in QEMU and check it against the reference.

1. closes the loop of the Python reference of generated/pteso_ptsmc_sim_a_f32 with the plant for
   1 s (10,000 samples) and writes the inputs it saw as the ADC buffer (adc_trace.c/.h);
2. compiles main.c, the generated step, and the startup code and linker script of
   pt_codegen/pil for the Cortex-M4F (the flags of README.md);
3. runs it under ``qemu-system-arm -M mps2-an386`` (-icount shift=3: 8 ns per instruction, a
   125 MIPS core) with a timeout, and compares every command u with the reference's, bit for bit.
Exit 0 when all 10,000 match and no interrupt was late, 1 otherwise, 2 when a tool is missing.
"""
from __future__ import annotations

import argparse
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(ROOT))

from pt_codegen.pil.boards import BOARDS  # noqa: E402
from pt_codegen.pil.firmware import linker_script, runtime_sources  # noqa: E402
from pt_codegen.pil.target import OPT, PilError, tools  # noqa: E402
from pt_codegen.pil.trace import record  # noqa: E402

DESIGN = ROOT / "generated" / "pteso_ptsmc_sim_a_f32"
SAMPLES = 10_000
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow", "-Wdouble-promotion",
          "-Wfloat-conversion"]


def write_adc(trace, work: Path) -> None:
    order = ["y", "v", "xd", "xd_dot", "xd_ddot"]
    idx = [trace.names.index(n) for n in order]
    f32 = struct.Struct("<f")
    rows = ",\n".join("    {" + ", ".join(f"{f32.unpack(f32.pack(r[i]))[0]!r}f" for i in idx) + "}" for r in trace.rows)
    (work / "adc_trace.h").write_text(f"#define ADC_SAMPLES {len(trace.rows)}u\n#define ADC_CHANNELS 5\n"
                                      "extern const float adc_buffer[ADC_SAMPLES][ADC_CHANNELS];\n")
    (work / "adc_trace.c").write_text('#include "adc_trace.h"\n/* y, v, xd, xd_dot, xd_ddot */\n'
                                      f"const float adc_buffer[ADC_SAMPLES][ADC_CHANNELS] = {{\n{rows}\n}};\n")


def build(work: Path, cc: str) -> Path:
    board = BOARDS["cortex-m4f"]
    for name, text in runtime_sources().items():
        (work / name).write_text(text)
    (work / "link.ld").write_text(linker_script(board))
    objs = []
    for src, flags in ((DESIGN / "pteso_ptsmc_sim_a_f32.c", STRICT), (HERE / "main.c", STRICT),
                       (work / "adc_trace.c", ["-std=c99"]), (work / "startup.c", ["-std=c99", "-Wall", "-Wextra", "-Werror"])):
        obj = work / (src.stem + ".o")
        res = subprocess.run([cc, *board.cflags, *flags, *OPT, f"-I{DESIGN}", f"-I{work}", "-c", str(src), "-o", str(obj)],
                             capture_output=True, text=True)
        if res.returncode != 0 or res.stderr.strip():
            raise RuntimeError(f"compile {src.name}:\n{res.stderr}")
        objs.append(str(obj))
    elf = work / "example.elf"
    res = subprocess.run([cc, *board.cflags, *OPT, "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs",
                          f"-T{work / 'link.ld'}", "-Wl,--gc-sections", *objs, "-lm", "-o", str(elf)], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"link:\n{res.stderr}")
    return elf


def run(elf: Path, work: Path, timeout: float) -> bytes:
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-display", "none", "-serial", "null", "-monitor", "none",
           "-semihosting-config", "enable=on,target=native", "-icount", "shift=3,align=off,sleep=off", "-kernel", str(elf)]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, cwd=work, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise PilError(f"qemu-system-arm did not finish within {timeout:g} s (timeout)") from None
    if res.returncode != 0:
        raise RuntimeError(f"the example exited with {res.returncode}: {res.stderr[:300]}")
    return (work / "example_out.bin").read_bytes()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--keep", type=Path, help="build here and keep the files")
    args = ap.parse_args(argv)
    try:
        cc = tools()["arm-none-eabi-gcc"]
        trace = record(DESIGN, SAMPLES)
        with tempfile.TemporaryDirectory(prefix="ptc-example-") as tmp:
            work = args.keep or Path(tmp)
            work.mkdir(parents=True, exist_ok=True)
            write_adc(trace, work)
            blob = run(build(work, cc), work, args.timeout)
    except PilError as exc:
        print(f"example: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"example: FAILED: {exc}", file=sys.stderr)
        return 1
    done, bad, late, ticks, hz = struct.unpack_from("<5I", blob, 0)
    u = struct.unpack_from(f"<{SAMPLES}I", blob, 20)
    want = [struct.unpack("<I", struct.pack("<f", r["out.u"]))[0] for r in trace.records]
    wrong = [k for k in range(SAMPLES) if u[k] != want[k]]
    print(f"example: SysTick clock {hz / 1e6:g} MHz (measured against the 25 MHz APB timer)")
    print(f"example: {done} interrupts in {ticks / BOARDS['cortex-m4f'].clock_hz:.6f} s of emulated time, "
          f"{bad} bad status, {late} late; u equal to the reference bit for bit in {SAMPLES - len(wrong)} of {SAMPLES} samples"
          + (f" (first difference at sample {wrong[0]})" if wrong else ""))
    seconds = ticks / BOARDS["cortex-m4f"].clock_hz
    ok = done == SAMPLES and not wrong and late == 0 and abs(seconds - SAMPLES / 10_000) < 1e-3 and bad == sum(1 for s in trace.statuses if s != 0)
    print("example: PASS" if ok else "example: FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
