"""Property-based tests (hypothesis): the compiled C against the generated Python reference on
random inputs, random states and random run-time parameters drawn from their ParamSpec ranges.

The two implementations evaluate the same statements in the same order with C's IEEE
semantics (double; or float32, emulated exactly, with the C library's float functions), so the
expected difference is zero: every status, output and state field must agree bit for bit (any
NaN matching any NaN: C's default NaN has its sign bit set, Python's has not).  That holds
for all inputs, including NaN, inf, huge, subnormal and bound-straddling values, and for
parameters anywhere in their valid ranges, where the arithmetic overflows: then both must
report the same status and the same safe output.
"""
from __future__ import annotations

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import COMMITTED, require_compiler
from pt_codegen.design.design import INPUT_LIMIT_DEFAULTS, load_design, specs_for
from pt_codegen.lowering.nodes import to_float32
from pt_codegen.toolchain.steppers import CStepper, PyStepper, generated_dir_for

#: Plausible magnitudes of the inputs and the state (the verify command's random inputs use
#: the same): positions in um, velocities in um/s, accelerations and d_hat in um/s^2.
PLAUSIBLE = {"y": 40.0, "v": 3e3, "xd": 25.0, "xd_dot": 7e2, "xd_ddot": 4e4,
             "xh1": 50.0, "xh2": 1e5, "xh3": 1e9, "u_prev": 20.0}


def extra_dirs():
    """Discretizations not committed: rk4 in double, euler in single (sim-b)."""
    d = load_design("pteso_ptsmc", "sim-b")
    return [generated_dir_for(d.with_values(design__discretization="rk4")),
            generated_dir_for(d.with_values(design__discretization="euler", design__precision="single"))]


DIRS = list(COMMITTED) + extra_dirs()


@pytest.fixture(scope="module", params=DIRS, ids=lambda p: p.name + ("" if p in COMMITTED else "_" + p.parent.name[:6]))
def pair(request):
    require_compiler("gcc")
    c = CStepper(request.param)
    defaults = {f["name"]: getattr(c.params, f["name"]) for f in c.m["structs"]["params"]["fields"]}
    return c, PyStepper(request.param), defaults


def same(a: float, b: float) -> bool:
    """Bitwise equal, except that any NaN equals any NaN."""
    if isinstance(a, int) or isinstance(b, int):
        return a == b
    if a != a or b != b:
        return a != a and b != b
    return struct.pack("<d", a) == struct.pack("<d", b)


def value(name: str) -> st.SearchStrategy[float]:
    """An input or state value: mostly plausible, sometimes any double (NaN, inf, huge,
    subnormal), sometimes right at an input bound (either side)."""
    scale = PLAUSIBLE[name]
    bound = {"y": "y_abs_max", "xd": "y_abs_max", "v": "v_abs_max", "xd_dot": "v_abs_max", "xd_ddot": "a_abs_max"}.get(name)
    options = [st.floats(-scale, scale), st.floats(allow_nan=True, allow_infinity=True)]
    if bound:
        b = INPUT_LIMIT_DEFAULTS[f"limits.{bound}"]
        options.append(st.sampled_from([b, -b, math.nextafter(b, math.inf), b * (1 + 1e-7), -b * (1 + 1e-7)]))
    return st.one_of(*options)


def param_strategy(spec, preset_value: float, plausible: bool) -> st.SearchStrategy[float]:
    """A value in the ParamSpec's range: near the preset (x0.1..x10, log-uniform) or anywhere
    in the range (open ends excluded, unbounded ends up to the largest double)."""
    lo = -math.inf if spec.lo is None else spec.lo
    hi = math.inf if spec.hi is None else spec.hi
    if plausible and preset_value != 0.0:
        mag = st.floats(-1.0, 1.0).map(lambda e: preset_value * 10.0**e)
        return mag.filter(lambda x: (lo < x if spec.lo_open else lo <= x) and (x < hi if spec.hi_open else x <= hi))
    return st.floats(min_value=None if spec.lo is None else spec.lo, max_value=None if spec.hi is None else spec.hi,
                     exclude_min=spec.lo is not None and spec.lo_open, exclude_max=spec.hi is not None and spec.hi_open,
                     allow_nan=False, allow_infinity=False)


@st.composite
def scenario(draw, c: CStepper, defaults: dict[str, float]):
    """Run-time parameters (valid: T1 < T2, u_min < u_max), a state and three input samples."""
    specs = {p.split(".", 1)[1]: s for p, s in specs_for(c.m["design"]).items()}
    plausible = draw(st.booleans())
    params = {}
    for f in c.m["structs"]["params"]["fields"]:
        preset = defaults[f["name"]]
        params[f["name"]] = draw(param_strategy(specs[f["name"]], preset, plausible), label=f["name"])
    for a, b in (("T1", "T2"), ("u_min", "u_max")):
        if a in params and b in params:
            lo, hi = sorted((params[a], params[b]))
            if lo == hi:
                hi = math.nextafter(hi, math.inf)
            params[a], params[b] = lo, hi
    state = {n: draw(value(n), label=n) for n in ("xh1", "xh2", "xh3", "u_prev")}
    if "tick" in c.state_fields:  # schemes with no time-varying gain have no counter
        state["tick"] = draw(st.one_of(st.integers(0, 1200), st.integers(2**32 - 4, 2**32 - 1), st.integers(0, 2**32 - 1)))
    samples = [{n: draw(value(n)) for n in c.inputs} for _ in range(3)]
    return params, state, samples


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_c_equals_python_on_random_inputs_states_and_parameters(pair, data):
    """Three consecutive steps from a random state with random valid parameters: status,
    every output and every state field of the C equal the Python reference's, bit for bit."""
    c, py, defaults = pair
    params, state, samples = data.draw(scenario(c, defaults))
    if c.m["precision"] == "float":  # a float32 state holds float32 values (the C's does by type)
        state = {n: (v if n == "tick" else to_float32(v)) for n, v in state.items()}
    for s in (c, py):
        for n, v in params.items():
            s.set_param(n, v)
        s.reset()
        s.set_state(state)
    for inp in samples:
        s_c, o_c = c.step(inp)
        s_py, o_py = py.step(inp)
        assert s_c == s_py, (inp, params)
        for n in o_py:
            assert same(o_c[n], o_py[n]), (n, o_c[n], o_py[n], inp)
        st_c, st_py = c.state(), py.state()
        for n in st_py:
            assert same(float(st_c[n]) if n != "tick" else st_c[n], st_py[n]), (n, st_c[n], st_py[n], inp)
