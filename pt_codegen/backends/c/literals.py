"""C number literals that round-trip: the shortest decimal that parses back to the exact value
(Python's ``repr`` in double; in single precision the shortest decimal that a C compiler rounds
directly to the float32 value, checked in exact rational arithmetic, with an ``f`` suffix)."""
from __future__ import annotations

import math
import struct
from decimal import Decimal
from fractions import Fraction

from pt_codegen.lowering.nodes import to_float32

_F32 = struct.Struct("<f")
_U32 = struct.Struct("<I")

__all__ = ["float_literal", "float32_literal", "rounds_to_float32", "to_float32"]


def _float32_neighbours(v: float) -> tuple[float, float]:
    bits = _U32.unpack(_F32.pack(v))[0]
    if v == 0.0:
        tiny = _F32.unpack(_U32.pack(1))[0]
        return -tiny, tiny
    below = _F32.unpack(_U32.pack(bits - 1))[0]
    above = _F32.unpack(_U32.pack(bits + 1))[0]
    return (below, above) if v > 0 else (above, below)


def rounds_to_float32(text: str, v: float) -> bool:
    """True when the decimal ``text``, rounded directly to float32 (round to nearest, ties to
    even), gives exactly ``v``: decided in exact rational arithmetic, not through a double."""
    x = Fraction(text)
    lo, hi = _float32_neighbours(v)
    m_lo = (Fraction(lo) + Fraction(v)) / 2
    m_hi = (Fraction(v) + Fraction(hi)) / 2
    if m_lo < x < m_hi:
        return True
    even = _U32.unpack(_F32.pack(v))[0] % 2 == 0
    return even and (x == m_lo or x == m_hi)


def float32_literal(value: float) -> str:
    """Shortest decimal (plus ``f``) that a C compiler rounds to ``to_float32(value)``."""
    v = to_float32(float(value))
    if not math.isfinite(v):
        raise ValueError(f"cannot print {value!r} as a float32 constant (overflows float32)")
    if v == 0.0:
        return ("-" if math.copysign(1.0, v) < 0 else "") + "0.0f"
    for digits in range(1, 18):
        text = f"{v:.{digits}g}"
        if rounds_to_float32(text, v):
            break
    if 1e-4 <= abs(v) < 1e16:  # positional like Python's repr, the same rational value
        text = format(Decimal(text), "f")
    if "e" not in text and "." not in text:
        text += ".0"
    return text + "f"


def float_literal(value: float, single: bool = False) -> str:
    """Shortest literal that parses back to exactly ``value`` (``f`` suffix in single precision:
    then it parses to the float32 rounding of ``value``)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot print non-finite constant {value!r}")
    if single:
        return float32_literal(value)
    text = repr(value)
    if "e" not in text and "." not in text and "inf" not in text:
        text += ".0"
    return text

