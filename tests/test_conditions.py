"""Tests of the gain conditions (issue 4): every derived identity symbolically and numerically,
each bound against simulation, the failure messages, the CLI and generate --strict."""
from __future__ import annotations

from pathlib import Path

import mpmath
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import sympy as sp

from pt_codegen.analysis.conditions import check_design, condition_sets, observe
from pt_codegen.analysis.conditions.eso_error import analyse_observer, scaled_error_dynamics
from pt_codegen.analysis.conditions.model import FAILS, HOLDS, UNCHECKED
from pt_codegen.analysis.conditions.ptsmc import lemma2_value, paper_sliding, signal_symbols, sliding_derivation, surface_samples
from pt_codegen.analysis.conditions.report import markdown, text
from pt_codegen.analysis.conditions.sampled import closed_loop_map, observer_error_map
from pt_codegen.design.design import load_design
from pt_codegen.model.timevarying import gamma
from pt_codegen.analysis.lyapunov import comparison_solutions, lemma1_checks, lemma2, routh_hurwitz, solve_lyapunov
from pt_codegen.model.schemes import pteso_ptsmc as scheme
from pt_codegen.core.spec import DesignError

ROOT = Path(__file__).resolve().parents[1]
P = scheme.symbols()


def _design(preset: str = "sim-a", **kw):
    d = load_design("pteso_ptsmc", preset)
    return d.with_values(**kw) if kw else d


def _row(report, key: str):
    (r,) = [r for r in report.rows if r.key == key]
    return r


def _values(design) -> dict[str, float]:
    return {k: float(design.param(k)) for k in vars(P)}


# --- Lemma 2 -----------------------------------------------------------------------------------

def test_lemma2_constant_root_and_global_maximum():
    """c* = max |chi| - chi*tanh(chi): chi* must zero the symbolic derivative to 1e-45 (50-digit
    arithmetic), the value must equal the independent closed form W(1/e) to 1e-45, the paper's
    0.2785 must be c* rounded up (0 <= 0.2785 - c* < 5e-5), and a dense grid on [-20, 20] must
    not exceed c* by more than rounding (1e-15) while reaching it to 1e-9 (grid spacing 2e-4)."""
    L2 = lemma2()
    xi = sp.Symbol("xi", positive=True)
    with mpmath.workdps(60):
        df = sp.lambdify(xi, L2.df, modules="mpmath")
        assert abs(df(L2.chi_star)) < mpmath.mpf(10) ** -45
        w = mpmath.lambertw(mpmath.exp(-1)).real
        assert abs(L2.value - w) < mpmath.mpf(10) ** -45
    c = float(L2.value)
    assert 0 <= 0.2785 - c < 5e-5
    chi = np.linspace(-20, 20, 200001)
    f = np.abs(chi) - chi * np.tanh(chi)
    assert f.max() <= c + 1e-15 and c - f.max() < 1e-9
    assert L2.second_derivative < 0 and L2.limit_at_infinity == 0
    # paper-notes section 3 puts the maximiser at 1.1997: the function is well below c* there
    assert 1.1997 * (1 - np.tanh(1.1997)) < c - 0.07


def test_lemma2_scaling_identity():
    """|chi| - chi*tanh(chi/sigma) = sigma*f(chi/sigma) symbolically (difference simplifies to 0),
    and numerically its maximum over a grid is c*·sigma to 1e-8 relative for sigma from 0.1 to 3000."""
    L2 = lemma2()
    assert L2.scaling == 0
    for sigma in (0.1, 3.0, 3000.0):
        chi = np.linspace(-20 * sigma, 20 * sigma, 400001)
        m = np.max(np.abs(chi) - chi * np.tanh(chi / sigma))
        assert abs(m / (float(L2.value) * sigma) - 1) < 1e-8


# --- Lemma 1 -----------------------------------------------------------------------------------

