"""The package's layers (docs/design.md, "Layers"): import-linter's contract holds, every
package of pt_codegen is in it, and a planted back-import (a model module importing lowering,
inside a function) breaks it, so the check can fail."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

from conftest import ROOT

LINT = [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"]


def _contract() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(root))
    return subprocess.run([*LINT, "--config", str(root / "pyproject.toml"), "--no-cache"], cwd=root, env=env,
                          capture_output=True, text=True, timeout=300)


def test_every_package_is_a_layer():
    layers = {name.strip() for row in _contract()["layers"] for name in row.split("|")}
    packages = {f"pt_codegen.{p.name}" for p in (ROOT / "pt_codegen").iterdir() if (p / "__init__.py").is_file()}
    packages.add("pt_codegen.cli")
    assert packages == layers, f"packages not in the layers contract: {sorted(packages - layers)}; stale: {sorted(layers - packages)}"


def test_layers_contract_kept_and_a_back_import_breaks_it(tmp_path):
    shutil.copytree(ROOT / "pt_codegen", tmp_path / "pt_codegen", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    ok = _lint(tmp_path)
    assert ok.returncode == 0, ok.stdout[-2000:] + ok.stderr[-2000:]
    assert "1 kept, 0 broken" in ok.stdout
    plant = tmp_path / "pt_codegen" / "model" / "plant.py"
    plant.write_text(plant.read_text() + "\n\ndef _planted():\n    from pt_codegen.lowering import step  # noqa\n    return step\n")
    broken = _lint(tmp_path)
    assert broken.returncode != 0
    assert "pt_codegen.model.plant -> pt_codegen.lowering.step" in broken.stdout
