"""The first-order rounding bound that verify allows CasADi against the reference
(pt_codegen.backends.casadi.rounding), and what it still catches.

The bound must hold for any evaluation order (the check below compares two orders and the exact
value, computed in 60-digit arithmetic from the same doubles), and it must not hide a defect:
a literal wrong in its 11th digit still fails verify on the design whose cancelling sum needed
the bound."""
from __future__ import annotations

import math
import random

import casadi as ca
import mpmath
import numpy as np
import pytest
import sympy as sp

from pt_codegen.backends.casadi import rounding
from pt_codegen.backends.casadi.rounding import UNIT_ROUNDOFF, bounded
from conftest import require_compiler

X = sp.symbols("x0:6", real=True)

#: Expressions with the shapes of the step: a sum whose terms cancel (an observer update, the
#: predicted sliding variable), products of large gains, tanh and exp of sums, a reciprocal.
EXPRESSIONS = [
    X[0] + X[1] + X[2] - X[3],
    X[0] * X[1] + X[2] * X[3] - X[4] * X[5],
    1000 * X[0] * X[1] - X[2] * 1e6 + sp.tanh(X[3] + X[4]) * X[5],
    sp.exp((X[0] + X[1]) / 100) * X[2] + X[3] / X[4],
    (X[0] + X[1]) ** 2 - X[2] ** 3 * X[3] + sp.sqrt(X[4] ** 2 + 1),
    sp.Piecewise((X[0] - X[1], X[2] > 0), (X[3] * X[4] + X[5], True)),
]


def _exact(expr: sp.Expr, values: dict) -> mpmath.mpf:
    """The expression's exact value (60 digits) at the given doubles."""
    with mpmath.workdps(60):
        return mpmath.mpf(sp.N(expr.subs({s: sp.Float(v, 60) for s, v in values.items()}), 60))


def _reversed_order(expr: sp.Expr, values: dict) -> float:
    """The expression in double with every sum and product folded right to left (another order
    than CasADi's), powers as repeated products, functions from the math module."""
    def ev(e):
        if e.is_Symbol:
            return values[e]
        if e.is_Number:
            return float(e)
        if e.is_Add or e.is_Mul:
            args = [ev(a) for a in reversed(e.args)]
            out = args[0]
            for a in args[1:]:
                out = out + a if e.is_Add else out * a
            return out
        if e.is_Pow:
            b, n = ev(e.base), e.exp
            if n == sp.S.Half:
                return math.sqrt(b)
            out = b
            for _ in range(abs(int(n)) - 1):
                out = out * b
            return out if n > 0 else 1.0 / out
        if isinstance(e, sp.Piecewise):
            for val, cond in e.args:
                if cond == sp.true or ev(cond.lhs) > ev(cond.rhs):
                    return ev(val)
        return {sp.tanh: math.tanh, sp.exp: math.exp}[e.func](ev(e.args[0]))
    return ev(expr)


def _violations(samples: int = 100, seed: int = 1) -> int:
    """Samples where CasADi's or the reversed-order double value is farther from the exact
    value than u * E (E the bound CasADi evaluates), over EXPRESSIONS at inputs chosen so that
    terms cancel (pairs of near-equal large values)."""
    rng = random.Random(seed)
    syms = ca.SX.sym("x", len(X))
    env = {s: syms[i] for i, s in enumerate(X)}
    bad = 0
    for expr in EXPRESSIONS:
        val, err = bounded(expr, env, {})
        f = ca.Function("f", [syms], [val, err])
        for _ in range(samples):
            big = 10.0 ** rng.uniform(0, 8)
            xs = [big * (1 + rng.uniform(-1e-6, 1e-6)), -big, big * rng.uniform(-2, 2), rng.uniform(-3, 3),
                  rng.uniform(0.5, 2.0), rng.uniform(-5, 5)]
            v, e = (float(r) for r in f(xs))
            values = dict(zip(X, xs))
            exact = _exact(expr, values)
            allowed = mpmath.mpf(UNIT_ROUNDOFF) * e * (1 + 1e-9) + mpmath.mpf(1e-300)
            for got in (v, _reversed_order(expr, values)):
                if abs(mpmath.mpf(got) - exact) > allowed:
                    bad += 1
    return bad


def test_bound_holds_for_any_order():
    """u * E covers the error of CasADi's order and of the reversed order, against the exact value."""
    assert _violations() == 0


def test_bound_without_the_sums_own_rounding_fails(monkeypatch):
    """Planted defect: the sum's rule without (n - 1) * sum |a_i| (only the terms' own errors):
    the check above finds samples it no longer covers."""
    def add_no_rounding(self, args):
        pairs = [self(a) for a in args]
        z = pairs[0][0]
        for v, _ in pairs[1:]:
            z = z + v
        return z, sum((b for _, b in pairs), ca.SX(0.0))

    monkeypatch.setattr(rounding._Bounded, "add", add_no_rounding)
    assert _violations(samples=30) > 0


