"""Run-time behaviour of the generated step: status codes, the counter, limits, retuning."""
from __future__ import annotations

import math

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.toolchain.steppers import CStepper, PyStepper


#: Double and float32 builds of a measured-velocity and an estimated-velocity (limited) design.
DESIGNS = ["pteso_ptsmc_sim_a", "pteso_ptsmc_sim_a_f32", "pteso_ptsmc_exp", "pteso_ptsmc_exp_f32"]
HELD = ("xh1", "xh2", "xh3", "u_prev")


def steppers(name: str):
    require_compiler("gcc")
    return [CStepper(GENERATED / name), PyStepper(GENERATED / name)]


def inputs(y=1.0, v=0.0, xd=0.5, xd_dot=0.0, xd_ddot=0.0):
    return {"y": y, "v": v, "xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot}


def assert_rejected_safely(s, bad_inputs: dict, status_expected: int) -> None:
    """One good sample, then ``bad_inputs``: the status is ``status_expected``, u is the last
    applied command, the outputs report the estimate at the start of the sample, time
    advances; the next good sample is processed normally (the state stays usable).  (What the
    estimate does over the rejected sample is tested below.)"""
    status, out = s.step(inputs())
    assert status == 0
    before = s.state()
    status, out2 = s.step(bad_inputs)
    assert status == status_expected
    assert out2["u"] == out2["u_raw"] == out["u"] == before["u_prev"]
    assert (out2["xhat1"], out2["xhat2"], out2["dhat"]) == (before["xh1"], before["xh2"], before["xh3"])
    after = s.state()
    assert after["u_prev"] == before["u_prev"] and after["xh3"] == before["xh3"]
    assert all(math.isfinite(after[k]) for k in HELD)
    assert after["tick"] == before["tick"] + 1
    status, out3 = s.step(inputs())
    assert status == 0 and math.isfinite(out3["u"]) and s.state()["xh1"] != before["xh1"]


@pytest.mark.parametrize("name", DESIGNS)
@pytest.mark.parametrize("field", ["y", "v", "xd", "xd_dot", "xd_ddot"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_gives_status_and_safe_output(name, field, bad):
    """A NaN/inf in any input (C and Python, double and float32): status 1 (BAD_INPUT) and
    the safe output; the state stays usable.  (v is not an input of exp: it is ignored there.)"""
    for s in steppers(name):
        if field not in s.inputs:
            continue
        assert_rejected_safely(s, inputs(**{field: bad}), 1)


@pytest.mark.parametrize("name", DESIGNS)
def test_out_of_range_input_gives_status_and_safe_output(name):
    """Each input just beyond its bound (1 + 1e-6 times limits.*_abs_max, either sign) is
    rejected like a non-finite one; exactly at the bound it is accepted.  The bound is a
    run-time parameter: lowering y_abs_max to 10 um rejects y = 11 um."""
    from pt_codegen.design.design import INPUT_LIMITS

    for s in steppers(name):
        for field in s.inputs:
            bound = getattr(s.params, INPUT_LIMITS[field])
            for sign in (1.0, -1.0):
                assert_rejected_safely(s, inputs(**{field: sign * bound * (1 + 1e-6)}), 1)
                s.reset()
                assert s.step(inputs(**{field: sign * bound}))[0] == 0
                s.reset()
        s.set_param("y_abs_max", 10.0)
        assert_rejected_safely(s, inputs(y=11.0), 1)
        assert s.step(inputs(y=9.0))[0] == 0


@pytest.mark.parametrize("name", ["pteso_ptsmc_sim_a", "pteso_ptsmc_sim_a_f32"])
def test_non_finite_result_gives_status_and_safe_output(name):
    """An estimate that makes the update overflow (xh1 near the type's largest number: the
    innovation times the observer gain is inf) gives status 2 (BAD_RESULT) with the safe output
    (u held, the estimate advanced by the model, finite).  (A parameter out of range is status 3,
    BAD_PARAMS: tests/test_runtime_params.py.)"""
    big = 3.0e38 if name.endswith("f32") else 1.7e308
    for s in steppers(name):
        status, out = s.step(inputs())
        s.set_state({"xh1": big})
        before = s.state()
        status, out2 = s.step(inputs())
        assert status == 2 and out2["u"] == out["u"]
        after = s.state()
        assert after["u_prev"] == before["u_prev"] and all(math.isfinite(after[k]) for k in HELD)
        s.set_state({"xh1": 1.0})
        assert s.step(inputs())[0] == 0


@pytest.mark.parametrize("name", DESIGNS)
def test_glitches_do_not_derail_the_closed_loop(name):
    """Sampled closed loop (the generated C and the plant, 0.3 s) with a NaN measurement every
    97th sample and a spike beyond y_abs_max every 1009th: exactly those samples are rejected,
    and since the estimate is advanced by the model over a rejected sample (not frozen), the
    disturbance estimate stays close to the clean run's: max |d - d_hat| after T1 within 1.3x
    (measured 1.11-1.18x; freezing the estimate instead gave 4x-124x with a NaN every 37th or
    1000th sample), max |e1| after T2 within 3x (measured 1.20-1.54x; u is held over each
    rejected sample)."""
    from pt_codegen.toolchain.build import load_manifest
    from pt_codegen.design.design import design_from_values
    from pt_codegen.sim.simulate import simulate_sampled

    require_compiler("gcc")
    m = load_manifest(GENERATED / name)
    d = design_from_values(m["design"], m["preset"], m["design_values"], name)

    def glitch(k: int) -> float | None:
        return math.nan if k % 97 == 96 else (1e4 if k % 1009 == 1008 else None)

    class Glitchy:
        def __init__(self):
            self.c = CStepper(GENERATED / name)
            self.inputs = self.c.inputs
            self.k = 0
            self.statuses = []

        def reset(self):
            self.c.reset()
            self.k = 0

        def state(self):
            return self.c.state()

        def step(self, inp):
            bad = glitch(self.k)
            inp = dict(inp, y=bad) if bad is not None else inp
            self.k += 1
            status, out = self.c.step(inp)
            self.statuses.append(status)
            return status, out

    clean = simulate_sampled(d, t_end=0.3, stepper=CStepper(GENERATED / name))
    g = Glitchy()
    dirty = simulate_sampled(d, t_end=0.3, stepper=g)
    assert [k for k, st in enumerate(g.statuses) if st != 0] == [k for k in range(len(g.statuses)) if glitch(k) is not None]
    assert {st for st in g.statuses if st != 0} == {1}
    c, x = clean.metrics, dirty.metrics
    assert x["max_abs_dtilde_after_T1"] <= 1.3 * c["max_abs_dtilde_after_T1"], (c, x)
    # the implicit law's default (design.dtilde = cancel) tracks to 2.8e-5 um on sim-a, so a
    # held command over a rejected sample costs more than 3x of that: measured 9.8e-4 um, about
    # what it cost the emulate law (8.4e-4 um); the bound is 3x the clean run or 1.5e-3 um
    assert x["max_abs_e1_after_T2"] <= max(3 * c["max_abs_e1_after_T2"], 1.5e-3), (c, x)


@pytest.mark.parametrize("name", DESIGNS)
def test_rejected_sample_advances_the_estimate_by_the_model(name):
    """On a rejected sample the zoh observer's state becomes Phi*xh + Bd*u_prev (manifest
    constants, evaluated here in double; float32 within 1e-6 relative of each component's
    scale): the model's prediction with the held command, no measurement."""
    from pt_codegen.toolchain.build import load_manifest

    m = load_manifest(GENERATED / name)
    k = m["constants"]
    phi = [[k.get(f"Phi_{i}{j}", 1.0 if i == j else 0.0) for j in (1, 2, 3)] for i in (1, 2, 3)]
    bd = [k.get(f"Bd_{i}", 0.0) for i in (1, 2, 3)]
    for s in steppers(name):
        s.step(inputs())
        s.step(inputs(y=1.2))
        before = s.state()
        assert s.step(inputs(y=math.nan))[0] == 1
        after = s.state()
        xh = [before[n] for n in ("xh1", "xh2", "xh3")]
        for i, n in enumerate(("xh1", "xh2", "xh3")):
            terms = [phi[i][j] * xh[j] for j in range(3)] + [bd[i] * before["u_prev"]]
            rel = 1e-6 if name.endswith("_f32") else 1e-12  # summation order differs from the C's
            assert abs(after[n] - sum(terms)) <= rel * max(abs(t) for t in terms), (n, after[n], sum(terms))


def test_counter_stops_at_horizon():
    """The counter advances once per sample and stops once t = tick*Ts >= max(T1, T2)
    (0.1 s = 1000 samples for sim-a): t never grows past the horizon, so no overflow."""
    for name in ("pteso_ptsmc_sim_a", "pteso_ptsmc_sim_a_f32"):
        for s in steppers(name):
            for _ in range(1200):
                s.step(inputs())
            assert s.state()["tick"] == 1000


@pytest.mark.parametrize("name", ["pteso_ptsmc_sim_a", "pteso_ptsmc_sim_a_f32"])
def test_counter_never_wraps(name):
    """Started at UINT32_MAX - 2 with the longest horizon the parameter check allows
    (T2 = (2^32 - 1)*Ts), the counter reaches UINT32_MAX = T2/Ts and stops there (C and Python,
    double and float32), on good and on rejected samples alike; t stays finite and the step
    stays OK.  (float32: t = tick/rate reaches the float32 T2 a few samples earlier, where it
    stops: t >= T2.)  A horizon beyond the counter (T2 = 1e9 s) is refused (status 3,
    BAD_PARAMS) instead of freezing the counter short of it; time still advances, saturating,
    not wrapping."""
    single = name.endswith("f32")
    for s in steppers(name):
        s.set_param("T2", (2**32 - 1) * 1e-4)
        s.reset()
        s.set_state({"tick": 2**32 - 3})
        seen = []
        for k in range(6):
            status, out = s.step(inputs(y=math.nan) if k == 3 else inputs())
            assert status == (1 if k == 3 else 0) and math.isfinite(out["u"])
            seen.append(s.state()["tick"])
        if single:
            assert seen == sorted(seen) and max(seen) <= 2**32 - 1
        else:
            assert seen == [2**32 - 2, 2**32 - 1] + [2**32 - 1] * 4
        s.set_param("T2", 1e9)
        s.set_state({"tick": 2**32 - 2})
        assert [s.step(inputs())[0] for _ in range(3)] == [3, 3, 3]
        assert s.state()["tick"] == 2**32 - 1


@pytest.mark.parametrize("name", ["pteso_ptsmc_sim_a", "pteso_ptsmc_sim_a_f32", "spteso_ptnsmc_sim_a"])
def test_counter_at_uint32_max_keeps_the_final_gain(name):
    """tick = UINT32_MAX (reached after 2^32 samples with the parameters out of range: time
    advances on rejected samples) with valid parameters again: t and t_next are past T2, so the
    step is the one at any other tick past the horizon (Gamma2 = 1/mu2), bit for bit, in C and
    in the Python reference.  A t_next computed as (double)(tick + 1u) wraps to 0, where
    Gamma2 = 1/(T2 + mu2): u and the next state differ."""
    for s in steppers(name):
        for k in range(1100):  # past T2 = 0.1 s: the counter stops at 1000
            s.step(inputs(y=0.5 + 1e-3 * math.sin(k * 0.01)))
        start = s.state()
        runs = []
        for tick in (2000, 2**32 - 1):
            s.set_state({**start, "tick": tick})
            status, out = s.step(inputs(y=0.4, xd=0.45))
            after = s.state()
            runs.append((status, out, {k: v for k, v in after.items() if k != "tick"}, after["tick"] == tick))
        (st_a, out_a, next_a, held_a), (st_b, out_b, next_b, held_b) = runs
        assert st_a == st_b == 0 and held_a and held_b
        assert out_a == out_b, (type(s).__name__, out_a["u"], out_b["u"])
        assert next_a == next_b


def test_command_limits_and_observer_fed_applied_command():
    """exp has limits -2..+12 V: a large tracking error and reference acceleration (within the
    input bounds) saturate u at the limit, and the
    observer update uses the applied u (xh1_next differs from the unlimited update by
    Bd_1*(u - u_raw), Bd_1 from the manifest)."""
    from pt_codegen.toolchain.build import load_manifest

    m = load_manifest(GENERATED / "pteso_ptsmc_exp")
    bd1 = m["constants"]["Bd_1"]
    for s in steppers("pteso_ptsmc_exp"):
        inp = {"y": 0.0, "xd": 500.0, "xd_dot": 0.0, "xd_ddot": 1e9}
        status, out = s.step(inp)
        assert status == 0 and out["u"] == 12.0 and out["u_raw"] > 12.0
        lo = s.state()["xh1"]
        s.set_param("u_max", 1e9)
        s.reset()
        s.step(inp)
        hi = s.state()["xh1"]
        assert math.isclose(lo - hi, bd1 * (12.0 - out["u_raw"]), rel_tol=1e-9)


def test_parameters_retune_at_run_time():
    """Changing k1 in the params struct changes u without regenerating (C and Python alike)."""
    us = []
    for s in steppers("pteso_ptsmc_sim_a"):
        u0 = s.step(inputs())[1]["u"]
        s.set_param("k1", 40.0)
        s.reset()
        u1 = s.step(inputs())[1]["u"]
        assert u1 != u0
        us.append((u0, u1))
    assert us[0] == us[1]