def test_lemma1_solutions_satisfy_the_comparison_equation():
    """The dsolve solutions satisfy V' + eta*Gamma*V - delta = 0 symbolically (residual simplifies
    to 0) with their initial values, and agree with scipy's solve_ivp (rtol 1e-11) to 1e-8 relative
    at several times, for eta = 0.5, 1 and 2.5 (the three forms (6), (8), (10))."""
    c = comparison_solutions()
    t = c.t
    Gb = 1 / (c.T + c.mu - t)
    for sol, eta in ((c.before, c.eta), (c.before_eta1, 1)):
        assert sp.simplify(sp.diff(sol, t) + eta * Gb * sol - c.delta) == 0
        assert sp.simplify(sol.subs(t, 0) - c.V0) == 0
    assert sp.simplify(sp.diff(c.after, t) + c.eta / c.mu * c.after - c.delta) == 0
    assert sp.simplify(c.after.subs(t, c.T) - c.VT) == 0
    T, mu, delta, V0 = 1.0, 0.1, 2.0, 3.0
    for eta in (0.5, 1.0, 2.5):
        def rhs(tt, v):
            g = 1 / (T + mu - tt) if tt < T else 1 / mu
            return [-eta * g * v[0] + delta]
        ts = [0.2, 0.6, 0.95, 1.0, 1.3, 2.0]
        num = scipy.integrate.solve_ivp(rhs, (0, 2.0), [V0], t_eval=ts, rtol=1e-11, atol=1e-13, max_step=1e-3)
        before = c.before_eta1 if eta == 1.0 else c.before
        subs = {c.T: T, c.mu: mu, c.delta: delta, c.V0: V0, c.eta: eta}
        VT = float(before.subs(subs).subs(t, T))  # continuity at T
        for tt, v in zip(ts, num.y[0]):
            sym = before if tt < T else c.after
            ref = float(sym.subs({**subs, c.VT: VT}).subs(t, tt))
            assert abs(ref - v) < 1e-8 * abs(v)


def test_lemma1_paper_closed_forms():
    """(6), (7), (9), (10) as printed equal the derived solutions (numeric difference < 1e-20 at
    exact rational points); (8) as printed does not (difference > 1), and the report says which
    term to correct."""
    checks = {c.label: c for c in lemma1_checks()}
    for label in ("(6)", "(7)", "(9)", "(10)"):
        assert checks[label].agrees and checks[label].max_numeric_difference < 1e-20
    assert not checks["(8)"].agrees and checks["(8)"].max_numeric_difference > 1
    assert "(T+mu-t)^(1-eta) should read (T+mu-t)" in checks["(8)"].note


# --- PTESO -------------------------------------------------------------------------------------

