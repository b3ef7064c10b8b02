"""The whole step of a design as one step list (:mod:`.nodes`), built from its StepProgram.

Written once, here, for every backend: the parameter check (:mod:`pt_codegen.lowering.paramcheck`), the
input checks (finite and within bounds), the body, the finiteness test of the results, the
write-back of outputs and state, the safe outputs and the model-only prediction of a rejected
sample, and the tick advance.  :func:`init_list` is the ``init`` function and
:func:`check_list` the ``check_params`` function the same way.
"""
from __future__ import annotations

import sympy as sp

from pt_codegen.core.precision import c_type
from pt_codegen.ir.statements import SEEN_OK, Assignment, Branch, StepProgram, before_horizon
from pt_codegen.lowering.nodes import All, Any_, Comment, Const, Declare, If, Let, Lit, Load, Return, Set, Status, Store, is_bool_expr
from pt_codegen.lowering.ops import CheckParams, IsFinite, RecheckParams, SameBits, StepParamsOk

STATUS = {"OK": 0, "BAD_INPUT": 1, "BAD_RESULT": 2, "BAD_PARAMS": 3, "BAD_STATE": 4}
PARAMS_OK = "params_ok"


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def real_type(prog: StepProgram) -> str:
    return c_type(prog.precision)


def field_type(prog: StepProgram, ctype: str) -> str:
    return real_type(prog) if ctype == "double" else ctype


def in_place(prog: StepProgram) -> dict[str, str]:
    """Values read from their struct where they are used (``p->k1``, ``st->gain_L1``), as
    CasADi's code reads ``arg[i][j]``: a value loaded at the top would be kept (spilled) across
    every libm call before its use."""
    return {f.name: "p" for f in prog.params} | {n: "st" for n in prog.cache_fields}


def constant_atoms(prog: StepProgram) -> dict:
    """Name -> :class:`Const` of every generation-time constant (an array entry by its index)."""
    real = real_type(prog)
    return {c.symbol.name: Const(c.symbol.name, real, c.array.name if c.array else "", c.index)
            for c in prog.constants}


def environment(prog: StepProgram) -> dict:
    """Name -> atom for the symbols a step list reads that are not its own locals."""
    real = real_type(prog)
    env: dict = constant_atoms(prog)
    kinds = {f.name: field_type(prog, f.ctype) for f in prog.state}
    for name, struct in in_place(prog).items():
        env[name] = Load(struct, name, kinds.get(name, real))
    env.update({n: Status(n) for n in STATUS})
    return env


def body_list(body) -> list:
    """The StepProgram's statements as step-list statements (a branch declares its targets)."""
    out: list = []
    for st in body:
        if isinstance(st, Branch):
            first = {str(a.target): a for a in _top(st.then)}
            for t in st.targets:
                out.append(Declare(str(t), "bool" if is_bool_expr(first[str(t)].expr) else "real"))
            out.append(If(st.cond, tuple(_arm(st.then, st.targets)), tuple(_arm(st.orelse, st.targets)), st.comment))
        else:
            out.append(Let(str(st.target), st.expr, "bool" if is_bool_expr(st.expr) else "real", st.comment))
    return out


def _top(arm):
    return [a for a in arm if isinstance(a, Assignment)]


def _arm(arm, targets) -> list:
    names = {str(t) for t in targets}
    out = []
    for st in body_list(arm):
        if isinstance(st, Let) and st.name in names:
            out.append(Set(st.name, st.expr, st.comment))
        else:
            out.append(st)
    return out


def _typed(stmts: list, real: str) -> list:
    """Replace the placeholder type ``real`` by the design's real type, recursively."""
    out = []
    for st in stmts:
        if isinstance(st, Let) and st.ctype == "real":
            st = Let(st.name, st.expr, real, st.comment)
        elif isinstance(st, Declare) and st.ctype == "real":
            st = Declare(st.name, real, st.expr, st.comment)
        elif isinstance(st, If):
            st = If(st.cond, tuple(_typed(list(st.then), real)), tuple(_typed(list(st.orelse), real)), st.comment)
        out.append(st)
    return out


#: The command a rejected sample outputs (:func:`held_command`).
U_HELD = "u_held"


def held_command() -> list:
    """``u_held``: the last applied command ``u_prev``, or 0 when it is not finite (a state
    init never wrote), so the output of a rejected sample is always a finite command."""
    return [Declare(U_HELD, "real", sp.Integer(0)),
            If(IsFinite(_sym("u_prev")), (Set(U_HELD, _sym("u_prev")),), (),
               "the last applied command, if the state holds one")]


