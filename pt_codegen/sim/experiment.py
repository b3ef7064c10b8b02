"""The experiment section (4.2) on the simulated stage: a generated controller (C, through
cffi) sampled at Ts, reading the strain gauge, driving the hysteretic stage of :mod:`.stage`.

Per sample k (t_k = k*Ts): read y_k (noise, quantization), evaluate x_d and its derivatives at
t_k, step the controller, hold its u_k over [t_k, t_k + Ts).  No velocity is measured: a
design whose step needs ``v`` is refused.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pt_codegen.sim import metrics
from pt_codegen.design.design import Design
from pt_codegen.model.signals import Signal
from pt_codegen.core.spec import DesignError
from pt_codegen.model.stage import PiezoStage, StageParams, params_for
from pt_codegen.toolchain.steppers import make_stepper


@dataclass(frozen=True)
class Windows:
    """Where each experiment figure is taken (seconds from the start of the run).

    MPTE over the steady window [t_steady, t_end]; IAE and ITAE over the whole run [0, t_end]
    (they weigh the transient too, which is what ITAE is for); peak and RMS of u over the whole
    run (Figure 9 shows the peak, which the transient sets); total variation of u over the whole
    run and over the steady window; max |y - xhat1| over the whole run.
    """

    t_end: float = 1.0
    t_steady: float = 0.2


@dataclass
class StageRun:
    """Time series of one run on the simulated stage, and its figures."""

    label: str
    scheme: str
    signal: str
    t: np.ndarray
    x1: np.ndarray      # true position [um]
    x2: np.ndarray      # true velocity [um/s]
    y: np.ndarray       # strain-gauge reading [um]
    xd: np.ndarray
    u: np.ndarray       # controller output [V, amplifier input]
    volts: np.ndarray   # stage voltage applied [V]
    dhat: np.ndarray
    d: np.ndarray       # true lumped disturbance relative to the nominal model [um/s^2]
    xhat1: np.ndarray
    h: np.ndarray       # Bouc-Wen state [um]
    status: np.ndarray
    metrics: dict = field(default_factory=dict)

    @property
    def e1(self) -> np.ndarray:
        """Measured tracking error y - x_d (what the paper's experiment can see)."""
        return self.y - self.xd

    @property
    def e1_true(self) -> np.ndarray:
        """True tracking error x1 - x_d."""
        return self.x1 - self.xd


def run_metrics(run: StageRun, w: Windows) -> dict[str, float]:
    """The figures of Table 2 and Figure 9 (and a few more) with the windows of ``w``."""
    t, e, u = run.t, run.e1, run.u
    return {
        "mpte": metrics.mpte(t, e, w.t_steady, None),
        "mpte_true": metrics.mpte(t, run.e1_true, w.t_steady, None),
        "max_abs_e1_whole": metrics.mpte(t, e, None, None),
        "iae": metrics.iae(t, e),
        "itae": metrics.itae(t, e),
        "u_peak": metrics.peak(u),
        "u_rms": metrics.rms(u),
        "u_total_variation": metrics.total_variation(u),
        "u_total_variation_steady": metrics.total_variation_in(t, u, w.t_steady, None),
        "u_sign_flip_fraction_steady": metrics.sign_flip_fraction(u[metrics.window_mask(t, w.t_steady, None)]),
        "max_abs_y_minus_xhat1": metrics.mpte(t, run.y - run.xhat1, None, None),
        "max_abs_dtilde_steady": metrics.mpte(t, run.d - run.dhat, w.t_steady, None),
        "max_abs_d": metrics.peak(run.d),
        "volts_saturated_fraction": float(np.mean((run.volts <= -19.999999) | (run.volts >= 119.999999))),
        "bad_status_samples": int(np.sum(run.status != 0)),
    }


def simulate_on_stage(design: Design, signal: Signal, windows: Windows = Windows(), seed: int = 1,
                      stage: StageParams | None = None, backend: str = "c", stepper=None,
                      x0: tuple[float, float] = (0.0, 0.0)) -> StageRun:
    """Closed loop of ``design``'s generated step with the simulated stage, tracking ``signal``
    from the initial position and velocity ``x0`` (the stage at rest otherwise: h = 0, V = 0)."""
    params = stage or params_for(design)
    if abs(params.Ts - design.Ts) > 1e-15:
        raise DesignError(f"{design.name}: sample time {design.Ts!r} differs from the stage's {params.Ts!r}")
    stepper = stepper or make_stepper(design, backend)
    if "v" in stepper.inputs:
        raise DesignError(f"{design.name}: its step needs a measured velocity 'v'; the stage measures position only "
                          "(use a design with design.velocity = \"estimated\")")
    stepper.reset()
    plant = PiezoStage(params, seed)
    plant.reset(x0)
    ref = signal.numeric()
    n = int(round(windows.t_end / params.Ts)) + 1
    rec = np.zeros((n, 12))
    for k in range(n):
        t = k * params.Ts
        y = plant.measure()
        xd, xd_dot, xd_ddot = ref(t)
        status, out = stepper.step({"y": y, "xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot})
        u = out["u"]
        x1, x2 = plant.x1, plant.x2
        v = plant.apply(u)
        # h, V and d of the sample just started (held over [t, t + Ts)); d does not depend on x
        rec[k] = (t, x1, x2, y, xd, u, v, out["dhat"], plant.lumped_disturbance(u), out["xhat1"], plant.h, status)
    run = StageRun(f"{design.scheme} / {signal.title}", design.scheme, signal.name,
                   rec[:, 0], rec[:, 1], rec[:, 2], rec[:, 3], rec[:, 4], rec[:, 5], rec[:, 6],
                   rec[:, 7], rec[:, 8], rec[:, 9], rec[:, 10], rec[:, 11].astype(int))
    run.metrics = run_metrics(run, windows)
    return run

