"""Rows both baselines share: the sliding identity, the reaching condition k > sup |d - d_hat|
(without and with observations) and the sampled sliding-loop multiplier."""
from __future__ import annotations

import numpy as np
import sympy as sp

from pt_codegen.analysis.conditions.baseline_smc import SHAT, SlidingIdentity, reaching_form, signals
from pt_codegen.analysis.conditions.model import AGREES, DIFFERS, UNCHECKED, Condition, SupOver, fmt, status_of
from pt_codegen.analysis.conditions.observed import Observations


def gt(a, b) -> sp.Relational:
    return sp.StrictGreaterThan(a, b, evaluate=False)


def lt(a, b) -> sp.Relational:
    return sp.StrictLessThan(a, b, evaluate=False)


def identity_row(key: str, group: str, title: str, source: str, ident: SlidingIdentity) -> Condition:
    """A derivation row: the derived s' equals the paper's right-hand side in this phase."""
    q = signals()
    return Condition(
        key, group, title, source, "derivation", sp.Eq(sp.Symbol("sdot"), ident.F),
        (("derived - paper, simplified", sp.sstr(ident.difference)), ("V' = s*s'", sp.sstr(reaching_form(ident.F, q.S)))),
        AGREES if ident.holds else DIFFERS,
        note="d/dt of the controller's s along plant_rhs with u_raw (command limits not active)",
    )


def estimated_row(key: str, group: str, title: str, source: str, ident: SlidingIdentity) -> Condition:
    """The residual R of s' when the controller sees v = xh2 (s_hat its sliding variable)."""
    return Condition(
        key, group, title, source, "derivation", sp.Eq(sp.Symbol("sdot"), ident.F + sp.Symbol("R")),
        (("R", sp.sstr(ident.difference)),), DIFFERS,
        note=f"x2tilde = x2 - xh2, {SHAT} = the controller's s; R = 0 when xh2 = x2",
    )


def linear_residual_coefficient(ident: SlidingIdentity) -> sp.Expr:
    """The coefficient of x2tilde in R (the sign terms set equal: sign(s_hat) = sign(s))."""
    q = signals()
    lin = sp.expand(ident.difference.subs(sp.sign(SHAT), sp.sign(q.S)))
    return sp.simplify(lin / q.x2tilde)


def reaching_rows(group: str, gain: sp.Symbol, value: float, source: str, obs: list[Observations],
                  start_label: str, eff_coeff: float | None = None) -> list[Condition]:
    """gain > sup |d - d_hat| over t >= start (the observer's window) and over all t."""
    name = str(gain)
    rows: list[Condition] = []
    what = "dtilde"
    if not obs:
        for key, title, span in ((f"{name}_after_T1", f"{name} > sup |{what}| for {start_label}", start_label),
                                 (f"{name}_all", f"{name} > sup |{what}| for all t (as the paper states)", "t >= 0")):
            rows.append(Condition(f"controller.{key}", group, title, source, "condition",
                                  gt(gain, SupOver(sp.Abs(sp.Symbol(what)), sp.Symbol(span))), ((name, fmt(value)),),
                                  UNCHECKED, note="needs sup |d - d_hat| from a simulation (--from-simulation)"))
        return rows
    for o in obs:
        s1, s0 = o.sup(o.dtilde, o.T1), o.sup(o.dtilde, 0.0)
        t_peak = float(o.t[int(np.nanargmax(np.abs(o.dtilde)))]) if np.isfinite(o.dtilde).any() else float("nan")
        rows.append(Condition(
            f"controller.{name}_after_T1.{o.rate}", group, f"{name} > sup |{what}| for {start_label} [{o.rate}]", source,
            "condition", gt(gain, SupOver(sp.Abs(sp.Symbol(what)), sp.Symbol(start_label))),
            ((name, fmt(value)), ("observed", fmt(s1)), ("from t", fmt(o.T1, 3))), status_of(value > s1),
            note="V' <= -(gain - |dtilde|)|s| < 0 off s = 0 once the estimate has converged",
        ))
        rows.append(Condition(
            f"controller.{name}_all.{o.rate}", group, f"{name} > sup |{what}| for all t (as the paper states) [{o.rate}]",
            source, "condition", gt(gain, SupOver(sp.Abs(sp.Symbol(what)), sp.Symbol("t >= 0"))),
            ((name, fmt(value)), ("observed", fmt(s0)), ("at t", fmt(t_peak, 3))), status_of(value > s0),
        ))
        if eff_coeff is not None and o.x2tilde is not None:
            eff = o.dtilde + eff_coeff * o.x2tilde
            s1e = o.sup(eff, o.T1)
            rows.append(Condition(
                f"controller.{name}_eff_after_T1.{o.rate}", group,
                f"{name} > sup |dtilde_eff| for {start_label}, estimated velocity [{o.rate}]", "derived residual R",
                "condition", gt(gain, SupOver(sp.Abs(sp.Symbol("dtilde_eff")), sp.Symbol(start_label))),
                ((name, fmt(value)), ("observed", fmt(s1e)), ("coefficient of x2tilde", fmt(eff_coeff))),
                status_of(value > s1e), gating=False,
                note="dtilde_eff = dtilde + coefficient*(x2 - xh2): s' = dtilde_eff - ... where sign(s_hat) = sign(s); "
                     "shown for information (the paper states the condition on dtilde)",
            ))
    return rows


