"""The mutation suite's fast part: every planted edit still applies to the current code, and a
few mutants (an emitted safe-output defect, a default that disagrees with the manifest, a generator
defect in the input check) are killed.  ``make test-mutants`` runs them all."""
from __future__ import annotations

import pytest

from conftest import GENERATED, ROOT, require_compiler
from tools.mutation.mutants_table import MUTANTS
from tools.mutation.harness import run_mutant


def test_every_mutant_edit_applies():
    """Each edit's text occurs exactly once in the current package or committed design, so no
    mutant silently plants nothing."""
    for m in MUTANTS:
        for path, old, new in m.edits:
            base = ROOT if m.kind == "generator" else GENERATED
            text = (base / path).read_text(encoding="utf-8")
            assert text.count(old) == 1, (m.name, path, old)
            assert old != new, m.name


@pytest.mark.parametrize("name", ["emitted-safe-output-changed", "emitted-default-gain-changed", "step-no-input-bounds"])
def test_mutant_is_killed(name):
    """Planted in a copy, the defect makes verify fail (a fresh process; the generator mutant
    generates its designs with the mutated copy)."""
    require_compiler("gcc")
    m = next(m for m in MUTANTS if m.name == name)
    out = run_mutant(m, steps=300)
    assert out.killed, out.detail
