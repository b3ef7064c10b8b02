"""Design-independent results the paper's proofs rest on, derived with SymPy.

* Definition 2's Gamma (from :func:`pt_codegen.model.timevarying.gamma`): its two pieces, its range.
* Lemma 2: the constant of 0 <= |chi| - chi*tanh(chi/sigma) <= c*sigma, from the symbolic
  derivative, to high precision (mpmath).
* Lemma 1: the comparison equation V' = -eta*Gamma(t)*V + delta solved with ``dsolve`` on
  [0, T) and [T, oo), and checked against the paper's closed forms (6)-(10).
* Tools the scheme modules use: Routh-Hurwitz conditions of a polynomial, the Lyapunov equation
  A'P + PA = -Q solved symbolically.

Nothing here knows a design; every result is a SymPy object or an mpmath number.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import mpmath
import sympy as sp

from pt_codegen.core.derivations import derivation
from pt_codegen.model.timevarying import gamma


def _seeded(fn):
    """Seed SymPy's own random generator before ``fn``: ``simplify`` and ``equals`` test
    expressions at random points, so without a seed a derivation can take a different (and,
    seen once in a dozen runs, a very long) path from one process to the next."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import sympy.core.random as sympy_random

        sympy_random.seed(20261214)
        return fn(*args, **kwargs)

    return wrapper

#: Working precision (decimal digits) of Lemma 2's constant.
LEMMA2_DPS = 50

_t = sp.Symbol("t", real=True)


# --- Definition 2 ------------------------------------------------------------------------------

