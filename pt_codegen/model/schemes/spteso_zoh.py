"""The SPTESO (38)-(39) discretized as carefully as the PTESO: ``discretization = "zoh"``.

t < T1 (Lambda = 1): (38) is linear in xh, with poles theta(t)*r_i, r_i the roots of
s^3 + phi1 s^2 + phi2 s + phi3.  It gets the PTESO's exact zero-order-hold observer
(:class:`pt_codegen.lowering.discretizations.zoh_observer.ZOH`, :mod:`pt_codegen.model.zoh`): Phi = expm(A_e*Ts) of the
nominal extended model, gain by Ackermann's formula at z_i = exp(theta_k*r_i*Ts).

t >= T1 (Lambda = 0): the finite-time correction K(xt1) = (zeta1*[xt1]^alpha1, zeta2*[xt1]^alpha2,
zeta3*sign(xt1)) of (38) is discontinuous (alpha3 = 0), so an explicit step chatters with
amplitude zeta3*Ts (9.5e6 um/s^2 per sample with the section 4.1 gains).  Here the model is again
the exact ZOH, and the correction is an input held over the sample at its *implicit* value, the
one it takes at the sample's end (backward Euler in the correction, as Acary and Brogliato treat
sign, Systems & Control Letters 2010).  With xh the a-priori estimate of t_k, R = y_k - xh1 and
Gamma = int_0^Ts expm(A_e*tau) d tau::

    xc   = xh + Gamma*K(w),  w = y_k - xc1     (implicit: w is the corrected innovation)
    next = Phi*xc + Bd*u_k

The first row is one scalar inclusion  w + sum_j Gamma_1j*K_j(w) in R,  whose left side is
maximal monotone (increasing terms plus zeta3*Gamma_13*Sign(w)), so it has exactly one solution:

* |R| <= c = Gamma_13*zeta3: w = 0 and sign(w) is the projection sigma = R/c in [-1, 1]
  (the set-valued sign takes its equivalent value: no chattering);
* else sigma = sign(R) and |w| = q^3 with q the positive root of
  q^3 + Gamma_11*zeta1*q^2 + Gamma_12*zeta2*q = |R| - c  (alpha = 2/3, 1/3, 0: Levant's homogeneous
  exponents, the paper's in both parameter sets; other exponents are refused for zoh).

The cubic's left side is convex and increasing on q >= 0; Newton starts from the smallest of the
bounds (r/a_i)^(1/p_i), one per term a_i*q^p_i (each term alone reaches r, so the start is within a
factor 3 above the root) and decreases monotonically to it: ``NEWTON_ITERATIONS`` fixed steps, no
loop.  Every coefficient, the inclusion and the cubic are derived here from the scheme's own
``observer_rhs``; nothing is typed twice.
"""
from __future__ import annotations

from types import SimpleNamespace

import sympy as sp

from pt_codegen.ir.statements import LetBuilder

#: The exponents the implicit finite-time phase needs (alpha1, alpha2, alpha3).
HOMOGENEOUS = {"alpha1": sp.Rational(2, 3), "alpha2": sp.Rational(1, 3), "alpha3": sp.Integer(0)}

#: Fixed Newton steps on the cubic (measured: relative error below 2e-15, a few ulp, from every start the
#: bounds give, tests/test_spteso_zoh.py).
NEWTON_ITERATIONS = 6

_Q = sp.Symbol("q", positive=True)


def check_exponents(values: dict) -> list[tuple[str, str]]:
    """zoh needs alpha = (2/3, 1/3, 0): the cubic above (and the projection) rest on them."""
    if values.get("design.discretization") != "zoh":
        return []
    for key, want in HOMOGENEOUS.items():
        if abs(values[f"observer.{key}"] - float(want)) > 1e-12:
            return [(f"observer.{key}", f"must be {want} with design.discretization = 'zoh' (the implicit finite-time "
                                        "phase solves a cubic in |w|^(1/3); allowed exponents: alpha1 = 2/3, alpha2 = 1/3, alpha3 = 0)")]
    return []


def correction_terms(scheme, P: SimpleNamespace, xt: sp.Expr) -> list[sp.Expr]:
    """K(xt1) of (38) for t >= T1: the observer's right-hand side with Lambda = 0 and the plant
    model removed (a0 = a1 = b0 = 0), minus its value at xt1 = 0 (the chain xh2, xh3)."""
    xh = [sp.Symbol(f"xh{i}_", real=True) for i in (1, 2, 3)]
    v, u = sp.Symbol("v_", real=True), sp.Symbol("u_", real=True)
    nomodel = {P.a0: 0, P.a1: 0, P.b0: 0}
    f = [e.xreplace(nomodel) for e in scheme.observer_rhs(P, xh, xh[0] + xt, v, u, (sp.Integer(0), sp.Integer(1)))]
    f0 = [e.xreplace(nomodel) for e in scheme.observer_rhs(P, xh, xh[0], v, u, (sp.Integer(0), sp.Integer(1)))]
    return [sp.simplify(a - b) for a, b in zip(f, f0)]


