"""From a validated design to the discrete step over one sample Ts (a :class:`StepProgram`).

Measurement, velocity, command and reference are held over the sample.  Output first, then
update: the command u is computed from the current estimate, then the observer advances with
that (limited) u.  The observer's discretization is one object per method
(:mod:`pt_codegen.lowering.discretizations`):

* ``euler``  xh[k+1] = xh[k] + Ts*f(t_k, xh[k])
* ``rk4``    classical Runge-Kutta, the observer's time-varying gains (the scheme's
             ``observer_gain``) evaluated at t, t+Ts/2, t+Ts/2, t+Ts (one gain after the horizon)
* ``zoh``    exact ZOH discretization of the nominal extended model with the continuous
             design's time-varying poles mapped to z = exp(lambda*Ts) (see :mod:`.zoh`);
             only for schemes whose observer is linear in xh (``scheme.DISCRETIZATIONS``)

Schemes declare their outputs beyond the common ones, their horizon (None: no sample counter)
and extra header notes; statements nothing reads are dropped before CSE
(:mod:`pt_codegen.lowering.discretizations.passes`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import sympy as sp

from pt_codegen.design.design import COMMON_SPECS, INPUT_LIMITS, Design
from pt_codegen.lowering.discretizations import Discretization, StepContext, get_discretization, sym as _sym
from pt_codegen.lowering.discretizations.passes import optimise
from pt_codegen.lowering.discretizations.zoh_observer import RAMP_STATE, zoh_model
from pt_codegen.ir.statements import Constant, Field, LetBuilder, StepProgram, drop_unused, free_symbols, walk
from pt_codegen.lowering import position
from pt_codegen.lowering.paramcheck import rules as param_rules, seen_fields, step_rules, verdict_field
from pt_codegen.model.schemes import estimate, get_scheme, sampled_law
from pt_codegen.model.schemes.protocol import has_hook
from pt_codegen.model.schemes import projection
from pt_codegen.model.schemes.projection import Model as ProjectionModel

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


@dataclass
class Interface:
    """The step's inputs and state fields, and the input bounds among the parameters."""

    inputs: list[Field]
    state: list[Field]
    limit_keys: list[str]


#: Where a scheme has no sample counter, the implicit projection law tells its first sample (no
#: prediction to compare with yet) by this flag.
PRIMED = Field("primed", unit="-", doc="0 before the first sample, 1 after (s_pred holds a prediction)")


@dataclass
class Control:
    """The control law's statements: the limited and raw command, the implicit law (or None)."""

    u: sp.Expr
    u_raw: sp.Expr
    law: object = None
    iterations: int = 0  # Newton steps of the sampled law


