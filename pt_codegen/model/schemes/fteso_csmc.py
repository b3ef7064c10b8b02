"""FTESO observer (42) and conventional sliding-mode controller CSMC (43): the paper's second
baseline (experiment, section 4.2).

Everything here is symbolic and written once.  Observer (42), [x]^alpha = |x|^alpha sign(x)::

    xt1  = y - xh1
    xh1' = xh2 + eta1*xt1
    xh2' = xh3 - a0*y - a1*v + b0*u + eta2*[xt1]^alpha1
    xh3' = eta3*[xt1]^alpha2

(the paper's bar-eta and bar-alpha), the model part on x1 and x2 (paper-notes sec. 3): y, and
v = measured velocity or v = xh2 where velocity is estimated.  Controller (43)::

    e1 = y - xd,  e2 = x2 - xd',  s_c = e2 + cc*e1
    u  = (1/b0)*(-cc*e2 + xd'' + a0*y + a1*x2 - d_hat - k5*s_c - k6*sign(s_c))

No gain depends on time, so the step has no sample counter.  At zero, [0]^alpha = 0
(pow(0, alpha) = 0 for alpha > 0, sign(0) = 0).

Controller: ``implicit`` (default) takes the reaching law -k5*s_c - k6*sign(s_c) at the end of
the sample, sign as a projection (:mod:`.projection`); ``explicit`` is (43) at t_k.

Discretization: euler or rk4 (no zoh: the observer is nonlinear in xh).  The preset takes rk4:
in closed loop at 10 kHz (Table 1 gains, nominal plant, 5 Hz sine) its max |d - d_hat| after
t_obs was 2.9e5 against 3.4e5 for Euler, the continuous design's being 2.4e5.

The scheme has no prescribed time; ``[evaluation] t_obs, t_ctrl`` only set where the metrics'
windows start (max |d - d_hat| over t >= t_obs, max |e1| over t >= t_ctrl).  The presets use
the other schemes' T1, T2 of Table 1, since the paper tuned all three to matched settling times.
"""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.schemes.common import sig
from pt_codegen.model.schemes.common import ESO_STATE, ESO_STATE_INIT, ESO_STATE_UNITS, symbols_for
from pt_codegen.core.spec import ParamSpec, any_real, positive
from pt_codegen.model.schemes import projection

NAME = "fteso_csmc"
TITLE = "FTESO-based CSMC (baseline, eqs. (42)-(43)): finite-time ESO + conventional sliding-mode control"


def _exponent(key: str, doc: str) -> ParamSpec:
    return ParamSpec("observer", key, lo=0.0, hi=1.0, unit="-", doc=doc)


SPECS: list[ParamSpec] = [
    positive("observer", "eta1", "1/s", "linear gain of xh1', eq. (42)"),
    positive("observer", "eta2", "um^(1-alpha1)/s^2", "gain of [xt1]^alpha1 in xh2', eq. (42)"),
    positive("observer", "eta3", "um^(1-alpha2)/s^3", "gain of [xt1]^alpha2 in xh3', eq. (42)"),
    _exponent("alpha1", "exponent bar-alpha1 of (42), in (0, 1)"),
    _exponent("alpha2", "exponent bar-alpha2 of (42), in (0, 1)"),
    any_real("observer", "xh1_0", "um", "initial position estimate"),
    any_real("observer", "xh2_0", "um/s", "initial velocity estimate"),
    any_real("observer", "dhat_0", "um/s^2", "initial disturbance estimate"),
    positive("controller", "cc", "1/s", "sliding variable s_c = e2 + cc*e1, eq. (43)"),
    positive("controller", "k5", "1/s", "linear reaching gain, eq. (43)"),
    positive("controller", "k6", "um/s^2", "switching gain, eq. (43)"),
    positive("evaluation", "t_obs", "s", "metrics: max |d - d_hat| is taken over t >= t_obs", runtime=False),
    positive("evaluation", "t_ctrl", "s", "metrics: max |e1| is taken over t >= t_ctrl", runtime=False),
]

#: zoh is not offered: the observer is nonlinear in xh ([xt1]^alpha).
DISCRETIZATIONS = ("euler", "rk4")

#: Samplings of the control law this scheme supports (first: the default), see design.CONTROLLERS:
#: implicit takes the reaching law at the sample's end, sign as a projection (:mod:`.projection`).
CONTROLLERS = ("implicit", "explicit")
#: Precisions the generated step supports: the signed power [x]^alpha calls pow, which has no
#: generated float32 form (docs/elementary.md), so this scheme is double only.
PRECISIONS = ("double",)

#: Computation delays (samples, as design-file strings) this scheme supports.
DELAYS = ("0",)

