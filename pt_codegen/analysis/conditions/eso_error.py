"""The PTESO's scaled estimation-error dynamics and the Lyapunov conditions on its gains.

Derived from the scheme's own ``observer_rhs`` and :func:`pt_codegen.model.plant.plant_rhs` (paper-notes
section 2; the paper's eqs. (12)-(18) are missing from its text):

    xtilde = x - xh,   xtilde' = (extended plant) - observer_rhs,
    xbar = psi_bar*xtilde, psi_bar = diag(1, 1/rho, 1/rho^2),
    xbar' = (rho*A - g*D + R)*xbar + w*d',   g = rho'/rho,

with A, D, R, w read off the result (R = 0 with measured velocity v = x2, R = -a1*e2*e2' with
estimated velocity v = xh2).  With rho = rho0*Gamma1 and Gamma1' = kappa*Gamma1^2 (kappa = 1 on
[0, T1), 0 after; from Definition 2), V = xbar'*P*xbar with A'P + PA = -I gives

    V' = -xbar'(rho*I + g*(D'P + PD) - (R'P + PR))xbar + 2 xbar'P w d'
       <= -Gamma1*(rho0 - lambda(t))*|xbar|^2 + 2*|P e3|*d0*|xbar|/rho^2,
    lambda(t) = lambda_max(-kappa*(D'P + PD) + (R'P + PR)/Gamma1),

so the condition is rho0 > rho0_min = sup_t lambda(t).  lambda is convex in 1/Gamma1, so the sup
over each piece is at its end points.  The simpler sufficient form of paper-notes section 2 is
rho0 > 2*|P D| (+ 2*|P R|*(T1 + mu1) with estimated velocity).
"""
from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np
import scipy.linalg
import sympy as sp

from pt_codegen.core.derivations import derivation
from pt_codegen.analysis.lyapunov import comparison_after, gamma_log_derivative, gamma_range, routh_hurwitz, solve_lyapunov
from pt_codegen.model.plant import plant_rhs


@dataclass(frozen=True)
class ScaledErrorDynamics:
    """xbar' = M*xbar + w*d' with M = rho*A - g*D + R, all read off the derivation."""

    velocity: str
    rho: sp.Symbol
    g: sp.Symbol  # rho'/rho
    dd: sp.Symbol  # d'
    xbar: sp.Matrix
    xtilde_dot: sp.Matrix  # unscaled error dynamics, in xtilde
    xtilde: sp.Matrix
    M: sp.Matrix
    w: sp.Matrix
    A: sp.Matrix
    D: sp.Matrix
    R: sp.Matrix


@derivation
def scaled_error_dynamics(scheme: ModuleType, velocity: str) -> ScaledErrorDynamics:
    """Subtract the scheme's observer from the extended plant (2), scale, read off A, D, R, w."""
    P = scheme.symbols()
    t = sp.Symbol("t", real=True)
    x1, x2, x3, u, dd = sp.symbols("x1 x2 x3 u ddot", real=True)
    xt = sp.Matrix(sp.symbols("xtilde1:4", real=True))
    xb = sp.Matrix(sp.symbols("xbar1:4", real=True))
    r, g = sp.Symbol("rho", positive=True), sp.Symbol("g", real=True)
    rho_t = sp.Function("rho")(t)
    xh = [x1 - xt[0], x2 - xt[1], x3 - xt[2]]
    v = {"measured": x2, "estimated": xh[1]}[velocity]
    f_obs = scheme.observer_rhs(P, xh, x1, v, u, rho_t)
    f_pl = list(plant_rhs(x1, x2, u, x3, P.a0, P.a1, P.b0)) + [dd]
    xt_dot = sp.Matrix([sp.expand(a - b) for a, b in zip(f_pl, f_obs)])
    leftover = xt_dot.free_symbols & {x1, x2, x3, u}
    if leftover:
        raise AssertionError(f"error dynamics still depend on {leftover}: the observer does not cancel the model")
    psi = sp.diag(1, 1 / rho_t, 1 / rho_t**2)
    xt_of_xb = psi.inv() * xb
    xb_dot = psi.diff(t) * xt_of_xb + psi * xt_dot.subs(dict(zip(xt, xt_of_xb)), simultaneous=True)
    xb_dot = xb_dot.subs(sp.Derivative(rho_t, t), g * rho_t).subs(rho_t, r).applyfunc(sp.expand)
    M = xb_dot.jacobian(xb)
    w = xb_dot.diff(dd)
    if (xb_dot - M * xb - w * dd).applyfunc(sp.expand) != sp.zeros(3, 1):
        raise AssertionError("scaled error dynamics are not linear in (xbar, d')")
    A = M.diff(r)
    D = -M.diff(g)
    R = (M - r * A + g * D).applyfunc(sp.simplify)
    if A.diff(r) != sp.zeros(3, 3) or D.free_symbols or R.has(r) or R.has(g):
        raise AssertionError("M is not of the form rho*A - g*D + R with constant A, D, R")
    return ScaledErrorDynamics(velocity, r, g, dd, xb, xt_dot, xt, M, w, A, D, R)


