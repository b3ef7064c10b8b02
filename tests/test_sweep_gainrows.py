"""The gain-dependent condition rows per run in ``closed`` mode (pt_codegen/sweep/gainrows.py):
a run that violates one is marked, each row agrees with the conditions report of the run's own
design where the step is the same, a dropped row is caught, and too many designs are said."""
from __future__ import annotations

import pytest

from conftest import require_compiler
from pt_codegen.design.design import load_design
from pt_codegen.model.schemes import get_scheme, sampled_law
from pt_codegen.sweep import gainrows
from pt_codegen.sweep.engine import make_context
from pt_codegen.sweep.outcome import gating_rows
from pt_codegen.sweep.plan import Plan, key_kinds, parse_axis
from pt_codegen.sweep.worker import run_chunk

#: k2 = 1e3 is below the derived bound on |dtilde| (2.3e5 for sim-a); k2 = 1e8 needs 7 Newton
#: steps where sim-a's build has 4; b0 x1.6 is beyond the upper b0 boundary predicted from the
#: generated step (x1.48) for k2 = 1e6 and 1e8 (with k2 = 1e3 the predicted loop is stable there).
GRID = ("controller.k2=1e3,1e6,1e8", "plant.b0=5.25e7,8.4e7")
EXPECTED = {
    gainrows.K2: [False, False, True, True, True, True],
    gainrows.NEWTON: [True, True, True, True, False, False],
    gainrows.TRUE_PLANT: [True, True, True, False, True, False],
}


@pytest.fixture(scope="module")
def sim_a():
    return load_design("pteso_ptsmc", "sim-a")


def _context(base):
    kinds = key_kinds(base)
    return make_context(base, Plan(tuple(parse_axis(g, kinds) for g in GRID)), False, conditions="closed")


def _check_marked(cols: dict) -> None:
    """Each violating run is marked False in its row's column, the others True."""
    for key, want in EXPECTED.items():
        assert "holds:" + key in cols, key
        assert list(cols["holds:" + key]) == want, (key, cols["holds:" + key])


@pytest.mark.long
def test_violating_gain_runs_are_marked(sim_a):
    require_compiler("gcc")
    ctx = _context(sim_a)
    assert set(gainrows.applies(sim_a)) <= set(ctx.verdicts.keys) and not set(ctx.verdicts.left_out) & set(
        gainrows.applies(sim_a))
    _check_marked(run_chunk(ctx, 0, len(ctx.plan))["columns"])
    assert "evaluated per run as" in ctx.verdicts.left_out["sampled.generated.b0_interval"]
    assert "robustness" in ctx.verdicts.left_out["sampled.generated.delay_margin"]


@pytest.mark.long
def test_a_dropped_row_is_caught(sim_a, monkeypatch):
    """Planted: the k2 row left out of the per-run rows; the check above fails."""
    require_compiler("gcc")
    real = gainrows.applies
    monkeypatch.setattr(gainrows, "applies", lambda d: tuple(k for k in real(d) if k != gainrows.K2))
    ctx = _context(sim_a)
    with pytest.raises(AssertionError):
        _check_marked(run_chunk(ctx, 0, len(ctx.plan))["columns"])


@pytest.mark.long
def test_per_run_rows_equal_the_report_of_the_runs_design(sim_a):
    """Where the run's step is the one its own design generates (the same Newton count), every
    per-run row but the true-plant one equals that design's conditions report."""
    require_compiler("gcc")
    ctx = _context(sim_a)
    res = sampled_law.backward_euler_residual(get_scheme(sim_a.scheme))

    def count(d):
        return sampled_law.newton_iterations(res, gainrows._gains(d), gainrows._h_range(d))[0]

    compared = 0
    overrides = ({"controller__k2": 3e5}, {"controller__k1": 200.0}, {"controller__k1": 5.0})
    for over in overrides:
        d = sim_a.with_values(**over)
        assert count(d) == count(sim_a)
        got = ctx.verdicts(d, (), {})
        report = {r.key: r.status == "holds" for r in gating_rows(d)}
        for key in gainrows.applies(sim_a):
            if key != gainrows.TRUE_PLANT:
                assert got[key] == report[key], (over, key)
                compared += 1
    assert compared == len(overrides) * (len(gainrows.applies(sim_a)) - 1)


def test_too_many_designs_are_said_row_by_row(sim_a):
    """A Monte Carlo over a gain range (a design per run) past MAX_DESIGNS: the rows are left
    out and the summary's reason names the limit."""
    kinds = key_kinds(sim_a)
    plan = Plan((parse_axis("controller.k1=5:40", kinds, True),), gainrows.MAX_DESIGNS + 1, 0)
    ctx = make_context(sim_a, plan, False, conditions="auto")
    assert ctx.conditions == "closed" and ctx.verdicts.gain is None
    for key in gainrows.applies(sim_a):
        assert key not in ctx.verdicts.keys
        if key != gainrows.TRUE_PLANT:
            assert str(gainrows.MAX_DESIGNS) in ctx.verdicts.left_out[key]
    assert "evaluated per run" not in ctx.verdicts.left_out["sampled.generated.b0_interval"]


def test_deployed_plot_applies_to_a_listed_true_plant_and_a_gain(sim_a):
    """deployed_b0.png is drawn for a listed true b0 with a run-time gain of the implicit law,
    not without the true-plant key nor for the explicit law (no deployed-loop boundary row)."""
    from pt_codegen.sweep import plots_deployed

    kinds = key_kinds(sim_a)

    def ctx(base, *grid):
        plan = Plan(tuple(parse_axis(g, kinds) for g in grid))
        return make_context(base, plan, False, conditions="none")

    got = plots_deployed.applicable(ctx(sim_a, "controller.k0=300,3e3", "controller.k1=5,20", "plant.b0=5.25e7,8.4e7"))
    assert got is not None and (got[0].key, got[1].key, got[2]) == ("controller.k0", "controller.k1", "plant.b0")
    assert plots_deployed.applicable(ctx(sim_a, "controller.k0=300,3e3")) is None
    explicit = sim_a.with_values(design__controller="explicit")
    assert plots_deployed.applicable(ctx(explicit, "controller.k0=300,3e3", "plant.b0=5.25e7,8.4e7")) is None
