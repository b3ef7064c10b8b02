"""The mutation suite's child process: generate (or take) the designs of one mutant, run its
check and print one verdict line (``KILLED: ...`` or ``SURVIVED``).

Run as ``python tools/mutation/child.py SPEC_JSON`` by :func:`tools.mutation.harness.run_mutant`,
with ``PYTHONPATH`` naming the mutated copy of the package, so every ``pt_codegen`` import here
is the mutant's.  Exit 1 when killed by a check, 3 on a crash (also killed), 0 when it survived.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path


def _designs(spec: dict) -> list[Path]:
    """The folders to check: the mutant's own generation, or the copied committed designs."""
    if spec["kind"] != "generator":
        return [Path(p) for p in spec["dirs"]]
    from pt_codegen.codegen.emit import generate
    from pt_codegen.design.design import load_design

    dirs = []
    for scheme, preset, precision, *extra in spec["designs"]:
        d = load_design(scheme, preset).with_values(design__precision=precision, **(extra[0] if extra else {}))
        dirs.append(generate(d, spec["out"]))
    return dirs


def _pytest_verdict(spec: dict) -> str | None:
    """A ``pytest:<test>`` check: the test run against the mutant."""
    test = str(Path(spec["root"]) / spec["check"][7:])
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "--rootdir", spec["root"],
                        test], capture_output=True, text=True, cwd=spec["out"])
    return spec["check"][7:] + " fails" if r.returncode != 0 else None


def _fast_math_verdict(gen: Path, out: Path) -> str | None:
    """The refusal check: the design's C must not compile with -ffast-math."""
    m = json.loads((gen / "manifest.json").read_text())
    src = gen / m["files"]["source"]
    r = subprocess.run(["gcc", "-std=c99", "-O2", "-ffast-math", "-c", str(src), "-o", str(out / "x.o")],
                       capture_output=True, text=True)
    return gen.name + ": builds with -ffast-math (no refusal)" if r.returncode == 0 else None


def verdict(spec: dict) -> str | None:
    """Why the mutant is killed, or None when every check passed."""
    from pt_codegen.verify.backtoback import verify

    dirs = _designs(spec)
    if spec["check"].startswith("pytest:"):
        return _pytest_verdict(spec)
    for gen in dirs:
        if spec["check"] == "fast-math":
            why = _fast_math_verdict(gen, Path(spec["out"]))
            if why:
                return why
            continue
        for r in verify(gen, steps=spec["steps"]):
            if not r.ok:
                return gen.name + ": " + r.label
    return None


def main(argv: list[str]) -> int:
    spec = json.loads(argv[1])
    try:
        why = verdict(spec)
    except BaseException as exc:  # noqa: BLE001 (a crash of the mutant kills it; the report names it)
        lines = str(exc).strip().splitlines() or [""]
        # a compiler's message: its first "error:" line (the last is often a caret line)
        line = next((ln.split("error:", 1)[1].strip() for ln in lines if "error:" in ln), lines[-1])
        line = re.sub(r"[^\s'\"]*ptc_mutant_[^/\s'\"]*", "<tmp>", line)[:160]  # the same from run to run
        print("KILLED: crash: " + type(exc).__name__ + ": " + line)
        return 3
    print("KILLED: " + why if why else "SURVIVED")
    return 1 if why else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
