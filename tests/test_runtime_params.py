"""Run-time parameters (issue 12): checked where they enter the C API, in C and in the Python
reference alike.  A member of ``params`` out of its range gives status 3 (BAD_PARAMS) with the
safe output, never a command outside the limits with status 0; the state recovers once valid
parameters are back; outputs not computed on a rejected sample are NaN; ``set_params`` keeps
the previous valid parameters; ``init`` falls back to the design's values."""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import GENERATED, require_compiler
from pt_codegen.toolchain.steppers import CStepper, PyStepper

BAD_PARAMS = 3
EXP, SIM_A = "pteso_ptsmc_exp", "pteso_ptsmc_sim_a"


def steppers(name: str):
    require_compiler("gcc")
    return [CStepper(GENERATED / name), PyStepper(GENERATED / name)]


def inputs(y=1.0, v=0.0, xd=0.5, xd_dot=0.0, xd_ddot=0.0):
    return {"y": y, "v": v, "xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot}


def within_limits(s, u: float) -> bool:
    p = s.params
    return math.isfinite(u) and (not hasattr(p, "u_min") or p.u_min <= u <= p.u_max)


EXP_CASES = [("u_max", math.nan), ("u_max", -100.0), ("k2", math.inf), ("T1", math.nan), ("T2", math.nan),
             ("T1", -0.01), ("T2", -1.0), ("k0", 0.0), ("rho0", -55.0), ("k1", -20.0), ("u_min", 50.0),
             ("mu1", 1.5), ("T2", 1e9), ("T1", 1e-5), ("T1", 0.05), ("k2", 1e31), ("y_abs_max", 0.0)]


@pytest.mark.parametrize("name", [EXP, EXP + "_f32"])
@pytest.mark.parametrize("key,bad", EXP_CASES, ids=[f"{k}={v}" for k, v in EXP_CASES])
def test_a_parameter_out_of_range_is_bad_params(name, key, bad):
    """On the committed exp design (limits -2..12 V): u_max = NaN (was u = 19 V, status 0),
    u_max = -100 (was u = -100 V), k2 = inf (was u_raw = inf), NaN or negative T1/T2, k0 = 0,
    rho0 < 0, k1 < 0, u_min above u_max, mu1 >= 1, a horizon beyond the counter, T1 shorter
    than a sample or after T2: status 3, the last applied command (inside the limits), NaN for
    s, e1 and rho; restoring the parameter, the next sample is OK."""
    for s in steppers(name):
        good = getattr(s.params, key)
        lo, hi = s.params.u_min, s.params.u_max
        status, out = s.step(inputs())
        assert status == 0
        s.set_param(key, bad)
        status, out2 = s.step(inputs(y=3.0))
        assert status == BAD_PARAMS and out2["u"] == out["u"] and lo <= out2["u"] <= hi
        assert all(math.isnan(out2[k]) for k in ("s", "e1", "rho"))
        check = s.c.check_params if isinstance(s, CStepper) else s.mod.check_params
        assert check(s.params) == BAD_PARAMS
        s.set_param(key, good)
        status, out3 = s.step(inputs())
        assert status == 0 and within_limits(s, out3["u"])


def _law_dir(law: str):
    """sim-a generated with the prior estimate and design.dtilde = ``law`` (cancel, or emulate:
    issue 8's law), or the committed default (``ramp``: the ramp estimate, cancel)."""
    from pt_codegen.design.design import load_design
    from pt_codegen.toolchain.steppers import generated_dir_for

    if law == "ramp":
        return GENERATED / SIM_A
    return generated_dir_for(load_design("pteso_ptsmc", "sim-a").with_values(design__dtilde=law, design__estimate="prior"))


@pytest.mark.parametrize("law", ["cancel", "emulate", "ramp"])
def test_sim_a_k2_1e308_no_longer_poisons_the_state(law):
    """sim-a with k2 = 1e308 for ten samples (was: u = 1.8e300 with status 0, and after
    restoring k2, 0 of 3000 samples OK): those samples are BAD_PARAMS, the command stays the last
    good one, and after k2 is restored all 3000 following samples are OK with the same commands
    as a run that never saw the bad value (the state was not touched but by the model).  The
    inputs are open loop (no plant answers u): the law that cancels each miss (cancel) has an
    integral action that nothing answers here, so its commands drift from the clean run's (1.2 V
    of 144 V after 3500 samples; in closed loop the plant answers); the emulate law's forget it.
    With the ramp estimate (the default) the ten held samples of its innovation filter leave
    that integral a constant offset (0.41 V of 17.6 V): it must not grow."""
    require_compiler("gcc")
    where = _law_dir(law)
    for make in (lambda: CStepper(where), lambda: PyStepper(where)):
        runs = []
        for poison in (False, True):
            s = make()
            seq = [inputs(y=1.0 + 0.1 * math.sin(k / 50), xd=1.0 + 0.1 * math.sin(k / 40)) for k in range(4000)]
            statuses, us = [], []
            for k, inp in enumerate(seq):
                if poison and k == 500:
                    s.set_param("k2", 1e308)
                if poison and k == 510:
                    s.set_param("k2", 1e6)
                st_, out = s.step(inp)
                statuses.append(st_)
                us.append(out["u"])
            runs.append((statuses, us))
        (s0, u0), (s1, u1) = runs
        assert set(s1[500:510]) == {BAD_PARAMS} and all(abs(u) < 1e3 for u in u1)
        assert s1[510:] == [0] * 3490 and all(math.isfinite(u) for u in u1[510:])
        if law == "emulate":
            assert max(abs(a - b) for a, b in zip(u0[1500:], u1[1500:])) < 1e-3 * max(abs(a) for a in u0[1500:])
        elif law == "ramp":
            early, late = (max(abs(a - b) for a, b in zip(u0[i:i + 500], u1[i:i + 500])) for i in (1500, 3500))
            assert late <= 1.01 * early and late < 0.05 * max(abs(a) for a in u0[1500:])
        else:  # open loop: the cancelled miss acts as an integral action nothing answers (1.2 V of 144 V)
            assert max(abs(a - b) for a, b in zip(u0[1500:], u1[1500:])) < 0.02 * max(abs(a) for a in u0[1500:])


@pytest.mark.parametrize("name", [SIM_A, EXP + "_f32"])
def test_set_params_keeps_the_previous_valid_parameters(name):
    """set_params copies a valid struct and refuses (status 3, destination unchanged) one with
    NaN; check_params of the defaults is OK."""
    require_compiler("gcc")
    c = CStepper(GENERATED / name)
    dst = c.c.default_params()
    src = c.c.default_params()
    assert c.c.check_params(dst) == 0
    src.k1 = 40.0
    assert c.c.set_params(dst, src) == 0 and dst.k1 == 40.0
    src.k1, src.k2 = 41.0, math.nan
    assert c.c.set_params(dst, src) == BAD_PARAMS and dst.k1 == 40.0 and dst.k2 == c.c.default_params().k2
    py = PyStepper(GENERATED / name)
    pdst, psrc = py.mod.Params(), py.mod.Params()
    psrc.k2 = math.nan
    assert py.mod.set_params(pdst, psrc) == BAD_PARAMS and pdst.k2 == py.mod.Params().k2


@pytest.mark.parametrize("name", [SIM_A, EXP])
def test_init_with_bad_params_starts_from_the_design(name):
    """init with NaN in the initial estimate returns 3 and sets the design's own initial
    estimate (never NaN); with valid params it returns 0 and uses them."""
    for s in steppers(name):
        s.set_param("dhat_0", math.nan)
        st = s.c.init(s.st, s.params) if isinstance(s, CStepper) else s.mod.init(s.st, s.params)
        assert st == BAD_PARAMS and s.state()["xh3"] == (1e6 if name == SIM_A else 0.0)
        s.set_param("dhat_0", 5.0)
        st = s.c.init(s.st, s.params) if isinstance(s, CStepper) else s.mod.init(s.st, s.params)
        assert st == 0 and s.state()["xh3"] == 5.0


def test_gain_cache_with_rho0_zero():
    """rho0 = 0 is out of range (rho0 >= 1e-30): status 3, and the zoh gain cache, whose
    gain_rho = 0 means 'no gains yet', is not touched, so a cached L can never be taken for L(0)."""
    for s in steppers(SIM_A):
        s.step(inputs())
        cache = {k: v for k, v in s.state().items() if k.startswith("gain_")}
        s.set_param("rho0", 0.0)
        assert s.step(inputs())[0] == BAD_PARAMS
        assert {k: v for k, v in s.state().items() if k.startswith("gain_")} == cache


def test_rejected_inputs_mark_uncomputed_outputs_nan():
    """A NaN input (status 1) also reports s, e1, rho as NaN (not 0.0, which looks valid); the
    command is the last applied one and the estimate the current one."""
    for s in steppers(SIM_A):
        s.step(inputs())
        status, out = s.step(inputs(y=math.nan))
        assert status == 1 and all(math.isnan(out[k]) for k in ("s", "e1", "rho")) and math.isfinite(out["u"])


def _param_values(draw, s) -> dict[str, float]:
    names = [f["name"] for f in s.m["structs"]["params"]["fields"]]
    out = {}
    for n in draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True)):
        base = getattr(s.params, n)
        out[n] = draw(st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.sampled_from([0.0, -0.0, -base, base * 1e3, base * 1e-3, base * 1e31, 5e-324]),
            st.builds(lambda f: base * f, st.floats(0.5, 2.0))))
    return out


