"""The Python backend: ``<name>_ref.py``, the reference, from the lowered op list."""
from __future__ import annotations

import sys
import types
from dataclasses import dataclass
from pathlib import Path

from pt_codegen.lowering.nodes import Function
from pt_codegen.core.templates import jinja_env
from pt_codegen.core.templates import templates_dir as _templates
from pt_codegen.backends.printing import array_rows, check_texts, constant_blocks, constants_heading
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
    """The Python templates (``templates/python``)."""
    return _templates("python")


def import_reference(source: str | bytes, filename: str, name: str) -> types.ModuleType:
    """The printed Python reference ``source`` run as a module called ``name``; ``filename``
    names it in tracebacks.  Nothing is read or written: the caller brings the text (from a
    generated folder or rendered in process) and the module is not left in ``sys.modules``."""
    mod = types.ModuleType(name)
    sys.modules[name] = mod  # its dataclasses look their module up while being defined
    try:
        exec(compile(source, filename, "exec"), mod.__dict__)  # noqa: S102
    finally:
        del sys.modules[name]
    return mod


def constant_lines(constants: list[dict], cfg: PyConfig) -> list[str]:
    """The constants as module globals, grouped as the C prints them (an array is a tuple of
    rows, read by the same index as in C)."""
    def lit(v: float) -> str:
        return python_literal(v, cfg.single)

    out: list[str] = [f"# {constants_heading(constants)}"]
    for b in constant_blocks(constants):
        if "array" in b:
            a = b["array"]
            rows = array_rows(a.values, lit, "(", ")")
            if len(rows) == 1 and len(a.values) == 1:
                rows = [rows[0][:-1] + ",)"]
            rows[0] = f"{a.name} = {rows[0]}"
            out += [f"# {a.comment}"] + rows
            continue
        group, comment = b["group"], b["comment"]
        if len(group) == 1 or not comment:
            out += [f"{c['name']} = {lit(c['value'])}" + (f"  # {comment}" if comment else "") for c in group]
        else:
            out += [f"# {comment}"] + [f"{c['name']} = {lit(c['value'])}" for c in group]
    return out


def render(ctx: dict, init: Function, step: Function, cfg: PyConfig, checks: tuple = (None, None, None),
           helpers: list[Function] | None = None) -> dict[str, str]:
    """File name -> text of the Python reference."""
    c = dict(ctx)
    c.update(
        py_types=PY_TYPES,
        constant_lines=constant_lines(ctx["constants"], cfg),
        defaults=[{"name": n, "py": python_literal(v, cfg.single)} for n, v in ctx["defaults"]],
        init_lines=PyPrinter(cfg.single).lines(init.body),
        step_lines=PyPrinter(cfg.single).lines(step.body),
        **check_texts(checks, PyPrinter(cfg.single)),
        helper_lines=[PyPrinter(cfg.single).lines(h.body) for h in helpers or []],
    )
    return {f"{ctx['name']}_ref.py": jinja_env(templates_dir()).get_template("ref.py.j2").render(c)}
