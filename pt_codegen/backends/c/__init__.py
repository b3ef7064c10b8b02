"""The C99 backend: ``<name>.h`` and ``<name>.c`` from the lowered op list."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pt_codegen.core.precision import c_type
from pt_codegen.lowering.elementary.ops import ROUNDING_NOTE
from pt_codegen.lowering.nodes import Function
from pt_codegen.core.templates import jinja_env
from pt_codegen.core.templates import templates_dir as _templates
from pt_codegen.backends.printing import array_rows, check_texts, constant_blocks, constants_heading
from pt_codegen.backends.c.literals import float_literal
from pt_codegen.backends.c.format import format_c
from pt_codegen.backends.c.printer import CPrinter

#: Flags the generated C requires (stated in the header): IEEE semantics, no contraction.
REQUIRED_FLAGS = "-std=c99 -ffp-contract=off, and never -ffast-math or -ffinite-math-only"
#: Macros that accept what the source refuses by default (see the header's "Same bits"): values
#: within the elementary functions' ulp bounds where FLT_EVAL_METHOD keeps intermediates wide,
#: and a gcc GNU-mode build that passes -ffp-contract=off.
ALLOW_EXCESS_PRECISION = "PT_CODEGEN_ALLOW_EXCESS_PRECISION"
FP_CONTRACT_OFF = "PT_CODEGEN_FP_CONTRACT_OFF"


def eval_methods(single: bool) -> tuple[int, ...]:
    """The FLT_EVAL_METHOD values under which every operation of the step rounds to its type:
    0, and for a double step also 1 (float evaluated as double; the step has no float)."""
    return (0,) if single else (0, 1)


def _eval_method_texts(single: bool) -> dict[str, str]:
    ok = eval_methods(single)
    return {"eval_methods_text": " or ".join(map(str, ok)),
            "refused_methods_text": "not " + " or ".join(map(str, ok)),
            "refused_methods_c": " && ".join(f"FLT_EVAL_METHOD != {m}" for m in ok),
            "allow_excess": ALLOW_EXCESS_PRECISION, "contract_off": FP_CONTRACT_OFF,
            "excess_fix": ("x86: build with -msse2 -mfpmath=sse; s390x: with -fexcess-precision=fast" if single
                           else "x86: build with -msse2 -mfpmath=sse")}


@dataclass(frozen=True)
class CConfig:
    """Options of the C backend."""

    precision: str = "double"  # or "single"

    @property
    def real(self) -> str:
        return c_type(self.precision)

    @property
    def single(self) -> bool:
        return self.precision == "single"


def templates_dir() -> Path:
    """The C templates (``templates/c``)."""
    return _templates("c")


def constant_lines(constants: list[dict], cfg: CConfig) -> list[str]:
    """The ``static const`` definitions: an array whole under one comment, a run of scalars
    that share a comment under it, a lone scalar with its comment on its line."""
    def lit(v: float) -> str:
        return float_literal(v, cfg.single)

    out: list[str] = [f"/* {constants_heading(constants)} */"]
    for b in constant_blocks(constants):
        if "array" in b:
            a = b["array"]
            head = f"static const {cfg.real} {a.name}{''.join(f'[{n}]' for n in a.shape)} = "
            rows = array_rows(a.values, lit, "{", "}")
            rows[0] = head + rows[0]
            rows[-1] += ";"
            out += [f"/* {a.comment} */"] + rows
            continue
        group, comment = b["group"], b["comment"]
        if len(group) == 1 or not comment:
            out += [f"static const {cfg.real} {c['name']} = {lit(c['value'])};" + (f" /* {comment} */" if comment else "")
                    for c in group]
        else:
            out += [f"/* {comment} */"] + [f"static const {cfg.real} {c['name']} = {lit(c['value'])};" for c in group]
    return out


def render(ctx: dict, init: Function, step: Function, cfg: CConfig, checks: tuple = (None, None, None),
           helpers: list[Function] | None = None) -> dict[str, str]:
    """File name -> text of the header and the source; ``ctx`` is the design's shared context."""
    upper = ctx["upper"]
    c = dict(ctx)
    c.update(
        real=cfg.real,
        required_flags=REQUIRED_FLAGS,
        **_eval_method_texts(cfg.single),
        rounding_note=ROUNDING_NOTE,
        ts_c=float_literal(ctx["Ts_value"], cfg.single),
        constant_lines=constant_lines(ctx["constants"], cfg),
        defaults=[{"name": n, "c": float_literal(v, cfg.single)} for n, v in ctx["defaults"]],
        init_lines=CPrinter(cfg.single, upper).lines(init.body),
        step_lines=CPrinter(cfg.single, upper).lines(step.body),
        **check_texts(checks, CPrinter(cfg.single, upper)),
        bits_type="uint32_t" if cfg.single else "uint64_t",
        helper_lines=[CPrinter(cfg.single, upper, exact=True).lines(h.body) for h in helpers or []],
    )
    env = jinja_env(templates_dir())
    name = ctx["name"]
    files = {f"{name}.h": env.get_template("step.h.j2").render(c), f"{name}.c": env.get_template("step.c.j2").render(c)}
    return {f: format_c(text, f) for f, text in files.items()}