def build_step(design: Design, discretization: str | None = None) -> StepProgram:
    """The discrete step of ``design`` as one ordered, CSE'd statement list."""
    method = discretization or design.discretization
    scheme = get_scheme(design.scheme)
    if method not in scheme.DISCRETIZATIONS:
        raise ValueError(f"design {design.scheme!r} does not support discretization {method!r}; "
                         f"allowed: {', '.join(scheme.DISCRETIZATIONS)}")
    disc = get_discretization(method)
    ctx, iface = _context(design, method, scheme, disc)
    if position.enabled(design):
        ctx.position = position.position(ctx)
    disc.before_controller(ctx)
    ctl = _control(ctx, disc)
    extra_next = ctl.law.finish(ctx.lb, ctl.u) if ctl.law else {}
    # with a computation delay the observer advances with the command applied over this sample
    nxt = disc.update(ctx, ctx.u_prev if design.delay else ctl.u)
    pred = disc.prediction(ctx)
    outputs_map = {"u": ctl.u, "u_raw": ctl.u_raw, "xhat1": ctx.xh[0], "xhat2": ctx.xh[1], "dhat": ctx.xh[2]}
    outputs_map.update({f.name: _sym(name) for f, name in scheme.OUTPUTS})
    next_state = dict(zip(scheme.STATE, nxt))
    next_state["u_prev"] = ctl.u
    next_state.update(extra_next)
    next_state.update(disc.next_state(ctx))
    if ctx.position is not None:
        next_state.update(position.next_state(ctx, ctx.position))
    next_state.update(ctx.ramp_next)
    if _projected(design, scheme) and not ctx.timed:
        next_state[PRIMED.name] = ctx.lb.let("primed_next", sp.Integer(1), "a sample has run: s_pred holds a prediction")
    body = drop_unused(ctx.lb.body, list(outputs_map.values()) + list(next_state.values()))
    _check_body(ctx, body, iface, outputs_map)
    plant = [Constant(_sym(k), design.param(k), "plant (2), folded at generation time") for k in ("a0", "a1", "b0")]
    plb = LetBuilder()
    pred_syms = [plb.let(f"{n}_pred", e, "the observer's model alone over Ts: held command, no measurement")
                 for n, e in zip(scheme.STATE, pred)]
    opt = optimise(body, plb.body, ctx.constants + plant)
    used = free_symbols(opt.body) | free_symbols(opt.predict) | {ctx.u_prev}
    params, defaults = _params(ctx, iface, used)
    constants = [c for c in ctx.constants + plant + opt.inverses if c.symbol in used]
    all_rules = tuple(rule for _, rule in param_rules(design, params))
    checked = step_rules(all_rules, _init_only(scheme, used))
    seen = seen_fields(params, checked)
    cache = list(seen.values()) + ([verdict_field()] if seen else [])
    state_init = _state_init(ctx, disc)
    state_init.update({f.name: (sp.Integer(0) if f.ctype == "uint32_t" else sp.nan) for f in cache})
    return StepProgram(
        name=design.name, state=iface.state + cache, params=params, inputs=iface.inputs,
        outputs=list(COMMON_OUTPUTS) + [f for f, _ in scheme.OUTPUTS], constants=constants,
        body=opt.body, outputs_map=outputs_map, next_state=next_state,
        time_horizon=scheme.horizon(ctx.P), tick="tick" if ctx.timed else None,
        param_defaults=defaults, state_init=state_init,
        header_notes=_notes(ctx, disc, constants, ctl), discretization=method,
        cache_fields=disc.cache_fields + tuple(f.name for f in cache), time=ctx.t_expr, predict=opt.predict,
        predict_state=dict(zip(scheme.STATE, pred_syms)),
        input_limits={f.name: INPUT_LIMITS[f.name] for f in iface.inputs if f.name in INPUT_LIMITS},
        precision=design.precision, source=opt.source,
        param_rules=all_rules, step_param_rules=checked, seen_fields={k: f.name for k, f in seen.items()},
    )


def with_run_time_values(prog: StepProgram, design: Design) -> StepProgram:
    """``prog``, the step built for another design of the same build, with ``design``'s values of
    its run-time parameters (the members of its params struct) as its defaults: the statement list
    is the same (those values are read from p, never folded), the values are the ones a caller
    would set at run time (a sweep run's gains, a tune candidate's)."""
    return dataclasses.replace(prog, param_defaults={k: float(design.param(k)) for k in prog.param_defaults})


def _interface(design: Design, scheme, disc: Discretization, timed: bool) -> Interface:
    inputs = [Field("y", unit="um", doc="measured position x1(t_k)")]
    if design.velocity == "measured":
        inputs.append(Field("v", unit="um/s", doc="measured velocity x2(t_k)"))
    inputs += REF_INPUTS
    state = [Field(n, unit=scheme.STATE_UNITS[n], doc="observer state") for n in scheme.STATE]
    state.append(Field("u_prev", unit="V", doc="last applied command (the safe output on rejected input)"))
    if timed:
        state.append(Field("tick", "uint32_t", unit="samples", doc="sample counter; stops once t >= max(T1, T2)"))
    state += list(disc.state)
    state += _law_state(design, scheme, timed)
    if position.enabled(design):
        state += list(position.STATE)
    state += _ramp_state(design, scheme, disc.name)
    order = list(INPUT_LIMITS.values())
    limit_keys = sorted({INPUT_LIMITS[f.name] for f in inputs if f.name in INPUT_LIMITS}, key=order.index)
    return Interface(inputs, state, limit_keys)


