"""SPTESO observer (38)-(39) and PTNSMC controller (40)-(41): the paper's first baseline.

Everything here is symbolic and written once; the discretizations, emitters and simulator
take their expressions from this module.

Observer (38), with Lambda and theta of (39) and [x]^alpha = |x|^alpha sign(x)::

    xt1  = y - xh1
    xh1' = xh2 + Lambda*theta*phi1*xt1 + (1 - Lambda)*zeta1*[xt1]^alpha1
    xh2' = xh3 - a0*y - a1*v + b0*u + Lambda*theta^2*phi2*xt1 + (1 - Lambda)*zeta2*[xt1]^alpha2
    xh3' = Lambda*theta^3*phi3*xt1 + (1 - Lambda)*zeta3*[xt1]^alpha3

The model part uses x1 and x2 (paper-notes sec. 3): y, and v = measured velocity, or v = xh2
where velocity is estimated.

Controller (40)-(41), with s_p built on Theta (T2), as paper-notes sec. 3 reads it::

    e1 = y - xd,  e2 = x2 - xd',  s_p = e2 + cp*Theta*e1
    u  = (1/b0)*(-cp*Theta'*e1 - cp*Theta*e2 - k3*Theta*s_p + xd'' + a0*y + a1*x2 - d_hat
                 - k4*sign(s_p))

Where theta and Theta grow without bound (the singularity at T1, T2)
    theta(t) = T1/(T1 - t) and Theta(t) = T2/(T2 - t) are evaluated only at the times the
    sampled step uses (t_k = k*Ts; for rk4 also t_k + Ts/2 and t_k + Ts) and are capped:
    theta <= theta_max, Theta <= Theta_max (run-time parameters, see
    :func:`pt_codegen.model.timevarying.inverse_time`).  The presets take cap = 2*T/Ts, the value at
    the last RK4 half-step before T: at exact grid times the cap never binds, so the sampled
    code evaluates the paper's functions there; it binds only when an evaluation time lies
    within Ts/2 of T (``k*Ts`` or ``k*Ts + Ts`` rounded to just below T, or a T off the grid),
    where the uncapped value would be up to ~1e16 (theta^3*phi3 ~ 1e56).  From T on,
    Lambda = 0 and theta = Theta = 1 exactly; Theta' is obtained by differentiating the capped
    function (0 where the cap binds).
At zero
    [0]^alpha = pow(0, alpha)*sign(0) = 0 for every alpha >= 0 (pow(0, 0) = 1 in C99 and in
    Python's math.pow, and sign(0) = 0); alpha3 = 0 makes the last term zeta3*sign(xt1).
Discretization
    zoh (the presets' choice): the PTESO's exact zero-order-hold observer for t < T1, poles at
    exp(theta_k*r_i*Ts) (r_i the roots of s^3 + phi1 s^2 + phi2 s + phi3), and from T1 on the
    exact ZOH model with the finite-time correction held at its implicit value, sign(xt1) as a
    projection (:mod:`.spteso_zoh`): bounded at 10 kHz with the paper's gains.  euler and rk4
    are the paper's equations stepped explicitly: on the linear phase-1 error dynamics RK4's
    stability region reaches theta ~ 18 (section 4.1 phi, Ts = 1e-4; ~32 for Table 1), Euler's
    ~10.5 (~23), so both diverge in the last samples before T1, where theta(t_k) passes that
    limit (tests/test_baselines.py measures it); after T1 the explicit sign term moves d_hat by
    zeta3*Ts per sample.
Controller (``design.controller``)
    implicit (default): the reaching law -k3*Theta*s_p - k4*sign(s_p) of (40) taken at the end
    of the sample, sign as a projection, and the target reached at t_k+1 under the ZOH model,
    with the proposed law's d~ emulation and held-sample velocity bias (:mod:`.projection`);
    explicit: (40) at t_k, held.
"""
from __future__ import annotations

import sys
from types import SimpleNamespace

import sympy as sp

from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.schemes.common import sig
from pt_codegen.model.schemes.common import (ESO_STATE, ESO_STATE_INIT, ESO_STATE_UNITS, prescribed_horizon,
                     prescribed_metric_times, symbols_for, t1_before_t2)
