"""The conditions report of the FTESO-based CSMC (second baseline, (42)-(43)).

Rows: the sliding identity (43) s_c' = dtilde - k5*s_c - k6*sign(s_c), derived from the scheme's
controller statements (and its residual with estimated velocity); the reaching condition
k6 > sup |d - d_hat| from V = s_c^2/2 over t >= t_obs and all t; the FTESO exponents and gains
of (42); the sampled sliding-loop multiplier |1 - Ts*k5| < 1.
"""
from __future__ import annotations

import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.model.schemes import fteso_csmc as scheme
from pt_codegen.analysis.conditions._baseline_rows import (chatter_row, estimated_row, gt, identity_row, linear_residual_coefficient, reaching_rows,
                             sampled_loop_row)
from pt_codegen.analysis.conditions.baseline_smc import sliding_identity
from pt_codegen.analysis.conditions.model import Condition, fmt, status_of
from pt_codegen.analysis.conditions.observed import Observations

G_OBS = "FTESO: exponents and gains"
G_SMC = "CSMC: sliding dynamics and reaching condition"
G_TS = "Sampled data at the design's Ts"

_P = scheme.symbols()


def paper_sliding(P, s, dtilde, t) -> sp.Expr:
    """The right-hand side the paper's Lyapunov argument for (43) uses."""
    return dtilde - P.k5 * s - P.k6 * sp.sign(s)


def exponent_rows(design: Design) -> list[Condition]:
    """(42): 0 < alpha1, alpha2 < 1 and eta1..3 > 0, on the design's values."""
    rows = []
    for k in ("alpha1", "alpha2"):
        v = design.param(k)
        rows.append(Condition(f"observer.{k}", G_OBS, f"FTESO exponent {k} in (0, 1)", "(42)", "condition",
                              sp.And(sp.StrictLessThan(0, getattr(_P, k)), sp.StrictLessThan(getattr(_P, k), 1)),
                              ((k, fmt(v, 6)),), status_of(0 < v < 1)))
    for k in ("eta1", "eta2", "eta3"):
        v = design.param(k)
        rows.append(Condition(f"observer.{k}", G_OBS, f"FTESO gain {k} > 0", "(42)", "condition",
                              gt(getattr(_P, k), 0), ((k, fmt(v)),), status_of(v > 0)))
    return rows


def conditions(design: Design, observations: list[Observations], full: bool = True) -> list[Condition]:
    """Every row of the report for an fteso_csmc design; ``full=False`` keeps the gating rows."""
    estimated = design.velocity == "estimated"
    rows: list[Condition] = exponent_rows(design)
    coeff = None
    if full:
        rows.append(identity_row("controller.43", G_SMC, "closed-loop sliding dynamics", "(43); derived",
                                 sliding_identity(scheme, "all t", None, paper_sliding)))
    if estimated and (full or observations):
        est = sliding_identity(scheme, "all t", None, paper_sliding, estimated=True)
        c = linear_residual_coefficient(est)
        coeff = float(c.xreplace({getattr(_P, k): design.param(k) for k in vars(_P)}))
        if full:
            rows.append(estimated_row("controller.43_estimated", G_SMC, "sliding dynamics with v = xh2", "(43) fed xh2", est))
    rows += reaching_rows(G_SMC, _P.k6, design.param("k6"), "(43), V = s_c^2/2", observations, "t >= t_obs", coeff)
    Ts, k5 = design.Ts, design.param("k5")
    rows.append(sampled_loop_row("sampled.sliding_loop", G_TS, "sampled sliding loop (linear part)", _P.k5, k5, Ts,
                                 implicit=design.controller == "implicit"))
    rows.append(chatter_row("sampled.chatter", G_TS, _P.k6, design.param("k6"), Ts, implicit=design.controller == "implicit"))
    if not full:
        rows = [r for r in rows if r.kind != "derivation" and r.gating]
    return rows
