"""The conditions report of the PTESO-based PTSMC (the paper's scheme).

Assembles rows from the derivations in :mod:`.eso_error`, :mod:`.ptsmc` and
:mod:`pt_codegen.analysis.lyapunov` and the sampled-data rows of :mod:`.pteso_ptsmc_sampled`; adds
the design's numbers and, when observations are given, the comparison with simulation.  ``conditions(design, observations, derivations)`` is the function
the registry in :mod:`pt_codegen.analysis.conditions` calls.
"""
from __future__ import annotations

import mpmath
import numpy as np
import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.analysis.lyapunov import comparison_solutions, lemma1_checks, lemma2
from pt_codegen.model.schemes import pteso_ptsmc as scheme
from pt_codegen.analysis.conditions.eso_error import ObserverAnalysis, analyse_observer, residual_after_T1, scenario_d0
from pt_codegen.analysis.conditions._pteso_ptsmc_common import P as _P, gt as _gt, params as _params, value as _f
from pt_codegen.analysis.conditions.model import (AGREES, DIFFERS, FAILS, UNCHECKED, Condition, LambdaMax, LambdaMin, Norm,
                    SupOver, fmt, mstr, status_of)
from pt_codegen.analysis.conditions.observed import Observations
from pt_codegen.analysis.conditions.ptsmc import PAPER_C_STAR, lemma2_value, paper_sliding, positive_parameters, signal_symbols, sliding_derivation
from pt_codegen.analysis.conditions.pteso_ptsmc_sampled import deployed_rows, sampled_rows  # noqa: F401 (deployed_rows: the module's hook, read by conditions.deployed_rows)

G_L2 = "Lemma 2 (tanh bound)"
G_L1 = "Lemma 1 (comparison equation)"
G_OBS = "PTESO: scaled error dynamics and gains"
G_SMC = "PTSMC: sliding dynamics and residual set"

def _mp(x: mpmath.mpf, digits: int = 20) -> str:
    with mpmath.workdps(digits + 5):
        return mpmath.nstr(x, digits)


def _ratio_note(bound: float, observed: float) -> str:
    if not observed > 0:
        return "observed value is zero"
    r = bound / observed
    if r >= 1:
        return f"bound / observed = {fmt(r, 3)}" + (" (too loose to be useful)" if r > 10 else "")
    return f"observed exceeds the bound by a factor {fmt(1 / r, 3)}"


# --- design-independent derivations ------------------------------------------------------------