from pt_codegen.core.spec import ParamSpec, any_real, positive
from pt_codegen.model.timevarying import inverse_time, switch
from pt_codegen.model.schemes import projection
from pt_codegen.model.schemes import spteso_zoh

NAME = "spteso_ptnsmc"
TITLE = "SPTESO-based PTNSMC (baseline, eqs. (38)-(41)): switching prescribed-time ESO + prescribed-time nonsingular sliding-mode control"


def _exponent(section: str, key: str, doc: str) -> ParamSpec:
    return ParamSpec(section, key, lo=0.0, hi=1.0, lo_open=False, hi_open=True, unit="-", doc=doc)


def _cap(section: str, key: str, doc: str) -> ParamSpec:
    return ParamSpec(section, key, lo=1.0, lo_open=False, unit="-", doc=doc)


SPECS: list[ParamSpec] = [
    positive("observer", "phi1", "1/s", "linear gain of xh1' for t < T1, times theta, eq. (38)"),
    positive("observer", "phi2", "1/s^2", "linear gain of xh2' for t < T1, times theta^2, eq. (38)"),
    positive("observer", "phi3", "1/s^3", "linear gain of xh3' for t < T1, times theta^3, eq. (38)"),
    positive("observer", "zeta1", "um^(1-alpha1)/s", "finite-time gain of xh1' for t >= T1, eq. (38)"),
    positive("observer", "zeta2", "um^(1-alpha2)/s^2", "finite-time gain of xh2' for t >= T1, eq. (38)"),
    positive("observer", "zeta3", "um^(1-alpha3)/s^3", "finite-time gain of xh3' for t >= T1, eq. (38)"),
    _exponent("observer", "alpha1", "exponent of [xt1]^alpha1, in [0, 1)"),
    _exponent("observer", "alpha2", "exponent of [xt1]^alpha2, in [0, 1)"),
    _exponent("observer", "alpha3", "exponent of [xt1]^alpha3, in [0, 1); 0 gives sign(xt1)"),
    positive("observer", "T1", "s", "prescribed estimation time: Lambda, theta of (39)"),
    _cap("observer", "theta_max", "cap of theta(t) = T1/(T1 - t) near T1 (>= 1; 2*T1/Ts never binds on the grid)"),
    any_real("observer", "xh1_0", "um", "initial position estimate"),
    any_real("observer", "xh2_0", "um/s", "initial velocity estimate"),
    any_real("observer", "dhat_0", "um/s^2", "initial disturbance estimate"),
    positive("controller", "cp", "1/s", "sliding variable s_p = e2 + cp*Theta*e1, eq. (40)"),
    positive("controller", "k3", "1/s", "linear reaching gain (times Theta), eq. (40)"),
    positive("controller", "k4", "um/s^2", "switching gain, eq. (40)"),
    positive("controller", "T2", "s", "prescribed convergence time: Theta of (41)"),
    _cap("controller", "Theta_max", "cap of Theta(t) = T2/(T2 - t) near T2 (>= 1; 2*T2/Ts never binds on the grid)"),
]

#: zoh: exact ZOH before T1, implicit finite-time phase after (:mod:`.spteso_zoh`).
DISCRETIZATIONS = ("euler", "rk4", "zoh")

#: Samplings of the control law this scheme supports (first: the default), see design.CONTROLLERS.
CONTROLLERS = ("implicit", "explicit")
#: Precisions the generated step supports: the signed power [x]^alpha calls pow, which has no
#: generated float32 form (docs/elementary.md), so this scheme is double only.
PRECISIONS = ("double",)

#: Header note of the zoh observer (what is folded).
ZOH_NOTE = ("The zoh observer's pole pattern (phi1, phi2, phi3), the exponents and the plant model are folded in; "
            "T1, theta_max and zeta1..zeta3 stay tunable.")

#: Computation delays (samples, as design-file strings) this scheme supports.
DELAYS = ("0",)

