"""The run-time parameter check of a generated step, derived from the design's ParamSpecs.

A caller may retune any member of the ``params`` struct between samples.  What enters the C API
is checked against the same ranges a design file is (:class:`~pt_codegen.design.spec.ParamSpec`:
lo/hi, every number's magnitude in [1e-30, 1e30] or 0) and the same relations between keys:

* u_min < u_max (the command limits);
* T1 < T2 (the scheme's own ``cross_checks``: the disturbance is estimated before the
  controller converges), where both are run-time parameters;
* Ts <= T and T <= (2^32 - 1)*Ts for every prescribed time T (one sample at least; within the
  uint32 counter's reach, so the counter never freezes short of the horizon).

:func:`rules` returns each as (key, SymPy relation over the parameter symbols); the lowering
(:mod:`pt_codegen.lowering.step`) turns them into statements of the step list, so the C and the
Python reference print the same checks from one source, and CasADi's oracle evaluates them.
"""
from __future__ import annotations

import sympy as sp

from pt_codegen.design.design import TICK_MAX, specs_for
from pt_codegen.design.spec import MAGNITUDE_MIN, ParamSpec

#: Prescribed times: at least one sample, at most the counter's reach.
PRESCRIBED_TIMES = ("T1", "T2")


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def range_rule(spec: ParamSpec, x: sp.Symbol) -> sp.Basic:
    """``x`` inside ``spec``'s range, as SymPy relations (NaN fails every comparison)."""
    lo, hi, lo_in, hi_in = spec.bounds()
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
    out = [(by_key[n].path, range_rule(by_key[n], _sym(n))) for n in names]
    if "u_min" in names and "u_max" in names:
        out.append(("limits.u_min", sp.StrictLessThan(_sym("u_min"), _sym("u_max"))))
    if "T1" in names and "T2" in names:
        out.append(("observer.T1", sp.StrictLessThan(_sym("T1"), _sym("T2"))))
    ts = design.Ts
    for n in PRESCRIBED_TIMES:
        if n in names:
            out.append((by_key[n].path, sp.And(sp.GreaterThan(_sym(n), sp.Float(ts)),
                                               sp.LessThan(_sym(n), sp.Float(TICK_MAX * ts)), evaluate=False)))
    return out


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