@pytest.mark.parametrize("velocity", ["measured", "estimated"])
def test_scaled_error_dynamics_read_off(velocity):
    """A, D, R, w read off the derivation equal paper-notes section 2 exactly; and the derived
    xbar' = (rho A - g D + R) xbar + w d' matches an independent numeric evaluation of
    d/dt(psi_bar(t)(x - xh)) (central differences of psi_bar and rho, h = 1e-8 s, plant and
    observer right-hand sides evaluated directly) to 1e-6 relative at t < T1."""
    e = scaled_error_dynamics(scheme, velocity)
    assert e.A == sp.Matrix([[-P.l1, 1, 0], [-P.l2, 0, 1], [-P.l3, 0, 0]])
    assert e.D == sp.diag(0, 1, 2)
    assert e.R == (sp.zeros(3, 3) if velocity == "measured" else sp.diag(0, -P.a1, 0))
    assert e.w == sp.Matrix([0, 0, 1 / e.rho**2])
    d = _design("sim-a" if velocity == "measured" else "exp")
    vals = {getattr(P, k): v for k, v in _values(d).items()}
    tt = sp.Symbol("t", real=True)
    rho_f = sp.lambdify(tt, (P.rho0 * gamma(tt, P.T1, P.mu1)).xreplace(vals))
    rng = np.random.default_rng(1)
    x = rng.normal(size=3) * [5, 300, 1e5]
    xt = rng.normal(size=3) * [0.1, 20, 3e4]
    u, dd, t0, h = 0.7, 3e6, 0.4 * d.param("T1"), 1e-8
    xh = x - xt
    rho = rho_f(t0)
    v = x[1] if velocity == "measured" else xh[1]
    f_obs = [float(fi.xreplace(vals)) for fi in scheme.observer_rhs(P, list(xh), x[0], v, u, rho)]
    a0, a1, b0 = d.param("a0"), d.param("a1"), d.param("b0")
    f_pl = [x[1], -a0 * x[0] - a1 * x[1] + b0 * u + x[2], dd]
    xt_dot = np.array(f_pl) - np.array(f_obs)
    psi = lambda s: np.diag([1, 1 / rho_f(s), 1 / rho_f(s) ** 2])  # noqa: E731
    dpsi = (psi(t0 + h) - psi(t0 - h)) / (2 * h)
    xb_dot_num = dpsi @ xt + psi(t0) @ xt_dot
    g = (rho_f(t0 + h) - rho_f(t0 - h)) / (2 * h) / rho
    M = np.array(e.M.xreplace({**vals, e.rho: rho, e.g: g}).evalf(), dtype=float)
    w = np.array(e.w.xreplace({e.rho: rho}).evalf(), dtype=float).ravel()
    xb_dot_sym = M @ (psi(t0) @ xt) + w * dd
    assert np.allclose(xb_dot_sym, xb_dot_num, rtol=1e-6, atol=1e-6 * np.abs(xb_dot_num).max())


def test_routh_hurwitz_matches_roots():
    """The derived Routh-Hurwitz conditions hold exactly when every root of s^3 + l1 s^2 + l2 s + l3
    has a negative real part (numpy.roots), for 400 random positive and negative coefficient sets
    (sets within 1e-6 of the boundary l1*l2 = l3 skipped)."""
    l1, l2, l3, s = sp.symbols("l1 l2 l3 s")
    conds = routh_hurwitz([1, l1, l2, l3])
    assert [sp.sstr(c) for c in conds] == ["l1 > 0", "l1*l2 > l3", "l3 > 0"]
    fns = [sp.lambdify((l1, l2, l3), c) for c in conds]
    rng = np.random.default_rng(7)
    n = 0
    for _ in range(400):
        c = rng.uniform(-5, 50, size=3)
        if abs(c[0] * c[1] - c[2]) < 1e-6:
            continue
        rh = all(bool(f(*c)) for f in fns)
        stable = bool(np.all(np.roots([1, *c]).real < 0))
        assert rh == stable, c
        n += 1
    assert n > 390


def test_lyapunov_equation_symbolic_vs_scipy():
    """P solved symbolically satisfies A'P + PA + I = 0 identically (simplified to the zero matrix)
    and equals scipy.linalg.solve_continuous_lyapunov to 1e-12 relative, for both presets' gains
    and 20 random Hurwitz gain sets."""
    A = scaled_error_dynamics(scheme, "measured").A
    Ps = solve_lyapunov(A, sp.eye(3))
    assert (A.T * Ps + Ps * A + sp.eye(3)).applyfunc(sp.simplify) == sp.zeros(3, 3)
    rng = np.random.default_rng(3)
    sets = [(10, 40, 30), (16, 20, 25)]
    while len(sets) < 22:
        l = rng.uniform(0.5, 30, size=3)
        if l[0] * l[1] > 1.01 * l[2]:
            sets.append(tuple(l))
    for l in sets:
        sub = dict(zip((P.l1, P.l2, P.l3), map(float, l)))
        Pn = np.array(Ps.xreplace(sub).evalf(), dtype=float)
        An = np.array(A.xreplace(sub).evalf(), dtype=float)
        Pc = scipy.linalg.solve_continuous_lyapunov(An.T, -np.eye(3))
        assert np.max(np.abs(Pn - Pc)) < 1e-12 * np.max(np.abs(Pc))


