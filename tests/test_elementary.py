"""The generated elementary functions: + - * / and comparisons only, the stated accuracy against
mpmath, committed coefficients equal to a fresh fit, and the same bits from the numpy
evaluator, the compiled C (gcc, clang) and the printed Python."""
from __future__ import annotations

import ctypes
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import require_compiler
from pt_codegen.lowering.elementary import fit, functions
from pt_codegen.lowering.elementary.accuracy import measure
from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.backends.python.printer import PyPrinter
from pt_codegen.lowering.elementary.evaluate import evaluate
from pt_codegen.lowering.elementary.expand import ACCURACY, expansion
from pt_codegen.lowering.elementary.names import NAMES
from pt_codegen.lowering.elementary.ops import ARITH, COMPARE
from pt_codegen.lowering.nodes import LReturn, Var

CASES = [(n, p) for p in ("single", "double") for n in NAMES]


def _printed(name: str, single: bool) -> tuple[str, str]:
    """The expansion of name(x) as the project's C and Python printers print it in a step."""
    real = "float" if single else "double"
    body = expansion(name, Var("x", real), real)
    body = [*body, LReturn(Var(body[-1].target, real))]
    fn = f"ptc_{name}"
    c = f"static {real} {fn}(const {real} x)\n{{\n" + "\n".join(CPrinter(single, "X").lines(body)) + "\n}\n"
    py = f"def {fn}(x):\n    pass\n" + "\n".join(PyPrinter(single).lines(body)) + "\n"
    return c, py


def test_committed_coefficients_are_the_fit():
    """coefficients.py is what `python -m pt_codegen.lowering.elementary.fit` writes today."""
    assert (Path(fit.__file__).with_name("coefficients.py")).read_text() == fit.source()


@pytest.mark.parametrize("name,precision", CASES)
def test_only_arithmetic_and_comparisons(name, precision):
    ops, _ = functions.build(name, precision)
    assert {op.kind for op in ops} <= set(ARITH) | set(COMPARE) | {"neg", "abs", "select"}
    c, py = _printed(name, precision == "single")
    body = re.sub(r"/\*.*?\*/", "", c.split("{", 1)[1], flags=re.S)
    # no call in the C body but fabs (the sign bit cleared: exact, an instruction on any FPU)
    assert set(re.findall(r"\b([A-Za-z_]\w*)\s*\(", body)) <= {"return", "fabs", "fabsf"}
    code = "\n".join(line.split("#")[0] for line in py.splitlines()[2:])
    # rounding, C's x/0 and fabs only
    assert set(re.findall(r"\b([A-Za-z_]\w*)\s*\(", code)) <= {"_f", "_div", "fabs", "if", "else", "return"}


@pytest.mark.parametrize("name,precision", CASES)
def test_stated_accuracy(name, precision):
    """Max ulp error over the dense + random sweep (mpmath, or the double C library checked
    against mpmath for float32) is within ACCURACY, the bound the generated code states."""
    acc = measure(name, precision)
    assert acc.max_ulp <= ACCURACY[precision][name], acc
    assert acc.mpmath_max_diff_ulp < 1e-6


def test_accuracy_check_catches_a_planted_defect(monkeypatch):
    """Without the low part of ln2 (Cody-Waite) exp is off by far more than its bound."""
    real_split = functions._split
    monkeypatch.setattr(functions, "_split", lambda v, fmt, k, b: [real_split(v, fmt, k, b)[0], 0.0] if k == 2 else real_split(v, fmt, k, b))
    assert measure("exp", "single", dense=1 << 14, random=1 << 12).max_ulp > 10 * ACCURACY["single"]["exp"]


#: Sweep sizes of the excess-precision runs (the full sweeps' points are measured at format precision).
_EXCESS_POINTS = {"single": (1 << 16, 1 << 14), "double": (6000, 6000)}


@pytest.mark.parametrize("name,precision", CASES)
def test_stated_accuracy_under_excess_precision(name, precision):
    """Evaluated as a compiler may where FLT_EVAL_METHOD != 0 (float32 in float64, float64 in the
    x87's 64-bit significand), rounded only where C99 must round the printed code (the marked
    assignments and the return): still within the stated bound.  Same references and ulp
    measure as test_stated_accuracy, on fewer points."""
    dense, random = _EXCESS_POINTS[precision]
    acc = measure(name, precision, dense=dense, random=random, excess=True)
    assert acc.max_ulp <= ACCURACY[precision][name], acc