@st.composite
def param_changes(draw):
    return draw(st.sampled_from([EXP, EXP + "_f32", SIM_A])), draw(st.data())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=param_changes(), y=st.floats(-50, 50), xd_ddot=st.floats(-1e9, 1e9))
def test_status_0_implies_a_finite_command_inside_the_limits(case, y, xd_ddot):
    """Any change of up to three parameters (NaN, inf, 0, negative, huge, subnormal, or a
    plausible retune) and any plausible input: status 0 only with a finite command inside
    [u_min, u_max]; C and the Python reference give the same status and command; with the
    design's parameters back, the next samples are OK again."""
    from pt_codegen.lowering.nodes import to_float32

    name, data = case
    require_compiler("gcc")
    c, py = _cached(name)
    c.params, py.params = c.c.default_params(), py.mod.Params()  # fresh: no example sees another's
    values = _param_values(data.draw, c)
    if name.endswith("_f32"):  # what a C caller's float members hold
        values = {n: to_float32(v) for n, v in values.items()}
    results = []
    for s in (c, py):
        defaults = {n: getattr(s.params, n) for n in values}
        s.reset()
        for _ in range(5):
            s.step(inputs())
        for n, v in values.items():
            s.set_param(n, v)
        status, out = s.step(inputs(y=y, xd_ddot=xd_ddot))
        if status == 0:
            assert within_limits(s, out["u"]), (values, out["u"])
        results.append((status, out["u"]))
        for n, v in defaults.items():
            s.set_param(n, v)
        assert 0 in [s.step(inputs())[0] for _ in range(50)]
    (sc, uc), (sp_, up) = results
    assert sc == sp_ and (uc == up or (math.isnan(uc) and math.isnan(up)))


