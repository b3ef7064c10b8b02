"""Generate one design: validate, discretize, print, write atomically (:mod:`.outdir`)."""
from __future__ import annotations

from pathlib import Path

from pt_codegen.design.design import Design
from pt_codegen.lowering.discretize import build_step
from pt_codegen.backends.emit import CConfig, render
from pt_codegen.backends.outdir import write_generated


def output_dir(design: Design, out: str | Path) -> Path:
    return Path(out) / design.name


def generate(design: Design, out: str | Path = "generated", discretization: str | None = None,
             precision: str | None = None) -> Path:
    """Write ``<out>/<design name>/`` with the header, source, Python reference and manifest."""
    if discretization:
        design = design.with_values(design__discretization=discretization)
    if precision:
        design = design.with_values(design__precision=precision)
    prog = build_step(design)
    files = render(prog, design, CConfig(precision=design.precision))
    return write_generated(files, output_dir(design, out))
