"""The Python printer of the lowered op list: the reference implementation.

It prints the op list itself (never C text): one op is one Python operation, with C's IEEE
semantics where Python's differ (``_div`` for x/0, ``_exp`` and ``_cos`` that overflow or give
NaN instead of raising) and, in single precision, every ``+ - * /`` and every cast rounded to
float32 by ``_f`` (exact: a double + - * / of two float32 values, rounded to float32, is the
float32 operation) and the C library's float functions (``_tanhf``...).  Nesting follows the
same rule as the C printer (:mod:`pt_codegen.backends.printing`).
"""
from __future__ import annotations

import math

from pt_codegen.lowering.nodes import CHECK_PARAMS, OWN_ARGS, Const, file_local, LDeclare, LIf, LReturn, LSet, LStore, Lit, Load, Op, Status, Var, to_float32
from pt_codegen.backends.printing import PREC, BlockPrinter, wrap_condition

#: Unsigned C types and the mask that reduces a Python int to their range.
_UNSIGNED_MASK = {"uint32_t": "0xFFFFFFFF", "uint64_t": "0xFFFFFFFFFFFFFFFF"}
_SYM = {"add": "+", "sub": "-", "mul": "*", "lt": "<", "le": "<=", "gt": ">", "ge": ">=", "eq": "==",
        "ne": "!=", "and": "and", "or": "or"}
_CALLS_DOUBLE = {"tanh": "math.tanh", "exp": "_exp", "expm1": "_expm1", "cos": "_cos", "sin": "_sin", "log": "_log", "sqrt": "_sqrt",
                 "atan": "math.atan", "fabs": "math.fabs", "pow": "_pow",
                 "isfinite": "math.isfinite"}
_CALLS_SINGLE = {"tanh": "_tanhf", "exp": "_expf", "expm1": "_expm1f", "cos": "_cosf", "sin": "_sinf", "log": "_logf", "sqrt": "_sqrtf",
                 "atan": "_atanf", "fabs": "math.fabs", "isfinite": "math.isfinite"}
_STRUCT = {"st": "st.", "p": "p.", "in": "inp.", "out": "out."}
_REAL = ("double", "float")


def python_literal(value: float, single: bool = False) -> str:
    """The Python literal of a C constant's value: the double itself, or the exact value of its
    float32 rounding (so the reference starts from the C's very number)."""
    v = to_float32(float(value)) if single else float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot print non-finite constant {value!r}")
    text = repr(v)
    return text if ("e" in text or "." in text) else text + ".0"


