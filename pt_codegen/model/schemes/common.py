"""Pieces every scheme of this paper shares: the extended-state observer's state, the parameter
symbols, the T1 < T2 relation, the prescribed-time horizon, and the signed power of the
baselines' finite-time observers.

The signed power [x]^alpha := |x|^alpha * sign(x) of the finite-time observers (38), (42).

At x = 0 it is 0 for every alpha >= 0 (|0|^alpha is 1 for alpha = 0 and 0 otherwise, and
sign(0) = 0); with alpha = 0 it is sign(x).  Printed as ``pow(fabs(x), alpha)`` times a
three-way sign in C and ``math.pow(math.fabs(x), alpha)`` in Python: both call the C
library's ``pow``, so the two agree bit for bit.  Derivatives are not needed anywhere.
"""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

from pt_codegen.core.spec import ParamSpec

#: The observer state (x1, x2, d) estimates, their units and the param key of their start value.
ESO_STATE = ("xh1", "xh2", "xh3")
ESO_STATE_UNITS = {"xh1": "um", "xh2": "um/s", "xh3": "um/s^2"}
ESO_STATE_INIT = {"xh1": "xh1_0", "xh2": "xh2_0", "xh3": "dhat_0"}


def symbols_for(specs: list[ParamSpec], sections: tuple[str, ...] = ("observer", "controller")) -> SimpleNamespace:
    """One real SymPy symbol per key of ``sections`` in ``specs``, plus the plant's a0, a1, b0."""
    names = [s.key for s in specs if s.section in sections] + ["a0", "a1", "b0"]
    return SimpleNamespace(**{n: sp.Symbol(n, real=True) for n in names})


def t1_before_t2(values: dict[str, float]) -> list[tuple[str, str]]:
    """T1 < T2: the disturbance is estimated before the controller converges."""
    if not values["observer.T1"] < values["controller.T2"]:
        return [("observer.T1", "must be smaller than controller.T2 (T1 < T2: the disturbance is estimated before the controller converges)")]
    return []


def prescribed_horizon(P: SimpleNamespace) -> sp.Expr:
    """Time from which no time-varying gain changes any more: max(T1, T2)."""
    return sp.Max(P.T1, P.T2)


def prescribed_metric_times(design) -> tuple[float, float]:
    """Window starts of the metrics: max |d - d_hat| over t >= T1, max |e1| over t >= T2."""
    return design.param("T1"), design.param("T2")


def sig(x: sp.Expr, alpha: sp.Expr) -> sp.Expr:
    """[x]^alpha = |x|^alpha * sign(x)."""
    return sp.Abs(x) ** alpha * sp.sign(x)
