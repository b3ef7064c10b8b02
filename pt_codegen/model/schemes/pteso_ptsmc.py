"""PTESO observer (paper-notes section 2) and PTSMC controller, eqs. (24)-(26).

Everything here is symbolic and written once.  The discretizations, the emitters, the
simulator and the conditions report all take their expressions from this module.

Observer (a reconstruction, see paper-notes section 2; the paper's eqs. (12)-(18) are missing
from its text)::

    rho    = rho0 * Gamma1(t)
    xt1    = y - xh1
    xh1'   = xh2 + l1*rho*xt1
    xh2'   = xh3 - a0*y - a1*v + b0*u + l2*rho^2*xt1
    xh3'   = l3*rho^3*xt1

with v the measured velocity, or v = xh2 where velocity is estimated.
"""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

from pt_codegen.model.timevarying import gamma, gamma_phases
from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.schemes import estimate, sampled_law
from pt_codegen.model.schemes.common import (ESO_STATE, ESO_STATE_INIT, ESO_STATE_UNITS, prescribed_horizon,
                     prescribed_metric_times, symbols_for, t1_before_t2)
from pt_codegen.core.spec import ParamSpec, any_real, positive, unit_interval

NAME = "pteso_ptsmc"
TITLE = "PTESO-based PTSMC (Yang et al.): prescribed-time ESO + prescribed-time sliding-mode control"

SPECS: list[ParamSpec] = [
    positive("observer", "l1", "-", "observer polynomial s^3 + l1 s^2 + l2 s + l3"),
    positive("observer", "l2", "-", "observer polynomial coefficient"),
    positive("observer", "l3", "-", "observer polynomial coefficient"),
    positive("observer", "rho0", "-", "observer gain scale: rho = rho0*Gamma1(t)"),
    unit_interval("observer", "mu1", "s", "regularisation time of Gamma1, in (0, 1)"),
    positive("observer", "T1", "s", "prescribed estimation time"),
    any_real("observer", "xh1_0", "um", "initial position estimate"),
    any_real("observer", "xh2_0", "um/s", "initial velocity estimate"),
    any_real("observer", "dhat_0", "um/s^2", "initial disturbance estimate"),
    positive("controller", "c1", "1/s", "sliding surface (25)"),
    positive("controller", "c2", "-", "sliding surface (25), multiplies Gamma2"),
    positive("controller", "k0", "um/s^2", "tanh width in (26)"),
    positive("controller", "k1", "-", "linear reaching gain in (26): s' = Gamma2*(d~ - k1*s - ...)"),
    positive("controller", "k2", "um/s^2", "tanh reaching gain in (26); (29) needs k2 > |d - d_hat|"),
    unit_interval("controller", "mu2", "s", "regularisation time of Gamma2, in (0, 1)"),
    positive("controller", "T2", "s", "prescribed convergence time"),
    ParamSpec("design", "dtilde", kind="str", choices=tuple(sampled_law.DTILDE), runtime=False, required=False,
              doc="implicit law: the last sample's prediction miss emulated as d~ in (28) ('emulate') or only "
                  "cancelled ('cancel', default)"),
    ParamSpec("design", "noise_std", lo=0.0, lo_open=False, runtime=False, required=False, unit="um",
              doc="standard deviation of the position sensor's noise the law is built for (0: none stated, the law "
                  "reads y; > 0: a filtered position, velocity measured and delay 0)"),
    ParamSpec("design", "estimate", kind="str", choices=estimate.ESTIMATES, runtime=False, required=False,
              doc="implicit law: the observer's estimate as it stands ('prior') or corrected along its steady "
                  "error under a ramp of d ('ramp', the default with the zoh observer; docs/robustness.md)"),
    ParamSpec("design", "ramp_gain", lo=0.0, hi=1.0, hi_open=False, runtime=False, required=False, unit="-",
              doc="implicit law with design.estimate = 'ramp': the gain of the innovation's first-order low-pass "
                  "the correction reads (1: none; default 0.02 with the velocity measured, 0.1 estimated)"),
    ParamSpec("design", "bias", kind="str", choices=sampled_law.BIAS, runtime=False, required=False,
              doc="implicit law: d' in the held-sample velocity bias: 'd_held' (0) or 'dhat_rate' (the "
                  "observer's d_hat')"),
    ParamSpec("design", "miss_gain", lo=0.0, hi=1.0, hi_open=False, runtime=False, required=False, unit="-",
              doc="implicit law: the share of the prediction miss its target cancels (default 1 with delay 0, "
                  "0.25 with delay 1; below about 0.5 the loop tolerates a one-sample delay error)"),
]

