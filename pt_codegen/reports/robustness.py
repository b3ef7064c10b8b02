"""docs/robustness.md: one page from the robustness scoreboards of several presets.

``python -m pt_codegen.reports.robustness OUT.md DIR...`` (``make robustness``, after
``pt-codegen robustness ... --out DIR`` per preset) reads each DIR's ``scoreboard.json`` and
writes their tables and plots (linked relative to OUT.md) as one page.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from pt_codegen.codegen.outdir import write_file
from pt_codegen.sweep.scoreboard_report import JSON_NAME, page


def combine(md: Path, dirs: list[Path]) -> None:
    """One page ``md`` from the scoreboard.json of each folder in ``dirs``."""
    parts = ["# Robustness of the deployed loop", "",
             "Written by `make robustness` (`pt-codegen robustness DESIGN --preset P --out DIR` per preset, then "
             "`python -m pt_codegen.reports.robustness`); every figure is computed by "
             "`pt_codegen/sweep/scoreboard.py` on the batch simulator at the design's sample rate, the plant "
             "integrated between samples, the command held.", ""]
    for d in dirs:
        data = json.loads((d / JSON_NAME).read_text(encoding="utf-8"))
        rel = os.path.relpath(d, md.parent).replace(os.sep, "/") + "/"
        images = [f for f in data["files"] if f.endswith(".png")]
        parts.append(page(data, data["rows"], images, rel, level=2))
    write_file(md, "\n".join(parts))


if __name__ == "__main__":
    combine(Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]])
