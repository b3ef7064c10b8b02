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


def zoh_data(a0: float, a1: float, b0: float, ts: float, poly: list[float],
             require_hurwitz: bool = True) -> ZohObserverData:
    """Matrices and root data of the exact ZOH observer (see module docstring).

    Computed in time units of one sample: with D = diag(1, Ts, Ts^2) on (x1, x2, d) the scaled
    model D*A_e*Ts*D^-1 = [[0, 1, 0], [-a0 Ts^2, -a1 Ts, 1], [0, 0, 0]] has entries of order one
    for any Ts that resolves the plant (:mod:`.feasible`), so the observability matrix stays well
    conditioned however small Ts is; Phi = D^-1 Phi~ D, O = O~ D, w = D^-1 w~ and the Ackermann
    vectors are D^-1 Phi~^k w~.  Raises ArithmeticError or ValueError when the computation fails
    (a non-Hurwitz polynomial, unless ``require_hurwitz`` is False because only Phi and Bd are
    used, as by the implicit law with another observer; roots that do not converge).
    """
    with mpmath.workdps(_DPS):
        T = mpmath.mpf(ts)
        a0s, a1s, b0s = mpmath.mpf(a0) * T**2, mpmath.mpf(a1) * T, mpmath.mpf(b0) * T**2
        A = mpmath.matrix([[0, 1, 0, 0], [-a0s, -a1s, 1, b0s], [0, 0, 0, 0], [0, 0, 0, 0]])
        M = mpmath.expm(A)
        D = [mpmath.mpf(1), T, T**2]
        phi_s = mpmath.matrix([[M[i, j] for j in range(3)] for i in range(3)])
        phi = [[M[i, j] * D[j] / D[i] for j in range(3)] for i in range(3)]
        bd = [M[i, 3] / D[i] for i in range(3)]
        # Gamma = int_0^Ts expm(A_e*tau) d tau = Ts * D^-1 Gamma~ D, Gamma~ = int_0^1 expm(A~*s) ds:
        # the top right of expm([[A~, I], [0, 0]])
        G = mpmath.matrix(6, 6)
        for i in range(3):
            for j in range(3):
                G[i, j] = A[i, j]
            G[i, i + 3] = 1
        gam_s = mpmath.expm(G)
        gam = [[T * gam_s[i, j + 3] * D[j] / D[i] for j in range(3)] for i in range(3)]
        C = mpmath.matrix([[1, 0, 0]])
        O = mpmath.matrix(3, 3)
        row = C
        for k in range(3):
            for j in range(3):
                O[k, j] = row[0, j]
            row = row * phi_s
        w = mpmath.lu_solve(O, mpmath.matrix([0, 0, 1]))
        vecs = []
        v = w
        for _ in range(4):
            vecs.append(v)
            v = phi_s * v
        # O*w = e3 makes the first entries of w, Phi*w, Phi^2*w exactly 0, 0, 1; clear the
        # 1e-40 residue of the 40-digit solve so it is not printed as a constant.
        for k, v in enumerate(vecs[:3]):
            v[0] = mpmath.mpf(1 if k == 2 else 0)
        ack = [[float(vecs[3 - k][i] / D[i]) for i in range(3)] for k in range(4)]
        real, cplx = _scaled_roots(poly, T)
        if require_hurwitz and (any(x >= 0 for x in real) or any(a >= 0 for a, _ in cplx)):
            raise ValueError("observer polynomial s^3 + l1 s^2 + l2 s + l3 is not Hurwitz")
        return ZohObserverData(
            phi=[[float(phi[i][j]) for j in range(3)] for i in range(3)],
            bd=[float(x) for x in bd],
            ack=ack,
            gam=[[float(gam[i][j]) for j in range(3)] for i in range(3)],
            real_roots=sorted(real),
            complex_roots=sorted(cplx),
        )


def _scaled_roots(poly: list[float], T) -> tuple[list[float], list[tuple[float, float]]]:
    """Roots of ``poly`` times Ts: the real ones, and (alpha*Ts, beta*Ts) of each complex pair."""
    roots = None
    for steps, extra in ((200, 200), (2000, 1000)):
        try:
            roots = mpmath.polyroots([mpmath.mpf(c) for c in poly], maxsteps=steps, extraprec=extra)
            break
        except mpmath.libmp.NoConvergence:
            continue
    if roots is None:
        raise ArithmeticError("the roots of the observer polynomial do not converge")
    real, cplx = [], []
    for r in roots:
        if abs(mpmath.im(r)) <= mpmath.mpf(10) ** (-_DPS + 10) * max(1, abs(r)):
            real.append(float(mpmath.re(r) * T))
        elif mpmath.im(r) > 0:
            cplx.append((float(mpmath.re(r) * T), float(mpmath.im(r) * T)))
    return real, cplx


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
