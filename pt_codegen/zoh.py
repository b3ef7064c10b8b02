"""Exact zero-order-hold observer for the nominal extended model (paper-notes section 5).

The plant (2) over (x1, x2, d) with u held over a sample is discretized exactly:
Phi = expm(A_e*Ts), Bd = int_0^Ts expm(A_e*tau) d tau * B_e.  The observer

    xh[k+1] = Phi*xh[k] + Bd*u[k] + L(rho_k)*(y[k] - xh1[k])

has its gain placed by Ackermann's formula at z_i = exp(lambda_i*Ts), lambda_i = rho_k * r_i,
r_i the roots of s^3 + l1 s^2 + l2 s + l3: the continuous design's poles, mapped.  Ackermann's
gain is linear in the desired polynomial's coefficients c1..c3,

    L = Phi^3 w + c1*Phi^2 w + c2*Phi w + c3*w,   w = O^-1 e3,  O = [C; C Phi; C Phi^2],

so only c1..c3 (exponentials and a cosine of rho_k) are computed on line.  ``Gamma`` =
int_0^Ts expm(A_e*tau) d tau maps a correction input held over the sample to the state at its
end (the SPTESO's implicit finite-time phase, :mod:`.schemes.spteso_zoh`, uses it).  All matrices are
computed with mpmath at 40 digits and rounded once to double, so the printed constants do not
depend on the linear-algebra library's version.
"""
from __future__ import annotations

from dataclasses import dataclass

import mpmath
import sympy as sp

_DPS = 40


@dataclass(frozen=True)
class ZohObserverData:
    phi: list[list[float]]  # 3x3
    bd: list[float]  # 3
    ack: list[list[float]]  # 4 vectors of 3: Phi^3 w, Phi^2 w, Phi w, w
    gam: list[list[float]]  # 3x3: Gamma = int_0^Ts expm(A_e*tau) d tau (a correction input held over Ts)
    real_roots: list[float]  # r_i * Ts for real roots
    complex_roots: list[tuple[float, float]]  # (alpha*Ts, beta*Ts) for each pair alpha +- i beta


def zoh_data(a0: float, a1: float, b0: float, ts: float, poly: list[float], require_hurwitz: bool = True) -> ZohObserverData:
    """Matrices and root data of the exact ZOH observer (see module docstring).  A polynomial that
    is not Hurwitz raises ValueError unless ``require_hurwitz`` is False (only the model's Phi,
    Bd are wanted, e.g. by the implicit law with another observer discretization)."""
    with mpmath.workdps(_DPS):
        A = mpmath.matrix([[0, 1, 0, 0], [-a0, -a1, 1, b0], [0, 0, 0, 0], [0, 0, 0, 0]])
        M = mpmath.expm(A * ts)
        phi = mpmath.matrix([[M[i, j] for j in range(3)] for i in range(3)])
        bd = [M[i, 3] for i in range(3)]
        G = mpmath.matrix(6, 6)  # expm([[A_e, I], [0, 0]]*Ts) holds int_0^Ts expm(A_e*tau) d tau top right
        for i in range(3):
            for j in range(3):
                G[i, j] = A[i, j]
            G[i, i + 3] = 1
        gam = mpmath.expm(G * ts)
        C = mpmath.matrix([[1, 0, 0]])
        O = mpmath.matrix(3, 3)
        row = C
        for k in range(3):
            for j in range(3):
                O[k, j] = row[0, j]
            row = row * phi
        w = mpmath.lu_solve(O, mpmath.matrix([0, 0, 1]))
        vecs = []
        v = w
        for _ in range(4):
            vecs.append(v)
            v = phi * v
        # O*w = e3 makes the first entries of w, Phi*w, Phi^2*w exactly 0, 0, 1; clear the
        # 1e-40 residue of the 40-digit solve so it is not printed as a constant.
        for k, v in enumerate(vecs[:3]):
            v[0] = mpmath.mpf(1 if k == 2 else 0)
        ack = [[float(vecs[3 - k][i]) for i in range(3)] for k in range(4)]
        roots = mpmath.polyroots([mpmath.mpf(c) for c in poly], maxsteps=200, extraprec=200)
        real, cplx = [], []
        for r in roots:
            if abs(mpmath.im(r)) <= mpmath.mpf(10) ** (-_DPS + 10) * max(1, abs(r)):
                real.append(float(mpmath.re(r) * ts))
            elif mpmath.im(r) > 0:
                cplx.append((float(mpmath.re(r) * ts), float(mpmath.im(r) * ts)))
        if require_hurwitz and (any(x >= 0 for x in real) or any(a >= 0 for a, _ in cplx)):
            raise ValueError("observer polynomial s^3 + l1 s^2 + l2 s + l3 is not Hurwitz")
        return ZohObserverData(
            phi=[[float(phi[i, j]) for j in range(3)] for i in range(3)],
            bd=[float(x) for x in bd],
            ack=ack,
            gam=[[float(gam[i, j + 3]) for j in range(3)] for i in range(3)],
            real_roots=sorted(real),
            complex_roots=sorted(cplx),
        )


def desired_coefficients(real_poles: list[sp.Expr], complex_pairs: list[tuple[sp.Expr, sp.Expr]]) -> list[sp.Expr]:
    """Coefficients c1, c2, c3 of prod(z - p_i) * prod(z^2 - 2 m cos(theta) z + m^2).

    ``real_poles`` are the real poles p_i = exp(r_i*Ts*rho); ``complex_pairs`` hold, for each
    pair m*exp(+-i theta), the modulus m = exp(alpha*Ts*rho) and cos(theta), theta = beta*Ts*rho.
    Given as named symbols, m^2 is a product, not a second exponential."""
    z = sp.Symbol("z")
    poly = sp.Integer(1)
    for p in real_poles:
        poly *= z - p
    for m, cos_theta in complex_pairs:
        poly *= z**2 - 2 * m * cos_theta * z + m**2
    coeffs = sp.Poly(sp.expand(poly), z).all_coeffs()
    assert len(coeffs) == 4
    return coeffs[1:]
