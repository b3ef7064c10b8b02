"""24 hours at 10 kHz (8.64e8 samples) of the generated C in closed loop, in a standalone -O2
driver (pt_codegen.toolchain.harness.longrun_source): bounded state, no NaN, glitches rejected.

The plant is the exact ZOH discretization of the nominal model (2) with the preset's
sinusoidal disturbance held over each sample; the reference is the preset's sine; the
measurement carries +-1 nm uniform noise, and every 1,000,003rd sample is a NaN and, half a
period later, a 1e6 um spike (beyond y_abs_max).  Periodic signals use the sample index modulo
their period, so the driver itself loses no precision over the day.
"""
from __future__ import annotations

import math
import subprocess
import time

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.toolchain.build import load_manifest
from pt_codegen.design.design import design_from_values
from pt_codegen.toolchain.harness import build_driver, longrun_source
from pt_codegen.model.zoh import zoh_data

DAY_STEPS = 24 * 3600 * 10_000
GLITCH_EVERY = 1_000_003


def plant_data(m: dict) -> dict:
    """Plant matrices, signals and bounds of the long run for the design of manifest ``m``."""
    d = design_from_values(m["design"], m["preset"], m["design_values"], "manifest")
    ts = d.Ts
    z = zoh_data(d.param("a0"), d.param("a1"), d.param("b0"), ts, [1.0, d.param("l1"), d.param("l2"), d.param("l3")])

    def period(freq: float) -> int:
        n = round(1.0 / (freq * ts))
        assert math.isclose(n * freq * ts, 1.0, rel_tol=1e-12), "the long run needs signal periods of whole samples"
        return n

    g = d.get
    return {
        "phi": [z.phi[0], z.phi[1]], "bd": z.bd[:2],
        "xd": (g("scenario.xd_amplitude"), g("scenario.xd_offset"), period(g("scenario.xd_frequency")), g("scenario.xd_phase")),
        "d": (g("scenario.d_amplitude"), period(g("scenario.d_frequency")),
              math.fmod(2 * math.pi * g("scenario.d_frequency") * g("scenario.d_time_shift"), 2 * math.pi)),
        "noise": 1e-3,
        "glitch_every": GLITCH_EVERY,
        # After the transient: |xh1| stays near the 0..20 um stroke, |xh2| near the reference's
        # 1.3e3 um/s, |xh3| near the disturbance's 5e5 um/s^2 plus the model terms; the bounds
        # are 10-100x those and catch a drift, not the normal motion.
        "bounds": {"xh1": 1e3, "xh2": 1e6, "xh3": 1e8},
        "settle_steps": round((max(d.param("T1"), d.param("T2")) + 0.1) / ts),
        "e1_bound": 0.5,
    }


def parse(out: str) -> dict[str, float]:
    """The driver's ``key value`` lines (progress lines skipped)."""
    return {k: float(v) for k, v in (line.split() for line in out.splitlines() if not line.startswith("progress"))}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pteso_ptsmc_sim_a", "pteso_ptsmc_exp_f32"])
def test_24_hours_at_10_kHz(name, tmp_path):
    """8.64e8 steps: every glitch and only the glitches are rejected (status 1), no NaN in the
    state or command, the state stays within the bounds after the transient, |e1| after
    max(T1,T2) + 0.1 s stays below 0.5 um, and the counter has stopped at max(T1,T2)/Ts.
    Two designs cover both precisions and both velocity sources (exp has command limits).
    Prints the wall time and the maxima."""
    require_compiler("gcc")
    gen = GENERATED / name
    m = load_manifest(gen)
    p = plant_data(m)
    exe = build_driver(gen, longrun_source(m, p, DAY_STEPS, 10**8), tmp_path, ["-O2"], name="longrun")
    t0 = time.perf_counter()
    res = subprocess.run([str(exe)], capture_output=True, text=True, timeout=4 * 3600)
    wall = time.perf_counter() - t0
    print(f"\n{name}: {DAY_STEPS} steps (24 h at 10 kHz) in {wall:.1f} s wall ({wall / DAY_STEPS * 1e9:.1f} ns/step incl. plant)")
    print(res.stdout)
    v = parse(res.stdout)
    assert res.returncode == 0, res.stdout + res.stderr
    assert v["steps"] == DAY_STEPS
    expected_bad = 2 * (DAY_STEPS // GLITCH_EVERY) + (1 if DAY_STEPS % GLITCH_EVERY > GLITCH_EVERY // 2 else 0)
    assert v["glitches"] == v["rejected"] == expected_bad
    assert v["unexpected_status"] == v["nonfinite"] == v["out_of_bound"] == 0
    horizon = max(m["design_values"]["observer.T1"], m["design_values"]["controller.T2"])
    assert v["final_tick"] == round(horizon / m["Ts"])
    assert v["max_e1"] <= p["e1_bound"]
