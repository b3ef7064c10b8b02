"""The sampled-data sliding-mode law ("implicit"): predictive backward Euler of (28).

Derived from a scheme's own symbols (its surface (25) through ``surface_functions``, its closed
loop (28) through :func:`pt_codegen.model.sliding.sliding_dynamics`) and from the same
zero-order-hold matrices the zoh observer uses (:mod:`pt_codegen.model.zoh`).  Per sample:

1. **Prediction.**  With delay 1 the command of this sample is applied at t_k+1: the state at
   t_k+1 is first predicted with the command applied now (u_prev).  ``t0`` is t_k (delay 0) or
   t_k+1 (delay 1); x0 the measured (or predicted) (x1, x2, d_hat) there.
2. **Surface.**  (25) is affine in (e1, e2): s = sigma1(t)*e1 + sigma2(t)*e2, the sigmas
   obtained by differentiating (25) (one phase of Gamma2 per branch).
3. **Target.**  Backward Euler of (28) over one sample, s+ = s0 + Ts*F(s+, d~), F = (28), solved
   by a fixed number of Newton steps from a start below (above) the root for r > 0 (r < 0):
   the residual is increasing and concave (convex) there, so every step moves towards the root
   and never past it.  d~ is emulated by delta = s_k - (the s the last sample predicted for t_k):
   the root of the equation with s0 + delta is the s (28) would reach; delta itself arrives
   unpredicted, so the command aims at root - delta.
4. **Command.**  The nominal ZOH model gives e(t0 + Ts) = q + Bd*u (u held, d_hat held), so
   s+(u) is affine in u; u solves s+(u) = target.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType, SimpleNamespace
from typing import Callable

import sympy as sp

from pt_codegen.model.sliding import signal_symbols, sliding_dynamics
from pt_codegen.model.timevarying import gamma_phases
from pt_codegen.ir.statements import Field, LetBuilder
from pt_codegen.model.schemes import estimate

#: State the law keeps between samples.
STATE = [Field("s_pred", unit="um/s^2 (scaled)",
               doc="s the last sample predicted for this sample (its error emulates d~ in (28))")]

#: Relative accuracy the Newton root is asked to meet; the iteration count is the smallest that
#: meets it over the design's range of h and |r| in [1e-6, 1e9] (see :func:`newton_iterations`).
NEWTON_RTOL = 1e-12
#: The emulated d~ is held to |d~| <= EMULATION_HOLD*k2, the set where (29) makes V_s decrease;
#: the rest of the prediction error is cancelled, not emulated (see docs/sampled.md, robustness).
EMULATION_HOLD = 1
NEWTON_MAX = 12
R_RANGE = (1e-6, 1e9)


@dataclass(frozen=True)
class Setup:
    """What the law needs from the discretization: the one-sample nominal ZOH model over
    (x1, x2, d) (``phi`` 3x3, ``bd`` 3, as symbols or numbers), the sample time symbol, the time
    of a sample index offset (``time(n)`` = t_k+n), the command applied now, the delay, the
    condition of the first sample and the Newton iteration count."""

    phi: list
    bd: list
    Ts: sp.Symbol
    time: Callable[[int], sp.Expr]
    u_prev: sp.Symbol
    delay: int
    first: sp.Expr
    iterations: int
    s_pred: sp.Symbol = field(default_factory=lambda: sp.Symbol("s_pred", real=True))
    #: DTILDE[design.dtilde]: the share of the held miss the backward-Euler equation sees as d~
    #: (1: emulated, today's law; 0: cancelled only)
    emulation: sp.Expr = sp.Integer(1)
    #: design.miss_gain: the share of the miss the target cancels (1: all of it)
    miss_gain: sp.Expr = sp.Integer(1)
    #: d' in the held-sample velocity bias: 0 (d held) or the observer's d_hat' (design.bias)
    d_rate: sp.Expr = sp.Integer(0)


#: design.dtilde -> the share of the held prediction miss emulated as d~ in the backward-Euler
#: equation of (28): ``emulate`` (the law of issue 8) or ``cancel`` (the miss is cancelled only:
#: the equation has d~ = 0, the target still subtracts the whole miss).
DTILDE = {"emulate": sp.Integer(1), "cancel": sp.Integer(0)}
#: The defaults, picked on the robustness scoreboard (docs/robustness.md): d~ cancelled; the whole
#: miss cancelled with delay 0, 2/5 of it with delay 1 (the loop then does not run away when the
#: command is applied at once or two samples late, as a target that misreads the delay applies it:
#: it alternates, bounded; from 1/2 up it runs away).
DTILDE_DEFAULT = "cancel"
MISS_GAIN_DEFAULT = {0: sp.Integer(1), 1: sp.Rational(2, 5)}


def law_options(values: dict, delay: int) -> tuple[sp.Expr, sp.Expr]:
    """(emulation, miss_gain) of a design's implicit law from its values (design.dtilde,
    design.miss_gain) and its delay: the one place the lowering and the conditions read them."""
    emulation = DTILDE[values.get("design.dtilde", DTILDE_DEFAULT)]
    gain = values.get("design.miss_gain")
    return emulation, (MISS_GAIN_DEFAULT[delay] if gain is None else sp.nsimplify(gain))


#: design.bias: what the held-sample velocity bias takes for d' (:func:`velocity_bias`): ``d_held``
#: (d' = 0, the law of issue 8) or ``dhat_rate`` (the observer's d_hat', its right-hand side).
#: The default, picked on the robustness scoreboard: dhat_rate where the observer tells d_hat'
#: before the control law (the zoh observer), else d_held.
BIAS = ("d_held", "dhat_rate")


def bias_uses_rate(values: dict) -> bool:
    """Whether the design's velocity bias takes the observer's d_hat' (design.bias; default
    dhat_rate with the zoh observer, d_held otherwise)."""
    default = "dhat_rate" if values.get("design.discretization", "zoh") == "zoh" else "d_held"
    return values.get("design.bias", default) == "dhat_rate"


def option_checks(values: dict) -> list[tuple[str, str]]:
    """(key, message) for law options the design cannot take (the scheme's cross-checks, so a
    design file gets one line naming the key, exit 2): design.noise_std > 0 needs the velocity
    measured, delay 0 and the implicit law; design.estimate = ramp and design.bias = dhat_rate
    need the zoh observer; design.ramp_gain needs the zoh observer and the implicit law."""
    out = []
    zoh = values.get("design.discretization", "zoh") == "zoh"
    if float(values.get("design.noise_std") or 0.0) > 0.0 and (
            values.get("design.velocity") != "measured" or str(values.get("design.delay", "0")) != "0"
            or values.get("design.controller", "implicit") != "implicit"):
        out.append(("design.noise_std", "> 0 needs design.velocity = 'measured', design.delay = '0' and "
                                        "design.controller = 'implicit' (the filter integrates the measured velocity)"))
    if values.get("design.estimate") == "ramp" and not zoh:
        out.append(("design.estimate", "= 'ramp' needs design.discretization = 'zoh' (the zoh observer's gains)"))
    if values.get("design.bias") == "dhat_rate" and not zoh:
        out.append(("design.bias", "= 'dhat_rate' needs design.discretization = 'zoh' (the zoh observer's d_hat')"))
    if values.get("design.ramp_gain") is not None and not estimate.ramp_possible(values):
        # (with design.estimate = 'prior' set as well the gain is unused: the scoreboard's
        # trade-off sets prior on a design that may carry it)
        out.append(("design.ramp_gain", "needs the ramp estimate's law: design.discretization = 'zoh' and "
                                        "design.controller = 'implicit'"))
    return out


@dataclass(frozen=True)
class Law:
    """The lets are in the builder; ``u_raw`` is the unlimited command; ``finish(lb, u)`` lets
    what the next state needs once the applied command ``u`` is known, and returns it."""

    u_raw: sp.Symbol
    finish: Callable[[LetBuilder, sp.Expr], dict[str, sp.Symbol]]


# --- derivations (design independent) ------------------------------------------------------------

@dataclass(frozen=True)
class SurfaceForm:
    """(25) as sigma1*e1 + sigma2*e2 over Gamma2 and Gamma2' (symbols G2, dG2)."""

    sigma1: sp.Expr
    sigma2: sp.Expr
    E1: sp.Symbol
    E2: sp.Symbol
    G2: sp.Symbol
    dG2: sp.Symbol


