"""The baselines discretized as carefully as the proposed scheme: the SPTESO's zoh observer
(exact ZOH before T1, implicit finite-time phase after) and the implicit (projection) reaching
laws of PTNSMC (40) and CSMC (43).

Each test names the defect it would catch."""
from __future__ import annotations

import math
from pathlib import Path

import mpmath
import numpy as np
import pytest
import sympy as sp

from pt_codegen.design.design import load_design
from pt_codegen.codegen.emit import generate
from pt_codegen.ir.statements import LetBuilder
from pt_codegen.model.schemes import fteso_csmc, projection, spteso_ptnsmc, spteso_zoh
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import CStepper, PyStepper
from pt_codegen.model.zoh import zoh_data

from pt_codegen.analysis.conditions.baseline_smc import inline


def _sym(n: str) -> sp.Symbol:
    return sp.Symbol(n, real=True)


SIGNALS = [_sym(n) for n in ("y", "x2", "dhat", "xd", "xd_dot", "xd_ddot")]


PHI = [[_sym(f"Phi_{i}{j}") for j in (1, 2, 3)] for i in (1, 2, 3)]
BD = [_sym(f"Bd_{i}") for i in (1, 2, 3)]


def _law(scheme, implicit: bool) -> dict[str, sp.Expr]:
    lb = LetBuilder()
    model = projection.Model(PHI, BD, projection.TS, _sym("t") + projection.TS) if implicit else None
    scheme.controller(lb, scheme.symbols(), _sym("t"), *SIGNALS, implicit=model)
    return inline(lb.body)


@pytest.mark.slow
@pytest.mark.parametrize("scheme", [spteso_ptnsmc, fteso_csmc])
def test_implicit_statements_equal_the_projection_law(scheme) -> None:
    """The inlined statements of the implicit law equal the law stated here by hand: e2 as the
    held sample's mean, e2 + c with c = Ts^2/12*(a0*x2 + a1*xd''); delta = s - s_pred, held to
    |delta_in| <= Ts*b; sigma = clamp((s + delta_in)/(Ts*b), -1, 1), s+ = (s + delta_in -
    Ts*b*sigma)/(1 + Ts*a) (PTNSMC: a = k3*Theta(t_k), b = k4; CSMC: a = k5, b = k6); target s+ -
    delta; and u such that the surface at t_k+1 of the ZOH prediction Phi*(y, x2, d_hat) + Bd*u
    against x_d(t_k+1) (Taylor, x_d'' held), e2 biased by c, is the target; the next s_pred is
    that prediction with the applied u.  Catches a wrong coefficient, a wrong threshold, a term
    left explicit, a wrong prediction, a missing or wrongly held emulation, or a missing bias."""
    P = scheme.symbols()
    ts = projection.TS
    ex, im = _law(scheme, False), _law(scheme, True)
    y, x2, dhat, xd, xd_dot, xd_ddot = SIGNALS
    c = ts**2 / 12 * (P.a0 * x2 + P.a1 * xd_ddot)
    s = ex["s"] + c
    if scheme is spteso_ptnsmc:
        a, b = P.k3 * ex["Theta"], P.k4
        cp_next = P.cp * im["Theta_next"]
    else:
        a, b = P.k5, P.k6
        cp_next = P.cc
    delta = s - _sym("s_pred")
    d_in = sp.Max(-ts * b, sp.Min(ts * b, delta))
    sigma = sp.Max(-1, sp.Min(1, (s + d_in) / (ts * b)))
    splus = (s + d_in - ts * b * sigma) / (1 + ts * a)
    u = sp.Symbol("u_")
    x_next = [sum(PHI[i][j] * v for j, v in enumerate((y, x2, dhat))) + BD[i] * u for i in range(2)]
    e1n = x_next[0] - (xd + ts * xd_dot + ts**2 / 2 * xd_ddot)
    e2n = x_next[1] - (xd_dot + ts * xd_ddot) + c
    target = sp.Symbol("target_")
    (want,) = sp.solve(sp.Eq(e2n + cp_next * e1n, target), u)  # linear in u: solve, then put the target in
    want = want.xreplace({target: splus - delta})
    # numerically at random points (every regime of the clamps): the inlined expressions are large
    # (Piecewise Theta, Max/Min), symbolic simplification is too slow for the default suite
    rng = np.random.default_rng(3)
    syms = sorted((im["u_raw"].free_symbols | want.free_symbols | im["s_next"].free_symbols) - {u}, key=str)
    f = sp.lambdify(syms, [im["u_raw"], want, im["s_next"], splus], modules="math")
    for k in range(60):
        vals = {x: float(rng.uniform(0.5, 2.0)) for x in syms}
        vals[_sym("t")] = 0.05 * rng.uniform(0.0, 1.0)
        vals[sp.Symbol("Ts", real=True)] = 1e-4
        if k % 2:  # large |s|: the clamp saturates
            vals[_sym("y")] = 50.0 * rng.uniform(-1, 1)
        if k % 3 == 1:  # a miss beyond the hold, either sign
            vals[_sym("s_pred")] = 1e5 * rng.uniform(-1, 1)
        got_u, want_u, got_s, want_s = f(*[vals[x] for x in syms])
        assert got_u == pytest.approx(want_u, rel=1e-9, abs=1e-12)
        assert got_s == pytest.approx(want_s, rel=1e-9, abs=1e-12)


