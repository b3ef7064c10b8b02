"""The scheme contract (pt_codegen/model/schemes/protocol.py) and the one registry: every
registered scheme meets it, a module that misses a piece is one line naming it (exit 2 for a
user's module), the generic code asks for optional hooks through the contract only."""

from __future__ import annotations

import re
from types import ModuleType

import pytest

from pt_codegen.core.spec import DesignError
from pt_codegen.model.schemes import BUILTIN, SCHEMES, get_scheme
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

from conftest import EXAMPLE_SCHEME as EXAMPLE
from conftest import ROOT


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
