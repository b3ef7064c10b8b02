"""The discretizations against independent oracles (SciPy's expm and solve_ivp)."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from pt_codegen.backends.casadi import bare_state, step_function
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.model.plant import extended_matrices
from pt_codegen.model.zoh import zoh_data


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_zoh_matrices_match_scipy_expm(preset):
    """Phi and Bd (mpmath, 40 digits) equal SciPy's expm of the augmented matrix within 1e-12
    relative (SciPy's Pade approximation is accurate to about that)."""
    d = load_design("pteso_ptsmc", preset)
    a0, a1, b0 = (d.param(k) for k in ("a0", "a1", "b0"))
    A, B = (np.array(M, dtype=float) for M in extended_matrices(a0, a1, b0))
    M = expm(np.block([[A, B], [np.zeros((1, 4))]]) * d.Ts)
    data = zoh_data(a0, a1, b0, d.Ts, [1, d.param("l1"), d.param("l2"), d.param("l3")])
    np.testing.assert_allclose(np.array(data.phi), M[:3, :3], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.array(data.bd), M[:3, 3], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_zoh_observer_poles_are_mapped_continuous_poles(preset):
    """At every rho, the eigenvalues of the generated error map Phi - L(rho)*C are
    exp(rho*r_i*Ts), r_i the roots of s^3 + l1 s^2 + l2 s + l3 (numpy.roots): the pole mapping of
    paper-notes section 5.  Tolerance 1e-9 absolute on |z| <= 1 (eigenvalues of a 3x3 with a
    nearly repeated structure lose digits)."""
    d = load_design("pteso_ptsmc", preset)
    prog = build_step(d)
    f = step_function(prog)
    roots = np.roots([1, d.param("l1"), d.param("l2"), d.param("l3")])
    params = [prog.param_defaults[p.name] for p in prog.params]
    names = [p.name for p in prog.inputs]
    for tick in (0, 50, 99, 1000):
        # Jacobian of the next observer state w.r.t. (xh1, xh2, xh3), with y and u-terms fixed,
        # from finite differences of the linear map (exact up to rounding).
        x0 = _state_vector(prog, xh1=1.0, xh2=2.0, xh3=3.0, tick=tick)
        u = np.array([0.0] * len(names))
        base_out, base = (np.array(v).ravel() for v in f(x0, params, u))
        J = np.zeros((3, 3))
        for j in range(3):
            x = x0.copy()
            x[j] += 1.0
            J[:, j] = np.array(f(x, params, u)[1]).ravel()[:3] - base[:3]
        rho = float(base_out[[o.name for o in prog.outputs].index("rho")])
        expected = np.sort_complex(np.exp(roots * rho * d.Ts))
        got = np.sort_complex(np.linalg.eigvals(J - _control_coupling(f, x0, params, u, prog, d)))
        np.testing.assert_allclose(got, expected, atol=1e-9)


def _state_vector(prog, **values) -> np.ndarray:
    """The CasADi step's state vector in the program's field order; fields not given are 0
    (for the zoh gain cache: empty, so the gains are computed afresh)."""
    return np.array([float(values.get(f.name, 0.0)) for f in bare_state(prog)])


def _control_coupling(f, x0, params, u, prog, design):
    """Bd * du/dxh: the part of the step's Jacobian that comes from u depending on the
    estimate (through d_hat and, with estimated velocity, xh2); the error map excludes it."""
    consts = {str(c.symbol): c.value for c in prog.constants}
    bd = np.array([consts.get("Bd_1", 0.0), consts.get("Bd_2", 0.0), consts.get("Bd_3", 0.0)])
    iu = [o.name for o in prog.outputs].index("u")
    du = np.zeros(3)
    u0 = float(np.array(f(x0, params, u)[0]).ravel()[iu])
    for j in range(3):
        x = x0.copy()
        x[j] += 1.0
        du[j] = float(np.array(f(x, params, u)[0]).ravel()[iu]) - u0
    return np.outer(bd, du)


@pytest.mark.parametrize("method, order_tol", [("rk4", 1e-8), ("euler", 5e-2)])
def test_one_step_against_solve_ivp(method, order_tol):
    """One step of the generated observer update against SciPy's solve_ivp (rtol 1e-12) of the
    continuous PTESO over [t, t+Ts] with y, v, u held, at Ts = 1e-6 so that l1*rho*Ts ~ 0.02:
    RK4's local error is then O((rho*Ts)^5) ~ 1e-9 of the state change; Euler's is
    O((rho*Ts)^2) ~ a few percent."""
    from pt_codegen.model.schemes import pteso_ptsmc as scheme

    # the paper's law (26): its state is the observer's, u_prev and the counter
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__discretization=method, design__Ts=1e-6,
                                                          design__controller="explicit")
    prog = build_step(d)
    f = step_function(prog)
    params = [prog.param_defaults[p.name] for p in prog.params]
    P = scheme.symbols()
    vals = {getattr(P, k): d.param(k) for k in vars(P)}
    tick = 4000
    t0 = tick * d.Ts
    xh0 = np.array([4.0, 100.0, 2e5])
    inp = {"y": 5.0, "v": 10.0, "xd": 0.0, "xd_dot": 0.0, "xd_ddot": 0.0}
    outs, nxt = (np.array(v).ravel() for v in f([*xh0, 0.0, tick], params, [inp[p.name] for p in prog.inputs]))
    u = float(outs[0])
    tt = sp.Symbol("t")
    xh = sp.symbols("a b c")
    rho = (P.rho0 * sp.Piecewise((1 / (P.T1 + P.mu1 - tt), tt < P.T1), (1 / P.mu1, True))).subs(vals)
    rhs = [e.subs(vals) for e in scheme.observer_rhs(P, list(xh), inp["y"], inp["v"], u, rho)]
    fn = sp.lambdify((tt, xh), rhs, "math")
    sol = solve_ivp(lambda t, x: fn(t, x), (t0, t0 + d.Ts), xh0, rtol=1e-12, atol=1e-9, method="DOP853")
    exact = sol.y[:, -1]
    change = np.abs(exact - xh0)
    err = np.abs(nxt[:3] - exact)
    assert np.all(err <= order_tol * change + 1e-9), (err, change)


def _rk4_reference(d, inp, u, xh0, t0):
    """Classical RK4 of the continuous PTESO over [t0, t0 + Ts], the gain rho at each stage's
    own time (t0, t0 + Ts/2, t0 + Ts/2, t0 + Ts), independent of the generated statements."""
    from pt_codegen.model.schemes import pteso_ptsmc as scheme

    P = scheme.symbols()
    vals = {getattr(P, k): d.param(k) for k in vars(P)}
    tt = sp.Symbol("t")
    xh = sp.symbols("a b c")
    rho = (P.rho0 * sp.Piecewise((1 / (P.T1 + P.mu1 - tt), tt < P.T1), (1 / P.mu1, True))).subs(vals)
    rhs = [e.subs(vals) for e in scheme.observer_rhs(P, list(xh), inp["y"], inp["v"], u, rho)]
    fn = sp.lambdify((tt, xh), rhs, "math")
    h = d.Ts
    x = np.array(xh0, dtype=float)
    k1 = np.array(fn(t0, x))
    k2 = np.array(fn(t0 + h / 2, x + h / 2 * k1))
    k3 = np.array(fn(t0 + h / 2, x + h / 2 * k2))
    k4 = np.array(fn(t0 + h, x + h * k3))
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("where", ["straddles T1", "at T1", "steady"])
def test_rk4_stage_gains_at_their_times(where):
    """The rk4 update takes each stage's gain at the stage's time: against an independent RK4
    whose gain is evaluated at every stage time, on a sample whose stages straddle T1 (the stage
    gains differ), one that starts at T1, and one in the steady phase.  (Planted defect: stage
    d at the mid-sample gain fails the first case.)"""
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__discretization="rk4", design__controller="explicit")
    prog = build_step(d)
    f = step_function(prog)
    params = [prog.param_defaults[p.name] for p in prog.params]
    T1, T2 = d.param("T1"), d.param("T2")
    tick = {"straddles T1": int(np.floor(T1 / d.Ts - 0.5)), "at T1": int(round(T1 / d.Ts)),
            "steady": int(np.ceil(max(T1, T2) / d.Ts)) + 3}[where]
    xh0 = [4.0, 100.0, 2e5]
    inp = {"y": 5.0, "v": 10.0, "xd": 0.0, "xd_dot": 0.0, "xd_ddot": 0.0}
    outs, nxt = (np.array(v).ravel() for v in f([*xh0, 0.0, tick], params, [inp[p.name] for p in prog.inputs]))
    t0 = min(tick * d.Ts, max(T1, T2)) if where == "steady" else tick * d.Ts
    ref = _rk4_reference(d, inp, float(outs[0]), xh0, t0)
    assert np.allclose(nxt[:3], ref, rtol=1e-12, atol=1e-9), (nxt[:3], ref)