def lemma_rows() -> list[Condition]:
    """Lemma 2's constant and Lemma 1's closed forms (6)-(10)."""
    L2 = lemma2()
    xi = sp.Symbol("chi", positive=True)
    chi = sp.Symbol("chi", real=True)
    sigma = sp.Symbol("sigma", positive=True)
    rows = [
        Condition(
            "lemma2.constant", G_L2, "max of |chi| - chi*tanh(chi) from the root of its derivative",
            "(11); derived", "derivation",
            sp.Eq(L2.df.subs(sp.Symbol("xi", positive=True), xi), 0),
            (("chi*", _mp(L2.chi_star)), ("c* = f(chi*)", _mp(L2.value)), ("f''(chi*)", _mp(L2.second_derivative, 6)),
             ("f at 0 and oo", f"0, {L2.limit_at_infinity}"), ("paper", PAPER_C_STAR)),
            AGREES if L2.value <= mpmath.mpf(PAPER_C_STAR) and abs(L2.value - mpmath.mpf(PAPER_C_STAR)) < 5e-5 else DIFFERS,
            note=(f"c* = W(1/e) and chi* = (1 + W(1/e))/2 to {L2.lambert_w_digits} digits; the paper's {PAPER_C_STAR} is c* "
                  f"rounded up, so (11) holds as printed. The maximiser is {_mp(L2.chi_star, 4)}, not 1.1997 as paper-notes "
                  "section 3 says"),
        ),
        Condition(
            "lemma2.scaling", G_L2, "scaling to tanh(chi/sigma)", "(11); derived", "derivation",
            sp.Eq(sp.Abs(chi) - chi * sp.tanh(chi / sigma), sigma * L2.f.subs(chi, chi / sigma), evaluate=False),
            (("difference, simplified", str(L2.scaling)),), AGREES if L2.scaling == 0 else DIFFERS,
            note="so max |chi| - chi*tanh(chi/sigma) = c*·sigma",
        ),
    ]
    c = comparison_solutions()
    V = sp.Function("V")
    where = {"(6)": "[0, T), eta = 1", "(7)": "t -> T, eta = 1", "(8)": "[0, T), eta != 1",
             "(9)": "t -> T, eta != 1", "(10)": "[T, oo)"}
    for chk in lemma1_checks():
        lhs = V(c.T) if chk.label in ("(7)", "(9)") else V(c.t)
        rows.append(Condition(
            f"lemma1.{chk.label.strip('()')}", G_L1, f"comparison equation solved on {where[chk.label]}",
            f"{chk.label}; dsolve", "derivation", sp.Eq(lhs, chk.derived),
            (("max |derived - printed|", fmt(chk.max_numeric_difference, 3)),),
            AGREES if chk.agrees else DIFFERS, note=chk.note,
        ))
    rows.append(Condition(
        "lemma1.residual", G_L1, "residual set of (10): V(oo)", "(22), (30); dsolve", "derivation",
        sp.Eq(sp.Limit(V(c.t), c.t, sp.oo), c.residual), (), AGREES if sp.simplify(c.residual - c.delta * c.mu / c.eta) == 0 else DIFFERS,
    ))
    return rows


# --- observer ----------------------------------------------------------------------------------

def _observer_derivation_rows(design: Design, an: ObserverAnalysis) -> list[Condition]:
    """The scaled error dynamics, their characteristic polynomial and its Routh-Hurwitz conditions."""
    err = an.err
    rows: list[Condition] = []
    # paper-notes section 2's A, D (and the -a1 term with estimated velocity): the claims checked
    l1, l2, l3, a1 = _P.l1, _P.l2, _P.l3, _P.a1
    A_note = sp.Matrix([[-l1, 1, 0], [-l2, 0, 1], [-l3, 0, 0]])
    D_note = sp.diag(0, 1, 2)
    R_note = sp.zeros(3, 3) if design.velocity == "measured" else sp.diag(0, -a1, 0)
    ok = err.A == A_note and err.D == D_note and err.R == R_note and err.w == sp.Matrix([0, 0, 1 / err.rho**2])
    xb = sp.MatrixSymbol("xbar", 3, 1)
    rows.append(Condition(
        "observer.error_dynamics", G_OBS, f"scaled error dynamics, {design.velocity} velocity",
        "paper-notes sec. 2; derived from observer_rhs, plant_rhs", "derivation",
        sp.Eq(sp.MatrixSymbol("xbardot", 3, 1), sp.MatAdd(sp.MatMul(err.M, xb), err.w * sp.Symbol("ddot"))),
        (("A", mstr(err.A)), ("D", mstr(err.D)), ("R", mstr(err.R)), ("g", "rho'/rho = kappa*Gamma1")),
        AGREES if ok else DIFFERS,
        note="A, D, R read off xbar' for xbar = diag(1, 1/rho, 1/rho^2)(x - xh); g = rho'/rho",
    ))
    rows.append(Condition(
        "observer.char_poly", G_OBS, "characteristic polynomial of A", "derived; observer_polynomial", "derivation",
        sp.Eq(sp.Function("det")(an.s * sp.Symbol("I") - sp.Symbol("A")), an.char_poly), (),
        AGREES if an.poly_matches_scheme else DIFFERS, note="equals the scheme's observer_polynomial (used by zoh)",
    ))
    for i, (cond, (lhs, rhs, holds)) in enumerate(zip(an.rh_conditions, an.rh_values)):
        rows.append(Condition(
            f"observer.routh_hurwitz.{i + 1}", G_OBS, "Routh-Hurwitz on the observer polynomial",
            "derived (Routh array of det(sI - A))", "condition", cond,
            tuple((sp.sstr(side), fmt(v)) for side, v in ((cond.lhs, lhs), (cond.rhs, rhs)) if not side.is_number),
            status_of(holds),
            note="" if holds else "A is not Hurwitz: no quadratic Lyapunov function exists, the PTESO error does not converge",
        ))
    return rows


