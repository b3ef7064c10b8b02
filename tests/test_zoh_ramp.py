"""design.estimate = "ramp": the observer's steady error direction under a ramp of d, derived
symbolically (pt_codegen.model.zoh_ramp), against the error recursion iterated in numbers."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from pt_codegen.model import zoh_ramp
from pt_codegen.model.zoh import zoh_data

#: exp's plant, Ts, and an observer gain of its steady phase (rho*Ts = 0.1, roots of s^3+16s^2+20s+25)
DATA = zoh_data(3.2066e6, 2372.0, 5.255e7, 1e-4, [1.0, 16.0, 20.0, 25.0])


def _gains(rho_ts: float) -> np.ndarray:
    """Ackermann's gain placing exp(r_i*rho*Ts) for the observer polynomial (numpy)."""
    roots = np.roots([1.0, 16.0, 20.0, 25.0]) * rho_ts
    coeffs = np.real(np.poly(np.exp(roots)))
    phi = np.array(DATA.phi)
    C = np.array([[1.0, 0.0, 0.0]])
    O = np.vstack([C, C @ phi, C @ phi @ phi])
    chi = sum(c * np.linalg.matrix_power(phi, 3 - k) for k, c in enumerate(coeffs))
    return chi @ np.linalg.solve(O, np.array([0.0, 0.0, 1.0]))


def _derived(L: np.ndarray, w: np.ndarray) -> np.ndarray:
    m = zoh_ramp.ramp_direction([[sp.Float(x) for x in r] for r in DATA.phi], [sp.Float(x) for x in L],
                                [sp.Float(x) for x in w])
    return np.array([float(x) for x in m])


@pytest.mark.parametrize("rho_ts", [0.1, 0.275])
def test_ramp_direction_is_where_the_error_settles(rho_ts):
    """e+ = (Phi - L C) e + w, iterated 5000 times from 0, settles along m = e/e1."""
    L = _gains(rho_ts)
    w = np.array(DATA.gam)[:, 2]
    A = np.array(DATA.phi) - np.outer(L, [1.0, 0.0, 0.0])
    e = np.zeros(3)
    for _ in range(5000):
        e = A @ e + w
    assert np.allclose(_derived(L, w), e / e[0], rtol=1e-9)


def test_ramp_check_catches_a_wrong_injection():
    """Planted defect: the ramp fed to the derivation in d's row alone (what the ramp adds to x1
    and x2 within the sample left out) -> the settled direction differs."""
    L = _gains(0.1)
    A = np.array(DATA.phi) - np.outer(L, [1.0, 0.0, 0.0])
    e = np.zeros(3)
    for _ in range(5000):
        e = A @ e + np.array(DATA.gam)[:, 2]
    w_d_only = np.array([0.0, 0.0, DATA.gam[2][2]])
    assert not np.allclose(_derived(L, w_d_only), e / e[0], rtol=1e-6)
