"""The conditions report of the SPTESO-based PTNSMC (first baseline, (38)-(41)).

Rows: the sliding identity (40)-(41) s_p' = dtilde - k3*Theta*s_p - k4*sign(s_p), derived from the
scheme's controller statements in each phase of Theta (uncapped t < T2, capped, t >= T2); the
reaching condition k4 > sup |d - d_hat| from V = s_p^2/2; the SPTESO exponents; the sampled
sliding-loop multiplier.  ``conditions(design, observations, full)`` is the registry's entry.
"""
from __future__ import annotations

import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.model.schemes import spteso_ptnsmc as scheme
from pt_codegen.model.timevarying import inverse_time
from pt_codegen.analysis.conditions._baseline_rows import chatter_row, estimated_row, identity_row, reaching_rows, sampled_loop_row
from pt_codegen.analysis.conditions.baseline_smc import sliding_identity
from pt_codegen.analysis.conditions.model import Condition, fmt, status_of
from pt_codegen.analysis.conditions.observed import Observations

G_OBS = "SPTESO: exponents"
G_SMC = "PTNSMC: sliding dynamics and reaching condition"
G_TS = "Sampled data at the design's Ts"

_P = scheme.symbols()

#: the phases of Theta(t) (timevarying.inverse_time's branches) the identity is derived in
PHASES = (("uncapped, t < T2", 0), ("capped at Theta_max, near T2", 1), ("t >= T2, Theta = 1", -1))

#: the exponents the paper gives for the SPTESO (section 4.1)
PAPER_ALPHAS = {"alpha1": sp.Rational(2, 3), "alpha2": sp.Rational(1, 3), "alpha3": sp.Integer(0)}


def paper_sliding(P, s, dtilde, t) -> sp.Expr:
    """The right-hand side the paper's Lyapunov argument for (40) uses, Theta of (41)."""
    return dtilde - P.k3 * inverse_time(t, P.T2, P.Theta_max) * s - P.k4 * sp.sign(s)


def derivation_rows(design: Design) -> list[Condition]:
    rows = [identity_row(f"controller.40.{i}", G_SMC, f"closed-loop sliding dynamics, {label}", "(40)-(41); derived",
                         sliding_identity(scheme, label, b, paper_sliding))
            for i, (label, b) in enumerate(PHASES)]
    if design.velocity == "estimated":
        rows.append(estimated_row("controller.40_estimated", G_SMC, "sliding dynamics with v = xh2, t >= T2",
                                  "(40) fed xh2", sliding_identity(scheme, "t >= T2", -1, paper_sliding, estimated=True)))
    return rows


def exponent_rows(design: Design) -> list[Condition]:
    rows = []
    for k, paper in PAPER_ALPHAS.items():
        v = design.param(k)
        ok = 0 <= v < 1
        same = abs(v - float(paper)) < 1e-12
        rows.append(Condition(
            f"observer.{k}", G_OBS, f"SPTESO exponent {k} in [0, 1) (finite-time phase t >= T1)", "(38); paper sec. 4.1",
            "condition", sp.And(sp.Le(0, getattr(_P, k)), sp.StrictLessThan(getattr(_P, k), 1)),
            ((k, fmt(v, 6)), ("paper", str(paper))), status_of(ok),
            note="as the paper gives it" if same else f"differs from the paper's {paper}",
        ))
    return rows


def conditions(design: Design, observations: list[Observations], full: bool = True) -> list[Condition]:
    """Every row of the report for an spteso_ptnsmc design; ``full=False`` keeps the gating rows."""
    rows = exponent_rows(design)
    rows += derivation_rows(design) if full else []
    start = "t >= T1"
    rows += reaching_rows(G_SMC, _P.k4, design.param("k4"), "(40), V = s_p^2/2", observations, start)
    Ts, k3 = design.Ts, design.param("k3")
    rows.append(sampled_loop_row("sampled.sliding_loop", G_TS, "sampled sliding loop, t >= T2 (Theta = 1)",
                                 _P.k3, k3, Ts, implicit=design.controller == "implicit"))
    rows.append(sampled_loop_row("sampled.sliding_loop_Theta_max", G_TS, "sampled sliding loop at Theta = Theta_max",
                                 _P.k3 * _P.Theta_max, k3 * design.param("Theta_max"), Ts, gating=False,
                                 note="only in the last samples before T2, where Theta(t_k) is largest",
                                 implicit=design.controller == "implicit"))
    rows.append(chatter_row("sampled.chatter", G_TS, _P.k4, design.param("k4"), Ts, implicit=design.controller == "implicit"))
    if not full:
        rows = [r for r in rows if r.kind != "derivation" and r.gating]
    return rows
