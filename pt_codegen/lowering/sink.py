"""A pass over the op list: lazy arms.  A ``select`` whose arm values are computed by operations
that nothing else reads becomes an ``if``/``else`` that computes only the taken arm.

``c ? a : b`` over values computed before it evaluates both arms (the op list's ``select`` is
pure).  That is the right form for a few operations (no branch), not for the generated
elementary functions: tanh(x) computes exp(2|x|) (some 90 operations) for the value it selects
only where |x| >= 0.5625, and its kernel only where |x| is smaller.  Here the operations that
only one arm reads move into that arm of a branch; the select's name is declared before it and
set in each arm.  Nothing else changes: the same operations on the same values in the same
order, so the result is the same bit for bit (and a NaN condition takes the else arm, as the
select does); an operation is moved only when every reader of its value moves with it.

Arms of fewer than :data:`MIN_OPS` operations stay a conditional expression.
"""
from __future__ import annotations

from typing import Iterator, Sequence

from .nodes import LDeclare, LIf, LReturn, LSet, LStore, Op, Var

#: The smallest arm (operations that move with it) worth a branch.
MIN_OPS = 4


def lazy_selects(body: Sequence) -> list:
    """``body`` with every select worth it turned into a branch (nested blocks included)."""
    out = _block(list(body))
    return [LIf(st.cond, tuple(lazy_selects(st.then)), tuple(lazy_selects(st.orelse)), st.comment)
            if isinstance(st, LIf) else st for st in out]


def _direct(st) -> Iterator:
    """The atoms ``st`` itself reads (not those of nested blocks)."""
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


def _reads(st) -> set[str]:
    """Names ``st`` reads, nested blocks included."""
    names = {a.name for a in _direct(st) if isinstance(a, Var)}
    if isinstance(st, LIf):
        for inner in st.then + st.orelse:
            names |= _reads(inner)
    return names


def _users(body: list) -> dict[str, set[int]]:
    """Name -> indices of the statements of ``body`` that read it."""
    users: dict[str, set[int]] = {}
    for k, st in enumerate(body):
        for n in _reads(st):
            users.setdefault(n, set()).add(k)
    return users


def _exclusive(body: list, i: int, arm: int, users: dict[str, set[int]]) -> set[int]:
    """Indices of the ops before ``i`` that compute arm ``arm`` (1 or 2) of the select at ``i``
    and that nothing but that arm reads."""
    sel = body[i]
    value = sel.args[arm]
    if not isinstance(value, Var) or any(isinstance(a, Var) and a.name == value.name
                                         for j, a in enumerate(sel.args) if j != arm):
        return set()
    defs = {st.target: k for k, st in enumerate(body[:i]) if isinstance(st, Op)}
    cand: set[int] = set()
    stack = [value.name]
    while stack:
        k = defs.get(stack.pop())
        if k is None or k in cand:
            continue
        cand.add(k)
        stack += [a.name for a in body[k].args if isinstance(a, Var)]
    changed = True
    while changed:
        changed = False
        for k in sorted(cand):
            allowed = cand | ({i} if body[k].target == value.name else set())
            if not users.get(body[k].target, set()) <= allowed:
                cand.discard(k)
                changed = True
    return cand if value.name in {body[k].target for k in cand} else set()


def _block(body: list) -> list:
    """One block: from the last statement back, so an outer select takes its inner ones along
    (they are then handled inside the new arms)."""
    i = len(body) - 1
    while i >= 0:
        st = body[i]
        if isinstance(st, Op) and st.op == "select":
            users = _users(body)
            then, orelse = _exclusive(body, i, 1, users), _exclusive(body, i, 2, users)
            if max(len(then), len(orelse)) >= MIN_OPS:
                body, i = _branch(body, i, then, orelse)
        i -= 1
    return body


def _branch(body: list, i: int, then: set[int], orelse: set[int]) -> tuple[list, int]:
    """``body`` with the select at ``i`` replaced by a declaration and a branch holding the ops
    of ``then`` and ``orelse``; returns it and the index of the declaration."""
    sel = body[i]
    arms = []
    for idx, value in ((then, sel.args[1]), (orelse, sel.args[2])):
        arms.append(tuple(body[k] for k in sorted(idx)) + (LSet(sel.target, value),))
    moved = then | orelse
    kept = [st for k, st in enumerate(body[:i]) if k not in moved]
    new = [LDeclare(sel.target, sel.ctype, None, sel.comment), LIf(sel.args[0], arms[0], arms[1])]
    return kept + new + body[i + 1:], len(kept)