def _observer_gain_rows(design: Design, an: ObserverAnalysis) -> list[Condition]:
    """P of the Lyapunov equation, the conditions on rho0 and Lemma 1's constants (A Hurwitz)."""
    Pm, Dm, Rm = sp.MatrixSymbol("P", 3, 3), sp.MatrixSymbol("D", 3, 3), sp.MatrixSymbol("R", 3, 3)
    rows: list[Condition] = []
    rows.append(Condition(
        "observer.lyapunov_P", G_OBS, "Lyapunov equation A'P + PA = -I, P > 0", "solved symbolically; scipy cross-check",
        "condition", _gt(LambdaMin(Pm), 0),
        (("lambda_min(P)", fmt(an.lam_min)), ("lambda_max(P)", fmt(an.lam_max)), ("|P e3|", fmt(an.Pe3)),
         ("max |P_sym - P_scipy| / max|P|", fmt(an.P_scipy_rel_diff, 2))),
        status_of(an.lam_min > 0 and an.P_scipy_rel_diff < 1e-10),
        note="P = " + mstr(an.P_symbolic.applyfunc(sp.factor)),
    ))
    kappa, G1 = sp.Symbol("kappa"), sp.Symbol("Gamma1")
    inner = -kappa * (Dm.T * Pm + Pm * Dm)
    if an.err.R != sp.zeros(3, 3):
        inner = inner + (Rm.T * Pm + Pm * Rm) / G1
    pieces = ", ".join(f"{w}: {fmt(v)}" for w, v in an.rho0_min_pieces)
    rows.append(Condition(
        "observer.rho0", G_OBS, "gain condition on rho0 (V = xbar'P xbar decreases)", "derived (paper-notes sec. 2)",
        "condition", _gt(_P.rho0, SupOver(LambdaMax(inner), sp.Symbol("t >= 0"))),
        (("rho0", fmt(design.param("rho0"))), ("rho0_min", fmt(an.rho0_min)), ("at", pieces)),
        status_of(design.param("rho0") > an.rho0_min),
        note="kappa = 1 on [0, T1), 0 after (Gamma1' = kappa*Gamma1^2); the sup over Gamma1 is at the end points (convex)",
    ))
    norm_form = 2 * Norm(Pm * Dm)
    if an.err.R != sp.zeros(3, 3):
        norm_form = norm_form + 2 * Norm(Pm * Rm) * (_P.T1 + _P.mu1)
    rows.append(Condition(
        "observer.rho0_norm", G_OBS, "simpler sufficient form of the rho0 condition", "paper-notes sec. 2",
        "condition", _gt(_P.rho0, norm_form),
        (("rho0", fmt(design.param("rho0"))), ("bound", fmt(an.rho0_norm))), status_of(design.param("rho0") > an.rho0_norm),
        gating=False, note="implies the row above (more conservative); shown for reference",
    ))
    eps = sp.Symbol("epsilon")
    rows.append(Condition(
        "observer.lemma1_constants", G_OBS, "Lemma 1 constants of V for t >= 0", "(20)-(21), rebuilt",
        "condition", _gt((_P.rho0 - sp.Symbol("rho0_min") - eps) / LambdaMax(Pm), 0),
        (("eta_xbar", fmt(an.eta)), ("delta_xbar", fmt(an.delta)), ("epsilon", "(rho0 - rho0_min)/2")),
        status_of(an.eta > 0), gating=False,
        note="delta = (|Pe3| d0)^2 / (eps Gamma1(0) (rho0 Gamma1(0))^4), d0 = sup|d'| of the scenario",
    ))
    return rows