OUTPUTS: list[tuple[Field, str]] = [
    (Field("s", unit="um/s", doc="sliding variable s_p = e2 + cp*Theta*e1, eq. (40)"), "s"),
    (Field("e1", unit="um", doc="position tracking error y - xd"), "e1"),
    (Field("theta", unit="-", doc="observer time-varying gain theta(t_k), eq. (39), capped"), "theta"),
    (Field("Theta", unit="-", doc="controller time-varying gain Theta(t_k), eq. (41), capped"), "Theta"),
]

SOURCE_NOTE = [
    'Equation numbers refer to Yang, Wang, Zhao and Wang, "Prescribed-time sliding mode control',
    'for nanopositioning stages via extended state observer"; this is its baseline',
    "SPTESO (38)-(39) + PTNSMC (40)-(41), read as in paper-notes section 3.",
]

HORIZON_COMMENT = "Advance time until Lambda, theta and Theta are constant; the counter never wraps."

#: Short name of the observer (comments of the generated code).
OBSERVER = "SPTESO"

#: The scheme's gain conditions (a module of the analysis layer, named as data: the model
#: layer never imports analysis; :mod:`pt_codegen.analysis.conditions` resolves the name).
CONDITIONS = "pt_codegen.analysis.conditions.spteso_ptnsmc"

STATE, STATE_UNITS, STATE_INIT = ESO_STATE, ESO_STATE_UNITS, ESO_STATE_INIT


def symbols() -> SimpleNamespace:
    """One real SymPy symbol per observer/controller key (plant included)."""
    return symbols_for(SPECS)


def cross_checks(values: dict) -> list[tuple[str, str]]:
    """T1 < T2, and the exponents zoh needs."""
    return t1_before_t2(values) + spteso_zoh.check_exponents(values)


horizon = prescribed_horizon


metric_times = prescribed_metric_times


def header_notes(design) -> list[str]:
    """How the generated step treats the singular gains and the signed powers at zero."""
    T1, T2, ts = design.param("T1"), design.param("T2"), design.Ts
    return [
        "theta(t) = T1/(T1 - t) (39) and Theta(t) = T2/(T2 - t) (41) are unbounded at T1, T2: the",
        "step evaluates them only at its own times (t_k; rk4 also t_k + Ts/2, t_k + Ts) and caps",
        f"them at theta_max, Theta_max (defaults {design.param('theta_max'):g}, {design.param('Theta_max'):g}; "
        f"2*T/Ts = {2 * T1 / ts:g}, {2 * T2 / ts:g} is never",
        "reached at exact grid times before T, so the cap only catches a time rounded to just",
        "below T or a T off the grid).  From T on: Lambda = 0, theta = Theta = 1.",
        "[x]^alpha = pow(fabs(x), alpha)*sign(x): 0 at x = 0; alpha = 0 gives sign(x).",
    ]


# --- observer -------------------------------------------------------------------------------

def observer_gain(lb: LetBuilder, P: SimpleNamespace, t: sp.Expr, tag: str = "") -> tuple[sp.Symbol, sp.Symbol]:
    """(Lambda(t), theta(t)) of (39) as named statements; ``tag`` distinguishes RK4 stage times."""
    at = "t" if not tag else sp.sstr(t)
    lam = lb.let(f"Lambda{tag}", switch(t, P.T1), f"Lambda({at}), eq. (39): 1 before T1, 0 from T1 on")
    theta = lb.let(f"theta{tag}", inverse_time(t, P.T1, P.theta_max), f"theta({at}), eq. (39), capped at theta_max")
    return lam, theta


def zoh_gain_scale(gain) -> sp.Symbol:
    """What multiplies the roots of s^3 + phi1 s^2 + phi2 s + phi3 in the linear phase: theta."""
    return gain[1]


def observer_polynomial(P: SimpleNamespace) -> list[sp.Expr]:
    """[1, phi1, phi2, phi3]: (38) for t < T1 has the poles theta(t) times its roots."""
    return [sp.Integer(1), P.phi1, P.phi2, P.phi3]


def zoh_update(lb: LetBuilder, P: SimpleNamespace, gain, xh, y, u, z) -> list[sp.Symbol]:
    """The zoh observer update (see :mod:`.spteso_zoh`)."""
    return spteso_zoh.update(lb, sys.modules[__name__], P, gain, xh, y, u, z)