@dataclass(frozen=True)
class ObserverAnalysis:
    """Symbolic results and the numbers for one design."""

    err: ScaledErrorDynamics
    char_poly: sp.Expr  # det(s I - A), monic in s
    s: sp.Symbol
    poly_matches_scheme: bool
    rh_conditions: list[sp.Relational]
    rh_values: list[tuple[float, float, bool]]  # (lhs, rhs, holds) per condition
    P_symbolic: sp.Matrix | None  # A'P + PA = -I
    P: np.ndarray | None
    P_scipy_rel_diff: float
    lam_min: float
    lam_max: float
    Pe3: float  # |P e3| (w = e3/rho^2)
    rho0_min: float  # sharp Lyapunov condition
    rho0_min_pieces: list[tuple[str, float]]  # (where, value) at each end point
    rho0_norm: float  # paper-notes' sufficient form
    rho_bar: float  # rho0/mu1: the gain for t >= T1
    alpha: float  # lambda_min(rho_bar I - (R'P + PR)): decay after T1
    d0: float  # sup |d'| of the design's scenario
    eta: float  # Lemma 1 constants (5) for V on t >= 0 (eps = half the margin)
    delta: float
    dtilde_bound: float  # residual bound on |d - d_hat| after T1 (asymptotic, Lemma 1 (10))
    x2tilde_bound: float  # same for |x2 - xh2|
    hurwitz: bool


def _num(expr: sp.Expr, values: dict) -> float:
    return float(sp.N(sp.sympify(expr).xreplace(values)))


def _characteristic_fields(scheme: ModuleType, err: ScaledErrorDynamics, sub: dict) -> dict:
    """ObserverAnalysis's fields from det(s I - A): the polynomial, whether it is the scheme's
    ``observer_polynomial``, its Routh-Hurwitz conditions and their values at ``sub``."""
    P_ = scheme.symbols()
    s = sp.Symbol("s")
    char = sp.expand((s * sp.eye(3) - err.A).det())
    scheme_poly = sum(c * s ** (3 - i) for i, c in enumerate(scheme.observer_polynomial(P_)))
    matches = sp.expand(char - scheme_poly) == 0
    coeffs = sp.Poly(char, s).all_coeffs()
    rh = routh_hurwitz(coeffs)
    rh_values = [(_num(c.lhs, sub), _num(c.rhs, sub), bool(_num(c.lhs, sub) > _num(c.rhs, sub))) for c in rh]
    return dict(char_poly=char, s=s, poly_matches_scheme=matches, rh_conditions=rh, rh_values=rh_values,
                hurwitz=all(h for *_, h in rh_values))


def _lyapunov_fields(err: ScaledErrorDynamics, sub: dict) -> dict:
    """ObserverAnalysis's fields from P of A'P + PA = -I: symbolic, at ``sub``, its relative
    difference from SciPy's solution, and its extreme eigenvalues."""
    A_num = np.array(err.A.xreplace(sub).evalf(), dtype=float)
    P_sym = solve_lyapunov(err.A, sp.eye(3))
    P = np.array(P_sym.xreplace(sub).evalf(), dtype=float)
    P_sc = scipy.linalg.solve_continuous_lyapunov(A_num.T, -np.eye(3))
    rel = float(np.max(np.abs(P - P_sc)) / np.max(np.abs(P_sc)))
    eig = np.linalg.eigvalsh(P)
    return dict(P_symbolic=P_sym, P=P, P_scipy_rel_diff=rel, lam_min=float(eig[0]), lam_max=float(eig[-1]))


