"""The implicit (projection) discretization of a sliding-mode reaching law with sign(), after
Acary and Brogliato (Systems & Control Letters 59, 2010): ``design.controller = "implicit"`` of
the baselines PTNSMC (40) and CSMC (43).

Both laws cancel the model and leave, along the plant, s' = dtilde + rho(s, sign(s)) with a
reaching law that is linear in s and in sign(s): rho = -a*s - b*sign(s) (PTNSMC: a = k3*Theta,
b = k4; CSMC: a = k5, b = k6).  Explicitly sampled, sign(s_k) switches the command by 2*b/b0 from
one sample to the next whenever s_k changes sign: chattering at any Ts.  The implicit law takes
the reaching law at the end of the sample, backward Euler with the set-valued sign::

    s+ = s_k + Ts*(-a*s+ - b*sigma),   sigma in Sign(s+)

whose unique solution is closed form, with no iteration: sigma = the projection of s_k/(Ts*b) onto
[-1, 1] and s+ = (s_k - Ts*b*sigma)/(1 + Ts*a) (0 when |s_k| <= Ts*b).  As the proposed scheme's
sampled-data law does, the command then reaches s+ at t_k+1 under the nominal ZOH model of the
observer (x(t_k+1) = Phi*(y, x2, d_hat) + Bd*u, u held; x_d by Taylor, x_d'' held), rather than
through the continuous-time cancellation evaluated at t_k (:func:`predictive_law`; the surface
is linear in the errors, so u is one division).  Everything is derived here from the scheme's
law and surface: the reaching law is the part of b0*(ds/de2)*u that depends on s and sign(s)
(x2' = ... + b0*u, so ds'/du = b0*ds/de2), checked to be linear in both; s+ and the threshold
come from sympy's solve.  :func:`implicit_law` is the projection without the prediction (the
scheme's own law with s+ and sigma substituted), kept for comparison.

The law gets the two sample-level treatments of the proposed scheme's sampled-data law
(:mod:`.sampled_law`), by the same rules and from the same derivations:

* **d~ emulation** (state ``s_pred``): delta = s_k - (the s the last sample predicted for t_k
  under the model with the applied u) is Ts*d~, what the model missed.  The backward-Euler step
  starts from s_k + delta_in, delta held to |delta_in| <= Ts*b (the set where the sign term still
  makes s^2 decrease: the proposed law holds its d~ to k2 the same way), and the command aims at
  s+ - delta (the whole miss arrives again, unpredicted).  Without it a miss of Ts*b per sample
  cancels the reaching step exactly and s stops moving: on the stage, after T1, with
  |d - d_hat| > k4 (the SPTESO's d_hat slewing at its limit zeta3), SPTESO-PTNSMC sat at
  s ~ 1.5e3 um/s for 0.3 s and its composite-signal MPTE was 106 um (docs/design.md).
* **held-sample velocity bias**: e2 is taken as its mean over the held sample, e2 + c with c the
  trapezoid error (:func:`.sampled_law.velocity_bias`, from the plant (2)), in s and in the
  predicted s; without it the surface sits off by c (sim-a, SPTESO-PTNSMC: max |e1| after T2
  0.035 um against 4.0e-4 with it; with neither treatment 0.038, with the bias alone 0.011).
"""
from __future__ import annotations

from typing import Callable

import sympy as sp

from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.schemes.sampled_law import EMULATION_HOLD, Law, held_miss, prediction_miss, velocity_bias

#: State the implicit law keeps between samples (the sliding variables of (40) and (43) are in um/s).
STATE = [Field("s_pred", unit="um/s", doc="s the last sample predicted for this sample (its error emulates d~)")]

#: The sample time: the folded constant of every step.
TS = sp.Symbol("Ts", real=True)
_S = sp.Symbol("s_reach", real=True)
_SIGMA = sp.Symbol("sigma_reach", real=True)
_SPLUS = sp.Symbol("s_plus", real=True)


