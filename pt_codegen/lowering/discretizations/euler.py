"""Forward Euler: xh[k+1] = xh[k] + Ts*f(t_k, xh[k])."""
from __future__ import annotations

import sympy as sp

from pt_codegen.lowering.discretizations.base import Discretization, StepContext, model_rhs


class Euler(Discretization):
    """The observer's right-hand side at t_k, times Ts."""

    name = "euler"

    def __init__(self) -> None:
        self.gain = None

    def update(self, ctx: StepContext, u: sp.Expr) -> list[sp.Symbol]:
        lb, xh = ctx.lb, ctx.xh
        self.gain = ctx.scheme.observer_gain(lb, ctx.P, ctx.t)
        f = ctx.scheme.observer_rhs(ctx.P, xh, ctx.y, ctx.velocity(xh), u, self.gain)
        return [lb.let(f"{n}_next", x + ctx.Ts * fi, "forward Euler over Ts") for n, x, fi in zip(ctx.scheme.STATE, xh, f)]

    def prediction(self, ctx: StepContext) -> list[sp.Expr]:
        f0 = model_rhs(ctx, ctx.xh, ctx.u_prev, self.gain)
        return [x + ctx.Ts * fi for x, fi in zip(ctx.xh, f0)]
