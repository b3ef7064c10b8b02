"""The generated elementary functions as the step's source prints them (C and Python).

:func:`c_name` is the name the C printer calls (``ptc_expf`` ...); :func:`definitions` gives,
for the functions a step's text calls, the C ``static`` functions and the Python functions of
the reference, printed from the same op lists (:mod:`.functions`), with the accuracy measured
by :mod:`.accuracy` stated in :data:`ACCURACY` (the test suite re-measures it).
"""
from __future__ import annotations

import re
from functools import lru_cache

from .functions import build
from .names import GENERATED, NAMES, c_name
from .printing import c_function, py_function

#: Max error in ulps over the sweep of :mod:`.accuracy` (domain: exp where finite and nonzero,
#: cos/sin |x| <= (2^B - 1)*pi/2, tanh |x| <= 10 (single), 20 (double)); re-measured by
#: tests/test_elementary.py, which fails if a measurement exceeds the stated bound.
ACCURACY = {
    "single": {"exp": 1.02, "cos": 2.28, "sin": 2.34, "tanh": 1.38},
    "double": {"exp": 0.90, "cos": 2.09, "sin": 1.96, "tanh": 1.17},
}
__all__ = ["ACCURACY", "GENERATED", "c_name", "definitions", "used"]


def _doc(name: str, precision: str) -> str:
    return (f"{name}(x) in {'float32' if precision == 'single' else 'float64'} from + - * / and comparisons only "
            f"(pt_codegen.elementary): at most {ACCURACY[precision][name]} ulp from the exact value; "
            f"the same bits on every IEEE machine without FP contraction")


@lru_cache(maxsize=None)
def _printed(name: str, single: bool) -> tuple[str, str]:
    precision = "single" if single else "double"
    ops, res = build(name, precision, "x", "e")
    fn = c_name(name, single)
    return c_function(fn, ops, res, "x", single, _doc(name, precision)), py_function(fn, ops, res, "x", single, _doc(name, precision))


def used(c_text: str, single: bool) -> list[str]:
    """The generated functions ``c_text`` calls, in a fixed order."""
    return [n for n in NAMES if re.search(rf"\b{c_name(n, single)}\(", c_text)]


def definitions(c_text: str, single: bool) -> list[dict[str, str]]:
    """``{"name", "c", "py"}`` of every generated function ``c_text`` calls."""
    return [{"name": c_name(n, single), "c": _printed(n, single)[0], "py": _printed(n, single)[1]} for n in used(c_text, single)]
