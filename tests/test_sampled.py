"""The sampled-data law (design.controller = "implicit"): its statements against the symbolic
definitions, the Newton root's accuracy, its derived conditions, and the closed-loop targets of
issue 8 measured at 10 kHz (plant integrated between samples, command held)."""
from __future__ import annotations

import itertools

import mpmath
import numpy as np
import pytest
import sympy as sp

from pt_codegen.sim import metrics
from pt_codegen.analysis.conditions.implicit import implicit_loop
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.model.timevarying import gamma
from pt_codegen.ir.statements import LetBuilder
from pt_codegen.model.schemes import pteso_ptsmc as scheme
from pt_codegen.model.schemes import sampled_law
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.model.zoh import zoh_data

P = scheme.symbols()
NUM = {P.a0: sp.Rational("3.2066e6"), P.a1: 2372, P.b0: sp.Rational("5.255e7"), P.c1: 10, P.c2: 10, P.k0: 3000, P.k1: 20, P.k2: 10**6, P.mu2: sp.Rational(1, 100), P.T2: sp.Rational(1, 10)}
TS = sp.Rational(1, 10**4)


def _law_values(delay: int, tick: int, surface=None, options=(1, 1)) -> dict:
    """The implicit law's statements for sim-a's numbers, inlined and evaluated exactly at one
    sample (rationals; tanh kept symbolic until evaluated with mpmath at 50 digits); ``options``:
    (emulation, miss_gain) of the law (design.dtilde, design.miss_gain)."""
    data = zoh_data(3.2066e6, 2372.0, 5.255e7, float(TS), [1.0, 10.0, 40.0, 30.0])
    phi = [[sp.Rational(x) for x in row] for row in data.phi]
    bd = [sp.Rational(x) for x in data.bd]
    tick_s, Ts = sp.Symbol("tick", real=True), sp.Symbol("Ts", real=True)
    t = sp.Symbol("t", real=True)
    setup = sampled_law.Setup(phi=phi, bd=bd, Ts=Ts, time=lambda k: t if k == 0 else (tick_s + k) * Ts,
                              u_prev=sp.Symbol("u_prev", real=True), delay=delay, first=sp.Eq(tick_s, 0), iterations=4,
                              emulation=sp.Integer(options[0]), miss_gain=sp.nsimplify(options[1]),
                              d_rate=sp.Symbol("dhat_rate", real=True) if len(options) > 2 else sp.Integer(0))
    ins = dict(y=sp.Rational(3, 2), v=sp.Rational(-40), dhat=sp.Rational(12345), xd=sp.Rational(7, 5),
               xd_dot=sp.Rational(-41), xd_ddot=sp.Rational(250))
    sym = {k: sp.Symbol(k, real=True) for k in ins}
    lb = LetBuilder()
    law = sampled_law.implicit_controller(lb, P, scheme, setup, sym["y"], sym["v"], sym["dhat"], sym["xd"],
                                          sym["xd_dot"], sym["xd_ddot"])
    nxt = law.finish(lb, law.u_raw)
    env = {sym[k]: v for k, v in ins.items()} | {tick_s: tick, Ts: TS, t: tick * TS, sp.Symbol("u_prev", real=True): sp.Rational(1, 3),
                                                   sp.Symbol("s_pred", real=True): sp.Rational(1234),
                                                   sp.Symbol("dhat_rate", real=True): sp.Rational(options[2] if len(options) > 2 else 0)} | NUM
    vals = _evaluate(lb.body, {k: sp.Float(v, 50) if not isinstance(v, sp.Basic) or v.is_number else v for k, v in env.items()})
    ev = lambda e: mpmath.mpf(sp.N(sp.sympify(e).xreplace(vals), 50))  # noqa: E731
    return {"vals": vals, "ev": ev, "ins": ins, "phi": phi, "bd": bd, "law": law, "next": nxt, "env": env}


def _evaluate(body, env: dict) -> dict:
    """Every statement of ``body`` in order at 50 digits (the arm its condition selects)."""
    from pt_codegen.ir.statements import Branch

    env = dict(env)
    for st in body:
        if isinstance(st, Branch):
            env = _evaluate(st.then if bool(st.cond.xreplace(env)) else st.orelse, env)
        else:
            env[st.target] = sp.N(st.expr.xreplace(env), 50)
    return env


