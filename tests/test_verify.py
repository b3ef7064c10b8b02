"""Back to back: the generated C against the generated Python reference (and CasADi)."""
from __future__ import annotations

import shutil

import pytest

from conftest import require_compiler
from pt_codegen.verify import BITWISE, TOL_C, TOL_CASADI, TOL_SINGLE, verify


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_c_matches_python_reference(committed_dir, compiler):
    """10,000 steps (1 s at 10 kHz) in closed loop with the plant simulation and 10,000 random
    inputs: every output and state field of the C has the bit pattern of the Python reference's
    (both printed from one lowered op list, same libm), double and float32; CasADi within 1e-12
    (its own evaluation order, in double); status codes equal."""
    require_compiler(compiler)
    results = verify(committed_dir, steps=10_000, compiler=compiler, with_casadi=compiler == "gcc")
    for r in results:
        assert r.steps >= 10_000 or "CasADi" in r.label
        assert r.ok, r.table()
        assert r.tolerance in (TOL_C, TOL_CASADI, TOL_SINGLE)
        if "CasADi" not in r.label:
            assert r.tolerance == BITWISE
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
    assert "static const double Bd_2 = 4653.307213912498;" in text
    c.write_text(text.replace("Bd_2 = 4653.307213912498;", "Bd_2 = 4653.307218912498;"))
    results = verify(dst, steps=2000, with_casadi=False)
    assert not all(r.ok for r in results)
