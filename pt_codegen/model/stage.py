"""A simulated piezo stage closer to the real one, for the experiment section (4.2).

The controllers keep their nominal model (2); only this stage knows the truth:

* mechanics: the plant (2) with the nominal a0, a1, b0, driven by the amplifier input
  u_a = V/gain, and a hysteresis term acting like the piezo's displacement loss::

      x1' = x2
      x2' = -a0*x1 - a1*x2 + b0*u_a - a0*h

  (this is :func:`pt_codegen.model.plant.plant_rhs` with d = -a0*h: in Rakotondrabe's form
  y = d_p*V - h of a Bouc-Wen piezo actuator, the static displacement is d_p*V - h with
  d_p = b0/(a0*gain), the nominal gain per stage volt);
* hysteresis: the classical Bouc-Wen operator in the stage voltage V::

      h' = A*V' - B*|V'|*h - G*V'*|h|

  with A = alpha*d_p.  The operator itself is rate-independent; the stage's V -> x loop is
  rate-dependent because the hysteresis sits inside the second-order dynamics (the loop
  widens with frequency, as the paper's Figure 2 shows for the real stage);
* amplifier: gain 10, output (the stage voltage) clipped to -20..+120 V;
* sensor: strain gauge, y = q*round((x1 + noise)/q), Gaussian noise from a seeded numpy
  Generator;
* sampling: one command per sample Ts, held (ZOH).  Within a sample V is constant, so h is
  constant and the mechanics are integrated with fixed RK4 sub-steps.  When V changes at a
  sample instant, h follows the Bouc-Wen operator along the monotone transition from the old
  to the new voltage: dh/dV = A - B*sign(dV)*h - G*|h|, integrated in V with RK4.  Because
  the operator is rate-independent, this is the exact response to any monotone transition,
  however fast the amplifier slews.

The parameter sources and every assumption are listed in ``docs/stage.md``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
import sympy as sp

from pt_codegen.model.plant import plant_rhs

# --- the equations, once, symbolically ------------------------------------------------------

_h, _V, _x1, _x2 = sp.symbols("h V x1 x2", real=True)
_A, _B, _G, _a0, _a1, _b0, _gain = sp.symbols("A B G a0 a1 b0 gain", real=True)
_sigma = sp.Symbol("sigma", real=True)  # direction of the voltage transition, +1 or -1


def bouc_wen_rate(h: sp.Expr, dV: sp.Expr, A, B, G) -> sp.Expr:
    """The classical Bouc-Wen operator: h' = A*V' - B*|V'|*h - G*V'*|h| (dV = V')."""
    return A * dV - B * sp.Abs(dV) * h - G * dV * sp.Abs(h)


def bouc_wen_slope(h: sp.Expr, sigma: sp.Expr, A, B, G) -> sp.Expr:
    """dh/dV along a monotone voltage transition of direction sigma (+1 or -1), obtained by
    dividing :func:`bouc_wen_rate` by V' = sigma*w (w > 0)."""
    w = sp.Symbol("w", positive=True)
    slope = bouc_wen_rate(h, sigma * w, A, B, G) / (sigma * w)
    # sigma is +1 or -1: simplify each branch (|sigma*w| = w)
    return sp.Piecewise(
        (sp.simplify(slope.subs(sigma, 1)), sigma > 0),
        (sp.simplify(slope.subs(sigma, -1)), True),
    )


def stage_rhs(x1: sp.Expr, x2: sp.Expr, volts: sp.Expr, h: sp.Expr, a0, a1, b0, gain) -> tuple[sp.Expr, sp.Expr]:
    """Mechanics of the stage: the plant (2) driven by u_a = V/gain, with d = -a0*h."""
    return plant_rhs(x1, x2, volts / gain, -a0 * h, a0, a1, b0)


_u = sp.Symbol("u", real=True)

#: The stage's equations, once: name -> (arguments, expression).  The Python simulation below
#: lambdifies them; the sweep's batch simulator (:mod:`pt_codegen.sweep.cstage`) prints the very
#: same expressions as C.  ``slope``: dh/dV of the Bouc-Wen operator along a monotone transition;
#: ``mech``: (x1', x2') of the stage; ``nominal_acc``: x2' of the controllers' model (2) with d = 0.
EQUATIONS: dict[str, tuple[tuple[sp.Symbol, ...], object]] = {
    "slope": ((_h, _sigma, _A, _B, _G), bouc_wen_slope(_h, _sigma, _A, _B, _G)),
    "mech": ((_x1, _x2, _V, _h, _a0, _a1, _b0, _gain), list(stage_rhs(_x1, _x2, _V, _h, _a0, _a1, _b0, _gain))),
    "nominal_acc": ((_x1, _x2, _u, _a0, _a1, _b0), plant_rhs(_x1, _x2, _u, 0, _a0, _a1, _b0)[1]),
}
_SLOPE: Callable[..., float] = sp.lambdify(*EQUATIONS["slope"], modules="math")
_MECH: Callable[..., list] = sp.lambdify(*EQUATIONS["mech"], modules="math")
_NOMINAL_ACC: Callable[..., float] = sp.lambdify(*EQUATIONS["nominal_acc"], modules="math")


# --- parameters -----------------------------------------------------------------------------

#: Bouc-Wen shape parameters of a piezoelectric actuator as identified by Rakotondrabe and
#: used in the public supplementary code of Flores & Rakotondrabe, IEEE Control Systems
#: Letters 7 (2023), doi:10.1109/LCSYS.2022.3187127 (github.com/gfloresc/L-CSS-Bouc-Wen,
#: params_completo.m: A_h = 0.40648, B_h = G_h = 0.00833, d_p = 1.0773 um/V).  The ratio
#: A/d_p is kept; B and G [1/V] are per volt at the actuator, as there.  See docs/stage.md.
RAKOTONDRABE_BW = {"A_um_per_V": 0.40648, "B_per_V": 0.00833, "G_per_V": 0.00833, "d_p_um_per_V": 1.0773}


@dataclass(frozen=True)
class StageParams:
    """Everything the simulated stage knows.  Units: um, V (stage voltage unless said), s."""

    a0: float = 3.2066e6
    a1: float = 2372.0
    b0: float = 5.255e7
    amp_gain: float = 10.0                  # stage volts per volt of command (PI E-505)
    v_min: float = -20.0                    # stage voltage limits [V]
    v_max: float = 120.0
    bw_alpha: float = RAKOTONDRABE_BW["A_um_per_V"] / RAKOTONDRABE_BW["d_p_um_per_V"]  # A/d_p [-]
    bw_B: float = RAKOTONDRABE_BW["B_per_V"]  # [1/V]
    bw_G: float = RAKOTONDRABE_BW["G_per_V"]  # [1/V]
    noise_rms: float = 0.005                # strain-gauge noise [um] (assumption, docs/stage.md)
    quantum: float = 380.0 / 2**16          # 16-bit ADC over the 380 um travel [um]
    Ts: float = 1e-4                        # sample time [s]
    substeps: int = 4                       # RK4 sub-steps of the mechanics per sample
    dv_max: float = 0.25                    # largest RK4 step in V of the hysteresis jump [V]

    @property
    def d_p(self) -> float:
        """Nominal static gain per stage volt, b0/(a0*gain) [um/V]."""
        return self.b0 / (self.a0 * self.amp_gain)

    @property
    def bw_A(self) -> float:
        """A = alpha*d_p [um/V]."""
        return self.bw_alpha * self.d_p

    @property
    def u_limits(self) -> tuple[float, float]:
        """The command range the voltage limits leave: (v_min, v_max)/gain."""
        return self.v_min / self.amp_gain, self.v_max / self.amp_gain

    def with_(self, **kw) -> "StageParams":
        return replace(self, **kw)


def params_for(design, **overrides) -> StageParams:
    """Stage parameters with the design's nominal plant and sample time."""
    return StageParams(a0=design.param("a0"), a1=design.param("a1"), b0=design.param("b0"), Ts=design.Ts, **overrides)


# --- the simulated stage --------------------------------------------------------------------

def bouc_wen_jump(h: float, v0: float, v1: float, A: float, B: float, G: float, dv_max: float) -> float:
    """h after the voltage moves monotonically from v0 to v1 (RK4 in V, steps <= dv_max)."""
    dv = v1 - v0
    if dv == 0.0:
        return h
    sigma = 1.0 if dv > 0 else -1.0
    n = max(1, math.ceil(abs(dv) / dv_max))
    step = dv / n
    for _ in range(n):
        k1 = _SLOPE(h, sigma, A, B, G)
        k2 = _SLOPE(h + step / 2 * k1, sigma, A, B, G)
        k3 = _SLOPE(h + step / 2 * k2, sigma, A, B, G)
        k4 = _SLOPE(h + step * k3, sigma, A, B, G)
        h += step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return h


class PiezoStage:
    """The stage, one sample at a time: ``measure()`` then ``apply(u)``.

    State: position x1 [um], velocity x2 [um/s], Bouc-Wen state h [um], stage voltage V [V].
    The noise Generator is seeded, so a run is reproducible and every scheme can see the same
    noise sequence.
    """

    def __init__(self, params: StageParams, seed: int = 0) -> None:
        self.p = params
        self.seed = seed
        self.reset()

    def reset(self, x0: tuple[float, float] = (0.0, 0.0), h0: float = 0.0, v0: float = 0.0, seed: int | None = None) -> None:
        """Back to rest (or to x0, h0, v0) with a fresh noise Generator."""
        self.x1, self.x2 = float(x0[0]), float(x0[1])
        self.h = float(h0)
        self.volts = float(v0)
        self.t = 0.0
        self.rng = np.random.default_rng(self.seed if seed is None else seed)

    def measure(self) -> float:
        """The strain-gauge reading of x1 now: noise, then quantization."""
        p = self.p
        raw = self.x1 + p.noise_rms * self.rng.standard_normal()
        return p.quantum * round(raw / p.quantum) if p.quantum > 0 else raw

    def voltage_for(self, u: float) -> float:
        """Stage voltage for command u: amplifier gain, then the voltage limits."""
        p = self.p
        return min(max(p.amp_gain * u, p.v_min), p.v_max)

    def apply(self, u: float) -> float:
        """Hold command u over one sample; returns the stage voltage applied."""
        p = self.p
        v = self.voltage_for(u)
        self.h = bouc_wen_jump(self.h, self.volts, v, p.bw_A, p.bw_B, p.bw_G, p.dv_max)
        self.volts = v
        hs = p.Ts / p.substeps
        x1, x2, h = self.x1, self.x2, self.h
        args = (v, h, p.a0, p.a1, p.b0, p.amp_gain)
        for _ in range(p.substeps):
            a1_, b1_ = _MECH(x1, x2, *args)
            a2_, b2_ = _MECH(x1 + hs / 2 * a1_, x2 + hs / 2 * b1_, *args)
            a3_, b3_ = _MECH(x1 + hs / 2 * a2_, x2 + hs / 2 * b2_, *args)
            a4_, b4_ = _MECH(x1 + hs * a3_, x2 + hs * b3_, *args)
            x1 += hs / 6 * (a1_ + 2 * a2_ + 2 * a3_ + a4_)
            x2 += hs / 6 * (b1_ + 2 * b2_ + 2 * b3_ + b4_)
        self.x1, self.x2 = x1, x2
        self.t += p.Ts
        return v

    def lumped_disturbance(self, u_model: float) -> float:
        """The true d of (2) now, relative to the controllers' model driven by u_model:
        x2' minus the nominal (2) with d = 0.  Hysteresis plus any voltage clipping (it does not
        depend on x1, x2)."""
        p = self.p
        _, acc = _MECH(self.x1, self.x2, self.volts, self.h, p.a0, p.a1, p.b0, p.amp_gain)
        return acc - _NOMINAL_ACC(self.x1, self.x2, u_model, p.a0, p.a1, p.b0)


def open_loop_response(params: StageParams, volts: np.ndarray, x0: tuple[float, float] = (0.0, 0.0)) -> dict[str, np.ndarray]:
    """Drive the stage with the voltage sequence ``volts`` (one per sample, no noise read):
    returns t, V, x1 (true) and h.  Used for the hysteresis-loop figure and the tests."""
    st = PiezoStage(params)
    st.reset(x0)
    n = len(volts)
    x = np.empty(n)
    h = np.empty(n)
    for k, v in enumerate(volts):
        st.apply(float(v) / params.amp_gain)
        x[k], h[k] = st.x1, st.h
    return {"t": (np.arange(n) + 1) * params.Ts, "V": np.clip(np.asarray(volts, float), params.v_min, params.v_max), "x1": x, "h": h}