#: Discretizations of the observer this scheme supports (zoh: its observer is linear in xh).
DISCRETIZATIONS = ("euler", "rk4", "zoh")

#: Samplings of the control law this scheme supports (first: the default), see design.CONTROLLERS.
CONTROLLERS = ("implicit", "explicit")

#: Computation delays (samples, as design-file strings) this scheme supports.
DELAYS = ("0", "1")

#: Outputs after the common ones (u, u_raw, xhat1, xhat2, dhat): (field, statement it shows).
OUTPUTS: list[tuple[Field, str]] = [
    (Field("s", unit="um/s^2 (scaled)", doc="sliding variable, eq. (25)"), "s"),
    (Field("e1", unit="um", doc="position tracking error, eq. (24)"), "e1"),
    (Field("rho", unit="1/s", doc="observer gain scale rho0*Gamma1(t_k)"), "rho"),
]

#: Lines of the generated C file's opening comment that say where the equations come from.
SOURCE_NOTE = [
    'Equation numbers refer to Yang, Wang, Zhao and Wang, "Prescribed-time sliding mode control',
    'for nanopositioning stages via extended state observer"; the observer is the',
    "reconstruction of paper-notes section 2.",
]

#: Comment above the tick advance in the generated C.
HORIZON_COMMENT = "Advance time until every Gamma is constant; the counter never wraps."

#: Short name of the observer (comments of the generated code).
OBSERVER = "PTESO"

#: The scheme's gain conditions (a module of the analysis layer, named as data: the model
#: layer never imports analysis; :mod:`pt_codegen.analysis.conditions` resolves the name).
CONDITIONS = "pt_codegen.analysis.conditions.pteso_ptsmc"

STATE, STATE_UNITS, STATE_INIT = ESO_STATE, ESO_STATE_UNITS, ESO_STATE_INIT


def symbols() -> SimpleNamespace:
    """One real SymPy symbol per observer/controller key (plant included)."""
    return symbols_for(SPECS)


def cross_checks(values: dict) -> list[tuple[str, str]]:
    """T1 < T2, and the implicit law's options the design can take (:func:`.sampled_law.option_checks`)."""
    return t1_before_t2(values) + sampled_law.option_checks(values)


horizon = prescribed_horizon


metric_times = prescribed_metric_times


def header_notes(design) -> list[str]:
    """Scheme-specific lines for the generated header (none: Gamma is bounded by design)."""
    return []


# --- observer -------------------------------------------------------------------------------

def observer_gain(lb: LetBuilder, P: SimpleNamespace, t: sp.Expr, tag: str = "") -> sp.Symbol:
    """rho(t) = rho0*Gamma1(t) as named statements; ``tag`` distinguishes RK4 stage times."""
    at = "t" if not tag else sp.sstr(t)
    G1 = lb.let(f"Gamma1{tag}", gamma(t, P.T1, P.mu1), f"Gamma_1({at}), Definition 2, eq. (4) with T1, mu1")
    return lb.let(f"rho{tag}", P.rho0 * G1, f"rho({at}) = rho0*Gamma_1({at}) (paper-notes sec. 2)")


def observer_rhs(P: SimpleNamespace, xh: list[sp.Expr], y, v, u, rho) -> list[sp.Expr]:
    """Continuous PTESO right-hand side (xh1', xh2', xh3') at gain ``rho``."""
    xt1 = y - xh[0]
    return [
        xh[1] + P.l1 * rho * xt1,
        xh[2] - P.a0 * y - P.a1 * v + P.b0 * u + P.l2 * rho**2 * xt1,
        P.l3 * rho**3 * xt1,
    ]


def observer_polynomial(P: SimpleNamespace) -> list[sp.Expr]:
    """Coefficients [1, l1, l2, l3] of the observer's characteristic polynomial (per unit rho)."""
    return [sp.Integer(1), P.l1, P.l2, P.l3]


# --- controller -----------------------------------------------------------------------------

def surface_functions(P: SimpleNamespace, t: sp.Symbol):
    """z1, z2 = z1' and s of (25) over abstract functions of time Gamma2(t) and e1(t).

    z2 is obtained by differentiating z1, never typed.  Returns (G2, e1, z1, z2, s).
    """
    G2 = sp.Function("Gamma2")(t)
    e1 = sp.Function("e1")(t)
    z1 = G2 * e1
    z2 = sp.diff(z1, t)
    return G2, e1, z1, z2, sliding_surface(P, z1, z2, G2)