def surface_form(scheme: ModuleType) -> SurfaceForm:
    """sigma1 = ds/de1, sigma2 = ds/de2 of the scheme's (25), by differentiation; checks that (25)
    is exactly affine in (e1, e2)."""
    P = scheme.symbols()
    t = sp.Symbol("t", real=True)
    G2f, e1f, _, _, s = scheme.surface_functions(P, t)
    E1, E2, G2, dG2 = sp.symbols("E1 E2 G2 dG2", real=True)
    s = s.subs(sp.Derivative(e1f, t), E2).subs(sp.Derivative(G2f, t), dG2).subs({e1f: E1, G2f: G2})
    sig1, sig2 = sp.diff(s, E1), sp.diff(s, E2)
    if sp.expand(s - sig1 * E1 - sig2 * E2) != 0 or sig1.has(E1, E2) or sig2.has(E1, E2):
        raise AssertionError("(25) is not affine in (e1, e2)")
    return SurfaceForm(sp.factor_terms(sig1), sig2, E1, E2, G2, dG2)


@dataclass(frozen=True)
class Residual:
    """Backward Euler of (28) over one sample: R(z) = z - s0 - Ts*F(z, delta/(Ts*Gamma2)) = 0,
    with its derivative; in the symbols z, s0, delta, h = Ts*Gamma2 and the scheme's gains."""

    R: sp.Expr
    dR: sp.Expr
    K: sp.Expr  # dF/ds at s = 0 over Gamma2: the linear rate k1 + k2/k0
    k_sat: sp.Expr  # the same far from s = 0 (tanh saturated): k1
    bound: sp.Expr  # sup of |F/Gamma2 + k_sat*s| at d~ = 0: k2
    z: sp.Symbol
    s0: sp.Symbol
    delta: sp.Symbol
    h: sp.Symbol


