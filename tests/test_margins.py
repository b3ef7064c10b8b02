"""Boundaries predicted from the generated step (issue 18, item 4): the linearised lowered step
closed with the exact ZOH of the true plant, against the loop the batch simulator runs; the rows
of `conditions` and `conditions --json`.  Each check is shown to fail on a planted defect."""
from __future__ import annotations

import json
import math

import pytest

from conftest import require_compiler
from pt_codegen.analysis.conditions import margins as mg
from pt_codegen.analysis.conditions.sampled import closed_loop_map
from pt_codegen.cli import main
from pt_codegen.design.design import load_design
from pt_codegen.lowering.discretize import build_step


@pytest.fixture(scope="module")
def sim_a():
    """sim-a with issue 18's law (d~ emulated, the whole miss cancelled), whose figures it quotes."""
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__dtilde="emulate", design__miss_gain=1.0)
    prog = build_step(d)
    return d, prog, mg.step_linearization(d, prog)


@pytest.mark.parametrize("delay", ["0", "1"])
def test_loop_at_the_planned_delay_is_the_closed_loop_row(delay):
    """At tau = design.delay and the model plant the loop's spectral radius is the one of
    `sampled.closed_loop.zoh.tanh1` (an independent assembly: u_prev as the applied command
    there, a FIFO here), to 1e-12."""
    d = load_design("pteso_ptsmc", "sim-a").with_values(design__delay=delay)
    prog = build_step(d)
    lin = mg.step_linearization(d, prog)
    assert mg.radius(lin) == pytest.approx(closed_loop_map(d, d.discretization, 1, prog).spectral_radius, abs=1e-12)


def test_predicted_b0_boundary_within_two_percent_of_the_observed(sim_a):
    """sim-a: rho reaches 1 at b0 x1.580; the batch simulator sees alternation start between
    x1.599 and x1.601 (scoreboard.scan_boundary): 1.2 % apart, the target is 2 %.  Planted
    defect: a ZOH that ignores the true b0 predicts no boundary at all."""
    require_compiler("gcc")
    from pt_codegen.sweep.scoreboard import scan_boundary

    d, prog, lin = sim_a
    good, bad = scan_boundary(d, "plant.b0", "high")
    observed = math.sqrt(good * bad)
    f = lambda x: mg.radius(lin, b0_factor=x)  # noqa: E731
    predicted = mg._crossing(f, 1.0, mg.FACTOR_RANGE["b0"][1], 60, True)
    assert abs(predicted / observed - 1) <= 0.02
    real = mg.plant_zoh
    try:
        mg.plant_zoh = lambda design, b0f, a0f, phi: real(design, 1.0, a0f, phi)
        assert math.isinf(mg._crossing(f, 1.0, mg.FACTOR_RANGE["b0"][1], 60, True))
    finally:
        mg.plant_zoh = real


def test_delay_predictions_match_what_the_loop_does(sim_a):
    """Delay-0 code applied one sample late: rho > 1 (the simulator sees it chatter, flip 0.31);
    its late margin is below one sample.  Delay-1 code: stable as planned, rho > 1 applied at
    once or two late (it runs away).  A FIFO that did not delay (planted) keeps rho < 1 late."""
    d, prog, lin = sim_a
    assert mg.radius(lin, tau=0.0) < 1 < mg.radius(lin, tau=1.0)
    late = mg._crossing(lambda t: mg.radius(lin, tau=t), 0.0, 3.0, 61, False)
    assert 0.5 < late < 1.0
    d1 = d.with_values(design__delay="1")  # miss_gain 1 as in d (not delay 1's default)
    lin1 = mg.step_linearization(d1, build_step(d1))
    assert mg.radius(lin1, tau=1.0) < 1 and mg.radius(lin1, tau=0.0) > 1 and mg.radius(lin1, tau=2.0) > 1
    real = mg.loop_matrix

    def no_delay(lin_, b0_factor=1.0, a0_factor=1.0, tau=None):
        return real(lin_, b0_factor, a0_factor, 0.0)

    try:
        mg.loop_matrix = no_delay
        assert mg.radius(lin, tau=1.0) < 1
    finally:
        mg.loop_matrix = real


