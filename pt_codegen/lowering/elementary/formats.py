"""The two IEEE binary formats the generated code computes in."""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass

_F32 = struct.Struct("<f")


@dataclass(frozen=True)
class Format:
    """An IEEE-754 binary format: ``p`` significand bits, normal exponents ``emin..emax``."""

    name: str  # "single" or "double"
    ctype: str  # "float" or "double"
    p: int
    emin: int
    emax: int

    def round(self, x: float) -> float:
        """``x`` (a double) rounded to this format, as a Python float."""
        if self.p == 53:
            return float(x)
        try:
            return _F32.unpack(_F32.pack(x))[0]
        except OverflowError:
            return math.copysign(math.inf, x)

    @property
    def magic(self) -> float:
        """1.5*2^(p-1): ``(t + magic) - magic`` is t rounded to an integer (ties to even) for |t| < 2^(p-2)."""
        return 1.5 * 2.0 ** (self.p - 1)

    @property
    def max(self) -> float:
        return (2.0 - 2.0 ** (1 - self.p)) * 2.0 ** self.emax

    @property
    def denorm_min(self) -> float:
        return 2.0 ** (self.emin - self.p + 1)

    def ulp(self, v: float) -> float:
        """The unit in the last place of a value of magnitude |v| in this format."""
        v = abs(v)
        if v < 2.0 ** self.emin:
            return self.denorm_min
        return 2.0 ** (math.frexp(v)[1] - self.p)


SINGLE = Format("single", "float", 24, -126, 127)
DOUBLE = Format("double", "double", 53, -1022, 1023)
FORMATS = {"single": SINGLE, "double": DOUBLE}