def test_rho0_conditions_paper_notes_and_certificate():
    """rho0 > 2||PD|| gives 4.67 for l = (10,40,30) and 6.74 for l = (16,20,25) (paper-notes,
    to their two decimals); the sharper rho0_min is below it; and for exp (estimated velocity)
    rho0_min = 19.80 is an exact certificate: on a grid of 4001 times in [0, 2 T1] the matrix
    rho I + g(D'P + PD) - (R'P + PR) is positive definite for rho0 = 20 and not for rho0 = 19.7."""
    for preset, expected in (("sim-a", 4.67), ("exp", 6.74)):
        d = _design(preset)
        an = analyse_observer(scheme, _values(d), "measured", 0.0)
        assert abs(an.rho0_norm - expected) < 0.005
        assert an.rho0_min < an.rho0_norm
    d = _design("exp")
    an = analyse_observer(scheme, _values(d), "estimated", 0.0)
    assert 19.7 < an.rho0_min < 20
    D = np.diag([0, 1, 2.0])
    R = np.diag([0, -d.param("a1"), 0])
    NR, ND = R.T @ an.P + an.P @ R, D.T @ an.P + an.P @ D
    T1, mu1 = d.param("T1"), d.param("mu1")
    for rho0, ok in ((20.0, True), (19.7, False)):
        worst = np.inf
        for t in np.linspace(0, 2 * T1, 4001):
            G = 1 / (T1 + mu1 - t) if t < T1 else 1 / mu1
            g = G if t < T1 else 0.0
            worst = min(worst, np.linalg.eigvalsh(rho0 * G * np.eye(3) + g * ND - NR)[0])
        assert (worst > 0) == ok


# --- PTSMC -------------------------------------------------------------------------------------

def test_sliding_dynamics_28_symbolic_and_numeric():
    """s' derived from (25), (26), (2) equals the paper's (28) symbolically (expanded difference
    0); numerically the derived s' in plant signals equals Gamma2*(d - d_hat - k1 s - k2 tanh(s/k0))
    to 1e-9 relative at 50 random points; with estimated velocity the residual vanishes
    identically when xh2 = x2 and not otherwise."""
    der = sliding_derivation(scheme)
    q = signal_symbols()
    assert sp.expand(der.F - paper_sliding(scheme)["(28)"]) == 0
    rng = np.random.default_rng(5)
    names = [q.x1, q.x2, q.d, q.dhat, q.xd, q.xd_dot, q.xd_ddot, q.G2, q.dG2, q.ddG2]
    sd = sp.lambdify(names + list(vars(P).values()), der.sdot_measured)
    sf = sp.lambdify(names + list(vars(P).values()), der.s_true)
    pv = [_design().param(k) for k in vars(P)]
    k0, k1, k2 = (_design().param(k) for k in ("k0", "k1", "k2"))
    for _ in range(50):
        x = [rng.normal(10, 5), rng.normal(0, 300), rng.normal(0, 5e5), rng.normal(0, 5e5), rng.normal(10, 5),
             rng.normal(0, 300), rng.normal(0, 4e4), rng.uniform(9, 100), rng.uniform(0, 1e4), rng.uniform(0, 2e6)]
        s = sf(*x, *pv)
        ref = x[7] * ((x[2] - x[3]) - k1 * s - k2 * np.tanh(s / k0))
        assert abs(sd(*x, *pv) - ref) <= 1e-9 * (abs(ref) + abs(x[7] * k2))
    assert sp.simplify(der.residual_estimated.subs(q.xh2, q.x2)) == 0
    assert der.residual_estimated != 0


