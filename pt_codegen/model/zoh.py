"""Exact zero-order-hold observer for the nominal extended model (paper-notes section 5).

The plant (2) over (x1, x2, d) with u held over a sample is discretized exactly:
Phi = expm(A_e*Ts), Bd = int_0^Ts expm(A_e*tau) d tau * B_e.  The observer

    xh[k+1] = Phi*xh[k] + Bd*u[k] + L(rho_k)*(y[k] - xh1[k])

has its gain placed by Ackermann's formula at z_i = exp(lambda_i*Ts), lambda_i = rho_k * r_i,
r_i the roots of s^3 + l1 s^2 + l2 s + l3: the continuous design's poles, mapped.  Ackermann's
gain is linear in the desired polynomial's coefficients c1..c3,

    L = Phi^3 w + c1*Phi^2 w + c2*Phi w + c3*w,   w = O^-1 e3,  O = [C; C Phi; C Phi^2].

The step does not use that form: at small rho*Ts the poles z_i crowd at 1, c1..c3 approach the
binomial coefficients and the sum cancels (L3 = w3*(1 + c1 + c2 + c3) = w3*prod(1 - z_i)).  It
uses the same polynomial in q = z - 1 and N = Phi - I = expm(A_e Ts) - I (computed as such,
never as a difference of doubles):

    L = N^3 w + d1*N^2 w + d2*N w + d3*w,   prod(q - (z_i - 1)) = q^3 + d1 q^2 + d2 q + d3,

(the same w: [C; C N; C N^2] = T*O with T unit lower triangular), with z_i - 1 = expm1(r_i rho Ts)
and, for a pair m*exp(+-i theta), m = 1 + expm1(alpha rho Ts) and the factor
q^2 + (4 m s^2 - 2 (m - 1)) q + ((m - 1)^2 + 4 m s^2), s = sin(theta/2): for stable poles
(r_i, alpha < 0, theta < pi) every coefficient is a sum of positive terms, so no gain is formed by
cancellation; N's third row is 0, so L3 = d3*w3 exactly.  ``Gamma`` =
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
    nack: list[list[float]]  # 4 vectors of 3: N^3 w, N^2 w, N w, w with N = Phi - I (the step's basis)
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
        gam = _held_input_map(A, T, D)
        w = _ackermann_w(phi_s)
        ack = _ackermann_vectors(phi_s, w, D)
        nack = _shifted_vectors(phi_s, w, D)
        real, cplx = _scaled_roots(poly, T)
        if require_hurwitz and (any(x >= 0 for x in real) or any(a >= 0 for a, _ in cplx)):
            raise ValueError("observer polynomial s^3 + l1 s^2 + l2 s + l3 is not Hurwitz")
        return ZohObserverData(
            phi=[[float(phi[i][j]) for j in range(3)] for i in range(3)],
            bd=[float(x) for x in bd],
            ack=ack,
            nack=nack,
            gam=[[float(gam[i][j]) for j in range(3)] for i in range(3)],
            real_roots=sorted(real),
            complex_roots=sorted(cplx),
        )


def _held_input_map(A, T, D) -> list[list]:
    """Gamma = int_0^Ts expm(A_e*tau) d tau = Ts * D^-1 Gamma~ D, Gamma~ = int_0^1 expm(A~*s) ds:
    the top right of expm([[A~, I], [0, 0]]) (``A``: the scaled model of :func:`zoh_data`)."""
    G = mpmath.matrix(6, 6)
    for i in range(3):
        for j in range(3):
            G[i, j] = A[i, j]
        G[i, i + 3] = 1
    gam_s = mpmath.expm(G)
    return [[T * gam_s[i, j + 3] * D[j] / D[i] for j in range(3)] for i in range(3)]


def _ackermann_w(phi_s):
    """w = O^-1 e3, O = [C; C Phi; C Phi^2], C = [1, 0, 0] (in the scaled units of :func:`zoh_data`)."""
    C = mpmath.matrix([[1, 0, 0]])
    O = mpmath.matrix(3, 3)
    row = C
    for k in range(3):
        for j in range(3):
            O[k, j] = row[0, j]
        row = row * phi_s
    return mpmath.lu_solve(O, mpmath.matrix([0, 0, 1]))


def _ackermann_vectors(phi_s, w, D) -> list[list[float]]:
    """Phi^3 w, Phi^2 w, Phi w, w (in the scaled units of :func:`zoh_data`), unscaled.

    O*w = e3 makes the first entries of w, Phi*w, Phi^2*w exactly 0, 0, 1; the 1e-40 residue of
    the 40-digit solve is cleared so it is not printed as a constant."""
    vecs = []
    v = w
    for _ in range(4):
        vecs.append(v)
        v = phi_s * v
    for k, v in enumerate(vecs[:3]):
        v[0] = mpmath.mpf(1 if k == 2 else 0)
    return [[float(vecs[3 - k][i] / D[i]) for i in range(3)] for k in range(4)]


def _shifted_vectors(phi_s, w, D) -> list[list[float]]:
    """N^3 w, N^2 w, N w, w (N = Phi - I, in the scaled units of :func:`zoh_data`), unscaled.

    O_N = [C; C N; C N^2] has O_N w = e3, so the first entries of w, N w, N^2 w are 0, 0, 1, and
    N's third row is 0 (d is constant in the model), so N^k w has third entry 0 for k >= 1: both
    set exactly (the 40-digit solve leaves residues of 1e-40)."""
    N = phi_s - mpmath.eye(3)
    for j in range(3):
        N[2, j] = mpmath.mpf(0)
    vecs, v = [], w
    for _ in range(4):
        vecs.append(v)
        v = N * v
    for k, v in enumerate(vecs):
        if k < 3:
            v[0] = mpmath.mpf(1 if k == 2 else 0)
        if k >= 1:
            v[2] = mpmath.mpf(0)
    return [[float(vecs[3 - k][i] / D[i]) for i in range(3)] for k in range(4)]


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


def shifted_coefficients(real_terms: list[sp.Expr], pair_terms: list[tuple[sp.Expr, sp.Expr]]) -> list[sp.Expr]:
    """Coefficients d1, d2, d3 of prod(q + p_i) * prod(q^2 + b_j q + c_j), q = z - 1.

    ``real_terms`` are p_i = -(z_i - 1) = -expm1(r_i*Ts*rho) (positive for a stable pole);
    ``pair_terms`` hold, for each pair m*exp(+-i theta), b = 4 m s^2 - 2 em and
    c = em^2 + 4 m s^2 (em = m - 1 = expm1(alpha*Ts*rho), s = sin(theta/2), m = 1 + em: from
    m*cos(theta) - 1 = em - 2 m s^2 and |m*exp(i theta) - 1|^2 = em^2 + 4 m s^2), positive too.
    Given as named symbols, each coefficient is a sum of products: nothing cancels."""
    q = sp.Symbol("q")
    poly = sp.Integer(1)
    for p in real_terms:
        poly *= q + p
    for b, c in pair_terms:
        poly *= q**2 + b * q + c
    coeffs = sp.Poly(sp.expand(poly), q).all_coeffs()
    assert len(coeffs) == 4
    return coeffs[1:]
