"""The PTSMC's closed-loop sliding dynamics (28), the Lyapunov bound (29) and the residual radii
S (31), Z1 (34), E1 (35), E2 (37), derived from the scheme's ``surface_functions``,
``sliding_surface`` and ``control_law`` and :func:`pt_codegen.model.plant.plant_rhs`.

(28) is obtained by differentiating the scheme's s along the plant with the scheme's control law
substituted, then changing variables from x2 to s: the result is a function of s and
dtilde = d - d_hat alone.  With estimated velocity (the controller sees xh2 in place of x2) the
same computation leaves a residual R; (28) then holds with dtilde replaced by
dtilde_eff = dtilde + R/Gamma2.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import sympy as sp

from pt_codegen.core.derivations import derivation
from pt_codegen.model.timevarying import gamma
from pt_codegen.analysis.lyapunov import comparison_after, gamma_pieces, gamma_range, lemma2
from pt_codegen.model.sliding import (  # noqa: F401 (re-exported: the derivation's vocabulary)
    SurfaceSamples, closed_loop_sdot, positive_parameters, signal_symbols, sliding_dynamics, surface_samples,
)


#: Lemma 2's constant and its maximiser as symbols in the derived forms; their values are
#: :func:`lemma2_value` (both from :func:`pt_codegen.analysis.lyapunov.lemma2`, the root of f').
C_STAR = sp.Symbol("c^*", positive=True)
CHI_STAR = sp.Symbol("chi^*", positive=True)
#: The constant of Lemma 2 (11) as the paper prints it: a claim the derivation is checked against.
PAPER_C_STAR = "0.2785"


def lemma2_value() -> dict[sp.Symbol, sp.Float]:
    """{C_STAR: c*, CHI_STAR: chi*} at 30 digits, to substitute before evaluating a derived form."""
    L2 = lemma2()
    return {C_STAR: sp.Float(str(L2.value), 30), CHI_STAR: sp.Float(str(L2.chi_star), 30)}


@dataclass(frozen=True)
class SlidingDerivation:
    """Results of differentiating s along the closed loop."""

    sdot_measured: sp.Expr  # s' in sampled signals, measured velocity
    F: sp.Expr  # s' as a function of (s, dtilde, Gamma2): eq. (28)
    residual_estimated: sp.Expr  # s'(estimated velocity) - F(s_true, dtilde)
    s_true: sp.Expr  # s with the true x2
    s_est: sp.Expr  # s as the controller computes it with xh2
    Vdot: sp.Expr  # s*F: the first line of (29)
    eta_s: sp.Expr
    delta_s: sp.Expr  # sup over s and Gamma2 of delta_s_rest: K(sup Gamma2)*sigma*c*
    delta_s_rest: sp.Expr  # the bounded part G2*k2*(|s| - s tanh(s/k0)) before Lemma 2
    lemma2_sigma: sp.Expr  # sigma of the tanh(s/sigma) in delta_s_rest, read off it (k0)
    lemma2_coefficient: sp.Expr  # K in delta_s_rest = K*(|s| - s tanh(s/sigma)), read off it (G2*k2)
    lemma2_residue: sp.Expr  # delta_s_rest(s = sigma*xi)/(K sigma) - f(xi), simplified: 0 (asserted)
    delta_s_argmax: sp.Expr  # the s at which delta_s is attained: sigma*chi*
    S_floor: sp.Expr  # sqrt(2*delta_s*mu2/eta_s): (31) once V_s(T2) is below the residual
    z1dot: sp.Expr  # (32), in s and z1
    eta_z1: sp.Expr
    delta_z1: sp.Expr  # with Young's eps_z
    eps_z_max: sp.Expr  # 2*c1: the admissible eps_z < eps_z_max
    Z1_floor: sp.Expr  # sqrt(2*delta_z1*mu2/eta_z1) at eps_z -> eps_z_max, in Sbar
    E1: sp.Expr  # (35) in Z1
    E2: sp.Expr  # (37) in S and Z1
    e2_after_T2: sp.Expr  # e2 as a combination of s and z1 for t >= T2
    lin_rate: sp.Expr  # -dF/ds at s = 0, dtilde = 0
    sampled_multiplier: sp.Expr  # 1 + Ts*dF/ds: forward-Euler / ZOH of the scalar loop
    sampled_condition: sp.Relational  # |multiplier| < 1 at sup Gamma2, solved for Ts*rate
    eps_z: sp.Symbol
    Ts: sp.Symbol
    G2max: sp.Expr


@dataclass(frozen=True)
class Lemma2Bound:
    """Lemma 2 applied to the bounded part B(s, Gamma2) of V_s' (see :func:`lemma2_bound`)."""

    sigma: sp.Expr
    coefficient: sp.Expr
    residue: sp.Expr
    argmax: sp.Expr
    delta: sp.Expr


