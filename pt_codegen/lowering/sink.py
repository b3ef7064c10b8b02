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

import heapq
from typing import Sequence

from pt_codegen.lowering.nodes import LDeclare, LIf, LSet, Op, Var, atoms_read

#: The smallest arm (operations that move with it) worth a branch.
MIN_OPS = 4


def lazy_selects(body: Sequence) -> list:
    """``body`` with every select worth it turned into a branch (nested blocks included)."""
    out = _block(list(body))
    return [LIf(st.cond, tuple(lazy_selects(st.then)), tuple(lazy_selects(st.orelse)), st.comment)
            if isinstance(st, LIf) else st for st in out]


def _reads(st) -> set[str]:
    """Names ``st`` reads, nested blocks included."""
    names = {a.name for a in atoms_read(st) if isinstance(a, Var)}
    if isinstance(st, LIf):
        for inner in st.then + st.orelse:
            names |= _reads(inner)
    return names


def _users(reads: list[set[str]]) -> dict[str, set[int]]:
    """Name -> indices of the statements (their ``reads``) that read it."""
    users: dict[str, set[int]] = {}
    for k, names in enumerate(reads):
        for n in names:
            users.setdefault(n, set()).add(k)
    return users


def _exclusive(body: list, i: int, arm: int, users: dict[str, set[int]], defs: dict[str, int]) -> set[int]:
    """Indices of the ops before ``i`` that compute arm ``arm`` (1 or 2) of the select at ``i``
    and that nothing but that arm reads.  The ops are examined from the select back (an op's
    readers all come after it), so each is decided once its readers are."""
    sel = body[i]
    value = sel.args[arm]
    if not isinstance(value, Var) or value.name not in defs or users.get(value.name) != {i}:
        return set()
    if any(isinstance(a, Var) and a.name == value.name for j, a in enumerate(sel.args) if j != arm):
        return set()
    chosen: set[int] = set()
    heap = [-defs[value.name]]
    seen = set(heap)
    while heap:
        k = -heapq.heappop(heap)
        if k != defs[value.name] and not users.get(body[k].target, set()) <= chosen:
            continue
        chosen.add(k)
        for a in body[k].args:
            if isinstance(a, Var) and a.name in defs and -defs[a.name] not in seen:
                seen.add(-defs[a.name])
                heapq.heappush(heap, -defs[a.name])
    return chosen


def _block(body: list) -> list:
    """One block: from the last statement back, so an outer select takes its inner ones along
    (they are then handled inside the new arms)."""
    reads = [_reads(st) for st in body]
    users = _users(reads)
    defs = {st.target: k for k, st in enumerate(body) if isinstance(st, Op)}
    i = len(body) - 1
    while i >= 0:
        st = body[i]
        if isinstance(st, Op) and st.op == "select":
            then, orelse = _exclusive(body, i, 1, users, defs), _exclusive(body, i, 2, users, defs)
            if max(len(then), len(orelse)) >= MIN_OPS:
                body, reads, i = _branch(body, reads, i, then, orelse)
                users = _users(reads)
                defs = {st.target: k for k, st in enumerate(body) if isinstance(st, Op)}
        i -= 1
    return body


def _branch(body: list, reads: list, i: int, then: set[int], orelse: set[int]) -> tuple[list, list, int]:
    """``body`` (and its ``reads``) with the select at ``i`` replaced by a declaration and a
    branch holding the ops of ``then`` and ``orelse``; returns them and the declaration's index."""
    sel = body[i]
    arms = []
    for idx, value in ((then, sel.args[1]), (orelse, sel.args[2])):
        arms.append(tuple(body[k] for k in sorted(idx)) + (LSet(sel.target, value),))
    moved = then | orelse
    keep = [k for k in range(i) if k not in moved]
    branch_reads = set().union(*(reads[k] for k in moved), _reads(sel))
    new = [LDeclare(sel.target, sel.ctype, None, sel.comment), LIf(sel.args[0], arms[0], arms[1])]
    return ([body[k] for k in keep] + new + body[i + 1:], [reads[k] for k in keep] + [set(), branch_reads] + reads[i + 1:],
            len(keep))
