"""What both printers share: which temporaries are printed nested into their only use, and
which comment a statement shows.  Nothing here decides an operation or its order: that is the
op list's (:mod:`pt_codegen.lowering.ops`); nesting a pure single-use value into its use, fully
parenthesised where precedence requires, evaluates the same operations on the same values.
"""
from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import replace
from typing import Sequence

from pt_codegen.lowering.nodes import REAL_TYPES, Comment, LDeclare, LIf, LReturn, LSet, LStore, Lit, Op, Var, atoms_read

#: Binding strength of printed forms (higher binds tighter), the same in C and Python for the
#: operators printed bare; conditionals and ``not`` are always printed parenthesised.
PREC = {"atom": 100, "unary": 90, "mul": 80, "div": 80, "add": 70, "sub": 70, "lt": 60, "le": 60, "gt": 60,
        "ge": 60, "eq": 55, "ne": 55, "and": 40, "or": 30}

#: Comments that say nothing a reader needs.
SILENT = frozenset({"common subexpression", ""})



def check_texts(checks: tuple, printer) -> dict[str, list[str] | None]:
    """The template texts of the parameter checks (step_params_ok, check_params, the step's
    out-of-line recheck; each a Function or None), printed by ``printer``."""
    names = ("step_check_lines", "check_lines", "recheck_lines")
    return {n: printer.lines(f.body) if f is not None else None for n, f in zip(names, checks)}


def _uses(body: Sequence, counts: Counter) -> None:
    for st in body:
        for a in atoms_read(st):
            if isinstance(a, Var):
                counts[a.name] += 1
        if isinstance(st, LIf):
            _uses(st.then, counts)
            _uses(st.orelse, counts)


#: The most arithmetic operations one printed expression holds: a temporary whose nested expression would
#: hold more is printed as its own statement (a long Horner polynomial reads as a few lines, not
#: as one expression that no line width fits).  Counted in operations, so C and Python print
#: the same statements.
NEST_MAX = 8
_COUNTED = frozenset({"add", "sub", "mul", "div", "neg"})


def nested_temporaries(body: Sequence) -> frozenset[str]:
    """Unnamed ops that are printed inside their only use: used once, in the same block, with
    only ops between the definition and the use (no assignment or store in between), and
    holding at most :data:`NEST_MAX` operations with what is nested into them."""
    counts: Counter = Counter()
    _uses(body, counts)
    out: set[str] = set()
    _plan(body, counts, out, {})
    return frozenset(out)


def _plan(body: Sequence, counts: Counter, out: set, sizes: dict) -> None:
    open_: set[str] = set()
    for st in body:
        for a in atoms_read(st):
            if isinstance(a, Var) and a.name in open_:
                out.add(a.name)
                open_.discard(a.name)
        if not isinstance(st, Op):
            open_.clear()
        else:
            own = 1 if st.op in _COUNTED else 0  # a chain of conditions is wrapped per term instead
            sizes[st.target] = own + sum(sizes[a.name] for a in st.args if isinstance(a, Var) and a.name in out)
            if not st.named and counts[st.target] == 1 and sizes[st.target] <= NEST_MAX:
                open_.add(st.target)
        if isinstance(st, LIf):
            _plan(st.then, counts, out, sizes)
            _plan(st.orelse, counts, out, sizes)


#: Names of temporaries: the lowering's (``_t12``), common subexpressions' (``tmp3``) and the
#: elementary functions' (``_e40``).  Printed as one scheme, ``tmp1``, ``tmp2``, ... per function.
_TEMP = re.compile(r"^(?:_t|_e|tmp)\d+$")


def _defined(body: Sequence, out: list) -> None:
    for st in body:
        if isinstance(st, Op) or isinstance(st, LDeclare):
            out.append(st.target if isinstance(st, Op) else st.name)
        if isinstance(st, LIf):
            _defined(st.then, out)
            _defined(st.orelse, out)


