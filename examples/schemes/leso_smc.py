"""Worked example of docs/adding-a-scheme.md: a linear ESO plus a conventional SMC.

Linear extended-state observer (bandwidth parameterisation, Gao 2003) on the plant (2)::

    xt1  = y - xh1
    xh1' = xh2 + l1*wo*xt1
    xh2' = xh3 - a0*y - a1*v + b0*u + l2*wo^2*xt1
    xh3' = l3*wo^3*xt1

Its characteristic polynomial is s^3 + l1*wo*s^2 + l2*wo^2*s + l3*wo^3: the roots of
s^3 + l1 s^2 + l2 s + l3 scaled by wo, which is what the zoh discretization places
(``observer_polynomial`` and ``observer_gain`` returning wo).  Conventional sliding-mode
controller with a tanh boundary layer::

    e1 = y - xd,  e2 = x2 - xd',  s = e2 + c*e1
    u  = (1/b0)*(-c*e2 + xd'' + a0*y + a1*x2 - d_hat - k*s - eta*tanh(s/phi))

so that s' = d - d_hat - k*s - eta*tanh(s/phi) along (2).  No gain depends on time: no horizon,
no sample counter.  Registered with ``PT_CODEGEN_SCHEMES=examples/schemes/leso_smc.py``.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import sympy as sp

from pt_codegen.core.spec import any_real, positive
from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.schemes.common import ESO_STATE, ESO_STATE_INIT, ESO_STATE_UNITS, symbols_for

NAME = "leso_smc"
TITLE = "LESO-based SMC (worked example): linear ESO + conventional sliding-mode control"

SPECS = [
    positive(
        "observer",
        "wo",
        "1/s",
        "observer bandwidth: the poles are wo times the roots of s^3 + l1 s^2 + l2 s + l3",
    ),
    positive("observer", "l1", "-", "observer polynomial coefficient"),
    positive("observer", "l2", "-", "observer polynomial coefficient"),
    positive("observer", "l3", "-", "observer polynomial coefficient"),
    any_real("observer", "xh1_0", "um", "initial position estimate"),
    any_real("observer", "xh2_0", "um/s", "initial velocity estimate"),
    any_real("observer", "dhat_0", "um/s^2", "initial disturbance estimate"),
    positive("controller", "c", "1/s", "sliding variable s = e2 + c*e1"),
    positive("controller", "k", "1/s", "linear reaching gain"),
    positive("controller", "eta", "um/s^2", "reaching gain of the boundary layer"),
    positive("controller", "phi", "um/s", "boundary layer width: tanh(s/phi)"),
    positive(
        "evaluation",
        "t_obs",
        "s",
        "metrics: max |d - d_hat| is taken over t >= t_obs",
        runtime=False,
    ),
    positive(
        "evaluation", "t_ctrl", "s", "metrics: max |e1| is taken over t >= t_ctrl", runtime=False
    ),
]

STATE, STATE_UNITS, STATE_INIT = ESO_STATE, ESO_STATE_UNITS, ESO_STATE_INIT
DISCRETIZATIONS = ("zoh", "rk4", "euler")  # the observer is linear in xh: zoh is offered
CONTROLLERS = ("explicit",)  # no sampled-data law: (the law at t_k, held)
DELAYS = ("0",)
PRECISIONS = ("double",)
OBSERVER = "LESO"
OUTPUTS = [
    (Field("s", unit="um/s", doc="sliding variable s = e2 + c*e1"), "s"),
    (Field("e1", unit="um", doc="position tracking error y - xd"), "e1"),
]
SOURCE_NOTE = [
    "Worked example of docs/adding-a-scheme.md: a linear ESO (bandwidth parameterisation)",
    "and a conventional sliding-mode controller with a tanh boundary layer.",
]
HORIZON_COMMENT = ""
ZOH_NOTE = (
    "The zoh observer's pole pattern (l1, l2, l3) and the plant model are folded in; "
    "wo stays tunable."
)
PRESETS = Path(__file__).parent / "presets" / NAME


def symbols() -> SimpleNamespace:
    """One real SymPy symbol per observer/controller key, plus the plant's a0, a1, b0."""
    return symbols_for(SPECS)


def cross_checks(values: dict) -> list[tuple[str, str]]:
    """Relations between keys: the metrics' windows in order."""
    if not values["evaluation.t_obs"] <= values["evaluation.t_ctrl"]:
        return [("evaluation.t_obs", "must not be after evaluation.t_ctrl")]
    return []


def horizon(P: SimpleNamespace) -> None:
    """No gain depends on time: no sample counter."""
    return None


def metric_times(design) -> tuple[float, float]:
    """Window starts of the metrics, from ``[evaluation]``."""
    return design.get("evaluation.t_obs"), design.get("evaluation.t_ctrl")


def header_notes(design) -> list[str]:
    """Lines for the generated header."""
    return ["No gain depends on time: the step has no sample counter."]


def observer_gain(lb: LetBuilder, P: SimpleNamespace, t: sp.Expr, tag: str = "") -> sp.Expr:
    """The gain scale wo (constant: nothing to let)."""
    return P.wo


def observer_polynomial(P: SimpleNamespace) -> list[sp.Expr]:
    """[1, l1, l2, l3]: the observer's roots divided by the gain scale wo."""
    return [sp.Integer(1), P.l1, P.l2, P.l3]


def observer_rhs(P: SimpleNamespace, xh: list[sp.Expr], y, v, u, wo) -> list[sp.Expr]:
    """The linear ESO's right-hand side."""
    xt1 = y - xh[0]
    return [
        xh[1] + P.l1 * wo * xt1,
        xh[2] - P.a0 * y - P.a1 * v + P.b0 * u + P.l2 * wo**2 * xt1,
        P.l3 * wo**3 * xt1,
    ]


def controller(
    lb: LetBuilder, P: SimpleNamespace, t, y, x2, dhat, xd, xd_dot, xd_ddot
) -> sp.Symbol:
    """Named statements from e1 to the unlimited command u_raw."""
    e1 = lb.let("e1", y - xd, "position tracking error x1 - xd")
    e2 = lb.let("e2", x2 - xd_dot, "velocity tracking error x2 - xd'")
    s = lb.let("s", e2 + P.c * e1, "sliding variable s = e2 + c*e1")
    law = (
        -P.c * e2 + xd_ddot + P.a0 * y + P.a1 * x2 - dhat - P.k * s - P.eta * sp.tanh(s / P.phi)
    ) / P.b0
    return lb.let(
        "u_raw", law, "conventional SMC with a tanh boundary layer, before command limits"
    )