def _surface(at, e1, e2):
    """(25) from the scheme's own functions, at time ``at`` (Gamma2 of gamma.py, differentiated)."""
    t = sp.Symbol("t", real=True)
    G2f, e1f, _, _, s = scheme.surface_functions(P, t)
    G = gamma(t, P.T2, P.mu2)
    s = s.subs(sp.Derivative(e1f, t), e2).subs(sp.Derivative(G2f, t), sp.diff(G, t)).subs({G2f: G, e1f: e1})
    return s.subs(t, at)


#: (emulation, miss_gain[, d_hat']): emulate (issue 8's law), cancel (the default), shares of the
#: miss; a third entry: design.bias = dhat_rate with that d_hat' [um/s^3].
OPTIONS = [(1, 1), (0, 1), (1, 0.5), (0, 0.25), (0, 1, 31400000), (0, 0.4, -2000000)]


def _bias(v, xd_ddot, d_rate=0):
    """The held-sample velocity bias typed here as an independent oracle: -Ts^2/12 * e2'',
    e2'' = -a0*x2 - a1*x2' + d' along (2) with u held, x2' = xd''."""
    return -TS**2 / 12 * (-P.a0 * v - P.a1 * xd_ddot + d_rate)


@pytest.mark.parametrize("d_rate", [0, 31400000])
def test_velocity_bias_is_the_trapezoid_error(d_rate):
    """velocity_bias (derived from plant (2)) equals the oracle, d' = 0 and d' = d_hat'."""
    v, a = sp.Rational(-40), sp.Rational(250)
    got = sampled_law.velocity_bias(P, TS, v, a, sp.Integer(d_rate))
    assert sp.simplify(got - _bias(v, a, d_rate)) == 0


def test_velocity_bias_oracle_catches_a_dropped_rate(monkeypatch):
    """Planted defect: the d' term left out of velocity_bias -> the oracle check fails."""
    good = sampled_law.velocity_bias
    monkeypatch.setattr(sampled_law, "velocity_bias", lambda P_, Ts, x2, a, d_rate=0: good(P_, Ts, x2, a))
    with pytest.raises(AssertionError):
        test_velocity_bias_is_the_trapezoid_error(31400000)


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: f"emulation{o[0]}-miss{o[1]}")
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("tick", [300, 999, 2000])
def test_statements_equal_the_symbolic_law(delay, tick, options):
    """Inlined statements vs the definitions, exactly (50 digits): s at t_k is (25); the command
    makes the ZOH model's s at t0 + Ts equal the target; the target plus miss_gain times the miss
    solves backward Euler of (28) with emulation times the held miss as d~, to the Newton
    accuracy; with delay 1 the start is the prediction under u_prev."""
    r = _law_values(delay, tick, options=options)
    ev, ins, vals, env = r["ev"], r["ins"], r["vals"], r["env"]
    sym = lambda n: sp.Symbol(n, real=True)  # noqa: E731
    rate = options[2] if len(options) > 2 else 0
    bias = _bias(ins["v"], ins["xd_ddot"], rate).xreplace(NUM)
    s_k = _surface(tick * TS, ins["y"] - ins["xd"], ins["v"] - ins["xd_dot"] + bias).xreplace(NUM)
    assert abs(ev(vals[sym("s")]) - ev(s_k)) <= 1e-30 * abs(ev(s_k))
    n = delay + 1
    x = [ins["y"], ins["v"], ins["dhat"]]
    if delay:
        x = [sum(r["phi"][i][j] * x[j] for j in range(3)) + r["bd"][i] * env[sym("u_prev")] for i in range(2)] + [ins["dhat"]]
        x_pred1 = x[1]
        # the last miss, in s, is a state error along Bd at t_k+1: carried by Phi to t_k+2
        gain0 = _surface((tick + 1) * TS, r["bd"][0], r["bd"][1]).xreplace(NUM)
        x = [x[i] + r["bd"][i] * vals[sym("delta_in")] / gain0 for i in range(2)] + [ins["dhat"]]
    u = vals[r["law"].u_raw]
    x_next = [sum(r["phi"][i][j] * x[j] for j in range(3)) + r["bd"][i] * u for i in range(2)]
    tau = n * TS
    ref, ref_dot = (ins["xd"] + tau * ins["xd_dot"] + tau**2 / 2 * ins["xd_ddot"], ins["xd_dot"] + tau * ins["xd_ddot"])
    bias_n = bias if not delay else _bias(x_pred1, ins["xd_ddot"], rate).xreplace(NUM)
    s_next = _surface((tick + n) * TS, x_next[0] - ref, x_next[1] - ref_dot + bias_n).xreplace(NUM)
    target = ev(vals[sym("s_target")])
    assert abs(ev(s_next) - target) <= 1e-25 * max(1, abs(target))
    # the target is the backward-Euler root of (28) less delta
    res = sampled_law.backward_euler_residual(scheme)
    h = ev(vals[sym("h")])
    z = target + ev(sp.nsimplify(options[1]) * vals[sym("delta")])
    R = res.R.xreplace({res.z: sp.Float(str(z), 50), res.s0: vals[sym("s_start") if delay else sym("s")],
                        res.delta: options[0] * vals[sym("delta_in")], res.h: sp.Float(str(h), 50)}).xreplace(NUM)
    assert abs(ev(R)) <= sampled_law.NEWTON_RTOL * abs(z) * (1 + float(h) * 400)
    assert abs(float(ev(vals[sym("h")])) - float(TS * gamma(sp.Rational(tick + n, 10**4), P.T2, P.mu2).xreplace(NUM))) < 1e-18


