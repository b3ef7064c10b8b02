"""The two baseline schemes (SPTESO-PTNSMC (38)-(41), FTESO-CSMC (42)-(43)): symbolic checks,
the committed generated code (fresh, strict compile, back to back), the singular gains near
their T, the signed powers at zero, and closed-loop runs of every baseline preset.

Run ``pytest -s`` to see the measured figures printed by the simulation tests.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from pt_codegen.backends.casadi import bare_state, step_function
from pt_codegen.toolchain.build import STRICT_FLAGS, compile_object, find_compiler, CompilerMissing
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.codegen.emit import generate
from pt_codegen.model.plant import plant_rhs
from pt_codegen.model.schemes import fteso_csmc, get_scheme, spteso_ptnsmc
from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled
from pt_codegen.core.spec import DesignError
from pt_codegen.toolchain.steppers import CStepper, PyStepper
from pt_codegen.model.timevarying import inverse_time, switch
from pt_codegen.verify.backtoback import verify

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
#: The committed folders: (scheme, preset) -> folder name.
COMMITTED = {
    ("spteso_ptnsmc", "sim-a"): "spteso_ptnsmc_sim_a",
    ("spteso_ptnsmc", "exp"): "spteso_ptnsmc_exp",
    ("fteso_csmc", "exp"): "fteso_csmc_exp",
    ("pteso_ptsmc", "exp"): "pteso_ptsmc_exp",
}
BASELINE_PRESETS = [("spteso_ptnsmc", "sim-a"), ("spteso_ptnsmc", "sim-b"), ("spteso_ptnsmc", "exp"), ("fteso_csmc", "exp")]


def _steppers(design, tmp_path: Path) -> tuple[CStepper, PyStepper]:
    """Generate ``design`` into a fresh folder and load its C and Python reference."""
    gen = generate(design, tmp_path)
    return CStepper(gen), PyStepper(gen)


def _inputs(y: float, v: float | None = 0.0) -> dict[str, float]:
    inp = {"y": y, "xd": 10.0, "xd_dot": 0.0, "xd_ddot": 0.0}
    if v is not None:
        inp["v"] = v
    return inp


# --- designs ------------------------------------------------------------------------------

@pytest.mark.parametrize("scheme,preset", BASELINE_PRESETS)
def test_presets_load_and_refuse_zoh(scheme: str, preset: str) -> None:
    """Every baseline preset validates.  The FTESO (nonlinear in xh at all times) refuses zoh
    with a message naming the key and the allowed values, at the design and at build_step; the
    SPTESO's presets take zoh, and zoh refuses exponents other than Levant's (2/3, 1/3, 0)."""
    d = load_design(scheme, preset)
    assert d.discretization in get_scheme(scheme).DISCRETIZATIONS
    if scheme == "spteso_ptnsmc":
        assert d.discretization == "zoh" and d.controller == "implicit"
        with pytest.raises(DesignError, match=r"observer.alpha1.*must be 2/3 with design.discretization = 'zoh'"):
            d.with_values(observer__alpha1=0.6)
        assert d.with_values(observer__alpha1=0.6, design__discretization="rk4").param("alpha1") == 0.6
        return
    with pytest.raises(DesignError, match=r"design.discretization.*allowed: 'euler', 'rk4'"):
        d.with_values(design__discretization="zoh")
    with pytest.raises(ValueError, match="does not support discretization 'zoh'"):
        build_step(d, "zoh")


def test_fteso_step_has_no_sample_counter() -> None:
    """FTESO-CSMC has no time-varying gain: no tick in the state and no horizon (its implicit
    law's d~ emulation tells the first sample by a flag instead; the explicit law keeps no
    more than the observer and u_prev); SPTESO keeps its counter, stopping at max(T1, T2)."""
    prog = build_step(load_design("fteso_csmc", "exp"))
    assert [f.name for f in bare_state(prog)] == ["xh1", "xh2", "xh3", "u_prev", "s_pred", "primed"]
    prog = build_step(load_design("fteso_csmc", "exp").with_values(design__controller="explicit"))
    assert [f.name for f in bare_state(prog)] == ["xh1", "xh2", "xh3", "u_prev"]
    assert prog.tick is None and prog.time_horizon is None
    prog = build_step(load_design("spteso_ptnsmc", "sim-a"))
    assert "tick" in [f.name for f in prog.state] and prog.time_horizon is not None


# --- symbolic: the control laws are the reaching laws they claim ----------------------------

def test_ptnsmc_law_gives_its_reaching_law() -> None:
    """With u of (40) in the model (2), s_p' = -k3*Theta*s_p - k4*sign(s_p) + (d - d_hat):
    s_p is differentiated symbolically from its definition over Theta(t), e1(t), x(t)."""
    P = spteso_ptnsmc.symbols()
    t = sp.Symbol("t", real=True)
    Th, e1f, s = spteso_ptnsmc.surface_functions(P, t)
    x1, x2, xd, d, dhat, dTh = sp.symbols("x1 x2 xd d dhat dTh", real=True)
    xd_f = sp.Function("xd")(t)
    x1_f = sp.Function("x1")(t)
    s_t = s.subs(e1f, x1_f - xd_f).doit()
    ds = sp.diff(s_t, t)
    e1, e2 = x1 - xd, x2 - sp.Symbol("xd_dot", real=True)
    u = spteso_ptnsmc.control_law(P, x1, x2, dhat, sp.Symbol("xd_ddot", real=True), e1, e2,
                                  sp.Symbol("s_p", real=True), Th, dTh)
    x1dot, x2dot = plant_rhs(x1, x2, u, d, P.a0, P.a1, P.b0)
    subs = {
        sp.Derivative(x1_f, (t, 2)): x2dot, sp.Derivative(x1_f, t): x1dot,
        sp.Derivative(xd_f, (t, 2)): sp.Symbol("xd_ddot", real=True), sp.Derivative(xd_f, t): sp.Symbol("xd_dot", real=True),
        sp.Derivative(Th, t): dTh, x1_f: x1, xd_f: xd,
    }
    lhs = ds.subs(subs)
    s_p = sp.Symbol("s_p", real=True)
    rhs = -P.k3 * Th * s_p - P.k4 * sp.sign(s_p) + d - dhat
    # s_p in u is the same quantity as s: substitute its definition to compare.
    s_value = s_t.subs(subs)
    assert sp.simplify((lhs - rhs).subs(s_p, s_value)) == 0


def test_csmc_law_gives_its_reaching_law() -> None:
    """With u of (43) in the model (2), s_c' = -k5*s_c - k6*sign(s_c) + (d - d_hat), where
    s_c = e2 + cc*e1 and s_c' is formed from e1' = e2, e2' = x2' - xd''."""
    P = fteso_csmc.symbols()
    x1, x2, xd, xd_dot, xd_ddot, d, dhat, s_c = sp.symbols("x1 x2 xd xd_dot xd_ddot d dhat s_c", real=True)
    e1, e2 = x1 - xd, x2 - xd_dot
    u = fteso_csmc.control_law(P, x1, x2, dhat, xd_ddot, e2, s_c)
    _, x2dot = plant_rhs(x1, x2, u, d, P.a0, P.a1, P.b0)
    ds = (x2dot - xd_ddot) + P.cc * e2
    rhs = -P.k5 * s_c - P.k6 * sp.sign(s_c) + d - dhat
    assert sp.expand(ds - rhs) == 0
    assert fteso_csmc.sliding_variable(P, e1, e2) == e2 + P.cc * e1


# --- the singular gains near their T --------------------------------------------------------

def test_inverse_time_near_and_at_T() -> None:
    """theta(t) of (39) with its cap, evaluated in double: the paper's T/(T - t) one and a half
    samples before T; the cap (not ~1e16) one ulp below T; exactly 1 at and after T; never
    inf or NaN.  Lambda switches at T.  Compared exactly: each value is one IEEE division or
    a constant."""
    t, T, cap = sp.symbols("t T cap", real=True)
    f = sp.lambdify((t, T, cap), inverse_time(t, T, cap), modules="math")
    lam = sp.lambdify((t, T), switch(t, T), modules="math")
    T1, ts = 0.01, 1e-4
    c = 2 * T1 / ts
    t_last = T1 - ts  # the last sample before T1: ~100, the cap is not reached
    assert f(t_last, T1, c) == T1 / (T1 - t_last)
    # The last RK4 half-step: T/(T - t) is the cap value itself (up to the rounding of t).
    assert f(T1 - ts / 2, T1, c) == pytest.approx(c, rel=1e-12)
    below = math.nextafter(T1, 0.0)
    assert T1 / (T1 - below) > 1e15  # what the uncapped function would give there
    assert f(below, T1, c) == c and lam(below, T1) == 1
    assert f(T1, T1, c) == 1 and lam(T1, T1) == 0
    assert f(T1 + ts, T1, c) == 1 and lam(T1 + ts, T1) == 0
    grid = np.concatenate([np.linspace(0.0, 2 * T1, 2001), [math.nextafter(T1, 0.0), math.nextafter(T1, 1.0)]])
    values = [f(float(x), T1, c) for x in grid]
    assert all(math.isfinite(v) and 1.0 <= v <= c for v in values)


def test_generated_gains_at_the_last_samples(tmp_path: Path) -> None:
    """The generated step (C and Python) reports theta(t_k), Theta(t_k) on the sample grid:
    T/(T - t_k) one sample before T (T/Ts = 100 and 1000 for sim-a), 1 at and after T, and
    finite everywhere; C and Python agree exactly (same division, same comparisons)."""
    d = load_design("spteso_ptnsmc", "sim-a")
    c, py = _steppers(d, tmp_path)
    T1, T2, ts = d.param("T1"), d.param("T2"), d.Ts
    for tick in (round(T1 / ts) - 1, round(T1 / ts), round(T1 / ts) + 1, round(T2 / ts) - 1, round(T2 / ts)):
        outs = []
        for s in (c, py):
            s.reset()
            s.set_state({"tick": tick, "xh1": 10.0})
            status, out = s.step(_inputs(10.0))
            assert status == 0
            outs.append(out)
        assert outs[0] == outs[1]
        tk = tick * ts
        want_theta = T1 / (T1 - tk) if tk < T1 else 1.0
        want_Theta = T2 / (T2 - tk) if tk < T2 else 1.0
        assert outs[0]["theta"] == pytest.approx(want_theta, rel=1e-12)
        assert outs[0]["Theta"] == pytest.approx(want_Theta, rel=1e-12)
        assert all(math.isfinite(v) for v in outs[0].values())


@pytest.mark.long
def test_rk4_end_stage_rounding_below_T_is_capped(tmp_path: Path) -> None:
    """With T1 = 0.0099 and Ts = 1e-4, the RK4 end-stage time 98*Ts + Ts rounds to a double
    just below T1, where T1/(T1 - t) is ~6e15 and theta^3*phi3 ~1e56.  Reference: the same
    last step before T1 on an exact grid (T1 = 0.01, tick 99: the end stage lands on T1).
    With the cap theta_max = 2*T1/Ts the rounded case stays within a factor 100 of the
    reference's |xh3| (it differs only in that stage: Lambda = 1, theta = cap instead of
    Lambda = 0); with the cap lifted (1e30) it is more than 1e30 times larger.  No inf or NaN;
    C and Python agree exactly."""
    ts = 1e-4
    cases = {  # label: (T1, theta_max, tick)
        "reference": (0.01, 2 * 0.01 / ts, 99),
        "capped": (0.0099, 2 * 0.0099 / ts, 98),
        "uncapped": (0.0099, 1e30, 98),  # the largest a design may hold: no cap at ~6e15
    }
    assert 98 * ts + ts < 0.0099 <= 99 * ts, "precondition: the end stage rounds below T1, the grid does not"
    assert 99 * ts + ts == 0.01, "precondition: the reference's end stage is exactly T1"
    results = {}
    for label, (T1, cap, tick) in cases.items():
        d = load_design("spteso_ptnsmc", "sim-a").with_values(
            observer__T1=T1, observer__theta_max=cap, design__name=f"spteso_{label}", design__discretization="rk4")
        c, py = _steppers(d, tmp_path / label)
        nxt = []
        for s in (c, py):
            s.reset()
            s.set_state({"tick": tick, "xh1": 10.0 - 1e-3, "xh2": 0.0, "xh3": 0.0})
            status, _ = s.step(_inputs(10.0))
            assert status == 0
            nxt.append(s.state())
        assert nxt[0] == nxt[1]
        assert all(math.isfinite(v) for v in nxt[0].values())
        results[label] = abs(nxt[0]["xh3"])
    assert results["capped"] < 100 * results["reference"]
    assert results["uncapped"] > 1e30 * results["reference"]


# --- signed powers at zero ------------------------------------------------------------------

def _phase2_step(stepper, design, xt1: float, xh2: float = 0.0, xh3: float = 0.0):
    """One step after max(T1, T2) from y = 0, xh1 = -xt1 (so y - xh1 is xt1 exactly)."""
    stepper.reset()
    state = {"xh1": -xt1, "xh2": xh2, "xh3": xh3}
    if "tick" in stepper.state():
        state["tick"] = round(max(design.param("T1"), design.param("T2")) / design.Ts) + 1
    stepper.set_state(state)
    status, out = stepper.step(_inputs(0.0, 0.0 if design.velocity == "measured" else None))
    assert status == 0
    return stepper.state(), out


@pytest.mark.parametrize("scheme,preset", [("spteso_ptnsmc", "sim-a"), ("fteso_csmc", "exp")])
def test_signed_power_at_zero(scheme: str, preset: str, tmp_path: Path) -> None:
    """Forward Euler, after T1 (finite-time terms only): with innovation exactly 0 every
    [xt1]^alpha term is 0, so xh3 does not move and xh1 moves by Ts*xh2 only, exactly (no NaN
    from pow(0, alpha), 0^0 = 1 times sign(0) = 0).  For SPTESO, alpha3 = 0 makes the xh3 term
    zeta3*sign(xt1): the same increment Ts*zeta3 for xt1 = 1e-300 and 1e3, opposite for
    negative xt1 (to 1e-15 relative: a product of the same factors).  C, Python and CasADi
    agree."""
    d = load_design(scheme, preset).with_values(design__discretization="euler", design__name=f"{scheme}_euler")
    c, py = _steppers(d, tmp_path)
    ts = d.Ts
    for s in (c, py):
        st, _ = _phase2_step(s, d, 0.0, xh2=3.0, xh3=5.0)
        assert st["xh3"] == 5.0
        assert st["xh1"] == ts * 3.0
    f = step_function(build_step(d))
    prog = build_step(d)
    vec = {"xh1": 0.0, "xh2": 3.0, "xh3": 5.0, "u_prev": 0.0, "s_pred": 0.0, "primed": 0.0, "tick": round(max(
        d.param("T1"), d.param("T2")) / ts) + 1 if scheme == "spteso_ptnsmc" else 0}
    params = [py.params.__dict__[p.name] for p in prog.params]
    _, nxt = f([vec[x.name] for x in bare_state(prog)], params, [_inputs(0.0, 0.0)[x.name] for x in prog.inputs])
    nxt = dict(zip([x.name for x in bare_state(prog)], np.array(nxt).ravel()))
    assert nxt["xh3"] == 5.0 and math.isfinite(nxt["xh1"])
    if scheme == "spteso_ptnsmc":
        zeta3 = d.param("zeta3")
        for s in (c, py):
            for xt1 in (1e-300, 5e-324, 1e3):
                st, _ = _phase2_step(s, d, xt1)
                assert st["xh3"] == pytest.approx(ts * zeta3, rel=1e-15)
                st, _ = _phase2_step(s, d, -xt1)
                assert st["xh3"] == pytest.approx(-ts * zeta3, rel=1e-15)


def test_printers_signed_power() -> None:
    """[x]^alpha lowers to the libm pow of fabs times a three-way sign, printed alike in both
    languages (no integer-power expansion for a symbolic or non-integer exponent), and
    alpha = 0 folds to the sign alone."""
    from pt_codegen.model.schemes.common import sig
    from printing_helpers import print_both

    x, a = sp.symbols("x alpha", real=True)
    c, py = print_both(sig(x, a), ["x", "alpha"])
    assert "pow(fabs(x), alpha)" in c and "((x > 0.0) ? (1.0) : (((x < 0.0) ? (-1.0) : (0.0))))" in c
    assert "_pow(math.fabs(x), alpha)" in py and "(1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0))" in py
    assert "pow(fabs(x), 0.6)" in print_both(sig(x, sp.Float(0.6)), ["x"])[0]
    assert sig(x, 0) == sp.sign(x)


def test_pow_bit_identical_c_python() -> None:
    """C's pow(fabs(x), alpha) and Python's math.pow(math.fabs(x), alpha) call the same libm:
    after T1 (the fractional-power phase) the committed SPTESO step gives the same bits in C and
    Python for innovations from 1e-300 to 1e6 of both signs."""
    gen = GENERATED / "spteso_ptnsmc_sim_a"
    c, py = CStepper(gen), PyStepper(gen)
    d = load_design("spteso_ptnsmc", "sim-a")
    for xt1 in [sgn * 10.0 ** e for e in range(-300, 7, 7) for sgn in (1, -1)]:
        a = _phase2_step(c, d, xt1, xh2=1.0, xh3=2.0)
        b = _phase2_step(py, d, xt1, xh2=1.0, xh3=2.0)
        assert a == b, xt1


# --- the committed generated code ----------------------------------------------------------

@pytest.mark.parametrize("key", list(COMMITTED))
def test_committed_generated_is_fresh(key: tuple[str, str], tmp_path: Path) -> None:
    """generated/<dir> is what `pt-codegen generate` writes for the preset, byte for byte (its
    header's predicted margins included; so the pteso_ptsmc folder also proves its output did
    not change with the generalisation)."""
    from pt_codegen.commands.generate import margin_notes, margin_summary

    d = load_design(*key)
    fresh = generate(d, tmp_path, notes=margin_notes(margin_summary(d)))
    folder = GENERATED / COMMITTED[key]
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in fresh.iterdir())
    for p in sorted(fresh.iterdir()):
        assert (folder / p.name).read_bytes() == p.read_bytes(), p.name


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@pytest.mark.parametrize("folder", sorted(COMMITTED.values()))
def test_strict_compile(folder: str, compiler: str, tmp_path: Path) -> None:
    """The committed C compiles without a single warning under -std=c99 -Wall -Wextra
    -Wpedantic -Werror -Wconversion -Wshadow (compile_object raises on any stderr output)."""
    try:
        find_compiler(compiler)
    except CompilerMissing as exc:
        pytest.skip(str(exc))
    assert {"-Werror", "-Wconversion", "-Wshadow", "-std=c99"} <= set(STRICT_FLAGS)
    compile_object(GENERATED / folder, tmp_path / "x.o", compiler)


# The default back-to-back run of these committed designs (gcc and CasADi, 10,000 closed-loop and
# 10,000 random-input steps, seed 0, the rejection paths and the manifest) is
# tests/test_verify.py::test_c_matches_python_reference[<folder>-gcc], the same verify() call with
# stricter assertions; it was run here a second time.


@pytest.mark.slow
@pytest.mark.parametrize("folder", sorted(COMMITTED.values()))
def test_verify_back_to_back_clang(folder: str) -> None:
    """As tests/test_verify.py::test_c_matches_python_reference[<folder>-gcc] (the same verify
    run), with clang and a different random seed."""
    try:
        find_compiler("clang")
    except CompilerMissing as exc:
        pytest.skip(str(exc))
    for r in verify(GENERATED / folder, steps=10_000, seed=7, compiler="clang"):
        assert r.ok, r.table()


# --- closed loop ----------------------------------------------------------------------------

def _finite(run) -> bool:
    return all(np.all(np.isfinite(getattr(run, n))) for n in ("x1", "x2", "u", "dhat"))


@pytest.mark.parametrize("scheme,preset", BASELINE_PRESETS)
def test_simulations_run(scheme: str, preset: str) -> None:
    """simulate_continuous (RK4, dt = 1e-6) and simulate_sampled (generated C at Ts) run for
    every baseline preset with finite signals and the full set of metrics.  In continuous time
    each design tracks: max |e1| after its t_ctrl below 0.2 um (1 % of the 20 um stroke)."""
    d = load_design(scheme, preset)
    cont = simulate_continuous(d, dt=1e-6)
    samp = simulate_sampled(d)
    for r in (cont, samp):
        assert _finite(r)
        assert set(r.metrics) >= {"max_abs_dtilde_after_T1", "max_abs_e1_after_T2", "u_total_variation"}
    assert cont.metrics["max_abs_e1_after_T2"] < 0.2
    print(f"\n{d.name}: continuous dt=1e-6: max|d-dhat| after t_obs = {cont.metrics['max_abs_dtilde_after_T1']:.3g}, "
          f"max|e1| after t_ctrl = {cont.metrics['max_abs_e1_after_T2']:.3g}; sampled {d.discretization} Ts={d.Ts:g}: "
          f"{samp.metrics['max_abs_dtilde_after_T1']:.3g}, {samp.metrics['max_abs_e1_after_T2']:.3g}")


def _rk4_stability_limit(design) -> float:
    """Largest theta for which RK4 over Ts keeps the SPTESO's linear phase-1 error dynamics
    (xt' = (A - L(theta) C) xt, L = (phi1 theta, phi2 theta^2, phi3 theta^3)) stable."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    if design.velocity == "estimated":
        A[1, 1] = -design.param("a1")

    def radius(theta: float) -> float:
        L = np.array([design.param("phi1") * theta, design.param("phi2") * theta**2, design.param("phi3") * theta**3])
        M = design.Ts * (A - np.outer(L, [1.0, 0.0, 0.0]))
        R = np.eye(3) + M + M @ M / 2 + M @ M @ M / 6 + M @ M @ M @ M / 24
        return float(max(abs(np.linalg.eigvals(R))))

    lo, hi = 1.0, 2 * design.param("T1") / design.Ts
    assert radius(lo) < 1 < radius(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) < 1 else (lo, mid)
    return lo


def test_sampled_spteso_sim_a_diverges_where_rk4_loses_stability() -> None:
    """Sampled at 10 kHz with the section 4.1 gains, the SPTESO (rk4, grid-exact theta) stays
    bounded while theta(t_k) is below the RK4 stability limit of its phase-1 error dynamics
    (theta* ~ 18, i.e. until t = T1*(1 - 1/theta*)), and has diverged (|d - d_hat| > 1e9) by
    T1: the last few samples before T1 alone break it.  Bounded means below 2e6, the size of
    the initial estimation error |d(0) - d_hat(0)| + max |d|."""
    d = load_design("spteso_ptnsmc", "sim-a").with_values(design__discretization="rk4", design__controller="explicit")
    theta_star = _rk4_stability_limit(d)
    t_star = d.param("T1") * (1 - 1 / theta_star)
    r = simulate_sampled(d, t_end=0.02)
    err = np.abs(r.d - r.dhat)
    assert np.max(err[r.t < t_star - d.Ts]) < 2e6
    assert np.max(err[(r.t >= t_star) & (r.t <= d.param("T1"))]) > 1e9
    print(f"\nRK4 stability limit theta* = {theta_star:.4g} (t* = {t_star:.5g} s); max|d-dhat| before t*: "
          f"{np.max(err[r.t < t_star - d.Ts]):.3g}, by T1: {np.max(err[r.t <= d.param('T1')]):.3g}")


@pytest.mark.slow
@pytest.mark.parametrize("dt", [1e-5, 1e-6, 2e-7])
def test_continuous_spteso_sim_a_step_dependence(dt: float) -> None:
    """The continuous-time SPTESO's max |d - d_hat| after T1 depends on the integration step
    (the zeta3*sign(xt1) term moves d_hat by ~zeta3*dt per step): it is finite and decreases
    as dt shrinks, from below 1e6 at 1e-5.  Printed for the report."""
    d = load_design("spteso_ptnsmc", "sim-a")
    r = simulate_continuous(d, dt=dt)
    assert _finite(r)
    m = r.metrics["max_abs_dtilde_after_T1"]
    print(f"\nspteso_ptnsmc sim-a continuous dt={dt:g}: max|d-dhat| after T1 = {m:.3g}, "
          f"max|e1| after T2 = {r.metrics['max_abs_e1_after_T2']:.3g}")
    assert m < 1e6 * (dt / 1e-5) ** 0.5
