"""The position the step reads under a stated sensor noise (``design.noise_std``, issue 18).

With ``design.noise_std`` = 0 (the default) the step reads y, as it always did.  Above 0 (and
with the velocity measured, delay 0) the observer and the implicit law read the filtered position
of :mod:`pt_codegen.model.schemes.position_filter` instead: y as measured until T1 (the
observer converges on it), then x1f with the gain K_k = max(K, Ts/(t_k - T1 + Ts)), a running
mean of the samples since T1 until it reaches the design's K (the counter stops at max(T1, T2),
so K_k stays at the value it has then).  K minimises the filter's derived error bound for the
stated sigma and the remainder bound q of the position increment per sample: the Hermite rule's
Ts^5/720 * |x2''''|, x2'''' = (A^3 x')_2 along (2) under a held command and d (A from
``extended_matrices``), x' = (xd', xd'') at their largest over the scenario's reference.
"""
from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from pt_codegen.design.design import Design
from pt_codegen.ir.statements import Constant, Field
from pt_codegen.model import signals
from pt_codegen.model.plant import extended_matrices
from pt_codegen.model.schemes import position_filter

STATE: list[Field] = position_filter.STATE


def enabled(design: Design) -> bool:
    """Whether the step filters the position (design.noise_std > 0)."""
    return float(design.values.get("design.noise_std", 0.0) or 0.0) > 0.0


def check(design: Design) -> None:
    """The filter integrates the measured velocity over the last sample under the command applied
    then: it needs the velocity measured and delay 0 (ValueError otherwise)."""
    if design.velocity != "measured" or design.delay:
        raise ValueError("design.noise_std > 0 needs design.velocity = 'measured' and design.delay = 0 "
                         f"(got {design.velocity!r}, delay {design.delay})")


def jerk4_bound(design: Design) -> float:
    """max |x2''''| along (2) with u and d held, x' = (xd', xd'') of the scenario (1000 points a period)."""
    A = extended_matrices(*(sp.Float(design.param(k)) for k in ("a0", "a1", "b0")))[0][:2, :2]
    row = np.array((A**3)[1, :].tolist(), dtype=float).ravel()  # x2'''' = (A^3 x')_2
    _, d1, d2 = signals.reference_derivatives(design)
    f = signals.numeric([d1, d2])
    period = 1.0 / design.get("scenario.xd_frequency")
    return max(abs(float(row @ np.array(f(t)))) for t in np.linspace(0.0, period, 1000))


@functools.lru_cache(maxsize=64)
def _gain(sigma: float, Ts: float, jerk4: float) -> tuple[float, float]:
    q = position_filter.remainder_bound(Ts, jerk4)
    return position_filter.filter_gain(sigma, q), q


def gain(design: Design) -> tuple[float, float]:
    """(K, q) of the design: the filter gain and the remainder bound per sample [um]."""
    return _gain(float(design.values["design.noise_std"]), design.Ts, jerk4_bound(design))


def position(ctx) -> sp.Symbol:
    """Lets the filtered position (module docstring) in ``ctx.lb``; returns its symbol."""
    design, P, Ts, t = ctx.design, ctx.P, ctx.Ts, ctx.t
    check(design)
    K, _ = gain(design)
    k_const = sp.Symbol("K_pos", real=True)
    ctx.constants.append(Constant(k_const, K, f"position filter gain for design.noise_std = {design.values['design.noise_std']:g} um"))
    inc = position_filter.increment(P, Ts)
    kk = ctx.lb.let("K_k", sp.Max(k_const, Ts / (t - P.T1 + Ts)), "filter gain: a running mean since T1 until it reaches K_pos")
    return position_filter.filtered_position(ctx.lb, inc, Ts, kk, sp.Symbol("y", real=True), ctx.v, ctx.xh[2],
                                             sp.StrictLessThan(t, P.T1))


def next_state(ctx, x1f: sp.Symbol) -> dict[str, sp.Expr]:
    """The filter's next state: this sample's filtered position, velocity and d_hat."""
    return {"x1f": x1f, "v_last": ctx.v, "dhat_last": ctx.xh[2]}


def notes(design: Design) -> list[str]:
    """The header's line on the filter."""
    K, q = gain(design)
    return [f"Position: filtered for design.noise_std = {design.values['design.noise_std']:g} um "
            f"(gain K = {K:.4g}, noise gain sqrt(K/(2-K)) = {position_filter.noise_gain(K):.3g}, "
            f"remainder bound {q:.3g} um per sample, bias bound q/K = {q / K:.3g} um)."]