def _renamed(st, names: dict):
    """``st`` with every temporary it defines or reads renamed by ``names`` (nested blocks too)."""
    def atom(a):
        return Var(names[a.name], a.ctype) if isinstance(a, Var) and a.name in names else a

    if isinstance(st, Op):
        return replace(st, target=names.get(st.target, st.target), args=tuple(atom(a) for a in st.args))
    if isinstance(st, LDeclare):
        return replace(st, name=names.get(st.name, st.name), init=atom(st.init))
    if isinstance(st, LSet):
        return replace(st, name=names.get(st.name, st.name), value=atom(st.value))
    if isinstance(st, (LStore, LReturn)):
        return replace(st, value=atom(st.value))
    if isinstance(st, LIf):
        return replace(st, cond=atom(st.cond), then=tuple(_renamed(x, names) for x in st.then),
                       orelse=tuple(_renamed(x, names) for x in st.orelse))
    return st


def number_temporaries(body: Sequence, nested: frozenset[str]) -> tuple[list, frozenset[str]]:
    """``body`` with its printed temporaries named ``tmp1``, ``tmp2``, ... in the order they are
    defined (the nested ones, never printed, keep their names), and ``nested`` unchanged."""
    defined: list = []
    _defined(body, defined)
    printed = [n for n in dict.fromkeys(defined) if _TEMP.match(n) and n not in nested]
    names = {old: f"tmp{k}" for k, old in enumerate(printed, 1)}
    clash = set(names.values()) & (set(defined) - set(names))
    if clash:
        raise ValueError(f"a local is named like a temporary: {sorted(clash)}")
    return [_renamed(st, names) for st in body], nested


def constant_blocks(constants: Sequence[dict]) -> list[dict]:
    """The generation-time constants as printed blocks, in order of first use:

    * ``{"array": ConstArray}``: every constant of one array (``Phi_12`` is ``Phi[0][1]``),
      printed once as the whole array under one comment (an entry's value is checked against
      the constant's: the array is the constant, not a second copy of it);
    * ``{"group": [constant, ...], "comment": text}``: consecutive scalar constants sharing one
      comment, printed under it (a lone constant keeps its comment on its line).

    ``constants`` are the design context's dicts (name, value, comment, array, index)."""
    blocks: list[dict] = []
    seen: dict[str, dict] = {}
    for c in constants:
        arr = c.get("array")
        if arr is not None:
            entry = arr.values
            for i in c["index"]:
                entry = entry[i]
            if entry != c["value"]:
                raise ValueError(f"constant {c['name']} = {c['value']!r} is not {arr.name}{list(c['index'])} = {entry!r}")
            if arr.name not in seen:
                seen[arr.name] = {"array": arr}
                blocks.append(seen[arr.name])
            elif seen[arr.name]["array"] != arr:
                raise ValueError(f"two different arrays named {arr.name}")
            continue
        last = blocks[-1] if blocks else None
        if last is not None and "group" in last and last["comment"] == c["comment"]:
            last["group"].append(c)
        else:
            blocks.append({"group": [c], "comment": c["comment"]})
    return blocks


def constants_heading(constants: Sequence[dict]) -> str:
    """The sentence above the constants (how the manifest names an array's entries, when there
    is an array)."""
    arrays = [c for c in constants if c.get("array") is not None]
    if not arrays:
        return "Constants folded at generation time."
    c = next((c for c in arrays if any(c["index"])), arrays[0])
    where = c["array"].name + "".join(f"[{i}]" for i in c["index"])
    return f"Constants folded at generation time; the manifest names each array entry ({c['name']} is {where})."


def array_rows(values, literal, open_: str, close: str, indent: str = "    ") -> list[str]:
    """An array's initializer as lines (after ``= ``): a vector on one line, a matrix one row a
    line; ``literal`` prints one number."""
    if not isinstance(values[0], tuple):
        return [open_ + ", ".join(literal(v) for v in values) + close]
    rows = [indent + open_ + ", ".join(literal(v) for v in row) + close + "," for row in values]
    return [open_] + rows + [close]


def split_top(text: str, sep: str) -> list[str]:
    """``text`` split at every ``sep`` outside parentheses."""
    parts, depth, start, i = [], 0, 0, 0
    while i < len(text):
        ch = text[i]
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif depth == 0 and text.startswith(sep, i):
            parts.append(text[start:i])
            i += len(sep)
            start = i
            continue
        i += 1
    return parts + [text[start:]]


