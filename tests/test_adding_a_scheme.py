"""docs/adding-a-scheme.md, tested: its worked example (examples/schemes/leso_smc.py) registered
as a user registers a scheme generates, verifies, simulates and sweeps; the guide quotes the
file unchanged; a user's module that misses a piece or cannot be loaded is one line, exit 2;
entry points and dotted names register a scheme too."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path

import pytest

from conftest import EXAMPLE_SCHEME as EXAMPLE
from conftest import ROOT, require_compiler
from pt_codegen.cli import main
from pt_codegen.model.schemes import ENV_VAR, SCHEMES, get_scheme
from pt_codegen.model.schemes.protocol import SchemeError


def _broken_copy(tmp_path: Path, drop: str) -> Path:
    """The worked example (with its presets) in tmp_path, the function ``drop`` removed."""
    folder = tmp_path / "schemes"
    shutil.copytree(EXAMPLE.parent, folder)
    path = folder / EXAMPLE.name
    text, n = re.subn(rf"\ndef {drop}\(.*?(?=\n\n\ndef |\Z)", "\n", path.read_text(), flags=re.S)
    assert n == 1
    path.write_text(text)
    return path


def test_user_module_missing_metric_times_exit_2(tmp_path, user_schemes, capsys):
    """The issue's case: a user's scheme without metric_times.  generate refuses (exit 2), one
    line naming the attribute and the module, never 'internal error'."""
    user_schemes(str(_broken_copy(tmp_path, "metric_times")))
    rc = main(["generate", "leso_smc", "--preset", "sim", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err, err
    assert "missing required attribute 'metric_times'" in err and "PT_CODEGEN_SCHEMES entry" in err
    assert "internal error" not in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "entry, says",
    [
        ("missing.py", "no such file"),
        ("no_such_module_xyz", "cannot be imported: ModuleNotFoundError"),
    ],
)
def test_user_module_that_cannot_be_loaded_exit_2(tmp_path, user_schemes, capsys, entry, says):
    user_schemes(str(tmp_path / entry) if entry.endswith(".py") else entry)
    rc = main(["generate", "pteso_ptsmc", "--preset", "sim-a", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and says in err, err


def test_user_module_registration_rules(tmp_path, user_schemes):
    """A user's scheme needs PRESETS with a preset in it and a NAME not already taken."""
    folder = tmp_path / "schemes"
    shutil.copytree(EXAMPLE.parent, folder)
    path = folder / EXAMPLE.name
    user_schemes(str(path))
    assert "leso_smc" in SCHEMES
    path.write_text(path.read_text().replace('NAME = "leso_smc"', 'NAME = "pteso_ptsmc"'))
    user_schemes(str(path))
    with pytest.raises(SchemeError, match="'NAME' = 'pteso_ptsmc' is already registered"):
        get_scheme("pteso_ptsmc")
    path.write_text(
        path.read_text()
        .replace('NAME = "pteso_ptsmc"', 'NAME = "leso_smc"')
        .replace('/ "presets" / NAME', '/ "elsewhere"')
    )
    user_schemes(str(path))
    with pytest.raises(SchemeError, match="'PRESETS' = .* must be a folder"):
        len(SCHEMES)


@pytest.mark.long  # over ~3 s with empty caches (an end-to-end CLI run): CI's test-ci-slow runs it
def test_worked_example_generates_verifies_and_simulates(tmp_path, user_schemes, capsys):
    """docs/adding-a-scheme.md's worked example (examples/schemes/leso_smc.py), registered the way
    a user registers it (PT_CODEGEN_SCHEMES): generate, verify (C against Python bit for bit,
    CasADi within its tolerance, the manifest) and simulate at both rates."""
    require_compiler("gcc")
    user_schemes(str(EXAMPLE))
    out = tmp_path / "out"
    assert main(["generate", "leso_smc", "--preset", "sim", "--out", str(out)]) == 0
    assert main(["verify", str(out / "leso_smc_sim")]) == 0
    text = capsys.readouterr().out
    assert "C (gcc) vs Python reference, closed loop: 10000 steps, bit for bit -> PASS" in text
    assert "CasADi vs Python reference, closed loop" in text and "verify: PASS" in text
    for rate in ("sampled", "continuous"):
        path = tmp_path / f"{rate}.json"
        assert (
            main(
                [
                    "simulate",
                    "leso_smc",
                    "--preset",
                    "sim",
                    "--rate",
                    rate,
                    "--metrics-json",
                    str(path),
                ]
            )
            == 0
        )
        assert (
            0 < json.loads(path.read_text())["metrics"]["max_abs_e1_after_T2"] < 1.0
        )  # um: the loop tracks


