"""Closed-loop simulation: continuous time (fine-step RK4 of plant + observer + controller,
evaluated by CasADi) or sampled (the generated step at Ts driving the continuous plant under a
zero-order hold, the plant integrated with RK4 sub-steps)."""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from pt_codegen.sim import metrics
from pt_codegen.model import signals
from pt_codegen.backends.casadi import evaluate_body, to_casadi
from pt_codegen.design.design import Design
from pt_codegen.ir.statements import LetBuilder
from pt_codegen.model.plant import plant_rhs
from pt_codegen.core.spec import DesignError
from pt_codegen.model.schemes import get_scheme
from pt_codegen.toolchain.steppers import make_stepper

#: Longest continuous run, in records (5 states and 4 outputs each): 1e6 = 10 s at 1e-5 s.
CONTINUOUS_RECORDS_MAX = 1_000_000


@dataclass
class Run:
    """Time series of one simulation and its metrics."""

    label: str
    t: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    xd: np.ndarray
    u: np.ndarray
    dhat: np.ndarray
    d: np.ndarray
    xhat1: np.ndarray
    metrics: dict = field(default_factory=dict)

    @property
    def e1(self) -> np.ndarray:
        return self.x1 - self.xd


def _metrics(run: Run, design: Design) -> dict:
    t_obs, t_ctrl = get_scheme(design.scheme).metric_times(design)
    return metrics.summary(run.t, run.e1, run.d, run.dhat, run.u, t_obs, t_ctrl)


class _ExactPrinter(PythonCodePrinter):
    """lambdify's printer with every Float written as the very double it holds (``repr``):
    SymPy's own writes 15 significant digits, which moves a true plant's a0 = 2612345.6789012345
    to 2612345.67890123 (and the sampled loop, then, in its last bits)."""

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


def plant_function(design: Design, plant: dict[str, float] | None = None):
    """Float function (t, x1, x2, u) -> (x1', x2') of the true plant with the scenario's d(t);
    ``plant`` gives the true a0, a1, b0 where they differ from the design's model (each used
    as the exact double given)."""
    x1, x2, u = sp.symbols("x1 x2 u", real=True)
    d = signals.disturbance(design)
    true = {k: design.param(k) for k in ("a0", "a1", "b0")} | (plant or {})
    f = plant_rhs(x1, x2, u, d, true["a0"], true["a1"], true["b0"])
    return sp.lambdify((signals.T, x1, x2, u), list(f), modules="math",
                       printer=_ExactPrinter({"fully_qualified_modules": False, "inline": True, "allow_unknown_functions": True}))


