"""From a validated design to the discrete step over one sample Ts (a :class:`StepProgram`).

Measurement, velocity, command and reference are held over the sample.  Output first, then
update: the command u is computed from the current estimate, then the observer advances with
that (limited) u.  Methods:

* ``euler``  xh[k+1] = xh[k] + Ts*f(t_k, xh[k])
* ``rk4``    classical Runge-Kutta, the observer's time-varying gains (the scheme's
             ``observer_gain``) evaluated at t, t+Ts/2, t+Ts/2, t+Ts
* ``zoh``    exact ZOH discretization of the nominal extended model with the continuous
             design's time-varying poles mapped to z = exp(lambda*Ts) (see :mod:`.zoh`);
             only for schemes whose observer is linear in xh (``scheme.DISCRETIZATIONS``)

Schemes declare their outputs beyond the common ones, their horizon (None: no sample counter)
and extra header notes; statements nothing reads are dropped before CSE.
"""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

from pt_codegen.design.design import COMMON_SPECS, INPUT_LIMITS, Design
from pt_codegen.lowering.ir import (Constant, Field, LetBuilder, StepProgram, common_subexpressions, drop_unused, fold_reciprocals,
                 free_symbols, walk)
from pt_codegen.model.schemes import get_scheme, projection, sampled_law
from pt_codegen.lowering.paramcheck import rules as param_rules
from pt_codegen.model.schemes.projection import Model as ProjectionModel
from pt_codegen.lowering.zoh import desired_coefficients, zoh_data

REF_INPUTS = [
    Field("xd", unit="um", doc="desired position x_d(t_k)"),
    Field("xd_dot", unit="um/s", doc="desired velocity x_d'(t_k)"),
    Field("xd_ddot", unit="um/s^2", doc="desired acceleration x_d''(t_k)"),
]
#: Outputs of every scheme; each scheme appends its own (``scheme.OUTPUTS``).
COMMON_OUTPUTS = [
    Field("u", unit="V", doc="command to apply (after the limits, if any)"),
    Field("u_raw", unit="V", doc="command of the control law before the limits"),
    Field("xhat1", unit="um", doc="position estimate used for this sample"),
    Field("xhat2", unit="um/s", doc="velocity estimate used for this sample"),
    Field("dhat", unit="um/s^2", doc="lumped disturbance estimate d_hat = xh3"),
]


#: The zoh observer's gain cache: L(rho) depends on rho alone, so the gains of the last sample are
#: reused while rho is unchanged (every sample once t >= T1, whatever the parameters).
GAIN_CACHE = [
    Field("gain_rho", unit="1/s", doc="rho the cached gains belong to (0: none yet; rho > 0 always)"),
    Field("gain_L1", unit="-", doc="cached observer gain L1(gain_rho)"),
    Field("gain_L2", unit="1/s", doc="cached observer gain L2(gain_rho)"),
    Field("gain_L3", unit="1/s^2", doc="cached observer gain L3(gain_rho)"),
]

