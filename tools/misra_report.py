"""cppcheck's MISRA C:2012 addon on every committed design: findings counted by rule, each rule
with its category (Mandatory, Required, Advisory), written to ``docs/misra.md`` (``make misra``).

``--before DIR`` also counts the designs of another generated/ folder (the code before a change)
for the before/after table; without it the before column is ``tests/golden/misra_before.json``
(the committed designs before issue 19, commit 78a2651, counted so).  ``--json F`` writes the after counts (``tests/golden/misra.json`` is
what tests/test_misra.py holds the committed designs to: no rule's count may grow).  Exit 2 when
cppcheck is missing (Debian: apt-get install cppcheck; .ci/run installs it).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from pt_codegen.reports.docblock import replace_block

ROOT = Path(__file__).resolve().parent.parent

BEGIN, END = "<!-- misra:begin -->", "<!-- misra:end -->"
#: MISRA C:2012 categories of the rules cppcheck reports on the generated code (the guidelines'
#: own classification; a rule not listed here is reported as "?" and must be added).
CATEGORY = {"2.5": "Advisory", "2.7": "Advisory", "8.4": "Required", "8.7": "Advisory", "8.9": "Advisory",
            "10.1": "Required", "10.3": "Required", "10.4": "Required", "10.6": "Required", "10.8": "Required",
            "12.1": "Advisory", "12.3": "Advisory", "13.3": "Advisory", "14.4": "Required", "15.5": "Advisory",
            "15.7": "Required", "17.7": "Required", "17.8": "Advisory", "20.9": "Required", "21.1": "Required", "21.15": "Required"}
#: Findings not fixed, with the reason (the Required ones must all be fixed or listed here).
DEVIATIONS = {
    "2.5": "the header's status-code and guard macros are the API; a unit that does not use one is not dead code",
    "8.7": "init, step, check_params and set_params are the API: external linkage is their purpose",
    "8.9": "the folded constants stay at file scope, one block the reader finds above the step, "
           "even where one function reads them",
    "12.1": "a * b + c is printed without parentheses that C's precedence does not need; every "
            "operation is written in the order the op list gives (docs/design.md)",
    "12.3": "cppcheck 2.10 reports `double L1, L2, L3;` (a declaration list, not the comma operator)",
    "21.15": "same_bits copies a double (float) into a uint64_t (uint32_t) of its size with memcpy: the "
             "bit pattern is what it compares (the defined way to read it; a union or pointer cast is not)",
}
_FINDING = re.compile(r"\[misra-c2012-(\d+\.\d+)\]")


def cppcheck() -> str | None:
    return shutil.which("cppcheck")


def findings(source: Path) -> Counter:
    """Rule -> number of findings of cppcheck's misra addon in ``source`` (C99).  Run on a copy
    of the source and its headers in a temporary folder: the addon writes its .dump files beside
    the file it reads, and the design folder is not this tool's to write into."""
    with tempfile.TemporaryDirectory(prefix="ptc-misra-") as tmp:
        for f in (source, *source.parent.glob("*.h")):
            shutil.copy(f, tmp)
        res = subprocess.run([cppcheck() or "cppcheck", "--addon=misra", "--std=c99", "-q", f"-I{tmp}",
                              str(Path(tmp) / source.name)], capture_output=True, text=True)
    return Counter(_FINDING.findall(res.stderr))


def count(generated: Path, jobs: int = 2) -> dict[str, Counter]:
    """Design -> its findings by rule, for every design folder of ``generated``."""
    dirs = sorted(p for p in generated.iterdir() if (p / "manifest.json").is_file())
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return dict(zip((d.name for d in dirs), pool.map(lambda d: findings(d / f"{d.name}.c"), dirs)))


def _key(rule: str) -> tuple[int, int]:
    a, b = rule.split(".")
    return int(a), int(b)


def table(after: dict[str, Counter], before: dict[str, Counter] | None) -> str:
    """The markdown section: one row per rule, totals over the designs, before and after."""
    tot_a = sum(after.values(), Counter())
    tot_b = sum(before.values(), Counter()) if before else Counter()
    rules = sorted(set(tot_a) | set(tot_b), key=_key)
    head = "| rule | category | " + ("before | " if before else "") + "after | fixed or deviation |"
    lines = [head, "|---|---|" + ("---|" if before else "") + "---|---|"]
    for r in rules:
        why = "fixed" if tot_a[r] == 0 else DEVIATIONS.get(r, "**open**")
        cells = [r, CATEGORY.get(r, "?"), *([str(tot_b[r])] if before else []), str(tot_a[r]), why]
        lines.append("| " + " | ".join(cells) + " |")
    total = f"{sum(tot_a.values())} findings after" + (f", {sum(tot_b.values())} before" if before else "")
    per = ", ".join(f"`{d}` {sum(c.values())}" for d, c in after.items())
    return "\n".join([f"cppcheck {version()} `--addon=misra --std=c99` on the {len(after)} committed designs: "
                      f"{total}. Per design (after): {per}.", "", *lines]) + "\n"


def version() -> str:
    out = subprocess.run([cppcheck() or "cppcheck", "--version"], capture_output=True, text=True).stdout
    return out.strip().split()[-1] if out else "?"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generated", type=Path, default=ROOT / "generated")
    ap.add_argument("--before", type=Path, help="another generated/ folder: the before column")
    ap.add_argument("--before-json", type=Path, default=ROOT / "tests" / "golden" / "misra_before.json",
                    help="the before column as counted once (design -> rule -> n), when --before is not given")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "misra.md")
    ap.add_argument("--json", type=Path, help="write the after counts (design -> rule -> n)")
    args = ap.parse_args(argv)
    if cppcheck() is None:
        print("misra_report: cppcheck not installed (apt-get install cppcheck)", file=sys.stderr)
        return 2
    after = count(args.generated)
    if args.before:
        before = count(args.before)
    elif args.before_json.is_file():
        before = {d: Counter(c) for d, c in json.loads(args.before_json.read_text()).items()}
    else:
        before = None
    section = table(after, before)
    print(section)
    replace_block(args.doc, BEGIN, END, section, "MISRA C:2012 (cppcheck's misra addon)")
    if args.json:
        args.json.write_text(json.dumps({d: dict(sorted(c.items(), key=lambda kv: _key(kv[0])))
                                         for d, c in after.items()}, indent=1) + "\n", encoding="utf-8")
    open_required = [r for r, n in sum(after.values(), Counter()).items()
                     if n and CATEGORY.get(r) in ("Required", "Mandatory", None) and r not in DEVIATIONS]
    if open_required:
        print(f"misra_report: Required rules neither fixed nor listed as deviations: {', '.join(open_required)}",
              file=sys.stderr)
    return 1 if open_required else 0


if __name__ == "__main__":
    sys.exit(main())
