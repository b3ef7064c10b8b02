"""Sampled-data conditions of the implicit law (:mod:`pt_codegen.model.schemes.sampled_law`), derived
the way the explicit law's Ts*Gamma2max*(k1 + k2/k0) < 2 is (:mod:`.ptsmc`).

The scalar sliding loop over one sample, linearised inside the tanh's knee (tanh' = 1) or past
it (tanh' = 0):

* nominal plant: the backward-Euler root is m*(s0 + delta), m = -(dR/ds0)/(dR/dz) = 1/(1 + h K),
  in (0, 1) for every h > 0: no bound on the gains or on Ts;
* a true plant whose gain is g times the model's moves s by g times the commanded increment
  (the free response taken equal): without the d~ emulation s_k+1 = s_k + g*(m*s_k - s_k), which
  does not alternate while g < 1/(1 - m) = 1 + 1/(h K);
* with the emulation (delta = s_k - p_k, p the s the last sample predicted) the loop over
  (s, p) is second order; Jury's conditions on its characteristic polynomial give the plant-gain
  ratios for which it is stable.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import sympy as sp

from pt_codegen.core.derivations import derivation
from pt_codegen.analysis.conditions.model import UNCHECKED, Condition, fmt, status_of
from pt_codegen.model.schemes import sampled_law


@dataclass(frozen=True)
class ImplicitLoop:
    m: sp.Expr  # s-multiplier per sample, nominal plant, in h and the gains
    m_sat: sp.Expr  # the same past the tanh's knee (tanh' = 0)
    g_monotone: sp.Expr  # g below which s does not alternate (no emulation)
    g_stable: sp.Expr  # g below which the loop with the d~ emulation is stable
    g_stable_low: sp.Expr  # g above which it is stable
    jacobian: sp.Matrix  # the (s, p) map
    charpoly: sp.Expr
    h: sp.Symbol
    g: sp.Symbol
    M: sp.Symbol  # the multiplier as a symbol in the forms above


@derivation
def implicit_loop(scheme: ModuleType) -> ImplicitLoop:
    """The derivations of the module docstring, from the scheme's backward-Euler residual."""
    res = sampled_law.backward_euler_residual(scheme)
    h = res.h
    mults = []
    for slope in (1, 0):
        R = res.R.replace(sp.tanh, lambda a: slope * a)  # linearised: R = a*z - s0 - delta
        (root,) = sp.solve(sp.Eq(R, 0), res.z)
        mults.append(sp.simplify(sp.diff(root, res.s0)))
        if sp.simplify(sp.diff(root, res.delta) - mults[-1]) != 0:
            raise AssertionError("the backward-Euler root is not m*(s0 + delta)")
    M, g, lam = sp.Symbol("m", positive=True), sp.Symbol("g", positive=True), sp.Symbol("lambda")
    s, p = sp.symbols("s p", real=True)
    # without emulation: s+ = s + g*(target - s), target = m*s
    (g_mono,) = sp.solve(sp.Eq(sp.diff(s + g * (M * s - s), s), 0), g)
    delta = s - p
    target = M * (s + delta) - delta  # the root with the emulated d~, less the d~ that arrives
    nxt = sp.Matrix([s + g * (target - s), target])  # (s, p): p+ = what the model predicts
    J = nxt.jacobian(sp.Matrix([s, p]))
    cp = sp.factor(J.charpoly(lam).as_expr())
    a1, a0 = (sp.expand(c) for c in sp.Poly(cp, lam).all_coeffs()[1:])
    # Jury (order 2): |a0| < 1, 1 + a1 + a0 > 0, 1 - a1 + a0 > 0; each is linear in g
    bounds = [sp.solve(sp.Eq(e, 0), g) for e in (1 + a1 + a0, 1 - a1 + a0, 1 - a0, 1 + a0)]
    roots = [sp.simplify(b[0]) for b in bounds if b]
    mv = mults[0]
    vals = {M: sp.Rational(1, 2)}
    upper = [r for r in roots if float(r.subs(vals)) > 1]
    lower = [r for r in roots if float(r.subs(vals)) <= 1]
    # the bounds are ratios of the same kind for every m in (0, 1): the order at m = 1/2 holds
    g_hi = sp.factor(min(upper, key=lambda r: float(r.subs(vals))).subs(M, mv))
    lo = max(lower, key=lambda r: float(r.subs(vals))) if lower else sp.Integer(0)
    g_lo = sp.Integer(0) if float(lo.subs(vals)) <= 0 else sp.factor(lo.subs(M, mv))
    return ImplicitLoop(mv, mults[1], sp.simplify(g_mono.subs(M, mv)), g_hi, g_lo, J, cp, h, g, M)


