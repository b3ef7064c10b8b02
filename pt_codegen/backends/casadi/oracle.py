"""CasADi's own account of the whole step, status codes and rejected samples included.

Built from the StepProgram's statements before the optimisation passes (``prog.source``:
before reciprocal folding and CSE) and before any lowering, and independently of
:mod:`pt_codegen.lowering.step` (which writes the same rules once for the generated code): so a
defect in the lowering, in either printer or in an emitted file shows as a disagreement.

The rules, as ``docs/design.md`` states them: a sample is accepted when every parameter the
step reads satisfies its rule (``prog.param_rules`` from the ParamSpecs, those over what the
statements read: :func:`read_rules`), every real state value but the check cache is finite (else
status 4, invalid state: a state init never wrote), every input is finite and within its bound and every value the step writes back (the next estimate and the command; not the gain
cache, a pure function of the rest) is finite; then the outputs and the next state are the
step's.  Otherwise the status is 3 (bad parameters), 1 (bad input) or 2 (bad result), the
outputs are the current estimate, the last applied command (0 if it is not finite) and NaN for
the rest (not computed),
and the estimate advances by the observer's model alone when that is finite (else it is held);
the gain cache and the command are kept.  The parameter check's cache (``seen_*``) holds p and
``seen_ok`` the verdict, whatever the status (the step stores them when p differs from the copy
bit for bit; otherwise the copy has p's bits already).  The tick advances while t is before the horizon (or,
with bad parameters, whatever the horizon) and below UINT32_MAX.
"""
from __future__ import annotations


import casadi as ca
import sympy as sp

from pt_codegen.core.precision import Precision
from pt_codegen.ir.statements import SEEN_OK, StepProgram, before_horizon, free_symbols
from pt_codegen.backends.casadi import evaluate_body, source_symbols, to_casadi

UINT32_MAX = 2**32 - 1


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def finite(x, largest: float):
    """1 where ``x`` is finite in the generated code's type: |x| <= its largest number (NaN and
    inf compare false).  For a float32 design evaluated in double (the "float64 twin"), a value
    beyond FLT_MAX would be inf in the float32 code."""
    return ca.fabs(x) <= largest


def _all(terms):
    out = ca.SX(1)
    for t in terms:
        out = ca.logic_and(out, t)
    return out


def read_rules(prog: StepProgram, source: dict) -> list:
    """The parameter rules a sample is judged by, derived here from the statements (not taken
    from the lowering's ``step_param_rules``): every rule that reads a parameter the body, the
    prediction, the input bounds or the horizon read, or reads none."""
    read = free_symbols(source["body"]) | free_symbols(source["predict"])
    read |= {_sym(n) for n in prog.input_limits.values()}
    if prog.time_horizon is not None:
        read |= sp.sympify(prog.time_horizon).free_symbols
    return [r for r in prog.param_rules if not r.free_symbols or r.free_symbols & read]


def _safe_outputs(prog: StepProgram, base: dict, largest: float) -> list[tuple]:
    """(output field, its value on a rejected sample): an output that names a state field keeps
    that field's old value, the command u_prev (0 when it is not finite: a state init never
    wrote), anything else NaN."""
    state_names = {f.name for f in prog.state}
    out = []
    for f in prog.outputs:
        target = prog.outputs_map[f.name]
        if str(target) in state_names:
            out.append((f, base[target]))
        elif f.name in ("u", "u_raw"):
            u_prev = base[_sym("u_prev")]
            out.append((f, ca.if_else(finite(u_prev, largest), u_prev, 0)))
        else:
            out.append((f, ca.SX(float("nan"))))
    return out


def checked_step_function(prog: StepProgram) -> ca.Function:
    """``f(state, params, input, zero) -> (status, outputs, next_state)`` over vectors in the
    manifest's field order (``tick`` carried as a real number); ``zero`` is 0 (see
    :data:`~pt_codegen.backends.casadi.ZERO`)."""
    largest = Precision(prog.precision).max
    syms = source_symbols(prog)
    env, source = syms.env, syms.source
    base = dict(env)
    params_ok = _all(to_casadi(r, base) for r in read_rules(prog, source))
    inputs_ok = _all(
        ca.logic_and(finite(env[_sym(f.name)], largest),
                     ca.fabs(env[_sym(f.name)]) <= env[_sym(prog.input_limits[f.name])] if f.name in prog.input_limits else 1)
        for f in prog.inputs)
    evaluate_body(source["body"], env)
    written = [env[prog.next_state[n]] for n in prog.next_state if n not in prog.cache_fields]
    results_ok = _all(finite(v, largest) for v in written)
    cache = set(prog.seen_fields.values())
    state_ok = _all(finite(base[_sym(f.name)], largest) for f in prog.state if f.ctype == "double" and f.name not in cache)
    accepted = ca.logic_and(state_ok, ca.logic_and(params_ok, ca.logic_and(inputs_ok, results_ok)))
    status = ca.if_else(state_ok, ca.if_else(params_ok, ca.if_else(inputs_ok, ca.if_else(results_ok, 0, 2), 1), 3), 4)
    seen = {f: base[_sym(k)] for k, f in prog.seen_fields.items()}
    if seen:
        seen[SEEN_OK] = ca.if_else(params_ok, 1, 0)
    outs = [ca.if_else(accepted, env[prog.outputs_map[f.name]], safe) for f, safe in _safe_outputs(prog, base, largest)]
    pred_env = evaluate_body(source["predict"], dict(base))
    predicted = {n: pred_env[s] for n, s in prog.predict_state.items()}
    pred_ok = _all(finite(v, largest) for v in predicted.values())
    nxt = []
    for f in prog.state:
        old = base[_sym(f.name)]
        if f.name == prog.tick:
            if prog.time_horizon is None:
                nxt.append(old)
            else:
                before = to_casadi(before_horizon(prog.time_of_tick(), prog.time_horizon), base)
                go = ca.logic_and(ca.logic_or(ca.logic_not(params_ok), before), old < UINT32_MAX)
                nxt.append(ca.if_else(go, old + 1, old))
            continue
        if f.name in seen:  # the check cache: p as the step saw it, and the verdict
            nxt.append(seen[f.name])
            continue
        rejected = ca.if_else(pred_ok, predicted[f.name], old) if f.name in predicted else old
        nxt.append(ca.if_else(accepted, env[prog.next_state[f.name]], rejected))
    return ca.Function(prog.name + "_checked", syms.args, [status, ca.vertcat(*outs), ca.vertcat(*nxt)],
                       ["state", "params", "input", "zero"], ["status", "outputs", "next_state"])
