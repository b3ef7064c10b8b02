"""examples/cortex-m4: the 10 kHz SysTick-driven controller runs 1 s of emulated time in QEMU and
its 10,000 commands equal the Python reference's bit for bit."""
from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import ROOT
from test_pil import need_tools


@pytest.mark.long  # over ~3.5 s with empty caches: CI's test-ci-slow runs it
def test_interrupt_driven_example_matches_the_reference():
    need_tools()
    res = subprocess.run([sys.executable, str(ROOT / "examples" / "cortex-m4" / "run_example.py"), "--timeout", "300"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "10000 interrupts in 1.000" in res.stdout and "0 late" in res.stdout
    assert "bit for bit in 10000 of 10000 samples" in res.stdout
