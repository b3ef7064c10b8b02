"""Cross-compile a design's PIL image and run it under qemu-system-arm with semihosting."""
from __future__ import annotations

import shutil
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from pt_codegen.toolchain.build import load_manifest, strict_flags
from pt_codegen.core.spec import shown
from pt_codegen.pil.boards import Board
from pt_codegen.pil.firmware import CALIBRATION, harness_source, linker_script, record_layout, runtime_sources
from pt_codegen.pil.trace import field_size

NEWLIB_INCLUDE = Path("/usr/lib/arm-none-eabi/include")
TOOLS = {
    "arm-none-eabi-gcc": "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi",
    "qemu-system-arm": "apt-get install qemu-system-arm",
}
#: Instructions take 2^ICOUNT_SHIFT ns of virtual time each (QEMU -icount): the 25 MHz APB
#: timer then ticks 1.6 times per instruction, so a timed region is resolved to under one
#: instruction.  QEMU does not model cycles: what is counted is instructions.
ICOUNT_SHIFT = 6
OPT = ["-O2", "-ffp-contract=off", "-ffunction-sections", "-fdata-sections"]


class PilError(RuntimeError):
    """Bad input or a missing tool: one line, exit 2."""


def tools() -> dict[str, str]:
    found = {}
    for t, how in TOOLS.items():
        path = shutil.which(t)
        if path is None:
            raise PilError(f"{t} not found: {how} (Debian; .ci/run and tools/ensure_tools.sh install it)")
        found[t] = path
    if not (NEWLIB_INCLUDE / "math.h").is_file():
        raise PilError(f"newlib headers not found in {NEWLIB_INCLUDE}: apt-get install libnewlib-arm-none-eabi")
    return found


def _run(cmd: list[str], where: str, cwd: Path | None = None) -> None:
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if res.returncode != 0 or res.stderr.strip():
        raise RuntimeError(f"{shown(where)}: {shown(' '.join(cmd), None)}\n{res.stderr.strip()}")


def build_image(gen_dir: Path, board: Board, work: Path, cc: str) -> Path:
    """The ELF image of the design's step with the replay harness, for ``board``."""
    m = load_manifest(gen_dir)
    work.mkdir(parents=True, exist_ok=True)
    for name, text in runtime_sources().items():
        (work / name).write_text(text, encoding="utf-8")
    (work / "harness.c").write_text(harness_source(m), encoding="utf-8")
    (work / "link.ld").write_text(linker_script(board), encoding="utf-8")
    cpu = list(board.cflags)
    step_obj = work / "step.o"
    _run([cc, *cpu, *strict_flags(m), *OPT, "-fstack-usage", "-c", str(gen_dir / m["files"]["source"]), "-o", str(step_obj)],
         f"{m['name']}: compile step")
    objs = [step_obj]
    for src in ("harness.c", "startup.c"):
        obj = work / (src[:-2] + ".o")
        _run([cc, *cpu, "-std=c99", "-Wall", "-Wextra", "-Werror", *OPT, f"-I{gen_dir}", f"-I{work}", "-c", str(work / src),
              "-o", str(obj)], f"{m['name']}: compile {src}")
        objs.append(obj)
    elf = work / "pil.elf"
    _run([cc, *cpu, *OPT, "-nostartfiles", "--specs=nano.specs", "--specs=nosys.specs", f"-T{work / 'link.ld'}",
          "-Wl,--gc-sections", *map(str, objs), "-lm", "-o", str(elf)], f"{m['name']}: link")
    return elf


@dataclass
class TargetRun:
    statuses: list[int]
    ticks: list[int]
    stack: list[int]
    values: list[dict[str, int]]  # per sample: "out.u" -> bit pattern
    calibration: dict[str, float] = field(default_factory=dict)


def emulate(elf: Path, board: Board, work: Path, inputs: bytes, m: dict, timeout: float,
            samples: int | None = None) -> TargetRun:
    """Run ``elf`` under QEMU on ``inputs``; raise :class:`PilError` on a timeout or an output
    that is not ``samples`` whole records."""
    return parse_output(emulate_raw(elf, board, work, inputs, timeout), m, board, samples)


def emulate_raw(elf: Path, board: Board, work: Path, inputs: bytes, timeout: float) -> bytes:
    """``pil_out.bin`` of ``elf`` run under QEMU on ``inputs`` (``pil_in.bin``)."""
    (work / "pil_in.bin").write_bytes(inputs)
    out = work / "pil_out.bin"
    if out.exists():
        out.unlink()
    cmd = [shutil.which("qemu-system-arm") or "qemu-system-arm", "-M", board.machine, "-display", "none",
           "-serial", "null", "-monitor", "none", "-semihosting-config", "enable=on,target=native",
           "-icount", f"shift={ICOUNT_SHIFT},align=off,sleep=off", "-kernel", str(elf)]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, cwd=work, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise PilError(f"{' '.join(cmd[:3])}: the emulator did not finish within {timeout:g} s (timeout)") from None
    if res.returncode != 0 or not out.is_file():
        raise RuntimeError(f"the target exited with {res.returncode}: {res.stderr.strip()[:400]}")
    return out.read_bytes()


#: Bytes of pil_out.bin before the records: the calibration (four uint32).
HEADER_BYTES = 16


def parse_output(blob: bytes, m: dict, board: Board, samples: int | None = None) -> TargetRun:
    """The records of ``pil_out.bin``; :class:`PilError` naming the file when its length is not
    the header plus whole records (``samples`` of them, when given)."""
    layout = record_layout(m)
    size = 12 + sum(field_size(t) for _, _, t in layout)
    n, rest = divmod(len(blob) - HEADER_BYTES, size)
    if len(blob) < HEADER_BYTES or rest or (samples is not None and n != samples):
        want = f"{HEADER_BYTES + samples * size}" if samples is not None else f"{HEADER_BYTES} + k*{size}"
        raise PilError(f"pil_out.bin: the target wrote {len(blob)} bytes, expected {want} "
                       f"({HEADER_BYTES}-byte calibration header and {size}-byte records): a truncated or foreign output")
    cal = struct.unpack_from("<4I", blob, 0)
    per_insn = (cal[2] - cal[1]) / (2 * (CALIBRATION[1] - CALIBRATION[0]))  # ticks per instruction
    if not per_insn > 0:
        raise PilError(f"pil_out.bin: calibration loops of {cal[1]} and {cal[2]} ticks: not a PIL harness's output")
    run = TargetRun([], [], [], [], {"empty_ticks": cal[0], "loop1_ticks": cal[1], "loop2_ticks": cal[2],
                                      "ticks_per_instruction": per_insn, "stack_size": cal[3],
                                      "expected_ticks_per_instruction": 2 ** ICOUNT_SHIFT * board.clock_hz / 1e9})
    off = HEADER_BYTES
    while off + size <= len(blob):
        status, ticks, stack = struct.unpack_from("<iII", blob, off)
        pos, vals = off + 12, {}
        for kind, name, ctype in layout:
            n = field_size(ctype)
            vals[f"{kind}.{name}"] = int.from_bytes(blob[pos:pos + n], "little")
            pos += n
        run.statuses.append(status)
        run.ticks.append(ticks)
        run.stack.append(stack)
        run.values.append(vals)
        off += size
    return run