def test_29_bound_holds_numerically():
    """(29): eta_s = 2 k1 and delta_s = c* k0 k2/mu2 as derived; V_s' = s*F(s) <= -eta_s Gamma2 V_s
    + delta_s at 20000 random points with |dtilde| <= k2 and Gamma2 in its range (sim-a numbers,
    slack 1e-9 relative), and the bound is attained to 1e-3 at s = chi* k0, dtilde = k2 sign(s)."""
    der = sliding_derivation(scheme)
    q = signal_symbols()
    assert der.eta_s == 2 * P.k1
    d = _design()
    k0, k1, k2, mu2, T2 = (d.param(k) for k in ("k0", "k1", "k2", "mu2", "T2"))
    delta = float(der.delta_s.xreplace({**lemma2_value(), P.k0: k0, P.k2: k2, P.mu2: mu2}))
    assert abs(delta - float(lemma2().value) * k0 * k2 / mu2) < 1e-9 * delta
    F = sp.lambdify((q.S, q.dtilde, q.G2), der.F.xreplace({P.k0: k0, P.k1: k1, P.k2: k2}))
    rng = np.random.default_rng(11)
    s = rng.normal(0, 3 * k0, 20000)
    dt = rng.uniform(-k2, k2, 20000)
    G = rng.uniform(1 / (T2 + mu2), 1 / mu2, 20000)
    lhs = s * F(s, dt, G)
    rhs = -2 * k1 * G * s**2 / 2 + delta
    assert np.all(lhs <= rhs + 1e-9 * np.abs(rhs))
    s0 = float(lemma2().chi_star) * k0
    gap = -2 * k1 / mu2 * s0**2 / 2 + delta - s0 * F(s0, k2, 1 / mu2)
    assert abs(gap) < 1e-3 * delta


def test_radius_formulas_and_e2_identity():
    """(32), (33), (35), (37) derived equal the paper's printed forms symbolically; and the derived
    e2 = mu2 s - (c1 mu2 + c2) z1 after T2 equals x2 - xd' computed from the scheme's surface at 20
    random plant states (t > T2) to 1e-9 relative."""
    der = sliding_derivation(scheme)
    paper = paper_sliding(scheme)
    q = signal_symbols()
    z1 = sp.Symbol("z1", real=True)
    assert sp.expand(der.z1dot - paper["(32)"]) == 0
    assert der.eta_z1 == paper["(33) eta_z1"]
    assert sp.expand(der.E1 - paper["(35)"]) == 0
    assert sp.expand(der.E2 - paper["(37)"]) == 0
    d = _design()
    surf = surface_samples(scheme, q.x2)
    pars = {getattr(P, k): d.param(k) for k in vars(P)}
    after = {q.G2: 1 / d.param("mu2"), q.dG2: 0}
    rng = np.random.default_rng(2)
    for _ in range(20):
        state = {q.x1: rng.normal(10, 3), q.x2: rng.normal(0, 200), q.xd: rng.normal(10, 3), q.xd_dot: rng.normal(0, 200)}
        s = float(surf.s.xreplace({**pars, **after, **state}))
        zz = float(surf.z1.xreplace({**pars, **after, **state}))
        e2 = float(der.e2_after_T2.xreplace({**pars, q.S: s, z1: zz}))
        ref = state[q.x2] - state[q.xd_dot]
        assert abs(e2 - ref) <= 1e-9 * max(1.0, abs(ref))


# --- design checks -----------------------------------------------------------------------------

