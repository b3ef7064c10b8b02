"""The verdict rules fixed in advance (rules.py), the laws fixed before the runs (laws.py) and
the tuned comparison's design files (tuned.py): each rule on planted runs that break it, and the
same run passing once the defect is removed."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pt_codegen.cli import main
from pt_codegen.core.spec import DesignError
from pt_codegen.design.design import load_design
from pt_codegen.reports.reproduce import laws, tuned
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.paper import FTESO, OURS, SPTESO

TS = 1e-4
T2 = 0.04


class _Design:
    """What judge reads of a design: its switching gain and command limits."""

    def __init__(self, k2: float = 1e6, limits=(-2.0, 12.0)) -> None:
        self.k2, self.limits = k2, limits

    def param(self, key: str) -> float:
        return {"k2": self.k2}[key]


def _run(t_end: float = 0.4):
    """A healthy run on the 5 Hz sine of the experiment (10 um amplitude: band 0.5 um): a small
    steady error, u inside the limits, d_hat within k2 / 2 of d."""
    t = np.arange(int(round(t_end / TS)) + 1) * TS
    xd = 10.0 - 10.0 * np.cos(2 * np.pi * 5 * t)
    e1 = 0.1 * np.sin(2 * np.pi * 5 * t)
    u = 5.0 + 3.0 * np.sin(2 * np.pi * 5 * t)
    d = 5e5 * np.sin(2 * np.pi * 10 * t)
    dhat = d + 4e5 * np.cos(2 * np.pi * 7 * t)
    return {"t": t, "e1": e1, "xd": xd, "u": u, "d": d, "dhat": dhat}


def _judge(r, design=None) -> dict:
    return rules.judge(OURS, design or _Design(), r["t"], r["e1"], r["xd"], r["u"], r["d"], r["dhat"],
                       r["xd"] + r["e1"], 0.02, T2)


def test_a_healthy_run_is_not_flagged():
    m = _judge(_run())
    assert m["flags"] == {} and m["flagged"] == ""
    assert m["band"] == pytest.approx(0.05 * 10.0, rel=1e-6)
    assert m["sliding_violated_fraction"] == 0.0 and m["limit_time"] == 0.0


def test_pinned_at_the_limit_for_2_ms_is_flagged():
    """Planted: u at its upper limit for 2 ms (20 samples) before the judged window: over the
    1 ms the rule allows.  Removed (0.5 ms at the limit before T2): not flagged.  A single
    sample at the limit inside the judged window: flagged; a law with anti-windup: not."""
    r = _run()
    r["u"][:20] = 12.0
    m = _judge(r)
    assert "limit" in m["flags"] and m["limit_time"] == pytest.approx(2e-3) and m["limit_samples_judged"] == 0
    r = _run()
    r["u"][:5] = 12.0
    assert "limit" not in _judge(r)["flags"]
    r = _run()
    r["u"][int(0.3 / TS)] = -2.0
    m = _judge(r)
    assert "limit" in m["flags"] and m["limit_samples_judged"] == 1
    assert "limit" not in rules.flags(m, anti_windup=True)
    r["u"][int(0.3 / TS)] = np.nextafter(-2.0, 0.0)  # just inside: not at the limit
    assert "limit" not in _judge(r)["flags"]


def test_a_run_that_never_enters_the_band_is_flagged():
    """Planted: a steady 0.6 um error on a 10 um amplitude (band 0.5 um) from T2 on.  Removed
    (0.45 um): in the band.  An error that large only before T2 does not count."""
    r = _run()
    r["e1"] = 0.6 * np.sin(2 * np.pi * 5 * r["t"])
    m = _judge(r)
    assert "band" in m["flags"] and "outside the band 0.5 um" in m["flagged"]
    r["e1"] = 0.45 * np.sin(2 * np.pi * 5 * r["t"])
    assert _judge(r)["flags"] == {}
    r["e1"] = np.where(r["t"] < T2, 30.0, 0.1 * np.sin(2 * np.pi * 5 * r["t"]))
    assert _judge(r)["flags"] == {}
    r["e1"][-1] = np.nan  # a NaN never passes
    assert "band" in _judge(r)["flags"]


def test_a_run_still_settling_is_not_stationary():
    """Planted: inside the band but decaying, 0.4 um in the first half of the judged window and
    0.1 um in the second: not stationary.  Removed (halves 0.4 and 0.35 um: within 20 %): passes.
    Both halves below 1 % of the band: not checked."""
    r = _run()
    t = r["t"]
    mid = 0.5 * (T2 + t[-1])
    env = np.where(t < mid, 0.4, 0.1)
    r["e1"] = env * np.sin(2 * np.pi * 5 * t)
    m = _judge(r)
    assert set(m["flags"]) == {"stationary"}
    r["e1"] = np.where(t < mid, 0.4, 0.35) * np.sin(2 * np.pi * 5 * t)
    assert _judge(r)["flags"] == {}
    r["e1"] = env * 1e-2 * np.sin(2 * np.pi * 5 * t)  # 4e-3 then 1e-3 um, band/100 = 5e-3 um
    assert _judge(r)["flags"] == {}


def test_a_run_violating_the_sliding_precondition_is_flagged():
    """Planted: |d - d_hat| >= k2 on 10 % of the judged samples.  Removed (4 %): passes.  Before
    T2 it does not count."""
    r = _run()
    t = r["t"]
    r["d"] = np.zeros_like(t)
    judged = np.flatnonzero(t >= T2)
    for share, flagged in ((0.10, True), (0.04, False)):
        dhat = r["d"].copy()
        dhat[judged[: int(share * judged.size)]] = -1e6  # exactly k2: the precondition is strict
        m = _judge(dict(r, dhat=dhat))
        assert ("sliding" in m["flags"]) is flagged
        assert m["sliding_violated_fraction"] == pytest.approx(int(share * judged.size) / judged.size)
    r = _run()
    dhat = r["d"] + np.where(t < T2, 5e6, 0.0)
    assert _judge(dict(r, dhat=dhat))["flags"] == {}


def test_reason_sets_kinds_aside():
    m = {"flags": {"band": "b", "sliding": "s"}}
    assert rules.reason(m) == "b; s" and rules.reason(m, ("band",)) == "s" and rules.reason({}) == ""


def test_every_scheme_names_a_switching_gain_it_has():
    from pt_codegen.design.design import specs_for

    for scheme, key in rules.SWITCHING_GAIN.items():
        assert f"controller.{key}" in specs_for(scheme)
    assert set(rules.SWITCHING_GAIN) == {OURS, SPTESO, FTESO}


# --- laws fixed before the runs ---------------------------------------------------------------


def test_the_law_is_the_admissible_one_with_the_smallest_error(monkeypatch):
    """The choice rule on planted scores: the admissible candidate with the smallest objective
    wins even when a non-admissible one is smaller; a tie keeps the preset's law (listed first);
    nothing admissible keeps the preset's law (chosen None)."""
    scores = {}

    def fake(design):
        figs, ok = scores[(design.controller, design.values.get("design.dtilde"))]
        return {"objective": figs, "nominal_e1": figs, "nominal_flip": 0.0, "noise_e1": figs, "why": ""}, ok, ""

    monkeypatch.setattr(laws, "score", fake)
    names = [c.name for c in laws.candidates(OURS, "exp")]
    assert names[0] == "implicit, dtilde = cancel" and set(names) == {"implicit, dtilde = cancel",
                                                                       "implicit, dtilde = emulate", "explicit"}
    scores.update({("implicit", "cancel"): (2.0, True), ("implicit", "emulate"): (1.0, True), ("explicit", None): (0.1, False)})
    assert laws.choose(OURS, "exp").chosen.name == "implicit, dtilde = emulate"
    scores[("implicit", "emulate")] = (2.0, True)
    assert laws.choose(OURS, "exp").chosen.name == "implicit, dtilde = cancel"
    scores.update({("implicit", "cancel"): (2.0, False), ("implicit", "emulate"): (2.0, False)})
    lc = laws.choose(OURS, "exp")
    assert lc.chosen is None and lc.overrides == {} and "no candidate" in lc.why