_CACHE: dict = {}


def _cached(name):
    if name not in _CACHE:
        _CACHE[name] = (CStepper(GENERATED / name), PyStepper(GENERATED / name))
    return _CACHE[name]



@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_every_design_the_loader_accepts_passes_the_run_time_check(data):
    """The run-time rules (pt_codegen.lowering.paramcheck, printed into the C) and the design loader agree:
    random values of the run-time keys (near the preset, at the ends of their ranges, T1 and T2
    near Ts and the counter's reach) that the loader accepts satisfy every rule."""
    from pt_codegen.design.design import load_design
    from pt_codegen.lowering.discretize import build_step
    from pt_codegen.lowering.paramcheck import holds, rules
    from pt_codegen.core.spec import DesignError

    preset = data.draw(st.sampled_from(["sim-a", "exp"]))
    base = load_design("pteso_ptsmc", preset)
    prog = _prog(preset, build_step, base)
    over = {}
    for f in prog.params:
        path = next(p for p in base.values if p.endswith("." + f.name))
        if data.draw(st.booleans()):
            v = base.values[path]
            over[path.replace(".", "__")] = data.draw(st.sampled_from(
                [v * 0.5, v * 2, 1e-30, 1e30, 1e-4, 1e-4 * (2**32 - 1), 0.0, -v, 0.999999]))
    try:
        d = base.with_values(**over)
    except DesignError:
        return
    values = {f.name: d.param(f.name) for f in prog.params}
    assert all(holds(r, values) for _, r in rules(d, prog.params)), over


_PROGS: dict = {}


def _prog(preset, build_step, base):
    if preset not in _PROGS:
        _PROGS[preset] = build_step(base)
    return _PROGS[preset]