def _rho0_pieces(ND: np.ndarray, NR: np.ndarray, values: dict[str, float]) -> tuple[list[tuple[str, float]], float]:
    """(lambda(t) at each end point of Gamma1's two pieces, Gamma1(0)): piece 1 is t in [0, T1),
    Gamma1 in [g_lo, g_hi), kappa = 1; piece 2 Gamma1 = g_hi, kappa = 0."""
    T1, mu1 = sp.Symbol("T1"), sp.Symbol("mu1")
    kappa = gamma_log_derivative(T1, mu1)
    g_lo, g_hi = (_num(x, {T1: values["T1"], mu1: values["mu1"]}) for x in gamma_range(T1, mu1))
    pieces = []
    for where, kap, G in (("t = 0", kappa[0], g_lo), ("t -> T1-", kappa[0], g_hi), ("t >= T1", kappa[1], g_hi)):
        lam = float(np.max(np.linalg.eigvalsh(-float(kap) * ND + NR / G)))
        pieces.append((where, lam))
    return pieces, g_lo


def _lemma1_constants(margin: float, lam_max: float, Pe3: float, d0: float, g_lo: float, rho0: float) -> tuple[float, float]:
    """(eta, delta) of Lemma 1's form on t >= 0, V' <= -eta*Gamma1*V + delta, with Young's
    eps = margin/2: 2|Pe3| d0 |xbar| / rho^2 <= eps*Gamma1*|xbar|^2 + (|Pe3| d0)^2 / (eps*Gamma1*rho^4),
    largest at the smallest Gamma1 (t = 0).  nan for both without a margin."""
    if not margin > 0:
        return float("nan"), float("nan")
    eps = margin / 2
    return (margin - eps) / lam_max, (Pe3 * d0) ** 2 / (eps * g_lo * (rho0 * g_lo) ** 4)


def _residual_bounds(Pe3: float, d0: float, lam_max: float, lam_min: float, alpha: float,
                     rho_bar: float) -> tuple[float, float]:
    """(|d - d_hat|, |x2 - xh2|) bounds after T1 (:func:`residual_after_T1`); nan unless alpha > 0."""
    if not alpha > 0:
        return float("nan"), float("nan")
    res = residual_after_T1()
    nums = {res.Pe3: Pe3, res.d0: d0, res.lam_max: lam_max, res.lam_min: lam_min, res.alpha: alpha, res.rho_bar: rho_bar}
    dt_bound, x2_bound = (float(e.xreplace(nums)) for e in (res.dtilde, res.x2tilde))
    return dt_bound, x2_bound


def analyse_observer(scheme: ModuleType, values: dict[str, float], velocity: str, d0: float) -> ObserverAnalysis:
    """Everything of the observer's Lyapunov analysis at the design's numbers.

    ``values`` maps scheme parameter keys (l1, rho0, mu1, T1, a1, ...) to numbers."""
    err = scaled_error_dynamics(scheme, velocity)
    P_ = scheme.symbols()
    sub = {getattr(P_, k): v for k, v in values.items() if hasattr(P_, k)}
    poly = _characteristic_fields(scheme, err, sub)
    nan = float("nan")
    base = dict(err=err, d0=d0, rho_bar=values["rho0"] / values["mu1"], **poly)
    if not poly["hurwitz"]:
        return ObserverAnalysis(P_symbolic=None, P=None, P_scipy_rel_diff=nan, lam_min=nan, lam_max=nan,
                                Pe3=nan, rho0_min=nan, rho0_min_pieces=[], rho0_norm=nan, alpha=nan,
                                eta=nan, delta=nan, dtilde_bound=nan, x2tilde_bound=nan, **base)
    lyap = _lyapunov_fields(err, sub)
    P, lam_min, lam_max = lyap["P"], lyap["lam_min"], lyap["lam_max"]
    D = np.array(err.D, dtype=float)
    R = np.array(err.R.xreplace(sub).evalf(), dtype=float)
    w_dir = np.array((err.w * err.rho**2).applyfunc(sp.simplify), dtype=float).ravel()  # w = e3/rho^2
    Pe3 = float(np.linalg.norm(P @ w_dir))
    NR = R.T @ P + P @ R
    pieces, g_lo = _rho0_pieces(D.T @ P + P @ D, NR, values)
    rho0_min = max(lam for _, lam in pieces)
    rho0_norm = 2 * float(np.linalg.norm(P @ D, 2)) + 2 * float(np.linalg.norm(P @ R, 2)) / g_lo
    rho_bar = base["rho_bar"]
    alpha = float(np.min(np.linalg.eigvalsh(rho_bar * np.eye(3) - NR)))
    eta, delta = _lemma1_constants(values["rho0"] - rho0_min, lam_max, Pe3, d0, g_lo, values["rho0"])
    dt_bound, x2_bound = _residual_bounds(Pe3, d0, lam_max, lam_min, alpha, rho_bar)
    return ObserverAnalysis(
        Pe3=Pe3, rho0_min=rho0_min, rho0_min_pieces=pieces, rho0_norm=rho0_norm, alpha=alpha,
        eta=eta, delta=delta, dtilde_bound=dt_bound, x2tilde_bound=x2_bound, **lyap, **base)


