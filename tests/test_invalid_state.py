"""A state init never wrote (issue 22 item 5): the step refuses it as invalid (status 4,
BAD_STATE) with a finite command out -- the last applied command when the state holds a finite
one, else 0 -- in C, in the Python reference and in CasADi's account, and init recovers it."""
from __future__ import annotations

import math

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.toolchain.steppers import CStepper, PyStepper

DESIGNS = sorted(p.name for p in GENERATED.iterdir() if (p / "manifest.json").is_file())
BAD_STATE = 4


def _inputs(s) -> dict[str, float]:
    vals = {"y": 1.0, "v": 0.0, "xd": 0.5, "xd_dot": 0.0, "xd_ddot": 0.0}
    return {n: vals[n] for n in s.inputs}


def _fill_ff(s) -> None:
    """The state's memory filled with 0xFF bytes (C: the bytes; Python: the same values)."""
    if isinstance(s, CStepper):
        size = s.c.ffi.sizeof(s.st[0])
        s.c.ffi.memmove(s.st, b"\xff" * size, size)
    else:
        types = {f["name"]: f["type"] for f in s.m["structs"]["state"]["fields"]}
        s.set_state({n: (math.nan if t in ("double", "float") else 2**32 - 1) for n, t in types.items()})


@pytest.mark.parametrize("name", DESIGNS)
def test_a_state_filled_with_0xff_is_refused_with_a_finite_command_until_init(name):
    require_compiler("gcc")
    for s in (CStepper(GENERATED / name), PyStepper(GENERATED / name)):
        _fill_ff(s)
        for _ in range(3):
            status, out = s.step(_inputs(s))
            assert status == BAD_STATE, (type(s).__name__, status)
            assert out["u"] == 0.0 and out["u_raw"] == 0.0, out
        s.reset()
        status, out = s.step(_inputs(s))
        assert status == 0 and math.isfinite(out["u"])


@pytest.mark.parametrize("name", ["pteso_ptsmc_sim_a", "pteso_ptsmc_exp_f32", "fteso_csmc_exp"])
def test_one_non_finite_state_value_is_refused_and_the_last_command_held(name):
    require_compiler("gcc")
    c, py = CStepper(GENERATED / name), PyStepper(GENERATED / name)
    real = [f["name"] for f in c.m["structs"]["state"]["fields"]
            if f["type"] in ("double", "float") and not f["name"].startswith("seen_")]
    for field in real:
        for s in (c, py):
            s.reset()
            for _ in range(5):
                s.step(_inputs(s))
            held = s.state()["u_prev"]
            s.set_state({field: math.nan})
            status, out = s.step(_inputs(s))
            want = 0.0 if field == "u_prev" else held
            assert status == BAD_STATE and out["u"] == want, (name, field, type(s).__name__, status, out["u"], want)


def test_the_check_cache_may_hold_nan():
    """init leaves the parameter check's cache NaN ("nothing seen yet"): not an invalid state."""
    py = PyStepper(GENERATED / "pteso_ptsmc_sim_a")
    assert math.isnan(py.state()["seen_k1"])
    assert py.step(_inputs(py))[0] == 0


def test_casadi_refuses_it_too():
    from pt_codegen.codegen.manifest import load_checked
    from pt_codegen.backends.casadi.oracle import checked_step_function

    _, _, prog = load_checked(GENERATED / "pteso_ptsmc_sim_a")
    f = checked_step_function(prog)
    state = [math.nan if fl.ctype == "double" else 2.0**32 - 1 for fl in prog.state]
    params = [prog.param_defaults[fl.name] for fl in prog.params]
    inputs = [1.0, 0.0, 0.5, 0.0, 0.0][:len(prog.inputs)]
    status, outs, _ = f(state, params, inputs, 0.0)
    names = [fl.name for fl in prog.outputs]
    assert int(status) == BAD_STATE and float(outs[names.index("u")]) == 0.0