def observer_rhs(P: SimpleNamespace, xh: list[sp.Expr], y, v, u, gain) -> list[sp.Expr]:
    """Continuous SPTESO right-hand side (38) at gains ``gain`` = (Lambda, theta)."""
    lam, theta = gain
    xt1 = y - xh[0]
    return [
        xh[1] + lam * theta * P.phi1 * xt1 + (1 - lam) * P.zeta1 * sig(xt1, P.alpha1),
        xh[2] - P.a0 * y - P.a1 * v + P.b0 * u + lam * theta**2 * P.phi2 * xt1 + (1 - lam) * P.zeta2 * sig(xt1, P.alpha2),
        lam * theta**3 * P.phi3 * xt1 + (1 - lam) * P.zeta3 * sig(xt1, P.alpha3),
    ]


# --- controller -----------------------------------------------------------------------------

def sliding_variable(P: SimpleNamespace, e1, e2, Theta) -> sp.Expr:
    """s_p below (40), with Theta (paper-notes sec. 3)."""
    return e2 + P.cp * Theta * e1


def surface_functions(P: SimpleNamespace, t: sp.Symbol):
    """s_p over abstract functions of time Theta(t) and e1(t): returns (Theta, e1, s_p)."""
    Th = sp.Function("Theta")(t)
    e1 = sp.Function("e1")(t)
    return Th, e1, sliding_variable(P, e1, sp.diff(e1, t), Th)


def control_law(P: SimpleNamespace, x1, x2, dhat, xd_ddot, e1, e2, s, Theta, dTheta) -> sp.Expr:
    """The PTNSMC control law (40), as printed in the paper."""
    return (1 / P.b0) * (
        -P.cp * dTheta * e1 - P.cp * Theta * e2 - P.k3 * Theta * s
        + xd_ddot + P.a0 * x1 + P.a1 * x2 - dhat - P.k4 * sp.sign(s)
    )


def controller(lb: LetBuilder, P: SimpleNamespace, t, y, x2, dhat, xd, xd_dot, xd_ddot,
               implicit: "projection.Model | None" = None):
    """Named statements from Theta to the unlimited command u_raw; returns u_raw, or with
    ``implicit`` (the one-sample ZOH model) the :class:`.sampled_law.Law` of the implicit law: the
    reaching law at the sample's end with the emulated d~, sign as a projection, the target
    reached at t_k+1 under the model (:func:`.projection.predictive_law`)."""
    tt = sp.Symbol("tau", real=True)
    Thf = inverse_time(tt, P.T2, P.Theta_max)
    Th = lb.let("Theta", Thf.subs(tt, t), "Theta(t), eq. (41), capped at Theta_max")
    dTh = lb.let("dTheta", sp.diff(Thf, tt).subs(tt, t), "Theta'(t), differentiated from (41)")
    e1 = lb.let("e1", y - xd, "position tracking error x1 - xd")
    if implicit is not None:
        e2, bias = projection.held_velocity_error(lb, P, implicit, x2, xd_dot, xd_ddot)
    else:
        e2 = lb.let("e2", x2 - xd_dot, "velocity tracking error x2 - xd'")
    s = lb.let("s", sliding_variable(P, e1, e2, Th), "s_p = e2 + cp*Theta*e1, below (40)")
    law = lambda s_r: control_law(P, y, x2, dhat, xd_ddot, e1, e2, s_r, Th, dTh)  # noqa: E731
    if implicit is not None:
        Th_n = lb.let("Theta_next", Thf.subs(tt, implicit.t_next), "Theta(t_k+1), eq. (41), capped at Theta_max")
        return projection.predictive_law(lb, law, s, sliding_variable(P, e1, e2, Th), e2, P.b0,
                                         lambda a, b: sliding_variable(P, a, b, Th_n), [y, x2, dhat],
                                         (xd, xd_dot, xd_ddot), implicit, "PTNSMC (40)", bias)
    return lb.let("u_raw", law(s), "PTNSMC control law, eq. (40), before command limits")
