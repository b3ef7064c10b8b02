"""Render a :class:`StepProgram` through the Jinja2 templates into C99, Python and a manifest.

The emitters only print the statement list; they know nothing of the paper.  Output is
deterministic (no dates, paths or versions); :mod:`.outdir` writes it.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import jinja2
import sympy as sp

from .design import Design, check_description, check_prefix, preset_names
from .ir import Branch, StepProgram, before_horizon, walk
from .schemes import SCHEMES, get_scheme
from .printers import CPrinter, PyPrinter, float_literal, python_value_literal

PY_TYPES = {"double": "float", "float": "float", "int32_t": "int", "uint32_t": "int", "uint64_t": "int"}


@dataclass(frozen=True)
class CConfig:
    """Options of the C backend."""

    precision: str = "double"  # or "single"

    @property
    def real(self) -> str:
        return "float" if self.precision == "single" else "double"


def templates_dir() -> Path:
    """The Jinja2 templates: ``templates/`` of the checkout, or the copy installed in the package."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "templates", here / "templates"):
        if (candidate / "step.c.j2").is_file():
            return candidate
    raise FileNotFoundError("pt-codegen templates not found (expected templates/step.c.j2)")


def _env() -> jinja2.Environment:
    loader = jinja2.FileSystemLoader(str(templates_dir()))
    return jinja2.Environment(
        loader=loader, undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
        trim_blocks=True, lstrip_blocks=True, autoescape=False,
    )


def _is_bool(expr: sp.Expr) -> bool:
    """A truth value (printed as C int): relations and logic, not a bare Symbol (which SymPy
    also counts as a Boolean)."""
    if isinstance(expr, sp.Symbol):
        return False
    return isinstance(expr, (sp.logic.boolalg.Boolean, sp.core.relational.Relational))


def _lines(body, cp: CPrinter, pp: PyPrinter, real: str, depth: int = 0, targets: frozenset = frozenset()) -> list[dict]:
    """The statement list as template lines: ``kind`` let (a new constant local), set (assign a
    branch target), decl (declare a branch target), if / else / end, with nesting ``depth``."""
    lines: list[dict] = []
    for a in body:
        if isinstance(a, Branch):
            first = {b.target: b for b in walk(a.then)}
            for t in a.targets:
                boolean = _is_bool(first[t].expr)
                lines.append({"kind": "decl", "name": str(t), "ctype": "int" if boolean else real,
                              "comment": "set by the branch below", "depth": depth})
            lines.append({"kind": "if", "c": cp.doprint(a.cond), "py": pp.doprint(a.cond), "comment": a.comment, "depth": depth})
            lines += _lines(a.then, cp, pp, real, depth + 1, frozenset(a.targets))
            lines.append({"kind": "else", "depth": depth})
            lines += _lines(a.orelse, cp, pp, real, depth + 1, frozenset(a.targets))
            lines.append({"kind": "end", "depth": depth})
        else:
            boolean = _is_bool(a.expr)
            lines.append({
                "kind": "set" if a.target in targets else "let", "depth": depth,
                "name": str(a.target), "ctype": "int" if boolean else real,
                "c": cp.doprint(a.expr), "py": pp.doprint(a.expr), "comment": a.comment,
            })
    return lines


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