#: Where a scheme has no sample counter, the implicit projection law tells its first sample (no
#: prediction to compare with yet) by this flag.
PRIMED = Field("primed", unit="-", doc="0 before the first sample, 1 after (s_pred holds a prediction)")


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def build_step(design: Design, discretization: str | None = None) -> StepProgram:
    """The discrete step of ``design`` as one ordered, CSE'd statement list."""
    method = discretization or design.discretization
    scheme = get_scheme(design.scheme)
    if method not in scheme.DISCRETIZATIONS:
        raise ValueError(f"design {design.scheme!r} does not support discretization {method!r}; "
                         f"allowed: {', '.join(scheme.DISCRETIZATIONS)}")
    P = scheme.symbols()
    observer_name = scheme.OBSERVER
    timed = scheme.horizon(P) is not None
    measured = design.velocity == "measured"
    inputs = [Field("y", unit="um", doc="measured position x1(t_k)")]
    if measured:
        inputs.append(Field("v", unit="um/s", doc="measured velocity x2(t_k)"))
    inputs += REF_INPUTS
    state = [Field(n, unit=scheme.STATE_UNITS[n], doc="observer state") for n in scheme.STATE]
    state.append(Field("u_prev", unit="V", doc="last applied command (the safe output on rejected input)"))
    if timed:
        state.append(Field("tick", "uint32_t", unit="samples", doc="sample counter; stops once t >= max(T1, T2)"))
    if method == "zoh":
        state += GAIN_CACHE
    implicit = design.controller == "implicit"
    # the predictive sampled-data law (its own state), or a scheme's implicit projection law
    predictive = implicit and hasattr(scheme, "sampled_controller")
    projected = implicit and not predictive
    law_state = sampled_law.STATE if predictive else projection.STATE
    if implicit:  # both keep the s the last sample predicted (the d~ emulation)
        state += law_state
    if projected and not timed:  # no sample counter to tell the first sample
        state += [PRIMED]
    limit_keys = sorted({INPUT_LIMITS[f.name] for f in inputs if f.name in INPUT_LIMITS}, key=list(INPUT_LIMITS.values()).index)
    reserved = {f.name for f in inputs + state} | {s.key for s in scheme.SPECS} | {
        "a0", "a1", "b0", "Ts", "rate", "u_min", "u_max", "status"} | set(limit_keys)
    lb = LetBuilder(reserved)
    y, xd, xd_dot, xd_ddot = (_sym(n) for n in ("y", "xd", "xd_dot", "xd_ddot"))
    v = _sym("v") if measured else None
    xh = [_sym(n) for n in scheme.STATE]
    tick, Ts = _sym("tick"), _sym("Ts")
    x2 = v if measured else xh[1]

    constants: list[Constant] = [Constant(Ts, design.Ts, "sample time [s]")]
    rate = exact_rate(design.Ts) if design.precision == "single" else None
    if not timed:
        t_expr = None
        t = _sym("t")  # no gain depends on time: must not appear in the step
    elif rate is not None:
        rate_sym = _sym("rate")
        constants.append(Constant(rate_sym, float(rate), "sample rate 1/Ts [Hz], an integer"))
        t_expr = tick / rate_sym
        t = lb.let("t", t_expr, "time t_k = k/rate, correctly rounded: t_k = T exactly when T is on the sample grid")
    else:
        t_expr = tick * Ts
        t = lb.let("t", t_expr, "time t_k = k*Ts (the counter k stops at max(T1, T2))")
    model = _zoh_model(design, scheme, P, method) if method == "zoh" or implicit else None
    if method == "zoh":
        # The gains need only t: computed first, so the calls to exp and cos come before the
        # controller's values exist (fewer values to keep across the calls).
        gain = scheme.observer_gain(lb, P, t)
        rho = getattr(scheme, "zoh_gain_scale", lambda g: g)(gain)  # what multiplies the roots
        zoh_update, zoh_consts, zoh_model = _zoh_observer(lb, design, scheme, P, rho, model, gain)
        constants += zoh_consts
    u_prev = _sym("u_prev")
    law = None
    if predictive:
        phi, bd, model_consts, _ = model
        if method != "zoh":
            constants += model_consts
        setup = _sampled_setup(design, scheme, P, phi, bd, t, u_prev)
        law_iterations = setup.iterations
        law = scheme.sampled_controller(lb, P, setup, y, x2, xh[2], xd, xd_dot, xd_ddot)
        u_raw = law.u_raw
    elif implicit:  # the scheme's implicit (projection) law, predicted over the sample by the same model
        phi, bd, model_consts, _ = model
        if method != "zoh":
            constants += model_consts
        t_next = (tick + 1) / _sym("rate") if rate is not None else (tick + 1) * Ts
        first = sp.Eq(tick, 0) if timed else sp.Eq(_sym(PRIMED.name), 0)
        law = scheme.controller(lb, P, t, y, x2, xh[2], xd, xd_dot, xd_ddot,
                                implicit=ProjectionModel(phi, bd, Ts, t_next if timed else t, first=first))
        u_raw = law.u_raw
    else:
        u_raw = scheme.controller(lb, P, t, y, x2, xh[2], xd, xd_dot, xd_ddot)
    if design.limits:
        # A clamp by comparisons (no call to fmin/fmax); a NaN u_raw stays NaN, so the finiteness
        # check of u rejects it instead of passing u_min on.
        u_min, u_max = _sym("u_min"), _sym("u_max")
        u = lb.let("u", sp.Piecewise((u_max, u_raw > u_max), (u_min, u_raw < u_min), (u_raw, True)),
                   "command limits [u_min, u_max]")
    else:
        u = u_raw
    extra_next = law.finish(lb, u) if law else {}
    # with a computation delay the observer advances with the command applied over this sample
    u_obs = u_prev if design.delay else u
    if method == "euler":
        gain = scheme.observer_gain(lb, P, t)
        f = scheme.observer_rhs(P, xh, y, v if measured else xh[1], u_obs, gain)
        nxt = [lb.let(f"{n}_next", x + Ts * fi, "forward Euler over Ts") for n, x, fi in zip(scheme.STATE, xh, f)]
        f0 = _model_rhs(scheme, P, xh, u_prev, gain)
        pred = [x + Ts * fi for x, fi in zip(xh, f0)]
    elif method == "rk4":
        gain = scheme.observer_gain(lb, P, t)
        gain_m = scheme.observer_gain(lb, P, t + Ts / 2, "_mid")
        gain_e = scheme.observer_gain(lb, P, t + Ts, "_end")
        stages: list[list[sp.Symbol]] = []
        xs = xh
        for tag, r, frac in (("a", gain, None), ("b", gain_m, sp.Rational(1, 2)), ("c", gain_m, sp.Rational(1, 2)), ("d", gain_e, 1)):
            if frac is not None:
                prev = stages[-1]
                xs = [lb.let(f"xs_{tag}{i + 1}", x + frac * Ts * k, f"RK4 stage {tag} state") for i, (x, k) in enumerate(zip(xh, prev))]
            f = scheme.observer_rhs(P, xs, y, v if measured else xs[1], u_obs, r)
            stages.append([lb.let(f"f_{tag}{i + 1}", fi, f"RK4 stage {tag}: {observer_name} right-hand side") for i, fi in enumerate(f)])
        nxt = [
            lb.let(f"{n}_next", x + Ts / 6 * (ka + 2 * kb + 2 * kc + kd), "classical RK4 over Ts")
            for n, x, ka, kb, kc, kd in zip(scheme.STATE, xh, *stages)
        ]
        ks: list[list[sp.Expr]] = []
        xs = xh
        for frac, g in ((None, gain), (sp.Rational(1, 2), gain_m), (sp.Rational(1, 2), gain_m), (sp.Integer(1), gain_e)):
            if frac is not None:
                xs = [x + frac * Ts * k for x, k in zip(xh, ks[-1])]
            ks.append(_model_rhs(scheme, P, xs, u_prev, g))
        pred = [x + Ts / 6 * (ka + 2 * kb + 2 * kc + kd) for x, ka, kb, kc, kd in zip(xh, *ks)]
    elif method == "zoh":
        nxt = zoh_update(xh, y, u_obs)
        pred = zoh_model(xh, u_prev)
    else:
        raise ValueError(f"unknown discretization {method!r}; allowed: euler, rk4, zoh")

    outputs = list(COMMON_OUTPUTS) + [f for f, _ in scheme.OUTPUTS]
    outputs_map = {"u": u, "u_raw": u_raw, "xhat1": xh[0], "xhat2": xh[1], "dhat": xh[2]}
    outputs_map.update({f.name: _sym(name) for f, name in scheme.OUTPUTS})
    next_state = {n: s for n, s in zip(scheme.STATE, nxt)}
    next_state["u_prev"] = u
    next_state.update(extra_next)
    if projected and not timed:
        next_state[PRIMED.name] = lb.let("primed_next", sp.Integer(1), "a sample has run: s_pred holds a prediction")
    if method == "zoh":
        next_state["gain_rho"] = rho
        next_state.update({f"gain_L{i}": _sym(f"L{i}") for i in (1, 2, 3)})
    body = drop_unused(lb.body, list(outputs_map.values()) + list(next_state.values()))
    defined = {a.target for a in walk(body)} | {_sym(f.name) for f in inputs + state}
    missing = [str(s) for s in outputs_map.values() if s not in defined]
    if missing:
        raise ValueError(f"scheme {design.scheme!r}: outputs show undefined statements {missing}")
    if not timed and t in free_symbols(body):
        raise ValueError(f"scheme {design.scheme!r} uses t but declares no horizon (no sample counter)")
    plant = [Constant(_sym(k), design.param(k), "plant (2), folded at generation time") for k in ("a0", "a1", "b0")]
    plb = LetBuilder()
    pred_syms = [plb.let(f"{n}_pred", e, "the observer's model alone over Ts: held command, no measurement")
                 for n, e in zip(scheme.STATE, pred)]
    # The step and the prediction fold the same reciprocals (one inv_* constant each); the
    # fold maps statements one to one, so the joint list splits back at len(body).
    # Not the sample rate: t_k = k/rate must stay one correctly rounded division (k*(1/rate)
    # is not, and would move a phase switch in float32).
    foldable = [c for c in constants + plant if str(c.symbol) != "rate"]
    source = {"body": list(body), "predict": list(plb.body), "constants": list(constants + plant)}
    folded, inverses = fold_reciprocals(body + plb.body, foldable)
    body, predict = folded[:len(body)], folded[len(body):]
    body = common_subexpressions(body)
    predict = common_subexpressions(predict, prefix="ptmp")
    used = free_symbols(body) | free_symbols(predict) | {u_prev}
    constants += plant + inverses
    specs = {s.key: s for s in scheme.SPECS}
    params: list[Field] = []
    defaults: dict[str, float] = {}
    init_keys = set(scheme.STATE_INIT.values())
    for key, spec in specs.items():
        if _sym(key) in used or key in init_keys:
            params.append(Field(key, unit=spec.unit, doc=spec.doc))
            defaults[key] = design.param(key)
    if design.limits:
        for key in ("u_min", "u_max"):
            params.append(Field(key, unit="V", doc="command limit"))
            defaults[key] = design.param(key)
    for key in limit_keys:
        spec = next(s for s in COMMON_SPECS if s.path == f"limits.{key}")
        params.append(Field(key, unit=spec.unit, doc=spec.doc))
        defaults[key] = design.param(key)
    constants = [c for c in constants if c.symbol in used]

    u0 = sp.Integer(0)
    if design.limits:
        u0 = sp.Min(sp.Max(u0, _sym("u_min")), _sym("u_max"))
    state_init = {n: _sym(k) for n, k in scheme.STATE_INIT.items()}
    state_init["u_prev"] = u0
    if method == "zoh":
        state_init.update({f.name: sp.Integer(0) for f in GAIN_CACHE})
    if implicit:
        state_init.update({f.name: sp.Integer(0) for f in law_state})
    if projected and not timed:
        state_init[PRIMED.name] = sp.Integer(0)
    notes = [
        f"Discretization: {method}. Velocity: {design.velocity}.",
        "Folded at generation time: " + ", ".join(str(c.symbol) for c in constants) + ".",
    ]
    if method == "zoh":
        notes.append(getattr(scheme, "ZOH_NOTE", "The zoh observer's pole pattern (l1, l2, l3) and the plant model are folded in; "
                                                 "rho0, mu1 and T1 stay tunable."))
        notes.append("The observer gains L(rho) are cached in the state (gain_*): recomputed only when rho changes (t < T1, or a retuned rho0 or mu1).")
    if predictive:
        notes.append(f"Controller: implicit (the sampled-data law: backward Euler of (28), {law_iterations} Newton steps, "
                     "ZOH prediction of the errors); see docs/sampled.md.")
    elif implicit:
        notes.append("Controller: implicit (the reaching law's sign() discretized as a projection, backward Euler; "
                     "closed form, no iteration; d~ emulated by s_pred and e2 taken as the held sample's mean, "
                     "as the sampled-data law does).")
    if design.delay:
        notes.append("Delay: 1 sample: apply out.u at the next sample; the observer advances with the command applied now (u_prev).")
    notes += scheme.header_notes(design)
    return StepProgram(
        name=design.name,
        state=state,
        params=params,
        inputs=inputs,
        outputs=outputs,
        constants=constants,
        body=body,
        outputs_map=outputs_map,
        next_state=next_state,
        time_horizon=scheme.horizon(P),
        tick="tick" if timed else None,
        param_defaults=defaults,
        state_init=state_init,
        header_notes=notes,
        discretization=method,
        cache_fields=tuple(f.name for f in GAIN_CACHE) if method == "zoh" else (),
        time=t_expr,
        predict=predict,
        predict_state=dict(zip(scheme.STATE, pred_syms)),
        input_limits={f.name: INPUT_LIMITS[f.name] for f in inputs if f.name in INPUT_LIMITS},
        precision=design.precision,
        source=source,
        param_rules=tuple(rule for _, rule in param_rules(design, params)),
    )


