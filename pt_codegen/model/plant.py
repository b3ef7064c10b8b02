"""The nominal plant (2): x1' = x2, x2' = -a0*x1 - a1*x2 + b0*u + x3, x3' = d'.

Units (paper-notes section 1): x1 in um, x2 in um/s, u in V at the amplifier input,
a0 in 1/s^2, a1 in 1/s, b0 in um/(V s^2), d in um/s^2.
"""
from __future__ import annotations

import sympy as sp


def plant_rhs(x1: sp.Expr, x2: sp.Expr, u: sp.Expr, d: sp.Expr, a0, a1, b0) -> tuple[sp.Expr, sp.Expr]:
    """Right-hand side of (2) for (x1, x2) with lumped disturbance d = x3."""
    return x2, -a0 * x1 - a1 * x2 + b0 * u + d


def extended_matrices(a0, a1, b0) -> tuple[sp.Matrix, sp.Matrix]:
    """(A_e, B_e) of (2) over the extended state (x1, x2, x3 = d), with d' taken as zero."""
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u", real=True)
    f1, f2 = plant_rhs(x1, x2, u, x3, a0, a1, b0)
    rhs = sp.Matrix([f1, f2, 0])
    states = sp.Matrix([x1, x2, x3])
    return rhs.jacobian(states), rhs.jacobian(sp.Matrix([u]))
