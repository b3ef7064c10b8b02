"""The simulated piezo stage (pt_codegen.model.stage): hysteresis, rate dependence, sensor, limits,
and the accuracy of its integration."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from pt_codegen.model.stage import PiezoStage, StageParams, bouc_wen_jump, open_loop_response

P = StageParams()


def _loop_area(params: StageParams, f: float, vmax: float = 12.0) -> float:
    """Area of the second full V -> x loop of a 0..vmax raised-cosine voltage at f Hz."""
    n = int(round(2.0 / f / params.Ts))
    t = np.arange(n) * params.Ts
    v = vmax / 2 * (1 - np.cos(2 * np.pi * f * t))
    r = open_loop_response(params, v)
    m = t >= 1.0 / f
    return abs(float(np.trapezoid(r["x1"][m], r["V"][m])))


def test_hysteresis_loop_has_area_at_low_frequency():
    """At 1 Hz (the dynamics are ~285 Hz) a linear stage (alpha = 0) encloses only the ellipse
    of its phase lag, pi*Va*Xa*sin(phi) with phi = -arg G(j w) - w*Ts/2, G = b0/10/(s^2 + a1 s
    + a0) (an independent formula; open_loop_response pairs x at the end of sample k with the
    voltage V_k held over it, i.e. the held voltage's mid-sample time is Ts/2 later than the
    plotted V_k, which takes w*Ts/2 off the lag).  3 % covers the trapezoidal sum.  With hysteresis the loop is at least 4x that (measured
    about 6.6x): the Bouc-Wen term adds area."""
    w = 2 * np.pi * 1.0
    g = P.b0 / P.amp_gain / complex(P.a0 - w**2, P.a1 * w)
    ellipse = np.pi * 6.0 * abs(g) * 6.0 * math.sin(-np.angle(g) - w * P.Ts / 2)
    without = _loop_area(P.with_(bw_alpha=0.0), 1.0)
    assert without == pytest.approx(ellipse, rel=0.03)
    assert _loop_area(P, 1.0) > 4 * without


def test_loop_is_rate_dependent():
    """The V -> x loop widens with frequency (the hysteresis sits inside the dynamics): the
    20 Hz and 50 Hz loops enclose more area than the 1 Hz loop, strictly increasing, by more
    than 2x at 50 Hz (measured ratio about 4)."""
    areas = [_loop_area(P, f) for f in (1.0, 5.0, 20.0, 50.0)]
    assert all(a < b for a, b in zip(areas, areas[1:]))
    assert areas[-1] > 2 * areas[0]


def test_bouc_wen_operator_itself_is_rate_independent():
    """The operator depends on the voltage path, not its speed: walking 0 -> 12 -> 3 V in
    3 jumps or in 3000 small steps ends at the same h (to 1e-9 um; the RK4-in-V error of the
    coarse walk is far below that at dv_max = 0.25 V)."""
    A, B, G = P.bw_A, P.bw_B, P.bw_G
    coarse = 0.0
    for v0, v1 in ((0.0, 12.0), (12.0, 3.0)):
        coarse = bouc_wen_jump(coarse, v0, v1, A, B, G, P.dv_max)
    fine, v = 0.0, 0.0
    for target in (12.0, 3.0):
        for w in np.linspace(v, target, 1501)[1:]:
            fine = bouc_wen_jump(fine, v, float(w), A, B, G, P.dv_max)
            v = float(w)
    assert coarse == pytest.approx(fine, abs=1e-9)


def test_bouc_wen_jump_matches_closed_form_on_one_branch():
    """From h0 >= 0 rising, dh/dV = A - (B + G) h, so h = h* + (h0 - h*) exp(-(B+G) dV) with
    h* = A/(B+G) (an independent formula, solved by hand).  RK4 in V with 0.25 V steps is
    accurate to ~1e-12 relative here; the tolerance 1e-9 um leaves margin."""
    A, B, G = P.bw_A, P.bw_B, P.bw_G
    h0, dv = 0.5, 37.0
    hs = A / (B + G)
    exact = hs + (h0 - hs) * math.exp(-(B + G) * dv)
    assert bouc_wen_jump(h0, 10.0, 10.0 + dv, A, B, G, 0.25) == pytest.approx(exact, abs=1e-9)


def test_mechanics_match_the_matrix_exponential():
    """With hysteresis off, the stage is the linear plant (2) under a held voltage: its state
    after 2000 samples of a 50 V step equals expm of the augmented system (exact ZOH).  4 RK4
    sub-steps of 25 us against eigenvalues of ~1790 rad/s give a relative error ~1e-9; the
    tolerance is 1e-7 relative."""
    p = P.with_(bw_alpha=0.0, noise_rms=0.0, quantum=0.0)
    st = PiezoStage(p)
    for _ in range(2000):
        st.apply(5.0)
    Ac = np.array([[0.0, 1.0, 0.0], [-p.a0, -p.a1, p.b0 * 5.0], [0.0, 0.0, 0.0]])
    x = expm(Ac * 2000 * p.Ts) @ np.array([0.0, 0.0, 1.0])
    assert st.x1 == pytest.approx(x[0], rel=1e-7)
    assert st.x2 == pytest.approx(x[1], rel=1e-7, abs=1e-6)


def test_static_displacement_is_d_p_V_minus_h():
    """After the transient of a 30 V step, x1 = d_p*V - h (the static Bouc-Wen actuator form):
    to 1e-6 um after 50 ms (the slowest mode decays as exp(-~1400 t))."""
    st = PiezoStage(P.with_(noise_rms=0.0, quantum=0.0))
    for _ in range(500):
        st.apply(3.0)
    assert st.volts == 30.0
    assert st.x1 == pytest.approx(P.d_p * 30.0 - st.h, abs=1e-6)
    assert st.h > 0


def test_noise_is_seeded_and_reproducible():
    """Same seed: identical readings, bit for bit; another seed: different readings."""
    def readings(seed):
        st = PiezoStage(P, seed=seed)
        out = []
        for _ in range(200):
            out.append(st.measure())
            st.apply(0.5)
        return np.array(out)

    a, b, c = readings(7), readings(7), readings(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_noise_level():
    """At rest the reading error has std sqrt(sigma^2 + q^2/12) (noise plus uniform rounding):
    within 3 % over 20000 samples (the sampling error of a std is ~0.5 % there)."""
    st = PiezoStage(P, seed=3)
    st.reset((3.3, 0.0))
    errs = np.array([st.measure() - 3.3 for _ in range(20000)])
    assert np.std(errs) == pytest.approx(math.hypot(P.noise_rms, P.quantum / math.sqrt(12)), rel=0.03)


def test_quantization_step():
    """Without noise every reading is an integer multiple of q, within q/2 of the truth."""
    p = P.with_(noise_rms=0.0)
    st = PiezoStage(p)
    for x in np.linspace(-3.0, 17.0, 101):
        st.reset((float(x), 0.0))
        y = st.measure()
        assert abs(y / p.quantum - round(y / p.quantum)) < 1e-9
        assert abs(y - x) <= p.quantum / 2 + 1e-12


def test_voltage_saturation():
    """The amplifier (x10) output is clipped to -20..+120 V: commands of 50 V and -10 V give
    120 V and -20 V; a command inside the range gives exactly 10x."""
    st = PiezoStage(P)
    assert st.apply(50.0) == 120.0 and st.volts == 120.0
    assert st.apply(-10.0) == -20.0
    assert st.apply(1.25) == 12.5
    assert P.u_limits == (-2.0, 12.0)


def test_lumped_disturbance_is_the_hysteresis_term():
    """Inside the limits, d relative to the nominal model is exactly -a0*h (to rounding of
    numbers ~1e7: 1e-6 relative); when the voltage clips, it adds b0*(V/10 - u)."""
    st = PiezoStage(P)
    st.apply(1.0)
    assert st.lumped_disturbance(1.0) == pytest.approx(-P.a0 * st.h, rel=1e-6)
    st.apply(20.0)
    assert st.lumped_disturbance(20.0) == pytest.approx(-P.a0 * st.h + P.b0 * (12.0 - 20.0), rel=1e-6)
