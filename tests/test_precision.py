"""Single precision (design.precision = "single"): float32 C without silent promotion, exact
float32 constants, a Python reference that matches the C bit for bit, and phase logic that
switches at the same sample as the double design."""
from __future__ import annotations

import json
import re
import struct
import subprocess

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import GENERATED, require_compiler
from pt_codegen.toolchain.build import SINGLE_FLAGS, STRICT_FLAGS, load_manifest
from pt_codegen.design.design import load_design
from pt_codegen.codegen.emit import generate
from pt_codegen.sim.phases import probe_inputs, switch_samples
from pt_codegen.lowering.nodes import to_float32
from pt_codegen.core.spec import DesignError
from pt_codegen.toolchain.steppers import CStepper, PyStepper, generated_dir_for
from pt_codegen.verify.backtoback import verify

PAIRS = [("pteso_ptsmc_sim_a", "pteso_ptsmc_sim_a_f32"), ("pteso_ptsmc_exp", "pteso_ptsmc_exp_f32")]


def single_dirs():
    return [GENERATED / s for _, s in PAIRS]


@pytest.mark.parametrize("gen_dir", single_dirs(), ids=lambda p: p.name)
def test_single_source_has_no_double(gen_dir):
    """The float32 C holds no `double`, no unsuffixed floating literal and no unsuffixed libm
    call (a textual check on top of -Wdouble-promotion), and its manifest says float for every
    real field."""
    m = load_manifest(gen_dir)
    assert m["precision"] == "float"
    for kind in ("state", "params", "input", "output"):
        assert {f["type"] for f in m["structs"][kind]["fields"]} <= {"float", "uint32_t"}
    for name in (m["files"]["source"], m["files"]["header"]):
        code = re.sub(r"/\*.*?\*/", "", (gen_dir / name).read_text(), flags=re.S)
        assert not re.search(r"\bdouble\b", code)
        literals = re.findall(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(\w?)", code)
        assert literals and all(suffix == "f" for _, suffix in literals), literals
        calls = set(re.findall(r"\b(tanh|exp|cos|sin|log|sqrt|fabs|fmin|fmax|pow|atan)f?\s*\(", code))
        assert not re.search(r"\b(tanh|exp|cos|sin|log|sqrt|fabs|fmin|fmax|pow|atan)\s*\(", code), calls


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_other_discretizations_compile_clean_in_single(tmp_path, compiler, method):
    """euler and rk4 (not committed) in single precision, gcc and clang: no diagnostic under the
    strict flags plus -Wdouble-promotion -Wfloat-conversion."""
    cc = require_compiler(compiler)
    d = load_design("pteso_ptsmc", "sim-b").with_values(design__precision="single", design__discretization=method)
    out = generate(d, tmp_path)
    src = out / load_manifest(out)["files"]["source"]
    res = subprocess.run([cc, *STRICT_FLAGS, *SINGLE_FLAGS, "-O2", "-c", str(src), "-o", str(tmp_path / "x.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr


@pytest.mark.parametrize("gen_dir", single_dirs(), ids=lambda p: p.name)
def test_float32_constants_are_one_rounding_of_the_exact_value(gen_dir):
    """Each float32 constant is the rounding of the double the generator computed (mpmath at 40
    digits, then double); rounding the double's neighbours gives the same float32, so the exact
    value, rounded once directly to float32, gives it too: no double-rounding error."""
    m = load_manifest(gen_dir)
    for name, value in m["constants"].items():
        bits = struct.unpack("<q", struct.pack("<d", value))[0]
        neighbours = [struct.unpack("<d", struct.pack("<q", bits + k))[0] for k in (-1, 1)]
        assert {to_float32(x) for x in neighbours} == {to_float32(value)}, name


def test_single_design_keys(tmp_path):
    """design.precision = 'single' is accepted from a design file and gives the _f32 name; a
    number beyond float32 (k2 = 1e39) is refused for single and double alike: every number's
    magnitude is within [1e-30, 1e30], inside float32's normal range."""
    f = tmp_path / "d.toml"
    f.write_text('[design]\nprecision = "single"\n')
    d = load_design("pteso_ptsmc", "sim-a", f)
    assert d.precision == "single" and d.name == "pteso_ptsmc_sim_a_f32"
    f.write_text('[design]\nprecision = "single"\n[controller]\nk2 = 1e39\n')
    with pytest.raises(DesignError, match=r"controller.k2.*\[1e-30, 1e\+30\]"):
        load_design("pteso_ptsmc", "sim-a", f)
    f.write_text('[controller]\nk2 = 1e39\n')
    with pytest.raises(DesignError, match=r"controller.k2.*\[1e-30, 1e\+30\]"):
        load_design("pteso_ptsmc", "sim-a", f)
    f.write_text('[design]\nprecision = "single"\n[controller]\nk2 = 1e30\n')
    assert load_design("pteso_ptsmc", "sim-a", f).param("k2") == 1e30
    f.write_text('[design]\nprecision = "half"\n')
    with pytest.raises(DesignError, match="'double', 'single'"):
        load_design("pteso_ptsmc", "sim-a", f)


def test_cli_generate_precision_single(tmp_path):
    """`pt-codegen generate --precision single` writes <name>_f32 with a float manifest."""
    from pt_codegen.cli import main

    assert main(["generate", "pteso_ptsmc", "--preset", "sim-b", "--precision", "single", "--out", str(tmp_path)]) == 0
    m = json.loads((tmp_path / "pteso_ptsmc_sim_b_f32" / "manifest.json").read_text())
    assert m["precision"] == "float" and m["design_values"]["design.precision"] == "single"


def test_float32_step_does_not_depend_on_the_c_library():
    """The float32 step calls no libm function (tanhf, expf, cosf are generated from + - * / and
    comparisons, pt_codegen.lowering.elementary): C and reference agree exactly whether or not the
    reference could load the C library's float functions."""
    require_compiler("gcc")
    gen_dir = GENERATED / "pteso_ptsmc_sim_a_f32"
    code = re.sub(r"/\*.*?\*/", "", (gen_dir / "pteso_ptsmc_sim_a_f32.c").read_text(), flags=re.S)
    assert not re.search(r"\b(tanhf?|expf?|cosf?|sinf?|powf?|logf?)\s*\(", code)
    for with_libm in (True, False):
        res = [r for r in verify(gen_dir, steps=3000, with_casadi=False, reference_libm=with_libm) if hasattr(r, "fields")]
        assert res and all(f.max_abs == 0.0 for r in res for f in r.fields.values()), with_libm


# --- phases and the counter -------------------------------------------------------------------

def switch_ticks(stepper, T1: float, T2: float, around: tuple[int, int]) -> tuple[int | None, int | None]:
    """Set T1, T2 at run time; the first sample of each Gamma's constant phase near ``around``
    (read from the outputs, see pt_codegen.sim.phases)."""
    stepper.set_param("T1", T1)
    stepper.set_param("T2", T2)
    return switch_samples(stepper, around)


def design_dirs():
    """(double dir, single dir) for sim-a and exp (committed) and sim-b (generated here)."""
    d = load_design("pteso_ptsmc", "sim-b")
    return [(GENERATED / a, GENERATED / b) for a, b in PAIRS] + [
        (generated_dir_for(d), generated_dir_for(d.with_values(design__precision="single")))]


@pytest.fixture(scope="module")
def sim_b_pair():
    require_compiler("gcc")
    return tuple(CStepper(p) for p in design_dirs()[-1])


@pytest.mark.parametrize("dirs", design_dirs(), ids=lambda d: d[0].name)
def test_phase_switch_and_counter_match_double(dirs):
    """Gamma1 and Gamma2 become constant at the same sample in float32 as in double, at
    k = T/Ts exactly (T on the 10 kHz grid; sim-a's T2 = 0.1 and sim-b's T2 = 0.05 are where a
    float32 t = Ts*k would switch one sample late); the counter stops at max(T1,T2)/Ts in both
    precisions, in the C and in the Python reference, tick for tick."""
    require_compiler("gcc")
    c64, c32 = (CStepper(p) for p in dirs)
    T1, T2, Ts = c64.params.T1, c64.params.T2, c64.m["Ts"]
    n1, n2 = round(T1 / Ts), round(T2 / Ts)
    for s in (c64, c32):
        assert switch_ticks(s, T1, T2, (n1, n2)) == (n1, n2)
    for s in (c64, c32, PyStepper(dirs[0]), PyStepper(dirs[1])):
        s.reset()
        ticks = []
        for _ in range(n2 + 20):
            s.step(probe_inputs(s))
            ticks.append(s.state()["tick"])
        assert ticks == list(range(1, n2 + 1)) + [n2] * 20


@settings(max_examples=60, deadline=None)
@given(k1=st.integers(1, 3000), dk=st.integers(1, 3000), grid1=st.booleans(), grid2=st.booleans(),
       frac1=st.floats(0.01, 0.99), frac2=st.floats(0.01, 0.99))
def test_phase_switch_matches_double_for_any_horizon(sim_b_pair, k1, dk, grid1, grid2, frac1, frac2):
    """For T1 < T2 set at run time, on the sample grid (T = k/10000, as a user writes it) or off
    it by at least 1 % of a sample, the float32 step switches each Gamma at the same sample as
    the double step: the first k with k*Ts >= T."""
    c64, c32 = sim_b_pair
    T1 = (k1 + (0.0 if grid1 else frac1)) / 10000
    T2 = (k1 + dk + (0.0 if grid2 else frac2)) / 10000
    expect = (k1 + (0 if grid1 else 1), k1 + dk + (0 if grid2 else 1))
    assert switch_ticks(c64, T1, T2, (k1, k1 + dk)) == expect
    assert switch_ticks(c32, T1, T2, (k1, k1 + dk)) == expect


def test_time_stays_a_division_by_the_rate(tmp_path):
    """The float32 step's t_k is tick/rate, one correctly rounded division (exact on the sample
    grid), in the statement list and in the counter's stop: the reciprocal folding of the fast
    step (1/b0 -> inv_b0) must not turn it into tick*inv_rate, which is not correctly rounded
    (1000*float32(1e-4) < 0.1 would move the phase switch).  Exact symbolic comparison."""
    from pt_codegen.lowering.discretize import build_step
    import sympy as sp

    f = tmp_path / "d.toml"
    f.write_text('[design]\nprecision = "single"\n')
    prog = build_step(load_design("pteso_ptsmc", "sim-a", f))
    tick, rate = sp.Symbol("tick", real=True), sp.Symbol("rate", real=True)
    t_stmt = next(a for a in prog.body if str(getattr(a, "target", "")) == "t")
    assert t_stmt.expr == tick / rate
    assert prog.time_of_tick() == tick / rate
    assert "inv_rate" not in {str(c.symbol) for c in prog.constants}
    assert "rate" in {str(c.symbol) for c in prog.constants}
