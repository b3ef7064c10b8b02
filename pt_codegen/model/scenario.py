"""Reference trajectory and lumped disturbance of a design's ``[scenario]``, symbolic in t.

xd(t) = A*sin(2*pi*f*t + phi) + offset and d(t) = D*sin(2*pi*fd*(t + shift)) (section 4.1:
xd = 10 sin(20 pi t - pi/2) + 10, d = 5e5 sin(20 pi (t + 2))).  The reference's derivatives
are obtained by differentiation.
"""
from __future__ import annotations

from typing import Callable

import sympy as sp

from pt_codegen.design.design import Design

T = sp.Symbol("t", real=True)


def reference(design: Design) -> sp.Expr:
    g = design.get
    return g("scenario.xd_amplitude") * sp.sin(2 * sp.pi * g("scenario.xd_frequency") * T + g("scenario.xd_phase")) + g("scenario.xd_offset")


def disturbance(design: Design) -> sp.Expr:
    g = design.get
    return g("scenario.d_amplitude") * sp.sin(2 * sp.pi * g("scenario.d_frequency") * (T + g("scenario.d_time_shift")))


def reference_derivatives(design: Design) -> list[sp.Expr]:
    """[xd, xd', xd''] as expressions of t."""
    xd = reference(design)
    return [xd, sp.diff(xd, T), sp.diff(xd, T, 2)]


def numeric(exprs: list[sp.Expr]) -> Callable[[float], tuple[float, ...]]:
    """A fast float -> tuple function of t (math module)."""
    f = sp.lambdify(T, exprs, modules="math")
    return lambda t: tuple(f(t))
