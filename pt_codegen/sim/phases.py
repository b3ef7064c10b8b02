"""Where a generated step switches the phases of Gamma1 and Gamma2, read from its outputs.

Gamma(t) = 1/(T + mu - t) before T and 1/mu from T on (Definition 2).  Through the public API
only: with e1 = 1 and e2 = 0 (the observer's xh1 set to y: no innovation) the step's outputs are rho = rho0*Gamma1 and
s = dGamma2 + c1*Gamma2 + c2*Gamma2^2, which equal rho0/mu1 and c1/mu2 + c2/mu2^2 exactly (to
rounding) once the phase has switched; one sample earlier rho is off by Ts/mu1 and s by more,
so the two cannot be confused.  Works for any stepper of :mod:`.steppers` (C or Python, double
or float32).
"""
from __future__ import annotations

#: Relative tolerance of "equal to the constant phase's value": float32 rounding is ~1e-7.
REL = 1e-6


def probe_inputs(stepper) -> dict[str, float]:
    """e1 = y - xd = 1 and e2 = 0 (v = 0 where measured; xh2 = 0 after init where estimated)."""
    inp = {"y": 1.0, "xd": 0.0, "xd_dot": 0.0, "xd_ddot": 0.0}
    if "v" in stepper.inputs:
        inp["v"] = 0.0
    return inp


def constant_phases(stepper, tick: int) -> tuple[bool, bool]:
    """(Gamma1 constant, Gamma2 constant) in the step taken at counter value ``tick``
    (the stepper is reset; its parameters are used as set)."""
    p = stepper.params
    stepper.reset()
    inp = probe_inputs(stepper)
    # the observer's position estimate at y: a zero innovation, so no d_hat' enters the velocity
    # bias (design.bias = dhat_rate) and e2 stays 0
    stepper.set_state({"tick": tick, **({"xh1": inp["y"]} if "xh1" in stepper.state() else {})})
    status, out = stepper.step(inp)
    if status != 0:
        raise RuntimeError(f"probe step at tick {tick} returned status {status}")
    rho_const = p.rho0 / p.mu1
    s_const = p.c1 / p.mu2 + p.c2 / p.mu2**2
    return abs(out["rho"] - rho_const) <= REL * rho_const, abs(out["s"] - s_const) <= REL * s_const


def switch_samples(stepper, around: tuple[int, int], width: int = 3) -> tuple[int | None, int | None]:
    """First sample of the constant phase of Gamma1 and of Gamma2, searched within ``width``
    samples of ``around`` = (T1/Ts, T2/Ts); None where not found there."""
    out = []
    for which, k0 in enumerate(around):
        ks = [k for k in range(max(k0 - width, 0), k0 + width + 1) if constant_phases(stepper, k)[which]]
        out.append(ks[0] if ks else None)
    stepper.reset()
    return out[0], out[1]
