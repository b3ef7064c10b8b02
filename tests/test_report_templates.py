"""The Markdown pages rendered from ``templates/reports/``: every row the Python side computes
reaches the page, and a template that drops one is caught (planted in a copy of the templates).

The pages were checked byte for byte against the string-built code they replace (see the
commits); here the check is structural, so it holds for any data: each computed table row
appears as one line of the page, in order."""
from __future__ import annotations

import shutil

import pytest
import sympy as sp

from pt_codegen.analysis.conditions import report as conditions_report
from pt_codegen.analysis.conditions.model import AGREES, DIFFERS, Condition, Report
from pt_codegen.analysis.conditions.model import FAILS as C_FAILS
from pt_codegen.analysis.conditions.model import HOLDS as C_HOLDS
from pt_codegen.analysis.conditions.model import UNCHECKED
from pt_codegen.reports import results as results_page
from pt_codegen.reports import sampled_report
from pt_codegen.reports.reproduce import page, steps, summary
from pt_codegen.reports.reproduce.claims import FAILS, HOLDS, NOT_EVALUATED, Verdict
from pt_codegen.reports.reproduce.paper import OURS, SPTESO
from pt_codegen.reports.reproduce.run import Config, ExpResult, Results, SimResult, StepResult, Windows

_SIM = {"max_abs_dtilde_after_T1": 1.5e4, "max_abs_e1_after_T2": 2e-3, "band": 0.5, "max_abs_e1_first_half": 2e-3,
        "max_abs_e1_second_half": 1.9e-3, "sliding_violated_fraction": 0.0, "T2": 0.1,
        "peak_abs_dtilde_before_T1": 1e6, "u_peak": 9.5, "u_rms": 3.25, "u_total_variation_after_T2": 40.0,
        "u_sign_flip_fraction_after_T2": 0.5}
_EXP = {"mpte": 0.12, "iae": 0.03, "itae": 0.004, "u_peak": 9.0, "u_rms": 3.0, "u_total_variation": 10.0,
        "u_total_variation_steady": 5.0, "u_sign_flip_fraction_steady": 0.1, "volts_saturated_fraction": 0.0,
        "limit_time": 0.0, "sliding_violated_fraction": 0.0, "max_abs_y_minus_xhat1": 1e-3, "max_abs_dtilde_steady": 2e3}


def _results() -> Results:
    """Synthetic runs (no simulation): two presets, a failed run, a flagged one, two signals,
    three integration steps."""
    cfg = Config(sim_presets=("sim-a", "sim-b"), x0s=((5.0, 0.0),), rates=("continuous",), signals=("sine5", "sine20"),
                 windows=Windows(t_end=0.3, t_steady=0.1), step_hs=(1e-5, 1e-6, 1e-7), variants=("fixed",))
    sim = [SimResult(s, p, (5.0, 0.0), "continuous", metrics=dict(_SIM, u_peak=1.0 + i))
           for i, (s, p) in enumerate((s, p) for s in cfg.sim_schemes for p in cfg.sim_presets)]
    sim[1].error, sim[2].metrics["flags"] = "it failed", {"band": "outside the band"}
    exp = [ExpResult(s, sig, metrics=dict(_EXP, mpte=0.1 * (1 + i))) for i, (s, sig) in
           enumerate((s, sig) for s in cfg.exp_schemes for sig in cfg.signals)]
    exp[0].error = "no stage"
    hs = [StepResult(s, h, metrics={"max_abs_dtilde_after_T1": 1e4 * (2 if s == SPTESO else 1) * h / 1e-5,
                                    "max_abs_e1_after_T2": 1e-3}) for s in (OURS, SPTESO) for h in cfg.step_hs]
    return Results(cfg, sim=sim, exp=exp, steps=hs, skipped=["a scheme | without a preset"])


def _verdicts() -> list[Verdict]:
    return [Verdict(f"claim {i} | piped", "section 4.1", f"rule {i % 2}", st, f"evidence {i}", "paper", "ours",
                    "DEPENDS ON h: here" if i == 1 else "")
            for i, st in enumerate((HOLDS, FAILS, NOT_EVALUATED))]


