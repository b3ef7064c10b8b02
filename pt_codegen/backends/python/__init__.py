"""The Python backend: ``<name>_ref.py``, the reference, from the lowered op list."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pt_codegen.lowering.nodes import Function
from pt_codegen.backends import jinja_env
from pt_codegen.backends.python.printer import PyPrinter, python_literal

PY_TYPES = {"double": "float", "float": "float", "int32_t": "int", "uint32_t": "int", "uint64_t": "int"}


@dataclass(frozen=True)
class PyConfig:
    """Options of the Python backend."""

    precision: str = "double"

    @property
    def single(self) -> bool:
        return self.precision == "single"


def templates_dir() -> Path:
    """The Python templates (installed with the package)."""
    return Path(__file__).resolve().parent / "templates"


def render(ctx: dict, init: Function, step: Function, cfg: PyConfig, check: Function | None = None) -> dict[str, str]:
    """File name -> text of the Python reference."""
    c = dict(ctx)
    c.update(
        py_types=PY_TYPES,
        constants=[{"name": k["name"], "py": python_literal(k["value"], cfg.single), "comment": k["comment"]} for k in ctx["constants"]],
        defaults=[{"name": n, "py": python_literal(v, cfg.single)} for n, v in ctx["defaults"]],
        init_lines=PyPrinter(cfg.single).lines(init.body),
        step_lines=PyPrinter(cfg.single).lines(step.body),
        check_lines=PyPrinter(cfg.single).lines(check.body) if check else None,
    )
    return {f"{ctx['name']}_ref.py": jinja_env(templates_dir()).get_template("ref.py.j2").render(c)}
