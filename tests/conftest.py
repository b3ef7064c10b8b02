"""Shared fixtures: the committed designs, compilers, and a skip that says how to get one."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

from pt_codegen.toolchain.build import HOW_TO_GET

ROOT = Path(__file__).resolve().parent.parent
# The tools package (tools/) for the tests that drive it: appended, never prepended, so that a
# package on PYTHONPATH (the mutation suite's mutated copy of pt_codegen) is the one imported.
if str(ROOT) not in sys.path:
    sys.path.append(str(ROOT))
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


#: The worked example of docs/adding-a-scheme.md.
EXAMPLE_SCHEME = ROOT / "examples" / "schemes" / "leso_smc.py"


@pytest.fixture
def user_schemes(monkeypatch):
    """Set PT_CODEGEN_SCHEMES for one test (``use(entry, ...)``); the registry is read again
    after each change and after the test."""
    import os

    from pt_codegen.model.schemes import ENV_VAR, SCHEMES

    def use(*entries: str) -> None:
        monkeypatch.setenv(ENV_VAR, os.pathsep.join(entries))
        SCHEMES.reload()

    yield use
    monkeypatch.delenv(ENV_VAR, raising=False)
    SCHEMES.reload()
