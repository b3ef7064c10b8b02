"""Symbolic checks of the design's definitions against the paper's closed forms."""
from __future__ import annotations

import sympy as sp

from pt_codegen.model.timevarying import gamma, gamma_derivative
from pt_codegen.ir.statements import LetBuilder, inline
from pt_codegen.model.plant import plant_rhs
from pt_codegen.model.schemes import pteso_ptsmc as scheme


def test_gamma_derivatives_match_definition_2():
    """d^l Gamma/dt^l from SymPy equals (4)'s l!/(T+mu-t)^(l+1) on [0,T) and 0 after: exact."""
    t, T, mu = sp.symbols("t T mu", positive=True)
    for order in (1, 2, 3):
        d = gamma_derivative(t, T, mu, order)
        before = d.args[0][0]
        assert sp.simplify(before - sp.factorial(order) / (T + mu - t) ** (order + 1)) == 0
        assert d.args[1][0] == 0
    g = gamma(t, T, mu)
    assert g.subs(t, T + 1) == 1 / mu
    assert sp.simplify(g.subs(t, 0) - 1 / (T + mu)) == 0


def test_z2_is_derivative_of_z1():
    """z2 = d/dt(Gamma2*e1) = Gamma2'*e1 + Gamma2*e2 with e1' = e2 (24): exact."""
    P = scheme.symbols()
    t = sp.Symbol("t", real=True)
    G2, e1, z1, z2, s = scheme.surface_functions(P, t)
    assert sp.simplify(z2 - (sp.diff(G2, t) * e1 + G2 * sp.diff(e1, t))) == 0
    assert sp.simplify(s - (z2 + P.c1 * z1 + P.c2 * G2 * z1)) == 0


def test_control_law_26_gives_sliding_dynamics_28():
    """(26) substituted into ds/dt along (2) gives exactly (28): s' = Gamma2*(d~ - k1 s - k2 tanh(s/k0)).

    Proof over abstract functions Gamma2(t), x1(t), xd(t) (so it holds in both phases of
    Gamma2), with measured velocity x2 = x1' and d_hat = d - d~.  Exact (simplify to 0).
    """
    P = scheme.symbols()
    t = sp.Symbol("t", real=True)
    d, dtil = sp.symbols("d dtilde", real=True)
    x1, xd, G2 = sp.Function("x1")(t), sp.Function("xd")(t), sp.Function("Gamma2")(t)
    e1 = x1 - xd
    e2 = sp.diff(e1, t)
    z1 = G2 * e1
    z2 = sp.diff(z1, t)
    s = scheme.sliding_surface(P, z1, z2, G2)
    u = scheme.control_law(P, x1, sp.diff(x1, t), d - dtil, sp.diff(xd, t, 2), e1, e2, z1, z2, s,
                           G2, sp.diff(G2, t), sp.diff(G2, t, 2))
    _, x2dot = plant_rhs(x1, sp.diff(x1, t), u, d, P.a0, P.a1, P.b0)
    sdot = sp.diff(s, t).subs(sp.Derivative(x1, (t, 2)), x2dot)
    expected = G2 * (dtil - P.k1 * s - P.k2 * sp.tanh(s / P.k0))
    assert sp.simplify(sp.expand(sdot - expected)) == 0


def test_controller_statements_equal_law_26():
    """The named statements the code generator prints (Gamma2 ... u_raw), inlined, equal (26)
    written over the same symbols: exact."""
    P = scheme.symbols()
    names = ("t", "y", "v", "dhat", "xd", "xd_dot", "xd_ddot")
    t, y, v, dhat, xd, xdd, xddd = sp.symbols(names, real=True)
    lb = LetBuilder()
    u_raw = scheme.controller(lb, P, t, y, v, dhat, xd, xdd, xddd)
    env = inline(lb.body)  # the phase branch of Gamma2 becomes a Piecewise over t < T2
    G2 = gamma(t, P.T2, P.mu2)
    dG2, ddG2 = sp.diff(G2, t), sp.diff(G2, t, 2)
    e1, e2 = y - xd, v - xdd
    z1 = G2 * e1
    z2 = dG2 * e1 + G2 * e2
    s = z2 + P.c1 * z1 + P.c2 * G2 * z1
    law = scheme.control_law(P, y, v, dhat, xddd, e1, e2, z1, z2, s, G2, dG2, ddG2)
    for tv in (sp.Rational(1, 100), sp.Rational(1, 2)):  # both phases of Gamma2 (T2 = 1/10)
        vals = {t: tv, P.T2: sp.Rational(1, 10), P.mu2: sp.Rational(1, 100)}
        assert sp.simplify((env[u_raw] - law).subs(vals)) == 0


def test_observer_error_dynamics_measured_velocity():
    """With v = x2 the PTESO error xt = x - xh obeys xt' = A(rho) xt + e3 d' with
    A = [[-l1 rho, 1, 0], [-l2 rho^2, 0, 1], [-l3 rho^3, 0, 0]] (paper-notes sec. 2): exact."""
    P = scheme.symbols()
    x1, x2, x3, u, rho, dd = sp.symbols("x1 x2 x3 u rho ddot", real=True)
    xt = sp.symbols("xt1:4", real=True)
    xh = [x1 - xt[0], x2 - xt[1], x3 - xt[2]]
    f_obs = scheme.observer_rhs(P, xh, x1, x2, u, rho)
    f1, f2 = plant_rhs(x1, x2, u, x3, P.a0, P.a1, P.b0)
    err = sp.Matrix([f1, f2, dd]) - sp.Matrix(f_obs)
    A = sp.Matrix([[-P.l1 * rho, 1, 0], [-P.l2 * rho**2, 0, 1], [-P.l3 * rho**3, 0, 0]])
    assert sp.simplify(err - (A * sp.Matrix(xt) + sp.Matrix([0, 0, dd]))) == sp.zeros(3, 1)
