"""Generate a design: validate, discretize, lower its StepProgram once, print it with each
backend, write a manifest, and write the folder atomically.

The backends only print the lowered op list; they know nothing of the paper.  Output is
deterministic (no dates, paths or versions); :mod:`.outdir` writes it (atomically, and only
over a folder pt-codegen made).
"""
from __future__ import annotations

import dataclasses

import json
from pathlib import Path

import sympy as sp

from pt_codegen.core.precision import c_type
from pt_codegen.backends import c as c_backend
from pt_codegen.backends import python as py_backend
from pt_codegen.backends.c import CConfig
from pt_codegen.codegen.outdir import MARK, MARK_KEY, write_generated
from pt_codegen.design.design import Design, check_description, check_prefix, preset_names
from pt_codegen.lowering import lower_check, lower_program, lower_recheck, lower_step_check
from pt_codegen.lowering.nodes import HELPER_PREFIX, Function
from pt_codegen.lowering.discretize import build_step
from pt_codegen.lowering.elementary.expand import ACCURACY, call_helper, helper_body, header_note
from pt_codegen.lowering.elementary.expand import expand_call as elementary_expand
from pt_codegen.lowering.elementary.names import NAMES as ELEMENTARY
from pt_codegen.ir.statements import StepProgram
from pt_codegen.lowering.ops import ExpandCall
from pt_codegen.lowering.step import init_only_rules, safe_outputs
from pt_codegen.model.schemes import SCHEMES, get_scheme

__all__ = ["CConfig", "context", "manifest", "render"]


def check_printable(prog: StepProgram, design: Design) -> None:
    """Refuse, before anything is printed, every string that would reach the C unchecked.

    The design loader validates these already; this is the emitter's own guard, so a
    :class:`Design` built by hand (not loaded) cannot inject code either.
    """
    if design.scheme not in SCHEMES:
        raise ValueError(f"unknown design scheme {design.scheme!r}")
    if design.preset not in preset_names(design.scheme):
        raise ValueError(f"unknown preset {design.preset!r}")
    for name in {prog.name, design.name}:
        if why := check_prefix(name):
            raise ValueError(f"design name {name!r} {why}")
    text = design.values.get("design.description")
    if text is not None and (not isinstance(text, str) or (why := check_description(text))):
        raise ValueError(f"design.description {why if isinstance(text, str) else 'is not a string'}")


def context(prog: StepProgram, design: Design) -> dict:
    """What every backend's templates print besides the code: names, notes, structs, values."""
    check_printable(prog, design)
    scheme = get_scheme(design.scheme)
    single = design.precision == "single"
    return {
        "name": prog.name,
        "guard": prog.name.upper() + "_H",
        "upper": prog.name.upper(),
        "design": design,
        "scheme_title": scheme.TITLE,
        "source_note": scheme.SOURCE_NOTE,
        "discretization": prog.discretization,
        "Ts": repr(float(design.Ts)),
        "Ts_value": design.Ts,
        "rate_hz": repr(1.0 / design.Ts),
        "single": single,
        "precision": "single (float32)" if single else "double (float64)",
        "bounds_text": "; ".join(", ".join(f"|{n}|" for n, b in prog.input_limits.items() if b == bound) + f" <= {bound}"
                                 for bound in dict.fromkeys(prog.input_limits.values())),
        "notes": prog.header_notes,
        "state": prog.state, "params": prog.params, "inputs": prog.inputs, "outputs": prog.outputs,
        "constants": [{"name": str(k.symbol), "value": k.value, "comment": k.comment, "array": k.array, "index": k.index}
                      for k in prog.constants],
        "defaults": [(f.name, prog.param_defaults[f.name]) for f in prog.params],
        "tick": prog.tick,
        "nan_outputs": ", ".join(n for n, e in safe_outputs(prog).items() if e is sp.nan) or "none",
        "param_ranges": ";\n *   ".join(sp.sstr(r) for r in prog.param_rules) or "none",
        "init_only_text": _init_only_text(prog),
        "seen_fields": bool(prog.seen_fields),
    }


def _init_only_text(prog: StepProgram) -> str:
    """Which members only init checks: those of the rules the step leaves out (it never reads them)."""
    left = init_only_rules(prog)
    names = sorted({str(s) for r in left for s in r.free_symbols}, key=[f.name for f in prog.params].index)
    if not names:
        return ""
    return f"\n * except {', '.join(names)} (only init reads them)"