def test_statements_check_catches_a_wrong_surface(monkeypatch):
    """Planted defect: sigma1 of (25) off by 1 % -> the statement s no longer equals (25)."""
    good = sampled_law.surface_form(scheme)
    monkeypatch.setattr(sampled_law, "surface_form", lambda sch: sampled_law.SurfaceForm(
        good.sigma1 * sp.Rational(101, 100), good.sigma2, good.E1, good.E2, good.G2, good.dG2))
    with pytest.raises(AssertionError):
        test_statements_equal_the_symbolic_law(0, 300, (0, 1))


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_newton_root_meets_its_accuracy(preset):
    """Over |r| in [1e-6, 1e9] and the h range of the phases (Ts/(T2 + mu2) .. Ts/mu2) the fixed
    steps the design uses meet NEWTON_RTOL; one step fewer does not (so the count is tight), and
    the iterates approach the root from one side."""
    d = load_design("pteso_ptsmc", preset)
    res = sampled_law.backward_euler_residual(scheme)
    gains = {getattr(P, k): d.param(k) for k in ("k0", "k1", "k2")}
    hr = (d.Ts / (d.param("T2") + d.param("mu2")), d.Ts / d.param("mu2"))
    n, err = sampled_law.newton_iterations(res, gains, hr)
    assert err <= sampled_law.NEWTON_RTOL and n <= 8
    assert sampled_law.newton_error(res, gains, hr, n - 1) > sampled_law.NEWTON_RTOL
    H, R = (a.ravel() for a in np.meshgrid(np.geomspace(*hr, 9), np.geomspace(1e-6, 1e9, 200)))
    R = np.concatenate([R, -R])
    H = np.concatenate([H, H])
    root = sampled_law.newton_numeric(res, gains, H.astype(np.longdouble), R.astype(np.longdouble), 60)
    prev = None
    for i in range(n + 1):
        zi = sampled_law.newton_numeric(res, gains, H, R, i)
        gap = (root - zi) * np.sign(R)  # >= 0: from the side of 0, never past the root
        assert np.all(gap >= -1e-14 * np.abs(root))  # rounding of the start where the bound is the root
        if prev is not None:
            assert np.all(gap <= prev + 1e-14 * np.abs(root))
        prev = gap
    prog = build_step(d)
    names = {str(a.target) for a in _walk(prog.body)}
    assert f"z_{n}" in names and f"z_{n + 1}" not in names  # unrolled: exactly n steps, no loop


def _walk(body):
    from pt_codegen.ir.statements import walk

    return walk(body)