def test_routh_hurwitz_violation_is_named():
    """A design with l1*l2 < l3 (l3 = 500 > 400) fails, the failing row is the Routh-Hurwitz
    condition l1*l2 > l3 with its numbers, and the Lyapunov rows say why they are undefined.
    (rk4: a zoh design refuses a non-Hurwitz polynomial when it is loaded, feasible.py.)"""
    d = _design(observer__l3=500.0, design__discretization="rk4")
    r = check_design(d, full=False)
    keys = [c.key for c in r.failing]
    assert "observer.routh_hurwitz.2" in keys
    msg = _row(r, "observer.routh_hurwitz.2").summary()
    assert "Routh-Hurwitz" in msg and "l1*l2 > l3" in msg and "l1*l2 = 400" in msg and "l3 = 500" in msg
    assert "Routh-Hurwitz condition fails" in _row(r, "observer.rho0").note
    assert r.exit_status == 1


def test_sim_a_breaks_sampled_sliding_bound_and_chatters():
    """sim-a at Ts = 1e-4: Ts*Gamma2max*(k1 + k2/k0) = 3.53 > 2 is reported failing; with k0 = 1e4
    it is 1.20 and holds.  The sampled simulation agrees: after T2 more than 90 % of the command
    increments of sim-a alternate in sign (Nyquist chatter), under 10 % with k0 = 1e4."""
    r = check_design(_design(design__controller="explicit"), full=False)
    row = _row(r, "sampled.sliding_loop")
    assert row.status == FAILS and dict(row.values)["Ts*Gamma2max*(k1 + k2/k0)"] == "3.53"
    assert row in r.failing
    ok = _row(check_design(_design(controller__k0=1e4, design__controller="explicit"), full=False), "sampled.sliding_loop")
    assert ok.status == HOLDS and dict(ok.values)["Ts*Gamma2max*(k1 + k2/k0)"] == "1.2"
    o = observe(_design(design__controller="explicit"), "sampled")
    assert o.du_alternation(o.T2) > 0.9
    o = observe(_design(controller__k0=1e4, design__controller="explicit"), "sampled")
    assert o.du_alternation(o.T2) < 0.1


def test_observer_error_maps_equal_mapped_poles():
    """The error maps taken from the generated steps at the largest gain rho_bar = rho0/mu1 have the
    spectral radius of the mapped continuous poles rho_bar*r_i (r_i roots of s^3 + l1 s^2 + l2 s +
    l3), to 1e-9 relative: zoh max|exp(Ts rho_bar r_i)|, euler max|1 + Ts lambda|, rk4
    max|R4(Ts lambda)| (lambda eigenvalues of the unscaled continuous error matrix, which has the
    -a1 entry with estimated velocity)."""
    for preset in ("sim-a", "exp"):
        d = _design(preset)
        l1, l2, l3, a1 = (d.param(k) for k in ("l1", "l2", "l3", "a1"))
        rb, Ts = d.param("rho0") / d.param("mu1"), d.Ts
        r = np.roots([1, l1, l2, l3])
        assert abs(observer_error_map(d, "zoh").spectral_radius / np.max(np.abs(np.exp(Ts * rb * r))) - 1) < 1e-9
        a = a1 if d.velocity == "estimated" else 0.0
        Mc = np.array([[-l1 * rb, 1, 0], [-l2 * rb**2, -a, 1], [-l3 * rb**3, 0, 0]])
        lam = np.linalg.eigvals(Ts * Mc)
        euler = np.max(np.abs(1 + lam))
        rk4 = np.max(np.abs(1 + lam + lam**2 / 2 + lam**3 / 6 + lam**4 / 24))
        assert abs(observer_error_map(d, "euler").spectral_radius / euler - 1) < 1e-9
        assert abs(observer_error_map(d, "rk4").spectral_radius / rk4 - 1) < 1e-9
    # with measured velocity the euler/rk4 observers read v, the zoh observer does not
    d = _design()
    assert observer_error_map(d, "euler").reads_v and not observer_error_map(d, "zoh").reads_v


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_closed_loop_map_predicts_euler_divergence():
    """The sampled closed loop of sim-a with the tanh saturated has spectral radius 1.144 for
    euler (> 1) and 0.911 for zoh; the euler simulation's |d - d_hat| grows per sample at that
    rate (fitted slope of log|d - d_hat| over 250 samples after max(T1, T2), within 1 %), zoh stays
    bounded (max |d - d_hat| after T1 below 1e5)."""
    d = _design(design__controller="explicit")
    eu = closed_loop_map(d, "euler", 0).spectral_radius
    zo = closed_loop_map(d, "zoh", 0).spectral_radius
    assert eu > 1 > zo
    # input bounds lifted to the largest a design may hold (1e30): the diverging plant would
    # otherwise leave |y| <= 1e3 um and the rejected samples (held u, model-only prediction)
    # would stop the growth being measured.  T1, T2 = 1, 2 ms, so the rate of t >= max(T1, T2)
    # (where Gamma is constant: the same map, radius 1.144) is measured before 1e30 is reached.
    fast = _design(observer__T1=0.001, controller__T2=0.002, scenario__t_end=0.035, design__controller="explicit")
    assert closed_loop_map(fast, "euler", 0).spectral_radius == eu
    o = observe(fast.with_values(design__discretization="euler", limits__y_abs_max=1e30, limits__v_abs_max=1e30), "sampled")
    m = (o.t >= 0.005) & (o.t < 0.03)
    slope = np.polyfit(o.t[m] / d.Ts, np.log(np.abs(o.dtilde[m])), 1)[0]
    assert abs(np.exp(slope) / eu - 1) < 0.01
    oz = observe(d, "sampled")
    assert oz.sup(oz.dtilde, oz.T1) < 1e5