def lemma2_bound(scheme: ModuleType, bound: sp.Expr, s: sp.Symbol, G2: sp.Symbol, G2max: sp.Expr) -> Lemma2Bound:
    """delta_s = sup over s and Gamma2 of ``bound`` = K*(|s| - s*tanh(s/sigma)), derived.

    sigma is read off the one tanh in ``bound``, K off its s*tanh(s/sigma) term; the residue
    bound(s = sigma*xi)/(K*sigma) - f(xi), f Lemma 2's |chi| - chi*tanh(chi), must simplify to 0
    (else AssertionError: the derivation changed and Lemma 2 no longer applies as used).  Then
    sup_s bound = K*sigma*c* at s = sigma*chi* (Lemma 2), and K, increasing in Gamma2 (asserted),
    takes its sup at ``G2max``."""
    tanhs = {a for a in bound.atoms(sp.tanh) if a.has(s)}
    if len(tanhs) != 1:
        raise AssertionError(f"Lemma 2 needs one tanh(s/sigma) in the bounded part of V_s', found {sorted(map(str, tanhs))}")
    (th,) = tanhs
    sigma = sp.simplify(s / th.args[0])
    if sigma.has(s):
        raise AssertionError(f"the tanh in the bounded part of V_s' is not tanh(s/sigma): {th}")
    K = sp.factor_terms(-sp.expand(bound).coeff(s * th))
    to_pos, back = positive_parameters(scheme)
    xi = sp.Symbol("xi", real=True)
    f = lemma2().f.subs(sp.Symbol("chi", real=True), xi)
    G2p = sp.Symbol(str(G2), positive=True)
    residue = sp.simplify(sp.expand((bound.subs(s, sigma * xi) / (K * sigma)).subs(to_pos).subs(G2, G2p) - f))
    if residue != 0:
        raise AssertionError(f"Lemma 2 residue of V_s' is {residue}, not 0: the bounded part is not K*(|s| - s tanh(s/sigma))")
    slope = sp.diff(K, G2).subs(to_pos)
    if not (slope.is_positive and sigma.subs(to_pos).is_positive):
        raise AssertionError(f"Lemma 2 bound: K = {K} must increase with Gamma2 and sigma = {sigma} be positive")
    return Lemma2Bound(sigma, K, residue, sigma * CHI_STAR, sp.factor_terms(K.subs(G2, G2max) * sigma * C_STAR))


@dataclass(frozen=True)
class _SlidingBound:
    """(29) and (31): V_s' = s*F split into -eta_s*Gamma2*V_s and a bounded part, and S's floor."""

    Vdot: sp.Expr
    eta_s: sp.Expr
    rest_bound: sp.Expr
    lemma: Lemma2Bound
    S_floor: sp.Expr
    G2max: sp.Expr


def _sliding_bound(scheme: ModuleType, F: sp.Expr) -> _SlidingBound:
    """(29): V_s = s^2/2, V_s' = s*F.  The part quadratic in s without dtilde and tanh gives
    eta_s; the rest is linear in dtilde; with |dtilde| <= k2 it is at most
    G2*k2*(|s| - s*tanh(s/k0)), bounded by Lemma 2.  (31): S = sqrt(2*V_s residual)."""
    P = scheme.symbols()
    q = signal_symbols()
    Vdot = sp.expand(q.S * F)
    quad = sp.Add(*[a for a in sp.Add.make_args(Vdot) if not a.has(q.dtilde) and not a.has(sp.tanh)])
    eta_s = sp.simplify(-quad / (q.G2 * q.S**2 / 2))
    rest = sp.expand(Vdot - quad)
    coef = sp.diff(rest, q.dtilde)
    if sp.diff(coef, q.dtilde) != 0:
        raise AssertionError("V_s' is not linear in dtilde")
    rest_bound = sp.factor_terms(rest.subs(q.dtilde, 0) + sp.Abs(coef).subs(sp.Abs(q.G2), q.G2) * P.k2)
    G2min, G2max = gamma_range(P.T2, P.mu2)
    lem = lemma2_bound(scheme, rest_bound, q.S, q.G2, G2max)
    cs = comparison_after()
    V_res = cs.residual.xreplace({cs.delta: lem.delta, cs.eta: eta_s, cs.mu: P.mu2})
    return _SlidingBound(Vdot, eta_s, rest_bound, lem, sp.simplify(sp.sqrt(2 * V_res)), G2max)


