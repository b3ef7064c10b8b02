"""Closed-loop simulation against closed forms and the independent figures of paper-notes §5."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import require_compiler
from pt_codegen.design.design import load_design
from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled


@pytest.fixture(scope="module")
def cont_a():
    return simulate_continuous(load_design("pteso_ptsmc", "sim-a"))


def test_continuous_matches_closed_form_steady_state(cont_a):
    """Late in the run (rho = rho0/mu1 = 2750 constant, u smooth) d - d_hat is the disturbance
    filtered by G(s) = [(sI - A)^-1 e3]_3 * s, A = [[-l1 rho,1,0],[-l2 rho^2,0,1],[-l3 rho^3,0,0]]
    (measured velocity: the error dynamics are exactly linear).  Amplitude over the last period
    within 2 % of 5e5*|G(j 20 pi)| (the trajectory still carries a small transient)."""
    d = load_design("pteso_ptsmc", "sim-a")
    rho = d.param("rho0") / d.param("mu1")
    l1, l2, l3 = (d.param(k) for k in ("l1", "l2", "l3"))
    A = np.array([[-l1 * rho, 1, 0], [-l2 * rho**2, 0, 1], [-l3 * rho**3, 0, 0]])
    w = 2 * np.pi * d.get("scenario.d_frequency")
    G = (np.linalg.solve(1j * w * np.eye(3) - A, np.array([0, 0, 1])) * 1j * w)[2]
    expected = d.get("scenario.d_amplitude") * abs(G)
    r = cont_a
    mask = r.t >= r.t[-1] - 1 / d.get("scenario.d_frequency")
    amp = np.max(np.abs((r.d - r.dhat)[mask]))
    assert amp == pytest.approx(expected, rel=0.02)


def test_continuous_near_paper_notes_figures(cont_a):
    """paper-notes §5 (independent implementation, continuous, sim-a, x0 = [5,0]):
    max |d - d_hat| after T1 = 1.52e4 (within 3 %), max |e1| after T2 about 5e-4 um (within 20 %)."""
    m = cont_a.metrics
    assert m["max_abs_dtilde_after_T1"] == pytest.approx(1.52e4, rel=0.03)
    assert m["max_abs_e1_after_T2"] == pytest.approx(5e-4, rel=0.2)


def test_sampled_zoh_keeps_continuous_accuracy_and_rk4_does_not():
    """paper-notes §5, sampled at 10 kHz: the zoh observer reaches max |d - d_hat| ~1.75e4
    (within 5 %), RK4 1.7e5..6.8e5, forward Euler diverges (the C reports BAD_RESULT and holds)."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a")
    zoh = simulate_sampled(d)
    assert zoh.metrics["max_abs_dtilde_after_T1"] == pytest.approx(1.75e4, rel=0.05)
    rk4 = simulate_sampled(d.with_values(design__discretization="rk4"))
    assert 1.5e5 < rk4.metrics["max_abs_dtilde_after_T1"] < 7.5e5
    eul = simulate_sampled(d.with_values(design__discretization="euler"), t_end=0.05)
    assert not eul.metrics["max_abs_dtilde_after_T1"] < 1e7


def test_sampled_sliding_loop_chatters_and_larger_k0_cures_it():
    """Ts*Gamma2max*(k1 + k2/k0) = 3.53 > 2 for sim-a: the sampled command chatters (total
    variation several times the continuous one); k0 = 1e4 (1.20 < 2) removes most of it."""
    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__controller="explicit")
    cont = simulate_continuous(d, t_end=0.3)
    samp = simulate_sampled(d)
    assert samp.metrics["u_total_variation"] > 4 * cont.metrics["u_total_variation"]
    d2 = d.with_values(controller__k0=1e4)
    samp2 = simulate_sampled(d2)
    cont2 = simulate_continuous(d2, t_end=0.3)
    assert samp2.metrics["u_total_variation"] < 2 * cont2.metrics["u_total_variation"]


def test_prescribed_time_whatever_the_initial_state():
    """Both initial states of §4.1 ([5,0] and [20,0]) reach |e1| < 0.05 um by T2 in sampled
    simulation (continuous: < 1e-3 um)."""
    require_compiler("gcc")
    for preset in ("sim-a", "sim-b"):
        d = load_design("pteso_ptsmc", preset)
        for x0 in ((5.0, 0.0), (20.0, 0.0)):
            assert simulate_sampled(d, x0).metrics["max_abs_e1_after_T2"] < 0.05
            assert simulate_continuous(d, x0, t_end=0.2).metrics["max_abs_e1_after_T2"] < 1e-3