def test_bounds_against_continuous_simulation():
    """sim-a in continuous time (the setting of the proofs): the observed |e1| after T2 lies inside
    E1, |d - d_hat| after T1 inside the derived bound, and the report states the looseness factor
    (E1 is more than 10 times the observed value: 'too loose to be useful')."""
    r = check_design(_design(), ("continuous",), full=False)
    e1 = _row(r, "controller.radius.E1.continuous")
    assert e1.status == HOLDS
    vals = dict(e1.values)
    assert float(vals["observed max |e1|, t >= T2"]) < float(vals["E1"])
    assert "too loose to be useful" in e1.note and "bound / observed" in e1.note
    res = _row(r, "observer.residual.continuous")
    assert res.status == HOLDS and "bound / observed" in res.note
    for k in ("S", "Z1", "E2"):
        assert _row(r, f"controller.radius.{k}.continuous").status == HOLDS


def test_unchecked_without_simulation():
    """Without a simulation the rows that need sup |d - d_hat| or s(T2) are 'cannot be checked'
    and do not make the report fail (sim-a with k0 = 1e4 passes every checkable row)."""
    r = check_design(_design(controller__k0=1e4), full=False)
    assert _row(r, "controller.k2_after_T1").status == UNCHECKED
    assert _row(r, "controller.radius.E1").status == UNCHECKED
    assert r.exit_status == 0 and r.unchecked


def test_unknown_scheme_has_no_condition_set():
    """Every built-in scheme names a condition set (its CONDITIONS); asking for the conditions of
    a name without one is a DesignError."""
    from pt_codegen.analysis.conditions import _conditions_function
    from pt_codegen.model.schemes import BUILTIN

    assert {m.NAME for m in BUILTIN} <= set(condition_sets())
    with pytest.raises(DesignError, match="no gain conditions"):
        _conditions_function("nope")


# --- CLI ---------------------------------------------------------------------------------------