def _line(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _expected_rows(res: Results, verdicts: list[Verdict]) -> list[list[str]]:
    """Every table row the Python side computes for the reproduction report, in page order."""
    exp = page.experiment(res)
    rows = summary.summary(verdicts)["rows"] + page.evidence(verdicts)["rows"]
    rows += [r["cells"] for r in page.simulation(res)["rows"] if r["error"] is None]
    rows += steps.table(res)["rows"]
    rows += [r for _, t in exp["table2"] + exp["fig9"] for r in t] + exp["observers"]
    return rows


def _missing(text: str, rows: list[list[str]]) -> list[str]:
    """The rows not found as lines of ``text`` in the given order (each after the previous)."""
    lines, at, missing = text.splitlines(), 0, []
    for row in rows:
        want = _line(row)
        if want in lines[at:]:
            at += lines[at:].index(want) + 1
        else:
            missing.append(want)
    return missing


def test_every_reproduction_row_reaches_the_page():
    res, verdicts = _results(), _verdicts()
    text = page.markdown(res, verdicts)
    rows = _expected_rows(res, verdicts)
    assert len(rows) > 30 and not _missing(text, rows)
    assert "failed: it failed |" + " |" * 10 in text and "**outside the band**" in text
    assert "- a scheme | without a preset" in text and "- *claim 1 \\| piped*" not in text
    assert "- *claim 1 | piped*: DEPENDS ON h: here." in text


@pytest.mark.parametrize("template, old, new", [
    ("macros.md.j2", "{%- for row in rows %}", "{%- for row in rows[:-1] %}"),
    ("simulation.md.j2", "{% for r in sim.rows %}", "{% for r in sim.rows[1:] %}"),
])
def test_a_template_dropping_a_row_is_caught(tmp_path, monkeypatch, template, old, new):
    """Planted defect: a copy of the templates whose table loop skips one row."""
    root = tmp_path / "reports"
    shutil.copytree(page.templates_dir("reports"), root)
    path = root / "reproduce" / template
    src = path.read_text()
    assert old in src
    path.write_text(src.replace(old, new))
    monkeypatch.setattr(page, "templates_dir", lambda target: root)
    res, verdicts = _results(), _verdicts()
    assert _missing(page.markdown(res, verdicts), _expected_rows(res, verdicts))


def _conditions_report() -> Report:
    """A conditions report with every status, an info row, two groups and a simulation."""
    k, T = sp.symbols("k T")
    specs = [("a", "condition", C_HOLDS, True), ("a", "condition", C_FAILS, True), ("a", "bound", UNCHECKED, False),
             ("b", "derivation", AGREES, True), ("b", "derivation", DIFFERS, True), ("b", "condition", C_FAILS, False)]
    rows = tuple(Condition(f"{g}.{i}", f"group {g}", f"row {i} | *x*", f"eq. ({i})", kind, sp.Abs(k) > i * T,
                           (("k", f"{i}_0"), ("T", "0.1")), status, note=f"note {i}", gating=gating)
                 for i, (g, kind, status, gating) in enumerate(specs))
    return Report("demo", "pteso_ptsmc", "sim-a", ("preset sim-a", "file_b.toml"),
                  (("Ts", "0.0001 s"), ("limits", "[-1, 1] V")), rows, ("sampled | ok",))


def _conditions_expected(rep: Report) -> list[list[str]]:
    ctx = conditions_report.markdown_context(rep)
    return ([list(kv) for kv in ctx["settings"]] + [["source", ctx["sources"]]]
            + [["simulation", o] for o in ctx["observations"]] + [r for _, rows in ctx["groups"] for r in rows])


def test_every_conditions_row_reaches_the_page():
    rep = _conditions_report()
    text = conditions_report.markdown(rep)
    rows = _conditions_expected(rep)
    assert len(rows) == 2 + 1 + 1 + 6 and not _missing(text, rows)
    assert "| **FAILS** | row 1 \\| \\*x\\* (eq. (1)) |" in text and "| **DIFFERS** |" in text
    assert "| **FAILS (info)** |" in text and "\\vert" in text and text.endswith(" |\n")
    assert "**Result: FAILS: 1 checkable condition(s) fail: a.1.**" in text


def test_a_conditions_template_dropping_a_row_is_caught(tmp_path, monkeypatch):
    """Planted defect: a copy of conditions.md.j2 whose row loop skips a group's last row."""
    root = tmp_path / "reports"
    shutil.copytree(conditions_report.templates_dir("reports"), root)
    path = root / "conditions.md.j2"
    old = "{% for row in rows %}"
    assert old in path.read_text()
    path.write_text(path.read_text().replace(old, "{% for row in rows[:-1] %}"))
    monkeypatch.setattr(conditions_report, "templates_dir", lambda target: root)
    rep = _conditions_report()
    assert _missing(conditions_report.markdown(rep), _conditions_expected(rep))


def _results_table() -> list:
    met = {c: 1.5 * (i + 1) for i, c in enumerate(results_page.COLUMNS)}
    return [("sim-a", (5.0, 0.0), "continuous", "", met), ("sim-a", (5.0, 0.0), "zoh", "explicit", met),
            ("sim-b", (20.0, 0.0), "euler", "implicit", dict(met, max_abs_e1_after_T2=float("inf")))]


def test_every_results_row_reaches_the_page():
    table = _results_table()
    text = results_page.markdown(table)
    rows = results_page.table_rows(table)
    assert len(rows) == 3 and not _missing(text, rows)
    assert "| sim-a | [5, 0] | continuous | - | 1.5 |" in text and "euler (**diverged**) | implicit | non-finite" in text


def test_a_results_template_dropping_a_row_is_caught(tmp_path, monkeypatch):
    """Planted defect: a copy of results.md.j2 whose row loop skips the first run."""
    root = tmp_path / "reports"
    shutil.copytree(results_page.templates_dir("reports"), root)
    path = root / "results.md.j2"
    old = "{% for row in rows %}"
    assert old in path.read_text()
    path.write_text(path.read_text().replace(old, "{% for row in rows[1:] %}"))
    monkeypatch.setattr(results_page, "templates_dir", lambda target: root)
    table = _results_table()
    assert _missing(results_page.markdown(table), results_page.table_rows(table))


def _sampled_context() -> dict:
    law = dict.fromkeys(("sigma1", "sigma2", "R", "dR", "K", "z0", "bias", "m", "m_sat", "g_monotone", "charpoly",
                         "g_stable_low", "g_stable"), r"\frac{a}{b}")
    law.update(hold=1.0, gain_band=(0.8, 1.2), dtilde_default="cancel")
    worst = {"e1": 1.0, "flip": 0.25, "peak": float("inf")}
    return {"law": law, "comparison": [["sim-a", "[5, 0]", law_, "0.001", "0.0000", "1", "2", "3"]
                                       for law_ in ("continuous", "explicit", "implicit")],
            "plots": [("exp", "exp.png"), ("sim-a", "sim-a.png")],
            "grid": {"rows": [[f"{a:g}, 1, 1", "implicit", "1", "0.5000", "2", "3"] for a in (0.8, 1.0, 1.2)],
                     "worst": {"implicit": worst, "explicit": worst}},
            "conditions": [["sim-a", "`sampled.implicit.newton`", "holds", "x = 1"], ["exp", "`k`", "fails (info)", ""]]}


def _sampled_expected(ctx: dict) -> list[list[str]]:
    return ctx["comparison"] + ctx["grid"]["rows"] + ctx["conditions"]


def test_every_sampled_row_reaches_the_page():
    ctx = _sampled_context()
    text = sampled_report.render(**ctx)
    assert not _missing(text, _sampled_expected(ctx)) and len(_sampled_expected(ctx)) == 8
    assert "Plots (u and e1, whole run and t >= T2): ![exp](sampled/exp.png), ![sim-a](sampled/sim-a.png)\n\n##" in text
    assert "flip 0.2500, peak non-finite um;" in text and "the robustness band is (0.8, 1.2)" in text


def test_a_sampled_template_dropping_a_row_is_caught(tmp_path, monkeypatch):
    """Planted defect: a copy of sampled.md.j2 whose plant-grid loop skips the last plant."""
    root = tmp_path / "reports"
    shutil.copytree(sampled_report.templates_dir("reports"), root)
    path = root / "sampled.md.j2"
    old = "{% for row in grid.rows %}"
    assert old in path.read_text()
    path.write_text(path.read_text().replace(old, "{% for row in grid.rows[:-1] %}"))
    monkeypatch.setattr(sampled_report, "templates_dir", lambda target: root)
    ctx = _sampled_context()
    assert _missing(sampled_report.render(**ctx), _sampled_expected(ctx))