def _observer_residual_rows(an: ObserverAnalysis, obs: list[Observations]) -> list[Condition]:
    """The residual bound on |d - d_hat| after T1, against each run."""
    Pm = sp.MatrixSymbol("P", 3, 3)
    rows: list[Condition] = []
    res = residual_after_T1()
    e3 = sp.MatrixSymbol("e_3", 3, 1)
    shown = res.dtilde.xreplace({res.Pe3: Norm(Pm * e3), res.lam_max: LambdaMax(Pm), res.lam_min: LambdaMin(Pm),
                                 res.alpha: sp.Symbol("alpha")})
    vals = (("D~ bound", fmt(an.dtilde_bound)), ("d0 = sup|d'|", fmt(an.d0)), ("rho_bar = rho0/mu1", fmt(an.rho_bar)),
            ("alpha", fmt(an.alpha)))
    if not obs:
        rows.append(Condition("observer.residual", G_OBS, "residual bound on |d - d_hat| after T1",
                              "(22)-(23) rebuilt; Lemma 1 (10)", "bound", sp.Eq(sp.Symbol("Dtilde"), shown), vals,
                              UNCHECKED, note="asymptotic (V(T1) decayed); needs a simulation to compare (--from-simulation)"))
    for o in obs:
        seen = o.sup(o.dtilde, o.T1)
        rows.append(Condition(
            f"observer.residual.{o.rate}", G_OBS, f"residual bound on |d - d_hat| after T1 [{o.rate}]",
            "(22)-(23) rebuilt; Lemma 1 (10)", "bound", sp.Eq(sp.Symbol("Dtilde"), shown),
            vals + (("observed max|d - d_hat|, t >= T1", fmt(seen)),), status_of(seen <= an.dtilde_bound),
            note=_ratio_note(an.dtilde_bound, seen) + "; alpha = lambda_min(rho_bar I - (R'P + PR))",
        ))
    return rows


def observer_rows(design: Design, an: ObserverAnalysis, obs: list[Observations]) -> list[Condition]:
    """The PTESO's rows: its error dynamics, gains and residual bound (only the first when the
    observer polynomial is not Hurwitz)."""
    rows = _observer_derivation_rows(design, an)
    if not an.hurwitz:
        for key, title in (("lyapunov_P", "A'P + PA = -I with P > 0"), ("rho0", "condition on rho0")):
            rows.append(Condition(f"observer.{key}", G_OBS, title, "derived", "condition", None, (), FAILS,
                                  note="not defined: the Routh-Hurwitz condition fails"))
        return rows
    return rows + _observer_gain_rows(design, an) + _observer_residual_rows(an, obs)


# --- controller --------------------------------------------------------------------------------

def _effective_lipschitz(design: Design) -> float:
    """sup |d(R/Gamma2)/dx2| after T2 (Gamma2 = 1/mu2, Gamma2' = 0), tanh' in [0, 1]: the
    estimated-velocity residual is at most this times |x2 - xh2|."""
    d = sliding_derivation(scheme)
    q = signal_symbols()
    expr = sp.diff(d.residual_estimated / q.G2, q.x2)
    w = sp.Symbol("w", real=True)
    expr = expr.replace(sp.tanh, lambda a: w)
    after = {q.G2: _f(d.G2max, design), q.dG2: 0}
    vals = [abs(_f(expr.subs(w, wv), design, after)) for wv in (0, 1)]
    return max(vals)


