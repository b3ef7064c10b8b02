"""Shared fixtures: the committed designs, compilers, and a skip that says how to get one."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pt_codegen.toolchain.build import HOW_TO_GET

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
COMMITTED = sorted(p for p in GENERATED.iterdir() if (p / "manifest.json").is_file())


def require_compiler(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not installed: {HOW_TO_GET.get(name, 'install it')}")
    return path


@pytest.fixture(params=COMMITTED, ids=lambda p: p.name)
def committed_dir(request) -> Path:
    return request.param