def safe_outputs(prog: StepProgram) -> dict[str, sp.Expr]:
    """The output of a rejected sample: the estimate itself, the last applied command for the
    command fields (0 when the state holds no finite one: a state init never wrote), NaN for the
    rest (not computed: NaN marks them so, where 0 would look like a valid sliding variable or
    error)."""
    state_names = {f.name for f in prog.state}
    safe = {}
    for f in prog.outputs:
        target = prog.outputs_map[f.name]
        if str(target) in state_names:
            safe[f.name] = target
        elif f.name in ("u", "u_raw"):
            safe[f.name] = _sym(U_HELD)
        else:
            safe[f.name] = sp.nan
    return safe


PARAMS_WHAT = "every parameter the step reads within its range (pt_codegen.lowering.paramcheck)"


STEP_CHECK_WHAT = "the step's parameter rules: step_params_ok, where they are"


def step_check_list(prog: StepProgram) -> list:
    """The step list of ``step_params_ok(p)``: the rules over every parameter the step reads
    (``prog.step_param_rules``), printed here once; check_params and the step call it."""
    rules = prog.step_param_rules
    return [Let(PARAMS_OK, All(tuple(rules) or (sp.true,)), "bool", PARAMS_WHAT), Return(PARAMS_OK)]


def init_only_rules(prog: StepProgram) -> tuple:
    """The rules the step leaves out (over what only init reads): check_params adds them."""
    return tuple(r for r in prog.param_rules if r not in prog.step_param_rules)


def params_verdict(prog: StepProgram) -> list:
    """``params_ok`` of the step.  With a check cache (``prog.seen_fields``) the rules run
    (out of line: :func:`recheck_list`) only when p differs bit for bit from the values they
    last saw; otherwise the verdict stored then stands."""
    if not prog.seen_fields:
        return [Let(PARAMS_OK, StepParamsOk(), "bool", STEP_CHECK_WHAT)]
    same = All(tuple(SameBits(_sym(k), _sym(v)) for k, v in prog.seen_fields.items()))
    return [Declare(PARAMS_OK, "bool"),
            If(same, (Set(PARAMS_OK, sp.Ne(_sym(SEEN_OK), 0)),),
               (Set(PARAMS_OK, RecheckParams()),),
               "p as the last check saw it, bit for bit: that check's verdict stands")]


def recheck_list(prog: StepProgram) -> list:
    """The step list of the out-of-line check: the step's rules over p; p's values and the
    verdict stored in the check cache (whatever the verdict); returns the verdict."""
    real = real_type(prog)
    return [Let(PARAMS_OK, StepParamsOk(), "bool", STEP_CHECK_WHAT),
            *(Store("st", v, _sym(k), real) for k, v in prog.seen_fields.items()),
            If(_sym(PARAMS_OK), (Store("st", SEEN_OK, Lit.of(1, "uint32_t"), "uint32_t"),),
               (Store("st", SEEN_OK, Lit.of(0, "uint32_t"), "uint32_t"),)),
            Return(PARAMS_OK)]


def result_checks(prog: StepProgram) -> list[sp.Symbol]:
    """The values whose finiteness accepts a sample: the command and every next state (not the
    u_prev copy of the command, nor the gain cache: a pure function of the other values)."""
    return [prog.outputs_map["u"]] + [v for k, v in prog.next_state.items() if k != "u_prev" and k not in prog.cache_fields]


def input_checks(prog: StepProgram) -> All:
    """Every input finite and within its bound.  For a bounded input the one comparison
    |x| <= bound is both: it is false for NaN and for +-inf, the bound being finite (a parameter
    the step checks first, at most 1e30), so no separate isfinite is printed for it."""
    terms = []
    for f in prog.inputs:
        x = _sym(f.name)
        if f.name in prog.input_limits:
            terms.append(sp.LessThan(sp.Abs(x), _sym(prog.input_limits[f.name])))
        else:
            terms.append(IsFinite(x))
    return All(tuple(terms))


def state_checks(prog: StepProgram) -> list[sp.Symbol]:
    """The state values that must be finite for the state to be one init or the step wrote:
    every real field but the parameter check's cache (whose NaN means "nothing seen yet").
    A state never initialized (filled with 0xFF: NaN everywhere) fails this."""
    cache = set(prog.check_cache())
    return [_sym(f.name) for f in prog.state if f.ctype == "double" and f.name not in cache]


STATE_WHAT = "the state is one init or the step wrote (its values finite): else refused as invalid"