def test_implicit_conditions_are_derived():
    """m = 1/(1 + hK), the no-alternation ratio 1 + 1/(hK), the Jury bound 4/3 + 2/(3hK), each
    checked against the (s, p) map's eigenvalues on both sides of the bound."""
    L = implicit_loop(scheme)
    h = L.h
    K = P.k1 + P.k2 / P.k0
    assert sp.simplify(L.m - 1 / (1 + h * K)) == 0
    assert sp.simplify(L.m_sat - 1 / (1 + h * P.k1)) == 0
    assert sp.simplify(L.g_monotone - (1 + 1 / (h * K))) == 0
    assert sp.simplify(L.g_stable - (sp.Rational(4, 3) + sp.Rational(2, 3) / (h * K))) == 0
    for hK in (0.1, 3.53, 33.5):
        m = 1 / (1 + hK)
        gmax = 4 / 3 + 2 / (3 * hK)
        rad = lambda g: max(abs(np.linalg.eigvals(np.array(L.jacobian.subs({L.g: g, L.M: m}), dtype=float))))  # noqa: E731
        assert rad(gmax * 0.999) < 1 < rad(gmax * 1.001)
        J1 = np.array(L.jacobian.subs({L.g: 1, L.M: m}), dtype=float)
        assert np.allclose(sorted(np.linalg.eigvals(J1).real), sorted([0.0, m]))  # nominal: s-multiplier m


def test_generate_gate_reads_the_implicit_conditions(monkeypatch):
    """sim-a: the explicit law fails its 3.53 bound (gating); the implicit design does not gate on it,
    and its own rows hold; with too few Newton steps allowed (planted: at most 2) its Newton row
    fails and gates."""
    from pt_codegen.analysis.conditions import failing_conditions

    imp = load_design("pteso_ptsmc", "sim-a")
    assert imp.controller == "implicit"
    assert not [c.key for c in failing_conditions(imp)]
    exp = imp.with_values(design__controller="explicit")
    assert "sampled.sliding_loop" in [c.key for c in failing_conditions(exp)]
    monkeypatch.setattr(sampled_law, "NEWTON_MAX", 2)
    assert "sampled.implicit.newton" in [c.key for c in failing_conditions(imp)]


def _figures(design, x0=None, plant=None, stepper=None):
    r = simulate_sampled(design, x0, plant=plant, stepper=stepper)
    T2 = design.param("T2")
    m = r.t >= T2 - 1e-12
    return {"e1": r.metrics["max_abs_e1_after_T2"], "flip": metrics.sign_flip_fraction(r.u[m]),
            "tv": metrics.total_variation(r.u[m]), "dtilde": r.metrics["max_abs_dtilde_after_T1"],
            "peak": float(np.max(np.abs(r.e1))), "e1_T2": float(abs(r.e1[np.argmax(m)]))}


def test_sim_a_targets():
    """sim-a from [5, 0] at 10 kHz: max|e1| after T2 <= 6.5e-4 um, flips <= 0.01, TV(u) <= 5.9 V,
    max|d - d_hat| after T1 <= 1.8e4; the explicit law (26) misses the first three."""
    d = load_design("pteso_ptsmc", "sim-a")
    f = _figures(d)
    assert f["e1"] <= 6.5e-4 and f["flip"] <= 0.01 and f["tv"] <= 5.9 and f["dtilde"] <= 1.8e4, f
    g = _figures(d.with_values(design__controller="explicit"))
    assert g["e1"] > 6.5e-4 and g["flip"] > 0.5 and g["tv"] > 5.9, g


def test_exp_targets():
    """Table 1 gains, velocity estimated, -2..+12 V: flips <= 0.01, max|e1| after T2 <= 1.0e-2 um."""
    f = _figures(load_design("pteso_ptsmc", "exp"))
    assert f["flip"] <= 0.01 and f["e1"] <= 1.0e-2, f