def _sliding_rows(design: Design, d, estimated: bool) -> list[Condition]:
    """The sliding dynamics (28), the Lyapunov derivative (29) and (32)-(37), derived against the paper."""
    paper = paper_sliding(scheme)
    rows: list[Condition] = []
    sdot = sp.Symbol("sdot")
    ok28 = sp.expand(d.F - paper["(28)"]) == 0
    rows.append(Condition(
        "controller.28", G_SMC, "closed-loop sliding dynamics (measured velocity)",
        "(28); d/dt of (25) along (2) with (26)", "derivation", sp.Eq(sdot, d.F), (), AGREES if ok28 else DIFFERS,
        note="s' has no other dependence once x2 is eliminated for s",
    ))
    if estimated:
        rows.append(Condition(
            "controller.28_estimated", G_SMC, "closed-loop sliding dynamics with v = xh2",
            "(28) with (26) fed xh2", "derivation", sp.Eq(sdot, d.F + sp.Symbol("R")), (("R", sp.sstr(sp.factor_terms(d.residual_estimated))),),
            DIFFERS, note="(28) then holds with dtilde replaced by dtilde_eff = dtilde + R/Gamma2 (R = 0 when xh2 = x2)",
        ))
    ratio = sp.simplify(d.delta_s / paper["(29) delta_s"]).xreplace(lemma2_value())  # a number when the structure matches
    ok29 = d.eta_s == paper["(29) eta_s"] and ratio.is_number and 1 - 2e-4 < float(ratio) <= 1
    rows.append(Condition(
        "controller.29", G_SMC, "Lyapunov derivative of V_s = s^2/2", "(29); derived", "derivation",
        sp.Eq(sp.Symbol("Vdot_s"), d.Vdot), (("eta_s", sp.sstr(d.eta_s)), ("delta_s", sp.sstr(d.delta_s)),
                                              ("attained at s", f"{sp.sstr(d.delta_s_argmax)} = {fmt(_f(d.delta_s_argmax, design))}"),
                                              ("delta_s here", fmt(_f(d.delta_s, design))),
                                              ("Lemma 2 residue", sp.sstr(d.lemma2_residue)),
                                              ("paper delta_s", sp.sstr(paper["(29) delta_s"]))),
        AGREES if ok29 else DIFFERS,
        note=(f"needs |dtilde| <= k2; V_s' <= -eta_s Gamma2 V_s + {sp.sstr(d.lemma2_coefficient)}*(|s| - s tanh(s/{sp.sstr(d.lemma2_sigma)})), "
              f"sup over s by Lemma 2 (chi* = {_mp(lemma2().chi_star, 10)}, c* = {_mp(lemma2().value, 10)}; paper: {PAPER_C_STAR}), "
              f"over Gamma2 at sup Gamma2 = {sp.sstr(d.G2max)}"),
    ))
    to_pos, back = positive_parameters(scheme)
    z1s = sp.Symbol("z1", real=True)
    for key, label, lhs, derived, printed in (
        ("32", "(32) z1' from the surface (25)", "zdot_1", d.z1dot, paper["(32)"].subs(sp.Symbol("z1", real=True), z1s)),
        ("33", "(33) eta_z1 after Young's inequality, eps_z < 2 c1", "eta_z1", d.eta_z1, paper["(33) eta_z1"]),
        ("35", "(35) E1 from z1 = Gamma2 e1", "E_1", d.E1, paper["(35)"]),
        ("37", "(37) E2 from z2 = z1'", "E_2", d.E2, paper["(37)"]),
    ):
        same = sp.simplify((derived - printed).subs(to_pos)) == 0
        rows.append(Condition(f"controller.{key}", G_SMC, label, f"({key}); derived", "derivation", sp.Eq(sp.Symbol(lhs), derived),
                              (), AGREES if same else DIFFERS))
    return rows


