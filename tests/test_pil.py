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


def test_planted_defect_is_named(tmp_path, capsys):
    """One constant of the C changed in its last digit: exit 1, first sample and field named."""
    need_tools()
    src = GENERATED / "pteso_ptsmc_sim_a_f32"
    bad = tmp_path / src.name
    shutil.copytree(src, bad)
    c = bad / f"{src.name}.c"
    text = c.read_text()
    text, n = re.subn(r"static const float a1 = 2372\.0f;", "static const float a1 = 2372.001f;", text)
    assert n == 1
    c.write_text(text)
    assert main(["pil", str(bad), "--steps", "300"]) == 1
    out = capsys.readouterr().out
    assert re.search(r"first mismatch at sample \d+, field (out|st)\.\w+", out), out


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
    assert main(["pil", str(SINGLE[0]), "--steps", "20000", "--timeout", "0.5"]) == 2
    err = capsys.readouterr().err
    assert "timeout" in err and len(err.strip().splitlines()) == 1