def _predictive(design: Design, scheme) -> bool:
    """The predictive sampled-data law (its own state), not a scheme's implicit projection law."""
    return design.controller == "implicit" and has_hook(scheme, "sampled_controller")


def _ramp(design: Design, scheme, method: str) -> bool:
    """The law reads the ramp-corrected estimate (design.estimate = ramp)."""
    return _predictive(design, scheme) and estimate.estimate_is_ramp({**design.values, "design.discretization": method})


def _ramp_state(design: Design, scheme, method: str) -> list[Field]:
    """The ramp estimate's innovation filter state (design.ramp_gain < 1), else none."""
    return list(RAMP_STATE) if _ramp(design, scheme, method) and estimate.ramp_gain(design.values) != 1 else []


def _projected(design: Design, scheme) -> bool:
    """A scheme's implicit projection law (the baselines')."""
    return design.controller == "implicit" and not has_hook(scheme, "sampled_controller")


def _law_state(design: Design, scheme, timed: bool) -> list[Field]:
    """The implicit law's own state fields, all starting at 0 (none for the explicit law): both
    implicit laws keep the s the last sample predicted (the d~ emulation); a projection law
    without a sample counter also keeps the flag that tells its first sample."""
    if _predictive(design, scheme):
        return list(sampled_law.STATE)
    if _projected(design, scheme):
        return list(projection.STATE) + ([] if timed else [PRIMED])
    return []


def _context(design: Design, method: str, scheme, disc: Discretization) -> tuple[StepContext, Interface]:
    """The statement builder with the time t_k let, the constants Ts (and the rate), the model."""
    P = scheme.symbols()
    timed = scheme.horizon(P) is not None
    iface = _interface(design, scheme, disc, timed)
    reserved = {f.name for f in iface.inputs + iface.state} | {s.key for s in scheme.SPECS} | {
        "a0", "a1", "b0", "Ts", "rate", "u_min", "u_max", "status"} | set(iface.limit_keys)
    lb = LetBuilder(reserved)
    tick, Ts = _sym("tick"), _sym("Ts")
    constants: list[Constant] = [Constant(Ts, design.Ts, "sample time [s]")]
    rate = exact_rate(design.Ts) if design.precision == "single" else None
    if not timed:
        t_expr, t = None, _sym("t")  # no gain depends on time: must not appear in the step
    elif rate is not None:
        constants.append(Constant(_sym("rate"), float(rate), "sample rate 1/Ts [Hz], an integer"))
        t_expr = tick / _sym("rate")
        t = lb.let("t", t_expr, "time t_k = k/rate, correctly rounded: t_k = T exactly when T is on the sample grid")
    else:
        t_expr = tick * Ts
        t = lb.let("t", t_expr, "time t_k = k*Ts (the counter k stops at max(T1, T2))")
    implicit = design.controller == "implicit"
    model = zoh_model(design, scheme, P, method) if method == "zoh" or implicit else None
    ctx = StepContext(design, method, scheme, P, lb, timed, design.velocity == "measured", t, t_expr, rate, model,
                      constants)
    return ctx, iface


