"""The run-time parameter check of a generated step, derived from the design's ParamSpecs.

A caller may retune any member of the ``params`` struct between samples.  What enters the C API
is checked against the same ranges a design file is (:class:`~pt_codegen.core.spec.ParamSpec`:
lo/hi, every number's magnitude in [1e-30, 1e30] or 0) and the same relations between keys:

* u_min < u_max (the command limits);
* T1 < T2 (the scheme's own ``cross_checks``: the disturbance is estimated before the
  controller converges), where both are run-time parameters;
* Ts <= T and T <= (2^32 - 1)*Ts for every prescribed time T (one sample at least; within the
  uint32 counter's reach, so the counter never freezes short of the horizon), folded into T's
  own range (one interval, two comparisons).

init and check_params check every rule; the step checks those over the parameters it reads
(:func:`step_rules`: not the initial estimate, which only init reads), and only when p differs
bit for bit from the values its last check saw (:func:`seen_fields`, a cache in the state).

:func:`rules` returns each as (key, SymPy relation over the parameter symbols); the lowering
(:mod:`pt_codegen.lowering.step`) turns them into statements of the step list, so the C and the
Python reference print the same checks from one source, and CasADi's oracle evaluates them.
"""
from __future__ import annotations

import sympy as sp

from pt_codegen.design.design import TICK_MAX, specs_for
from pt_codegen.core.spec import MAGNITUDE_MIN, ParamSpec
from pt_codegen.ir.statements import SEEN_OK, Field

#: Prescribed times: at least one sample, at most the counter's reach.
PRESCRIBED_TIMES = ("T1", "T2")


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def range_rule(spec: ParamSpec, x: sp.Symbol, within: tuple[float, float] | None = None) -> sp.Basic:
    """``x`` inside ``spec``'s range, as SymPy relations (NaN fails every comparison); with
    ``within`` = (lo, hi), inside the intersection of that closed interval and the range (one
    lower and one upper comparison, not two of each)."""
    lo, hi, lo_in, hi_in = spec.bounds()
    if within is not None:
        if within[0] > lo or (within[0] == lo and lo_in):
            lo, lo_in = within[0], True
        if within[1] < hi or (within[1] == hi and hi_in):
            hi, hi_in = within[1], True
    if lo >= 0.0 and not (lo == 0.0 and lo_in):  # a positive key: the magnitude floor is its lower end
        low = max(lo, MAGNITUDE_MIN)
        lower = sp.GreaterThan(x, sp.Float(low)) if (lo_in or low > lo) else sp.StrictGreaterThan(x, sp.Float(low))
        upper = sp.LessThan(x, sp.Float(hi)) if hi_in else sp.StrictLessThan(x, sp.Float(hi))
        return sp.And(lower, upper, evaluate=False)
    terms = [sp.GreaterThan(x, sp.Float(lo)) if lo_in else sp.StrictGreaterThan(x, sp.Float(lo)),
             sp.LessThan(x, sp.Float(hi)) if hi_in else sp.StrictLessThan(x, sp.Float(hi)),
             sp.Or(sp.Eq(x, 0), sp.GreaterThan(sp.Abs(x), sp.Float(MAGNITUDE_MIN)), evaluate=False)]
    return sp.And(*terms, evaluate=False)


def rules(design, params: list) -> list[tuple[str, sp.Basic]]:
    """(key, relation) for every run-time parameter in ``params`` (Fields) and every relation
    between them (module docstring)."""
    specs = specs_for(design.scheme)
    by_key: dict[str, ParamSpec] = {}
    for path, spec in specs.items():
        section, key = path.split(".", 1)
        if section in ("plant", "observer", "controller", "limits"):
            by_key.setdefault(key, spec)
    names = [f.name for f in params]
    ts = design.Ts
    reach = {n: (ts, TICK_MAX * ts) for n in PRESCRIBED_TIMES}
    out = [(by_key[n].path, range_rule(by_key[n], _sym(n), reach.get(n))) for n in names]
    if "u_min" in names and "u_max" in names:
        out.append(("limits.u_min", sp.StrictLessThan(_sym("u_min"), _sym("u_max"))))
    if "T1" in names and "T2" in names:
        out.append(("observer.T1", sp.StrictLessThan(_sym("T1"), _sym("T2"))))
    return out


def step_rules(rules_: list[sp.Basic], init_only: set[sp.Symbol]) -> tuple[sp.Basic, ...]:
    """The rules the step itself checks: those over parameters the step reads.  A rule only
    about ``init_only`` parameters (the initial estimate, read by init alone) is left to init
    and check_params: the step computes nothing from it."""
    return tuple(r for r in rules_ if not (r.free_symbols and r.free_symbols <= init_only))


def seen_fields(params: list[Field], rules_: tuple) -> dict[str, Field]:
    """The step's check cache: for every parameter ``rules_`` read, the state field holding its
    value as the last check saw it (the verdict is the field :data:`SEEN_OK`: :func:`verdict_field`).
    The step runs the check again only when some member of p differs from that copy bit for
    bit: every rule is a function of the bits it reads, so the cached verdict is the check's
    own, and a member written directly is still caught on the next sample."""
    read = {s.name for r in rules_ for s in r.free_symbols}
    return {f.name: Field(f"seen_{f.name}", unit=f.unit, doc=f"{f.name} as the last parameter check saw it (NaN: none yet)")
            for f in params if f.name in read}


def verdict_field() -> Field:
    """The state field of the check cache's verdict."""
    return Field(SEEN_OK, "uint32_t", unit="-", doc="1 if those values passed the step's parameter check, else 0")


def holds(rule: sp.Basic, values: dict[str, float]) -> bool:
    """Evaluate ``rule`` with plain floats (NaN compares false, as in C)."""
    import math

    def ev(e) -> bool | float:
        if isinstance(e, sp.And):
            return all(ev(a) for a in e.args)
        if isinstance(e, sp.Or):
            return any(ev(a) for a in e.args)
        if isinstance(e, sp.core.relational.Relational):
            a, b = num(e.lhs), num(e.rhs)
            return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b, "==": a == b, "!=": a != b}[e.rel_op]
        raise TypeError(e)

    def num(e) -> float:
        if isinstance(e, sp.Symbol):
            return float(values[e.name])
        if isinstance(e, sp.Abs):
            return math.fabs(num(e.args[0]))
        return float(e)

    return bool(ev(rule))
