"""The zoh observer's steady error under a ramp disturbance, as a correction of its estimate.

The observer steps xh+ = Phi*xh + Bd*u + L*(y - xh1) (:mod:`pt_codegen.model.zoh`); the plant
steps x+ = Phi*x + Bd*u + w*d', where w*d' is what a disturbance changing at the rate d' over
the sample adds beyond the held d of the model: w = (int_0^Ts expm(A_e*tau) d tau) e3, the
held-input map's third column.  The error e = x - xh then obeys e+ = (Phi - L*C)*e + w*d'
(C = [1, 0, 0]) and, for a steady d', settles at e = (I - Phi + L*C)^-1 w d': a fixed direction.
Its first entry is the innovation y - xh1 the step sees, so the estimate corrected along it,

    xc = xh + m*(y - xh1),   m = e/e1,

carries no steady ramp error (``design.estimate = "ramp"``).  m is derived here symbolically
in the step's own symbols (the gains L, Phi, w), solved by SymPy, never typed.
"""
from __future__ import annotations

import sympy as sp


def ramp_direction(phi: list, gains: list, w: list) -> list[sp.Expr]:
    """m = e/e1 with (I - Phi + L*C) e = w, as expressions of the entries given (m1 = 1)."""
    M = sp.eye(3) - sp.Matrix(phi) + sp.Matrix([[gains[i], 0, 0] for i in range(3)])
    e = M.adjugate() * sp.Matrix(w)  # det(M) * e: the determinant cancels in the ratios
    e = [sp.expand(x) for x in e]
    return [sp.Integer(1)] + [e[i] / e[0] for i in (1, 2)]