def sliding_surface(P: SimpleNamespace, z1, z2, G2) -> sp.Expr:
    """The prescribed-time sliding surface (25)."""
    return z2 + P.c1 * z1 + P.c2 * G2 * z1


def control_law(P: SimpleNamespace, x1, x2, dhat, xd_ddot, e1, e2, z1, z2, s, G2, dG2, ddG2) -> sp.Expr:
    """The control law (26), as printed in the paper."""
    return (1 / P.b0) * (
        P.a0 * x1 + P.a1 * x2 - dhat + xd_ddot
        - ddG2 / G2 * e1 - 2 * dG2 / G2 * e2
        - P.c1 / G2 * z2 - P.c2 * dG2 / G2 * z1 - P.c2 * z2
        - P.k1 * s - P.k2 * sp.tanh(s / P.k0)
    )


def controller(lb: LetBuilder, P: SimpleNamespace, t, y, x2, dhat, xd, xd_dot, xd_ddot) -> sp.Symbol:
    """Named statements from the errors to the unlimited command u_raw; returns u_raw.

    One branch per phase of Gamma2 (Definition 2): in each, Gamma2's piece and its derivatives
    (differentiated from that piece) go into (25) and (26), which SymPy simplifies (in the steady
    phase Gamma2' = Gamma2'' = 0 and those terms vanish; 1/Gamma2 becomes T2 + mu2 - t or mu2),
    and every power of the piece is written over the one named Gamma2, so each phase divides
    once for Gamma2.
    """
    e1 = lb.let("e1", y - xd, "position tracking error, eq. (24)")
    e2 = lb.let("e2", x2 - xd_dot, "velocity tracking error, eq. (24)")
    tt = sp.Symbol("tau", real=True)
    (piece_tr, cond_tr), (piece_ss, _) = gamma_phases(tt, P.T2, P.mu2)
    G2fun, e1fun, z1f, z2f, _ = surface_functions(P, t)

    def phase(piece: sp.Expr, when: str):
        def fill(arm: LetBuilder) -> None:
            G2 = piece.subs(tt, t)
            dG2, ddG2 = (sp.diff(piece, tt, k).subs(tt, t) for k in (1, 2))
            g = arm.let("Gamma2", G2, f"Gamma_2(t) for {when}, Definition 2, eq. (4) with T2, mu2")

            def over_g(expr: sp.Expr) -> sp.Expr:
                """Every power base^-k of the piece G2 = 1/base as g^k: one division per phase."""
                expr = sp.sympify(expr)
                if not (G2.is_Pow and G2.exp == -1):
                    return expr.subs(G2, g)
                return expr.replace(lambda e: e.is_Pow and e.base == G2.base and e.exp.is_Integer and e.exp < 0,
                                    lambda e: g ** (-e.exp))

            samples = {sp.Derivative(e1fun, t): e2, sp.Derivative(G2fun, t): dG2}
            z1 = arm.let("z1", over_g(z1f.subs(samples).subs({G2fun: G2, e1fun: e1})), "z1 = Gamma_2*e1 (sec. 3.2)")
            z2 = arm.let("z2", over_g(z2f.subs(samples).subs({G2fun: G2, e1fun: e1})),
                         "z2 = z1', differentiated symbolically")
            s = arm.let("s", over_g(sliding_surface(P, z1, z2, G2)), "prescribed-time sliding surface, eq. (25)")
            arm.let("u_raw", over_g(control_law(P, y, x2, dhat, xd_ddot, e1, e2, z1, z2, s, G2, dG2, ddG2)),
                    "PTSMC control law, eq. (26), before command limits")
        return fill

    _, u_raw = lb.branch(cond_tr.subs(tt, t), phase(piece_tr, "t < T2"),
                         phase(piece_ss, "t >= T2 (constant: Gamma_2' = Gamma_2'' = 0)"), ["s", "u_raw"],
                         "phase of Gamma_2: prescribed-time transient, or constant")
    return u_raw


def sampled_controller(lb: LetBuilder, P: SimpleNamespace, setup, y, x2, dhat, xd, xd_dot, xd_ddot):
    """The sampled-data law (``design.controller = "implicit"``): predictive backward Euler of
    (28) on this scheme's surface (25), see :mod:`.sampled_law`."""
    import sys

    return sampled_law.implicit_controller(lb, P, sys.modules[__name__], setup, y, x2, dhat, xd, xd_dot, xd_ddot)
