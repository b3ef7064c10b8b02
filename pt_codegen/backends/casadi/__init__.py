"""Translate the SymPy statement list to CasADi SX: a second, independent evaluator.

CasADi builds its own expression graph from the same statements and evaluates it with its own
virtual machine (or its own C code generator, see the benchmark), so agreement with the
generated C checks the printers and templates, not only the arithmetic.
"""
from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import sympy as sp
from sympy.codegen.cfunctions import expm1

from pt_codegen.ir.statements import Branch, StepProgram, before_horizon

FUNCTIONS: dict[type, Callable] = {
    sp.tanh: ca.tanh, sp.exp: ca.exp, expm1: ca.expm1, sp.cos: ca.cos, sp.sin: ca.sin, sp.log: ca.log,
    sp.Abs: ca.fabs, sp.sign: ca.sign, sp.atan: ca.atan,
}


#: n-ary SymPy operators and the binary CasADi function folded over their arguments.
_FOLDS: dict[type, Callable] = {sp.Min: ca.fmin, sp.Max: ca.fmax, sp.And: ca.logic_and, sp.Or: ca.logic_or}


#: ``env`` key of a symbolic zero (an extra input, 0 at evaluation).  CasADi rewrites
#: ``p*if_else(c, y, 0)`` as ``if_else(c, p*y, 0)``, which is 0, not NaN, for a NaN or infinite
#: p; with a symbolic zero in the arm it keeps IEEE's NaN*0 = NaN, as the generated code has it.
#: With it, ``sign`` is also translated as the generated code computes it (0 for NaN).
ZERO = "__zero__"


#: SymPy relations and the CasADi comparison they become.
RELATIONS: dict[type, Callable] = {
    sp.StrictLessThan: operator.lt, sp.StrictGreaterThan: operator.gt, sp.LessThan: operator.le,
    sp.GreaterThan: operator.ge, sp.Equality: operator.eq, sp.Unequality: operator.ne,
}


class _Translator:
    """SymPy -> SX over ``env``; each kind of node has its method (see :func:`to_casadi`)."""

    def __init__(self, env: dict) -> None:
        self.env, self.zero = env, env.get(ZERO)

    def __call__(self, e: sp.Basic) -> ca.SX:
        if e.is_Symbol:
            return self.env[e]
        if e.is_Number or e.is_NumberSymbol:
            return self.zero if self.zero is not None and e == 0 else ca.SX(float(e))
        if isinstance(e, sp.sign) and self.zero is not None:
            a = self(e.args[0])
            return ca.if_else(a > 0, 1, ca.if_else(a < 0, -1, self.zero))
        if e == sp.true:
            return ca.SX(1.0)
        if e == sp.false:
            return ca.SX(0.0)
        if e.is_Add:
            return self.fold(operator.add, e.args)
        if e.is_Mul:
            return self.fold(operator.mul, e.args)
        if e.is_Pow:
            return self.power(*e.args)
        if isinstance(e, sp.Piecewise):
            return self.piecewise(e.args)
        return self.function(e)

    def fold(self, op: Callable, args) -> ca.SX:
        """``op`` folded left to right over the translated ``args``."""
        out = self(args[0])
        for a in args[1:]:
            out = op(out, self(a))
        return out

    def power(self, base: sp.Expr, ex: sp.Expr) -> ca.SX:
        """Integer powers as repeated products (a reciprocal for negative ones), 1/2 as sqrt."""
        if ex.is_Integer and int(ex) != 0:
            b = self(base)
            out = b
            for _ in range(abs(int(ex)) - 1):
                out = out * b
            return out if int(ex) > 0 else 1.0 / out
        if ex == sp.S.Half:
            return ca.sqrt(self(base))
        return self(base) ** self(ex)

    def piecewise(self, args) -> ca.SX:
        """Nested ``if_else`` from the last (default) piece outwards."""
        *pairs, (last, _) = args
        out = self(last)
        for val, cond in reversed(pairs):
            out = ca.if_else(self(cond), self(val), out)
        return out

    def function(self, e: sp.Basic) -> ca.SX:
        """Relations, n-ary operators (folded left to right) and elementary functions."""
        for cls, rel in RELATIONS.items():
            if isinstance(e, cls):
                return rel(self(e.lhs), self(e.rhs))
        for cls, fold in _FOLDS.items():
            if isinstance(e, cls):
                return self.fold(fold, e.args)
        for cls, fn in FUNCTIONS.items():
            if isinstance(e, cls):
                return fn(*[self(a) for a in e.args])
        raise NotImplementedError(f"no CasADi translation for {type(e).__name__}: {e}")