def test_delay_one_targets():
    """delay = 1 on sim-a: with its default miss_gain 1/4 (tolerant of a one-sample delay error,
    docs/robustness.md) max|e1| after T2 <= 4.5e-3 um (4.06e-3), with miss_gain 1 <= 3e-3 um
    (2.37e-3), no chattering; the explicit law chatters."""
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__delay="1")
    f = _figures(d)
    assert f["e1"] <= 4.5e-3 and f["flip"] <= 0.01, f
    f = _figures(d.with_values(design__miss_gain=1.0))
    assert f["e1"] <= 3e-3 and f["flip"] <= 0.01, f
    g = _figures(d.with_values(design__controller="explicit"))
    assert g["flip"] > 0.1, g


@pytest.mark.slow
def test_sim_a_targets_from_20():
    f = _figures(load_design("pteso_ptsmc", "sim-a"), (20.0, 0.0))
    assert f["e1"] <= 6.5e-4 and f["flip"] <= 0.01 and f["tv"] <= 5.9 and f["dtilde"] <= 1.8e4, f


#: The robustness grid: a0, a1, b0 of the true plant at 0.8, 1, 1.2 of the model.
GRID = list(itertools.product((0.8, 1.0, 1.2), repeat=3))


def _grid_run(factors, gen_dir=None, **law):
    d = load_design("pteso_ptsmc", "sim-a").with_values(**law)
    plant = {k: d.param(k) * f for k, f in zip(("a0", "a1", "b0"), factors)}
    stepper = None
    if gen_dir is not None:  # generated now, not from the cache keyed by the sources
        from pt_codegen.codegen.emit import generate
        from pt_codegen.toolchain.steppers import make_stepper

        stepper = make_stepper(d, "c", generate(d, gen_dir))
    return _figures(d, (5.0, 0.0), plant, stepper)


def test_worst_plant_does_not_run_away():
    """a0 x0.8, a1 x0.8, b0 x1.2 (the prototype's runaway): bounded, converged by T2."""
    f = _grid_run((0.8, 0.8, 1.2))
    assert f["peak"] <= 10 and f["e1"] <= 0.03 and f["flip"] <= 0.01 and f["e1_T2"] <= 0.03, f


def test_runaway_without_the_k2_hold(monkeypatch, tmp_path):
    """Planted defect: emulating all of d~ (design.dtilde = emulate without its |d~| <= k2 hold)
    runs away on the worst plant."""
    monkeypatch.setattr(sampled_law, "EMULATION_HOLD", 10**9)
    f = _grid_run((0.8, 0.8, 1.2), tmp_path, design__dtilde="emulate")
    assert f["peak"] > 100, f


@pytest.mark.slow
@pytest.mark.parametrize("factors", GRID, ids=lambda f: "a0x{}-a1x{}-b0x{}".format(*f))
def test_27_plants(factors):
    """Every plant of the grid: no chattering after T2, max|e1| after T2 <= 0.03 um, peak |e1| <= 10 um,
    converged by T2 (|e1(T2)| <= 0.03 um)."""
    f = _grid_run(factors)
    assert f["flip"] <= 0.01 and f["e1"] <= 0.03 and f["peak"] <= 10 and f["e1_T2"] <= 0.03, f


@pytest.mark.parametrize("controller, delay", [("implicit", "1"), ("explicit", "0"), ("explicit", "1")])
def test_c_python_casadi_agree_for_the_other_laws(tmp_path, controller, delay):
    """The committed designs cover the implicit law without delay; the delay and the explicit law
    are verified here the same way (C and Python reference bit for bit, CasADi within 1e-12)."""
    from conftest import require_compiler
    from pt_codegen.codegen.emit import generate
    from pt_codegen.verify.backtoback import verify

    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__controller=controller, design__delay=delay)
    results = verify(generate(d, tmp_path), steps=3000, compiler="gcc", with_casadi=True)
    assert results and all(r.ok for r in results), [r.table() for r in results if not r.ok]
    assert any("CasADi" in r.label for r in results)


def test_statements_check_catches_a_dropped_carried_miss(monkeypatch):
    """Planted defect: with delay 1 the last miss not carried over the predicted sample ->
    the ZOH model's s at t_k+2 under the command misses the target."""
    monkeypatch.setattr(sampled_law, "_carried_miss", lambda *a: sp.Integer(0))
    with pytest.raises(AssertionError):
        test_statements_equal_the_symbolic_law(1, 300, (0, 1))
