"""Processor-in-the-loop on an emulated Cortex-M4F / M7 (QEMU): every float32 design bit for bit
over a 2000-sample closed-loop trace; a planted defect is caught and named; bad input, a
missing tool and a hanging emulator give one line and exit 2."""
from __future__ import annotations

import re
import shutil

import pytest

from conftest import GENERATED
from pt_codegen.cli import main
from pt_codegen.pil.target import NEWLIB_INCLUDE

SINGLE = sorted(p for p in GENERATED.iterdir() if p.name.endswith("_f32"))


def need_tools():
    for tool, pkg in (("arm-none-eabi-gcc", "gcc-arm-none-eabi"), ("qemu-system-arm", "qemu-system-arm")):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not installed: apt-get install {pkg} (.ci/run installs it)")
    if not (NEWLIB_INCLUDE / "math.h").is_file():
        pytest.skip("newlib headers missing: apt-get install libnewlib-arm-none-eabi")


@pytest.mark.parametrize("cpu", ["cortex-m4f", "cortex-m7"])
@pytest.mark.parametrize("gen_dir", SINGLE, ids=lambda p: p.name)
def test_float32_design_is_bit_exact_on_the_target(gen_dir, cpu, tmp_path, capsys):
    need_tools()
    out = tmp_path / "r.json"
    assert main(["pil", str(gen_dir), "--cpu", cpu, "--steps", "2000", "--json", str(out)]) == 0, capsys.readouterr()
    import json
    r = json.loads(out.read_text())
    assert r["steps"] == 2000 and r["mismatched_samples"] == 0 and r["first"] is None
    assert set(r["instructions"]) == {"early", "transient", "steady"}
    cal = r["calibration"]  # the timer resolves the known loop to its instruction count
    assert abs(cal["ticks_per_instruction"] / cal["expected_ticks_per_instruction"] - 1) < 1e-3
    assert 0 < r["stack_max"] < 1024


def test_catches_the_c_library_defect(tmp_path, capsys):
    """The defect of issue 11: the float32 step calling the C library's tanhf, expf, cosf (the
    lowering without the generated functions).  On the target (newlib) it differs from the
    reference (the host's libm): exit 1, the first sample and field named."""
    need_tools()
    from pt_codegen.design.design import load_design
    from pt_codegen.lowering.discretize import build_step
    from pt_codegen.codegen.emit import render
    from pt_codegen.codegen.outdir import write_generated

    d = load_design("pteso_ptsmc", "sim-a").with_values(design__precision="single")
    out = write_generated(render(build_step(d), d, expand_call=None), tmp_path / d.name)
    assert "tanhf(" in (out / f"{d.name}.c").read_text()
    assert main(["pil", str(out), "--steps", "300"]) == 1
    text = capsys.readouterr().out
    assert re.search(r"first mismatch at sample \d+, field (out|st)\.\w+", text), text
    assert "pil: FAIL" in text


def test_planted_constant_defect_is_named(tmp_path, capsys):
    """One coefficient of the generated exp changed in the C only: exit 1, sample and field named."""
    need_tools()
    src = GENERATED / "pteso_ptsmc_sim_a_f32"
    bad = tmp_path / src.name
    shutil.copytree(src, bad)
    c = bad / f"{src.name}.c"
    text, n = re.subn(r"0x1\.5554d8p-3f", "0x1.555556p-3f", c.read_text())  # a coefficient of the generated exp
    assert n >= 1
    c.write_text(text)
    assert main(["pil", str(bad), "--steps", "300"]) == 1
    assert re.search(r"first mismatch at sample \d+, field (out|st)\.\w+", capsys.readouterr().out)


def test_not_a_design_exits_2(tmp_path, capsys):
    assert main(["pil", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no manifest.json" in err and len(err.strip().splitlines()) == 1


def test_bad_cpu_exits_2(capsys):
    assert main(["pil", str(SINGLE[0]), "--cpu", "cortex-m0"]) == 2
    assert "cortex-m4f" in capsys.readouterr().err


def test_missing_cross_tool_exits_2(monkeypatch, capsys):
    monkeypatch.setenv("PATH", "/nonexistent")
    assert main(["pil", str(SINGLE[0])]) == 2
    err = capsys.readouterr().err
    assert "not found" in err and "apt-get install" in err and len(err.strip().splitlines()) == 1


def test_hanging_emulator_times_out_with_exit_2(capsys):
    need_tools()
    assert main(["pil", str(SINGLE[0]), "--steps", "300", "--timeout", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "timeout" in err and len(err.strip().splitlines()) == 1