def _k2_design_row(design: Design, an: ObserverAnalysis, estimated: bool) -> Condition:
    """k2 above the derived bound on |dtilde| (|dtilde_eff| with estimated velocity) after T2."""
    k2 = design.param("k2")
    if estimated:
        lip = _effective_lipschitz(design)
        bound = an.dtilde_bound + lip * an.x2tilde_bound
        what = "dtilde_eff"
        vals = (("k2", fmt(k2)), ("D~_eff bound", fmt(bound)), ("D~ bound", fmt(an.dtilde_bound)),
                ("|x2 - xh2| bound", fmt(an.x2tilde_bound)), ("sup|d(R/Gamma2)/dx2|", fmt(lip)))
        form = _gt(_P.k2, sp.Symbol("Dtilde") + sp.Symbol("L_R") * sp.Symbol("Xtilde_2"))
    else:
        bound, what = an.dtilde_bound, "dtilde"
        vals = (("k2", fmt(k2)), ("D~ bound", fmt(bound)))
        form = _gt(_P.k2, sp.Symbol("Dtilde"))
    return Condition(
        "controller.k2_design", G_SMC, f"k2 above the derived bound on |{what}| after T2", "(26), (29); derived bound",
        "condition", form, vals, status_of(k2 > bound) if bound == bound else UNCHECKED,
        note="the premise of (29) for t >= T2, from the observer's asymptotic residual bound (no simulation needed)",
    )


def _k2_observed_rows(design: Design, obs: list[Observations], estimated: bool) -> list[Condition]:
    """k2 against the observed sup |dtilde| (|dtilde_eff|) after T1 and over all t, per run."""
    k2 = design.param("k2")
    what = "dtilde_eff" if estimated else "dtilde"
    rows: list[Condition] = []
    if not obs:
        for key, title, span in (("k2_after_T1", f"k2 > sup |{what}| for t >= T1", "t >= T1"),
                                 ("k2_all", f"k2 > sup |{what}| for all t (as the paper states)", "t >= 0")):
            rows.append(Condition(f"controller.{key}", G_SMC, title, "(26), (29)", "condition",
                                  _gt(_P.k2, SupOver(sp.Abs(sp.Symbol(what)), sp.Symbol(span))), (("k2", fmt(k2)),), UNCHECKED,
                                  note="needs sup |d - d_hat| from a simulation (--from-simulation)"))
    for o in obs:
        sig = o.dtilde_eff if estimated else o.dtilde
        if estimated and sig is None:
            for key in ("k2_after_T1", "k2_all"):
                rows.append(Condition(f"controller.{key}.{o.rate}", G_SMC, f"k2 > sup |dtilde_eff| [{o.rate}]", "(26), (29)", "condition",
                                      None, (), UNCHECKED, note="this run does not record xh2"))
            continue
        s1, s0 = o.sup(sig, o.T1), o.sup(sig, 0.0)
        t_peak = float(o.t[int(np.argmax(np.abs(sig)))])
        rows.append(Condition(
            f"controller.k2_after_T1.{o.rate}", G_SMC, f"k2 > sup |{what}| for t >= T1 [{o.rate}]", "(26), (29)", "condition",
            _gt(_P.k2, SupOver(sp.Abs(sp.Symbol(what)), sp.Symbol("t >= T1"))),
            (("k2", fmt(k2)), ("observed", fmt(s1))), status_of(k2 > s1),
            note="what the residual set after T2 needs",
        ))
        rows.append(Condition(
            f"controller.k2_all.{o.rate}", G_SMC, f"k2 > sup |{what}| for all t (as the paper states) [{o.rate}]", "(26), (29)",
            "condition", _gt(_P.k2, SupOver(sp.Abs(sp.Symbol(what)), sp.Symbol("t >= 0"))),
            (("k2", fmt(k2)), ("observed", fmt(s0)), ("at t", fmt(t_peak, 3))), status_of(k2 > s0),
            note="fails during the observer's transient (t < T1) when d_hat(0) is far from d(0); (29) then does not "
                 "hold on [0, T1) and the paper's bound on [0, T2) is not established" if k2 <= s0 else "",
        ))
    return rows


def controller_rows(design: Design, an: ObserverAnalysis, obs: list[Observations]) -> list[Condition]:
    """The PTSMC's rows: its sliding dynamics, the conditions on k2 and the residual radii."""
    d = sliding_derivation(scheme)
    estimated = design.velocity == "estimated"
    rows = _sliding_rows(design, d, estimated)
    rows.append(_k2_design_row(design, an, estimated))
    return rows + _k2_observed_rows(design, obs, estimated) + _radius_rows(design, d, obs)