OUTPUTS: list[tuple[Field, str]] = [
    (Field("s", unit="um/s", doc="sliding variable s_c = e2 + cc*e1, eq. (43)"), "s"),
    (Field("e1", unit="um", doc="position tracking error y - xd"), "e1"),
]

SOURCE_NOTE = [
    'Equation numbers refer to Yang, Wang, Zhao and Wang, "Prescribed-time sliding mode control',
    'for nanopositioning stages via extended state observer"; this is its baseline',
    "FTESO (42) + CSMC (43).",
]

HORIZON_COMMENT = ""

#: Short name of the observer (comments of the generated code).
OBSERVER = "FTESO"

#: The scheme's gain conditions (a module of the analysis layer, named as data: the model
#: layer never imports analysis; :mod:`pt_codegen.analysis.conditions` resolves the name).
CONDITIONS = "pt_codegen.analysis.conditions.fteso_csmc"

STATE, STATE_UNITS, STATE_INIT = ESO_STATE, ESO_STATE_UNITS, ESO_STATE_INIT


def symbols() -> SimpleNamespace:
    """One real SymPy symbol per observer/controller key (plant included)."""
    return symbols_for(SPECS)


def cross_checks(values: dict[str, float]) -> list[tuple[str, str]]:
    """Relations between keys: none for this scheme."""
    return []


def horizon(P: SimpleNamespace) -> None:
    """No gain depends on time: no horizon, no sample counter."""
    return None


def metric_times(design) -> tuple[float, float]:
    """Window starts of the metrics, from ``[evaluation]``."""
    return design.get("evaluation.t_obs"), design.get("evaluation.t_ctrl")


def header_notes(design) -> list[str]:
    """How the generated step treats the signed powers at zero."""
    return [
        "No gain depends on time: the step has no sample counter.",
        "[x]^alpha = pow(fabs(x), alpha)*sign(x): 0 at x = 0.",
    ]


# --- observer -------------------------------------------------------------------------------

def observer_gain(lb: LetBuilder, P: SimpleNamespace, t: sp.Expr, tag: str = "") -> None:
    """The FTESO's gains are constant: nothing to let."""
    return None


def observer_rhs(P: SimpleNamespace, xh: list[sp.Expr], y, v, u, gain) -> list[sp.Expr]:
    """Continuous FTESO right-hand side (42); ``gain`` is unused (None)."""
    xt1 = y - xh[0]
    return [
        xh[1] + P.eta1 * xt1,
        xh[2] - P.a0 * y - P.a1 * v + P.b0 * u + P.eta2 * sig(xt1, P.alpha1),
        P.eta3 * sig(xt1, P.alpha2),
    ]


# --- controller -----------------------------------------------------------------------------

def sliding_variable(P: SimpleNamespace, e1, e2) -> sp.Expr:
    """s_c below (43)."""
    return e2 + P.cc * e1


def control_law(P: SimpleNamespace, x1, x2, dhat, xd_ddot, e2, s) -> sp.Expr:
    """The CSMC control law (43), as printed in the paper."""
    return (1 / P.b0) * (
        -P.cc * e2 + xd_ddot + P.a0 * x1 + P.a1 * x2 - dhat - P.k5 * s - P.k6 * sp.sign(s)
    )


def controller(lb: LetBuilder, P: SimpleNamespace, t, y, x2, dhat, xd, xd_dot, xd_ddot,
               implicit: "projection.Model | None" = None):
    """Named statements from e1 to the unlimited command u_raw; returns u_raw, or with
    ``implicit`` (the one-sample ZOH model) the :class:`.sampled_law.Law` of the implicit law: the
    reaching law at the sample's end with the emulated d~, sign as a projection, the target
    reached at t_k+1 under the model (:func:`.projection.predictive_law`)."""
    e1 = lb.let("e1", y - xd, "position tracking error x1 - xd")
    if implicit is not None:
        e2, bias = projection.held_velocity_error(lb, P, implicit, x2, xd_dot, xd_ddot)
    else:
        e2 = lb.let("e2", x2 - xd_dot, "velocity tracking error x2 - xd'")
    s = lb.let("s", sliding_variable(P, e1, e2), "s_c = e2 + cc*e1, below (43)")
    law = lambda s_r: control_law(P, y, x2, dhat, xd_ddot, e2, s_r)  # noqa: E731
    if implicit is not None:
        return projection.predictive_law(lb, law, s, sliding_variable(P, e1, e2), e2, P.b0,
                                         lambda a, b: sliding_variable(P, a, b), [y, x2, dhat],
                                         (xd, xd_dot, xd_ddot), implicit, "CSMC (43)", bias)
    return lb.let("u_raw", law(s), "CSMC control law, eq. (43), before command limits")
