"""The sampled-data rows of the PTESO-based PTSMC's report (:mod:`.pteso_ptsmc`): the sampled
sliding loop, the implicit law's rows, the observer error map and the sampled closed loop of each
discretization (from the generated step's Jacobian), and the transient row."""
from __future__ import annotations

import sympy as sp

from pt_codegen.analysis.conditions._pteso_ptsmc_common import lt, value
from pt_codegen.analysis.conditions.implicit import GAIN_BAND, implicit_rows
from pt_codegen.analysis.conditions.margins import margin_rows
from pt_codegen.analysis.conditions.model import UNCHECKED, Condition, SpectralRadius, fmt, status_of
from pt_codegen.analysis.conditions.observed import Observations
from pt_codegen.analysis.conditions.ptsmc import signal_symbols, sliding_derivation
from pt_codegen.analysis.conditions.sampled import closed_loop_map, loop_state, observer_error_map
from pt_codegen.analysis.conditions.transient import transient_row
from pt_codegen.design.design import DISCRETIZATIONS, Design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.model.schemes import pteso_ptsmc as scheme

G_TS = "Sampled data at the design's Ts"


def sliding_loop_row(design: Design, obs: list[Observations]) -> Condition:
    """The sampled sliding loop free of Nyquist chatter: Ts*Gamma2max*(k1 + k2/k0) < 2."""
    d = sliding_derivation(scheme)
    Ts = design.Ts
    lhs = value(d.sampled_condition.lhs, design, {d.Ts: Ts})
    mult = value(d.sampled_multiplier, design, {d.Ts: Ts, signal_symbols().G2: value(d.G2max, design)})
    note = "s_{k+1} = s_k + Ts*F(s_k) (u held over the sample), linearised at s = 0: multiplier 1 - Ts*Gamma2*(k1 + k2/k0)"
    for o in obs:
        if o.rate == "sampled":
            note += f"; sampled run: {fmt(100 * o.du_alternation(o.T2), 3)}% of the command increments after T2 change sign"
    return Condition(
        "sampled.sliding_loop", G_TS, "sampled sliding loop free of sign-alternating (Nyquist) chatter",
        "derived from (28)", "condition", d.sampled_condition,
        (("Ts*Gamma2max*(k1 + k2/k0)", fmt(lhs, 3)), ("multiplier", fmt(mult, 3)), ("Ts", fmt(Ts))),
        status_of(lhs < 2), gating=design.controller == "explicit",
        note=note + ("" if design.controller == "explicit" else "; the explicit law's bound (26), not this design's law"),
    )


def _steps(design: Design, methods) -> dict[str, object]:
    """The step program of each method, or the exception that refused it."""
    progs: dict[str, object] = {}
    for method in methods:
        try:
            progs[method] = build_step(design, method)
        except (ValueError, ArithmeticError) as exc:  # e.g. zoh refuses a non-Hurwitz polynomial
            progs[method] = exc
    return progs


def _unused(design: Design, method: str) -> str:
    return "" if method == design.discretization else f"; not this design's discretization ({design.discretization})"


def observer_map_rows(design: Design, progs: dict[str, object]) -> list[Condition]:
    """Spectral radius of each method's observer error map at the largest gain."""
    rows = []
    for method, prog in progs.items():
        used = method == design.discretization
        J = sp.Symbol(f"J_{method}")
        if isinstance(prog, Exception):
            rows.append(Condition(f"sampled.observer.{method}", G_TS, f"observer error map ({method}) at the largest gain",
                                  "build_step", "condition", lt(SpectralRadius(J), 1), (), UNCHECKED,
                                  gating=used, note=f"no step: {prog}"))
            continue
        em = observer_error_map(design, method, prog)
        rows.append(Condition(
            f"sampled.observer.{method}", G_TS, f"observer error map ({method}) at the largest gain",
            "Jacobian of the generated step", "condition", lt(SpectralRadius(J), 1),
            (("spectral radius", fmt(em.spectral_radius)), ("rho", fmt(em.rho)), ("rho*Ts", fmt(em.rho * design.Ts))),
            status_of(em.spectral_radius < 1), gating=used,
            note=("J = d xh_{k+1} / d xh_k with u held, t >= max(T1, T2)"
                  + ("; this step does not read the measured v (its model uses xh2)"
                     if design.velocity == "measured" and not em.reads_v else "")
                  + _unused(design, method)),
        ))
    return rows


def closed_loop_rows(design: Design, progs: dict[str, object]) -> list[Condition]:
    """Spectral radius of each method's sampled closed loop (step + exact ZOH of (2)), tanh' = 1 and 0."""
    rows = []
    for method, prog in progs.items():
        used = method == design.discretization
        if isinstance(prog, Exception):
            rows.append(Condition(f"sampled.closed_loop.{method}", G_TS, f"sampled closed loop ({method})", "build_step + ZOH plant",
                                  "condition", None, (), UNCHECKED, gating=used, note=f"no step: {prog}"))
            continue
        for m in (closed_loop_map(design, method, w, prog) for w in (1, 0)):
            label = "tanh' = 1 (linearised at s = 0)" if m.tanh_slope else "tanh' = 0 (tanh saturated)"
            rows.append(Condition(
                f"sampled.closed_loop.{method}.tanh{m.tanh_slope}", G_TS, f"sampled closed loop ({method}), {label}",
                "Jacobian of generated step + exact ZOH of (2)", "condition",
                lt(SpectralRadius(sp.Symbol(f"Jcl_{method}")), 1),
                (("spectral radius", fmt(m.spectral_radius)),), status_of(m.spectral_radius < 1), gating=used,
                note=("state (" + ", ".join(["x1", "x2", *scheme.STATE, *loop_state(design, prog)]) + "), origin, t >= max(T1, T2)"
                      + _unused(design, method)),
            ))
    return rows


def sampled_rows(design: Design, obs: list[Observations], full: bool = True) -> list[Condition]:
    """Sampled-data rows; ``full=False`` skips the discretizations the design does not use."""
    rows = [sliding_loop_row(design, obs)]
    rows += implicit_rows(design, scheme, G_TS)
    progs = _steps(design, DISCRETIZATIONS if full else (design.discretization,))
    rows += observer_map_rows(design, progs)
    if full:  # not in generate's check: it runs the step 4*T1/Ts times
        rows.append(transient_row(design, progs[design.discretization], G_TS))
        if not isinstance(progs[design.discretization], Exception):
            rows += deployed_rows(design, progs[design.discretization])
    return rows + closed_loop_rows(design, progs)


def deployed_rows(design: Design, prog=None) -> list[Condition]:
    """The rows of the loop as deployed (the generated step's predicted b0 and a0 intervals and its
    delay margin, :func:`~.margins.margin_rows`) that the full report carries for the implicit law
    and ``full=False`` leaves out; ``prog``: the design's built step (built here when None)."""
    if design.controller != "implicit":
        return []
    return margin_rows(design, prog if prog is not None else build_step(design), G_TS, GAIN_BAND)
