"""Back to back: the generated C against the generated Python reference (and CasADi)."""
from __future__ import annotations

import shutil

import pytest

from conftest import require_compiler
from pt_codegen.verify.backtoback import BITWISE, TOL_C, TOL_CASADI, TOL_SINGLE, verify


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_c_matches_python_reference(committed_dir, compiler):
    """10,000 steps (1 s at 10 kHz) in closed loop with the plant simulation and 10,000 random
    inputs: every output and state field of the C has the bit pattern of the Python reference's
    (both printed from one lowered op list, same libm), double and float32; CasADi within 1e-12
    (its own evaluation order, in double); status codes equal."""
    require_compiler(compiler)
    results = verify(committed_dir, steps=10_000, compiler=compiler, with_casadi=compiler == "gcc")
    for r in results:
        assert r.ok, r.table()
        if not hasattr(r, "tolerance"):  # the manifest check
            continue
        assert r.steps >= (10_000 if "rejection" not in r.label else 600) or "CasADi" in r.label
        assert r.steps > 0
        assert r.tolerance in (TOL_C, TOL_CASADI, TOL_SINGLE)
        if "CasADi" not in r.label:
            assert r.tolerance == BITWISE
    assert any("manifest" in r.label and r.ok for r in results)
    assert any("closed loop" in r.label for r in results) and any("random" in r.label for r in results)


def test_verification_detects_a_wrong_constant(tmp_path):
    """The check can fail: a C file with one constant changed by 1e-9 (relative) is caught (the
    bits of xh2 differ)."""
    require_compiler("gcc")
    src = __import__("conftest").GENERATED / "pteso_ptsmc_sim_a"
    dst = tmp_path / "pteso_ptsmc_sim_a"
    shutil.copytree(src, dst)
    c = dst / "pteso_ptsmc_sim_a.c"
    text = c.read_text()
    assert "static const double Bd[3] = {0.24251237243484935, 4653.307213912498, 0.0};" in text
    c.write_text(text.replace("4653.307213912498, 0.0};", "4653.307218912498, 0.0};"))
    results = verify(dst, steps=2000, with_casadi=False)
    assert not all(r.ok for r in results)


#: Schemes whose variants start from another preset than the rule's, and why (none: pteso_ptsmc's
#: exp, excluded until CasADi's s_pred was judged against its rounding bound, verifies).
PRESET_EXCEPTIONS: dict[str, str] = {}


def _variant_preset(name: str) -> str:
    """The preset a scheme's variants start from: its ``exp`` (the experiment: estimated
    velocity, command limits) where it has one, else its first by name, unless
    :data:`PRESET_EXCEPTIONS` says otherwise.  Every scheme has a preset (the registry checks a
    user's PRESETS), so no scheme is left out.  (Not the last by name: spteso_ptnsmc's sim-b
    diverges under rk4 at 10 kHz before T1, docs/design.md "The baselines at 10 kHz".)"""
    from pt_codegen.design.design import preset_names

    names = preset_names(name)
    return PRESET_EXCEPTIONS.get(name, "exp" if "exp" in names else names[0])


def _variants():
    """Every scheme x discretization x controller x delay x precision the registered schemes declare."""
    from pt_codegen.model.schemes import SCHEMES
    from pt_codegen.model.schemes.protocol import option

    out = []
    for name, sch in sorted(SCHEMES.items()):
        for method in sch.DISCRETIZATIONS:
            for ctl in sch.CONTROLLERS:
                for delay in sch.DELAYS:
                    for precision in option(sch, "PRECISIONS"):
                        out.append((name, _variant_preset(name), method, ctl, delay, precision))
    return out


def test_variants_cover_every_registered_scheme():
    """No scheme is silently left out of test_every_variant_verifies."""
    from pt_codegen.model.schemes import SCHEMES

    assert {v[0] for v in _variants()} == set(SCHEMES)


