"""A tiny statement list of single IEEE operations, the form the elementary functions take.

Every statement is one of ``+ - * /``, a negation, an absolute value (the sign bit cleared:
exact, C's ``fabs``), a comparison or a select (``c ? a : b``)
over named values and constants; nothing else.  Such a list gives the same bits on every
IEEE-754 machine that evaluates each operation in the declared format (C's
``FLT_EVAL_METHOD == 0``, no contraction into fused multiply-adds): that is what makes the
generated float32 step independent of the C library.

An operation marked ``rounds`` is one whose result must be rounded to the format for the
function to be right at all (``t + 1.5*2^(p-1)``, the step that rounds t to an integer): the
printers print it as its own assignment, which C99 rounds to the declared type under any
``FLT_EVAL_METHOD`` (C99 6.3.1.8p2, footnote 52; gcc's ``-fexcess-precision=standard``, implied by
``-std=c99``).  Every other operation may be kept wider without harm (only more accurate):
``evaluate(..., excess=True)`` computes so, rounding at the marked operations only.  One list is printed as C, as Python
(the reference) and evaluated by :mod:`.evaluate` (numpy, for the accuracy sweeps).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

#: Operations: arithmetic (two operands), ``neg`` (one), comparisons (two; the result is a
#: truth value) and ``select`` (truth value, value if true, value if false).
ARITH = {"add": "+", "sub": "-", "mul": "*", "div": "/"}
COMPARE = {"lt": "<", "le": "<=", "gt": ">", "ge": ">=", "eq": "=="}
KINDS = frozenset(ARITH) | frozenset(COMPARE) | {"neg", "abs", "select"}

Operand = Union[str, float]  # a name, or a constant (exactly representable in the format)


@dataclass(frozen=True)
class Op:
    """``target = kind(args)``."""

    target: str
    kind: str
    args: tuple
    comment: str = ""
    rounds: bool = False  # the result must be rounded to the format (printed as an assignment)

    @property
    def boolean(self) -> bool:
        return self.kind in COMPARE


@dataclass
class Seq:
    """Builds an op list: each method appends one statement and returns its name."""

    prefix: str
    ops: list[Op] = field(default_factory=list)
    _n: int = 0

    def _new(self, kind: str, args: tuple, comment: str = "", rounds: bool = False) -> str:
        if kind not in KINDS:
            raise ValueError(f"unknown operation {kind!r}")
        name = f"{self.prefix}{self._n}"
        self._n += 1
        self.ops.append(Op(name, kind, tuple(args), comment, rounds))
        return name

    def round_integer(self, a: Operand, magic: float, comment: str = "") -> str:
        """``a`` rounded to an integer (ties to even) for |a| < 2^(p-2): (a + magic) - magic with
        magic = 1.5*2^(p-1); the sum is marked ``rounds`` (an assignment in C), since kept wider
        than the format it would not drop a's fraction."""
        held = self._new("add", (a, magic), "", rounds=True)  # the C file says why once (ROUNDING_NOTE)
        return self.sub(held, magic, comment)

    def add(self, a: Operand, b: Operand, comment: str = "") -> str:
        return self._new("add", (a, b), comment)

    def sub(self, a: Operand, b: Operand, comment: str = "") -> str:
        return self._new("sub", (a, b), comment)

    def mul(self, a: Operand, b: Operand, comment: str = "") -> str:
        return self._new("mul", (a, b), comment)

    def div(self, a: Operand, b: Operand, comment: str = "") -> str:
        return self._new("div", (a, b), comment)

    def neg(self, a: Operand, comment: str = "") -> str:
        return self._new("neg", (a,), comment)

    def abs(self, a: Operand, comment: str = "") -> str:
        """|a| with the sign bit cleared (|-0| = +0, |NaN| = NaN): one instruction on any FPU,
        where ``a < 0 ? -a : a`` is a compare, a branch or blend, and a negation."""
        return self._new("abs", (a,), comment)

    def cmp(self, kind: str, a: Operand, b: Operand, comment: str = "") -> str:
        if kind not in COMPARE:
            raise ValueError(f"unknown comparison {kind!r}")
        return self._new(kind, (a, b), comment)

    def select(self, cond: str, a: Operand, b: Operand, comment: str = "") -> str:
        return self._new("select", (cond, a, b), comment)

    def horner(self, coeffs: list[float], x: Operand, comment: str = "") -> str:
        """c[0]*x^n + ... + c[n] by Horner's rule (highest degree first)."""
        acc: Operand = coeffs[0]
        for c in coeffs[1:]:
            acc = self.add(self.mul(acc, x), c, comment)
        return acc  # type: ignore[return-value]


#: What the printed file says once about the ``rounds`` operations and the literals.
ROUNDING_NOTE = ("Each sum a + 1.5*2^(p-1) that rounds a to an integer is assigned on its own, so C99 rounds it to "
                 "its type under any FLT_EVAL_METHOD; a constant whose decimal is not its value is printed in "
                 "hexadecimal, exact in any evaluation format.")


def check_constants(ops: list[Op], fmt) -> None:
    """Every constant operand must be exactly representable in ``fmt`` (no silent rounding)."""
    for op in ops:
        for a in op.args:
            if isinstance(a, float) and math.isfinite(a) and fmt.round(a) != a:
                raise ValueError(f"{op.target}: constant {a!r} is not a {fmt.ctype}")


def prune(ops: list[Op], result: str) -> list[Op]:
    """The statements ``result`` needs, in order (an unused local is a C warning)."""
    need = {result}
    kept = []
    for op in reversed(ops):
        if op.target in need:
            kept.append(op)
            need |= {a for a in op.args if isinstance(a, str)}
    return kept[::-1]