def whole_step(prog: StepProgram) -> list:
    """The step list of ``prog``'s step function (see the module docstring)."""
    real = real_type(prog)
    places = in_place(prog)
    body = body_list(prog.body)
    out: list = [Comment("Inputs, held over the sample.")]
    out += [Let(f.name, Load("in", f.name, real), real) for f in prog.inputs]
    out.append(Comment("State at the start of the sample (parameters are read from p where they are used)."))
    out += [Let(f.name, Load("st", f.name, field_type(prog, f.ctype)), field_type(prog, f.ctype))
            for f in prog.state if f.name not in places]
    t_name = prog.time_symbol
    hoisted = bool(prog.tick) and bool(body) and isinstance(body[0], Let) and body[0].name == t_name
    if hoisted:  # the time is computed once, for the body and the tick advance
        out.append(body.pop(0))
    out += params_verdict(prog)
    out.append(Declare("status", "int", Status("OK")))
    commit = [Store("out", f.name, prog.outputs_map[f.name], real) for f in prog.outputs]
    kinds = {f.name: field_type(prog, f.ctype) for f in prog.state}
    commit += [Store("st", k, v, kinds[k]) for k, v in prog.next_state.items()]
    checked = All(tuple(IsFinite(v) for v in result_checks(prog)))
    accept = body + [If(checked, tuple(commit), (Set("status", Status("BAD_RESULT")),),
                        "accept the sample only if the command and the next estimate are finite")]
    guarded = If(input_checks(prog), tuple(accept), (Set("status", Status("BAD_INPUT")),),
                 "every input finite and within its bound")
    checked_params = If(_sym(PARAMS_OK), (guarded,),
                        (Set("status", Status("BAD_PARAMS"), "parameters out of range: nothing is computed from them"),),
                        "parameters within their ranges")
    state = state_checks(prog)
    out.append(If(All(tuple(IsFinite(x) for x in state)), (checked_params,), (Set("status", Status("BAD_STATE")),),
                  STATE_WHAT) if state else checked_params)
    safe = safe_outputs(prog)
    reject: list = held_command() if _sym(U_HELD) in safe.values() else []
    reject += [Store("out", n, e, real) for n, e in safe.items()]
    if prog.predict_state:
        reject += body_list(prog.predict)
        ok = All(tuple(IsFinite(v) for v in prog.predict_state.values()))
        reject.append(If(ok, tuple(Store("st", k, v, kinds[k]) for k, v in prog.predict_state.items()), (),
                         "the observer's model alone (held command, no measurement), kept only if finite"))
    out.append(If(sp.Ne(_sym("status"), _sym("OK")), tuple(reject), (),
                  "rejected sample: hold the last applied command, report the current estimate"))
    if prog.time_horizon is not None and prog.tick is not None:
        t_expr = _sym(t_name) if hoisted else prog.time_of_tick()
        tick = _sym(prog.tick)
        # With bad parameters the horizon (T1, T2) is unknown: time keeps advancing.
        cond = All((Any_((sp.Not(_sym(PARAMS_OK)), before_horizon(t_expr, prog.time_horizon))),
                    sp.StrictLessThan(tick, sp.Integer(2**32 - 1))))
        out.append(If(cond, (Store("st", prog.tick, tick + 1, "uint32_t"),), (),
                      "advance time until every Gamma is constant; the counter never wraps"))
    out.append(Return("status"))
    return _typed(out, real)


def init_list(prog: StepProgram) -> list:
    """The step list of ``prog``'s init function: the initial estimate of ``p``, tick 0, status
    OK; with parameters out of range, the initial estimate of the design's own values and
    status BAD_PARAMS (the state is always defined).  Each state field is stored once: a field
    whose value does not depend on p directly, one that does as p's value or the design's."""
    kinds = {f.name: field_type(prog, f.ctype) for f in prog.state}
    defaults = {_sym(n): sp.Float(v) for n, v in prog.param_defaults.items()}
    ok = _sym(PARAMS_OK)
    out: list = [Let(PARAMS_OK, CheckParams(), "bool", "p within its ranges: check_params, where the rules are")]
    note = "p's initial estimate, or the design's own where p is out of range"
    for n, e in prog.state_init.items():
        e = sp.sympify(e)
        fallback = e.xreplace(defaults)
        value = e if fallback == e else sp.Piecewise((e, ok), (fallback, True))
        out.append(Store("st", n, value, kinds[n], "" if fallback == e else note))
    if prog.tick:
        out.append(Store("st", prog.tick, Lit.of(0, "uint32_t"), "uint32_t"))
    out += [Declare("status", "int", Status("OK")),
            If(sp.Not(ok), (Set("status", Status("BAD_PARAMS"), "parameters out of range"),)),
            Return("status")]
    return _typed(out, real_type(prog))


def check_list(prog: StepProgram) -> list:
    """The step list of ``prog``'s check_params function: OK or BAD_PARAMS."""
    left = init_only_rules(prog)
    what = "the step's parameters (step_params_ok)" + (" and those only init reads" if left else "")
    return [Declare("status", "int", Status("BAD_PARAMS")),
            If(All((StepParamsOk(), *left)), (Set("status", Status("OK")),), (), what + " within their ranges"),
            Return("status")]


def init_environment(prog: StepProgram) -> dict:
    real = real_type(prog)
    env = constant_atoms(prog)
    env.update({f.name: Load("p", f.name, real) for f in prog.params})
    env.update({n: Status(n) for n in STATUS})
    return env
