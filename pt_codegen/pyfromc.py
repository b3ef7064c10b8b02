"""Translate a C99 expression, as :class:`~pt_codegen.printers.CPrinter` prints it, to Python.

The Python reference is made from the C text rather than from the SymPy tree, so its operations
are the C compiler's, in the C compiler's order: the C grammar (precedence, left
associativity) is parsed here and every operation is printed explicitly parenthesised.
Semantics follow C's IEEE arithmetic where Python's differ:

* ``a/b`` becomes ``_div(a, b)`` (Python raises on x/0; C gives +-inf or NaN), or Python's
  ``/`` where it cannot raise (a nonzero literal divisor; a name over a name, tested first), and
  functions call helpers that return inf/NaN where ``math`` raises (``_exp``, ``_cos``...).
* single precision: every ``+ - * /`` is rounded to float32 (``_f(...)``), casts ``(float)x``
  round, and the float functions (``tanhf``...) call the helpers ``_tanhf``... of the reference
  (the C library's own float functions when they can be loaded).  A double operation rounded
  to float32 equals the float32 operation for + - * / and sqrt (53 >= 2*24 + 2 bits), so the
  emulation is exact.

(``pow`` becomes ``_pow``, C's pow in double; the printers use it only for non-integer
exponents of the baselines' signed powers, whose base is a magnitude. ``powf`` is not
translated: single-precision baselines are refused at generation.)  Only the subset the C
printer emits is accepted: numbers, identifiers, struct members ``p->k1`` (read in place:
``p.k1``, rounded by ``_f`` in single precision, as the C struct member is a float), unary ``- + !``, casts
to ``float``/``double``, ``* / + -``, comparisons, ``&& ||``, ``?:``, function calls.  Anything
else raises :class:`ValueError` (so nothing unexpected is passed through to Python).
"""
from __future__ import annotations

import re
import struct

_NUM = r"(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?[fF]?"
_ID = r"[A-Za-z_][A-Za-z0-9_]*"
_PY_NUMBER = r"-?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?"
_TOKEN = re.compile(rf"\s*(?:(?P<num>{_NUM})|(?P<id>{_ID})|(?P<op>->|&&|\|\||==|!=|<=|>=|[-+*/()?:,<>!]))")
_CAST_TYPES = ("float", "double")
_FUNCS_DOUBLE = {
    "tanh": "math.tanh", "exp": "_exp", "cos": "_cos", "sin": "_sin", "log": "_log", "sqrt": "_sqrt",
    "atan": "math.atan", "fabs": "math.fabs", "pow": "_pow", "fmin": "_fmin", "fmax": "_fmax", "isfinite": "math.isfinite",
    "ptc_exp": "ptc_exp", "ptc_cos": "ptc_cos", "ptc_sin": "ptc_sin", "ptc_tanh": "ptc_tanh",
}
_FUNCS_SINGLE = {
    "tanhf": "_tanhf", "expf": "_expf", "cosf": "_cosf", "sinf": "_sinf", "logf": "_logf",
    "sqrtf": "_sqrtf", "atanf": "_atanf", "fabsf": "math.fabs", "fminf": "_fmin", "fmaxf": "_fmax",
    "isfinite": "math.isfinite",
    "ptc_expf": "ptc_expf", "ptc_cosf": "ptc_cosf", "ptc_sinf": "ptc_sinf", "ptc_tanhf": "ptc_tanhf",
}
_BINARY = [  # lowest to highest precedence, all left associative
    ("||",), ("&&",), ("==", "!="), ("<", ">", "<=", ">="), ("+", "-"), ("*", "/"),
]
_F32 = struct.Struct("<f")


def _tokens(text: str) -> list[str]:
    out, pos = [], 0
    text = text.rstrip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m or m.end() == pos:
            raise ValueError(f"cannot translate C expression at {text[pos:pos + 20]!r}: {text!r}")
        out.append(m.group(m.lastgroup))
        pos = m.end()
    return out