def _cli(capsys, *args: str) -> tuple[int, str, str]:
    """Run the CLI in this process (the derivations' caches are shared): (exit status, out, err)."""
    from pt_codegen.cli import main

    capsys.readouterr()
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.long
def test_cli_exit_codes_and_markdown(tmp_path, capsys):
    """`pt-codegen conditions`: exit 1 for sim-a (the sliding-loop row fails, named in the
    output), 0 for a design file setting k0 = 1e4, 2 for an unknown preset; --markdown writes a
    file with LaTeX math and the same verdict."""
    rc, out, _ = _cli(capsys, "conditions", "pteso_ptsmc", "--preset", "sim-a", "--controller", "explicit",
                      "--markdown", str(tmp_path / "a.md"))
    assert rc == 1 and "sampled.sliding_loop" in out
    md = (tmp_path / "a.md").read_text()
    assert "$" in md and r"\Gamma_{2}" in md and "sampled.sliding_loop" in md
    f = tmp_path / "k0.toml"
    f.write_text("[controller]\nk0 = 1.0e4\n")
    rc, out, _ = _cli(capsys, "conditions", "pteso_ptsmc", "--preset", "sim-a", "--design-file", str(f))
    assert rc == 0, out[-2000:]
    assert "every checkable condition holds" in out
    rc, _, err = _cli(capsys, "conditions", "pteso_ptsmc", "--preset", "nope")
    assert rc == 2 and "unknown preset" in err


def test_generate_warns_and_strict_refuses(tmp_path, capsys):
    """`generate` writes sim-a with a warning naming the failing sliding-loop condition; with
    --strict it exits 1 and writes nothing; a design with l1*l2 < l3 is refused with the
    Routh-Hurwitz condition named."""
    rc, _, err = _cli(capsys, "generate", "pteso_ptsmc", "--preset", "sim-a", "--controller", "explicit", "--out", str(tmp_path / "g"))
    assert rc == 0 and "warning: gain condition fails: sampled sliding loop" in err
    assert (tmp_path / "g" / "pteso_ptsmc_sim_a" / "manifest.json").is_file()
    rc, _, err = _cli(capsys, "generate", "pteso_ptsmc", "--preset", "sim-a", "--controller", "explicit", "--out", str(tmp_path / "s"), "--strict")
    assert rc == 1 and "not generating (--strict)" in err
    assert not (tmp_path / "s").exists()
    f = tmp_path / "rh.toml"
    f.write_text("[observer]\nl3 = 500.0\n[design]\ndiscretization = \"rk4\"\n")
    rc, _, err = _cli(capsys, "generate", "pteso_ptsmc", "--design-file", str(f), "--out", str(tmp_path / "r"), "--strict")
    assert rc == 1 and "Routh-Hurwitz" in err and "l1*l2 > l3" in err


def test_report_text_is_deterministic():
    """Rendering the same report twice gives the same text and Markdown (no dates, paths)."""
    a, b = check_design(_design(), full=False), check_design(_design(), full=False)
    assert text(a) == text(b) and markdown(a) == markdown(b)
    assert "/tmp" not in markdown(a) and "20" + "26" not in markdown(a)


def _committed_reports() -> list[tuple[str, str]]:
    """(scheme, preset) of every committed docs/conditions/<scheme>_<preset>.md (read from the
    folder, not listed here), each a registered scheme's preset."""
    from pt_codegen.design.design import preset_names
    from pt_codegen.model.schemes import SCHEMES

    out = []
    for path in sorted((ROOT / "docs" / "conditions").glob("*_*.md")):
        scheme = max((n for n in SCHEMES if path.stem.startswith(n + "_")), key=len)
        preset = path.stem[len(scheme) + 1:]
        assert preset in preset_names(scheme), path
        out.append((scheme, preset))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("scheme, preset", _committed_reports())
def test_committed_docs_are_current(scheme, preset, tmp_path, capsys):
    """docs/conditions/<scheme>_<preset>.md equals what `pt-codegen conditions --from-simulation
    both --markdown` writes now (byte for byte): the committed reports come from this code."""
    out = tmp_path / f"{preset}.md"
    _cli(capsys, "conditions", scheme, "--preset", preset, "--from-simulation", "both", "--markdown", str(out))
    assert out.read_text() == (ROOT / "docs" / "conditions" / f"{scheme}_{preset}.md").read_text()