def reaching_law(law: Callable[[sp.Expr], sp.Expr], s_expr: sp.Expr, e2: sp.Symbol, b0: sp.Expr):
    """(u_of, a, b): the command with the reaching term's s and sign(s) as symbols, and the
    coefficients of rho = -a*s - b*sign(s) in s' (derived, checked linear)."""
    u_of = sp.sympify(law(_S)).xreplace({sp.sign(_S): _SIGMA})
    rho = sp.expand(b0 * sp.diff(s_expr, e2) * (u_of - u_of.xreplace({_S: 0, _SIGMA: 0})))
    a, b = -sp.diff(rho, _S), -sp.diff(rho, _SIGMA)
    if a.has(_S, _SIGMA) or b.has(_S, _SIGMA) or sp.simplify(rho + a * _S + b * _SIGMA) != 0:
        raise ValueError(f"the reaching law {rho} is not linear in s and sign(s)")
    return u_of, sp.simplify(a), sp.simplify(b)


def step_solution(a: sp.Expr, b: sp.Expr, s: sp.Expr, h: sp.Expr = TS):
    """(s+ as a function of sigma, the sigma at which s+ = 0): backward Euler of s' = -a*s - b*sigma."""
    (splus,) = sp.solve(sp.Eq(_SPLUS, s + h * (-a * _SPLUS - b * _SIGMA)), _SPLUS)
    (sigma0,) = sp.solve(sp.Eq(splus, 0), _SIGMA)
    return splus, sigma0


def implicit_law(lb: LetBuilder, law: Callable[[sp.Expr], sp.Expr], s: sp.Symbol, s_expr: sp.Expr,
                 e2: sp.Symbol, b0: sp.Expr, name: str) -> sp.Symbol:
    """Let sigma, s_next and u_raw of the implicit law; returns u_raw."""
    u_of, a, b = reaching_law(law, s_expr, e2, b0)
    splus, sigma0 = step_solution(a, b, s)
    sigma = lb.let("sigma_s", sp.Max(-1, sp.Min(1, sigma0)),
                   f"implicit sign(s+) of {name}: projection of s/(Ts*b) onto [-1, 1] (Acary-Brogliato)")
    s_next = lb.let("s_next", splus.xreplace({_SIGMA: sigma}), "s at the end of the sample: backward Euler of the reaching law")
    return lb.let("u_raw", u_of.xreplace({_S: s_next, _SIGMA: sigma}),
                  f"{name} with its reaching law at the end of the sample (implicit), before command limits")


class Model:
    """The one-sample nominal ZOH model the predictive law uses: x(t_k+1) = Phi*x + Bd*u over
    (x1, x2, d), u held (``phi`` 3x3, ``bd`` 3: the zoh observer's own constants), the sample
    time symbol and t_k+1; ``s_pred`` the state that holds the s the last sample predicted for
    this one and ``first`` the condition of the first sample (no prediction yet)."""

    def __init__(self, phi, bd, Ts: sp.Symbol, t_next: sp.Expr, s_pred: sp.Symbol | None = None,
                 first: sp.Expr = sp.false) -> None:
        self.phi, self.bd, self.Ts, self.t_next = phi, bd, Ts, t_next
        self.s_pred = s_pred if s_pred is not None else sp.Symbol("s_pred", real=True)
        self.first = first


def held_velocity_error(lb: LetBuilder, P, model: Model, x2: sp.Expr, xd_dot: sp.Expr, xd_ddot: sp.Expr) -> tuple[sp.Symbol, sp.Symbol]:
    """(e2, c): the velocity error as the held sample's mean, as the proposed law takes it: c =
    the trapezoid error of e2 over the sample (:func:`.sampled_law.velocity_bias`, derived from
    the plant (2)), added to e2 in every s."""
    c = lb.let("e2_bias", velocity_bias(P, model.Ts, x2, xd_ddot),
               "mean minus end-point value of e2 over a held sample (u held bends x2): -Ts^2/12*e2''")
    return lb.let("e2", x2 - xd_dot + c, "velocity tracking error x2 - xd', as the sample's mean"), c


