"""Quantities the conditions need from a simulation (sup |d - d_hat|, s(T2), ...).

Taken from :func:`pt_codegen.sim.simulate.simulate_sampled` (the generated step at Ts, Python
reference, with its outputs recorded) or :func:`pt_codegen.sim.simulate.simulate_continuous`.  s and
z1 are computed from the true plant state with the scheme's own surface (25).
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import sympy as sp

from pt_codegen.model import signals
from pt_codegen.design.design import Design
from pt_codegen.model.timevarying import gamma
from pt_codegen.model.schemes import get_scheme
from pt_codegen.model.schemes.protocol import has_hook
from pt_codegen.analysis.conditions.ptsmc import signal_symbols, sliding_derivation, surface_samples

RATES = ("sampled", "continuous")


@dataclass(frozen=True)
class Observations:
    """Time series of one closed-loop run, in the signals the conditions talk about."""

    label: str
    rate: str
    t: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    s: np.ndarray
    z1: np.ndarray
    dtilde: np.ndarray
    u: np.ndarray
    dtilde_eff: np.ndarray | None  # estimated velocity: d~ + R/Gamma2 (needs xh2: sampled runs)
    T1: float
    T2: float
    x2tilde: np.ndarray | None = None  # x2 - xh2 where the run recorded xh2 (sampled runs)

    def sup(self, x: np.ndarray, t0: float = 0.0, t1: float = float("inf")) -> float:
        """max |x| over t0 <= t < t1."""
        m = (self.t >= t0 - 1e-12) & (self.t < t1 - 1e-12)
        return float(np.max(np.abs(x[m]))) if m.any() else float("nan")

    def at(self, x: np.ndarray, t0: float) -> float:
        """|x| at the first sample with t >= t0."""
        i = int(np.searchsorted(self.t, t0 - 1e-12))
        return float(abs(x[min(i, len(x) - 1)]))

    def du_alternation(self, t0: float) -> float:
        """Fraction of consecutive command increments after t0 that change sign (1 at Nyquist
        chattering, small for a smooth command); nan for continuous runs."""
        if self.rate != "sampled":
            return float("nan")
        du = np.diff(self.u[self.t >= t0 - 1e-12])
        prod = du[1:] * du[:-1]
        return float(np.mean(prod < 0)) if prod.size else float("nan")


def _signal_functions(scheme: ModuleType, design: Design):
    """Numeric s, z1 (true velocity) and, for estimated velocity, dtilde_eff - dtilde."""
    P = scheme.symbols()
    q = signal_symbols()
    tt = sp.Symbol("t", real=True)
    surf = surface_samples(scheme, q.x2)
    G2 = gamma(tt, P.T2, P.mu2)
    env = {q.G2: G2, q.dG2: sp.diff(G2, tt)}
    pars = {getattr(P, k): design.param(k) for k in vars(P)}
    args = (tt, q.x1, q.x2, q.xh2, q.xd, q.xd_dot)
    f_s = sp.lambdify(args, surf.s.xreplace(env).xreplace(pars), modules="numpy")
    f_z1 = sp.lambdify(args, surf.z1.xreplace(env).xreplace(pars), modules="numpy")
    R = sliding_derivation(scheme).residual_estimated
    f_R = sp.lambdify(args, (R / q.G2).xreplace(env).xreplace(pars), modules="numpy")
    return f_s, f_z1, f_R


def _vectorised(f, *arrays):
    with np.errstate(divide="ignore", invalid="ignore"):  # numpy.select evaluates every Piecewise branch
        out = f(*arrays)
    return np.broadcast_to(np.asarray(out, dtype=float), arrays[0].shape).copy()


def from_run(design: Design, label: str, rate: str, t, x1, x2, u, d, dhat, xh2=None) -> Observations:
    """Observations from a run's arrays (xh2 only where the run recorded it)."""
    scheme = get_scheme(design.scheme)
    if not has_hook(scheme, "sliding_surface"):
        return _baseline_run(design, scheme, label, rate, t, x1, x2, u, d, dhat, xh2)
    ref = signals.reference_derivatives(design)
    fx = sp.lambdify(signals.T, ref[0], modules="numpy")
    fv = sp.lambdify(signals.T, ref[1], modules="numpy")
    t = np.asarray(t, dtype=float)
    xd = _vectorised(fx, t)
    xd_dot = _vectorised(fv, t)
    f_s, f_z1, f_R = _signal_functions(scheme, design)
    h2 = np.asarray(xh2, dtype=float) if xh2 is not None else np.zeros_like(t)
    s = _vectorised(f_s, t, x1, x2, h2, xd, xd_dot)
    z1 = _vectorised(f_z1, t, x1, x2, h2, xd, xd_dot)
    dtilde = np.asarray(d) - np.asarray(dhat)
    eff = None
    if design.velocity == "estimated" and xh2 is not None:
        eff = dtilde + _vectorised(f_R, t, x1, x2, h2, xd, xd_dot)
    return Observations(label, rate, t, np.asarray(x1) - xd, np.asarray(x2) - xd_dot, s, z1, dtilde,
                        np.asarray(u), eff, design.param("T1"), design.param("T2"))