def to_casadi(expr: sp.Expr, env: dict[sp.Symbol, ca.SX]) -> ca.SX:
    """Translate one SymPy expression; ``env`` maps every free symbol to an SX (or number)."""
    return _Translator(env)(expr)


def evaluate_body(body, env: dict) -> dict:
    """Evaluate an ordered statement list into ``env`` (symbol -> SX); returns ``env``.

    A :class:`~pt_codegen.ir.statements.Branch` evaluates both arms and selects each target with
    ``if_else`` (SX graphs have no control flow: CasADi computes both arms)."""
    for a in body:
        if isinstance(a, Branch):
            cond = to_casadi(a.cond, env)
            then, orelse = evaluate_body(a.then, dict(env)), evaluate_body(a.orelse, dict(env))
            for t in a.targets:
                env[t] = ca.if_else(cond, then[t], orelse[t])
        else:
            env[a.target] = to_casadi(a.expr, env)
    return env


@dataclass
class SourceSymbols:
    """The checked step's inputs as CasADi symbols: the state, params and input vectors (the
    manifest's field order) and ``zero`` (:data:`ZERO`); ``env`` maps every field's symbol, the
    symbolic zero and the constants of ``source`` (the statements before the optimisation
    passes: ``prog.source``, else the lowered ones)."""

    xs: ca.SX
    ps: ca.SX
    us: ca.SX
    zero: ca.SX
    env: dict
    source: dict

    @property
    def args(self) -> list:
        return [self.xs, self.ps, self.us, self.zero]


def source_symbols(prog: StepProgram) -> SourceSymbols:
    """The symbols :func:`~pt_codegen.backends.casadi.oracle.checked_step_function` and
    :func:`~pt_codegen.backends.casadi.rounding.rounding_bound_function` evaluate over."""
    xs = ca.SX.sym("state", len(prog.state))
    ps = ca.SX.sym("params", len(prog.params))
    us = ca.SX.sym("input", len(prog.inputs))
    zero = ca.SX.sym("zero")
    env: dict = {ZERO: zero}
    for vec, fields in ((xs, prog.state), (ps, prog.params), (us, prog.inputs)):
        for i, f in enumerate(fields):
            env[sp.Symbol(f.name, real=True)] = vec[i]
    source = prog.source or {"body": prog.body, "predict": prog.predict, "constants": prog.constants}
    for c in source["constants"]:
        env[c.symbol] = ca.SX(c.value)
    return SourceSymbols(xs, ps, us, zero, env, source)


def bare_state(prog: StepProgram) -> list:
    """The state fields of :func:`step_function`: the step's, without the parameter check's
    cache (``seen_*``), since the bare step has no parameter check."""
    cache = set(prog.check_cache())
    return [f for f in prog.state if f.name not in cache]


def step_function(prog: StepProgram, name: str | None = None) -> ca.Function:
    """The discrete step as ``f(state, params, input) -> (outputs, next_state)`` over vectors.

    Vectors follow the manifest's field order (the state's: :func:`bare_state`); ``tick`` is
    carried as a real number.  The status logic (parameter checks, non-finite input) is not part
    of it: it is the arithmetic oracle.
    """
    sym = lambda n: sp.Symbol(n, real=True)  # noqa: E731
    state = bare_state(prog)
    xs = ca.SX.sym("state", len(state))
    ps = ca.SX.sym("params", len(prog.params))
    us = ca.SX.sym("input", len(prog.inputs))
    env: dict = {}
    for vec, fields in ((xs, state), (ps, prog.params), (us, prog.inputs)):
        for i, f in enumerate(fields):
            env[sym(f.name)] = vec[i]
    for c in prog.constants:
        env[c.symbol] = ca.SX(c.value)
    evaluate_body(prog.body, env)
    outs = ca.vertcat(*[env[prog.outputs_map[f.name]] for f in prog.outputs])
    nxt = []
    for f in state:
        if f.name == prog.tick:
            tick = env[sym(prog.tick)]
            if prog.time_horizon is None:
                nxt.append(tick)
            else:
                cond = to_casadi(before_horizon(prog.time_of_tick(), prog.time_horizon), env)
                nxt.append(ca.if_else(cond, tick + 1, tick))
        else:
            nxt.append(env[prog.next_state[f.name]])
    return ca.Function(name or prog.name, [xs, ps, us], [outs, ca.vertcat(*nxt)],
                       ["state", "params", "input"], ["outputs", "next_state"])
