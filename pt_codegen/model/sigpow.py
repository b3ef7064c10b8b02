"""The signed power [x]^alpha := |x|^alpha * sign(x) of the finite-time observers (38), (42).

At x = 0 it is 0 for every alpha >= 0 (|0|^alpha is 1 for alpha = 0 and 0 otherwise, and
sign(0) = 0); with alpha = 0 it is sign(x).  Printed as ``pow(fabs(x), alpha)`` times a
three-way sign in C and ``math.pow(math.fabs(x), alpha)`` in Python: both call the C
library's ``pow``, so the two agree bit for bit.  Derivatives are not needed anywhere.
"""
from __future__ import annotations

import sympy as sp


def sig(x: sp.Expr, alpha: sp.Expr) -> sp.Expr:
    """[x]^alpha = |x|^alpha * sign(x)."""
    return sp.Abs(x) ** alpha * sp.sign(x)