def emulation(lb: LetBuilder, s: sp.Symbol, b: sp.Expr, model: Model) -> tuple[sp.Symbol, sp.Symbol]:
    """(delta, delta_in): the last sample's prediction error of s, Ts*d~ of s' = d~ + rho
    (0 at the first sample), and the part of it the reaching law sees, held to
    |d~| <= EMULATION_HOLD*b, where the sign term still makes s^2 decrease (the proposed law's
    rule, :data:`.sampled_law.EMULATION_HOLD`, with its k2 read as this law's b)."""
    delta = prediction_miss(lb, s, model.s_pred, model.first,
                            "prediction error of s over the last sample: Ts*d~, emulated (0 at the first sample)")
    d_in = held_miss(lb, delta, model.Ts * EMULATION_HOLD * b,
                     "the emulated d~ held to |d~| <= b, where the sign term makes s^2 decrease; the excess is cancelled")
    return delta, d_in


def predictive_law(lb: LetBuilder, law: Callable[[sp.Expr], sp.Expr], s: sp.Symbol, s_expr: sp.Expr, e2: sp.Symbol,
                   b0: sp.Expr, surface_next: Callable[[sp.Expr, sp.Expr], sp.Expr], x0: list, ref: tuple,
                   model: Model, name: str, bias: sp.Expr = sp.Integer(0)):
    """The implicit law with the treatment the proposed scheme's sampled-data law gets
    (:mod:`.sampled_law`): the projection target s+ (backward Euler of the reaching law, closed
    form) from s_k plus the emulated d~ (:func:`emulation`), less the whole last miss delta (it
    arrives unpredicted), reached at t_k+1 under the nominal ZOH model with u held.
    ``surface_next(e1, e2)`` is the scheme's surface at t_k+1 (linear in the errors), ``x0`` =
    (y, x2, d_hat) at t_k, ``ref`` = (xd, xd', xd'') at t_k (x_d'' held over the sample),
    ``bias`` the held-sample velocity bias added to the predicted e2 (as it is to e2 in s).
    Closed form, no iteration.  Returns a :class:`.sampled_law.Law` (its ``finish`` lets the s
    predicted for t_k+1 with the applied command, the next ``s_pred``)."""
    _, a, b = reaching_law(law, s_expr, e2, b0)
    delta, d_in = emulation(lb, s, b, model)
    splus, sigma0 = step_solution(a, b, s + d_in)
    sigma = lb.let("sigma_s", sp.Max(-1, sp.Min(1, sigma0)),
                   f"implicit sign(s+) of {name}: projection of (s + delta_in)/(Ts*b) onto [-1, 1] (Acary-Brogliato)")
    s_next = lb.let("s_next", splus.xreplace({_SIGMA: sigma}),
                    "s at t_k+1 with the emulated d~: backward Euler of the reaching law")
    target = lb.let("s_target", s_next - delta, "s to aim at: the backward-Euler value less the d~ the prediction misses")
    xd, xd_dot, xd_ddot = ref
    Ts, phi, bd = model.Ts, model.phi, model.bd
    r1, rd1 = xd + Ts * xd_dot + Ts**2 / 2 * xd_ddot, xd_dot + Ts * xd_ddot
    q = [lb.let(f"e{i + 1}_free", sum(phi[i][j] * x0[j] for j in range(3)) - rr, "error at t_k+1 predicted with u = 0 (ZOH)")
         for i, rr in enumerate((r1, rd1))]
    free = lb.let("s_free", surface_next(q[0], q[1] + bias), "s(t_k+1) predicted with u = 0")
    gain = lb.let("s_gain", surface_next(bd[0], bd[1]), "d s(t_k+1) / d u under the ZOH model (> 0)")
    u_raw = lb.let("u_raw", (target - free) / gain,
                   f"{name}, implicit: the held command whose predicted s(t_k+1) is the target, before command limits")

    def finish(lb2: LetBuilder, u: sp.Expr) -> dict[str, sp.Symbol]:
        return {model.s_pred.name: lb2.let("s_pred_next", free + gain * u, "s(t_k+1) the ZOH model predicts with the applied u")}

    return Law(u_raw, finish)
