"""The C99 printer of the lowered op list.

One op is one C operation; a temporary used once in the same block is printed nested into its
use, parenthesised where C's precedence requires (left-associative + - * /, so ``a - (b - c)``
keeps its parentheses).  With ``-ffp-contract=off`` (the header requires it) a C compiler
evaluates such an expression exactly as written, so the C performs the op list's operations in
its order and roundings.  Literals are printed as the shortest decimal that parses back to the
op list's exact bits.
"""
from __future__ import annotations

import re

from pt_codegen.lowering.nodes import CHECK_PARAMS, OWN_ARGS, Const, LDeclare, LIf, LReturn, LSet, LStore, Lit, Load, Op, Status, Var
from pt_codegen.backends.printing import PREC, BlockPrinter, wrap_condition
from pt_codegen.backends.c.literals import exact_literal, float_literal

_SYM = {"add": "+", "sub": "-", "mul": "*", "div": "/", "lt": "<", "le": "<=", "gt": ">", "ge": ">=",
        "eq": "==", "ne": "!=", "and": "&&", "or": "||"}
#: Calls printed with the float suffix in single precision (isfinite is a type-generic macro).
_SUFFIXED = frozenset({"tanh", "exp", "expm1", "cos", "sin", "log", "atan", "sqrt", "pow", "fabs"})
_STRUCT = {"st": "st->", "p": "p->", "in": "in->", "out": "out->"}
#: The line width of the generated C (the committed .clang-format's ColumnLimit).
COLUMNS = 100
_BARE_ISFINITE = re.compile(r"isfinite\([^()]*\)")
_TRAILING = re.compile(r"^(?P<code>.*?[;{]) /\* (?P<text>.*) \*/$", re.S)


def _comment_above(item: str) -> list[str]:
    """``item`` (a statement, possibly of several lines) as printed: its trailing comment moved
    above it when its last line would pass :data:`COLUMNS`."""
    m = _TRAILING.match(item)
    if m is None or len(item.rsplit("\n", 1)[-1]) <= COLUMNS:
        return [item]
    pad = item[:len(item) - len(item.lstrip())]
    return [f"{pad}/* {m['text']} */", m["code"]]


def c_type(ctype: str) -> str:
    """The C spelling of an op-list type (truth values are C99 ``bool``, status codes ``int``)."""
    return ctype  # bool: <stdbool.h>'s, the essentially Boolean type of MISRA C:2012 10.3 and 14.4


class CPrinter(BlockPrinter):
    """Prints one function body of the op list as C99 statements."""

    def __init__(self, single: bool, upper: str, exact: bool = False) -> None:
        """``exact``: every real literal exact in any evaluation format (:func:`exact_literal`,
        hexadecimal where the decimal is not the value): for the generated elementary functions,
        whose split constants must be their format's numbers also where FLT_EVAL_METHOD != 0."""
        super().__init__()
        self.single = single
        self.upper = upper
        self.exact = exact

    # ------------------------------------------------------------------ expressions
    @staticmethod
    def symbol(op: str) -> str:
        """The operator text of the binary ``op``."""
        return _SYM[op]

    def literal(self, lit: Lit) -> str:
        if lit.ctype in ("double", "float") and lit.value != lit.value:
            return "NAN"  # <math.h>: an output not computed on a rejected sample
        if lit.ctype in ("double", "float"):
            return (exact_literal if self.exact else float_literal)(lit.value, self.single)
        if lit.ctype == "uint32_t":
            return "UINT32_MAX" if lit.value == 0xFFFFFFFF else f"{lit.value}u"
        return str(lit.value)

    def atom_text(self, a) -> tuple[str, int]:
        if isinstance(a, Lit):
            text = self.literal(a)
            return text, PREC["unary"] if text.startswith("-") else PREC["atom"]
        if isinstance(a, Load):
            return _STRUCT[a.struct] + a.field, PREC["atom"]
        if isinstance(a, Status):
            return f"{self.upper}_{a.name}", PREC["atom"]
        if isinstance(a, Const) and a.array:
            return a.array + "".join(f"[{i}]" for i in a.index), PREC["atom"]
        if isinstance(a, (Var, Const)):
            return a.name, PREC["atom"]
        raise TypeError(f"not an atom: {a!r}")

    def op_text(self, op: Op) -> tuple[str, int]:
        k, args = op.op, op.args
        if k in _SYM:
            return self.binary(_SYM[k], k, *args)
        if k == "neg":
            return "-" + self.wrap(args[0], PREC["unary"], strict=True), PREC["unary"]
        if k == "not":
            return "!(" + self.expr(args[0])[0] + ")", PREC["unary"]
        if k == "cast":
            return f"(({c_type(op.ctype)}){self.wrap(args[0], PREC['atom'])})", PREC["atom"]
        if k == "call" and op.fn == CHECK_PARAMS:
            return f"{self.upper.lower()}_check_params(p) == {self.upper}_OK", PREC["eq"]
        if k == "call":
            fn = op.fn + ("f" if self.single and op.fn in _SUFFIXED else "")
            inner = OWN_ARGS.get(op.fn) or ", ".join(self.expr(a)[0] for a in args)
            return f"{fn}({inner})", PREC["atom"]
        if k == "select":
            c, a, b = (self.expr(x)[0] for x in args)
            return f"(({c}) ? ({a}) : ({b}))", PREC["atom"]
        if k == "copy":
            return self.expr(args[0])
        raise ValueError(f"no C form of op {k!r}")

    def lines(self, body, depth: int = 1) -> list[str]:
        """The statements of ``body``; a trailing comment that would carry its line past
        :data:`COLUMNS` characters stands on its own line above the statement instead."""
        return [part for item in super().lines(body, depth) for part in _comment_above(item)]

    # ------------------------------------------------------------------ statements
    def comment_line(self, text: str) -> str:
        return f"/* {text} */"

    @staticmethod
    def _tail(comment: str) -> str:
        return f" /* {comment} */" if comment else ""

    def let_line(self, op: Op, text: str, comment: str) -> str:
        return f"const {c_type(op.ctype)} {op.target} = {text};{self._tail(comment)}"

    def declare_line(self, ctype: str, names: list[str], comment: str) -> str:
        return f"{c_type(ctype)} {', '.join(names)};{self._tail(comment)}"

    def simple_line(self, st, comment: str) -> str:
        if isinstance(st, LDeclare):
            init = "" if st.init is None else " = " + self.expr(st.init)[0]
            return f"{c_type(st.ctype)} {st.name}{init};{self._tail(comment)}"
        if isinstance(st, LSet):
            return f"{st.name} = {self.expr(st.value)[0]};{self._tail(comment)}"
        if isinstance(st, LStore):
            return f"{_STRUCT[st.struct]}{st.field} = {self.expr(st.value)[0]};{self._tail(comment)}"
        if isinstance(st, LReturn):
            return f"return {self.expr(st.value)[0]};"
        raise TypeError(f"cannot print {st!r}")

    def if_lines(self, st: LIf, pad: str, depth: int, comment: str) -> list[str]:
        text = self.expr(st.cond)[0]
        if _BARE_ISFINITE.fullmatch(text):  # an int-valued macro: compared, so the condition is Boolean (MISRA 14.4)
            text += " != 0"
        cond = wrap_condition(text, "&&", "isfinite(")
        cont = "\n" + pad + "    "
        lines = [f"{pad}if ({cont.join(cond)}) {{{self._tail(comment)}"]
        then, orelse = self.arms(st, depth)
        lines += then
        if st.orelse:
            lines.append(pad + "} else {")
            lines += orelse
        lines.append(pad + "}")
        return lines
