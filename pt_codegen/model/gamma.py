"""Definition 2 (Zeng et al., 2025b): the bounded time-varying function Gamma(t), eq. (4).

Gamma is written once as a SymPy ``Piecewise``; every derivative is obtained by
differentiation, never typed.
"""
from __future__ import annotations

import sympy as sp


def gamma(t: sp.Expr, T: sp.Expr, mu: sp.Expr) -> sp.Expr:
    """Gamma(t) of eq. (4): 1/(T + mu - t) for 0 <= t < T, 1/mu for t >= T."""
    return sp.Piecewise((1 / (T + mu - t), t < T), (1 / mu, True))


def gamma_derivative(t: sp.Symbol, T: sp.Expr, mu: sp.Expr, order: int) -> sp.Expr:
    """The ``order``-th time derivative of :func:`gamma`, by symbolic differentiation."""
    return sp.diff(gamma(t, T, mu), t, order) if order else gamma(t, T, mu)


def gamma_phases(t: sp.Expr, T: sp.Expr, mu: sp.Expr) -> list[tuple[sp.Expr, sp.Expr]]:
    """The pieces of :func:`gamma` as (expression, condition) pairs in order; the last
    condition is ``True``.  Within a phase Gamma is one smooth expression, so its derivatives
    there are the derivatives of that piece."""
    return [(e, c) for e, c in gamma(t, T, mu).args]
