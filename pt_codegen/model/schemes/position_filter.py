"""The noise-aware position the implicit law reads (issue 18): a complementary filter of y.

With the velocity measured, the position over the last sample is known from the velocity
alone, up to a small remainder: x1_k = x1_(k-1) + Delta, Delta = the integral of x2 over the
sample.  Delta is derived here, not typed: x2 over the sample is the cubic Hermite interpolant of
its end values (v_(k-1), v_k) and end slopes (the accelerations of the plant (2),
:func:`pt_codegen.model.plant.plant_rhs`, under the held command and d_hat at each end; the
command cancels), integrated symbolically; Delta appears on both sides (through x1 at the far
end) and is solved for.  The filtered position

    x1f_k = x1p + K*(y_k - x1p),   x1p = x1f_(k-1) + Delta

passes the measurement noise with the gain sqrt(K/(2 - K)) (its standard deviation, white
noise) and adds the prediction's remainder divided by K.  ``design.noise_std`` (the standard
deviation of the position sensor's noise, um; 0: none stated, K = 1, the law reads y as before)
chooses K: the K in (0, 1] that minimises the derived bound  q/K + 3*sigma*sqrt(K/(2 - K)),
q the remainder's bound per sample (:func:`remainder_bound`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import scipy.optimize
import sympy as sp

from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.plant import plant_rhs

#: State the filter keeps between samples.
STATE = [
    Field("x1f", unit="um", doc="filtered position of the last sample (design.noise_std)"),
    Field("v_last", unit="um/s", doc="measured velocity of the last sample"),
    Field("dhat_last", unit="um/s^2", doc="d_hat of the last sample"),
]
#: How many standard deviations of the filtered noise the gain's bound counts.
NOISE_SIGMAS = 3.0


@dataclass(frozen=True)
class Increment:
    """Delta = the integral of x2 over one sample, in the end values v0, v1, d0, d1."""

    delta: sp.Expr
    v0: sp.Symbol
    v1: sp.Symbol
    d0: sp.Symbol
    d1: sp.Symbol


def increment(P: SimpleNamespace, Ts: sp.Expr) -> Increment:
    """Delta from the Hermite interpolant of x2 (end values and the plant's end accelerations)."""
    tau, v0, v1, g0, g1 = sp.symbols("tau v0 v1 g0 g1", real=True)
    d0, d1, x10, dx, u = sp.symbols("d0 d1 x10 dx u", real=True)
    c = sp.symbols("c0:4", real=True)
    p = sum(ci * tau**i for i, ci in enumerate(c))
    sol = sp.solve([p.subs(tau, 0) - v0, p.subs(tau, Ts) - v1, sp.diff(p, tau).subs(tau, 0) - g0,
                    sp.diff(p, tau).subs(tau, Ts) - g1], c, dict=True)[0]
    integral = sp.integrate(p.subs(sol), (tau, 0, Ts))
    acc = lambda x1, x2, d: plant_rhs(x1, x2, u, d, P.a0, P.a1, P.b0)[1]  # noqa: E731
    eq = sp.Eq(dx, integral.subs({g0: acc(x10, v0, d0), g1: acc(x10 + dx, v1, d1)}))
    delta = sp.solve(eq, dx)[0]
    if delta.has(u, x10):
        raise AssertionError("the position increment depends on the command or the position")
    return Increment(sp.simplify(delta), v0, v1, d0, d1)


def remainder_bound(Ts: float, jerk4: float) -> float:
    """q: the Hermite rule's remainder Ts^5/720 * max|x2''''| per sample (``jerk4``: that max)."""
    return Ts**5 / 720.0 * jerk4


def noise_gain(K: float) -> float:
    """Standard deviation of the filtered white noise per unit sigma: sqrt(K/(2 - K))."""
    return math.sqrt(K / (2.0 - K))


def filter_gain(sigma: float, q: float) -> float:
    """The K in (0, 1] that minimises q/K + NOISE_SIGMAS*sigma*noise_gain(K) (1 when sigma = 0)."""
    if sigma <= 0.0:
        return 1.0
    if q <= 0.0:
        raise ValueError("the position filter needs a positive remainder bound")
    f = lambda k: q / k + NOISE_SIGMAS * sigma * noise_gain(k)  # noqa: E731
    best = scipy.optimize.minimize_scalar(f, bounds=(1e-6, 1.0), method="bounded", options={"xatol": 1e-10})
    return float(min(1.0, best.x)) if f(best.x) < f(1.0) else 1.0


def filtered_position(lb: LetBuilder, inc: Increment, Ts: sp.Expr, K: sp.Expr, y, v, dhat, first: sp.Expr,
                      ) -> sp.Symbol:
    """Lets x1p and x1f (module docstring); at the first sample x1f = y (no last sample)."""
    last = [sp.Symbol(f.name, real=True) for f in STATE]
    step = inc.delta.xreplace({inc.v0: last[1], inc.v1: v, inc.d0: last[2], inc.d1: dhat})
    x1p = lb.let("x1p", last[0] + step, "position predicted from the last one and the measured velocity "
                 "(Hermite integral of x2, the plant's end accelerations)")
    return lb.let("x1_filt", sp.Piecewise((y, first), (x1p + K * (y - x1p), True)),
                  "filtered position: the prediction corrected by K*(y - x1p) (design.noise_std)")
