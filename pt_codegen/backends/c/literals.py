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

__all__ = ["exact_literal", "float_literal", "float32_literal", "rounds_to_float32", "to_float32"]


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



def exact_literal(value: float, single: bool = False) -> str:
    """A literal whose value is ``value`` exactly in any evaluation format: the shortest decimal
    when that decimal is the value itself (``0.5``, ``12582912.0``), else a C99 hexadecimal
    literal (``0x1.62e4p-1f``).  Where FLT_EVAL_METHOD != 0 a decimal constant is evaluated in
    the wider format (C99 6.4.4.2), so ``0.69311523f`` would not be the float ln2_hi that
    Cody-Waite's exact products need; a hexadecimal one is exact in every format."""
    v = to_float32(float(value)) if single else float(value)
    text = float_literal(v, single)
    if Fraction(text.rstrip("f")) == Fraction(v):
        return text
    sign, hexa = ("-", v.hex()[1:]) if v < 0 else ("", v.hex())
    mant, exp = hexa.split("p")
    mant = mant.rstrip("0").rstrip(".")
    return f"{sign}{mant}p{int(exp)}" + ("f" if single else "")
