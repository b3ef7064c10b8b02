"""The time-varying functions: Gamma(t) of (4) (Definition 2, Zeng et al., 2025b) of the PTESO
and PTSMC, and the baselines' Lambda(t), theta(t) of (39) and Theta(t) of (41).

Each is written once as a SymPy ``Piecewise``; derivatives are obtained by differentiation,
never typed.

The baselines' theta and Theta:

theta(t) = T/(T - t) grows without bound as t -> T from below.  A sampled (or numerically
integrated) implementation evaluates it at the times it is given, and ``k*Ts`` (or an RK4
stage time ``k*Ts + Ts``) may round to a double just below T, where T/(T - t) is ~1e16.  So the
function used here carries a cap: ``inverse_time(t, T, cap)`` is

    T/(T - t)   while cap*(T - t) > T      (the paper's function, below the cap)
    cap         for the rest of [0, T)     (never above the cap: bounded whatever t is)
    1           for t >= T

The cap is a design parameter (``theta_max`` / ``Theta_max``).  The presets choose
``cap = 2*T/Ts``: the value T/(T - t) takes at the last RK4 half-step before T when T is a
multiple of Ts/2, so on the exact sample grid (and RK4 stage grid) the cap never binds and the
sampled code evaluates the paper's function; it binds only where rounding, or a T off the
grid, puts an evaluation time closer to T than Ts/2.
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


def switch(t: sp.Expr, T: sp.Expr) -> sp.Expr:
    """Lambda(t) of (39): 1 for t < T, 0 from T on."""
    return sp.Piecewise((sp.Integer(1), t < T), (sp.Integer(0), True))


def inverse_time(t: sp.Expr, T: sp.Expr, cap: sp.Expr) -> sp.Expr:
    """theta(t) of (39) (or Theta(t) of (41)) with T/(T - t) capped at ``cap`` (>= 1)."""
    return sp.Piecewise((T / (T - t), cap * (T - t) > T), (cap, t < T), (sp.Integer(1), True))