def manifest(prog: StepProgram, design: Design, cfg: CConfig) -> dict:
    def struct(kind: str, fields) -> dict:
        return {"type": f"{prog.name}_{kind}", "fields": [{"name": f.name, "type": (cfg.real if f.ctype == "double" else f.ctype), "unit": f.unit} for f in fields]}

    params = struct("params", prog.params)
    params["default"] = f"{prog.name}_default_params"
    return {
        MARK_KEY: MARK,  # outdir replaces only folders whose manifest carries this
        "design": design.scheme,
        "preset": design.preset,
        "name": prog.name,
        "Ts": design.Ts,
        "precision": cfg.real,
        "discretization": prog.discretization,
        "velocity": design.velocity,
        "limits": list(design.limits) if design.limits else None,
        "files": {"header": f"{prog.name}.h", "source": f"{prog.name}.c", "python_reference": f"{prog.name}_ref.py"},
        "functions": {"init": f"{prog.name}_init", "step": f"{prog.name}_step",
                      "check_params": f"{prog.name}_check_params", "set_params": f"{prog.name}_set_params"},
        "status": {"ok": 0, "bad_input": 1, "bad_result": 2, "bad_params": 3, "bad_state": 4},
        "structs": {
            "state": struct("state", prog.state),
            "params": params,
            "input": struct("input", prog.inputs),
            "output": struct("output", prog.outputs),
        },
        "constants": {str(c.symbol): c.value for c in prog.constants},
        "design_values": {k: (list(v) if isinstance(v, tuple) else v) for k, v in sorted(design.values.items())},
    }


def render(prog: StepProgram, design: Design, cfg: CConfig | None = None,
           expand_call: ExpandCall | None = elementary_expand) -> dict[str, str]:
    """File name -> text for one design: header, source, Python reference, manifest.
    ``expand_call``: the lowering's hook that may replace a libm call by operations.  The default,
    the generated elementary functions (:mod:`.elementary`: exp, expm1, cos, sin, tanh from + - * /
    and comparisons, so the step calls no C library function for them), keeps each a call of a
    function printed once in the file (``ptc_tanh``); another hook is spliced in at each call;
    None keeps the libm calls."""
    cfg = cfg or CConfig(precision=design.precision)
    ctx = context(prog, design)
    expanded: list[str] = []

    # the generated elementary functions stay calls of functions printed once beside the step
    own = expand_call is elementary_expand

    def hook(fn: str, args: tuple, ctype: str):
        ops = (call_helper if own else expand_call)(fn, args, ctype) if expand_call is not None else None
        if ops is not None and own and fn not in expanded:
            expanded.append(fn)
        return ops

    init, step = lower_program(prog, hook if expand_call is not None else None)
    real = c_type(design.precision)
    used = [n for n in ELEMENTARY if n in expanded]
    helpers = [Function(HELPER_PREFIX + n, helper_body(n, real)) for n in used]
    if used:
        ctx["notes"] = [*ctx["notes"], header_note(real, used)]
    ctx["helpers"] = [{"name": HELPER_PREFIX + n, "what": n, "ulp": ACCURACY[design.precision][n]} for n in used]
    checks = (lower_step_check(prog), lower_check(prog), lower_recheck(prog))
    files = c_backend.render(ctx, init, step, cfg, checks, helpers)
    files.update(py_backend.render(ctx, init, step, py_backend.PyConfig(cfg.precision), checks, helpers))
    files["manifest.json"] = json.dumps(manifest(prog, design, cfg), indent=2, sort_keys=False) + "\n"
    return files


def output_dir(design: Design, out: str | Path) -> Path:
    return Path(out) / design.name


def generate(design: Design, out: str | Path = "generated", discretization: str | None = None,
             precision: str | None = None, notes: list[str] | None = None) -> Path:
    """Write ``<out>/<design name>/`` with the header, source, Python reference and manifest;
    ``notes``: lines the header adds after the step's own (``generate``: the predicted margins,
    which the analysis layer computes above this one)."""
    if discretization:
        design = design.with_values(design__discretization=discretization)
    if precision:
        design = design.with_values(design__precision=precision)
    prog = build_step(design)
    if notes:
        prog = dataclasses.replace(prog, header_notes=[*prog.header_notes, *notes])
    files = render(prog, design, CConfig(precision=design.precision))
    return write_generated(files, output_dir(design, out))
