"""Design files: presets load, overrides apply, bad input is refused with file, key and range."""
from __future__ import annotations

import pytest

from pt_codegen.design.design import load_design, preset_names
from pt_codegen.core.spec import DesignError


def write(tmp_path, text: str):
    f = tmp_path / "my_design.toml"
    f.write_text(text, encoding="utf-8")
    return f


def test_presets_load():
    assert preset_names("pteso_ptsmc") == ["exp", "sim-a", "sim-b"]
    a = load_design("pteso_ptsmc", "sim-a")
    assert (a.param("T1"), a.param("T2"), a.velocity, a.limits) == (0.01, 0.1, "measured", None)
    b = load_design("pteso_ptsmc", "sim-b")
    assert (b.param("T1"), b.param("T2")) == (0.03, 0.05)
    e = load_design("pteso_ptsmc", "exp")
    assert (e.param("l1"), e.param("rho0"), e.param("k0"), e.velocity, e.limits) == (16.0, 20.0, 300.0, "estimated", (-2.0, 12.0))
    assert a.name == "pteso_ptsmc_sim_a"


def test_design_file_overrides_parameters_and_plant(tmp_path):
    f = write(tmp_path, "[controller]\nk0 = 1e4\n[plant]\na0 = 3.0e6\n[design]\nname = \"my_ctrl\"\n")
    d = load_design("pteso_ptsmc", "sim-a", f)
    assert d.param("k0") == 1e4 and d.param("a0") == 3.0e6 and d.name == "my_ctrl"
    assert d.param("k1") == 20.0  # untouched keys keep the preset's value


@pytest.mark.parametrize("text, key, fragment", [
    ("[observer]\nmu1 = 1.5\n", "observer.mu1", "(0.0, 1.0)"),
    ("[controller]\nmu2 = 0.0\n", "controller.mu2", "(0.0, 1.0)"),
    ("[observer]\nT1 = 0.2\n", "observer.T1", "smaller than controller.T2"),
    ("[controller]\nk2 = -1.0\n", "controller.k2", "(0.0, +inf)"),
    ("[observer]\nl1 = 0\n", "observer.l1", "(0.0, +inf)"),
    ("[design]\nTs = 0.0\n", "design.Ts", "(0.0, 1.0)"),
    ("[controller]\nk9 = 1.0\n", "controller.k9", "allowed in [controller]"),
    ("[gains]\nk1 = 1.0\n", "[gains]", "unknown section"),
    ("[controller]\nk1 = \"fast\"\n", "controller.k1", "must be a finite number"),
    ("[controller]\nk1 = true\n", "controller.k1", "must be a finite number"),
    ("[design]\ndiscretization = \"bilinear\"\n", "design.discretization", "'euler', 'rk4', 'zoh'"),
    ("[design]\nname = \"1bad-name\"\n", "design.name", "not a C identifier"),
    ("[design]\nname = \"double\"\n", "design.name", "is a C keyword"),
    ("[design]\nname = \"x; system(\\\"rm -rf /\\\")\"\n", "design.name", "not a C identifier"),
    ("[limits]\nu_min = 1.0\n", "limits.u_min", "together"),
    ("[limits]\nu_min = 5.0\nu_max = 1.0\n", "limits.u_min", "below"),
    ("[observer]\nrho0 = nan\n", "observer.rho0", "allowed range"),
    ("[observer\n", "", "not valid TOML"),
])
def test_bad_input_is_refused_with_file_key_and_range(tmp_path, text, key, fragment):
    f = write(tmp_path, text)
    with pytest.raises(DesignError) as info:
        load_design("pteso_ptsmc", "sim-a", f)
    msg = str(info.value)
    assert str(f) in msg and key in msg and fragment in msg, msg


def test_unknown_design_and_preset_and_missing_file(tmp_path):
    with pytest.raises(DesignError, match="unknown design"):
        load_design("pid", "sim-a")
    with pytest.raises(DesignError, match="unknown preset 'sim-z'.*exp, sim-a, sim-b"):
        load_design("pteso_ptsmc", "sim-z")
    with pytest.raises(DesignError, match="cannot be read"):
        load_design("pteso_ptsmc", "sim-a", tmp_path / "absent.toml")