@pytest.mark.parametrize("precision", ["single", "double"])
def test_excess_precision_check_catches_an_unrounded_integer(monkeypatch, precision):
    """Planted defect: the magic-constant sum not marked as rounding (one expression, as the C
    printed it before): kept wide it does not round to an integer and tanh(1) comes out near
    0.6 (s390x -std=c99 float32, i686 -mfpmath=387 double), far beyond the bound."""
    from pt_codegen.lowering.elementary.ops import Seq

    monkeypatch.setattr(Seq, "round_integer", lambda self, a, magic, comment="": self.sub(self.add(a, magic), magic, comment))
    ops, res = functions.build("tanh", precision)
    assert not any(op.rounds for op in ops)
    y = float(evaluate(ops, res, {"x": np.array([1.0])}, precision, excess=True)[0])
    assert abs(y - 0.6) < 1e-3
    assert measure("tanh", precision, dense=2000, random=0, excess=True).max_ulp > 1e6


def _special(precision):
    fmt_max = 3.4028234663852886e38 if precision == "single" else 1.7976931348623157e308
    return [0.0, -0.0, 1e-30, -1e-30, 0.5, -0.5, 1.0, 3.0, -7.5, 88.0, 89.0, -104.0, 700.0, 710.0, -750.0,
            1e4, -1e4, fmt_max, -fmt_max, math.inf, -math.inf, math.nan]


def _inputs(precision):
    rng = np.random.default_rng(7)
    mags = 2.0 ** rng.uniform(-30, 10, 4000)
    x = np.concatenate([np.array(_special(precision)), np.where(rng.random(4000) < 0.5, -mags, mags)])
    return x.astype(np.float32 if precision == "single" else np.float64)


def _bits(a):
    """Bit patterns, every NaN as one pattern: IEEE 754 leaves a NaN's sign and payload to the
    platform (x86 gives -NaN for inf - inf, Arm the default +NaN), everything else is exact."""
    b = a.view(np.uint32 if a.dtype == np.float32 else np.uint64).copy()
    b[np.isnan(a)] = 1
    return b


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@pytest.mark.parametrize("precision", ["single", "double"])
def test_c_python_and_evaluator_agree_bit_for_bit(tmp_path, compiler, precision):
    """The printed C (strict flags, -O2) and the printed Python give the evaluator's bits, NaN,
    inf and signed zeros included."""
    cc = require_compiler(compiler)
    single = precision == "single"
    real = "float" if single else "double"
    x = _inputs(precision)
    src = ["#include <math.h>", "#include <stdbool.h>"]
    for n in NAMES:
        src.append(_printed(n, single)[0])
        src.append(f"void run_{n}(const {real} *x, {real} *y, int k) {{ int i; for (i = 0; i < k; ++i) y[i] = ptc_{n}(x[i]); }}")
    (tmp_path / "e.c").write_text("\n".join(src) + "\n")
    flags = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow"] + (["-Wdouble-promotion", "-Wfloat-conversion"] if single else [])
    res = subprocess.run([cc, *flags, "-Wno-missing-prototypes", "-O2", "-fPIC", "-shared", str(tmp_path / "e.c"), "-o", str(tmp_path / "e.so")],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    lib = ctypes.CDLL(str(tmp_path / "e.so"))
    def _div(a, b):
        try:
            return a / b
        except ZeroDivisionError:
            return math.nan if a != a or a == 0.0 else math.copysign(math.inf, a) * math.copysign(1.0, b)
    ns: dict = {"math": math, "_div": _div}
    if single:
        import struct
        f32 = struct.Struct("<f")

        def _f(v):
            try:
                return f32.unpack(f32.pack(v))[0]
            except OverflowError:
                return math.copysign(math.inf, v)
        ns["_f"] = _f
    for n in NAMES:
        ops, r = functions.build(n, precision)
        want = evaluate(ops, r, {"x": x}, precision)
        y = np.empty_like(x)
        getattr(lib, f"run_{n}")(x.ctypes.data_as(ctypes.c_void_p), y.ctypes.data_as(ctypes.c_void_p), ctypes.c_int(len(x)))
        assert np.array_equal(_bits(y), _bits(want)), n
        exec(_printed(n, single)[1], ns)
        py = np.array([ns[f"ptc_{n}"](float(v)) for v in x], dtype=x.dtype)
        assert np.array_equal(_bits(py), _bits(want)), n