def test_reaching_law_must_be_linear() -> None:
    """A law whose reaching term is not linear in s and sign(s) is refused (the closed form
    would not be the backward-Euler solution)."""
    s, e2, b0 = _sym("s"), _sym("e2"), _sym("b0")
    with pytest.raises(ValueError, match="not linear"):
        projection.reaching_law(lambda r: (-r**2 - sp.sign(r)) / b0, e2 + s, e2, b0)


@pytest.mark.parametrize("a,b", [(20.0, 1e6), (20.0 * 1000, 2e6), (100.0, 2e6)])
def test_projection_solves_the_backward_euler_inclusion(a: float, b: float) -> None:
    """For s over 24 decades, s+ = s + Ts*(-a*s+ - b*sigma) with sigma in Sign(s+) (sigma =
    sign(s+) when s+ != 0, |sigma| <= 1 when s+ = 0), from the derived closed form."""
    ts = 1e-4
    S = sp.Symbol("s_", real=True)
    splus, sigma0 = projection.step_solution(sp.Float(a), sp.Float(b), S, sp.Float(ts))
    f_sig = sp.lambdify(S, sp.Max(-1, sp.Min(1, sigma0)))
    f_sp = sp.lambdify((S, projection._SIGMA), splus)
    for mag in np.logspace(-12, 12, 97):
        for s in (mag, -mag):
            sig = f_sig(s)
            sp_ = f_sp(s, sig)
            assert sp_ == pytest.approx(s + ts * (-a * sp_ - b * sig), rel=1e-12, abs=1e-12 * abs(s))
            if abs(sp_) > 1e-12 * abs(s):
                assert sig == math.copysign(1.0, sp_)
            else:
                assert abs(sig) <= 1.0


# --- the SPTESO's zoh observer --------------------------------------------------------------

def _zoh(design):
    return zoh_data(design.param("a0"), design.param("a1"), design.param("b0"), design.Ts,
                    [1.0, design.param("phi1"), design.param("phi2"), design.param("phi3")])


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_equivalent_regime_is_deadbeat(preset: str) -> None:
    """While w = 0 (the sign term at its equivalent value) the error map is Phi*(I - k*C) with k
    the set-valued column of D, normalised to k1 = 1: its spectral radius is ~1e-5 (deadbeat).
    Gamma's own column (the correction held over the sample, the first attempt) gives 3.5: the
    period-2 chattering this direction removes."""
    d = load_design("spteso_ptnsmc", preset)
    z = _zoh(d)
    phi, gam, ack = np.array(z.phi), np.array(z.gam), np.array(z.ack)
    C = np.array([1.0, 0.0, 0.0])
    rad = lambda k: max(abs(np.linalg.eigvals(phi @ (np.eye(3) - np.outer(k / k[0], C))))) # noqa: E731
    assert rad(ack[1]) < 1e-3
    assert rad(gam[:, 2]) > 1.5


