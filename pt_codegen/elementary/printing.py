"""Print an op list as a C function or a Python function (the generated reference).

Both print one statement per operation, in the same order, so the C compiler and the Python
reference perform the same IEEE operations (single precision: every Python result rounded to
float32 by the reference's ``_f``).  The C is correct only without contraction into fused
multiply-adds across statements (gcc: ``-ffp-contract=off``, the default under ``-std=c99``;
clang contracts within one expression at most, and each operation is its own statement).
"""
from __future__ import annotations

import math

from ..printers import float_literal, python_value_literal
from .ops import ARITH, COMPARE, Op


def c_literal(v: float, single: bool) -> str:
    if math.isnan(v):
        return "NAN" if single else "(double)NAN"
    if math.isinf(v):
        return ("" if v > 0 else "-") + ("HUGE_VALF" if single else "HUGE_VAL")
    return float_literal(v, single)


def py_literal(v: float, single: bool) -> str:
    if math.isnan(v):
        return "math.nan"
    if math.isinf(v):
        return "math.inf" if v > 0 else "-math.inf"
    return python_value_literal(v, single)


def _c_expr(op: Op, single: bool) -> str:
    a = [x if isinstance(x, str) else c_literal(x, single) for x in op.args]
    if op.kind in ARITH:
        return f"{a[0]} {ARITH[op.kind]} {a[1]}"
    if op.kind in COMPARE:
        return f"{a[0]} {COMPARE[op.kind]} {a[1]}"
    if op.kind == "neg":
        return f"-{a[0]}"
    return f"{a[0]} ? {a[1]} : {a[2]}"


def _py_expr(op: Op, single: bool) -> str:
    a = [x if isinstance(x, str) else py_literal(x, single) for x in op.args]
    if op.kind in ARITH:
        e = f"{a[0]} {ARITH[op.kind]} {a[1]}"
        return f"_f({e})" if single else e
    if op.kind in COMPARE:
        return f"{a[0]} {COMPARE[op.kind]} {a[1]}"
    if op.kind == "neg":
        return f"-{a[0]}"
    return f"{a[1]} if {a[0]} else {a[2]}"


def c_statements(ops: list[Op], single: bool, indent: str = "    ") -> list[str]:
    """``const float e3 = e1 * e2; /* comment */`` lines."""
    real = "float" if single else "double"
    out = []
    for op in ops:
        ctype = "int" if op.boolean else real
        note = f" /* {op.comment} */" if op.comment else ""
        out.append(f"{indent}const {ctype} {op.target} = {_c_expr(op, single)};{note}")
    return out


def py_statements(ops: list[Op], single: bool, indent: str = "    ") -> list[str]:
    out = []
    for op in ops:
        note = f"  # {op.comment}" if op.comment else ""
        out.append(f"{indent}{op.target} = {_py_expr(op, single)}{note}")
    return out


def c_function(name: str, ops: list[Op], result: str, arg: str, single: bool, doc: str) -> str:
    real = "float" if single else "double"
    body = "\n".join(c_statements(ops, single))
    return f"/* {doc} */\nstatic {real} {name}(const {real} {arg})\n{{\n{body}\n    return {result};\n}}\n"


def py_function(name: str, ops: list[Op], result: str, arg: str, single: bool, doc: str) -> str:
    body = "\n".join(py_statements(ops, single))
    return f"def {name}({arg}):\n    \"\"\"{doc}\"\"\"\n{body}\n    return {result}\n"
