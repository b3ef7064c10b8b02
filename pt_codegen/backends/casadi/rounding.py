"""A first-order bound on the rounding error of the step's statements, for any evaluation order.

CasADi and the generated code evaluate the same statements in different orders (CasADi folds
each sum and product left to right over SymPy's arguments; the lowering reorders, folds
reciprocals and shares subexpressions), so their results differ by roundings.  Where a field is
a sum of terms much larger than itself (the implicit law's predicted sliding variable, ~1e4 um/s
terms giving a few um/s), those roundings are a large share of the field's range, and a
tolerance on the range alone cannot tell them from a defect.

This module propagates, alongside each value z, a bound E(z) such that the error of z computed
in double in any order is at most u*E(z) to first order (u = 2**-53), by the standard rules of
running error analysis (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., 3.3):

* inputs, state, parameters and literals: E = 0 (both evaluations read the same doubles);
* a sum of n terms a_i: E = sum E(a_i) + (n - 1) * sum |a_i| (any order of the n - 1 additions);
* a product of n factors: E = sum_i E(a_i) * prod_{j != i} |a_j| + (n - 1) * |z|;
* an integer power b**n: E = |n| |z / b| E(b) + (|n| - 1 + [n < 0]) |z| (repeated products, a
  reciprocal for n < 0), sqrt: E(b) / (2 |z|) + |z|;
* an elementary function f: |f'(x)| E(x) + |z| (the rounding of the function itself);
* a branch, Min, Max, Piecewise: the E of the value selected; Abs: E(x); sign and relations: 0.

The bound does not see a comparison that rounding decides differently (a branch taken on one
side only); there the values differ by more than the bound, and the verification's other rule
(a tolerance on the field's range) judges.  It is evaluated from the same statements as the
CasADi oracle, but it is not an oracle: it only says how far two correct evaluations may differ.
"""
from __future__ import annotations

import operator
from typing import Callable

import casadi as ca
import sympy as sp
from sympy.codegen.cfunctions import expm1

from pt_codegen.backends.casadi import FUNCTIONS, RELATIONS, source_symbols
from pt_codegen.ir.statements import Branch, StepProgram

#: The unit roundoff of IEEE double (round to nearest).
UNIT_ROUNDOFF = 2.0**-53
#: ... and of IEEE single (a float32 step against its double twin).
UNIT_ROUNDOFF_SINGLE = 2.0**-24

#: (value, bound) of one expression.
Pair = tuple


def _derivative(cls: type, x: ca.SX, z: ca.SX) -> ca.SX:
    """|f'(x)| of the elementary function ``cls`` at x, its value there being z."""
    if cls is sp.tanh:
        return ca.fabs(1 - z * z)
    if cls is sp.exp:
        return ca.fabs(z)
    if cls is expm1:
        return ca.fabs(z + 1)
    if cls is sp.cos:
        return ca.fabs(ca.sin(x))
    if cls is sp.sin:
        return ca.fabs(ca.cos(x))
    if cls is sp.log:
        return 1 / ca.fabs(x)
    if cls is sp.atan:
        return 1 / (1 + x * x)
    if cls is sp.Abs:
        return ca.SX(1.0)
    if cls is sp.sign:
        return ca.SX(0.0)
    raise NotImplementedError(f"no rounding rule for {cls.__name__}")


