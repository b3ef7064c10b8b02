"""cppcheck's MISRA C:2012 addon on the committed designs: no rule's count grows beyond
tests/golden/misra.json (written by ``python -m tools.misra_report --json``, see docs/misra.md), and
no finding under a Required rule is left without a listed deviation."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import GENERATED, ROOT
from tools import misra_report

GOLDEN = json.loads((ROOT / "tests" / "golden" / "misra.json").read_text())
#: One design in the default suite (about 15 s of cppcheck); every design under -m slow.
QUICK = "pteso_ptsmc_sim_a_f32"


def _require_cppcheck() -> None:
    if shutil.which("cppcheck") is None:
        pytest.skip("cppcheck not installed: apt-get install cppcheck (.ci/run does)")


def _check(name: str, source: Path) -> None:
    got = misra_report.findings(source)
    grown = {r: (n, GOLDEN[name].get(r, 0)) for r, n in got.items() if n > GOLDEN[name].get(r, 0)}
    assert not grown, f"{name}: MISRA findings grew (rule: now, committed): {grown}"
    required = [r for r, n in got.items() if n and misra_report.CATEGORY.get(r, "Required") != "Advisory"
                and r not in misra_report.DEVIATIONS]
    assert not required, f"{name}: Required rules without a deviation: {required}"


@pytest.mark.long
def test_misra_count_does_not_grow():
    _require_cppcheck()
    _check(QUICK, GENERATED / QUICK / f"{QUICK}.c")


@pytest.mark.long
@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_misra_count_does_not_grow_any_design(name):
    _require_cppcheck()
    _check(name, GENERATED / name / f"{name}.c")


@pytest.mark.long  # 20 s of cppcheck
def test_misra_check_catches_a_planted_finding(tmp_path):
    """Planted: a truth value stored in an int and an ignored return value again (10.3, 14.4,
    17.7: Required): the check fails."""
    _require_cppcheck()
    src = tmp_path / f"{QUICK}.c"
    shutil.copy(GENERATED / QUICK / f"{QUICK}.h", tmp_path)
    text = (GENERATED / QUICK / f"{QUICK}.c").read_text()
    assert "(void)memcpy(&ia" in text and "const bool " in text
    src.write_text(text.replace("(void)memcpy(&ia", "memcpy(&ia").replace("const bool ", "const int ", 1))
    with pytest.raises(AssertionError, match="grew"):
        _check(QUICK, src)