def context(prog: StepProgram, design: Design, cfg: CConfig) -> dict:
    """Everything the templates print, as plain strings and lists."""
    check_printable(prog, design)
    single = cfg.precision == "single"
    cp = CPrinter(single=single)
    pp = PyPrinter(single=single)
    ints = frozenset(f.name for f in prog.state + prog.inputs if f.ctype != "double")
    cp.int_symbols = pp.int_symbols = ints
    real = cfg.real
    # In the step, parameters and cached state are read from their struct where they are used
    # (p->k1, st->gain_L1), as CasADi's code reads arg[i][j]: a value loaded into a local at the
    # top would have to be kept (spilled) across every libm call before its use.  The Python
    # reference is translated from that same C text (p.k1, st.gain_L1).
    in_struct = {f.name: "p" for f in prog.params} | {n: "st" for n in prog.cache_fields}
    cps = CPrinter(single=single)
    cps.int_symbols = ints
    cps.field_access = {n: f"{src}->{n}" for n, src in in_struct.items()}
    pps = PyPrinter(single=single, c=cps)

    def statements(body):
        return _lines(body, cps, pps, real)

    stmts = statements(prog.body)
    horizon_c = horizon_py = None
    if prog.time_horizon is not None and prog.tick is not None:
        cond = before_horizon(prog.time_of_tick(), prog.time_horizon)
        horizon_c = "(" + cps.doprint(cond) + ")"
        horizon_py = "(" + pps.doprint(cond) + ")"
    input_checks = []
    for f in prog.inputs:
        sym = sp.Symbol(f.name, real=True)
        c, py = f"isfinite({f.name})", f"math.isfinite({f.name})"
        if f.name in prog.input_limits:
            bound = sp.LessThan(sp.Abs(sym), sp.Symbol(prog.input_limits[f.name], real=True))
            c, py = f"{c} && {cps.doprint(bound)}", f"{py} and {pps.doprint(bound)}"
        input_checks.append({"c": c, "py": py})
    param_names = [f.name for f in prog.params]
    safe = {}
    for f in prog.outputs:
        target = prog.outputs_map[f.name]
        if str(target) in {s.name for s in prog.state}:
            safe[f.name] = str(target)
        elif f.name in ("u", "u_raw"):
            safe[f.name] = "u_prev"
        else:
            safe[f.name] = None
    real_state = [f for f in prog.state if f.ctype == "double"]
    scheme = get_scheme(design.scheme)
    return {
        "name": prog.name,
        # Injective: design names are lower case (design.check_prefix), so no two share these.
        "guard": prog.name.upper() + "_H",
        "upper": prog.name.upper(),
        "real": real,
        "design": design,
        "scheme_title": scheme.TITLE,
        "source_note": scheme.SOURCE_NOTE,
        "horizon_comment": scheme.HORIZON_COMMENT,
        "discretization": prog.discretization,
        "Ts": float_literal(design.Ts),
        "ts_c": cp._number(design.Ts),
        "rate_hz": float_literal(1.0 / design.Ts),
        "single": single,
        "precision": "single (float32)" if single else "double (float64)",
        "input_checks": input_checks,
        "bounds_text": "; ".join(", ".join(f"|{n}|" for n, b in prog.input_limits.items() if b == bound) + f" <= {bound}"
                                 for bound in dict.fromkeys(prog.input_limits.values())),
        "notes": prog.header_notes,
        "state": prog.state, "params": prog.params, "inputs": prog.inputs, "outputs": prog.outputs,
        "constants": [{"name": str(c.symbol), "c": cp._number(c.value), "py": python_value_literal(c.value, single), "comment": c.comment} for c in prog.constants],
        "defaults": [{"name": n, "c": cp._number(prog.param_defaults[n]), "py": python_value_literal(prog.param_defaults[n], single)} for n in param_names],
        "top_state": [f for f in prog.state if f.name not in in_struct],
        "init": [{"name": n, "c": cp.doprint(e), "py": pp.doprint(e)} for n, e in prog.state_init.items()],
        "init_params": sorted({str(s) for e in prog.state_init.values() for s in sp.sympify(e).free_symbols}, key=param_names.index),
        "body": stmts,
        "predict": statements(prog.predict),
        "predict_state": {k: str(v) for k, v in prog.predict_state.items()},
        "outputs_map": {k: str(v) for k, v in prog.outputs_map.items()},
        "next_state": {k: str(v) for k, v in prog.next_state.items()},
        "finite_checks": [str(prog.outputs_map["u"])] + [str(v) for k, v in prog.next_state.items()
                                                         if k != "u_prev" and k not in prog.cache_fields],
        "safe": safe,
        "real_state": real_state,
        "tick": prog.tick,
        "horizon_c": horizon_c,
        "horizon_py": horizon_py,
        "py_types": PY_TYPES,
        "zero_c": cp._number(0.0),
    }


def manifest(prog: StepProgram, design: Design, cfg: CConfig) -> dict:
    def struct(kind: str, fields) -> dict:
        return {"type": f"{prog.name}_{kind}", "fields": [{"name": f.name, "type": (cfg.real if f.ctype == "double" else f.ctype), "unit": f.unit} for f in fields]}

    params = struct("params", prog.params)
    params["default"] = f"{prog.name}_default_params"
    return {
        "design": design.scheme,
        "preset": design.preset,
        "name": prog.name,
        "Ts": design.Ts,
        "precision": cfg.real,
        "discretization": prog.discretization,
        "velocity": design.velocity,
        "limits": list(design.limits) if design.limits else None,
        "files": {"header": f"{prog.name}.h", "source": f"{prog.name}.c", "python_reference": f"{prog.name}_ref.py"},
        "functions": {"init": f"{prog.name}_init", "step": f"{prog.name}_step"},
        "status": {"ok": 0, "bad_input": 1, "bad_result": 2},
        "structs": {
            "state": struct("state", prog.state),
            "params": params,
            "input": struct("input", prog.inputs),
            "output": struct("output", prog.outputs),
        },
        "constants": {str(c.symbol): c.value for c in prog.constants},
        "design_values": {k: (list(v) if isinstance(v, tuple) else v) for k, v in sorted(design.values.items())},
    }


def render(prog: StepProgram, design: Design, cfg: CConfig | None = None) -> dict[str, str]:
    """File name -> text for one design: header, source, Python reference, manifest."""
    cfg = cfg or CConfig(precision=design.precision)
    env = _env()
    ctx = context(prog, design, cfg)
    files = {
        f"{prog.name}.h": env.get_template("step.h.j2").render(ctx),
        f"{prog.name}.c": env.get_template("step.c.j2").render(ctx),
        f"{prog.name}_ref.py": env.get_template("ref.py.j2").render(ctx),
        "manifest.json": json.dumps(manifest(prog, design, cfg), indent=2, sort_keys=False) + "\n",
    }
    return files