def _cubic_root(c1: float, c2: float, r: float) -> float:
    with mpmath.workdps(50):
        roots = mpmath.polyroots([1, c1, c2, -r], maxsteps=200, extraprec=200)
        return float(max(mpmath.re(x) for x in roots if abs(mpmath.im(x)) < 1e-30))


@pytest.mark.parametrize("preset", ["sim-a", "sim-b", "exp"])
def test_newton_on_the_cubic_is_accurate(preset: str) -> None:
    """The fixed Newton steps of the generated statements (lambdified from the same expressions)
    reach the cubic's positive root to 2e-15 relative (a few ulp), for |R| - c over 1e-15..1e3 um, with the
    preset's coefficients.  Fewer steps (planted: 2) miss it."""
    d = load_design("spteso_ptnsmc", preset)
    z = _zoh(d)
    c1, c2 = z.gam[0][0] * d.param("zeta1"), z.gam[0][1] * d.param("zeta2")
    q = sp.Symbol("q", positive=True)
    r = sp.Symbol("r", positive=True)
    cubic = q**3 + c1 * q**2 + c2 * q

    start = sp.lambdify(r, sp.Min(r ** sp.Rational(1, 3), sp.sqrt(r / c1), r / c2))
    step = sp.lambdify((q, r), q - (cubic - r) / sp.diff(cubic, q))  # one Newton step, applied n times

    def newton(n: int):
        def solve(rv: float) -> float:
            x = start(rv)
            for _ in range(n):
                x = step(x, rv)
            return x
        return solve

    full, short = newton(spteso_zoh.NEWTON_ITERATIONS), newton(2)
    worst_full = worst_short = 0.0
    for rv in np.logspace(-15, 3, 73):
        want = _cubic_root(c1, c2, float(rv))
        worst_full = max(worst_full, abs(full(rv) - want) / want)
        worst_short = max(worst_short, abs(short(rv) - want) / want)
    print(f"\nworst relative error: {spteso_zoh.NEWTON_ITERATIONS} steps {worst_full:.3g}, 2 steps {worst_short:.3g}")
    assert worst_full < 2e-15
    assert worst_short > 1e-6