class PyPrinter(BlockPrinter):
    """Prints one function body of the op list as Python statements."""

    def __init__(self, single: bool) -> None:
        super().__init__()
        self.single = single
        self.calls = _CALLS_SINGLE if single else _CALLS_DOUBLE

    def _round(self, text: str, ctype: str) -> tuple[str, int]:
        """The result of ``text`` as C computes it in ``ctype``: rounded to float32, or reduced
        modulo 2^n for an unsigned integer (C's uint32_t tick + 1u wraps; a Python int does not)."""
        if self.single and ctype in _REAL:
            return f"_f({text})", PREC["atom"]
        if ctype in _UNSIGNED_MASK:
            return f"(({text}) & {_UNSIGNED_MASK[ctype]})", PREC["atom"]
        return text, None

    # ------------------------------------------------------------------ expressions
    @staticmethod
    def symbol(op: str) -> str:
        """The operator text of the binary ``op``."""
        return _SYM[op]

    def atom_text(self, a) -> tuple[str, int]:
        if isinstance(a, Lit):
            if a.ctype in _REAL and a.value != a.value:
                text = "math.nan"  # an output not computed on a rejected sample
            elif a.ctype in _REAL:
                text = python_literal(a.value)
            elif a.ctype == "bool":
                text = "True" if a.value else "False"
            else:
                text = str(a.value)
            return text, PREC["unary"] if text.startswith("-") else PREC["atom"]
        if isinstance(a, Load):
            text = _STRUCT[a.struct] + a.field
            if self.single and a.ctype in _REAL:  # the C struct member is a float
                return f"_f({text})", PREC["atom"]
            return text, PREC["atom"]
        if isinstance(a, Const) and a.array:
            return a.array + "".join(f"[{i}]" for i in a.index), PREC["atom"]
        if isinstance(a, (Var, Const, Status)):
            return a.name, PREC["atom"]
        raise TypeError(f"not an atom: {a!r}")

    def op_text(self, op: Op) -> tuple[str, int]:
        k, args = op.op, op.args
        if k in _SYM:
            text, prec = self.binary(_SYM[k], k, *args)
            if k in ("add", "sub", "mul"):
                rounded, p = self._round(text, op.ctype)
                return (rounded, p) if p is not None else (text, prec)
            return text, prec
        if k == "div":  # C's a/b, x/0 included (a SymPy division by a number is a product)
            a, b = args
            text = f"_div({self.expr(a)[0]}, {self.expr(b)[0]})"
            return self._round(text, op.ctype)[0], PREC["atom"]
        if k == "neg":
            return "-" + self.wrap(args[0], PREC["unary"], strict=True), PREC["unary"]
        if k == "not":
            return f"(not {self.expr(args[0])[0]})", PREC["atom"]
        if k == "cast":
            inner = self.expr(args[0])[0]
            if op.ctype in _REAL:
                return (f"_f(float({inner}))" if self.single else f"float({inner})"), PREC["atom"]
            return f"int({inner})", PREC["atom"]
        if k == "call" and op.fn == CHECK_PARAMS:
            return "check_params(p) == OK", PREC["eq"]
        if k == "call":
            if not file_local(op.fn) and op.fn not in self.calls:
                raise ValueError(f"no Python form of the call {op.fn!r} in {'single' if self.single else 'double'} precision")
            inner = OWN_ARGS.get(op.fn) or ", ".join(self.expr(a)[0] for a in args)
            return f"{'_' + op.fn if file_local(op.fn) else self.calls[op.fn]}({inner})", PREC["atom"]
        if k == "select":
            c, a, b = (self.expr(x)[0] for x in args)
            return f"({a} if {c} else {b})", PREC["atom"]
        if k == "copy":
            return self.expr(args[0])
        raise ValueError(f"no Python form of op {k!r}")

    # ------------------------------------------------------------------ statements
    def comment_line(self, text: str) -> str:
        return f"# {text}"

    @staticmethod
    def _tail(comment: str) -> str:
        return f"  # {comment}" if comment else ""

    def let_line(self, op: Op, text: str, comment: str) -> str:
        return f"{op.target} = {text}{self._tail(comment)}"

    def declare_line(self, ctype: str, names: list[str], comment: str) -> str:
        return f"{' = '.join(names)} = None{self._tail(comment)}"

    def simple_line(self, st, comment: str) -> str:
        if isinstance(st, LDeclare):
            init = "None" if st.init is None else self.expr(st.init)[0]
            return f"{st.name} = {init}{self._tail(comment)}"
        if isinstance(st, LSet):
            return f"{st.name} = {self.expr(st.value)[0]}{self._tail(comment)}"
        if isinstance(st, LStore):
            return f"{_STRUCT[st.struct]}{st.field} = {self.expr(st.value)[0]}{self._tail(comment)}"
        if isinstance(st, LReturn):
            return f"return {self.expr(st.value)[0]}"
        raise TypeError(f"cannot print {st!r}")

    def if_lines(self, st: LIf, pad: str, depth: int, comment: str) -> list[str]:
        cond = wrap_condition(self.expr(st.cond)[0], "and", "math.isfinite(")
        text = cond[0] if len(cond) == 1 else "(" + ("\n" + pad + "        ").join(cond) + ")"
        lines = [f"{pad}if {text}:{self._tail(comment)}"]
        then, orelse = self.arms(st, depth)
        lines += then or [pad + self.indent + "pass"]
        if st.orelse:
            lines.append(pad + "else:")
            lines += orelse or [pad + self.indent + "pass"]
        return lines
