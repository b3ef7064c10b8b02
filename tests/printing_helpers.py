"""Print one SymPy expression through the lowering and both printers (for printer tests), and
check that a generated design's constants and arrays round-trip in its C and its Python."""
from __future__ import annotations

import re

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


_C_CONST = re.compile(r"^static const (?:float|double) (\w+)((?:\[\d+\])*) = (.*?);", re.M | re.S)


def _c_constants(src: str) -> dict:
    """Name -> literal text (a scalar) or nested lists of literal texts (an array) of the C."""
    out = {}
    for name, dims, init in _C_CONST.findall(src):
        if not dims:
            out[name] = init.strip()
            continue
        stack: list[list] = [[]]
        for tok in re.findall(r"[{}]|[^{},\s]+", init):
            if tok == "{":
                stack.append([])
            elif tok == "}":
                inner = stack.pop()
                stack[-1].append(inner)
            else:
                stack[-1].append(tok)
        (out[name],) = stack[0]
        shape, v = [int(n) for n in re.findall(r"\d+", dims)], out[name]
        for n in shape:  # the declared shape is the initializer's
            assert isinstance(v, list) and len(v) == n, (name, dims)
            v = v[0]
    return out


def _entry(name: str) -> tuple[str, tuple]:
    """The array entry a manifest name denotes, by the rule the C heading states (Phi_12 is
    Phi[0][1], Ack1_2 is Ack[1][1]): digits before the underscore index from 0, after it
    from 1; a name without the pattern is a scalar."""
    m = re.fullmatch(r"([A-Za-z]+)(\d*)_(\d+)", name)
    if m is None:
        return name, ()
    return m.group(1), tuple(int(d) for d in m.group(2)) + tuple(int(d) - 1 for d in m.group(3))


def check_literals_round_trip(gen_dir) -> None:
    """Every constant in the manifest is printed in the C and the Python so that it parses back
    to the same number, an array entry (Phi_12 = Phi[0][1]) as a scalar.  Double: the double
    itself (repr round trip).  Single: the float32 rounding of the double value (one rounding);
    the C literal is checked in exact rational arithmetic (a compiler rounds an f-suffixed
    decimal directly to float), the Python value is that float32's exact value.  Every entry of
    a printed array (the folded 0s and 1s too) agrees between the C and the Python."""
    from pt_codegen.backends.c.literals import rounds_to_float32, to_float32
    from pt_codegen.toolchain.build import load_manifest, load_reference

    m = load_manifest(gen_dir)
    src = (gen_dir / m["files"]["source"]).read_text()
    ref = load_reference(gen_dir)
    c_consts = _c_constants(src)
    single = m["precision"] == "float"

    def same(c_lit: str, py: float, value: float) -> bool:
        if single:
            return c_lit.endswith("f") and rounds_to_float32(c_lit[:-1], to_float32(value)) and py == to_float32(value)
        return float(c_lit) == value == py

    for name, value in m["constants"].items():
        base, index = _entry(name)
        c_lit, py = c_consts[base], getattr(ref, base)
        for i in index:
            c_lit, py = c_lit[i], py[i]
        assert same(c_lit, py, value), (name, c_lit, py, value)
    arrays = {n: v for n, v in c_consts.items() if isinstance(v, list)}
    assert arrays or m["discretization"] != "zoh"

    def walk(c_v, py_v, where):
        if isinstance(c_v, list):
            assert isinstance(py_v, tuple) and len(py_v) == len(c_v), where
            for i, (a, b) in enumerate(zip(c_v, py_v)):
                walk(a, b, where + [i])
        else:
            assert same(c_v, py_v, py_v), (where, c_v, py_v)

    for name, c_v in arrays.items():
        walk(c_v, getattr(ref, name), [name])