def sampled_loop_row(key: str, group: str, title: str, rate_expr: sp.Expr, rate: float, Ts: float,
                     gating: bool = True, note: str = "", implicit: bool = False) -> Condition:
    """|1 - Ts*rate| < 1: the linear part of s' = -rate*s held over a sample (forward Euler);
    ``implicit``: the multiplier of the projection law, d s+/d s = 1/(1 + Ts*rate), derived from
    :func:`pt_codegen.model.schemes.projection.step_solution`, in (0, 1) for every Ts > 0."""
    Tsym = sp.Symbol("Ts", positive=True)
    if implicit:
        from pt_codegen.model.schemes.projection import step_solution

        s = sp.Symbol("s", real=True)
        mult = sp.diff(step_solution(rate_expr, sp.Symbol("b", positive=True), s, Tsym)[0], s)
        m = float(mult.subs(rate_expr, rate).subs(Tsym, Ts))
        return Condition(
            key, group, title, "derived from the implicit law (projection)", "condition",
            sp.And(sp.StrictLessThan(0, mult), sp.StrictLessThan(mult, 1)),
            (("Ts*rate", fmt(Ts * rate, 3)), ("multiplier", fmt(m, 4)), ("Ts", fmt(Ts))),
            status_of(0 < m < 1), gating=gating,
            note=("s_{k+1} = (s_k - Ts*b*sigma)/(1 + Ts*rate), the reaching law at the end of the sample: holds for "
                  "every Ts > 0" + ("; " + note if note else "")),
        )
    m = 1 - Ts * rate
    return Condition(
        key, group, title, "derived from the sliding dynamics", "condition",
        lt(sp.Abs(1 - Tsym * rate_expr), 1), (("Ts*rate", fmt(Ts * rate, 3)), ("multiplier", fmt(m, 4)), ("Ts", fmt(Ts))),
        status_of(abs(m) < 1), gating=gating,
        note=("s_{k+1} = s_k - Ts*rate*s_k with u held over the sample" + ("; " + note if note else "")),
    )


def chatter_row(key: str, group: str, gain: sp.Symbol, value: float, Ts: float, implicit: bool = False) -> Condition:
    """Information: the sign term switches at every crossing, whatever Ts (explicit law); the
    projection of the implicit law does not switch inside |s| <= Ts*gain."""
    if implicit:
        return Condition(
            key, group, "switching term as a projection (implicit law)", "(sign term of the control law)", "condition",
            None, ((f"Ts*{gain}", fmt(Ts * value, 3)),), UNCHECKED, gating=False,
            note=f"sign(s) is replaced by the projection of s/(Ts*{gain}) onto [-1, 1]: inside |s| <= Ts*{gain} the "
                 "law drives s to 0 in one sample without switching (Acary-Brogliato), so no sign-alternating band "
                 "(information, not a condition on the design)",
        )
    return Condition(
        key, group, "switching term chatters at any Ts", "(sign term of the control law)", "condition",
        None, ((f"Ts*{gain}", fmt(Ts * value, 3)),), UNCHECKED, gating=False,
        note=f"{gain}*sign(s) held over a sample moves s by about Ts*{gain} per sample: a band |s| ~ Ts*{gain} "
             "of sign-alternating chatter, not removed by any Ts > 0 (information, not a condition on the design)",
    )