class _Bounded:
    """SymPy -> (SX value, SX bound) over ``env`` (symbol -> SX) and ``bounds`` (symbol -> SX);
    ``rounded_literals``: every literal is rounded once by the other side (a float32 step against
    its double twin), so its bound is its magnitude."""

    def __init__(self, env: dict, bounds: dict, rounded_literals: bool = False) -> None:
        self.env, self.bounds, self.rounded = env, bounds, rounded_literals

    def __call__(self, e: sp.Basic) -> Pair:
        if e.is_Symbol:
            return self.env[e], self.bounds.get(e, ca.SX(0.0))
        if e in (sp.true, sp.false):
            return ca.SX(float(bool(e))), ca.SX(0.0)
        if e.is_Number or e.is_NumberSymbol:
            v = float(e)
            return ca.SX(v), ca.SX(abs(v) if self.rounded and not v.is_integer() else 0.0)
        if e.is_Add:
            return self.add(e.args)
        if e.is_Mul:
            return self.mul(e.args)
        if e.is_Pow:
            return self.power(*e.args)
        if isinstance(e, sp.Piecewise):
            return self.piecewise(e.args)
        return self.function(e)

    def add(self, args) -> Pair:
        pairs = [self(a) for a in args]
        z = pairs[0][0]
        for v, _ in pairs[1:]:
            z = z + v
        size = sum((ca.fabs(v) for v, _ in pairs), ca.SX(0.0))
        err = sum((b for _, b in pairs), ca.SX(0.0))
        return z, err + (len(pairs) - 1) * size

    def mul(self, args) -> Pair:
        pairs = [self(a) for a in args]
        z = pairs[0][0]
        for v, _ in pairs[1:]:
            z = z * v
        err = ca.SX(0.0)
        for i, (_, b) in enumerate(pairs):
            others = ca.SX(1.0)
            for j, (v, _) in enumerate(pairs):
                if j != i:
                    others = others * ca.fabs(v)
            err = err + b * others
        return z, err + (len(pairs) - 1) * ca.fabs(z)

    def power(self, base: sp.Expr, ex: sp.Expr) -> Pair:
        b, eb = self(base)
        if ex.is_Integer and int(ex) != 0:
            n = int(ex)
            w = b
            for _ in range(abs(n) - 1):
                w = w * b
            z = w if n > 0 else 1.0 / w
            # |dz/db| = |n| |b|**(|n| - 1) (times |z|**2 / |w|**2 = |z / w| for the reciprocal)
            slope = abs(n) * ca.fabs(b) ** (abs(n) - 1)
            if n < 0:
                slope = slope * z * z
            return z, ca.fabs(slope) * eb + (abs(n) - 1 + (n < 0)) * ca.fabs(z)
        if ex == sp.S.Half:
            z = ca.sqrt(b)
            return z, eb / (2 * z) + z
        e, ee = self(ex)
        z = b ** e
        return z, ca.fabs(e * z / b) * eb + ca.fabs(z * ca.log(ca.fabs(b))) * ee + ca.fabs(z)

    def piecewise(self, args) -> Pair:
        *pairs, (last, _) = args
        z, err = self(last)
        for val, cond in reversed(pairs):
            c, _ = self(cond)
            v, b = self(val)
            z, err = ca.if_else(c, v, z), ca.if_else(c, b, err)
        return z, err

    def select(self, args, keep_first: Callable) -> Pair:
        """Min/Max folded left to right: the bound of the argument kept."""
        z, err = self(args[0])
        for a in args[1:]:
            v, b = self(a)
            first = keep_first(z, v)
            z, err = ca.if_else(first, z, v), ca.if_else(first, err, b)
        return z, err

    def function(self, e: sp.Basic) -> Pair:
        for cls, rel in RELATIONS.items():
            if isinstance(e, cls):
                return rel(self(e.lhs)[0], self(e.rhs)[0]), ca.SX(0.0)
        if isinstance(e, sp.Min):
            return self.select(e.args, operator.le)
        if isinstance(e, sp.Max):
            return self.select(e.args, operator.ge)
        if isinstance(e, (sp.And, sp.Or)):
            fold = ca.logic_and if isinstance(e, sp.And) else ca.logic_or
            vals = [self(a)[0] for a in e.args]
            z = vals[0]
            for v in vals[1:]:
                z = fold(z, v)
            return z, ca.SX(0.0)
        for cls, fn in FUNCTIONS.items():
            if isinstance(e, cls):
                x, ex = self(e.args[0])
                z = fn(x)
                own = ca.SX(0.0) if cls in (sp.Abs, sp.sign) else ca.fabs(z)
                return z, _derivative(cls, x, z) * ex + own
        raise NotImplementedError(f"no rounding rule for {type(e).__name__}: {e}")


def bounded(expr: sp.Expr, env: dict, bounds: dict, rounded_literals: bool = False) -> Pair:
    """(value, first-order rounding bound in units of u) of one expression."""
    return _Bounded(env, bounds, rounded_literals)(expr)


def bound_body(body, env: dict, bounds: dict, rounded_literals: bool = False) -> tuple[dict, dict]:
    """Evaluate a statement list into ``env`` and its bounds into ``bounds``; both returned.
    A branch selects each target's value and bound with ``if_else`` on its condition."""
    for a in body:
        if isinstance(a, Branch):
            cond, _ = bounded(a.cond, env, bounds, rounded_literals)
            then = bound_body(a.then, dict(env), dict(bounds), rounded_literals)
            orelse = bound_body(a.orelse, dict(env), dict(bounds), rounded_literals)
            for t in a.targets:
                env[t] = ca.if_else(cond, then[0][t], orelse[0][t])
                bounds[t] = ca.if_else(cond, then[1][t], orelse[1][t])
        else:
            env[a.target], bounds[a.target] = bounded(a.expr, env, bounds, rounded_literals)
    return env, bounds


def rounding_bound_function(prog: StepProgram, rounded_literals: bool = False) -> ca.Function:
    """``f(state, params, input, zero) -> bounds``: for every output, then every state field's
    next value, the bound E of an accepted sample (in units of u; 0 for the tick and the check's
    cache, which are copied, not computed), in the manifest's field order, from ``prog.source``
    (the statements the CasADi oracle evaluates).  ``rounded_literals`` (a float32 step against
    its double twin, which reads the design's double parameters and literals): every parameter,
    constant and literal is rounded once on the float32 side, its bound its magnitude."""
    syms = source_symbols(prog)
    env, source = syms.env, syms.source
    bounds: dict = {}
    if rounded_literals:
        bounds.update({sp.Symbol(f.name, real=True): ca.fabs(syms.ps[i])
                       for i, f in enumerate(prog.params) if f.ctype in ("double", "float")})
        bounds.update({c.symbol: ca.SX(abs(float(c.value))) for c in source["constants"]})
    env, bounds = bound_body(source["body"], env, bounds, rounded_literals)
    out = [bounds.get(prog.outputs_map[f.name], ca.SX(0.0)) for f in prog.outputs]
    out += [bounds.get(prog.next_state[f.name], ca.SX(0.0)) if f.name in prog.next_state else ca.SX(0.0)
            for f in prog.state]
    return ca.Function(prog.name + "_rounding", syms.args, [ca.vertcat(*out)],
                       ["state", "params", "input", "zero"], ["bounds"])