def test_bound_without_propagation_through_products_fails(monkeypatch):
    """Planted defect: a product's rule without its factors' errors (only its own rounding)."""
    def mul_own_only(self, args):
        pairs = [self(a) for a in args]
        z = pairs[0][0]
        for v, _ in pairs[1:]:
            z = z * v
        return z, (len(pairs) - 1) * ca.fabs(z)

    monkeypatch.setattr(rounding._Bounded, "mul", mul_own_only)
    assert _violations(samples=30) > 0


@pytest.fixture(scope="module")
def ramp_exp():
    """The unfiltered ramp estimate on exp (design.ramp_gain = 1): its s is a cancelling sum (terms ~1e4 um/s, s ~4 um/s),
    where CasADi's order differs from the reference's by 2.6e-12 of s's range."""
    return _generated(design__estimate="ramp", design__ramp_gain=1)


def _generated(**values):
    """pteso_ptsmc exp with ``values``, generated into the design cache (read it, do not edit it)."""
    from pt_codegen.design.design import load_design
    from pt_codegen.toolchain.steppers import generated_dir_for

    return generated_dir_for(load_design("pteso_ptsmc", "exp").with_values(**values))


def _casadi_closed_loop(results):
    return next(r for r in results if r.label.startswith("CasADi") and "closed loop" in r.label)


def test_cancelling_sum_passes_within_its_bound(ramp_exp):
    """verify passes the ramp exp design; its s differs from CasADi's beyond 1e-12 of the range
    (so the range alone would fail it) but within each sample's rounding bound."""
    from pt_codegen.verify.backtoback import TOL_CASADI, verify

    require_compiler("gcc")
    results = verify(ramp_exp, steps=3000)
    assert all(r.ok for r in results), "\n".join(r.table() for r in results)
    s = _casadi_closed_loop(results).fields["s"]
    assert s.max_abs > TOL_CASADI * s.scale  # the range alone would have failed it
    # the samples beyond the tolerance of the range seen so far were admitted by their bound
    assert s.in_bound > 0 and s.use < 1.0 and s.beyond_abs <= TOL_CASADI * s.scale


def test_a_literal_wrong_in_its_11th_digit_still_fails(ramp_exp, tmp_path):
    """Planted defect in both printed files (so C and Python still agree bit for bit): Bd[1]
    changed by 1e-11 of itself.  CasADi, evaluating the design's own statements, disagrees beyond
    the bound on the observer's velocity."""
    from pt_codegen.verify.backtoback import verify
    import shutil

    require_compiler("gcc")
    dst = tmp_path / "planted"
    shutil.copytree(ramp_exp, dst)
    for f in (dst / "pteso_ptsmc_exp.c", dst / "pteso_ptsmc_exp_ref.py"):
        text = f.read_text()
        assert text.count("4653.307213912498") == 1
        f.write_text(text.replace("4653.307213912498", "4653.307213959031"))
    results = verify(dst, steps=3000)
    cmp_c = next(r for r in results if r.label.startswith("C (") and "closed loop" in r.label)
    assert cmp_c.ok  # both printed files carry the defect
    ca_loop = _casadi_closed_loop(results)
    assert not ca_loop.ok
    assert ca_loop.fields["st.xh2"].rel > 0


def test_bound_is_zero_for_copies():
    """Inputs, literals, Abs and sign add nothing; a branch takes the bound of its arm."""
    syms = ca.SX.sym("x", 2)
    env = {X[0]: syms[0], X[1]: syms[1]}
    f = ca.Function("f", [syms], [bounded(e, env, {})[1] for e in
                                  (X[0], sp.Abs(X[0]), sp.sign(X[0]), sp.Integer(3),
                                   sp.Piecewise((X[0] + X[1], X[0] > 0), (X[0], True)))])
    got = [float(v) for v in f(np.array([2.0, -1.0]))]
    assert got == [0.0, 0.0, 0.0, 0.0, 3.0]
    got = [float(v) for v in f(np.array([-2.0, -1.0]))]
    assert got[-1] == 0.0


@pytest.mark.long
def test_float32_twin_needs_the_bound(monkeypatch):
    """The float32 unfiltered ramp exp design: its s_pred, formed from terms ~1e4 times it, differs from the
    double twin by 1.06e-3 of its range over 10,000 closed-loop samples, beyond TOL_SINGLE; within
    each sample's float32 rounding bound it verifies.  Without the bound (planted) it fails."""
    import pt_codegen.verify.backtoback as bb

    require_compiler("gcc")
    gen = _generated(design__estimate="ramp", design__ramp_gain=1, design__precision="single")
    results = bb.verify(gen, steps=10_000)
    assert all(r.ok for r in results), "\n".join(r.table() for r in results)
    monkeypatch.setattr(bb, "rounding_bound_function", lambda *a, **k: None)
    results = bb.verify(gen, steps=10_000)
    twin = next(r for r in results if "twin" in r.label and "closed loop" in r.label)
    assert not twin.ok and twin.fields["st.s_pred"].rel > bb.TOL_SINGLE