#: The plant-gain band the robustness grid of issue 8 covers (b0 of the true plant within +-20 %).
GAIN_BAND = (0.8, 1.2)


@dataclass(frozen=True)
class _RowInputs:
    """What the rows of :func:`implicit_rows` are evaluated at: the design's gains and Gamma2 range."""

    design: object
    group: str
    loop: ImplicitLoop
    nums: dict
    g2min: float
    g2max: float
    info: str  # appended to every note: "" when the design uses the implicit law

    def at(self, e: sp.Expr, g2: float) -> float:
        """``e`` at the design's gains and h = Ts*g2."""
        return float(e.xreplace({**self.nums, self.loop.h: self.design.Ts * g2}))

    def h_range(self) -> str:
        """The range of h = Ts*Gamma2 as a report cell."""
        return f"{fmt(self.design.Ts * self.g2min, 3)} .. {fmt(self.design.Ts * self.g2max, 3)}"


def _multiplier_row(r: _RowInputs) -> Condition:
    """The s-multiplier per sample lies in (0, 1) (information: it cannot fail)."""
    L = r.loop
    m_hi, m_lo, m_sat = r.at(L.m, r.g2max), r.at(L.m, r.g2min), r.at(L.m_sat, r.g2max)
    return Condition(
        "sampled.implicit.multiplier", r.group, "implicit law: s-multiplier per sample in (0, 1) (no Nyquist chatter)",
        "backward Euler of (28); derived", "condition",
        sp.And(sp.StrictLessThan(0, sp.Symbol("m")), sp.StrictLessThan(sp.Symbol("m"), 1), evaluate=False),
        (("m = " + sp.sstr(L.m), f"{fmt(m_hi, 3)} at Gamma2max, {fmt(m_lo, 3)} at Gamma2(0)"),
         ("past the knee 1/(1 + h k1)", fmt(m_sat, 3)), ("h = Ts*Gamma2", r.h_range())),
        status_of(all(0 < v < 1 for v in (m_hi, m_lo, m_sat))), gating=False,
        note="m = -(dR/ds0)/(dR/dz) of the linearised backward-Euler residual: positive and below 1 for every h > 0 "
             "and positive gains (so it cannot fail: information)" + r.info)


def _gain_ratio_rows(r: _RowInputs) -> list[Condition]:
    """The plant-gain ratios below which s does not alternate (no d~ emulation) and for which the
    (s, p) loop with the emulation is stable, against issue 8's band (information)."""
    L = r.loop
    g_mono = r.at(L.g_monotone, r.g2max)
    monotone = Condition(
        "sampled.implicit.gain_ratio_monotone", r.group, "plant-gain ratio g = b0_true/b0 below which s does not alternate (no d~ emulation)",
        "derived: s+ = s + g*(m*s - s)", "condition", sp.StrictLessThan(L.g, L.g_monotone, evaluate=False),
        (("1 + 1/(h K) at Gamma2max", fmt(g_mono, 4)),), status_of(g_mono > 1), gating=False,
        note="the law without its d~ emulation (notes' D); shown for reference" + r.info)
    g_hi = r.at(L.g_stable, r.g2max)
    band = GAIN_BAND
    stable = Condition(
        "sampled.implicit.gain_ratio_stable", r.group, f"plant-gain ratio band [{band[0]:g}, {band[1]:g}] inside the stable range of the (s, p) loop",
        "derived: Jury on the (s, p) map with the d~ emulation", "condition",
        sp.StrictLessThan(L.g, L.g_stable, evaluate=False),
        (("g_max at Gamma2max", fmt(g_hi, 4)), ("g_min", fmt(float(L.g_stable_low), 3)),
         ("characteristic polynomial", sp.sstr(L.charpoly))),
        status_of(g_hi > band[1] and float(L.g_stable_low) < band[0]), gating=False,
        note="g_max = 4/3 + 2/(3 h K) > 4/3 for every gain, so the band always lies inside (information); above 1 "
             "the stable loop alternates (a decaying mode); the band is issue 8's robustness grid" + r.info)
    return [monotone, stable]