@pytest.mark.long
def test_an_alternating_law_is_not_admissible():
    """On the real scoreboard runs: the paper's law as printed alternates on the nominal model at
    10 kHz with Table 1 gains (Ts*Gamma2max*(k1 + k2/k0) > 2), so it is not admissible; the implicit
    laws are, and the one chosen is among them."""
    lc = laws.choose(OURS, "exp")
    by = {c.name: c for c in lc.candidates}
    assert not by["explicit"].admissible and by["explicit"].figures["nominal_flip"] > 0.5
    assert by["implicit, dtilde = cancel"].admissible and lc.chosen.name.startswith("implicit")
    assert math.isfinite(lc.chosen.figures["objective"])


# --- tuned design files -----------------------------------------------------------------------


def _tuned_dir(tmp_path):
    d = tmp_path / "tuned"
    d.mkdir()
    (d / f"{OURS}_exp.toml").write_text("[controller]\nk1 = 22.0\n")
    (d / f"{SPTESO}_exp.toml").write_text("[observer]\nzeta3 = 3.2e9\n")
    (d / f"{FTESO}_exp.toml").write_text("[design]\ncontroller = \"explicit\"\n[controller]\nk5 = 110.0\n")
    return d


def test_tuned_files_set_the_gains_and_keep_the_fixed_law(tmp_path):
    d = _tuned_dir(tmp_path)
    law = {"design__controller": "implicit"}
    ours = tuned.load_tuned(d, OURS, "exp", {"design__controller": "implicit", "design__dtilde": "emulate"})
    assert ours.param("k1") == 22.0 and ours.values["design.dtilde"] == "emulate" and ours.name.endswith("_tuned")
    assert tuned.load_tuned(d, SPTESO, "exp", law).param("zeta3") == 3.2e9
    assert tuned.load_tuned(d, FTESO, "exp", law).controller == "explicit"  # the file names its own law
    assert load_design(OURS, "exp").param("k1") == 20.0
    tuned.check(d, (OURS, SPTESO, FTESO), "exp")