def _control(ctx: StepContext, disc: Discretization) -> Control:
    """The control law's statements up to the (limited) command u."""
    design, scheme, P, lb, t = ctx.design, ctx.scheme, ctx.P, ctx.lb, ctx.t
    y, x2, dhat = ctx.y, ctx.velocity(ctx.xh), ctx.xh[2]
    if _ramp(design, scheme, ctx.method):
        if ctx.method != "zoh":
            raise ValueError(f"design.estimate = 'ramp' needs discretization zoh, not {ctx.method!r}")
        x2r, dhat = disc.ramp_estimate(ctx, estimate.ramp_gain(design.values))
        x2 = x2 if ctx.measured else x2r
    ref = [_sym(n) for n in ("xd", "xd_dot", "xd_ddot")]
    law, iterations = None, 0
    if design.controller == "implicit":
        phi, bd, model_consts, _ = ctx.model
        if ctx.method != "zoh":
            ctx.constants += model_consts
    if _predictive(design, scheme):
        setup = _sampled_setup(ctx, phi, bd, disc)
        law, iterations = scheme.sampled_controller(lb, P, setup, y, x2, dhat, *ref), setup.iterations
        u_raw = law.u_raw
    elif design.controller == "implicit":  # the scheme's implicit (projection) law, predicted by the same model
        t_next = ctx_time(ctx, 1) if ctx.timed else t
        first = sp.Eq(_sym("tick"), 0) if ctx.timed else sp.Eq(_sym(PRIMED.name), 0)
        law = scheme.controller(lb, P, t, y, x2, dhat, *ref, implicit=ProjectionModel(phi, bd, ctx.Ts, t_next, first=first))
        u_raw = law.u_raw
    else:
        u_raw = scheme.controller(lb, P, t, y, x2, dhat, *ref)
    if not design.limits:
        return Control(u_raw, u_raw, law, iterations)
    # A clamp by comparisons (no call to fmin/fmax); a NaN u_raw stays NaN, so the finiteness
    # check of u rejects it instead of passing u_min on.
    u_min, u_max = _sym("u_min"), _sym("u_max")
    u = lb.let("u", sp.Piecewise((u_max, u_raw > u_max), (u_min, u_raw < u_min), (u_raw, True)),
               "command limits [u_min, u_max]")
    return Control(u, u_raw, law, iterations)


def ctx_time(ctx: StepContext, k: int) -> sp.Expr:
    """t_k+k on the sample grid, as t_k is computed (k*Ts, or k/rate in float32)."""
    if k == 0:
        return ctx.t
    tick = _sym("tick")
    return (tick + k) / _sym("rate") if ctx.rate is not None else (tick + k) * ctx.Ts


def _sampled_setup(ctx: StepContext, phi, bd, disc: Discretization) -> "sampled_law.Setup":
    """What the implicit law needs: the model, t_k+n over the counter, the first-sample test and
    the Newton iteration count that meets the stated accuracy for the design's gains."""
    design, P = ctx.design, ctx.P
    res = sampled_law.backward_euler_residual(ctx.scheme)
    gains = {getattr(P, k): design.param(k) for k in ("k0", "k1", "k2")}
    g_lo, g_hi = (1.0 / (design.param("T2") + design.param("mu2")), 1.0 / design.param("mu2"))
    n, _ = sampled_law.newton_iterations(res, gains, (design.Ts * g_lo, design.Ts * g_hi))
    emulation, miss_gain = sampled_law.law_options(design.values, design.delay)
    rate_on = sampled_law.bias_uses_rate({**design.values, "design.discretization": ctx.method})
    d_rate = _dhat_rate(ctx, disc) if rate_on else sp.Integer(0)
    return sampled_law.Setup(phi=phi, bd=bd, Ts=ctx.Ts, time=lambda k: ctx_time(ctx, k), u_prev=ctx.u_prev,
                             delay=design.delay, first=sp.Eq(_sym("tick"), 0), iterations=n,
                             emulation=emulation, miss_gain=miss_gain, d_rate=d_rate)


def _dhat_rate(ctx: StepContext, disc: Discretization) -> sp.Expr:
    """d_hat' over the coming sample as the observer's own update makes it (the zoh observer:
    (dhat_next - dhat)/Ts); a discretization that cannot tell it before the control law is refused."""
    rate = disc.dhat_rate(ctx)
    if rate is None:
        raise ValueError(f"design.bias = 'dhat_rate' needs the observer's d_hat' before the control law "
                         f"(discretization zoh), not {ctx.method!r}")
    return ctx.lb.let("dhat_rate", rate, "d_hat' of the observer over the coming sample, for the velocity bias")