def exact_rate(ts: float) -> int | None:
    """1/Ts when it is an integer (within one ulp of Ts) small enough for float32, else None.

    With an integer rate R the single-precision step computes t_k = (float)k / R, one correctly
    rounded division, so t_k equals the float32 nearest the exact k*Ts; a T on the sample grid
    then compares equal to t_k, and the phase switches at the same sample as in double.
    (float32 Ts*k is not: Ts = 1e-4 rounds down, and k*Ts falls below T = 0.1 at k = 1000.)
    """
    r = round(1.0 / ts)
    if 1 <= r < 2**24 and abs(r * ts - 1.0) <= 2 * 2.0**-52:
        return r
    return None


def _const_maker(consts: list[Constant]):
    def const(name: str, value: float, comment: str) -> sp.Expr:
        if value in (0.0, 1.0):  # exact: fold, so no multiplication by 0 or 1 is printed
            return sp.Integer(int(value))
        sym = _sym(name)
        consts.append(Constant(sym, value, comment))
        return sym
    return const


def _zoh_model(design: Design, scheme, P, method: str = "zoh"):
    """(phi, bd, constants, data): the exact ZOH of the nominal model (2) over (x1, x2, d) at Ts
    as named constants (Phi_ij, Bd_i), shared by the zoh observer and the implicit law
    (``method`` zoh: the observer's gain is placed from ``data``, which needs a Hurwitz
    polynomial; the implicit law alone uses Phi and Bd only)."""
    # a scheme without a linear observer (FTESO) needs Phi and Bd only: any Hurwitz polynomial
    # fills the unused root data
    poly = ([float(c.xreplace({s: design.param(k) for k, s in vars(P).items()})) for c in scheme.observer_polynomial(P)]
            if hasattr(scheme, "observer_polynomial") else [1.0, 6.0, 11.0, 6.0])
    data = zoh_data(design.param("a0"), design.param("a1"), design.param("b0"), design.Ts, poly,
                    require_hurwitz=method == "zoh")
    consts: list[Constant] = []
    const = _const_maker(consts)
    phi = [[const(f"Phi_{i + 1}{j + 1}", data.phi[i][j], "Phi = expm(A_e*Ts), ZOH of (2) over (x1, x2, d)") for j in range(3)] for i in range(3)]
    bd = [const(f"Bd_{i + 1}", data.bd[i], "Bd = int_0^Ts expm(A_e*tau) d tau * B_e") for i in range(3)]
    return phi, bd, consts, data


