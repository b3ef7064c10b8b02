"""The emulated targets: QEMU machine, compiler flags, memory map (no vendor SDK)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Board:
    cpu: str  # the --cpu name
    machine: str  # qemu-system-arm -M
    cflags: tuple[str, ...]
    flash: tuple[int, int]  # origin, length (code and constants)
    ram: tuple[int, int]  # origin, length (data, bss, stack)
    double_fpu: bool  # double in hardware (else libgcc's soft-float)
    clock_hz: int = 25_000_000  # the MPS2 FPGA images' system clock (APB timers, SysTick)


#: MPS2 FPGA images as QEMU models them: 4 MB of SSRAM1 at 0 (code), 4 MB of SSRAM2/3 at
#: 0x20000000 (data), CMSDK APB timer 0 at 0x40000000, clocked at 25 MHz.
BOARDS = {
    "cortex-m4f": Board("cortex-m4f", "mps2-an386",
                        ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"),
                        (0x00000000, 0x00400000), (0x20000000, 0x00400000), False),
    "cortex-m7": Board("cortex-m7", "mps2-an500",
                       ("-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16"),
                       (0x00000000, 0x00400000), (0x20000000, 0x00400000), True),
}