def correction_matrix(scheme, P: SimpleNamespace, z: SimpleNamespace) -> list[list[sp.Expr]]:
    """D: column j says how the correction K_j held over the sample moves (xh1, xh2, xh3).

    A continuous term's column is Gamma's (exact ZOH of an input held over Ts).  A set-valued
    term's column points along the deadbeat current-estimator gain Phi^2*O^-1*e3 (``Ack1``),
    scaled so that its own row keeps (38)'s rate (Gamma_jj = Ts for xh3: d_hat moves by
    Ts*zeta3*sigma): while w = 0 the observer is then the deadbeat ZOH observer, where Gamma's
    column would give an error map with spectral radius 3.5 (period-2 chattering)."""
    kq = inclusion_terms(scheme, P)
    cols = []
    for j, k in enumerate(kq):
        if k.has(_Q):
            cols.append([z.gam[i][j] for i in range(3)])
        else:
            cols.append([z.gam[j][j] * z.ack[1][i] / z.ack[1][j] for i in range(3)])
    return [[cols[j][i] for j in range(3)] for i in range(3)]


def inclusion_terms(scheme, P: SimpleNamespace) -> list[sp.Expr]:
    """K_j(q^3) with the homogeneous exponents (odd in w: K_j(-q^3) = -K_j(q^3))."""
    alphas = {getattr(P, k): v for k, v in HOMOGENEOUS.items()}
    w = sp.Symbol("w_", real=True)
    return [sp.simplify(k.xreplace(alphas).subs(w, _Q**3)) for k in correction_terms(scheme, P, w)]


def inclusion(scheme, P: SimpleNamespace, gam_row: list[sp.Expr]):
    """The first row of xc = xh + D*K(w) with w = q^3 > 0: returns (terms, cubic, c_sign, kq).

    ``kq[j]`` is K_j(q^3) (odd in w: K_j(-q^3) = -kq[j]); ``terms`` are the continuous (q-dependent)
    summands a_i*q^p_i of the cubic q^3 + sum_j Gamma_1j*K_j(q^3); ``c_sign`` = sum of Gamma_1j*K_j
    over the set-valued (q-free) terms, the width of the projection."""
    kq = inclusion_terms(scheme, P)
    cont = [j for j, k in enumerate(kq) if k.has(_Q)]
    c_sign = sum((gam_row[j] * kq[j] for j in range(3) if j not in cont), sp.Integer(0))
    cubic = sp.expand(_Q**3 + sum(gam_row[j] * kq[j] for j in cont))
    terms = sp.Add.make_args(cubic)
    return terms, cubic, c_sign, kq


def update(lb: LetBuilder, scheme, P: SimpleNamespace, gain, xh, y, u, z: SimpleNamespace) -> list[sp.Symbol]:
    """The zoh update of the SPTESO: the linear ZOH observer (``z.linear``) while Lambda = 1,
    the implicit finite-time phase above from T1 on.  ``z`` holds Phi, Bd, Gamma (constants)."""
    lam, _ = gain
    names = [f"{n}_next" for n in scheme.STATE]

    def finite_time(arm: LetBuilder) -> None:
        D = correction_matrix(scheme, P, z)
        terms, cubic, c_sign, kq = inclusion(scheme, P, D[0])
        R = arm.let("xt1", y - xh[0], "innovation y - xh1 of the a-priori estimate")
        c = arm.let("c_sign", c_sign, "D_13*zeta3: width of the projection of the sign term")
        sigma = arm.let("sigma_obs", sp.Max(-1, sp.Min(1, R / c)),
                        "implicit sign(w): the projection of R/c onto [-1, 1] (Acary-Brogliato)")
        r = arm.let("r_cubic", sp.Max(0, sp.Abs(R) - c), "|R| - c: right side of the cubic in q = |w|^(1/3) (0: w = 0)")
        starts = []
        for term in terms:  # a*q^p reaches r alone at q = (r/a)^(1/p)
            coeff, p = term.as_coeff_exponent(_Q)
            starts.append(r / coeff if p == 1 else (r / coeff) ** (sp.Integer(1) / p))
        q = arm.let("q0", sp.Min(*starts), "Newton start: the smallest one-term bound, within 3x above the root")
        dcubic = sp.diff(cubic, _Q)
        for i in range(NEWTON_ITERATIONS):
            q = arm.let(f"q{i + 1}", q - (cubic.subs(_Q, q) - r) / dcubic.subs(_Q, q),
                        "Newton step on the cubic (convex, increasing: monotone from above)")
        sgn = sp.sign(R)
        g = [arm.let(f"K{j + 1}", (sgn * k.subs(_Q, q)) if k.has(_Q) else k * sigma,
                     "finite-time correction K_j(w) of (38) at the implicit w") for j, k in enumerate(kq)]
        xc = [arm.let(f"xc{i + 1}", xh[i] + sum(D[i][j] * g[j] for j in range(3)),
                      "corrected estimate xh + D*K(w) at t_k") for i in range(3)]
        for i, n in enumerate(names):
            arm.let(n, sum(z.phi[i][j] * xc[j] for j in range(3)) + z.bd[i] * u,
                    "exact ZOH of the model over Ts: Phi*xc + Bd*u")

    def linear(arm: LetBuilder) -> None:
        z.linear(arm, xh, y, u)

    return lb.branch(lam > 0, linear, finite_time, names,
                     "Lambda of (39): linear phase (exact ZOH, poles exp(theta*r_i*Ts)) or finite-time phase (implicit)")