def _baseline_run(design: Design, scheme: ModuleType, label: str, rate: str, t, x1, x2, u, d, dhat, xh2) -> Observations:
    """Observations of a baseline run: s from the scheme's own controller statements (true x2);
    z1 is e1 (the baselines have no z1); T1, T2 are the scheme's ``metric_times`` (observer and
    controller window starts); dtilde_eff is left to the scheme's condition module."""
    from pt_codegen.analysis.conditions.baseline_smc import sampled_s

    ref = signals.reference_derivatives(design)
    t = np.asarray(t, dtype=float)
    xd = _vectorised(sp.lambdify(signals.T, ref[0], modules="numpy"), t)
    xd_dot = _vectorised(sp.lambdify(signals.T, ref[1], modules="numpy"), t)
    x1, x2 = np.asarray(x1, dtype=float), np.asarray(x2, dtype=float)
    s = _vectorised(sampled_s(scheme, design), t, x1, x2, xd, xd_dot)
    T1, T2 = scheme.metric_times(design)
    x2t = None if xh2 is None else x2 - np.asarray(xh2, dtype=float)
    return Observations(label, rate, t, x1 - xd, x2 - xd_dot, s, x1 - xd, np.asarray(d) - np.asarray(dhat),
                        np.asarray(u), None, float(T1), float(T2), x2t)


class _Recorder:
    """A stepper that keeps every output of every step (simulate_sampled records only some)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.inputs = inner.inputs
        self.rows: list[dict[str, float]] = []

    def reset(self) -> None:
        self.inner.reset()
        self.rows.clear()

    def step(self, inputs: dict[str, float]):
        status, out = self.inner.step(inputs)
        self.rows.append(out)
        return status, out


def observe(design: Design, rate: str) -> Observations:
    """Run the design's scenario (x0, t_end of its preset) at ``rate`` and collect observations."""
    from pt_codegen.codegen.emit import generate
    from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled
    from pt_codegen.toolchain.steppers import make_stepper

    if rate == "sampled":
        # generated into a private folder: the shared cache of steppers.generated_dir_for is keyed by
        # the design only, so another checkout's generator could have filled it
        with tempfile.TemporaryDirectory(prefix="pt_codegen_conditions_") as tmp:
            rec = _Recorder(make_stepper(design, "python", gen_dir=generate(design, tmp)))
            run = simulate_sampled(design, stepper=rec)
        xh2 = np.array([r["xhat2"] for r in rec.rows])
        return from_run(design, f"{run.label} (generated Python reference)", rate, run.t, run.x1, run.x2,
                        run.u, run.d, run.dhat, xh2)
    if rate == "continuous":
        run = simulate_continuous(design)
        return from_run(design, run.label, rate, run.t, run.x1, run.x2, run.u, run.d, run.dhat)
    raise ValueError(f"unknown rate {rate!r}; allowed: {', '.join(RATES)}")