def backward_euler_residual(scheme: ModuleType) -> Residual:
    """R and R' from the scheme's (28) (:func:`pt_codegen.model.sliding.sliding_dynamics`); K, k_sat, bound derived."""
    q = signal_symbols()
    z, s0, delta = sp.symbols("z s0 delta", real=True)
    h = sp.Symbol("h", positive=True)
    F = sliding_dynamics(scheme)[2]  # s' = F(s, dtilde, Gamma2): (28)
    Ts_F = sp.expand(h / q.G2 * F.subs({q.S: z, q.dtilde: delta / h}))  # Ts*F with Ts = h/Gamma2
    if Ts_F.has(q.G2):
        raise AssertionError("Ts*(28) is not a function of h = Ts*Gamma2")
    R = sp.collect(sp.expand(z - s0 - Ts_F), z)
    dR = sp.diff(R, z)
    K = sp.simplify((dR.subs(z, 0) - 1) / h)
    w = sp.Symbol("w", real=True)  # tanh(.) as a value in [-1, 1]
    Rw = R.replace(sp.tanh, lambda a: w)
    if sp.diff(Rw, w, 2) != 0 or Rw.has(sp.tanh):
        raise AssertionError("(28) is not of the form -k1*s - k2*tanh(s/k0) + d~")
    bound = sp.simplify(sp.diff(Rw, w) / h)  # k2: R = z(1 + h k_sat) + h*bound*tanh - s0 - delta
    k_sat = sp.simplify((sp.diff(Rw, z) - 1) / h)  # k1
    if sp.expand(Rw - z * (1 + h * k_sat) - h * bound * w + s0 + delta) != 0:
        raise AssertionError("backward Euler of (28) is not z(1 + h k1) + h k2 tanh - s0 - delta")
    return Residual(R, dR, sp.simplify(K), sp.simplify(k_sat), sp.simplify(bound), z, s0, delta, h)


def newton_start(res: Residual, r: sp.Expr, h: sp.Expr) -> sp.Expr:
    """sign(r)*max(|r|/(1 + h*K), (|r| - h*bound)/(1 + h*k_sat)): on the side of the root of
    R(z) = z*(1 + h k_sat) + h*bound*tanh(.) - r nearer 0 (both are lower bounds of |root|)."""
    a = sp.Abs(r)
    return sp.sign(r) * sp.Max(a / (1 + h * res.K), (a - h * res.bound) / (1 + h * res.k_sat))


