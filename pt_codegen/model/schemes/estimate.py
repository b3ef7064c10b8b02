"""The estimate the implicit law reads (design.estimate, design.ramp_gain) and their defaults.

One place for the options the lowering (:mod:`pt_codegen.lowering.discretize`), the scheme's
specs and the robustness scoreboard read; the correction itself is derived in
:mod:`pt_codegen.model.zoh_ramp` and lowered by the zoh observer.
"""
from __future__ import annotations

import sympy as sp


#: design.estimate: the observer's estimate as the law reads it, ``prior`` (as it stands) or
#: ``ramp`` (corrected along its steady error under a ramp of d, :mod:`pt_codegen.model.zoh_ramp`,
#: the innovation low-passed with the gain design.ramp_gain).  The defaults
#: (:func:`default_estimate`, :data:`RAMP_GAIN_DEFAULT`), picked on the robustness scoreboard
#: (docs/robustness.md): ramp with the zoh observer and the implicit
#: law, with the largest ramp_gain of 1, 0.4, 0.2, 0.1, 0.05, 0.02 that (a) never runs away with
#: the command one sample off the planned delay, (b) is no worse than prior under noise sigma =
#: 1e-2 um on y with no design.noise_std stated, (c) leaves the simulated stage's 5 Hz run
#: unflagged by the report's rules where the stage runs: 1/50 with the velocity measured (sim-a:
#: 0.05 runs away with delay-0 code applied a sample late, 8.9e3 um), 1/10 with it estimated
#: (exp: 0.2 gives 0.0209 um under noise against prior's 0.0181).  Measured there: sim-a nominal
#: 2.27e-5 -> 3.6e-6 um, planned delay 1 1.8e-3 -> 6.9e-4 um, noise as prior's (1.04e-3,
#: 0.0105 um); exp nominal 7.97e-3 -> 5.0e-4 um, a command one sample off the planned delay
#: either way without chattering, the simulated stage's max|e1| from T2 0.161 -> 0.043 um at
#: 5 Hz and 0.642 -> 0.106 um at 20 Hz (docs/reproduction).  The unfiltered
#: correction (ramp_gain = 1) carries the sensor's noise into the law through the innovation
#: times m (delay-1 code on sim-a under sigma = 1e-3 um: 8.3e-3 um, prior 2.7e-3).
ESTIMATES = ("prior", "ramp")
#: design.ramp_gain where the design does not set it, by design.velocity (see above).
RAMP_GAIN_DEFAULT = {"measured": sp.Rational(1, 50), "estimated": sp.Rational(1, 10)}


def ramp_possible(values: dict) -> bool:
    """The ramp estimate's law can be built: the zoh observer (its gains give the direction) and
    the implicit law (which reads the estimate)."""
    return (values.get("design.discretization", "zoh") == "zoh"
            and values.get("design.controller", "implicit") == "implicit")


def default_estimate(values: dict) -> str:
    """design.estimate where the design does not set it: ramp where :func:`ramp_possible`, else
    prior (see :data:`ESTIMATES`)."""
    return "ramp" if ramp_possible(values) else "prior"


def ramp_gain(values: dict) -> sp.Expr:
    """The gain of the ramp estimate's innovation low-pass (design.ramp_gain; 1: none; default
    :data:`RAMP_GAIN_DEFAULT` by design.velocity)."""
    g = values.get("design.ramp_gain")
    return RAMP_GAIN_DEFAULT[values.get("design.velocity", "measured")] if g is None else sp.nsimplify(g)


def estimate_is_ramp(values: dict) -> bool:
    """Whether the law reads the ramp-corrected estimate (design.estimate; :func:`default_estimate`)."""
    return values.get("design.estimate", default_estimate(values)) == "ramp"
