"""The Python reference's C-semantics helpers (ref.py.j2: _div, _cos, _sin, _log,
_sqrt, _exp, _expm1) against C itself on IEEE special values: zeros of both signs, the smallest
subnormal, the largest double, infinities and NaN.

verify compares the reference with the C only on the values the committed designs' steps reach,
and no design reaches x/0 or cos(inf) (docs/mutants.md, survivors' reasons); these
helpers are part of every generated reference all the same, and a future design that does reach
them must get C's answer.  C is the C library (ctypes) for the libm functions and numpy's IEEE
float64 division for ``/``.  The reference is generated from the current templates (so the
mutation suite's template mutants are seen here).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
import struct

import numpy as np
import pytest

from pt_codegen.toolchain.build import load_reference
from pt_codegen.toolchain.steppers import generated_dir_for
from pt_codegen.design.design import load_design

SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.5, -3.0, 5e-324, -5e-324, 1.7976931348623157e308, -1.7976931348623157e308,
           math.inf, -math.inf, math.nan]
UNARY = ["cos", "sin", "log", "sqrt", "exp", "expm1"]


def _same(a: float, b: float) -> bool:
    """Bitwise equal, any NaN matching any NaN (IEEE leaves a NaN's sign to the hardware)."""
    if a != a or b != b:
        return a != a and b != b
    return struct.pack("<d", a) == struct.pack("<d", b)


@pytest.fixture(scope="module")
def ref():
    return load_reference(generated_dir_for(load_design("pteso_ptsmc", "sim-a")))


@pytest.fixture(scope="module")
def libm():
    name = ctypes.util.find_library("m")
    if name is None:
        pytest.skip("the C library's libm cannot be loaded through ctypes")
    lib = ctypes.CDLL(name)
    for fn in UNARY:
        f = getattr(lib, fn)
        f.restype = ctypes.c_double
        f.argtypes = [ctypes.c_double]
    return lib


def test_division_is_c_division(ref):
    """_div(a, b) has the bits of C's a/b for every pair of special values (x/0 = +-inf with the
    signs' product, 0/0 and NaN/0 = NaN)."""
    bad = []
    with np.errstate(all="ignore"):
        for a in SPECIAL:
            for b in SPECIAL:
                want = float(np.float64(a) / np.float64(b))
                got = ref._div(a, b)
                if not _same(got, want):
                    bad.append(f"{a!r}/{b!r}: reference {got!r}, C {want!r}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("fn", UNARY)
def test_elementary_helpers_are_c(ref, libm, fn):
    """_cos, _sin, _log, _sqrt, _exp, _expm1 give C's result for every special value (NaN for
    cos(inf), -inf for log(0), inf when exp overflows: no Python exception)."""
    bad = []
    for x in SPECIAL:
        want, got = getattr(libm, fn)(x), getattr(ref, "_" + fn)(x)
        if not _same(got, want):
            bad.append(f"{fn}({x!r}): reference {got!r}, C {want!r}")
    assert not bad, "\n".join(bad)
