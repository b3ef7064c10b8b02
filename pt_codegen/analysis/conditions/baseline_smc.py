"""The baselines' closed-loop sliding dynamics, derived from the scheme modules' own statements.

The scheme's ``controller`` is built with a :class:`~pt_codegen.ir.statements.LetBuilder` and its statements
are inlined (nothing is retyped).  Along the plant :func:`pt_codegen.model.plant.plant_rhs` with the
command u_raw substituted, the sliding variable s (the statement named ``s``) is differentiated
in time with x1(t), x2 = x1'(t), xd(t) functions of time and d_hat = d - dtilde.  The result is
compared with the form the paper's Lyapunov argument uses: (40)-(41) s_p' = dtilde - k3*Theta*s_p
- k4*sign(s_p) and (43) s_c' = dtilde - k5*s_c - k6*sign(s_c).

Time-varying gains are ``Piecewise`` in t (:mod:`pt_codegen.model.timevarying`); a *phase* selects one
branch of every Piecewise (e.g. branch 0 of Theta is the uncapped T2/(T2 - t), the last branch is
the constant 1 for t >= T2), so Theta' is the derivative of the same branch.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType, SimpleNamespace

import sympy as sp

from pt_codegen.ir.statements import Assignment, LetBuilder
from pt_codegen.model.plant import plant_rhs

T = sp.Symbol("t", real=True)
#: the sliding variable as the controller computes it with v = xh2 (estimated velocity)
SHAT = sp.Symbol("s_hat", real=True)


def inline(body) -> dict[str, sp.Expr]:
    """name -> expression with every earlier statement substituted (straight-line bodies only)."""
    env: dict[sp.Symbol, sp.Expr] = {}
    out: dict[str, sp.Expr] = {}
    for st in body:
        if not isinstance(st, Assignment):
            raise ValueError(f"cannot inline a {type(st).__name__}: the controller is expected to be straight-line")
        expr = st.expr.xreplace(env)
        env[st.target] = expr
        out[str(st.target)] = expr
    return out


def controller_expressions(scheme: ModuleType, y, x2, dhat, xd, xd_dot, xd_ddot, t=T) -> dict[str, sp.Expr]:
    """The scheme's controller statements (``s``, ``u_raw``, ...), inlined, for the given signals."""
    lb = LetBuilder()
    scheme.controller(lb, scheme.symbols(), t, y, x2, dhat, xd, xd_dot, xd_ddot)
    return inline(lb.body)


def select_branch(expr: sp.Expr, index: int) -> sp.Expr:
    """Every Piecewise in ``expr`` replaced by the expression of its branch ``index`` (-1: last)."""
    return expr.replace(lambda e: isinstance(e, sp.Piecewise), lambda e: e.args[index].expr)


@dataclass(frozen=True)
class SlidingIdentity:
    """s' along the closed loop, in one phase of the time-varying gains."""

    phase: str
    s: sp.Expr  # the controller's s in functions of time
    sdot: sp.Expr  # d/dt s along plant_rhs with u_raw
    expected: sp.Expr  # the paper's right-hand side, written in s and dtilde
    difference: sp.Expr  # simplify(sdot - expected): 0 when the identity holds
    F: sp.Expr  # expected with s as a plain symbol: sdot = F(s, dtilde, t)

    @property
    def holds(self) -> bool:
        return self.difference == 0


def signals() -> SimpleNamespace:
    """Functions of time and plain symbols the derivation is written in."""
    f = {n: sp.Function(n, real=True)(T) for n in ("x1", "xd", "d", "dtilde", "x2tilde")}
    f["S"] = sp.Symbol("s", real=True)
    f["Dt"] = sp.Symbol("dtilde", real=True)
    return SimpleNamespace(**f)


def sliding_identity(scheme: ModuleType, phase: str, branch: int | None,
                     expected_of, estimated: bool = False) -> SlidingIdentity:
    """Derive s' for ``scheme`` in a phase (``branch`` of every Piecewise, None: no Piecewise) and
    compare with ``expected_of(P, s, dtilde, t)`` (the paper's form, in plain s and dtilde).

    ``estimated``: the controller sees x2 - x2tilde(t) (v = xh2) while the plant moves with x2;
    the difference then is the estimated-velocity residual R (s the *true* sliding variable)."""
    P = scheme.symbols()
    q = signals()
    x2 = sp.diff(q.x1, T)
    seen = x2 - q.x2tilde if estimated else x2
    ex = controller_expressions(scheme, q.x1, seen, q.d - q.dtilde, q.xd, sp.diff(q.xd, T), sp.diff(q.xd, T, 2))
    true = controller_expressions(scheme, q.x1, x2, q.d - q.dtilde, q.xd, sp.diff(q.xd, T), sp.diff(q.xd, T, 2))
    pick = (lambda e: e) if branch is None else (lambda e: select_branch(e, branch))
    s = pick(true["s"])
    u = pick(ex["u_raw"])
    _, x2dot = plant_rhs(q.x1, x2, u, q.d, P.a0, P.a1, P.b0)
    sdot = sp.diff(s, T).subs(sp.Derivative(q.x1, (T, 2)), x2dot)
    F = expected_of(P, q.S, q.Dt, T)
    F = F if branch is None else select_branch(F, branch)
    expected = F.subs({q.S: s, q.Dt: q.dtilde})
    diff = sp.expand(sdot - expected)
    if estimated:  # name the two sign terms so that simplify does not expand them into cases
        s_seen = pick(ex["s"])

        def name_sign(e: sp.Expr) -> sp.Expr:
            arg = e.args[0]
            if sp.expand(arg - s) == 0:
                return sp.sign(q.S)
            if sp.expand(arg - s_seen) == 0:
                return sp.sign(SHAT)
            return e

        diff = sp.collect(sp.expand(diff.replace(lambda e: isinstance(e, sp.sign), name_sign)), q.x2tilde)
    else:
        diff = sp.simplify(diff)
    return SlidingIdentity(phase, s, sdot, expected, diff, F)


def reaching_form(F: sp.Expr, S: sp.Symbol) -> sp.Expr:
    """V' = s*s' for V = s^2/2, expanded, with s*sign(s) = |s|."""
    return sp.expand(S * F).subs(S * sp.sign(S), sp.Abs(S))


def sampled_s(scheme: ModuleType, design) -> "callable":
    """Numeric s(t, x1, x2, xd, xd_dot) from the scheme's controller statements with the design's
    values (the true velocity x2 is passed: s of the plant state, not of the estimate)."""
    P = scheme.symbols()
    t, x1, x2, xd, v = sp.symbols("t x1 x2 xd xd_dot", real=True)
    ex = controller_expressions(scheme, x1, x2, sp.Symbol("dhat", real=True), xd, v, sp.Symbol("xd_ddot", real=True), t)
    pars = {getattr(P, k): design.param(k) for k in vars(P)}
    return sp.lambdify((t, x1, x2, xd, v), ex["s"].xreplace(pars), modules="numpy")
