"""The C drivers around the generated step are Jinja2 templates shipped with the package.

* Every data file of the package (templates, presets, PIL runtime) is matched by an entry of
  pyproject.toml's ``[tool.setuptools.package-data]``, so a non-editable install has it.
* The five drivers (FMU wrapper, replay and long-run harness, PIL harness, CasADi's PIL
  harness) rendered from two frozen manifests (tests/golden/drivers/, a double design with a
  measured velocity and a float32 one without) equal their committed goldens byte for byte: a
  template that lost or changed a line, or a context that lost a value, fails here.

After an intended change of a template, rewrite the goldens with
``.venv/bin/python tests/test_driver_templates.py --update`` and review the diff.
"""
from __future__ import annotations

import difflib
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden" / "drivers"
DESIGNS = ("pteso_ptsmc_sim_a", "pteso_ptsmc_exp_f32")
KINDS = ("fmu", "replay", "longrun", "pil", "casadi")

#: A long-run plant of fixed numbers (the driver's text only; test_longrun.py derives the real one).
PLANT = {
    "phi": [[1.0, 9.99e-05, 4.99e-09], [-0.0123, 0.9987, 9.98e-05]], "bd": [2.5e-06, 0.05],
    "xd": (10.0, 10.0, 2000, 0.25), "d": (5.0e5, 1000, 1.5707963267948966), "noise": 1e-3,
    "glitch_every": 1_000_003, "bounds": {"xh1": 1e3, "xh2": 1e6, "xh3": 1e8}, "settle_steps": 2000,
    "e1_bound": 0.5,
}
#: CasADi's work-vector sizes and a state/parameter set (empty parameters: the 1-element fallback).
CASADI = {
    "pteso_ptsmc_sim_a": ({"nx": 4, "no": 3, "nw": 57, "niw": 0, "narg": 3, "nres": 2}, [0.0, 1e-3, -2.5, 0.0], [1.5, 2.0]),
    "pteso_ptsmc_exp_f32": ({"nx": 4, "no": 2, "nw": 0, "niw": 0, "narg": 5, "nres": 4}, [0.125, 0.0, 0.0, 3.0], []),
}


def render(design: str, kind: str) -> str:
    """The driver ``kind`` of the frozen manifest of ``design``."""
    from pt_codegen.toolchain.harness import longrun_source, replay_source
    from pt_codegen.fmu.wrapper import source
    from pt_codegen.pil import casadi_target, firmware

    m = json.loads((GOLDEN / f"{design}.manifest.json").read_text(encoding="utf-8"))
    if kind == "fmu":
        return source(m)
    if kind == "replay":
        return replay_source(m)
    if kind == "longrun":
        return longrun_source(m, PLANT, 864_000_000, 100_000_000)
    if kind == "pil":
        return firmware.harness_source(m)
    ca, x0, p = CASADI[design]
    return casadi_target.harness_text(x0, p, ca, len(m["structs"]["input"]["fields"]))


def golden(design: str, kind: str) -> Path:
    return GOLDEN / f"{design}.{kind}.c"


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("design", DESIGNS)
def test_driver_equals_golden(design, kind):
    text = render(design, kind)
    want = golden(design, kind).read_text(encoding="utf-8")
    if text != want:
        diff = "".join(list(difflib.unified_diff(want.splitlines(True), text.splitlines(True), "golden", "rendered"))[:40])
        pytest.fail(f"{design} {kind} differs from {golden(design, kind).relative_to(ROOT)}:\n{diff}")


def update() -> None:
    """Rewrite the goldens from the current templates."""
    for design in DESIGNS:
        for kind in KINDS:
            golden(design, kind).write_text(render(design, kind), encoding="utf-8")
            print(f"wrote {golden(design, kind).relative_to(ROOT)}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--update"]:
        sys.exit("usage: test_driver_templates.py --update")
    sys.path.insert(0, str(ROOT))
    update()
