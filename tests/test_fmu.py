"""pt-codegen fmu: FMPy validates the FMU, and in closed loop with the plant (FMPy as the
co-simulation master) it gives the Python reference's trajectory bit for bit."""
from __future__ import annotations

import zipfile

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.cli import main

fmpy = pytest.importorskip("fmpy", reason="fmpy not installed (pip install fmpy; make setup installs it)")

DESIGNS = ["pteso_ptsmc_sim_a_f32", "pteso_ptsmc_sim_a", "fteso_csmc_exp"]


@pytest.mark.parametrize("name", DESIGNS)
def test_fmu_validates_and_matches_the_reference_in_closed_loop(name, tmp_path):
    require_compiler("gcc")
    from fmpy.validation import validate_fmu

    from pt_codegen.fmu.cosim import closed_loop

    out = tmp_path / f"{name}.fmu"
    assert main(["fmu", str(GENERATED / name), "--out", str(out)]) == 0
    assert validate_fmu(str(out)) == []
    names = zipfile.ZipFile(out).namelist()
    assert "modelDescription.xml" in names and f"sources/{name}.c" in names and "sources/fmu.c" in names
    assert any(n.startswith("binaries/") and n.endswith(".so") for n in names)
    r = closed_loop(out, GENERATED / name, 2000)
    assert r["steps"] == 2000 and r["bit_equal_u"] and r["max_dx1"] == 0.0 and r["max_abs_u"] > 0.1


def test_fmu_check_catches_a_planted_defect(tmp_path):
    """The FMU built from a copy with one coefficient of the generated exp changed: the closed loop differs."""
    require_compiler("gcc")
    import shutil

    from pt_codegen.fmu.cosim import closed_loop

    src = GENERATED / "pteso_ptsmc_sim_a_f32"
    bad = tmp_path / src.name
    shutil.copytree(src, bad)
    c = bad / f"{src.name}.c"
    text = c.read_text()
    assert "0x1.5554d8p-3f" in text  # a coefficient of the generated exp (exact hex literal)
    c.write_text(text.replace("0x1.5554d8p-3f", "0x1.555556p-3f"))
    out = tmp_path / "bad.fmu"
    assert main(["fmu", str(bad), "--out", str(out)]) == 0
    r = closed_loop(out, src, 500)
    assert not r["bit_equal_u"] and r["max_du"] > 0


def test_fmu_bad_input_exits_2(tmp_path, capsys):
    assert main(["fmu", str(tmp_path)]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    existing = tmp_path / "x.fmu"
    existing.write_text("mine")
    assert main(["fmu", str(GENERATED / "pteso_ptsmc_sim_a_f32"), "--out", str(existing)]) == 2
    assert existing.read_text() == "mine" and "exists" in capsys.readouterr().err
