"""Metrics on signals with closed-form values, the experiment signals, the claim rules, and
the reproduction itself (reduced in the default suite, full under the slow marker)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import sympy as sp

from pt_codegen.sim import metrics
from pt_codegen.cli import main
from pt_codegen.reports.reproduce import Config, quick_config, reproduce
from pt_codegen.reports.reproduce import steps
from pt_codegen.reports.reproduce.claims import (FAILS, HOLDS, NOT_EVALUATED, observer_claim, ordering_claims,
                                         smoothness_claims, tracking_sim_claim)
from pt_codegen.reports.reproduce.paper import FTESO, OURS, SPTESO
from pt_codegen.reports.reproduce.claims import FLAG_MARK, all_verdicts
from pt_codegen.sim.rules import DIVERGED_DTILDE, DIVERGED_E1, diverged
from pt_codegen.reports.reproduce.run import ExpResult, Results, SimResult, StepResult
from pt_codegen.model.signals import SIGNALS

# --- metrics, against closed forms ------------------------------------------------------------


def test_iae_of_abs_sine_over_a_period():
    """int_0^T |sin(2 pi t/T)| dt = 2T/pi.  Trapezoid with 10^4 intervals: error ~ (pi/N)^2/6
    relative at the kinks of |sin| -> below 1e-6 relative."""
    T = 0.2
    t = np.linspace(0.0, T, 10001)
    assert metrics.iae(t, np.sin(2 * np.pi * t / T)) == pytest.approx(2 * T / np.pi, rel=1e-6)


def test_itae_of_a_ramp():
    """e = t on [0, 2]: int t*|t| dt = 8/3.  Trapezoid error for t^2 is h^2*(b-a)/6 = 1.3e-6
    at h = 2e-3; tolerance 2e-6."""
    t = np.linspace(0.0, 2.0, 1001)
    assert metrics.itae(t, t) == pytest.approx(8 / 3, abs=2e-6)


def test_windowed_iae_and_itae():
    """e = 1 on [0, 1]: IAE over [0.25, 0.75] is 0.5 and ITAE there is (0.75^2 - 0.25^2)/2 =
    0.25, exactly (the window ends fall on grid points; trapezoid is exact for degree 1)."""
    t = np.linspace(0.0, 1.0, 401)
    e = np.ones_like(t)
    assert metrics.iae(t, e, 0.25, 0.75) == pytest.approx(0.5, abs=1e-12)
    assert metrics.itae(t, e, 0.25, 0.75) == pytest.approx(0.25, abs=1e-12)


def test_total_variation_of_a_known_sequence():
    """TV of [0, 1, -1, 2, 2] = 1 + 2 + 3 + 0 = 6 exactly; windowed to t in [1, 3]: |-1-1| +
    |2+1| = 5."""
    u = np.array([0.0, 1.0, -1.0, 2.0, 2.0])
    assert metrics.total_variation(u) == 6.0
    assert metrics.total_variation_in(np.arange(5.0), u, 1.0, 3.0) == 5.0


def test_rms_of_a_sine_over_whole_periods():
    """RMS of A sin over whole periods sampled uniformly (endpoint excluded) is A/sqrt(2)
    exactly (the sum of sin^2 over a full uniform grid is N/2), to rounding: 1e-12."""
    t = np.arange(4000) * 1e-4  # 2 periods of 5 Hz
    assert metrics.rms(3.0 * np.sin(2 * np.pi * 5 * t)) == pytest.approx(3.0 / math.sqrt(2), rel=1e-12)
    assert metrics.peak(-4.0 * np.ones(3)) == 4.0


def test_mpte_window_and_last_exit():
    """MPTE takes the max over its window only; the settling time is the last sample above
    the band."""
    t = np.arange(10.0)
    e = np.array([5.0, -4.0, 3.0, 0.1, -0.2, 0.1, 0.3, 0.1, 0.05, 0.1])
    assert metrics.mpte(t, e, 3.0, None) == 0.3
    assert metrics.mpte(t, e) == 5.0
    assert metrics.last_exit_time(t, e, 0.25) == 6.0
    assert metrics.last_exit_time(t, e, 10.0) == 0.0


def test_sign_flip_fraction():
    """Alternating increments give 1, monotone or single-turn sequences give 0 or 1/(n-2)."""
    assert metrics.sign_flip_fraction(np.array([0, 1, 0, 1, 0, 1.0])) == 1.0
    assert metrics.sign_flip_fraction(np.arange(10.0)) == 0.0
    assert metrics.sign_flip_fraction(np.array([0, 1, 2, 3, 2, 1.0])) == pytest.approx(1 / 4)


def test_divergence_rule():
    """Diverged: a non-finite series, |e1| above DIVERGED_E1, or |d - d_hat| after T1 above
    DIVERGED_DTILDE * max|d|; an estimation error that large only before T1 (the observer's
    start) is not divergence."""
    t = np.linspace(0.0, 1.0, 101)
    x = np.zeros_like(t)
    d = np.ones_like(t) * 1e5
    dhat = d.copy()
    assert not diverged(t, x, x, x, d, dhat, 0.1)
    assert diverged(t, np.where(t > 0.5, np.nan, 0.0), x, x, d, dhat, 0.1)
    assert diverged(t, x + 1.01 * DIVERGED_E1 * (t > 0.5), x, x, d, dhat, 0.1)
    early = dhat + 2 * DIVERGED_DTILDE * 1e5 * (t < 0.05)
    assert not diverged(t, x, x, x, d, early, 0.1)
    late = dhat + 2 * DIVERGED_DTILDE * 1e5 * (t > 0.5)
    assert diverged(t, x, x, x, d, late, 0.1)


# --- signals ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(SIGNALS))
def test_signals_start_at_rest_and_stay_in_range(name):
    """Every experiment signal starts at x_d(0) = 0 with x_d'(0) = 0 and stays in 0..20 um;
    its derivatives (by SymPy) match central differences (step 1e-6 s: error ~1e-12*x''' ~
    1e-5 relative for 20 Hz components)."""
    sig = SIGNALS[name]
    f = sig.numeric()
    xd0, v0, _ = f(0.0)
    assert abs(xd0) < 1e-12 and abs(v0) < 1e-9
    ts = np.linspace(0.0, 1.0, 2001)
    xs = np.array([f(t)[0] for t in ts])
    assert xs.min() > -1e-9 and xs.max() < 20.0 + 1e-9
    h = 1e-6
    for t in (0.013, 0.37, 0.81):
        x, v, a = f(t)
        assert v == pytest.approx((f(t + h)[0] - f(t - h)[0]) / (2 * h), rel=1e-5, abs=1e-6)
        assert a == pytest.approx((f(t + h)[1] - f(t - h)[1]) / (2 * h), rel=1e-5, abs=1e-3)


def test_signal_derivatives_are_symbolic():
    """x_d'' of the composite is -(2 pi f)^2 times each component, i.e. SymPy differentiated
    the expression (checked symbolically, not numerically)."""
    sig = SIGNALS["composite"]
    xd, _, xdd = sig.derivatives()
    expected = sum(-(2 * sp.pi * sp.Float(c.frequency)) ** 2 * sp.Float(c.amplitude)
                   * sp.sin(2 * sp.pi * sp.Float(c.frequency) * sp.Symbol("t", real=True) + c.phase) for c in sig.components)
    assert sp.simplify(xdd - expected) == 0


# --- claim rules on synthetic numbers ---------------------------------------------------------


def _fake(values: dict[str, dict[str, dict[str, float]]], cfg: Config) -> Results:
    res = Results(cfg)
    for sig, by_scheme in values.items():
        for scheme, m in by_scheme.items():
            res.exp.append(ExpResult(scheme, sig, metrics=m))
    return res


def test_ordering_rule_holds_fails_and_waits():
    """The Table 2 rule: all three present and ours lowest everywhere -> holds; ours beaten
    once -> does not hold; a scheme missing -> not evaluated."""
    cfg = Config(signals=("sine5",), variants=("fixed",))
    good = {OURS: {"mpte": 1, "iae": 1, "itae": 1}, FTESO: {"mpte": 2, "iae": 2, "itae": 2}, SPTESO: {"mpte": 3, "iae": 3, "itae": 3}}
    assert [v.status for v in ordering_claims(_fake({"sine5": good}, cfg))] == [HOLDS, HOLDS]
    bad = {k: dict(v) for k, v in good.items()}
    bad[OURS]["itae"] = 2.5
    bad[FTESO]["mpte"] = 4
    assert [v.status for v in ordering_claims(_fake({"sine5": bad}, cfg))] == [FAILS, FAILS]
    missing = {OURS: good[OURS], FTESO: good[FTESO]}
    assert [v.status for v in ordering_claims(_fake({"sine5": missing}, cfg))] == [NOT_EVALUATED, NOT_EVALUATED]


def test_smoothness_rule_needs_the_lowest_value():
    """Figure 9 rule: the proposed scheme must have the smallest peak, RMS and TV of u."""
    cfg = Config(signals=("sine5",), sim_presets=(), rates=(), variants=("fixed",))
    m = {OURS: {"u_peak": 1.0, "u_rms": 0.5, "u_total_variation": 30.0},
         FTESO: {"u_peak": 2.0, "u_rms": 0.4, "u_total_variation": 20.0},
         SPTESO: {"u_peak": 3.0, "u_rms": 0.6, "u_total_variation": 40.0}}
    status = {v.claim: v.status for v in smoothness_claims(_fake({"sine5": m}, cfg))}
    assert status["the proposed scheme gives the lowest peak |u|"] == HOLDS
    assert status["the proposed scheme gives the lowest RMS of u"] == FAILS
    assert status["the proposed scheme gives the smoothest u (lowest total variation)"] == FAILS


@pytest.mark.parametrize("flag", [{"diverged": "diverged"},
                                  {"limit": "u at a command limit 40 ms in total, 12 samples in the judged window"},
                                  {"band": "max abs(e1) from t = 0.04 s 106 um outside the band 0.5 um"},
                                  {"sliding": "abs(d - d_hat) >= k4 = 2e+06 on 65 % of the judged samples"}])
def test_no_verdict_rests_on_a_flagged_run(flag):
    """A planted flagged run (finite figures; diverged, at a command limit, outside the band, or
    breaking the sliding precondition) turns every verdict that needs it into "not evaluated"
    without flagged runs: the Table 2 ordering, Figure 9, and the section 4.1 comparisons with
    SPTESO-PTNSMC, sampled; its figures are marked with why.  With flagged runs, and with the
    flag removed, the same figures give holds / does not hold."""
    cfg = Config(signals=("sine5",), sim_presets=("sim-a",), x0s=((5.0, 0.0),), rates=("sampled",), variants=("fixed",))
    exp = {OURS: {"mpte": 1, "iae": 1, "itae": 1, "u_peak": 1.0, "u_rms": 0.5, "u_total_variation": 3.0},
           FTESO: {"mpte": 2, "iae": 2, "itae": 2, "u_peak": 2.0, "u_rms": 0.6, "u_total_variation": 4.0},
           SPTESO: {"mpte": 3, "iae": 3, "itae": 3, "u_peak": 3.0, "u_rms": 0.7, "u_total_variation": 5.0}}
    sim = {"max_abs_dtilde_after_T1": 1e4, "max_abs_e1_after_T2": 1e-3}
    healthy = {"diverged": False, "flags": {}}

    def results(planted: bool) -> Results:
        bad = dict(healthy, flags=flag) if planted else healthy
        res = _fake({"sine5": {k: dict(v, **healthy) for k, v in exp.items()}}, cfg)
        res.exp_run(SPTESO, "sine5").metrics.update(bad)
        res.sim.append(SimResult(OURS, "sim-a", (5.0, 0.0), "sampled", metrics=dict(sim, **healthy)))
        res.sim.append(SimResult(SPTESO, "sim-a", (5.0, 0.0), "sampled",
                                 metrics={"max_abs_dtilde_after_T1": 2e4, "max_abs_e1_after_T2": 2e-3, **bad}))
        return res

    claims = (ordering_claims, lambda r, s: smoothness_claims(r, s)[1:], observer_claim, tracking_sim_claim)
    for planted, strict, allowed in ((True, True, {NOT_EVALUATED}), (True, False, {HOLDS, FAILS}),
                                     (False, True, {HOLDS, FAILS})):
        res = results(planted)
        verdicts = [v for c in claims for v in c(res, strict)]
        assert {v.status for v in verdicts} == allowed, [(v.claim, v.status) for v in verdicts]
        if planted:
            assert all(FLAG_MARK in v.evidence or v.evidence == "see the line above" for v in verdicts)
    both = all_verdicts(results(True))
    assert any(v.status == NOT_EVALUATED and v.status_with_flagged in (HOLDS, FAILS) for v in both)
    assert all(FLAG_MARK in v.evidence for v in both if v.status == NOT_EVALUATED
               and v.evidence != "see the line above" and "SPTESO" in v.evidence + v.claim)


def test_a_real_pinned_run_is_flagged():
    """End to end through the experiment's own metrics: the proposed design with its command
    limit lowered below what the 5 Hz sine needs sits at the limit; one limited to -2..-1.5 V
    also holds the stage below 0, outside the band; exp_metrics flags both (and names why), a
    verdict resting on one is not evaluated, and the unchanged design is not flagged."""
    from pt_codegen.design.design import load_design
    from pt_codegen.sim.experiment import Windows, simulate_on_stage
    from pt_codegen.reports.reproduce.run import exp_metrics

    w = Windows(t_end=0.3, t_steady=0.1)
    good = load_design(OURS, "exp")
    pinned = good.with_values(limits__u_max=0.3, design__name="pinned")
    m_good = exp_metrics(simulate_on_stage(good, SIGNALS["sine5"], w), good, w)
    m_bad = exp_metrics(simulate_on_stage(pinned, SIGNALS["sine5"], w), pinned, w)
    assert m_good["flags"] == {} and not m_bad["diverged"]
    assert "limit" in m_bad["flags"] and "command limit" in m_bad["flagged"]
    away = good.with_values(limits__u_min=-2.0, limits__u_max=-1.5, design__name="away")
    m_away = exp_metrics(simulate_on_stage(away, SIGNALS["sine5"], w), away, w)
    assert {"limit", "band"} <= set(m_away["flags"]) and "outside the band" in m_away["flagged"]
    cfg = Config(signals=("sine5",), sim_presets=(), rates=(), variants=("fixed",))
    others = {FTESO: {"mpte": 2, "iae": 2, "itae": 2}, SPTESO: {"mpte": 3, "iae": 3, "itae": 3}}
    res = _fake({"sine5": {OURS: m_bad, **others}}, cfg)
    assert {v.status for v in ordering_claims(res)} == {NOT_EVALUATED}
    assert {v.status for v in ordering_claims(res, strict=False)} == {HOLDS, FAILS}


def test_step_crossing_and_dependence():
    """The h where SPTESO's figure meets the proposed scheme's: log-log interpolation between the
    bracketing steps (ratio 2 at 1e-6 and 1/2 at 1e-7 cross at sqrt(1e-13)); no change in the
    order gives None and says so; a verdict that changes with h says DEPENDS ON h."""
    pts = [(1e-5, 1.0, 10.0), (1e-6, 1.0, 2.0), (1e-7, 1.0, 0.5)]
    assert steps.crossing(pts) == pytest.approx(math.sqrt(1e-13), rel=1e-12)
    assert steps.crossing(pts[:2]) is None
    # the gap closing without a crossing: the line through the last two (log ratios log 10, log 2)
    # reaches 0 at log h = log 1e-6 - log 2 * (log 1e-5 - log 1e-6) / (log 10 - log 2)
    want = math.exp(math.log(1e-6) - math.log(2) * math.log(10) / (math.log(10) - math.log(2)))
    assert steps.extrapolated_crossing(pts[:2]) == pytest.approx(want, rel=1e-12)
    assert steps.extrapolated_crossing(pts) is None  # there is a crossing inside the table
    cfg = Config(step_hs=(1e-5, 1e-6, 1e-7))
    res = Results(cfg)
    for h, a, b in pts:
        res.steps.append(StepResult(OURS, h, {"max_abs_dtilde_after_T1": a, "diverged": False}))
        res.steps.append(StepResult(SPTESO, h, {"max_abs_dtilde_after_T1": b, "diverged": False}))
    text = steps.dependence(res, "max_abs_dtilde_after_T1")
    assert text.startswith("DEPENDS ON h") and "3.16e-07" in text
    res.steps[-1].metrics["max_abs_dtilde_after_T1"] = 5.0
    assert steps.dependence(res, "max_abs_dtilde_after_T1").startswith("does not change with h")


# --- the reproduction -------------------------------------------------------------------------


@pytest.mark.long
def test_quick_reproduction_end_to_end(tmp_path):
    """The reduced reproduction through the CLI: exit 0, every file written, the JSON's
    figures are the in-memory ones, every verdict has one of the three statuses.  The
    continuous PTESO run lands at paper-notes sec. 5's independent figure 1.52e4 for max
    |d - d_hat| after T1 (10 %: a different integrator or horizon moves it by far less;
    a wrong observer by far more).  Running it again gives byte-identical report, JSON and
    PNGs (deterministic outputs)."""
    out1, out2 = tmp_path / "a", tmp_path / "b"
    assert main(["reproduce", "--quick", "--no-progress", "--out", str(out1)]) == 0
    names = sorted(p.name for p in out1.iterdir())
    for f in ("report.md", "metrics.json", "fig2_stage_hysteresis.png", "fig5_continuous_sim-a.png",
              "fig5_sampled_sim-a.png", "fig6_sine5.png", "fig9_u_peak_rms.png"):
        assert f in names
    data = json.loads((out1 / "metrics.json").read_text())
    cont = [r for r in data["section_4_1"] if r["scheme"] == OURS and r["rate"] == "continuous"][0]
    assert cont["error"] is None
    assert cont["metrics"]["max_abs_dtilde_after_T1"] == pytest.approx(1.52e4, rel=0.10)
    statuses = {v["status"] for v in data["verdicts"]}
    assert statuses <= {HOLDS, FAILS, NOT_EVALUATED}
    report = (out1 / "report.md").read_text()
    for v in data["verdicts"]:
        assert v["claim"].replace("|", "\\|") in report
    _, paths = reproduce(out2, quick_config(), progress=False)
    for name in ("report.md", "metrics.json", "fig6_sine5.png", "fig5_sampled_sim-a.png"):
        assert (out1 / name).read_bytes() == (out2 / name).read_bytes(), name


@pytest.mark.long  # over ~3.5 s with empty caches: CI's test-ci-slow runs it
def test_quick_experiment_figures_match_the_series(tmp_path):
    """The experiment figures in the JSON are recomputed from the run's own series here
    (MPTE over the steady window, IAE over the run) and agree to rounding."""
    from dataclasses import replace

    from pt_codegen.reports.reproduce import run_all

    cfg = replace(quick_config(), sim_schemes=(), sim_presets=(), rates=(), step_hs=(), exp_schemes=(OURS,))
    res = run_all(cfg, progress=False)
    r = res.exp_run(OURS, "sine5")
    assert r.error is None
    w = res.config.windows
    m = r.run.t >= w.t_steady - 1e-12
    assert r.metrics["mpte"] == pytest.approx(np.max(np.abs(r.run.y - r.run.xd)[m]), rel=1e-12)
    assert r.metrics["iae"] == pytest.approx(np.trapezoid(np.abs(r.run.y - r.run.xd), r.run.t), rel=1e-12)
    assert r.run.t[-1] == pytest.approx(w.t_end)
    assert np.all(np.isfinite(r.run.u))


@pytest.mark.slow
def test_full_reproduction(tmp_path):
    """The full reproduction, as `pt-codegen reproduce --out DIR`: every file of the committed
    docs/reproduction is reproduced byte for byte (report, metrics, every PNG; regenerate with
    `make reproduce` after any change that moves a number), and no file is missing or extra.
    Every planned run ran; no run diverged (section 4.1, experiment, step table); no verdict
    without flagged runs reads holds / does not hold on a flagged run (rules.py), and every
    flagged run is named in the report; Table 2 and Figure 9 have finite figures for
    all three schemes; the report holds the step table and the h-dependence sentences."""
    from pathlib import Path

    assert main(["reproduce", "--no-progress", "--out", str(tmp_path)]) == 0
    committed = Path(__file__).resolve().parents[1] / "docs" / "reproduction"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in committed.iterdir())
    for f in committed.iterdir():
        assert (tmp_path / f.name).read_bytes() == f.read_bytes(), f"docs/reproduction/{f.name} is stale"
    data = json.loads((tmp_path / "metrics.json").read_text())
    runs = data["section_4_1"] + data["experiment"] + data["continuous_step_table"]
    assert all(r["error"] is None for r in runs)
    assert not [r for r in runs if r["metrics"]["diverged"]]
    for r in data["experiment"]:
        for key in ("mpte", "iae", "itae", "u_peak", "u_rms"):
            assert isinstance(r["metrics"][key], float) and math.isfinite(r["metrics"][key])
    assert {r["scheme"] for r in data["experiment"]} == {OURS, FTESO, SPTESO}
    for v in data["verdicts"]:
        assert v["status"] == NOT_EVALUATED or FLAG_MARK not in v["evidence"]
    flagged_runs = [r for r in runs if r["metrics"].get("flagged")]
    for r in flagged_runs:  # every flagged run is named in the report's tables
        assert r["metrics"]["flagged"] in (tmp_path / "report.md").read_text()
    report = (tmp_path / "report.md").read_text()
    assert "### Continuous time across the integration step h" in report
    assert len(data["verdicts"]) >= 10
