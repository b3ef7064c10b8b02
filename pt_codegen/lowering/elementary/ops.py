"""A tiny statement list of single IEEE operations, the form the elementary functions take.

Every statement is one of ``+ - * /``, a negation, an absolute value (the sign bit cleared:
exact, C's ``fabs``), a comparison or a select (``c ? a : b``)
over named values and constants; nothing else.  Such a list gives the same bits on every
IEEE-754 machine that evaluates each operation in the declared format (C's
``FLT_EVAL_METHOD == 0``, no contraction into fused multiply-adds): that is what makes the
generated float32 step independent of the C library.  One list is printed as C, as Python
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

    @property
    def boolean(self) -> bool:
        return self.kind in COMPARE


@dataclass
class Seq:
    """Builds an op list: each method appends one statement and returns its name."""

    prefix: str
    ops: list[Op] = field(default_factory=list)
    _n: int = 0

    def _new(self, kind: str, args: tuple, comment: str = "") -> str:
        if kind not in KINDS:
            raise ValueError(f"unknown operation {kind!r}")
        name = f"{self.prefix}{self._n}"
        self._n += 1
        self.ops.append(Op(name, kind, tuple(args), comment))
        return name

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
