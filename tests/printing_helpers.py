"""Print one SymPy expression through the lowering and both printers (for printer tests)."""
from __future__ import annotations

from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.backends.python.printer import PyPrinter
from pt_codegen.lowering.nodes import Let, Var
from pt_codegen.lowering.ops import Lowerer


def print_both(expr, names, env=None, single: bool = False) -> tuple[str, str]:
    """(C text, Python text) of ``r = expr``; ``names`` are real locals, ``env`` more atoms."""
    real = "float" if single else "double"
    full = {n: Var(n, real) for n in names} | dict(env or {})
    ops = Lowerer(full, real).lower([Let("r", expr, "bool" if getattr(expr, "is_Relational", False) or expr.is_Boolean else real)])
    c = CPrinter(single, "X").lines(ops, 0)[-1]
    py = PyPrinter(single).lines(ops, 0)[-1]
    return c.split(" = ", 1)[1].rstrip(";"), py.split(" = ", 1)[1]