def _sampled_setup(design: Design, scheme, P, phi, bd, t: sp.Symbol, u_prev: sp.Symbol) -> "sampled_law.Setup":
    """What the implicit law needs: the model, t_k+n over the counter, the first-sample test and
    the Newton iteration count that meets the stated accuracy for the design's gains."""
    res = sampled_law.backward_euler_residual(scheme)
    gains = {getattr(P, k): design.param(k) for k in ("k0", "k1", "k2")}
    g_lo, g_hi = (1.0 / (design.param("T2") + design.param("mu2")), 1.0 / design.param("mu2"))
    n, _ = sampled_law.newton_iterations(res, gains, (design.Ts * g_lo, design.Ts * g_hi))

    tick, Ts = _sym("tick"), _sym("Ts")
    rate = exact_rate(design.Ts) if design.precision == "single" else None

    def time(k: int) -> sp.Expr:
        """t_k+k on the sample grid, as t_k is computed (k*Ts, or k/rate in float32)."""
        if k == 0:
            return t
        return (tick + k) / _sym("rate") if rate is not None else (tick + k) * Ts

    return sampled_law.Setup(phi=phi, bd=bd, Ts=Ts, time=time, u_prev=u_prev, delay=design.delay,
                             first=sp.Eq(tick, 0), iterations=n)