def test_conditions_json_rows_have_stable_unique_keys(tmp_path):
    """`conditions --json FILE`: every row once under its key, the new rows among them with
    their verdicts (sim-a, default law: the b0 interval x1.485 holds over the band, the
    one-sample delay fails)."""
    out = tmp_path / "c.json"
    assert main(["conditions", "pteso_ptsmc", "--preset", "sim-a", "--json", str(out)]) in (0, 1)
    doc = json.loads(out.read_text(encoding="utf-8"))
    keys = [r["key"] for r in doc["rows"]]
    assert len(keys) == len(set(keys))
    by = {r["key"]: r for r in doc["rows"]}
    assert by["sampled.generated.b0_interval"]["status"] == "holds"
    assert by["sampled.generated.b0_interval"]["values"]["rho reaches 1 above"] == "x1.485"
    assert by["sampled.generated.delay_margin"]["status"] == "fails"
    assert "NOT the law generated" in by["sampled.implicit.gain_ratio_monotone"]["title"]


def test_json_document_refuses_duplicate_keys():
    """The stable ids are the point of --json: a report with a key twice is a bug, not a file."""
    from dataclasses import replace

    from pt_codegen.analysis.conditions import check_design
    from pt_codegen.analysis.conditions.report import json_document

    rep = check_design(load_design("pteso_ptsmc", "sim-a"), full=False)
    dup = replace(rep, rows=rep.rows + rep.rows[:1])
    with pytest.raises(ValueError, match="not unique"):
        json_document(dup)
    assert json.loads(json_document(rep))["rows"]


def test_generate_summary_says_whether_a_delay_error_is_tolerated():
    """generate's line on the margins: the default delay-0 law does not tolerate the command one
    sample late (margin 0.54 sample), the offered law (miss_gain 1/4) does; the default delay-1
    law (miss_gain 2/5, the miss carried over the predicted sample) does not either way: the
    scoreboard sees it alternate, bounded (docs/robustness.md)."""
    from pt_codegen.commands.generate import margin_summary

    d = load_design("pteso_ptsmc", "sim-a")
    assert "NOT tolerated" in margin_summary(d) and "later than planned: 0.54" in margin_summary(d)
    assert margin_summary(d.with_values(design__miss_gain=0.25)).endswith(": tolerated")
    assert "NOT tolerated" in margin_summary(d.with_values(design__delay="1"))
    assert margin_summary(d.with_values(design__controller="explicit")) == ""


@pytest.mark.long
def test_ramp_estimate_on_exp_fails_where_predicted():
    """exp with its default ramp estimate (innovation low-passed, gain 1/10): the loop fails by
    alternating in the steady phase, where rho = 1 predicts it (x5.782 predicted, x5.773
    observed, target 2 %); with the prior estimate the loop is lost in the transient first (x5.1
    observed, x7.46 predicted: the scan names the mode).  Planted defect: the linearised step
    without the ramp correction (the prior estimate's step) predicts x7.46."""
    require_compiler("gcc")
    from pt_codegen.sweep.scoreboard import failure_mode, scan_boundary

    d = load_design("pteso_ptsmc", "exp")
    good, bad = scan_boundary(d, "plant.b0", "high")
    observed = math.sqrt(good * bad)
    assert failure_mode(d, "plant.b0", bad).startswith("alternates")

    def predicted(design):
        lin = mg.step_linearization(design, build_step(design))
        return mg._crossing(lambda x: mg.radius(lin, b0_factor=x), 1.0, mg.FACTOR_RANGE["b0"][1], 60, True)

    assert abs(predicted(d) / observed - 1) <= 0.02
    prior = d.with_values(design__estimate="prior")
    assert abs(predicted(prior) / observed - 1) > 0.02
    assert failure_mode(prior, "plant.b0", 5.2).startswith("lost")