def velocity_bias(P: SimpleNamespace, Ts: sp.Expr, x2: sp.Expr, xd_ddot: sp.Expr,
                  d_rate: sp.Expr = sp.Integer(0)) -> sp.Expr:
    """Mean of e2 over a sample minus the mean of its end values, to second order: kappa*e2'' with
    kappa = -Ts^2/12 (the trapezoid rule's error, integrated here) and e2'' = x2'' - xd''' along
    (2) with u held (differentiated from ``plant_rhs``), x2' ~ xd'', xd''' ~ 0 and d' = ``d_rate``
    (0: d held, the law of issue 8; ``design.bias = "dhat_rate"``: the observer's d_hat')."""
    from pt_codegen.model.plant import plant_rhs  # noqa: PLC0415

    tau, f0, f1, f2 = sp.symbols("tau f0 f1 f2", real=True)
    f = f0 + f1 * tau + f2 * tau**2 / 2  # e2 over the sample, f2 = e2''
    kappa = sp.diff(sp.integrate(f, (tau, 0, Ts)) / Ts - (f.subs(tau, 0) + f.subs(tau, Ts)) / 2, f2)
    x1s, x2s, u, d, x2dot, ddot = sp.symbols("x1 x2 u d x2dot ddot", real=True)
    acc = plant_rhs(x1s, x2s, u, d, P.a0, P.a1, P.b0)[1]
    jerk = sp.diff(acc, x1s) * x2s + sp.diff(acc, x2s) * x2dot + sp.diff(acc, d) * ddot  # d/dt of x2', u held
    return sp.expand(kappa * jerk.subs({x2s: x2, x2dot: xd_ddot, ddot: d_rate}))


# --- the statements ------------------------------------------------------------------------------

def prediction_miss(lb: LetBuilder, s: sp.Expr, s_pred: sp.Expr, first: sp.Expr, comment: str) -> sp.Symbol:
    """delta = s_k - s_pred, the last sample's prediction error of s (the emulated d~ times the
    step), 0 at the first sample (no prediction yet).  Shared by the baselines' projection laws."""
    return lb.let("delta", sp.Piecewise((0, first), (s - s_pred, True)), comment)


def held_miss(lb: LetBuilder, delta: sp.Expr, bound: sp.Expr, comment: str) -> sp.Symbol:
    """delta_in: ``delta`` held to |delta_in| <= ``bound`` (EMULATION_HOLD times the switching
    gain, times the step), the part of the miss the reaching law may see; the excess is cancelled."""
    return lb.let("delta_in", sp.Piecewise((bound, delta > bound), (-bound, delta < -bound), (delta, True)), comment)


def _phase_value(expr: sp.Expr, piece: sp.Expr, tt: sp.Symbol, g: sp.Symbol, form: SurfaceForm, at: sp.Expr) -> sp.Expr:
    """``expr`` (in G2, dG2) for the Gamma2 ``piece`` of tau at time ``at``, every power of the
    piece written over the named Gamma2 value ``g`` (one division per phase)."""
    G2 = piece.subs(tt, at)
    out = sp.sympify(expr).subs({form.dG2: sp.diff(piece, tt).subs(tt, at), form.G2: G2})
    if G2.is_Pow and G2.exp == -1:
        return out.replace(lambda e: e.is_Pow and e.base == G2.base and e.exp.is_Integer and e.exp < 0,
                           lambda e: g ** (-e.exp))
    return out.subs(G2, g)


def _sigmas(lb: LetBuilder, P: SimpleNamespace, form: SurfaceForm, at: sp.Expr, tag: str, when: str) -> list[sp.Symbol]:
    """Branch on the phase of Gamma2 at ``at``: lets Gamma2{tag}, sigma1{tag}, sigma2{tag} (and
    t{tag} = ``at`` when it is not a symbol already: the time is computed once, for the phase
    test and the branch)."""
    tt = sp.Symbol("tau", real=True)
    if not at.is_Symbol:
        at = lb.let(f"t{tag}", at, f"time {when}")
    (piece_tr, cond_tr), (piece_ss, _) = gamma_phases(tt, P.T2, P.mu2)
    names = [f"Gamma2{tag}", f"sigma1{tag}", f"sigma2{tag}"]

    def phase(piece: sp.Expr, what: str):
        def fill(arm: LetBuilder) -> None:
            g = arm.let(names[0], piece.subs(tt, at), f"Gamma_2({when}) for {what}, Definition 2, eq. (4)")
            for name, sig in zip(names[1:], (form.sigma1, form.sigma2)):
                arm.let(name, _phase_value(sig, piece, tt, g, form, at),
                        f"d s / d {'e1' if name.startswith('sigma1') else 'e2'} of (25) at {when}, differentiated")
        return fill

    return lb.branch(cond_tr.subs(tt, at), phase(piece_tr, "t < T2"), phase(piece_ss, "t >= T2 (constant)"), names,
                     f"phase of Gamma_2 at {when}")