def _inclusion_solution(R: float, d11: float, d12: float, c: float) -> tuple[float, float]:
    """(w, sigma) solving w + d11*[w]^(2/3) + d12*[w]^(1/3) + c*Sign(w) in R, independently of
    the generated statements: w = 0 and sigma = R/c when |R| <= c, else the cubic's root (mpmath)."""
    if abs(R) <= c:
        return 0.0, R / c
    q = _cubic_root(d11, d12, abs(R) - c)
    return math.copysign(q**3, R), math.copysign(1.0, R)


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_generated_finite_time_step_solves_the_inclusion(preset: str, tmp_path: Path) -> None:
    """After T1, the generated C and Python steps' next state equals Phi*(xh + D*K(w)) + Bd*u with
    (w, sigma) solved here independently: w + D11*zeta1*[w]^(2/3) + D12*zeta2*[w]^(1/3) +
    c*Sign(w) in R, c = D13*zeta3 (w = 0 and sigma = R/c for |R| <= c: the projection; the
    cubic's root otherwise), D's columns Gamma's and the deadbeat direction.  To 1e-12 of each
    state's scale.  C and Python agree exactly."""
    d = load_design("spteso_ptnsmc", preset)
    gen = generate(d, tmp_path)
    z = _zoh(d)
    phi, bd, gam, ack = np.array(z.phi), np.array(z.bd), np.array(z.gam), np.array(z.ack)
    k = ack[1]
    D = np.column_stack([gam[:, 0], gam[:, 1], gam[2, 2] * k / k[2]])
    zeta = np.array([d.param("zeta1"), d.param("zeta2"), d.param("zeta3")])
    c = D[0, 2] * zeta[2]
    tick = round(max(d.param("T1"), d.param("T2")) / d.Ts) + 1
    for R in (0.3 * c, -0.9 * c, 2 * c, -50.0 * c, 1e-3, -2.0, 30.0):
        outs = []
        xh = np.array([10.0 - R, 1.0, 2e5])
        for st in (CStepper(gen), PyStepper(gen)):
            st.reset()
            st.set_state({"tick": tick, "xh1": xh[0], "xh2": xh[1], "xh3": xh[2]})
            inp = {"y": 10.0, "xd": 10.0, "xd_dot": 0.0, "xd_ddot": 0.0}
            if d.velocity == "measured":
                inp["v"] = 0.0
            status, out = st.step(inp)
            assert status == 0
            outs.append(np.array([st.state()[n] for n in ("xh1", "xh2", "xh3")]))
        assert np.array_equal(outs[0], outs[1])
        w, sigma = _inclusion_solution(R, D[0, 0] * zeta[0], D[0, 1] * zeta[1], c)
        cb = math.copysign(abs(w) ** (1 / 3), w)
        g = np.array([zeta[0] * cb * abs(cb), zeta[1] * cb, zeta[2] * sigma])
        want = phi @ (xh + D @ g) + bd * out["u"]
        scale = np.abs(phi) @ (np.abs(xh) + np.abs(D) @ np.abs(g)) + np.abs(bd * out["u"])
        assert np.all(np.abs(outs[0] - want) <= 1e-12 * scale), (R, outs[0], want)


@pytest.mark.parametrize("preset", ["sim-a", "sim-b", "exp"])
def test_sampled_spteso_stays_bounded_at_10khz(preset: str) -> None:
    """With the paper's gains at 10 kHz the zoh SPTESO (implicit PTNSMC) stays bounded in closed
    loop from both initial states: finite everywhere, max |d - d_hat| after T1 below 1e5 (the
    rk4 design reaches 1e17: test_baselines.test_sampled_spteso_sim_a_diverges_where_rk4_loses_stability)."""
    d = load_design("spteso_ptnsmc", preset)
    x0s = [(5.0, 0.0), (20.0, 0.0)] if preset != "exp" else [(0.0, 0.0)]
    for x0 in x0s:
        r = simulate_sampled(d, x0)
        assert all(np.all(np.isfinite(v)) for v in (r.x1, r.u, r.dhat))
        assert r.metrics["max_abs_dtilde_after_T1"] < 1e5, (x0, r.metrics)
        print(f"\n{d.name} x0={x0}: max|d-dhat| after T1 {r.metrics['max_abs_dtilde_after_T1']:.3g}, "
              f"max|e1| after T2 {r.metrics['max_abs_e1_after_T2']:.3g}")


@pytest.mark.parametrize("scheme, preset, law", [
    ("pteso_ptsmc", "sim-a", "the sampled-data law"),
    ("spteso_ptnsmc", "sim-a", "discretized as a projection"),
    ("fteso_csmc", "exp", "discretized as a projection"),
])
def test_header_names_the_implicit_law_the_step_uses(scheme: str, preset: str, law: str) -> None:
    """The header's controller line names the law actually generated: the baselines' projection
    law is not described as the sampled-data law (a defect the merge of the two laws' shared
    state once produced: '0 Newton steps' in the baselines' headers)."""
    from pt_codegen.lowering.discretize import build_step

    notes = build_step(load_design(scheme, preset)).header_notes
    controller = [n for n in notes if n.startswith("Controller: implicit")]
    assert len(controller) == 1 and law in controller[0], controller
