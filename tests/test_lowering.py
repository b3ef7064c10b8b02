"""The lowering and the two printers: single operations, exact literals, the call hook, and
defects in either printer caught by the bitwise comparison of C with Python."""
from __future__ import annotations

import re
import subprocess

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.backends.c import printer as c_printer
from pt_codegen.backends.python import printer as py_printer
from pt_codegen.toolchain.build import load_manifest, strict_flags
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.codegen.emit import render
from pt_codegen.codegen.outdir import write_generated
from pt_codegen.codegen.emit import generate
from pt_codegen.lowering import lower_program
from pt_codegen.lowering.nodes import OPS, Const, LIf, Lit, Load, Op, Status, Var
from pt_codegen.verify.backtoback import verify

ATOMS = (Var, Lit, Load, Const, Status)


def _ops(body):
    for st in body:
        if isinstance(st, Op):
            yield st
        elif isinstance(st, LIf):
            yield from _ops(st.then)
            yield from _ops(st.orelse)


@pytest.mark.parametrize("method", ["zoh", "rk4", "euler"])
@pytest.mark.parametrize("precision", ["double", "single"])
def test_every_op_is_one_operation_over_atoms(method, precision):
    """After the final lowering every statement is one operator over atoms (no nested
    expression), and every real literal is held as the exact bits of its type's value."""
    d = load_design("pteso_ptsmc", "sim-b").with_values(design__discretization=method, design__precision=precision)
    init, step = lower_program(build_step(d))
    ops = list(_ops(step.body))
    assert len(ops) > 50
    real = "float" if precision == "single" else "double"
    for op in ops:
        assert op.op in OPS and all(isinstance(a, ATOMS) for a in op.args), op
        for a in op.args:
            if isinstance(a, Lit) and a.ctype in ("double", "float"):
                assert a.ctype == real and float.fromhex(a.bits).hex() == a.bits
    assert any(op.op == "cast" for op in ops)  # (real) tick: the only integer operand


def test_fast_math_build_is_refused(tmp_path):
    """The generated C does not compile with -ffast-math (which removes every isfinite check):
    an #error stops the build, naming the reason."""
    cc = require_compiler("gcc")
    d = GENERATED / "pteso_ptsmc_sim_a"
    m = load_manifest(d)
    src = d / m["files"]["source"]
    ok = subprocess.run([cc, *strict_flags(m), "-O2", "-c", str(src), "-o", str(tmp_path / "a.o")], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    res = subprocess.run([cc, *strict_flags(m), "-O2", "-ffast-math", "-c", str(src), "-o", str(tmp_path / "b.o")],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "-ffast-math" in res.stderr and "#error" in res.stderr


def _generate_with(tmp_path, monkeypatch, module, table, key, value):
    monkeypatch.setitem(getattr(module, table), key, value)
    return generate(load_design("pteso_ptsmc", "sim-a"), tmp_path)


@pytest.mark.parametrize("module,label", [(c_printer, "C"), (py_printer, "Python")])
def test_a_defect_in_either_printer_is_caught(tmp_path, monkeypatch, module, label):
    """The C and the Python reference are printed independently: a subtraction printed as an
    addition by one printer alone makes the bitwise C-vs-Python comparison fail."""
    require_compiler("gcc")
    out = _generate_with(tmp_path, monkeypatch, module, "_SYM", "sub", "+")
    results = verify(out, steps=300, with_casadi=False)
    assert not all(r.ok for r in results), label


def _tanh_naive(name, args, ctype):
    """tanh(x) = (e - 1)/(e + 1), e = exp(2x): inf/inf = NaN once exp overflows."""
    if name != "tanh":
        return None
    (x,) = args
    two, one = Lit.of(2, ctype), Lit.of(1, ctype)
    return [Op("a", ctype, "mul", (two, x)), Op("e", ctype, "call", (Var("a", ctype),), "exp"),
            Op("n", ctype, "sub", (Var("e", ctype), one)), Op("m", ctype, "add", (Var("e", ctype), one)),
            Op("r", ctype, "div", (Var("n", ctype), Var("m", ctype)))]


def _tanh_odd(name, args, ctype):
    """tanh(x) = sign(x) (1 - e)/(1 + e), e = exp(-2|x|): no overflow."""
    if name != "tanh":
        return None
    (x,) = args
    m2, one, zero = Lit.of(-2, ctype), Lit.of(1, ctype), Lit.of(0, ctype)
    v = lambda n: Var(n, ctype)  # noqa: E731
    return [Op("ax", ctype, "call", (x,), "fabs"), Op("a", ctype, "mul", (m2, v("ax"))),
            Op("e", ctype, "call", (v("a"),), "exp"), Op("n", ctype, "sub", (one, v("e"))),
            Op("m", ctype, "add", (one, v("e"))), Op("r", ctype, "div", (v("n"), v("m"))),
            Op("nr", ctype, "neg", (v("r"),)), Op("pos", "bool", "ge", (x, zero)),
            Op("out", ctype, "select", (Var("pos", "bool"), v("r"), v("nr")))]


@pytest.mark.parametrize("expand,meaning_ok", [(_tanh_odd, True), (_tanh_naive, False)], ids=["odd", "naive"])
def test_expand_call_replaces_a_call_by_operations(tmp_path, expand, meaning_ok):
    """The lowering's hook replaces tanh by operations.  Both printers print the sequence (no
    tanh left in the C) and C and Python agree bit for bit either way; CasADi, evaluating the
    real tanh before lowering, accepts the overflow-free form and catches the naive one (it
    gives NaN, so status 2, once exp(2x) overflows)."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    files = render(build_step(d), d, expand_call=expand)
    target = write_generated(files, tmp_path / d.name)
    src = re.sub(r"/\*.*?\*/", "", (target / f"{d.name}.c").read_text(), flags=re.S)
    assert "tanh(" not in src and "exp(" in src
    results = verify(target, steps=2000)
    assert all(r.ok for r in results if "C (gcc)" in r.label)
    casadi_ok = all(r.ok for r in results if "CasADi" in r.label)
    assert casadi_ok == meaning_ok, "\n".join(r.table() for r in results)
