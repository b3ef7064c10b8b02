"""The scheme contract (pt_codegen/model/schemes/protocol.py) and the one registry: every
registered scheme meets it, a module that misses a piece is one line naming it (exit 2 for a
user's module), the generic code asks for optional hooks through the contract only."""

from __future__ import annotations

import csv
import json
import re
import shutil
from pathlib import Path
from types import ModuleType

import pytest

from pt_codegen.core.spec import DesignError
from pt_codegen.model.schemes import BUILTIN, ENV_VAR, SCHEMES, get_scheme
from pt_codegen.model.schemes.protocol import (
    DEFAULTS,
    DISCRETIZATIONS,
    OPTIONAL,
    SchemeError,
    check_scheme,
    has_hook,
    option,
    required_members,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "schemes" / "leso_smc.py"


@pytest.fixture
def user_schemes(monkeypatch):
    """Set PT_CODEGEN_SCHEMES for one test; the registry is read again before and after."""

    def use(*entries: str) -> None:
        monkeypatch.setenv(ENV_VAR, ":".join(entries))
        SCHEMES.reload()

    yield use
    monkeypatch.delenv(ENV_VAR, raising=False)
    SCHEMES.reload()


def _example_module() -> ModuleType:
    import importlib.util

    spec = importlib.util.spec_from_file_location("leso_smc_for_test", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _without(module: ModuleType, name: str) -> ModuleType:
    copy = ModuleType(module.__name__)
    copy.__dict__.update({k: v for k, v in vars(module).items() if k != name})
    return copy


def test_every_registered_scheme_meets_the_contract():
    """The built-ins are registered and each passes the check (registration already ran it;
    run again here so a weakened registry cannot hide a failure)."""
    assert {m.NAME for m in BUILTIN} <= set(SCHEMES)
    for name, scheme in SCHEMES.items():
        check_scheme(scheme, name)
        assert scheme.NAME == name


def test_the_contract_names_what_the_generic_code_reads():
    """The attributes the issue found by grepping every ``scheme.X`` are in the contract,
    required or optional (the list is the contract's, not a list of schemes)."""
    required = set(required_members())
    assert required >= {
        "NAME",
        "TITLE",
        "SPECS",
        "symbols",
        "cross_checks",
        "STATE",
        "STATE_UNITS",
        "STATE_INIT",
        "DISCRETIZATIONS",
        "CONTROLLERS",
        "DELAYS",
        "OBSERVER",
        "OUTPUTS",
        "observer_gain",
        "observer_rhs",
        "controller",
        "horizon",
        "metric_times",
        "SOURCE_NOTE",
        "HORIZON_COMMENT",
        "header_notes",
    }
    assert set(OPTIONAL) >= {
        "observer_polynomial",
        "zoh_update",
        "zoh_gain_scale",
        "sampled_controller",
        "surface_functions",
        "sliding_surface",
        "control_law",
        "PRECISIONS",
        "CONDITIONS",
    }
    assert set(DEFAULTS) <= set(OPTIONAL) and not required & set(OPTIONAL)


@pytest.mark.parametrize("name", required_members())
def test_a_missing_required_attribute_is_one_line_naming_it(name):
    """Each required attribute removed from the worked example: SchemeError (a DesignError,
    exit 2), one line, naming the attribute."""
    module = _without(_example_module(), name)
    with pytest.raises(SchemeError) as exc:
        check_scheme(module, "scheme module 'x.py'")
    text = str(exc.value)
    assert isinstance(exc.value, DesignError) and "\n" not in text
    assert f"'{name}'" in text and text.startswith(
        "scheme module 'x.py': missing required attribute"
    )


@pytest.mark.parametrize(
    "attr, value, says",
    [
        ("DISCRETIZATIONS", ("zoh", "bdf2"), "'DISCRETIZATIONS'"),
        ("CONTROLLERS", ("implicit",), "'CONTROLLERS' offers 'implicit'"),
        ("DELAYS", (), "'DELAYS'"),
        ("STATE", ("a", "b"), "'STATE'"),
        ("STATE_INIT", {"xh1": "xh1_0", "xh2": "xh2_0", "xh3": "nope"}, "'STATE_INIT' maps 'xh3'"),
        ("NAME", "Leso", "'NAME'"),
        ("controller", 3, "'controller' must be a function"),
        ("observer_polynomial", None, "'DISCRETIZATIONS' offers 'zoh' but 'observer_polynomial'"),
    ],
)
def test_a_malformed_attribute_is_one_line_naming_it(attr, value, says):
    module = _example_module()
    if value is None:
        delattr(module, attr)
    else:
        setattr(module, attr, value)
    with pytest.raises(SchemeError, match=re.escape(says)):
        check_scheme(module, "m")


def test_has_hook_and_option_accept_declared_names_only():
    """A probe for a name the contract does not declare is an error, so the probes and the
    contract cannot drift apart; option() gives the declared default."""
    scheme = get_scheme("fteso_csmc")
    assert has_hook(get_scheme("pteso_ptsmc"), "sampled_controller") and not has_hook(
        scheme, "sampled_controller"
    )
    with pytest.raises(KeyError, match="not an optional hook"):
        has_hook(scheme, "zoh_updates")
    with pytest.raises(KeyError, match="not an optional attribute"):
        option(scheme, "PRECISION")
    assert option(get_scheme("pteso_ptsmc"), "PRECISIONS") == DEFAULTS["PRECISIONS"]
    assert option(scheme, "PRECISIONS") == ("double",)


def test_no_duck_typed_probe_of_a_scheme_is_left():
    """No ``hasattr(scheme, ...)`` / ``getattr(scheme, ...)`` in the package outside the contract
    itself: optional pieces are asked for through has_hook/option.  The pattern is checked to
    match a planted probe."""
    probe = re.compile(r"\b(hasattr|getattr)\(\s*(ctx\.)?(scheme|sch|get_scheme\([^)]*\))\s*,")
    assert probe.search('nonlinear = hasattr(scheme, "zoh_update")')
    assert probe.search('getattr(get_scheme(design.scheme), "X", None)')
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in sorted((ROOT / "pt_codegen").rglob("*.py"))
        if p.name != "protocol.py"
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if probe.search(line)
    ]
    assert not hits, hits


def test_discretization_methods_are_the_contracts():
    """The lowering's methods are keyed by the contract's names, and each scheme offers a subset."""
    from pt_codegen.design.design import DISCRETIZATIONS as offered
    from pt_codegen.lowering.discretizations import METHODS

    assert tuple(METHODS) == DISCRETIZATIONS == offered
    for scheme in SCHEMES.values():
        assert set(scheme.DISCRETIZATIONS) <= set(METHODS)


def test_every_condition_set_a_scheme_names_is_importable():
    """A scheme's CONDITIONS (a dotted name: data, the model layer never imports analysis)
    resolves to a module with conditions(); every built-in has one; a scheme without one has
    no conditions and asking for them is a DesignError."""
    from pt_codegen.analysis.conditions import _conditions_function, condition_sets, has_conditions

    for name in SCHEMES:
        if option(get_scheme(name), "CONDITIONS") is not None:
            assert callable(_conditions_function(name)) and has_conditions(name)
    assert {m.NAME for m in BUILTIN} <= set(condition_sets())
    with pytest.raises(DesignError, match="no gain conditions"):
        _conditions_function("nope")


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
    from pt_codegen.cli import main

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
    from pt_codegen.cli import main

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


def test_worked_example_generates_verifies_and_simulates(tmp_path, user_schemes, capsys):
    """docs/adding-a-scheme.md's worked example (examples/schemes/leso_smc.py), registered the way
    a user registers it (PT_CODEGEN_SCHEMES): generate, verify (C against Python bit for bit,
    CasADi within its tolerance, the manifest) and simulate at both rates."""
    from conftest import require_compiler
    from pt_codegen.cli import main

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


def test_worked_example_sweeps(tmp_path, user_schemes):
    """A 2-run sweep of the worked example on Dask (its default --conditions auto, the scheme has
    no condition set: no ``holds:`` column, no failing worker); the k = 2000 run has the max |e1|
    of ``simulate --rate sampled`` bit for bit (the sweep runs the same sampled loop)."""
    from conftest import require_compiler
    from pt_codegen.cli import main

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
    assert all(r["diverged"] == "False" and r["error"] == "" for r in rows)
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


@pytest.mark.parametrize("key, value", [("discretization", "zoh"), ("precision", "single")])
def test_a_choice_the_scheme_does_not_offer_names_the_option(key, value):
    """A design choice outside the scheme's subset is refused naming where it came from (the
    option, not the preset) and the scheme's allowed values."""
    from pt_codegen.design.design import load_design

    with pytest.raises(DesignError) as exc:
        load_design("fteso_csmc", "exp", options={f"design.{key}": (f"--{key}", value)})
    text = str(exc.value)
    assert text.startswith(f"option --{key}: key 'design.{key}' = '{value}' is not supported"), text
    scheme = get_scheme("fteso_csmc")
    allowed = option(scheme, "PRECISIONS") if key == "precision" else scheme.DISCRETIZATIONS
    assert text.endswith("allowed: " + ", ".join(repr(a) for a in allowed))
