"""The zoh observer's gain L(rho) as the emitted step computes it, against a 50-digit mpmath
reference (issue 10 item 9): expm1 and the (Phi - I)^k basis keep every gain to a few float32
ulps for rho from 100 to 5000 (the Phi-basis formula it replaced, whose L3 = w3*(1 + c1 + c2 + c3)
cancels, breaks the same tolerance by orders of magnitude)."""
from __future__ import annotations

import numpy as np
import pytest

from pt_codegen.design.design import load_design
from pt_codegen.analysis.zoh_accuracy import gain_errors, phi_basis_errors

RHOS = [float(r) for r in np.geomspace(100.0, 5000.0, 13)] + [500.0]
#: relative error allowed (of each gain, against the larger of the gain and the error-map entry it sets)
TOL = {"single": 1e-6, "double": 4e-15}


def _design(preset: str, precision: str):
    d = load_design("pteso_ptsmc", preset)
    return d.with_values(design__precision="single") if precision == "single" else d


@pytest.mark.parametrize("precision", ["single", "double"])
@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_emitted_gain_is_accurate(preset, precision):
    """The printed reference's L (bit for bit the C's) is within TOL at every rho, 500 included."""
    errs = gain_errors(_design(preset, precision), RHOS)
    worst = max(errs, key=lambda e: e.worst)
    assert worst.worst <= TOL[precision], worst
    assert max(e.rel[2] for e in errs) <= TOL[precision]  # L3 on its own: it never passes through 0


@pytest.mark.parametrize("precision", ["single", "double"])
@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_the_phi_basis_formula_fails_the_same_tolerance(preset, precision):
    """The check can fail: the former formulation (constants and c1..c3 rounded to the format,
    L = Ack0 + c1*Ack1 + c2*Ack2 + c3*Ack3) misses TOL by far at rho = 100 and 500."""
    errs = phi_basis_errors(_design(preset, precision), [100.0, 500.0])
    assert all(e.worst > 5 * TOL[precision] for e in errs), errs