def wrap_condition(text: str, sep: str, lead: str, width: int = 96) -> list[str]:
    """A long chain ``a sep b sep c`` as lines, each after the first starting with ``sep``: a new
    line at every term that starts with ``lead`` (an input's finiteness test opens its line) or
    would pass ``width`` characters; a short chain as one line."""
    if len(text) <= width:
        return [text]
    lines: list[str] = []
    for term in split_top(text, f" {sep} "):
        if lines and not term.startswith(lead) and len(lines[-1]) + len(term) + len(sep) + 2 <= width:
            lines[-1] += f" {sep} {term}"
        else:
            lines.append(term if not lines else f"{sep} {term}")
    return lines


class BlockPrinter:
    """Walks an op list and prints statements; subclasses give the language's forms.

    ``expr(atom)`` returns ``(text, precedence)``; a nested temporary is replaced by its
    operation's text.  Subclasses implement ``atom_text``, ``op_text`` and the statement forms.
    """

    indent = "    "

    def __init__(self) -> None:
        self.pending: dict[str, tuple[str, int]] = {}
        self.nested: frozenset[str] = frozenset()
        self.shown: set[str] = set()

    def lines(self, body: Sequence, depth: int = 1) -> list[str]:
        body, self.nested = number_temporaries(body, nested_temporaries(body))
        return self._block(body, depth)

    def expr(self, a) -> tuple[str, int]:
        if isinstance(a, Var) and a.name in self.pending:
            return self.pending.pop(a.name)
        return self.atom_text(a)

    def wrap(self, a, prec: int, strict: bool = False) -> str:
        """``a`` printed for an operand slot of binding ``prec`` (parenthesised when weaker;
        ``strict``: when not stronger, the right operand of a left-associative operator)."""
        text, p = self.expr(a)
        return f"({text})" if p < prec or (strict and p == prec) else text

    def binary(self, sym: str, op: str, a, b) -> tuple[str, int]:
        if op in ("add", "sub") and isinstance(b, Lit) and b.ctype in REAL_TYPES and not math.isnan(b.value) \
                and math.copysign(1.0, b.value) < 0:
            # a + -c is a - c (IEEE: x - y is x + (-y), the same operation): printed the natural way
            op, b = ("sub" if op == "add" else "add"), Lit.of(-b.value, b.ctype)
            sym = self.symbol(op)
        p = PREC[op]
        compare = p in (55, 60)
        left = self.wrap(a, p, strict=compare)
        right = self.wrap(b, p, strict=True)
        return f"{left} {sym} {right}", p

    def _comment(self, st, last: list, skip: frozenset = frozenset()) -> str:
        """The comment ``st`` shows: none when it says nothing, repeats the one above it, or was
        shown in the other arm of the same branch (``skip``)."""
        text = getattr(st, "comment", "")
        if text in SILENT or text == last[0] or text in skip:
            return ""
        last[0] = text
        self.shown.add(text)
        return text

    def arms(self, st: LIf, depth: int) -> tuple[list[str], list[str]]:
        """The lines of both arms; the else arm leaves out the comments the then arm shows."""
        outer, self.shown = self.shown, set()
        then = self._block(st.then, depth + 1)
        shown, self.shown = self.shown, outer
        orelse = self._block(st.orelse, depth + 1, frozenset(shown))
        self.shown |= shown
        return then, orelse

    def _block(self, body: Sequence, depth: int, skip: frozenset = frozenset()) -> list[str]:
        pad = self.indent * depth
        out: list[str] = []
        last = [""]
        body = list(body)
        i = 0
        while i < len(body):
            st = body[i]
            i += 1
            if isinstance(st, Op):
                text = self.op_text(st)
                if st.target in self.nested:
                    self.pending[st.target] = text
                    continue
                out.append(pad + self.let_line(st, text[0], self._comment(st, last, skip)))
            elif isinstance(st, Comment):
                out.append(pad + self.comment_line(st.text))
                last[0] = ""
            elif isinstance(st, LIf):
                out += self.if_lines(st, pad, depth, self._comment(st, last, skip))
            elif isinstance(st, LDeclare) and st.init is None:
                names = [st.name]  # one line for a run of declarations of one type (set below)
                while i < len(body) and isinstance(body[i], LDeclare) and body[i].init is None and body[i].ctype == st.ctype:
                    names.append(body[i].name)
                    i += 1
                out.append(pad + self.declare_line(st.ctype, names, self._comment(st, last, skip)))
            else:
                out.append(pad + self.simple_line(st, self._comment(st, last, skip)))
        return out