class _Parser:
    def __init__(self, text: str, single: bool) -> None:
        self.toks = _tokens(text)
        self.i = 0
        self.single = single
        self.funcs = _FUNCS_SINGLE if single else _FUNCS_DOUBLE
        self.text = text

    def peek(self, k: int = 0) -> str | None:
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else None

    def take(self, expected: str | None = None) -> str:
        tok = self.peek()
        if tok is None or (expected is not None and tok != expected):
            raise ValueError(f"expected {expected!r} at token {self.i} of C expression {self.text!r}")
        self.i += 1
        return tok

    def parse(self) -> str:
        out = self.ternary()
        if self.peek() is not None:
            raise ValueError(f"unexpected {self.peek()!r} in C expression {self.text!r}")
        return out

    def ternary(self) -> str:
        cond = self.binary(0)
        if self.peek() == "?":
            self.take("?")
            a = self.ternary()
            self.take(":")
            b = self.ternary()
            return f"({a} if {cond} else {b})"
        return cond

    def binary(self, level: int) -> str:
        if level == len(_BINARY):
            return self.unary()
        left = self.binary(level + 1)
        while self.peek() in _BINARY[level]:
            op = self.take()
            right = self.binary(level + 1)
            left = self.combine(op, left, right)
        return left

    def combine(self, op: str, a: str, b: str) -> str:
        if op == "&&":
            return f"({a} and {b})"
        if op == "||":
            return f"({a} or {b})"
        if op in ("==", "!=", "<", ">", "<=", ">="):
            return f"({a} {op} {b})"
        if op != "/":
            expr = f"({a} {op} {b})"
        elif re.fullmatch(_PY_NUMBER, b) and float(b) != 0.0:
            expr = f"({a} / {b})"
        elif re.fullmatch(_ID, b) and re.fullmatch(f"{_ID}|{_PY_NUMBER}", a):  # short: test b first
            expr = f"(({a} / {b}) if {b} else _div({a}, {b}))"
        else:
            expr = f"_div({a}, {b})"
        return f"_f({expr})" if self.single else expr

    def unary(self) -> str:
        tok = self.peek()
        if tok == "-":
            self.take()
            return f"(-{self.unary()})"
        if tok == "+":
            self.take()
            return self.unary()
        if tok == "!":
            self.take()
            return f"(not {self.unary()})"
        if tok == "(" and self.peek(1) in _CAST_TYPES and self.peek(2) == ")":
            self.take("(")
            ctype = self.take()
            self.take(")")
            arg = self.unary()
            if ctype == "float" and not self.single:
                raise ValueError(f"a (float) cast in double-precision C: {self.text!r}")
            return f"_f(float({arg}))" if ctype == "float" else f"float({arg})"
        return self.primary()

    def primary(self) -> str:
        tok = self.take()
        if tok == "(":
            inner = self.ternary()
            self.take(")")
            return f"({inner})"
        if re.fullmatch(_NUM, tok):
            return self._number(tok)
        if re.fullmatch(_ID, tok):
            if self.peek() == "(":
                if tok not in self.funcs:
                    raise ValueError(f"no Python translation of the C function {tok!r} ({self.text!r})")
                self.take("(")
                args = [self.ternary()]
                while self.peek() == ",":
                    self.take(",")
                    args.append(self.ternary())
                self.take(")")
                return f"{self.funcs[tok]}({', '.join(args)})"
            if self.peek() == "->":
                self.take("->")
                member = self.take()
                if not re.fullmatch(_ID, member):
                    raise ValueError(f"expected a member name after {tok}-> in C expression {self.text!r}")
                return f"_f({tok}.{member})" if self.single else f"{tok}.{member}"
            return tok
        raise ValueError(f"unexpected {tok!r} in C expression {self.text!r}")

    def _number(self, tok: str) -> str:
        if tok[-1] in "fF":
            if not self.single:
                raise ValueError(f"a float literal {tok!r} in double-precision C: {self.text!r}")
            # The exact value of the float32 constant (the C compiler rounds the decimal once;
            # the printer only emits decimals for which one rounding and this one agree).
            value = _F32.unpack(_F32.pack(float(tok[:-1])))[0]
            return repr(value)
        if self.single:
            raise ValueError(f"a double literal {tok!r} in single-precision C: {self.text!r}")
        value = float(tok)
        return repr(value)


def c_to_python(text: str, single: bool = False) -> str:
    """The Python expression that evaluates the C expression ``text`` exactly as C does."""
    return _Parser(text, single).parse()