@dataclass(frozen=True)
class _Z1Bound:
    """(32)-(34): z1' in s and z1, its Lyapunov rate and residual, and Z1's floor."""

    z1dot: sp.Expr
    eta_z1: sp.Expr
    delta_z1: sp.Expr
    eps_z: sp.Symbol
    eps_z_max: sp.Expr
    Z1_floor: sp.Expr


def _z1_bound(scheme: ModuleType) -> _Z1Bound:
    """(32)-(34): z2 = z1' from the surface (25), V_z1 = z1^2/2, Young on z1*s with eps_z."""
    P = scheme.symbols()
    q = signal_symbols()
    z1, z2, eps = sp.symbols("z1 z2", real=True) + (sp.Symbol("epsilon_z", positive=True),)
    (z1dot,) = sp.solve(sp.Eq(scheme.sliding_surface(P, z1, z2, q.G2), q.S), z2)
    Vz = sp.expand(z1 * z1dot)
    cross = sp.diff(Vz, q.S)  # coefficient of s: z1
    if sp.simplify(cross - z1) != 0:
        raise AssertionError("z1*z1' is not of the form ... + z1*s")
    sq = sp.expand(sp.diff(Vz.subs(q.S, 0), z1, 2) / 2 + eps / 2)  # coefficient of z1^2 after Young
    gpart = sp.Add(*[a for a in sp.Add.make_args(sq) if a.has(q.G2)])
    cpart = sp.expand(sq - gpart)  # must be <= 0: eps_z <= 2 c1
    (eps_max,) = sp.solve(sp.Eq(cpart, 0), eps)
    eta_z1 = sp.simplify(-2 * gpart / q.G2)
    delta_z1 = q.Sbar**2 / (2 * eps)
    cs = comparison_after()
    Vz_res = cs.residual.xreplace({cs.delta: delta_z1, cs.eta: eta_z1, cs.mu: P.mu2})
    Z1_floor = sp.simplify(sp.sqrt(2 * Vz_res).subs(eps, eps_max))
    return _Z1Bound(z1dot, eta_z1, delta_z1, eps, eps_max, Z1_floor)