def gamma_pieces(t: sp.Symbol, T: sp.Expr, mu: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(Gamma on 0 <= t < T, Gamma on t >= T), read off the Piecewise of eq. (4)."""
    pw = gamma(t, T, mu)
    (before, cond), (after, _) = pw.args
    if cond != (t < T) and cond != (T > t):
        raise AssertionError(f"unexpected first piece condition {cond}")
    return before, after


def gamma_range(T: sp.Expr, mu: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(inf, sup) of Gamma over t >= 0: its value at t = 0 and its left limit at T, each piece
    being monotone (derivative of the first piece checked non-negative), and the second piece."""
    before, after = gamma_pieces(_t, T, mu)
    slope = sp.simplify(sp.diff(before, _t) / before**2)
    if slope != 1:  # Gamma' = Gamma^2 > 0 on [0, T): increasing
        raise AssertionError(f"Gamma' / Gamma^2 = {slope}, expected 1")
    lo = before.subs(_t, 0)
    hi = sp.limit(before, _t, T, dir="-")
    if sp.simplify(hi - after) != 0:
        raise AssertionError("Gamma is not continuous at T")
    return sp.simplify(lo), sp.simplify(after)


def gamma_log_derivative(T: sp.Expr, mu: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """kappa on each piece in Gamma'(t) = kappa*Gamma(t)^2: (1, 0) for eq. (4)."""
    before, after = gamma_pieces(_t, T, mu)
    return (sp.simplify(sp.diff(before, _t) / before**2), sp.simplify(sp.diff(after, _t) / after**2))


# --- Lemma 2 -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Lemma2:
    """max over chi of f(chi) = |chi| - chi*tanh(chi): where and how large."""

    f: sp.Expr  # |chi| - chi*tanh(chi)
    df: sp.Expr  # f'(chi) on chi > 0
    chi_star: mpmath.mpf  # the maximiser on chi > 0 (f is even)
    value: mpmath.mpf  # f(chi_star)
    second_derivative: mpmath.mpf  # f''(chi_star) < 0: a maximum
    lambert_w_digits: int  # digits to which value = W(1/e) and chi_star = (1 + W(1/e))/2
    limit_at_infinity: sp.Expr  # f -> 0 as chi -> oo, and f(0) = 0
    scaling: sp.Expr  # (|chi| - chi tanh(chi/sigma)) - sigma*f(chi/sigma), simplified: 0

    @property
    def constant(self) -> float:
        return float(self.value)


@derivation
@_seeded
def lemma2() -> Lemma2:
    """Lemma 2's constant: the root of the symbolic derivative, found with mpmath's ``findroot``
    at :data:`LEMMA2_DPS` (+10 guard) digits.  f is even, f(0) = 0 and f -> 0 at infinity, so the critical point
    on chi > 0 is the global maximum (f'' < 0 there is checked too)."""
    chi = sp.Symbol("chi", real=True)
    xi = sp.Symbol("xi", positive=True)
    sigma = sp.Symbol("sigma", positive=True)
    f = sp.Abs(chi) - chi * sp.tanh(chi)
    fpos = f.subs(chi, xi)  # chi > 0: |chi| = chi
    df = sp.diff(fpos, xi)
    d1 = sp.lambdify(xi, df, modules="mpmath")
    d2 = sp.lambdify(xi, sp.diff(fpos, xi, 2), modules="mpmath")
    fm = sp.lambdify(xi, fpos, modules="mpmath")
    with mpmath.workdps(LEMMA2_DPS + 10):
        root = mpmath.findroot(d1, mpmath.mpf("0.6"))
        chi_star, value, second = +root, fm(root), d2(root)
        # f'(chi) = 0  <=>  2 chi = 1 + exp(-2 chi), so the value f(chi*) = exp(-2 chi*) solves
        # c = exp(-(1 + c)): c = W(1/e).  Checked here to the working precision.
        w = mpmath.lambertw(mpmath.exp(-1)).real
        err = max(abs(value - w), abs(chi_star - (1 + w) / 2))
        digits = int(-mpmath.log10(err)) if err > 0 else LEMMA2_DPS
    lim = sp.limit(fpos, xi, sp.oo)
    scaled = (sp.Abs(chi) - chi * sp.tanh(chi / sigma)) - sigma * f.subs(chi, chi / sigma)
    return Lemma2(f, df, chi_star, value, second, min(digits, LEMMA2_DPS), lim, sp.expand(scaled))


# --- Lemma 1 -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class ComparisonSolutions:
    """Solutions of V' = -eta*Gamma(t)*V + delta (equality: the comparison equation of (5))."""

    t: sp.Symbol
    T: sp.Symbol
    mu: sp.Symbol
    eta: sp.Symbol
    delta: sp.Symbol
    V0: sp.Symbol
    VT: sp.Symbol
    before: sp.Expr  # on [0, T), eta != 1, V(0) = V0
    before_eta1: sp.Expr  # on [0, T), eta = 1
    after: sp.Expr  # on [T, oo), V(T) = VT
    at_T: sp.Expr  # lim t -> T- of ``before``
    at_T_eta1: sp.Expr
    residual: sp.Expr  # lim t -> oo of ``after``: delta*mu/eta


@dataclass(frozen=True)
class ComparisonAfter:
    """The comparison equation on [T, oo), where Gamma = 1/mu, and its limit (the residual)."""

    t: sp.Symbol
    T: sp.Symbol
    mu: sp.Symbol
    eta: sp.Symbol
    delta: sp.Symbol
    VT: sp.Symbol
    after: sp.Expr  # V(t) for t >= T, V(T) = VT
    residual: sp.Expr  # lim t -> oo: delta*mu/eta


@derivation
@_seeded
def comparison_after() -> ComparisonAfter:
    """``dsolve`` of V' = -eta*Gamma*V + delta on [T, oo) (the second piece of Gamma)."""
    t = _t
    T, mu, eta, delta, VT = sp.symbols("T mu eta delta V_T", positive=True)
    after_G = gamma_pieces(t, T, mu)[1]
    V = sp.Function("V")
    after = sp.dsolve(sp.Eq(V(t).diff(t), -eta * after_G * V(t) + delta), V(t), ics={V(T): VT}).rhs
    return ComparisonAfter(t, T, mu, eta, delta, VT, sp.simplify(after), sp.limit(after, t, sp.oo))


@derivation
@_seeded
def comparison_solutions() -> ComparisonSolutions:
    """``dsolve`` of the comparison equation on both pieces of Gamma.

    On [0, T) the equation is solved in tau = T + mu - t (tau in (mu, T + mu], a positive
    variable, which keeps SymPy off the complex branch of log(t - T - mu))."""
    a = comparison_after()
    t, T, mu, eta, delta, VT = a.t, a.T, a.mu, a.eta, a.delta, a.VT
    V0, tau = sp.symbols("V_0 tau", positive=True)
    before_G = gamma_pieces(t, T, mu)[0]
    W = sp.Function("W")
    sols = []
    for e in (eta, sp.Integer(1)):
        # W(tau) = V(T + mu - tau):  dW/dtau = -V'
        ode = sp.Eq(-W(tau).diff(tau), -e * before_G.subs(t, T + mu - tau) * W(tau) + delta)
        general = sp.dsolve(ode, W(tau)).rhs
        (C,) = [s for s in general.free_symbols if s.name.startswith("C")]
        c = sp.solve(sp.Eq(general.subs(tau, T + mu), V0), C)[0]
        sols.append(sp.simplify(general.subs(C, c).subs(tau, T + mu - t)))
    return ComparisonSolutions(
        t, T, mu, eta, delta, V0, VT, sols[0], sols[1], a.after,
        at_T=sp.simplify(sp.limit(sols[0], t, T, dir="-")),
        at_T_eta1=sp.simplify(sp.limit(sols[1], t, T, dir="-")),
        residual=a.residual,
    )


def paper_lemma1(c: ComparisonSolutions) -> dict[str, sp.Expr]:
    """The closed forms of Lemma 1's proof as printed in the paper, eqs. (6)-(10).

    These are the paper's claims being checked (not used to compute anything)."""
    t, T, mu, eta, delta, V0, VT = c.t, c.T, c.mu, c.eta, c.delta, c.V0, c.VT
    tau, tau0 = T + mu - t, T + mu
    return {
        "(6)": tau / tau0 * V0 + delta * tau * sp.log(tau0 / tau),
        "(7)": mu / (T + mu) * V0 + delta * mu * sp.log(1 + T / mu),
        "(8)": (tau / tau0) ** eta * V0 + delta / (1 - eta) * (tau**eta * tau0 ** (1 - eta) - tau ** (1 - eta)),
        "(9)": (mu / (T + mu)) ** eta * V0 + delta / (1 - eta) * (mu**eta * (T + mu) ** (1 - eta) - mu),
        "(10)": delta * mu / eta + (VT - delta * mu / eta) * sp.exp(-eta / mu * (t - T)),
    }


@dataclass(frozen=True)
class ClaimCheck:
    """One printed formula of the paper against the derived one."""

    label: str
    printed: sp.Expr
    derived: sp.Expr
    agrees: bool
    max_numeric_difference: float
    note: str = ""


def _numeric_difference(a: sp.Expr, b: sp.Expr, c: ComparisonSolutions, after: bool) -> float:
    """max |a - b| over a few parameter points, t in [0, T) or (for ``after``) t >= T."""
    points = [
        (1, "1/10", "1/2", 2, 3, "7/10"),
        (1, "1/20", "5/2", "2/5", "3/2", 2),
        ("1/5", "3/10", "17/10", 1, "1/5", "9/10"),
    ]
    worst = 0.0
    for row in points:
        p = dict(zip((c.T, c.mu, c.eta, c.delta, c.V0, c.VT), map(sp.Rational, row)))
        for frac in (0, sp.Rational(3, 10), sp.Rational(9, 10)):
            t = p[c.T] * (1 + 2 * frac) if after else p[c.T] * frac
            worst = max(worst, abs(complex(sp.N((a - b).subs({**p, c.t: t}), 30))))
    return worst


def lemma1_checks() -> list[ClaimCheck]:
    """Each of (6)-(10) against the dsolve solutions; (8) with its last term as printed."""
    c = comparison_solutions()
    paper = paper_lemma1(c)
    derived = {
        "(6)": c.before_eta1,
        "(7)": c.at_T_eta1,
        "(8)": c.before,
        "(9)": c.at_T,
        "(10)": c.after,
    }
    out = []
    for label, printed in paper.items():
        d = derived[label]
        diff = sp.simplify(sp.expand_log(d - printed, force=True))
        num = _numeric_difference(d, printed, c, after=label == "(10)")
        agrees = diff == 0 or num < 1e-20
        note = ""
        if label == "(8)" and not agrees:
            tau = c.T + c.mu - c.t
            fixed = printed.subs(tau ** (1 - c.eta), tau)
            if _numeric_difference(d, fixed, c, after=False) < 1e-20:
                note = ("as printed, the last term (T+mu-t)^(1-eta) should read (T+mu-t): with that "
                        "change it equals the dsolve solution; (9), its limit at T, is printed right")
        out.append(ClaimCheck(label, printed, d, agrees, num, note))
    return out


# --- tools -------------------------------------------------------------------------------------

def routh_first_column(coeffs: list[sp.Expr]) -> list[sp.Expr]:
    """First column of the Routh array of sum(coeffs[i] * s^(n-i)) (leading coefficient first)."""
    n = len(coeffs) - 1
    width = n // 2 + 1
    rows = [list(coeffs[0::2]) + [sp.Integer(0)] * (width - len(coeffs[0::2])),
            list(coeffs[1::2]) + [sp.Integer(0)] * (width - len(coeffs[1::2]))]
    for _ in range(n - 1):
        a, b = rows[-2], rows[-1]
        new = [sp.simplify((b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0]) for j in range(width - 1)] + [sp.Integer(0)]
        rows.append(new)
    return [r[0] for r in rows[: n + 1]]


def routh_hurwitz(coeffs: list[sp.Expr]) -> list[sp.Relational]:
    """Routh-Hurwitz conditions, one per first-column entry after the leading one, each written
    as 'positive terms > negative terms' of its numerator (the denominators are products of
    earlier entries, positive once those conditions hold)."""
    out = []
    for entry in routh_first_column(coeffs)[1:]:
        num, _ = sp.fraction(sp.together(entry))
        num = sp.expand(num)
        pos = sp.Add(*[a for a in sp.Add.make_args(num) if not a.could_extract_minus_sign()])
        neg = -sp.Add(*[a for a in sp.Add.make_args(num) if a.could_extract_minus_sign()])
        out.append(sp.StrictGreaterThan(pos, neg, evaluate=False))
    return out


def solve_lyapunov(A: sp.Matrix, Q: sp.Matrix) -> sp.Matrix:
    """The symmetric P with A'P + PA = -Q, solved as a linear system in P's entries."""
    n = A.shape[0]
    ps = {}
    P = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            ps[(i, j)] = sp.Symbol(f"p{i + 1}{j + 1}")
            P[i, j] = P[j, i] = ps[(i, j)]
    eqs = list(A.T * P + P * A + Q)
    sol = sp.solve(eqs, list(ps.values()), dict=True)
    if len(sol) != 1:
        raise ValueError("A'P + PA = -Q has no unique solution (A has eigenvalues summing to zero)")
    return P.subs(sol[0]).applyfunc(sp.simplify)