def _check_body(ctx: StepContext, body, iface: Interface, outputs_map: dict) -> None:
    defined = {a.target for a in walk(body)} | {_sym(f.name) for f in iface.inputs + iface.state}
    missing = [str(s) for s in outputs_map.values() if s not in defined]
    if missing:
        raise ValueError(f"scheme {ctx.design.scheme!r}: outputs show undefined statements {missing}")
    if not ctx.timed and ctx.t in free_symbols(body):
        raise ValueError(f"scheme {ctx.design.scheme!r} uses t but declares no horizon (no sample counter)")


def _init_only(scheme, used: set) -> set[sp.Symbol]:
    """The parameters only init reads: the initial estimate's keys the step body never uses."""
    return {_sym(k) for k in scheme.STATE_INIT.values()} - set(used)


def _params(ctx: StepContext, iface: Interface, used: set) -> tuple[list[Field], dict[str, float]]:
    """The run-time parameters the step reads (or init needs), with the design's values."""
    design, scheme = ctx.design, ctx.scheme
    params: list[Field] = []
    defaults: dict[str, float] = {}
    init_keys = set(scheme.STATE_INIT.values())
    for spec in scheme.SPECS:
        if _sym(spec.key) in used or spec.key in init_keys:
            params.append(Field(spec.key, unit=spec.unit, doc=spec.doc))
            defaults[spec.key] = design.param(spec.key)
    if design.limits:
        for key in ("u_min", "u_max"):
            params.append(Field(key, unit="V", doc="command limit"))
            defaults[key] = design.param(key)
    for key in iface.limit_keys:
        spec = next(s for s in COMMON_SPECS if s.path == f"limits.{key}")
        params.append(Field(key, unit=spec.unit, doc=spec.doc))
        defaults[key] = design.param(key)
    return params, defaults


def _state_init(ctx: StepContext, disc: Discretization) -> dict[str, sp.Expr]:
    u0 = sp.Integer(0)
    if ctx.design.limits:
        u0 = sp.Min(sp.Max(u0, _sym("u_min")), _sym("u_max"))
    state_init = {n: _sym(k) for n, k in ctx.scheme.STATE_INIT.items()}
    state_init["u_prev"] = u0
    state_init.update(disc.state_init())
    state_init.update({f.name: sp.Integer(0) for f in _law_state(ctx.design, ctx.scheme, ctx.timed)})
    if ctx.position is not None:
        state_init.update({f.name: sp.Integer(0) for f in position.STATE})
    state_init.update({f.name: sp.Integer(0) for f in _ramp_state(ctx.design, ctx.scheme, ctx.method)})
    return state_init


def _notes(ctx: StepContext, disc: Discretization, constants: list[Constant], ctl: Control) -> list[str]:
    design = ctx.design
    notes = [
        f"Discretization: {disc.name}. Velocity: {design.velocity}.",
        "Folded at generation time: " + ", ".join(str(c.symbol) for c in constants) + ".",
    ]
    notes += disc.notes(ctx)
    if _predictive(design, ctx.scheme):
        notes.append(f"Controller: implicit (the sampled-data law: backward Euler of (28), {ctl.iterations} Newton steps, "
                     "ZOH prediction of the errors); see docs/sampled.md.")
    elif design.controller == "implicit":
        notes.append("Controller: implicit (the reaching law's sign() discretized as a projection, backward Euler; "
                     "closed form, no iteration; d~ emulated by s_pred and e2 taken as the held sample's mean, "
                     "as the sampled-data law does).")
    if ctx.position is not None:
        notes += position.notes(design)
    if _ramp(design, ctx.scheme, ctx.method):
        notes.append("Estimate: the law reads the observer's estimate corrected along its steady error under a ramp of d, "
                     f"from the innovation low-passed with the gain {sp.sstr(estimate.ramp_gain(design.values))} "
                     "(design.estimate = ramp, design.ramp_gain; docs/robustness.md).")
    if design.delay:
        notes.append("Delay: 1 sample: apply out.u at the next sample; the observer advances with the command applied now (u_prev).")
    return notes + ctx.scheme.header_notes(design)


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