def _zoh_observer(lb: LetBuilder, design: Design, scheme, P, rho, model, gain=None):
    """The ZOH observer: lets its gains L(rho) now; returns ``update(xh, y, u)``, which lets the
    next estimate, the constants it uses, and ``model(xh, u)``, the model-only prediction
    Phi*xh + Bd*u (no measurement, so no gain) as expressions.  A scheme with ``zoh_update``
    (a nonlinear phase) lets its own update from the linear one and Phi, Bd, Gamma."""
    phi, bd, consts, data = model
    consts = list(consts)
    const = _const_maker(consts)
    ack = [[const(f"Ack{k}_{i + 1}", data.ack[k][i], f"Ackermann: L = Ack0 + c1*Ack1 + c2*Ack2 + c3*Ack3 (Ack{k} = Phi^{3 - k} O^-1 e3)") for i in range(3)] for k in range(4)]
    rr = [const(f"root_r{i + 1}", r, "real root of s^3 + l1 s^2 + l2 s + l3, times Ts") for i, r in enumerate(data.real_roots)]
    cc = [(const(f"root_a{i + 1}", a, "real part of a complex root pair, times Ts"),
           const(f"root_b{i + 1}", b, "imaginary part of a complex root pair, times Ts"))
          for i, (a, b) in enumerate(data.complex_roots)]
    names = [f"L{i + 1}" for i in range(3)]

    def fresh(arm: LetBuilder) -> None:
        poles = [arm.let(f"zr{i + 1}", sp.exp(r * rho), "real pole exp(r_i*Ts*rho) of the desired error map")
                 for i, r in enumerate(rr)]
        pairs = [(arm.let(f"zm{i + 1}", sp.exp(a * rho), "modulus exp(alpha_i*Ts*rho) of a complex pole pair"), sp.cos(b * rho))
                 for i, (a, b) in enumerate(cc)]
        c = [arm.let(f"cpoly{i + 1}", ci, "desired discrete polynomial prod(z - exp(r_i*rho*Ts)), coefficient")
             for i, ci in enumerate(desired_coefficients(poles, pairs))]
        for i, n in enumerate(names):
            arm.let(n, ack[0][i] + c[0] * ack[1][i] + c[1] * ack[2][i] + c[2] * ack[3][i], "observer gain by Ackermann's formula")

    def cached(arm: LetBuilder) -> None:
        for n in names:
            arm.let(n, _sym(f"gain_{n}"), "the last sample's gain: rho is unchanged")

    gains = lb.branch(sp.Eq(rho, _sym("gain_rho")), cached, fresh, names,
                      "L depends on rho alone: reuse the cached gains while rho is unchanged")

    def linear(arm: LetBuilder, xh, y, u) -> list[sp.Symbol]:
        xt1 = arm.let("xt1", y - xh[0], "innovation y - xh1")
        return [
            arm.let(f"{n}_next", sum(phi[i][j] * xh[j] for j in range(3)) + bd[i] * u + gains[i] * xt1,
                    "ZOH observer: Phi*xh + Bd*u + L*(y - xh1)")
            for i, n in enumerate(scheme.STATE)
        ]

    nonlinear = hasattr(scheme, "zoh_update")
    gam = [[const(f"Gam_{i + 1}{j + 1}", data.gam[i][j], "Gamma = int_0^Ts expm(A_e*tau) d tau (a correction held over Ts)")
            for j in range(3)] for i in range(3)] if nonlinear else None

    def update(xh, y, u) -> list[sp.Symbol]:
        if not nonlinear:
            return linear(lb, xh, y, u)
        return scheme.zoh_update(lb, P, gain, xh, y, u, SimpleNamespace(phi=phi, bd=bd, gam=gam, ack=ack, linear=linear))

    def model(xh, u) -> list[sp.Expr]:
        return [sum(phi[i][j] * xh[j] for j in range(3)) + bd[i] * u for i in range(3)]

    return update, consts, model


def _model_rhs(scheme, P, xs: list[sp.Expr], u: sp.Expr, gain) -> list[sp.Expr]:
    """The observer's right-hand side with no measurement: y and v replaced by the estimates
    xs1, xs2, so the innovation y - xs1 vanishes and only the model (2) is left (every
    correction term carries the innovation, so the gain's value does not matter)."""
    return scheme.observer_rhs(P, xs, xs[0], xs[1], u, gain)
