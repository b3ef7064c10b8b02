"""The PTSMC's closed loop along the plant: s' with the scheme's control law substituted, and
(28), s' as a function of s and dtilde = d - d_hat alone.

This is model, not analysis: the sampled-data law (:mod:`pt_codegen.model.schemes.sampled_law`)
discretizes (28), and the Lyapunov conditions (:mod:`pt_codegen.analysis.conditions.ptsmc`)
bound it.  Both read it from here.  s' is obtained by differentiating the scheme's s (its
``surface_functions``) along :func:`pt_codegen.model.plant.plant_rhs` with the scheme's
``control_law``, then changing variables from x2 to s.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType, SimpleNamespace

import sympy as sp

from pt_codegen.core.derivations import derivation
from pt_codegen.model.plant import plant_rhs


def signal_symbols() -> SimpleNamespace:
    """Sampled signals the derivation is written in."""
    names = "x1 x2 xh2 d dhat xd xd_dot xd_ddot G2 dG2 ddG2 S dtilde Z1bar Sbar".split()
    out = {n: sp.Symbol(n, real=True) for n in names}
    out["G2"] = sp.Symbol("Gamma2", positive=True)
    out["dG2"] = sp.Symbol("dGamma2", real=True)
    out["ddG2"] = sp.Symbol("ddGamma2", real=True)
    out["dtilde"] = sp.Symbol("dtilde", real=True)
    out["S"] = sp.Symbol("s", real=True)
    out["Sbar"] = sp.Symbol("Sbar", positive=True)
    return SimpleNamespace(**out)


@dataclass(frozen=True)
class SurfaceSamples:
    """The scheme's e1, z1, z2, s written in sampled signals, for a given velocity signal."""

    e1: sp.Expr
    e2: sp.Expr
    z1: sp.Expr
    z2: sp.Expr
    s: sp.Expr


def surface_samples(scheme: ModuleType, velocity_signal: sp.Expr) -> SurfaceSamples:
    """z1, z2, s of (25) from ``surface_functions`` with e1 = x1 - xd, e1' = v - xd'."""
    P = scheme.symbols()
    q = signal_symbols()
    t = sp.Symbol("t", real=True)
    G2f, e1f, z1f, z2f, sf = scheme.surface_functions(P, t)
    e2 = velocity_signal - q.xd_dot
    rep = {sp.Derivative(G2f, (t, 2)): q.ddG2, sp.Derivative(G2f, t): q.dG2, sp.Derivative(e1f, t): e2}

    def samples(expr: sp.Expr) -> sp.Expr:
        return expr.subs(rep).subs({G2f: q.G2, e1f: q.x1 - q.xd})

    return SurfaceSamples(q.x1 - q.xd, e2, samples(z1f), samples(z2f), samples(sf))


def positive_parameters(scheme: ModuleType) -> tuple[dict, dict]:
    """(to, back): substitutions of the scheme's parameter symbols whose spec is > 0 (lower bound
    0, open) by positive symbols of the same name, and back; lets SymPy drop |.| on them."""
    P = scheme.symbols()
    to, back = {}, {}
    for spec in scheme.SPECS:
        if spec.kind == "float" and spec.lo == 0.0 and spec.lo_open:
            pos = sp.Symbol(spec.key, positive=True)
            to[getattr(P, spec.key)] = pos
            back[pos] = getattr(P, spec.key)
    return to, back


def closed_loop_sdot(scheme: ModuleType, seen_velocity: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(s', s as computed by the controller) with the controller seeing ``seen_velocity``."""
    P = scheme.symbols()
    q = signal_symbols()
    t = sp.Symbol("t", real=True)
    ctrl = surface_samples(scheme, seen_velocity)
    u = scheme.control_law(P, q.x1, seen_velocity, q.dhat, q.xd_ddot, ctrl.e1, ctrl.e2, ctrl.z1, ctrl.z2,
                           ctrl.s, q.G2, q.dG2, q.ddG2)
    G2f, e1f, _, _, sf = scheme.surface_functions(P, t)
    x2dot = plant_rhs(q.x1, q.x2, u, q.d, P.a0, P.a1, P.b0)[1]
    rep = {
        sp.Derivative(e1f, (t, 2)): x2dot - q.xd_ddot,  # e1'' = x1'' - xd''
        sp.Derivative(G2f, (t, 3)): sp.Symbol("dddGamma2", real=True),
        sp.Derivative(G2f, (t, 2)): q.ddG2,
        sp.Derivative(G2f, t): q.dG2,
        sp.Derivative(e1f, t): q.x2 - q.xd_dot,  # e1' = x2 - xd' (the true velocity)
    }
    sdot = sp.diff(sf, t).subs(rep).subs({G2f: q.G2, e1f: q.x1 - q.xd})
    return sp.expand(sdot), ctrl.s


@derivation
def sliding_dynamics(scheme: ModuleType) -> tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr, sp.Expr]:
    """(s' measured, s with the true x2, F of (28), residual with estimated velocity, s with xh2).

    F is s' after the change of variables x2 -> s (s is affine in x2 with coefficient
    Gamma2 > 0) and d -> d_hat + dtilde; it must depend on s, dtilde, Gamma2 and the gains only."""
    P = scheme.symbols()
    q = signal_symbols()
    sdot_m, s_true = closed_loop_sdot(scheme, q.x2)
    if sdot_m.has(sp.Symbol("dddGamma2", real=True)):
        raise AssertionError("s' depends on Gamma2''': the surface is not of relative degree one")
    (x2_of_s,) = sp.solve(sp.Eq(s_true, q.S), q.x2)
    F = sp.factor_terms(sp.expand(sdot_m.subs(q.x2, x2_of_s).subs(q.d, q.dhat + q.dtilde)))
    extra = F.free_symbols - {q.S, q.dtilde, q.G2, P.k0, P.k1, P.k2}
    if extra:
        raise AssertionError(f"closed-loop s' still depends on {extra}")
    sdot_e, s_est = closed_loop_sdot(scheme, q.xh2)
    F_true = F.subs({q.S: s_true, q.dtilde: q.d - q.dhat})
    return sdot_m, s_true, F, sp.expand(sdot_e - F_true), s_est
