"""Code printers for C99 and Python that evaluate the same expression tree the same way.

The C printer prints numbers with round-trip literals (Python's shortest ``repr`` in double; in
single precision the shortest decimal that a C compiler rounds to exactly the float32 value, with
an ``f`` suffix); integer powers become explicit products (never ``pow``), and ``Piecewise``
becomes a one-line conditional.  The Python printer does not print the SymPy tree a second time:
it translates the C text (:mod:`.pyfromc`), so the Python reference performs the same operations
in the same order as the C compiler by construction, with C's IEEE semantics (x/0 gives inf,
exp overflows to inf) and, in single precision, a float32 rounding after every operation.
"""
from __future__ import annotations

import math
import struct
from decimal import Decimal
from fractions import Fraction

import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import precedence

from .elementary.names import GENERATED, c_name
from .pyfromc import c_to_python

_F32 = struct.Struct("<f")
_U32 = struct.Struct("<I")


def to_float32(value: float) -> float:
    """``value`` rounded to the nearest float32 (as C's ``(float)`` conversion), as a Python float."""
    try:
        return _F32.unpack(_F32.pack(value))[0]
    except OverflowError:  # older Pythons refuse to pack what rounds to inf
        return math.copysign(math.inf, value)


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


def python_value_literal(value: float, single: bool = False) -> str:
    """The Python literal of the number a C constant holds: the double itself, or the exact
    value of its float32 rounding (so the reference starts from the C's very number)."""
    v = to_float32(float(value)) if single else float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot print non-finite constant {value!r}")
    return float_literal(v)


class _SharedRules:
    """Number and power printing of the C printer (the Python printer translates its output)."""

    single = False
    int_symbols: frozenset[str] = frozenset()
    field_access: dict[str, str] = {}  # symbol name -> how to read it (e.g. "p->k1")

    def _number(self, value: float) -> str:
        return float_literal(value, self.single)

    def _print_Float(self, expr):  # noqa: N802 (SymPy naming)
        return self._number(float(expr))

    def _print_Integer(self, expr):  # noqa: N802
        return self._number(float(int(expr)))

    def _print_Rational(self, expr):  # noqa: N802
        return self._number(float(expr.p) / float(expr.q)) if expr.q != 1 else self._number(
            float(expr.p)
        )

    def _print_Half(self, expr):  # noqa: N802
        return self._number(0.5)

    def _print_One(self, expr):  # noqa: N802
        return self._number(1.0)

    def _print_NegativeOne(self, expr):  # noqa: N802
        return self._number(-1.0)

    def _print_Zero(self, expr):  # noqa: N802
        return self._number(0.0)

    def _print_Pow(self, expr):  # noqa: N802
        base, exp = expr.base, expr.exp
        prec = precedence(expr)
        if exp.is_Integer and 1 <= int(exp) <= 4:
            b = self.parenthesize(base, prec)
            return b if int(exp) == 1 else "(" + "*".join([b] * int(exp)) + ")"
        if exp.is_Integer and -4 <= int(exp) <= -1:
            b = self.parenthesize(base, prec)
            prod = "*".join([b] * (-int(exp)))
            return f"{self._number(1.0)}/{prod if -int(exp) == 1 else '(' + prod + ')'}"
        if exp == sp.S.Half:
            return f"{self._sqrt_name()}({self._print(base)})"
        return f"{self._pow_name()}({self._print(base)}, {self._print(exp)})"


class CPrinter(_SharedRules, C99CodePrinter):
    """C99 printer: ``double`` (or ``float`` with ``f`` functions) and one-line ternaries."""

    def __init__(self, single: bool = False) -> None:
        super().__init__({"strict": False})
        self.single = single

    def _fn(self, name: str) -> str:
        return name + ("f" if self.single else "")

    def _sqrt_name(self) -> str:
        return self._fn("sqrt")

    def _pow_name(self) -> str:
        return self._fn("pow")

    def _print_Symbol(self, expr):  # noqa: N802
        if expr.name in self.int_symbols:
            return f"(({'float' if self.single else 'double'}){expr.name})"
        return self.field_access.get(expr.name, expr.name)

    def _print_Function(self, expr):  # noqa: N802
        name = type(expr).__name__
        if name in GENERATED:  # no libm: the generated function (pt_codegen.elementary)
            return f"{c_name(name, self.single)}({', '.join(self._print(a) for a in expr.args)})"
        if name in _C_MATH:
            return f"{self._fn(name)}({', '.join(self._print(a) for a in expr.args)})"
        raise ValueError(f"no C translation of the function {name!r} in {expr}")

    def _print_Abs(self, expr):  # noqa: N802
        return f"{self._fn('fabs')}({self._print(expr.args[0])})"

    def _print_sign(self, expr):  # noqa: N802
        a = self._print(expr.args[0])
        one, zero = self._number(1.0), self._number(0.0)
        return f"(({a}) > {zero} ? {one} : (({a}) < {zero} ? -{one} : {zero}))"

    def _print_Min(self, expr):  # noqa: N802
        a, b = expr.args if len(expr.args) == 2 else (expr.args[0], sp.Min(*expr.args[1:]))
        return f"{self._fn('fmin')}({self._print(a)}, {self._print(b)})"

    def _print_Max(self, expr):  # noqa: N802
        a, b = expr.args if len(expr.args) == 2 else (expr.args[0], sp.Max(*expr.args[1:]))
        return f"{self._fn('fmax')}({self._print(a)}, {self._print(b)})"

    def _print_Piecewise(self, expr):  # noqa: N802
        *pairs, (last, cond_last) = expr.args
        if cond_last != sp.true:
            raise ValueError("Piecewise without a default branch")
        text = self._print(last)
        for value, cond in reversed(pairs):
            text = f"(({self._print(cond)}) ? ({self._print(value)}) : ({text}))"
        return text

    def _print_Relational(self, expr):  # noqa: N802
        return f"{self._print(expr.lhs)} {expr.rel_op} {self._print(expr.rhs)}"


#: The <math.h> functions the printers emit (``f``-suffixed in single precision).  SymPy's C99
#: printer prints these through its own ``_print_math_func`` (with no float suffix unless told
#: its type aliases); route them through ``_print_Function`` instead.  Any other function is
#: refused rather than printed in the wrong precision.
_C_MATH = ("tanh", "exp", "cos", "sin", "log", "atan")
for _name in _C_MATH + ("acos", "acosh", "asin", "asinh", "atan2", "atanh", "ceiling", "cosh", "erf", "erfc",
                        "exp2", "expm1", "floor", "fma", "gamma", "hypot", "log10", "log1p", "log2",
                        "loggamma", "sinh", "tan", "Cbrt", "Sqrt"):
    setattr(CPrinter, f"_print_{_name}", CPrinter._print_Function)


class PyPrinter:
    """Python printer: the C printer's text, translated by :func:`.pyfromc.c_to_python`."""

    def __init__(self, single: bool = False, c: CPrinter | None = None) -> None:
        """``c``: the C printer whose text is translated (its ``field_access`` and
        ``int_symbols`` apply); a fresh one by default."""
        self.single = single
        self.c = c if c is not None else CPrinter(single=single)
        if self.c.single != single:
            raise ValueError("the C printer and the Python printer disagree on the precision")

    @property
    def int_symbols(self) -> frozenset[str]:
        return self.c.int_symbols

    @int_symbols.setter
    def int_symbols(self, names: frozenset[str]) -> None:
        self.c.int_symbols = names

    def doprint(self, expr) -> str:
        return c_to_python(self.c.doprint(expr), self.single)
