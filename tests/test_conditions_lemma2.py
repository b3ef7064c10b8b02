"""delta_s of (29) derived, not typed (issue 10 item 9): Lemma 2 read off the bounded part of
V_s', its residue asserted, the derived delta_s and its maximiser s* = sigma*chi* against an
independent numerical maximisation, and a changed derivation that must fail loudly."""
from __future__ import annotations

import types

import numpy as np
import pytest
import scipy.optimize
import sympy as sp

from pt_codegen.analysis.conditions.ptsmc import lemma2_value, signal_symbols, sliding_derivation
from pt_codegen.design.design import load_design
from pt_codegen.model.schemes import pteso_ptsmc as scheme

P = scheme.symbols()


def _numbers(preset: str) -> dict:
    d = load_design("pteso_ptsmc", preset)
    return {getattr(P, k): float(d.param(k)) for k in vars(P)}


@pytest.mark.parametrize("preset", ["sim-a", "exp"])
def test_delta_s_is_the_numerical_maximum(preset):
    """sup over s and Gamma2 in [1/(T2 + mu2), 1/mu2] of V_s' + eta_s Gamma2 V_s at the worst
    |dtilde| = k2 (from the derived closed loop F of (28), maximised by scipy, no Lemma 2) equals
    the derived delta_s to 1e-9 relative, attained at the derived s* = chi*·k0 (to 1e-6)."""
    der = sliding_derivation(scheme)
    q = signal_symbols()
    nums = _numbers(preset)
    k1, k2, T2, mu2 = (nums[getattr(P, k)] for k in ("k1", "k2", "T2", "mu2"))
    F = sp.lambdify((q.S, q.dtilde, q.G2), der.F.xreplace(nums))

    def bounded(s: float, G2: float) -> float:  # V_s' + eta_s*Gamma2*s^2/2 with dtilde = k2 sign(s)
        return s * F(s, k2 * np.sign(s), G2) + k1 * G2 * s**2

    best = None
    for G2 in np.linspace(1 / (T2 + mu2), 1 / mu2, 9):
        scale = nums[P.k0]
        grid = np.linspace(1e-3, 20.0, 2001)  # a coarse search in s/k0, then Brent around its best point
        x0 = grid[int(np.argmax([bounded(x * scale, G2) for x in grid]))]
        r = scipy.optimize.minimize_scalar(lambda x: -bounded(x * scale, G2), bounds=(x0 - 0.01, x0 + 0.01), method="bounded",
                                           options={"xatol": 1e-12})
        if best is None or -r.fun > best[0]:
            best = (-r.fun, r.x * scale, G2)
    delta = float(der.delta_s.xreplace({**lemma2_value(), **nums}))
    s_star = float(der.delta_s_argmax.xreplace({**lemma2_value(), **nums}))
    assert abs(best[0] - delta) <= 1e-9 * delta, (best, delta)
    assert abs(best[1] - s_star) <= 1e-6 * s_star, (best, s_star)
    assert best[2] == 1 / mu2
    assert der.lemma2_residue == 0


def _planted(law) -> types.ModuleType:
    """pteso_ptsmc with another control law (a fresh module: sliding_derivation caches per scheme)."""
    mod = types.ModuleType("planted_scheme")
    mod.__dict__.update({k: v for k, v in vars(scheme).items() if not k.startswith("__")})
    mod.control_law = law
    return mod


def test_changed_tanh_term_makes_the_residue_assertion_fail():
    """Planted: the law's k2*tanh(s/k0) halved.  The bounded part of V_s' is then
    Gamma2*k2*(|s| - s*tanh(s/k0)/2), not of Lemma 2's form: the residue is not 0 and the
    derivation raises instead of reporting a delta_s."""
    def law(P_, *a):
        s = a[8]
        return scheme.control_law(P_, *a) + P_.k2 * sp.tanh(s / P_.k0) / (2 * P_.b0)
    with pytest.raises(AssertionError, match="residue"):
        sliding_derivation(_planted(law))


def test_delta_s_follows_the_derivation_not_a_typed_form():
    """Planted: tanh(s/k0) replaced by tanh(2s/k0).  The derivation reads sigma = k0/2 off the
    law, so delta_s becomes c*·k0·k2/(2 mu2) and s* = chi*·k0/2: nothing typed stays behind."""
    def law(P_, x1, x2, dhat, xd_ddot, e1, e2, z1, z2, s, G2, dG2, ddG2):
        base = scheme.control_law(P_, x1, x2, dhat, xd_ddot, e1, e2, z1, z2, s, G2, dG2, ddG2)
        return base + P_.k2 * (sp.tanh(s / P_.k0) - sp.tanh(2 * s / P_.k0)) / P_.b0
    der = sliding_derivation(_planted(law))
    ref = sliding_derivation(scheme)
    assert sp.simplify(der.delta_s - ref.delta_s / 2) == 0
    assert sp.simplify(der.delta_s_argmax - ref.delta_s_argmax / 2) == 0