def _error_radii(scheme: ModuleType, z1dot: sp.Expr) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(E1 of (35) in Z1, E2 of (37) in S and Z1, e2 after T2 as a combination of s and z1), from
    z1 = Gamma2*e1 and z2 = z1' after T2 (Gamma2 = 1/mu2, Gamma2' = 0)."""
    P = scheme.symbols()
    q = signal_symbols()
    z1, z2 = sp.symbols("z1 z2", real=True)
    t, tt = sp.Symbol("t", real=True), sp.Symbol("tau", real=True)
    G2f, e1f, z1f, z2f, _ = scheme.surface_functions(P, t)
    Zs = sp.Symbol("Z1", positive=True)
    (e1_of_z1,) = sp.solve(sp.Eq(z1f, Zs), e1f)
    G2_after = gamma_pieces(tt, P.T2, P.mu2)[1]
    dG2_after = sp.diff(gamma(tt, P.T2, P.mu2), tt).args[1][0]
    E1 = sp.simplify(e1_of_z1.subs(G2f, G2_after))
    (e2_of,) = sp.solve(sp.Eq(z2f, z2), sp.Derivative(e1f, t))
    e2_after = e2_of.subs(z2, z1dot).subs(sp.Derivative(G2f, t), dG2_after).subs(G2f, G2_after)
    e2_after = sp.expand(e2_after.subs(e1f, z1 / G2_after).subs(q.G2, G2_after))
    Sb, Zb = sp.Symbol("S", positive=True), Zs
    to_pos, back = positive_parameters(scheme)
    E2 = sp.simplify(sum(sp.Abs(sp.diff(e2_after, v)) * b for v, b in ((q.S, Sb), (z1, Zb))).subs(to_pos)).subs(back)
    if sp.simplify(e2_after - sp.diff(e2_after, q.S) * q.S - sp.diff(e2_after, z1) * z1) != 0:
        raise AssertionError("e2 after T2 is not linear in (s, z1)")
    return E1, E2, e2_after


def _sampled_scalar_loop(F: sp.Expr, G2max: sp.Expr) -> tuple[sp.Expr, sp.Expr, sp.Relational, sp.Symbol]:
    """(rate, multiplier, condition, Ts) of the sampled scalar loop: u held over [t_k, t_k + Ts)
    makes s' = F(s_k) constant there, s_{k+1} = s_k + Ts*F(s_k); linearised at s = 0
    (dtilde = 0): multiplier 1 + Ts*F'(0), stable iff Ts*rate at sup Gamma2 < 2."""
    q = signal_symbols()
    Ts, x = sp.Symbol("Ts", positive=True), sp.Symbol("x", real=True)
    dF0 = sp.diff(F, q.S).subs({q.S: 0, q.dtilde: 0})
    rate = sp.simplify(-dF0)
    mult = 1 + Ts * dF0
    interval = sp.solve_univariate_inequality(sp.Abs(1 - x) < 1, x, relational=False)
    if interval != sp.Interval.open(0, 2):
        raise AssertionError(f"|1 - x| < 1 gave {interval}")
    cond = sp.StrictLessThan(Ts * rate.subs(q.G2, G2max), interval.sup, evaluate=False)
    return rate, mult, cond, Ts


@derivation
def sliding_derivation(scheme: ModuleType) -> SlidingDerivation:
    """(28), (29), (31)-(37) and the sampled scalar-loop bound, all derived (see module doc)."""
    sdot_m, s_true, F, residual, s_est = sliding_dynamics(scheme)
    sb = _sliding_bound(scheme, F)
    lem = sb.lemma
    zb = _z1_bound(scheme)
    E1, E2, e2_after = _error_radii(scheme, zb.z1dot)
    rate, mult, cond, Ts = _sampled_scalar_loop(F, sb.G2max)
    return SlidingDerivation(
        sdot_measured=sdot_m, F=F, residual_estimated=residual, s_true=s_true, s_est=s_est, Vdot=sb.Vdot,
        eta_s=sb.eta_s, delta_s=lem.delta, delta_s_rest=sb.rest_bound, lemma2_sigma=lem.sigma,
        lemma2_coefficient=lem.coefficient, lemma2_residue=lem.residue, delta_s_argmax=lem.argmax,
        S_floor=sb.S_floor, z1dot=zb.z1dot, eta_z1=zb.eta_z1, delta_z1=zb.delta_z1, eps_z_max=zb.eps_z_max,
        Z1_floor=zb.Z1_floor, E1=E1, E2=E2, e2_after_T2=e2_after, lin_rate=rate, sampled_multiplier=mult,
        sampled_condition=cond, eps_z=zb.eps_z, Ts=Ts, G2max=sb.G2max,
    )


def paper_sliding(scheme: ModuleType) -> dict[str, sp.Expr]:
    """What the paper prints for (28), (29), (32), (35), (37): the claims being checked."""
    P = scheme.symbols()
    q = signal_symbols()
    z1 = sp.Symbol("z1", real=True)
    Sb, Zb = sp.Symbol("S", positive=True), sp.Symbol("Z1", positive=True)
    return {
        "(28)": q.G2 * (q.dtilde - P.k1 * q.S - P.k2 * sp.tanh(q.S / P.k0)),
        "(29) eta_s": 2 * P.k1,
        "(29) delta_s": sp.Float(PAPER_C_STAR) * P.k0 * P.k2 / P.mu2,
        "(32)": -P.c1 * z1 - P.c2 * q.G2 * z1 + q.S,
        "(33) eta_z1": 2 * P.c2,
        "(35)": P.mu2 * Zb,
        "(37)": P.mu2 * Sb + (P.c1 * P.mu2 + P.c2) * Zb,
    }
