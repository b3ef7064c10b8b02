"""Every committed design compiles for a Cortex-M4F (gcc with newlib, and clang) with the strict flags."""
from __future__ import annotations

import subprocess

import pytest

from conftest import require_compiler
from pt_codegen.toolchain.build import load_manifest
from tools import cross_report


@pytest.mark.parametrize("compiler", ["arm-none-eabi-gcc", "clang"])
def test_compiles_for_cortex_m4f_without_diagnostics(committed_dir, compiler, tmp_path):
    """-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2 plus the strict flags,
    with newlib's headers: no diagnostic at all, and the object has no writable data (.data and
    .bss are 0: the state lives in the caller's struct)."""
    cc = require_compiler(compiler)
    if not (cross_report.NEWLIB_INCLUDE / "math.h").is_file():
        pytest.skip(f"newlib headers missing: {cross_report.HOW['newlib']}")
    size = require_compiler("arm-none-eabi-size")
    m = load_manifest(committed_dir)
    target = [] if compiler.startswith("arm") else ["--target=arm-none-eabi", "-isystem", str(cross_report.NEWLIB_INCLUDE)]
    obj = tmp_path / "x.o"
    res = subprocess.run([cc, *target, *cross_report.M4F, *cross_report.strict_for(m), *cross_report.OPT, "-c",
                          str(committed_dir / m["files"]["source"]), "-o", str(obj)], capture_output=True, text=True)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    text, data, bss = cross_report.berkeley_size(size, obj)
    assert text > 0 and data == 0 and bss == 0
