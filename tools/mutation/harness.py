"""The mutation suite: planted defects that ``pt-codegen verify`` (or the fast-math refusal)
must catch.  ``make test-mutants`` runs every mutant (``python -m tools.mutation``) and writes the
score to ``docs/mutants.md``.

Two kinds of mutant:

* **generator** mutants edit a copy of the ``pt_codegen`` package (a printer, a lowering stage,
  an optimisation pass, a template); a fresh process generates designs with that copy and
  verifies them.  The mutant is killed when a check fails or the generation crashes.  (The
  test that the committed ``generated/`` is current would flag any change of output; it is not
  counted: the question is whether verify sees the defect in a design made by it.)
* **emitted** mutants edit a copy of a committed design's files (the C, the Python reference,
  the manifest) and verify that.

Each edit replaces an exact text that must occur exactly once.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from tools.mutation.mutants_table import MUTANTS

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "pt_codegen"

#: The child process (a module of its own): generate or take the designs, run the check, report.
CHILD = Path(__file__).resolve().parent / "child.py"


@dataclass
class Outcome:
    name: str
    killed: bool
    detail: str
    seconds: float


def _apply(base: Path, edits) -> None:
    for path, old, new in edits:
        f = base / path
        text = f.read_text(encoding="utf-8")
        n = text.count(old)
        if n != 1:
            raise ValueError(f"mutant edit of {path}: the text to replace occurs {n} times, not once: {old!r}")
        f.write_text(text.replace(old, new), encoding="utf-8")


def run_mutant(mutant, steps: int = 500, python: str = sys.executable) -> Outcome:
    """Plant ``mutant`` in a temporary copy and run its check in a fresh process."""
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="ptc_mutant_") as tmp:
        tmp = Path(tmp)
        # a mutant's crash names the first key it misses, in the order of a set of SymPy symbols
        # (hashed with the interpreter's seed): one seed keeps docs/mutants.md the same run to run
        env = dict(os.environ, PYTHONHASHSEED="0")
        spec = {"kind": mutant.kind, "check": mutant.check, "steps": steps, "out": str(tmp / "out"), "root": str(ROOT)}
        (tmp / "out").mkdir()
        if mutant.kind == "generator":
            src = tmp / "src"
            if mutant.check.startswith("pytest:"):
                spec["designs"] = []
            shutil.copytree(PACKAGE, src / "pt_codegen", ignore=shutil.ignore_patterns("__pycache__"))
            shutil.copytree(ROOT / "templates", src / "templates")
            _apply(src, mutant.edits)
            env["PYTHONPATH"] = str(src)
            spec["designs"] = [list(d) for d in mutant.designs]
        else:
            dirs = []
            for folder in mutant.designs:
                dst = tmp / "emitted" / folder
                shutil.copytree(ROOT / "generated" / folder, dst)
                dirs.append(str(dst))
            _apply(tmp / "emitted", mutant.edits)
            spec["dirs"] = dirs
        res = subprocess.run([python, str(CHILD), json.dumps(spec)], capture_output=True, text=True, env=env,
                             cwd=tmp, timeout=1800)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith(("KILLED", "SURVIVED"))]
    detail = lines[-1] if lines else f"no verdict (exit {res.returncode}): {res.stderr.strip()[-200:]}"
    return Outcome(mutant.name, detail.startswith("KILLED"), detail.removeprefix("KILLED: "), time.monotonic() - t0)


def report(outcomes: list[Outcome]) -> str:
    """docs/mutants.md: the score, every mutant with the check that killed it, every survivor
    named and explained."""
    by_name = {m.name: m for m in MUTANTS}
    killed = sum(o.killed for o in outcomes)
    lines = [
        "# Mutation suite",
        "",
        "Written by `python -m tools.mutation` (`make test-mutants`); do not edit.  Each mutant plants one",
        "defect in a copy of the generator (a printer, a lowering stage, an optimisation pass, a",
        "template) or of a committed design's emitted files; the generator's mutants generate fresh",
        "designs, and `pt-codegen verify` (or, for the finite-math guard, a `-ffast-math` build; for a",
        "defect verify cannot see, a named test) must fail on them.  See `tools/mutation/harness.py`",
        "and `tools/mutation/mutants_table.py`.",
        "",
        f"**Score: {killed} of {len(outcomes)} mutants killed.**",
        "",
        "| mutant | area | defect | result |",
        "|---|---|---|---|",
    ]
    for o in outcomes:
        m = by_name[o.name]
        result = f"killed: {o.detail}" if o.killed else f"**survived**: {o.detail}"
        lines.append(f"| `{o.name}` | {m.area} | {m.what} | {result.replace('|', '/')} |")
    survivors = [o for o in outcomes if not o.killed]
    lines += ["", "## Survivors", ""]
    if not survivors:
        lines.append("None.")
    for o in survivors:
        lines.append(f"* `{o.name}`: {by_name[o.name].why or 'not explained'}")
    by_test = [o for o in outcomes if o.killed and by_name[o.name].check.startswith("pytest:")]
    if by_test:
        lines += ["", "## Killed by a test, not by verify", "",
                  "Each of these is checked by the named test; the reason verify does not see it:", ""]
        lines += [f"* `{o.name}`: {by_name[o.name].why or 'not given'}" for o in by_test]
    return "\n".join(lines) + "\n"
