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

import functools
from dataclasses import dataclass
from types import ModuleType, SimpleNamespace

import sympy as sp

from pt_codegen.model.timevarying import gamma
from pt_codegen.analysis.lyapunov import comparison_after, gamma_pieces, gamma_range, lemma2
from pt_codegen.model.plant import plant_rhs


#: Lemma 2's constant as a symbol in the derived forms; its value is :func:`lemma2_value`.
C_STAR = sp.Symbol("c^*", positive=True)


def lemma2_value() -> dict[sp.Symbol, sp.Float]:
    """{C_STAR: c*} at 30 digits, to substitute before evaluating a derived form."""
    return {C_STAR: sp.Float(str(lemma2().value), 30)}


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
    delta_s: sp.Expr
    delta_s_rest: sp.Expr  # the bounded part G2*k2*(|s| - s tanh(s/k0)) before Lemma 2
    lemma2_residue: sp.Expr  # delta_s_rest/(G2 k2 k0) - f(s/k0): 0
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


def _closed_loop_sdot(scheme: ModuleType, seen_velocity: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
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


@functools.lru_cache(maxsize=None)
def sliding_derivation(scheme: ModuleType) -> SlidingDerivation:
    """(28), (29), (31)-(37) and the sampled scalar-loop bound, all derived (see module doc)."""
    P = scheme.symbols()
    q = signal_symbols()
    sdot_m, s_true = _closed_loop_sdot(scheme, q.x2)
    if sdot_m.has(sp.Symbol("dddGamma2", real=True)):
        raise AssertionError("s' depends on Gamma2''': the surface is not of relative degree one")
    # change of variables x2 -> s (s is affine in x2 with coefficient Gamma2 > 0), d -> d_hat + dtilde
    (x2_of_s,) = sp.solve(sp.Eq(s_true, q.S), q.x2)
    F = sp.factor_terms(sp.expand(sdot_m.subs(q.x2, x2_of_s).subs(q.d, q.dhat + q.dtilde)))
    extra = F.free_symbols - {q.S, q.dtilde, q.G2, P.k0, P.k1, P.k2}
    if extra:
        raise AssertionError(f"closed-loop s' still depends on {extra}")
    sdot_e, s_est = _closed_loop_sdot(scheme, q.xh2)
    F_true = F.subs({q.S: s_true, q.dtilde: q.d - q.dhat})
    residual = sp.expand(sdot_e - F_true)

    # (29): V_s = s^2/2, V_s' = s*F.  The part quadratic in s without dtilde and tanh gives eta_s;
    # the rest is linear in dtilde; with |dtilde| <= k2 it is at most G2*k2*(|s| - s*tanh(s/k0)).
    Vdot = sp.expand(q.S * F)
    quad = sp.Add(*[a for a in sp.Add.make_args(Vdot) if not a.has(q.dtilde) and not a.has(sp.tanh)])
    eta_s = sp.simplify(-quad / (q.G2 * q.S**2 / 2))
    rest = sp.expand(Vdot - quad)
    coef = sp.diff(rest, q.dtilde)
    if sp.diff(coef, q.dtilde) != 0:
        raise AssertionError("V_s' is not linear in dtilde")
    rest_bound = sp.factor_terms(rest.subs(q.dtilde, 0) + sp.Abs(coef).subs(sp.Abs(q.G2), q.G2) * P.k2)
    xi = sp.Symbol("xi", real=True)
    L2 = lemma2()
    k0p = sp.Symbol("k0", positive=True)
    residue = sp.expand(sp.expand(rest_bound.subs(q.S, P.k0 * xi) / (q.G2 * P.k2 * P.k0) - L2.f.subs(sp.Symbol("chi", real=True), xi)).subs(P.k0, k0p))
    tt = sp.Symbol("tau", real=True)
    G2min, G2max = gamma_range(P.T2, P.mu2)
    delta_s = C_STAR * P.k0 * P.k2 * G2max  # C_STAR: Lemma 2's constant, see lemma2_value()
    cs = comparison_after()
    V_res = cs.residual.xreplace({cs.delta: delta_s, cs.eta: eta_s, cs.mu: P.mu2})
    S_floor = sp.sqrt(2 * V_res)

    # (32)-(34): z2 = z1' from the surface (25), V_z1 = z1^2/2, Young on z1*s.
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
    Vz_res = cs.residual.xreplace({cs.delta: delta_z1, cs.eta: eta_z1, cs.mu: P.mu2})
    Z1_floor = sp.simplify(sp.sqrt(2 * Vz_res).subs(eps, eps_max))

    # (35), (37): from z1 = Gamma2*e1 and z2 = z1' after T2 (Gamma2 = 1/mu2, Gamma2' = 0)
    t = sp.Symbol("t", real=True)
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

    # sampled scalar loop: u held over [t_k, t_k + Ts) makes s' = F(s_k) constant there,
    # s_{k+1} = s_k + Ts*F(s_k); linearised at s = 0 (dtilde = 0): multiplier 1 + Ts*F'(0).
    Ts, x = sp.Symbol("Ts", positive=True), sp.Symbol("x", real=True)
    dF0 = sp.diff(F, q.S).subs({q.S: 0, q.dtilde: 0})
    rate = sp.simplify(-dF0)
    mult = 1 + Ts * dF0
    interval = sp.solve_univariate_inequality(sp.Abs(1 - x) < 1, x, relational=False)
    if interval != sp.Interval.open(0, 2):
        raise AssertionError(f"|1 - x| < 1 gave {interval}")
    cond = sp.StrictLessThan(Ts * rate.subs(q.G2, G2max), interval.sup, evaluate=False)
    return SlidingDerivation(
        sdot_measured=sdot_m, F=F, residual_estimated=residual, s_true=s_true, s_est=s_est, Vdot=Vdot,
        eta_s=eta_s, delta_s=delta_s, delta_s_rest=rest_bound, lemma2_residue=residue, S_floor=sp.simplify(S_floor),
        z1dot=z1dot, eta_z1=eta_z1, delta_z1=delta_z1, eps_z_max=eps_max, Z1_floor=Z1_floor, E1=E1, E2=E2,
        e2_after_T2=e2_after, lin_rate=rate, sampled_multiplier=mult, sampled_condition=cond, eps_z=eps, Ts=Ts,
        G2max=G2max,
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
        "(29) delta_s": sp.Float("0.2785") * P.k0 * P.k2 / P.mu2,
        "(32)": -P.c1 * z1 - P.c2 * q.G2 * z1 + q.S,
        "(33) eta_z1": 2 * P.c2,
        "(35)": P.mu2 * Zb,
        "(37)": P.mu2 * Sb + (P.c1 * P.mu2 + P.c2) * Zb,
    }