def _newton_root(lb: LetBuilder, res: Residual, r: sp.Expr, h: sp.Expr, s_start: sp.Expr, d_in: sp.Expr,
                 iterations: int) -> sp.Symbol:
    """Lets the Newton iterates z_0 .. z_n of the backward-Euler equation R = 0 with right side
    ``r`` (from :func:`newton_start`, ``iterations`` fixed steps); returns the last."""
    z = lb.let("z_0", newton_start(res, r, h), "Newton start: the bound of the root nearer 0 (monotone iteration)")
    for i in range(1, iterations + 1):
        env = {res.z: z, res.s0: s_start, res.delta: d_in, res.h: h}
        z = lb.let(f"z_{i}", z - res.R.xreplace(env) / res.dR.xreplace(env),
                   f"Newton step {i} on z(1 + h k1) + h k2 tanh(z/k0) = r (backward Euler of (28))")
    return z


def _target(lb: LetBuilder, res: Residual, setup: Setup, s_start: sp.Expr, d_eq: sp.Expr, delta: sp.Expr,
            h: sp.Expr) -> sp.Symbol:
    """The s the command aims at: the backward-Euler root of (28) with the emulated d~ ``d_eq``
    (0 when design.dtilde = cancel), less design.miss_gain times the last prediction miss."""
    r = lb.let("r_be", s_start + d_eq, "right side of the backward-Euler equation of (28): s0 + Ts*Gamma2*d~"
               if setup.emulation == 1 else "right side of the backward-Euler equation of (28) with d~ = 0: s0 "
               "(the miss is cancelled below, not emulated: design.dtilde)")
    z = _newton_root(lb, res, r, h, s_start, d_eq, setup.iterations)
    return lb.let("s_target", z - setup.miss_gain * delta,
                  "s to aim at: the backward-Euler root less the d~ the prediction misses"
                  + ("" if setup.miss_gain == 1 else f" times {sp.sstr(setup.miss_gain)} (design.miss_gain)"))


def _carried_miss(phi: list, bd: list, d_in: sp.Expr, sig_next: tuple, sig0: tuple | None) -> sp.Expr:
    """With delay 1, the state predicted for t_k+1 misses what the last sample missed (the miss
    ``d_in`` in s, along the input direction Bd: a d~ enters as the command does); carried to
    t_k+2 by Phi it adds d_in*(sigma(t_k+2).Phi.Bd)/(sigma(t_k+1).Bd) to the free s (0: delay 0)."""
    if sig0 is None:
        return sp.Integer(0)
    pb = [sum(phi[i][j] * bd[j] for j in range(3)) for i in range(2)]
    return d_in * (sig_next[0] * pb[0] + sig_next[1] * pb[1]) / (sig0[0] * bd[0] + sig0[1] * bd[1])


