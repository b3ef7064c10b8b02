"""Back to back: the generated C against the generated Python reference (and CasADi)."""
from __future__ import annotations

import shutil

import pytest

from conftest import require_compiler
from pt_codegen.verify.backtoback import BITWISE, TOL_C, TOL_CASADI, TOL_SINGLE, verify


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_c_matches_python_reference(committed_dir, compiler):
    """10,000 steps (1 s at 10 kHz) in closed loop with the plant simulation and 10,000 random
    inputs: every output and state field of the C has the bit pattern of the Python reference's
    (both printed from one lowered op list, same libm), double and float32; CasADi within 1e-12
    (its own evaluation order, in double); status codes equal."""
    require_compiler(compiler)
    results = verify(committed_dir, steps=10_000, compiler=compiler, with_casadi=compiler == "gcc")
    for r in results:
        assert r.ok, r.table()
        if not hasattr(r, "tolerance"):  # the manifest check
            continue
        assert r.steps >= (10_000 if "rejection" not in r.label else 600) or "CasADi" in r.label
        assert r.steps > 0
        assert r.tolerance in (TOL_C, TOL_CASADI, TOL_SINGLE)
        if "CasADi" not in r.label:
            assert r.tolerance == BITWISE
    assert any("manifest" in r.label and r.ok for r in results)
    assert any("closed loop" in r.label for r in results) and any("random" in r.label for r in results)


def test_verification_detects_a_wrong_constant(tmp_path):
    """The check can fail: a C file with one constant changed by 1e-9 (relative) is caught (the
    bits of xh2 differ)."""
    require_compiler("gcc")
    src = __import__("conftest").GENERATED / "pteso_ptsmc_sim_a"
    dst = tmp_path / "pteso_ptsmc_sim_a"
    shutil.copytree(src, dst)
    c = dst / "pteso_ptsmc_sim_a.c"
    text = c.read_text()
    assert "static const double Bd[3] = {0.24251237243484935, 4653.307213912498, 0.0};" in text
    c.write_text(text.replace("4653.307213912498, 0.0};", "4653.307218912498, 0.0};"))
    results = verify(dst, steps=2000, with_casadi=False)
    assert not all(r.ok for r in results)


def _variants():
    """Every scheme x discretization x controller x delay x precision the schemes declare."""
    from pt_codegen.model.schemes import SCHEMES, get_scheme

    out = []
    for name in sorted(SCHEMES):
        sch = get_scheme(name)
        preset = "sim-b" if name == "pteso_ptsmc" else "exp"
        for method in sch.DISCRETIZATIONS:
            for ctl in getattr(sch, "CONTROLLERS", ("explicit",)):
                for delay in getattr(sch, "DELAYS", ("0",)):
                    for precision in getattr(sch, "PRECISIONS", ("double", "single")):
                        out.append((name, preset, method, ctl, delay, precision))
    return out


@pytest.mark.parametrize("variant", _variants(), ids=lambda v: "-".join(v))
def test_every_variant_verifies(variant):
    """Every discretization, controller and precision of every scheme (not only the committed
    designs): C and Python bit for bit, and CasADi's account of the whole step (statuses and
    rejected samples included) on 300 closed-loop and 300 random samples plus the rejection
    paths, and the manifest against the design.  A variant the design rules refuse is skipped
    with the reason; the baselines' float32 is not a variant (their PRECISIONS is double only)."""
    from pt_codegen.design.design import load_design
    from pt_codegen.core.spec import DesignError
    from pt_codegen.toolchain.steppers import generated_dir_for

    require_compiler("gcc")
    name, preset, method, ctl, delay, precision = variant
    try:
        d = load_design(name, preset).with_values(design__discretization=method, design__controller=ctl,
                                                  design__delay=delay,
                                                  design__precision=precision)
        gen = generated_dir_for(d)
    except DesignError as exc:
        pytest.skip(f"refused by the design rules: {exc}")
    results = verify(gen, steps=300)
    assert all(r.ok for r in results), "\n".join(r.table() for r in results)
    assert any("rejection" in getattr(r, "label", "") for r in results)
