"""The lowering's ``expand_call`` hook: a call of exp, expm1, cos, sin or tanh (float or double)
becomes the operations of :mod:`.functions`, spliced into the step's op list, so the printed C
and the printed Python reference compute it with the same + - * / and comparisons (no C library
call, the same bits on every IEEE machine)."""
from __future__ import annotations

from functools import lru_cache

from pt_codegen.lowering.nodes import HELPER_PREFIX, Lit, LReturn, Op, Var
from pt_codegen.lowering.sink import lazy_selects
from pt_codegen.lowering.elementary.functions import build
from pt_codegen.lowering.elementary.names import GENERATED

#: The stated error bound in ulps: the largest error the sweeps of :mod:`.accuracy` measured
#: (domain: exp and expm1 where exp is finite and nonzero, cos/sin |x| <= (2^B - 1)*pi/2, tanh |x| <= 10 in
#: single, 20 in double; and the step's own argument ranges), rounded up to a tenth.  A measured
#: maximum, not a proof; tests/test_elementary.py re-measures and fails beyond it.
ACCURACY = {
    "single": {"exp": 1.1, "expm1": 1.7, "cos": 2.3, "sin": 2.4, "tanh": 1.4},
    "double": {"exp": 1.0, "expm1": 1.9, "cos": 2.1, "sin": 2.0, "tanh": 1.3},
}
ARG = "x"


@lru_cache(maxsize=None)
def _template(name: str, ctype: str) -> tuple[Op, ...]:
    precision = "single" if ctype == "float" else "double"
    ops, res = build(name, precision, ARG, "_e")
    if ops[-1].target != res:
        raise AssertionError(f"{name}: the result is not the last operation")
    types = {op.target: ("bool" if op.boolean else ctype) for op in ops}
    out = []
    for op in ops:
        args = tuple(Lit.of(a, ctype) if isinstance(a, float) else Var(a, types.get(a, ctype)) for a in op.args)
        if op.kind == "abs":  # the lowering's own absolute value: a call of fabs (C) / math.fabs (Python)
            out.append(Op(op.target, types[op.target], "call", args, "fabs"))
        else:  # a value that must round to the format is a named local: an assignment in C
            out.append(Op(op.target, types[op.target], op.kind, args, named=op.rounds,
                          comment=op.comment if op.rounds else ""))
    return tuple(out)


def expansion(name: str, x, ctype: str) -> list[Op]:
    """The operations of ``name(x)`` in ``ctype``, ``x`` an atom of the lowering."""
    return [Op(op.target, op.ctype, op.op, tuple(x if isinstance(a, Var) and a.name == ARG else a for a in op.args), op.fn,
               op.named, op.comment)
            for op in _template(name, ctype)]


def expand_call(fn: str, args: tuple, ctype: str) -> list[Op] | None:
    """The hook of :func:`pt_codegen.lowering.lower_program`: None keeps any other call."""
    if fn not in GENERATED or ctype not in ("float", "double") or len(args) != 1:
        return None
    return expansion(fn, args[0], ctype)


def call_helper(fn: str, args: tuple, ctype: str) -> list[Op] | None:
    """The hook that keeps a generated function a call: ``ptc_tanh(x)``, the function itself
    printed once beside the step (:func:`helper_body`) instead of its operations spliced into
    the step at every use.  None keeps any other call."""
    if fn not in GENERATED or ctype not in ("float", "double") or len(args) != 1:
        return None
    return [Op("r", ctype, "call", (args[0],), HELPER_PREFIX + fn)]


def helper_body(name: str, ctype: str) -> list:
    """The op list of the function ``ptc_<name>(x)``: the operations of ``name(x)`` with the
    lazy arms of :mod:`pt_codegen.lowering.sink`, then the return of the result."""
    ops = expansion(name, Var(ARG, ctype), ctype)
    return lazy_selects([*ops, LReturn(Var(ops[-1].target, ctype))])


def header_note(ctype: str, used: list[str]) -> str:
    """The line the generated header states about the expanded functions."""
    precision = "single" if ctype == "float" else "double"
    parts = ", ".join(f"{n} <= {ACCURACY[precision][n]} ulp" for n in used)
    return (f"Elementary functions ({', '.join(used)}) are generated from + - * / and comparisons "
            f"(pt_codegen.lowering.elementary), not called from the C library: {parts} of the exact value "
            "(measured against mpmath), also where FLT_EVAL_METHOD keeps intermediates wider (every rounding "
            "step is an assignment); the same bits where \"Same bits\" below says.")