def simulate_sampled(design: Design, x0: tuple[float, float] | None = None, backend: str = "c",
                     substeps: int = 10, t_end: float | None = None, stepper=None,
                     plant: dict[str, float] | None = None,
                     noise: tuple[float, np.ndarray] | None = None) -> Run:
    """The generated step at Ts in closed loop with the continuous plant (ZOH on u).

    With ``design.delay`` = 1 the command computed at t_k is applied over [t_k+1, t_k+2) (the
    first sample applies the step's initial u_prev); ``plant`` sets the true a0, a1, b0 (the
    controller keeps the design's model); ``d`` records the lumped disturbance the model sees,
    d(t) + (model - true) terms, so that d - d_hat is the observer's error; ``noise``: (std, z),
    the measured position y = x1 + std*z[k] at sample k (z: one standard normal per sample, e.g.
    the batch simulator's stream, :meth:`pt_codegen.sweep.csim.BatchSim.noise`)."""
    x0 = x0 or design.get("scenario.x0")
    t_end = t_end or design.get("scenario.t_end")
    ts = design.Ts
    n = int(round(t_end / ts))
    stepper = stepper or make_stepper(design, backend)
    stepper.reset()
    ref = signals.numeric(signals.reference_derivatives(design))
    dist = signals.numeric([signals.disturbance(design)])
    f = plant_function(design, plant)
    true = {k: design.param(k) for k in ("a0", "a1", "b0")} | (plant or {})
    da0, da1, db0 = (true[k] - design.param(k) for k in ("a0", "a1", "b0"))
    measured = "v" in stepper.inputs
    held = stepper.state().get("u_prev", 0.0) if design.delay else 0.0
    h = ts / substeps
    rec = np.zeros((n, 7))
    x1, x2 = float(x0[0]), float(x0[1])
    for k in range(n):
        t = k * ts
        xd, xd_dot, xd_ddot = ref(t)
        y = x1 + noise[0] * noise[1][k] if noise is not None and noise[0] > 0.0 else x1
        inputs = {"y": y, "xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot}
        if measured:
            inputs["v"] = x2
        _, out = stepper.step(inputs)
        u, held = (held, out["u"]) if design.delay else (out["u"], out["u"])
        lumped = dist(t)[0] - da0 * x1 - da1 * x2 + db0 * u
        rec[k] = (t, x1, x2, xd, u, out["dhat"], lumped)
        for j in range(substeps):
            tj = t + j * h
            a1, b1 = f(tj, x1, x2, u)
            a2, b2 = f(tj + h / 2, x1 + h / 2 * a1, x2 + h / 2 * b1, u)
            a3, b3 = f(tj + h / 2, x1 + h / 2 * a2, x2 + h / 2 * b2, u)
            a4, b4 = f(tj + h, x1 + h * a3, x2 + h * b3, u)
            x1 += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            x2 += h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
    run = Run(f"sampled {design.discretization} Ts={ts:g}", rec[:, 0], rec[:, 1], rec[:, 2], rec[:, 3],
              rec[:, 4], rec[:, 5], rec[:, 6], np.full(n, np.nan))
    run.metrics = _metrics(run, design)
    return run


def continuous_rhs(design: Design) -> ca.Function:
    """CasADi f(t, x) of the continuous closed loop, x = (x1, x2, xh1, xh2, xh3), with outputs
    (u, d_hat, d).  Built from the scheme's symbolic definitions."""
    scheme = get_scheme(design.scheme)
    P = scheme.symbols()
    sym = lambda n: sp.Symbol(n, real=True)  # noqa: E731
    t, x1, x2 = sym("t"), sym("x1_true"), sym("x2_true")
    xh = [sym(n) for n in scheme.STATE]
    y_ref = signals.reference_derivatives(design)
    xd, xd_dot, xd_ddot = sym("xd"), sym("xd_dot"), sym("xd_ddot")
    measured = design.velocity == "measured"
    lb = LetBuilder()
    u = scheme.controller(lb, P, t, x1, x2 if measured else xh[1], xh[2], xd, xd_dot, xd_ddot)
    if design.limits:
        u = lb.let("u", sp.Min(sp.Max(u, sym("u_min")), sym("u_max")))
    gain = scheme.observer_gain(lb, P, t)
    fobs = scheme.observer_rhs(P, xh, x1, x2 if measured else xh[1], u, gain)
    dist = signals.disturbance(design).subs(signals.T, t)
    fpl = plant_rhs(x1, x2, u, dist, P.a0, P.a1, P.b0)
    ct = ca.SX.sym("t")
    cx = ca.SX.sym("x", 5)
    env = {t: ct, x1: cx[0], x2: cx[1], xh[0]: cx[2], xh[1]: cx[3], xh[2]: cx[4]}
    for key in vars(P):
        env[getattr(P, key)] = ca.SX(design.param(key))
    if design.limits:
        env[sym("u_min")], env[sym("u_max")] = (ca.SX(v) for v in design.limits)
    for s_, e in zip((xd, xd_dot, xd_ddot), y_ref):
        env[s_] = to_casadi(e.subs(signals.T, t), env)
    evaluate_body(lb.body, env)
    rhs = ca.vertcat(*[to_casadi(e, env) for e in list(fpl) + fobs])
    return ca.Function("closed_loop", [ct, cx], [rhs, ca.vertcat(env[u], cx[4], to_casadi(dist, env), env[xd])])


def simulate_continuous(design: Design, x0: tuple[float, float] | None = None, dt: float = 1e-6,
                        t_end: float | None = None, record_every: int = 10,
                        max_records: int = CONTINUOUS_RECORDS_MAX) -> Run:
    """Fine-step RK4 of the continuous design (the paper's setting).  ``max_records`` bounds the
    allocation (the CLI keeps the default; the reproduction's step table records every step of
    h = 1e-7 s over 0.3 s, 3e6 records, and asks for that many)."""
    x0 = x0 or design.get("scenario.x0")
    t_end = t_end or design.get("scenario.t_end")
    n_blocks = int(round(t_end / (dt * record_every)))
    if not 1 <= n_blocks <= max_records:
        raise DesignError(f"scenario.t_end (--t-end) = {t_end!r}: the continuous simulation records every {dt * record_every:g} s "
                          f"and is limited to {max_records} records: allowed [{dt * record_every:g}, "
                          f"{max_records * dt * record_every:g}] s (use --rate sampled for longer runs)")
    f = continuous_rhs(design)
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 5)
    k1 = f(t, x)[0]
    k2 = f(t + dt / 2, x + dt / 2 * k1)[0]
    k3 = f(t + dt / 2, x + dt / 2 * k2)[0]
    k4 = f(t + dt, x + dt * k3)[0]
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # record_every RK4 steps per call of the accumulated map
    xs, ts_ = x, t
    for _ in range(record_every):
        xs = ca.substitute(xn, ca.vertcat(t, x), ca.vertcat(ts_, xs))
        ts_ = ts_ + dt
    block = ca.Function("block", [x, t], [xs])
    sim = block.mapaccum("sim", n_blocks)
    tgrid = np.arange(n_blocks) * dt * record_every
    scheme = get_scheme(design.scheme)
    x0v = np.array([x0[0], x0[1]] + [design.param(scheme.STATE_INIT[n]) for n in scheme.STATE])
    traj = np.array(sim(x0v, tgrid.reshape(1, -1)))
    states = np.hstack([x0v.reshape(-1, 1), traj[:, :-1]])
    outs = np.array(f.map(n_blocks)(tgrid.reshape(1, -1), states)[1])
    run = Run(f"continuous RK4 dt={dt:g}", tgrid, states[0], states[1], outs[3], outs[0], outs[1], outs[2], states[2])
    run.metrics = _metrics(run, design)
    return run