@pytest.mark.long
def test_worked_example_sweeps(tmp_path, user_schemes):
    """A 2-run sweep of the worked example on Dask (its default --conditions auto, the scheme has
    no condition set: no ``holds:`` column, no failing worker); the k = 2000 run has the max |e1|
    of ``simulate --rate sampled`` bit for bit (the sweep runs the same sampled loop)."""
    require_compiler("gcc")
    user_schemes(str(EXAMPLE))
    path = tmp_path / "sampled.json"
    assert (
        main(
            [
                "simulate",
                "leso_smc",
                "--preset",
                "sim",
                "--rate",
                "sampled",
                "--metrics-json",
                str(path),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "sweep",
                "leso_smc",
                "--preset",
                "sim",
                "--grid",
                "controller.k=1000,2000",
                "--workers",
                "1",
                "--quiet",
                "--no-plots",
                "--out",
                str(tmp_path / "sweep"),
            ]
        )
        == 0
    )
    with open(tmp_path / "sweep" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and not any(k.startswith("holds:") for k in rows[0])
    assert all(r["diverged"] == "False" and r["error"] == "none" for r in rows)
    (same,) = [r for r in rows if float(r["controller.k"]) == 2000.0]
    assert (
        float(same["max_e1_after_T2"])
        == json.loads(path.read_text())["metrics"]["max_abs_e1_after_T2"]
    )


def test_the_guide_quotes_the_worked_example_unchanged():
    """Every code block of docs/adding-a-scheme.md that says it is from the example file is
    in that file verbatim (the guide cannot drift from the tested module); the check fails on
    a planted change."""
    doc = (ROOT / "docs" / "adding-a-scheme.md").read_text()
    source = EXAMPLE.read_text()
    marker = "# examples/schemes/leso_smc.py\n"
    blocks = [
        b.split(marker, 1)[1]
        for b in re.findall(r"```python\n(.*?)```", doc, flags=re.S)
        if b.startswith(marker)
    ]
    assert len(blocks) >= 2
    for block in blocks:
        assert block.strip() in source, block
    assert blocks[0].strip().replace("P.l3 * wo**3", "P.l3 * wo**2") not in source


def test_entry_point_and_dotted_name_register_a_scheme(monkeypatch, user_schemes):
    """The other two ways in: an entry point of the group pt_codegen.schemes, and a dotted
    module name in PT_CODEGEN_SCHEMES (the example's folder on sys.path)."""
    from importlib.metadata import EntryPoint

    import pt_codegen.model.schemes as registry

    monkeypatch.delenv(ENV_VAR, raising=False)
    monkeypatch.syspath_prepend(str(EXAMPLE.parent))
    SCHEMES.reload()
    assert "leso_smc" not in SCHEMES
    ep = EntryPoint(name="leso_smc", value="leso_smc", group=registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [ep] if group == ep.group else [])
    SCHEMES.reload()
    assert get_scheme("leso_smc").__name__ == "leso_smc"
    monkeypatch.setattr(registry, "entry_points", lambda group: [])
    user_schemes("leso_smc")
    assert get_scheme("leso_smc").NAME == "leso_smc"


def test_an_unregistered_scheme_says_how_to_register(tmp_path, monkeypatch, capsys):
    """Without the registration the example's name is unknown: one line, exit 2, naming the
    known schemes and the two ways to add one."""
    monkeypatch.delenv(ENV_VAR, raising=False)
    SCHEMES.reload()
    rc = main(["generate", "leso_smc", "--preset", "sim", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err, err
    assert "unknown design 'leso_smc'; known: " in err and "pteso_ptsmc" in err
    assert "PT_CODEGEN_SCHEMES" in err and "pt_codegen.schemes" in err