@pytest.mark.parametrize("variant", _variants(), ids=lambda v: "-".join(v))
def test_every_variant_verifies(variant):
    """Every discretization, controller and precision of every registered scheme (not only the
    committed designs): C and Python bit for bit, and CasADi's account of the whole step
    (statuses and rejected samples included) on 300 closed-loop and 300 random samples plus the
    rejection paths, and the manifest against the design.  Every variant a scheme declares must
    load: a refusal fails the test (no skip); the baselines' float32 is not a variant (their
    PRECISIONS is double only)."""
    from pt_codegen.design.design import load_design
    from pt_codegen.toolchain.steppers import generated_dir_for

    require_compiler("gcc")
    name, preset, method, ctl, delay, precision = variant
    d = load_design(name, preset).with_values(design__discretization=method, design__controller=ctl,
                                              design__delay=delay, design__precision=precision)
    gen = generated_dir_for(d)
    results = verify(gen, steps=300)
    assert all(r.ok for r in results), "\n".join(r.table() for r in results)
    assert any("rejection" in getattr(r, "label", "") for r in results)


#: The implicit law's options (issue 18): d~ emulated or cancelled, a share of the miss cancelled.
LAW_OPTIONS = [{"design__dtilde": "emulate"}, {"design__dtilde": "cancel"}, {"design__miss_gain": 0.5},
               {"design__dtilde": "cancel", "design__miss_gain": 0.25},
               {"design__estimate": "prior"},
               # the unfiltered ramp estimate: one rejection-path sample at the edge of overflow (below)
               pytest.param({"design__ramp_gain": 1}, marks=pytest.mark.long)]


def _option_id(o) -> str:
    return "-".join(f"{k[8:]}={v}" for k, v in o.items())


@pytest.mark.parametrize("options", LAW_OPTIONS, ids=_option_id)
@pytest.mark.parametrize("delay", ["0", "1"])
def test_every_law_option_verifies(options, delay):
    """Each option of the implicit law (design.dtilde, design.miss_gain) on sim-a: C and Python
    bit for bit, CasADi's account of the whole step, the manifest (as the variants above)."""
    from pt_codegen.toolchain.steppers import generated_dir_for
    from pt_codegen.design.design import load_design

    require_compiler("gcc")
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__delay=delay, **options)
    results = verify(generated_dir_for(d), steps=300)
    assert all(r.ok for r in results), "\n".join(r.table() for r in results)


def test_law_options_change_the_generated_step():
    """The options are derived into the statements (not ignored): each gives a different step,
    and 'cancel' with a miss share of 1 is the default step (delay 0) exactly."""
    from pt_codegen.codegen.emit import render
    from pt_codegen.design.design import load_design
    from pt_codegen.lowering.discretize import build_step

    def render_files(d):
        return render(build_step(d), d)

    base = load_design("pteso_ptsmc", "sim-a")
    texts = {}
    for i, o in enumerate(o if isinstance(o, dict) else o.values[0] for o in LAW_OPTIONS):
        files = render_files(base.with_values(**o))
        texts[i] = next(t for n, t in files.items() if n.endswith(".c"))
    default = next(t for n, t in render_files(base).items() if n.endswith(".c"))
    assert texts[1] == default
    assert len(set(texts.values())) == len(LAW_OPTIONS)


def test_overflow_edge_is_only_the_edge():
    """A status difference is set apart (not failed) only where the accepting side's values are
    finite and one is within 2**-40 of the largest double: a non-finite accepted value (a
    dropped result check) or moderate values (a wrong status rule) still fail."""
    import math
    import sys

    from pt_codegen.verify.comparison import EDGE_EXP, overflow_edge

    top = sys.float_info.max
    assert overflow_edge([1.0, top * 2.0**EDGE_EXP * 2])
    assert not overflow_edge([1.0, top * 2.0**EDGE_EXP / 2])
    assert not overflow_edge([math.inf, top])
    assert not overflow_edge([math.nan, top])
    assert not overflow_edge([])