def _radius_rows(design: Design, d, obs: list[Observations]) -> list[Condition]:
    """S (31), Z1 (34), E1 (35), E2 (37): design floors, then per run."""
    q = signal_symbols()
    S_floor = _f(d.S_floor, design)
    Z1_of = lambda S: _f(d.Z1_floor, design, {q.Sbar: S})  # noqa: E731
    sT2, zT2 = sp.Abs(sp.Function("s")(_P.T2)), sp.Abs(sp.Function("z_1")(_P.T2))
    Ssym, Zsym = sp.Symbol("S", positive=True), sp.Symbol("Z1", positive=True)
    forms = {
        "S": sp.Eq(Ssym, sp.Max(sT2, d.S_floor)),
        "Z1": sp.Eq(Zsym, sp.Max(zT2, d.Z1_floor.subs(q.Sbar, Ssym))),
        "E1": sp.Eq(sp.Symbol("E1"), d.E1),
        "E2": sp.Eq(sp.Symbol("E2"), d.E2),
    }
    src = {"S": "(30)-(31)", "Z1": "(33)-(34), eps_z -> 2 c1", "E1": "(35)", "E2": "(37)"}
    rows = []
    if not obs:
        floor = {"S": S_floor, "Z1": Z1_of(S_floor)}
        floor["E1"] = _f(d.E1, design, {Zsym: floor["Z1"]})
        floor["E2"] = _f(d.E2, design, {Ssym: S_floor, Zsym: floor["Z1"]})
        for k in ("S", "Z1", "E1", "E2"):
            rows.append(Condition(f"controller.radius.{k}", G_SMC, f"residual radius {k} for t >= T2", src[k], "bound", forms[k],
                                  ((f"{k} at least", fmt(floor[k])),), UNCHECKED,
                                  note="the floor from delta*mu/eta; the radius also needs s(T2), z1(T2) from a simulation"))
        return rows
    for o in obs:
        T2 = o.T2
        S = max(o.at(o.s, T2), S_floor)
        Z1 = max(o.at(o.z1, T2), Z1_of(S))
        E1 = _f(d.E1, design, {Zsym: Z1})
        E2 = _f(d.E2, design, {Ssym: S, Zsym: Z1})
        seen = {"S": o.sup(o.s, T2), "Z1": o.sup(o.z1, T2), "E1": o.sup(o.e1, T2), "E2": o.sup(o.e2, T2)}
        radius = {"S": S, "Z1": Z1, "E1": E1, "E2": E2}
        what = {"S": "|s|", "Z1": "|z1|", "E1": "|e1|", "E2": "|e2|"}
        for k in ("S", "Z1", "E1", "E2"):
            extra = (("|s(T2)|", fmt(o.at(o.s, T2))), ("floor", fmt(S_floor))) if k == "S" else (
                (("|z1(T2)|", fmt(o.at(o.z1, T2))), ("floor", fmt(Z1_of(S)))) if k == "Z1" else ())
            rows.append(Condition(
                f"controller.radius.{k}.{o.rate}", G_SMC, f"residual radius {k} for t >= T2 [{o.rate}]", src[k], "bound", forms[k],
                ((k, fmt(radius[k])),) + extra + ((f"observed max {what[k]}, t >= T2", fmt(seen[k])),),
                status_of(seen[k] <= radius[k]), note=_ratio_note(radius[k], seen[k]),
            ))
    return rows


def conditions(design: Design, observations: list[Observations], full: bool = True) -> list[Condition]:
    """Every row of the report for a pteso_ptsmc design; ``full=False`` keeps only the rows that
    can gate (no derivations, no other discretizations) -- what ``generate`` checks."""
    an = analyse_observer(scheme, _params(design), design.velocity, scenario_d0(design))
    rows = lemma_rows() if full else []
    rows += observer_rows(design, an, observations)
    rows += controller_rows(design, an, observations)
    rows += sampled_rows(design, observations, full)
    if not full:
        rows = [r for r in rows if r.kind != "derivation" and r.gating]
    return rows