def implicit_controller(lb: LetBuilder, P: SimpleNamespace, scheme: ModuleType, setup: Setup,
                        y, x2, dhat, xd, xd_dot, xd_ddot) -> Law:
    """Lets the sampled-data law (module docstring); returns its :class:`Law`."""
    form = surface_form(scheme)
    res = backward_euler_residual(scheme)
    Ts, phi, bd = setup.Ts, setup.phi, setup.bd
    e1 = lb.let("e1", y - xd, "position tracking error at t_k, eq. (24)")
    c = lb.let("e2_bias", velocity_bias(P, Ts, x2, xd_ddot, setup.d_rate),
               "mean minus end-point value of e2 over a held sample (u held bends x2): -Ts^2/12*e2''"
               + ("" if setup.d_rate == 0 else ", d' = d_hat' (design.bias)"))
    e2 = lb.let("e2", x2 - xd_dot + c, "velocity tracking error at t_k, eq. (24), as the sample's mean")
    _, sig1_k, sig2_k = _sigmas(lb, P, form, setup.time(0), "", "t_k")
    s = lb.let("s", sig1_k * e1 + sig2_k * e2, "sliding surface (25) at t_k, as sigma1*e1 + sigma2*e2")
    first = setup.first
    delta = prediction_miss(lb, s, setup.s_pred, first,
                            "prediction error of s over the last sample: Ts*Gamma2*d~ of (28), emulated (0 at the first sample)")

    def ref(n: int) -> tuple[sp.Expr, sp.Expr]:
        """x_d, x_d' at t_k+n, x_d'' held over the samples (as the command is)."""
        tau = n * Ts
        return xd + tau * xd_dot + tau**2 / 2 * xd_ddot, xd_dot + tau * xd_ddot

    x0 = [y, x2, dhat]
    if setup.delay:
        # the command computed now is applied at t_k+1: first predict x(t_k+1) under u_prev
        x0 = [lb.let(f"xp{i + 1}", sum(phi[i][j] * x0[j] for j in range(3)) + bd[i] * setup.u_prev,
                     "x(t_k+1) predicted by the nominal ZOH model under the command applied now (delay 1)")
              for i in range(2)] + [dhat]
        c = lb.let("e2_bias_0", velocity_bias(P, Ts, x0[1], xd_ddot, setup.d_rate), "the velocity bias at t_k+1, from the predicted x2")
        r0, rd0 = ref(setup.delay)
        _, sg1, sg2 = _sigmas(lb, P, form, setup.time(setup.delay), "_0", "t_k+1")
        sig0 = (sg1, sg2)
        s_now = lb.let("s_0", sg1 * (x0[0] - r0) + sg2 * (x0[1] - rd0 + c), "s (25) at t_k+1 from the prediction")
        s_start = None  # the prediction misses d~ over the sample in hand: add the last miss (below)
    else:
        s_now, s_start, sig0 = s, s, None
    r1, rd1 = ref(setup.delay + 1)
    G2n, sg1n, sg2n = _sigmas(lb, P, form, setup.time(setup.delay + 1), "_next", "t0 + Ts")
    q = [lb.let(f"q{i + 1}", sum(phi[i][j] * x0[j] for j in range(3)) - rr, "error at t0 + Ts predicted with u = 0 (ZOH)")
         for i, rr in enumerate((r1, rd1))]
    h = lb.let("h", Ts * G2n, "h = Ts*Gamma_2(t0 + Ts): the step of (28) in backward Euler")
    hb = h * EMULATION_HOLD * res.bound
    d_in = held_miss(lb, delta, hb, "the emulated d~ held to |d~| <= k2, where (29) holds; the excess is cancelled")
    if s_start is None:
        s_start = lb.let("s_start", s_now + d_in, "s(t_k+1): the prediction plus the last sample's miss (held to |d~| <= k2)")
    d_eq = setup.emulation * d_in
    target = _target(lb, res, setup, s_start, d_eq, delta, h)
    sq = lb.let("s_free", sg1n * q[0] + sg2n * (q[1] + c) + _carried_miss(phi, bd, d_in, (sg1n, sg2n), sig0),
                "s(t0 + Ts) predicted with u = 0" + (" and the last miss carried over the sample" if setup.delay else ""))
    sb = lb.let("s_gain", sg1n * bd[0] + sg2n * bd[1], "d s(t0 + Ts) / d u: sigma(t0 + Ts) . Bd (> 0)")
    u_raw = lb.let("u_raw", (target - sq) / sb, "the held command that reaches s_target under the ZOH model")

    def finish(lb2: LetBuilder, u: sp.Expr) -> dict[str, sp.Symbol]:
        nxt = s_now if setup.delay else lb2.let("s_pred_next", sq + sb * u, "s(t_k+1) the ZOH model predicts with the applied u")
        return {"s_pred": nxt}

    del G2n
    return Law(u_raw, finish)


# the numeric Newton helpers, re-exported (they need Residual and newton_start above)
from pt_codegen.model.schemes.sampled_newton import (  # noqa: E402
    newton_error, newton_iterations, newton_numeric)

__all__ = ["newton_error", "newton_iterations", "newton_numeric"]
