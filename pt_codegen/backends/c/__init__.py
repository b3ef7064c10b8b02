"""The C99 backend: ``<name>.h`` and ``<name>.c`` from the lowered op list."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pt_codegen.lowering.nodes import Function
from pt_codegen.backends import jinja_env
from pt_codegen.backends.c.literals import float_literal
from pt_codegen.backends.c.printer import CPrinter

#: Flags the generated C requires (stated in the header): IEEE semantics, no contraction.
REQUIRED_FLAGS = "-std=c99 -ffp-contract=off, and never -ffast-math or -ffinite-math-only"


@dataclass(frozen=True)
class CConfig:
    """Options of the C backend."""

    precision: str = "double"  # or "single"

    @property
    def real(self) -> str:
        return "float" if self.precision == "single" else "double"

    @property
    def single(self) -> bool:
        return self.precision == "single"


def templates_dir() -> Path:
    """The C templates (installed with the package)."""
    return Path(__file__).resolve().parent / "templates"


def render(ctx: dict, init: Function, step: Function, cfg: CConfig, check: Function | None = None) -> dict[str, str]:
    """File name -> text of the header and the source; ``ctx`` is the design's shared context."""
    upper = ctx["upper"]
    c = dict(ctx)
    c.update(
        real=cfg.real,
        required_flags=REQUIRED_FLAGS,
        ts_c=float_literal(ctx["Ts_value"], cfg.single),
        constants=[{"name": k["name"], "c": float_literal(k["value"], cfg.single), "comment": k["comment"]} for k in ctx["constants"]],
        defaults=[{"name": n, "c": float_literal(v, cfg.single)} for n, v in ctx["defaults"]],
        init_lines=CPrinter(cfg.single, upper).lines(init.body),
        step_lines=CPrinter(cfg.single, upper).lines(step.body),
        check_lines=CPrinter(cfg.single, upper).lines(check.body) if check else None,
    )
    env = jinja_env(templates_dir())
    name = ctx["name"]
    return {f"{name}.h": env.get_template("step.h.j2").render(c), f"{name}.c": env.get_template("step.c.j2").render(c)}
