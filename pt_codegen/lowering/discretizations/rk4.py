"""Classical Runge-Kutta over Ts, the observer's time-varying gains (the scheme's
``observer_gain``) evaluated at t, t + Ts/2 (stages b and c) and t + Ts.

(A branch that shares the gain at t_k among the stages once t >= the horizon was measured and
dropped: 10 instructions fewer per steady sample, 51 more per transient one with gcc -O2.)
"""
from __future__ import annotations

from typing import Callable, Sequence

import sympy as sp

from pt_codegen.ir.statements import LetBuilder
from pt_codegen.lowering.discretizations.base import Discretization, StepContext, model_rhs

#: Stage tags and the fraction of Ts at which each stage's state is taken (a: the start).
STAGES = (("a", None), ("b", sp.Rational(1, 2)), ("c", sp.Rational(1, 2)), ("d", sp.Integer(1)))

Slope = Callable[[int, list], list]
Namer = Callable[[str, str, int, sp.Expr], sp.Expr]


def rk4(x: Sequence[sp.Expr], Ts: sp.Expr, slope: Slope, name: Namer | None = None) -> list[sp.Expr]:
    """One classical RK4 step of x' = f from ``x`` over ``Ts``; ``slope(i, xs)`` is f at stage
    i (0..3) at state ``xs``.  ``name(kind, tag, j, expr)`` (kind ``xs`` or ``f``, stage tag
    a..d, component j) may name the stage values; without it they stay expressions.  Returns
    x + Ts/6*(ka + 2*kb + 2*kc + kd)."""
    keep = name or (lambda kind, tag, j, e: e)
    ks: list[list[sp.Expr]] = []
    xs = list(x)
    for i, (tag, frac) in enumerate(STAGES):
        if frac is not None:
            xs = [keep("xs", tag, j, xj + frac * Ts * k) for j, (xj, k) in enumerate(zip(x, ks[-1]))]
        ks.append([keep("f", tag, j, fj) for j, fj in enumerate(slope(i, xs))])
    return [xj + Ts / 6 * (ka + 2 * kb + 2 * kc + kd) for xj, ka, kb, kc, kd in zip(x, *ks)]


class RK4(Discretization):
    """Classical RK4 of the observer; the prediction is the same helper on the model alone."""

    name = "rk4"

    def __init__(self) -> None:
        self.gain = None

    def update(self, ctx: StepContext, u: sp.Expr) -> list[sp.Symbol]:
        scheme, P, t, Ts, lb = ctx.scheme, ctx.P, ctx.t, ctx.Ts, ctx.lb
        gain = self.gain = scheme.observer_gain(lb, P, t)
        mid = scheme.observer_gain(lb, P, t + Ts / 2, "_mid")
        end = scheme.observer_gain(lb, P, t + Ts, "_end")
        return self._stages(ctx, lb, u, (gain, mid, mid, end))

    def _stages(self, ctx: StepContext, lb: LetBuilder, u: sp.Expr, gains: tuple) -> list[sp.Symbol]:
        scheme = ctx.scheme
        observer = scheme.OBSERVER

        def name(kind: str, tag: str, j: int, expr: sp.Expr) -> sp.Symbol:
            what = f"RK4 stage {tag} state" if kind == "xs" else f"RK4 stage {tag}: {observer} right-hand side"
            return lb.let(f"{kind}_{tag}{j + 1}", expr, what)

        def slope(i: int, xs: list) -> list:
            return scheme.observer_rhs(ctx.P, xs, ctx.y, ctx.velocity(xs), u, gains[i])

        nxt = rk4(ctx.xh, ctx.Ts, slope, name)
        return [lb.let(f"{n}_next", e, "classical RK4 over Ts") for n, e in zip(scheme.STATE, nxt)]

    def prediction(self, ctx: StepContext) -> list[sp.Expr]:
        # the gain's value does not matter (no innovation), so the gain at t_k stands for all stages
        return rk4(ctx.xh, ctx.Ts, lambda i, xs: model_rhs(ctx, xs, ctx.u_prev, self.gain))