@pytest.mark.parametrize("case", ["no folder", "a file missing", "a bad key"])
def test_a_bad_tuned_folder_is_one_line_before_any_run(tmp_path, capsys, monkeypatch, case):
    import pt_codegen.reports.reproduce as rep

    d = _tuned_dir(tmp_path)
    if case == "no folder":
        d = tmp_path / "nothing"
    elif case == "a file missing":
        (d / f"{FTESO}_exp.toml").unlink()
    else:
        (d / f"{SPTESO}_exp.toml").write_text("[observer]\nzeta3 = -1.0\n")
    with pytest.raises(DesignError):
        tuned.check(d, (OURS, SPTESO, FTESO), "exp")
    monkeypatch.setattr(rep, "run_all", lambda *a, **k: pytest.fail("ran"))
    out = tmp_path / "r"
    assert main(["reproduce", "--quick", "--no-progress", "--tuned", str(d), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ("--tuned" in err[0] or "zeta3" in err[0]), err
    assert not out.exists()


@pytest.mark.long
def test_the_tuned_table_end_to_end(tmp_path):
    """A reduced reproduction with hand-written tuned files (the paper's gains slightly changed):
    the report has both Table 2 analogues, the tuned one with the changed keys, ours beside the
    paper's numbers with ratios; the tuned SPTESO-PTNSMC run (zeta3 x5) differs from the Table 1 one.
    Without --tuned the report says the tuned table was not run."""
    from pt_codegen.reports.reproduce import Config, reproduce
    from pt_codegen.sim.experiment import Windows

    cfg = Config(sim_presets=(), rates=(), signals=("sine5",), windows=Windows(t_end=0.3, t_steady=0.1), step_hs=(),
                 tuned_dir=str(_tuned_dir(tmp_path)))
    res, _ = reproduce(tmp_path / "with", cfg, progress=False)
    assert not res.failures
    text = (tmp_path / "with" / "report.md").read_text()
    assert "Table 2, the fixed law with the gains of the tuned design files:" in text
    assert "Table 2, the law fixed before the runs by the robustness scoreboard" in text
    assert "| SPTESO-PTNSMC | observer.zeta3 = 3.2e+09 |" in text and "tuned table was not run" not in text
    assert "(0.412; x" in text  # SPTESO's 5 Hz MPTE beside the paper's, with the ratio
    fixed, tuned_run = res.exp_run(SPTESO, "sine5", "fixed"), res.exp_run(SPTESO, "sine5", "tuned")
    assert tuned_run.design.param("zeta3") == 3.2e9 and fixed.metrics["mpte"] != tuned_run.metrics["mpte"]
    assert res.exp_run(FTESO, "sine5", "tuned").design.controller == "explicit"
    res, _ = reproduce(tmp_path / "without", Config(sim_presets=(), rates=(), signals=("sine5",), step_hs=(),
                                                     windows=Windows(t_end=0.3, t_steady=0.1)), progress=False)
    text = (tmp_path / "without" / "report.md").read_text()
    assert "The tuned table was not run" in text and "tuned design files:" not in text


@pytest.mark.long
def test_the_20hz_study_finds_the_rate_bound():
    """The SPTESO-PTNSMC 20 Hz study on a short run and a two-point scan: with Table 1's zeta3 the
    stage's |d'| exceeds it on a large share of the samples and the sliding precondition fails
    (flagged); with zeta3 x10 (the defect removed) the precondition holds."""
    from pt_codegen.reports.reproduce import rate_study

    st = rate_study.study(load_design(SPTESO, "exp"), t_end=0.4, zeta3_factors=(1.0, 10.0), k4_factors=(1.0,))
    assert st.base["share_d_rate_above_zeta3"] > 0.3 and "sliding" in st.base["flags"]
    assert st.base["max_abs_dhat_rate_after_T1"] <= st.zeta3 * (1 + 1e-9)  # d_hat moves at most at zeta3 after T1
    by = {round(r["zeta3"] / st.zeta3): r for r in st.scan}
    assert "sliding" in by[1]["flags"] and "sliding" not in by[10]["flags"]
    assert by[10]["sliding_violated_fraction"] < rules.SLIDING_FRACTION < by[1]["sliding_violated_fraction"]
    sm = rate_study.summary(st)
    assert sm["first_sliding_paper_k4"]["zeta3"] == pytest.approx(10 * st.zeta3)


def test_violations_are_positive_exactly_on_the_flagged_kinds_and_graded():
    """tune's penalty reads :func:`rules.violations`, the report's flags read the same: on every
    planted run above (healthy, pinned 2 ms, outside the band, settling, sliding 10 %) the kinds
    with a positive violation are the flagged kinds; and each grows with how far the rule is
    broken (a planted defect the search could not move away from: a flat violation)."""
    r = _run()
    runs = {"healthy": r, "pinned": dict(r, u=np.where(r["t"] < 2e-3, 12.0, r["u"])),
            "band": dict(r, e1=0.6 * np.sin(2 * np.pi * 5 * r["t"])),
            "settling": dict(r, e1=np.where(r["t"] < 0.5 * (T2 + r["t"][-1]), 0.4, 0.1) * np.sin(2 * np.pi * 5 * r["t"]))}
    judged = np.flatnonzero(r["t"] >= T2)

    def sliding(share: float, over: float = 1.0) -> dict:
        dhat = r["d"].copy()
        dhat[judged[: int(share * judged.size)]] = r["d"][judged[: int(share * judged.size)]] - over * 1e6
        return dict(r, dhat=dhat)

    runs["sliding"] = sliding(0.10)
    for name, run in runs.items():
        m = _judge(run)
        v = rules.violations(m)
        assert {k for k, x in v.items() if x > 0} == set(m["flags"]), name
    v = {k: rules.violations(_judge(x)) for k, x in {
        "pinned2": runs["pinned"], "pinned4": dict(r, u=np.where(r["t"] < 4e-3, 12.0, r["u"])),
        "band0.6": runs["band"], "band0.9": dict(r, e1=0.9 * np.sin(2 * np.pi * 5 * r["t"])),
        "sl10": runs["sliding"], "sl20": sliding(0.20), "sl10x3": sliding(0.10, 3.0)}.items()}
    assert v["pinned4"]["limit"] > v["pinned2"]["limit"] > 0
    assert v["band0.9"]["band"] > v["band0.6"]["band"] > 0
    assert v["sl20"]["sliding"] > v["sl10"]["sliding"] > 0 and v["sl10x3"]["sliding"] > v["sl10"]["sliding"]
