"""What both printers share: which temporaries are printed nested into their only use, and
which comment a statement shows.  Nothing here decides an operation or its order: that is the
op list's (:mod:`pt_codegen.lowering.ops`); nesting a pure single-use value into its use, fully
parenthesised where precedence requires, evaluates the same operations on the same values.
"""
from __future__ import annotations

from collections import Counter
from typing import Iterator, Sequence

from pt_codegen.lowering.nodes import Comment, LDeclare, LIf, LReturn, LSet, LStore, Op, Var

#: Binding strength of printed forms (higher binds tighter), the same in C and Python for the
#: operators printed bare; conditionals and ``not`` are always printed parenthesised.
PREC = {"atom": 100, "unary": 90, "mul": 80, "div": 80, "add": 70, "sub": 70, "lt": 60, "le": 60, "gt": 60,
        "ge": 60, "eq": 55, "ne": 55, "and": 40, "or": 30}

#: Comments that say nothing a reader needs.
SILENT = frozenset({"common subexpression", ""})


def atoms_read(st) -> Iterator:
    """The atoms a statement reads (not those of nested blocks)."""
    if isinstance(st, Op):
        yield from st.args
    elif isinstance(st, LDeclare):
        if st.init is not None:
            yield st.init
    elif isinstance(st, (LSet, LStore)):
        yield st.value
    elif isinstance(st, LIf):
        yield st.cond
    elif isinstance(st, LReturn):
        yield st.value


def _uses(body: Sequence, counts: Counter) -> None:
    for st in body:
        for a in atoms_read(st):
            if isinstance(a, Var):
                counts[a.name] += 1
        if isinstance(st, LIf):
            _uses(st.then, counts)
            _uses(st.orelse, counts)


def nested_temporaries(body: Sequence) -> frozenset[str]:
    """Unnamed ops that are printed inside their only use: used once, in the same block, with
    only ops between the definition and the use (no assignment or store in between)."""
    counts: Counter = Counter()
    _uses(body, counts)
    out: set[str] = set()
    _plan(body, counts, out)
    return frozenset(out)


def _plan(body: Sequence, counts: Counter, out: set) -> None:
    open_: set[str] = set()
    for st in body:
        for a in atoms_read(st):
            if isinstance(a, Var) and a.name in open_:
                out.add(a.name)
                open_.discard(a.name)
        if not isinstance(st, Op):
            open_.clear()
        elif not st.named and counts[st.target] == 1:
            open_.add(st.target)
        if isinstance(st, LIf):
            _plan(st.then, counts, out)
            _plan(st.orelse, counts, out)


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

    def lines(self, body: Sequence, depth: int = 1) -> list[str]:
        self.nested = nested_temporaries(body)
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
        p = PREC[op]
        compare = p in (55, 60)
        left = self.wrap(a, p, strict=compare)
        right = self.wrap(b, p, strict=True)
        return f"{left} {sym} {right}", p

    def _comment(self, st, last: list) -> str:
        text = getattr(st, "comment", "")
        if text in SILENT or text == last[0]:
            return ""
        last[0] = text
        return text

    def _block(self, body: Sequence, depth: int) -> list[str]:
        pad = self.indent * depth
        out: list[str] = []
        last = [""]
        for st in body:
            if isinstance(st, Op):
                text = self.op_text(st)
                if st.target in self.nested:
                    self.pending[st.target] = text
                    continue
                out.append(pad + self.let_line(st, text[0], self._comment(st, last)))
            elif isinstance(st, Comment):
                out.append(pad + self.comment_line(st.text))
                last[0] = ""
            elif isinstance(st, LIf):
                out += self.if_lines(st, pad, depth, self._comment(st, last))
            else:
                out.append(pad + self.simple_line(st, self._comment(st, last)))
        return out