def _newton_row(r: _RowInputs, scheme: ModuleType, used: bool) -> Condition:
    """The fixed Newton step count meets NEWTON_RTOL over the h range (gating when ``used``)."""
    res = sampled_law.backward_euler_residual(scheme)
    n, err = sampled_law.newton_iterations(res, r.nums, (r.design.Ts * r.g2min, r.design.Ts * r.g2max))
    return Condition(
        "sampled.implicit.newton", r.group, f"Newton root of the backward-Euler equation: {n} fixed steps",
        "derived; double vs longdouble over the grid", "condition",
        sp.LessThan(sp.Symbol("max|z_n - z|/|z|"), sampled_law.NEWTON_RTOL, evaluate=False),
        (("steps", str(n)), ("worst relative error", fmt(err, 3)), ("|r| range", "1e-06 .. 1e+09"),
         ("h range", r.h_range())),
        status_of(err <= sampled_law.NEWTON_RTOL), gating=used,
        note="monotone from the start sign(r)*max(|r|/(1 + hK), (|r| - h k2)/(1 + h k1)); the count is the "
             "smallest that meets the tolerance for the design's k0, k1, k2 (retuned gains: regenerate)" + r.info)


def _closed_loop_rows(design, group: str, prog) -> list[Condition]:
    """The spectral radius of the generated step's sampled closed loop with the true b0 at each
    end of GAIN_BAND (one unchecked row if the step cannot be built)."""
    from pt_codegen.lowering.discretize import build_step  # noqa: PLC0415 (cycle)
    from pt_codegen.analysis.conditions.sampled import closed_loop_map  # noqa: PLC0415

    try:
        prog = prog or build_step(design)
    except ValueError as exc:  # e.g. zoh refuses a non-Hurwitz observer polynomial
        return [Condition("sampled.implicit.closed_loop", group, "sampled closed loop with b0 off the model",
                          "build_step", "condition", None, (), UNCHECKED, note=f"no step: {exc}")]
    rows = []
    for gain in GAIN_BAND:
        cl = closed_loop_map(design, design.discretization, 1, prog, plant_gain=gain)
        rows.append(Condition(
            f"sampled.implicit.closed_loop.b0x{gain:g}", group, f"sampled closed loop with the true b0 = {gain:g} x the model's",
            "Jacobian of generated step + exact ZOH of (2)", "condition",
            sp.StrictLessThan(sp.Symbol("rho(Jcl)"), 1, evaluate=False),
            (("spectral radius", fmt(cl.spectral_radius)),), status_of(cl.spectral_radius < 1),
            note="tanh' = 1, origin, t >= max(T1, T2); the whole loop (plant, observer, law), not the scalar model"))
    return rows


def implicit_rows(design, scheme: ModuleType, group: str, prog=None) -> list:
    """Rows of the conditions report for ``design`` (gating when it uses the implicit law)."""
    from pt_codegen.analysis.conditions.ptsmc import sliding_derivation  # noqa: PLC0415

    used = design.controller == "implicit"
    L = implicit_loop(scheme)
    P = scheme.symbols()
    d = sliding_derivation(scheme)
    g2max = float(d.G2max.subs(P.mu2, design.param("mu2")))
    g2min = float(gamma_min(design))
    nums = {getattr(P, k): design.param(k) for k in ("k0", "k1", "k2")}
    info = "" if used else f"; not this design's law (design.controller = {design.controller})"
    r = _RowInputs(design, group, L, nums, g2min, g2max, info)
    rows = [_multiplier_row(r), *_gain_ratio_rows(r), _newton_row(r, scheme, used)]
    if used:
        rows += _closed_loop_rows(design, group, prog)
    return rows


def gamma_min(design) -> float:
    """Gamma2(0) = 1/(T2 + mu2): the smallest Gamma2, so the smallest h."""
    return 1.0 / (design.param("T2") + design.param("mu2"))
