"""Pieces every scheme of this paper shares: the extended-state observer's state, the parameter
symbols, the T1 < T2 relation and the prescribed-time horizon."""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

from pt_codegen.design.spec import ParamSpec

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
