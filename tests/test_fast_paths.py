"""The generated step's fast paths give the results of the full computation: the zoh gain cache,
the phase branches, the command clamp."""
from __future__ import annotations

import math

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.design.design import load_design
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import CStepper, PyStepper

CACHE = ("gain_rho", "gain_L1", "gain_L2", "gain_L3")


class _Record:
    """Stepper wrapper recording the inputs of a closed-loop run."""

    def __init__(self, inner) -> None:
        self.inner, self.inputs, self.rows = inner, inner.inputs, []

    def reset(self) -> None:
        self.inner.reset()

    def step(self, inputs):
        self.rows.append(dict(inputs))
        return self.inner.step(inputs)


def _closed_loop_inputs(name: str, steps: int) -> list[dict]:
    rec = _Record(PyStepper(GENERATED / name))
    design = load_design("pteso_ptsmc", name.removeprefix("pteso_ptsmc_").replace("_", "-"))
    simulate_sampled(design, t_end=steps * design.Ts, stepper=rec)
    return rec.rows


@pytest.mark.parametrize("name", ["pteso_ptsmc_sim_a", "pteso_ptsmc_exp"])
@pytest.mark.parametrize("backend", ["c", "python"])
def test_gain_cache_never_changes_a_result(name, backend):
    """Twin steppers on the same closed-loop inputs (1200 samples, past T1 and T2), one with its
    gain cache emptied before every sample so that it always computes L(rho) afresh: outputs and
    observer state are bit-identical at every sample, also after rho0 is retuned at sample 600
    (the cache must notice the new rho).  The cache does hit: its gains stay unchanged from
    sample to sample once t >= T1 (until the retune)."""
    if backend == "c":
        require_compiler("gcc")
    make = (lambda: CStepper(GENERATED / name)) if backend == "c" else (lambda: PyStepper(GENERATED / name))
    cached, fresh = make(), make()
    rows = _closed_loop_inputs(name, 1200)
    t1_steps = int(round(load_design("pteso_ptsmc", name.removeprefix("pteso_ptsmc_").replace("_", "-")).param("T1") / 1e-4))
    hits = 0
    prev = None
    for k, inp in enumerate(rows):
        if k == 600:
            for s in (cached, fresh):
                s.set_param("rho0", 1.1 * s.params.rho0)
        fresh.set_state({n: 0.0 for n in CACHE})
        sc, oc = cached.step(inp)
        sf, of = fresh.step(inp)
        assert (sc, oc) == (sf, of), k
        a, b = cached.state(), fresh.state()
        assert {n: a[n] for n in a if n not in CACHE} == {n: b[n] for n in b if n not in CACHE}, k
        now = tuple(a[n] for n in CACHE)
        if prev is not None and now == prev:
            hits += 1
            assert k > t1_steps
        prev = now
    assert hits >= 1200 - t1_steps - 3  # every sample after T1 but the first and the retune


def test_nan_command_is_rejected_with_limits():
    """With command limits, a NaN gain c1 set at run time never passes as a command: the
    parameter check rejects it (status BAD_PARAMS, 3) and the step holds the last applied
    command, in C and Python, instead of the clamp turning a NaN command into u_min."""
    require_compiler("gcc")
    for s in (CStepper(GENERATED / "pteso_ptsmc_exp"), PyStepper(GENERATED / "pteso_ptsmc_exp")):
        inp = {"y": 1.0, "xd": 2.0, "xd_dot": 0.0, "xd_ddot": 0.0}
        status, out = s.step(inp)
        assert status == 0 and math.isfinite(out["u"])
        before = s.state()
        s.set_param("c1", math.nan)
        status, out2 = s.step(inp)
        assert status == 3 and out2["u"] == out["u"] == before["u_prev"]