@dataclass(frozen=True)
class ResidualAfterT1:
    """Asymptotic bound on the estimation error after T1, in symbols."""

    Pe3: sp.Symbol
    d0: sp.Symbol
    lam_max: sp.Symbol
    lam_min: sp.Symbol
    alpha: sp.Symbol
    rho_bar: sp.Symbol
    eps_opt: sp.Expr  # Young's epsilon minimising the residual
    V: sp.Expr  # residual of V = xbar'P xbar
    dtilde: sp.Expr  # |d - d_hat| = rho_bar^2 |xbar3| <= rho_bar^2 |xbar|
    x2tilde: sp.Expr  # |x2 - xh2| = rho_bar |xbar2|


@derivation
def residual_after_T1() -> ResidualAfterT1:
    """For t >= T1 (Gamma1 = 1/mu1, rho = rho_bar, g = 0):
    V' <= -alpha|xbar|^2 + 2|Pe3| d0 |xbar|/rho_bar^2 <= -((alpha - eps)/lam_max) V + (|Pe3| d0)^2/(eps rho_bar^4),
    i.e. (5) with Gamma = 1/mu1, eta = mu1 (alpha - eps)/lam_max; Lemma 1's residual delta*mu/eta
    of (10) (from the dsolve solution), minimised over eps, then |xbar| <= sqrt(V/lam_min)."""
    Pe3, d0, lM, lm, al, rb, eps, mu1 = sp.symbols("|Pe_3| d0 lambda_M lambda_m alpha rhobar epsilon mu1", positive=True)
    c = comparison_after()
    V = c.residual.xreplace({c.delta: (Pe3 * d0) ** 2 / (eps * rb**4), c.eta: mu1 * (al - eps) / lM, c.mu: mu1})
    (eps_opt,) = [e for e in sp.solve(sp.diff(V, eps), eps) if e.is_positive]
    V = sp.simplify(V.subs(eps, eps_opt))
    xbar = sp.sqrt(V / lm)
    return ResidualAfterT1(Pe3, d0, lM, lm, al, rb, eps_opt, V, sp.simplify(rb**2 * xbar), sp.simplify(rb * xbar))


def scenario_d0(design) -> float:
    """Assumption 1's d0 >= sup_t |d'(t)| for the design's scenario disturbance: d' expanded into
    terms, each trigonometric factor bounded by 1 (exact for the scenario's single sinusoid, an
    upper bound for a sum)."""
    from pt_codegen.model import signals

    dd = sp.expand(sp.diff(signals.disturbance(design), signals.T))
    trig = (sp.sin, sp.cos)
    bound = 0.0
    for term in sp.Add.make_args(dd):
        coef = term.replace(lambda e: isinstance(e, trig), lambda e: sp.Integer(1))
        if coef.free_symbols:
            raise ValueError(f"cannot bound the disturbance derivative term {term}")
        bound += abs(float(coef))
    return bound
