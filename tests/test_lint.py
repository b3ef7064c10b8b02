"""ruff, as configured in pyproject.toml, is clean on the package, the tools and the tests; a
planted defect (an unused import) makes it fail, so the check can fail."""
from __future__ import annotations

import shutil
import subprocess

import pytest

from conftest import ROOT


def _ruff() -> str:
    exe = shutil.which("ruff", path=str(ROOT / ".venv" / "bin")) or shutil.which("ruff")
    if exe is None:
        pytest.skip("ruff not installed: pip install -e '.[test]'")
    return exe


def _check(*paths: str, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([_ruff(), "check", "--no-cache", *paths], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_ruff_clean():
    r = _check("pt_codegen", "tools", "tests")
    assert r.returncode == 0, r.stdout[-3000:]


def test_ruff_catches_a_planted_unused_import(tmp_path):
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    (tmp_path / "planted.py").write_text('"""A planted defect."""\nimport os\n')
    r = _check("planted.py", cwd=tmp_path)
    assert r.returncode == 1 and "F401" in r.stdout, r.stdout

