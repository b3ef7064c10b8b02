"""The reproduction's Markdown report: the rows and values each section shows, rendered with
the templates in ``templates/reports/reproduce/`` (``report.md.j2`` and one include per section).

Python computes the cells (numbers at 3 significant digits, ``-`` for a missing one); the
templates hold the text and the layout.
"""
from __future__ import annotations

import math

from pt_codegen.core.templates import jinja_env, templates_dir
from pt_codegen.model.signals import SIGNALS
from pt_codegen.model.stage import RAKOTONDRABE_BW, StageParams
from pt_codegen.reports.reproduce import laws, rate_study, steps, summary
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.claims import FAILS, HOLDS, NOT_EVALUATED, Verdict
from pt_codegen.reports.reproduce.summary import cell, mark
from pt_codegen.reports.reproduce.paper import ESTIMATION_ERROR, ESTIMATION_ERROR_DERIVED, LABELS
from pt_codegen.reports.reproduce.paper import SECTION_41_MAX_DTILDE, TABLE_2
from pt_codegen.reports.reproduce.run import CONTINUOUS_CAPS, VARIANTS, Results, exp_variants, flag_reason

#: The 20 Hz study's PNGs, as :func:`.report.write` names them.
RATE_FIGURES = ("fig10_spteso_sine20_rate.png", "fig11_spteso_sine20_scan.png")

#: The rows of Figure 9's table: (metric key, what the row shows).
FIG9_ROWS = (("u_peak", "peak abs(u) [V]"), ("u_rms", "RMS u [V]"), ("u_total_variation", "TV(u) [V]"),
             ("u_total_variation_steady", "TV(u), steady window [V]"),
             ("u_sign_flip_fraction_steady", "sign-flip fraction, steady"),
             ("volts_saturated_fraction", "share of samples at a voltage limit"),
             ("limit_time", "time at a command limit [s]"),
             ("sliding_violated_fraction", "share of judged samples with abs(d - d_hat) >= switching gain"),
             ("flagged", "flagged"))


def g(x, digits: int = 3) -> str:
    """A table cell's number: ``digits`` significant digits; ``-`` for None, yes/no for a bool."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def sliding_factor(design) -> float | None:
    """Ts*Gamma2max*(k1 + k2/k0) of a PTSMC design (paper-notes sec. 5): above 2 the sampled
    sliding loop alternates every sample.  None for designs without these keys."""
    try:
        return design.Ts / design.param("mu2") * (design.param("k1") + design.param("k2") / design.param("k0"))
    except KeyError:
        return None


def sliding_factors(runs) -> list[tuple[str, float]]:
    """(design name, sampled sliding-loop factor) of every distinct design among ``runs``."""
    out, seen = [], set()
    for r in runs:
        if r.design is not None and r.design.name not in seen:
            seen.add(r.design.name)
            f = sliding_factor(r.design)
            if f is not None:
                out.append((r.design.name, f))
    return out


def evidence(verdicts: list[Verdict]) -> dict:
    """The verdicts' evidence table and their rules (each claim and rule once)."""
    rows = []
    for v in verdicts:
        dep = f" -- with the integration step h: {v.depends}" if v.depends else ""
        rows.append([cell(v.claim), cell(v.setting), mark(v.status), mark(v.status_with_flagged), cell(v.evidence + dep)])
    rules = list(dict.fromkeys((v.claim, v.rule) for v in verdicts))
    return {"rows": rows, "rules": rules}


def _sim_row(r) -> dict:
    """One section 4.1 run: its cells (only the first five when it failed) and its error."""
    law = "-" if r.rate == "continuous" else (("fixed" if r.variant == "fixed" else "as printed")
                                             + (f" ({r.design.discretization}, {r.design.controller})" if r.design else ""))
    head = [LABELS.get(r.scheme, r.scheme), r.preset, str(list(r.x0)), r.rate, law]
    if r.error:
        return {"cells": head, "error": r.error}
    m = r.metrics
    paper = SECTION_41_MAX_DTILDE.get(r.scheme) if (r.preset == "sim-a" and tuple(r.x0) == (5.0, 0.0)) else None
    why = flag_reason(r)
    return {"cells": head + [g(m["max_abs_dtilde_after_T1"]), g(paper), g(m["max_abs_e1_after_T2"]),
                             f"{g(m['band'])} ({g(m['max_abs_e1_first_half'])} / {g(m['max_abs_e1_second_half'])})",
                             g(m["sliding_violated_fraction"], 2), g(m["peak_abs_dtilde_before_T1"]),
                             g(m["u_peak"]), g(m["u_rms"]), g(m["u_total_variation_after_T2"]),
                             g(m["u_sign_flip_fraction_after_T2"], 2), f"**{why}**" if why else "no"],
            "error": None}


def simulation(res: Results) -> dict:
    """Section 4.1: the settings quoted in the text, one row per run, the figures that exist."""
    cfg = res.config
    figures = [(f"section 4.1 {rate} {preset}", f"fig5_{rate}_{preset}.png")
               for rate in cfg.rates for preset in cfg.sim_presets
               if any(r.rate == rate and r.preset == preset and r.run is not None for r in res.sim)]
    return {"continuous_dt": cfg.continuous_dt,
            "caps": ", ".join(f"{k.split('.')[1]} = {v:g}" for k, v in CONTINUOUS_CAPS.items()),
            "rows": [_sim_row(r) for r in res.sim], "sliding": sliding_factors(res.sim), "figures": figures}


def _metric_cell(r, key: str) -> str:
    """A run's ``key`` for the experiment's tables: failed, missing (-), or the number."""
    if r and r.error:
        return "failed"
    if r is None:
        return "-"
    if key == "flagged":
        return flag_reason(r) or "no"
    return g(r.metrics[key])


def _table2_rows(res: Results, schemes: list[str], variant: str) -> list[list[str]]:
    rows = []
    for sig in res.config.signals:
        for key in ("mpte", "iae", "itae"):
            cells = [SIGNALS[sig].title, key.upper()]
            for s in schemes:
                r = res.exp_run(s, sig, variant)
                val = _metric_cell(r, key) + (" **flagged**" if r and not r.error and flag_reason(r) else "")
                paper = TABLE_2.get(sig, {}).get(s, {}).get(key)
                ours = r.metrics.get(key) if r and not r.error else None
                ratio = f"; x{ours / paper:.3g}" if paper and ours is not None and math.isfinite(ours) else ""
                cells.append(f"{val} ({g(paper)}{ratio})")
            rows.append(cells)
    return rows


def _fig9_rows(res: Results, schemes: list[str], variant: str) -> list[list[str]]:
    return [[SIGNALS[sig].title, name] + [_metric_cell(res.exp_run(s, sig, variant), key) for s in schemes]
            for sig in res.config.signals for key, name in FIG9_ROWS]


def _observer_rows(res: Results, schemes: list[str]) -> list[list[str]]:
    """Max abs(y - xhat1) beside the paper's, and max abs(d - d_hat) over the steady window."""
    rows = []
    for sig in res.config.signals:
        title = SIGNALS[sig].title
        cells, cells_d = [title, "max abs(y - xhat1) [um]"], [title, "max abs(d - d_hat), steady [um/s^2]"]
        for s in schemes:
            r = res.exp_run(s, sig)
            star = "*" if (sig, s) in ESTIMATION_ERROR_DERIVED else ""
            ok = r is not None and not r.error
            paper = g(ESTIMATION_ERROR.get(sig, {}).get(s))
            cells.append(f"{g(r.metrics['max_abs_y_minus_xhat1']) if ok else '-'} ({paper}{star})")
            cells_d.append(g(r.metrics["max_abs_dtilde_steady"]) if ok else "-")
        rows += [cells, cells_d]
    return rows


def _itae_ratios(res: Results, schemes: list[str]) -> list[str]:
    """ITAE/IAE of every run with an IAE, beside the paper's."""
    ratios = []
    for sig in res.config.signals:
        for s in schemes:
            r = res.exp_run(s, sig)
            p = TABLE_2.get(sig, {}).get(s)
            if r and not r.error and r.metrics.get("iae"):
                there = p["itae"] / p["iae"] if p else None
                ratios.append(f"{SIGNALS[sig].title}, {LABELS.get(s, s)}: "
                              f"{r.metrics['itae'] / r.metrics['iae']:.3g} s ({g(there)} s)")
    return ratios


def experiment(res: Results) -> dict:
    """Section 4.2: the setting, Table 2 and Figure 9 per variant, the observers, the figures."""
    cfg, schemes = res.config, list(res.config.exp_schemes)
    figures = [(sig, f"fig{6 + i}_{sig}.png") for i, sig in enumerate(cfg.signals)
               if any(r.signal == sig and r.run is not None for r in res.exp)]
    if any(r.run is not None for r in res.exp):
        figures.append(("u peak and RMS", "fig9_u_peak_rms.png"))
    return {"preset": cfg.exp_preset, "t_end": cfg.windows.t_end, "t_steady": cfg.windows.t_steady,
            "seed": cfg.seed, "signals": [(n, SIGNALS[n].title, SIGNALS[n].describe()) for n in cfg.signals],
            "head": ["signal", "figure"] + [LABELS.get(s, s) for s in schemes],
            "table2": [(VARIANTS[v], _table2_rows(res, schemes, v)) for v in exp_variants(cfg)],
            "fig9": [(VARIANTS[v], _fig9_rows(res, schemes, v)) for v in exp_variants(cfg)],
            "tuned_dir": cfg.tuned_dir, "tuned": _tuned_rows(res, schemes),
            "itae_ratios": _itae_ratios(res, schemes), "observers": _observer_rows(res, schemes),
            "sliding": sliding_factors(res.exp), "figures": figures}


def _tuned_rows(res: Results, schemes: list[str]) -> list[list[str]]:
    """The keys each tuned design changes against the same scheme's fixed-law design (empty
    without tuned runs)."""
    out, seen = [], set()
    for r in res.exp:
        fixed = res.exp_run(r.scheme, r.signal, "fixed")
        if r.variant != "tuned" or r.design is None or r.scheme in seen or fixed is None or fixed.design is None:
            continue
        seen.add(r.scheme)
        ch = {k: v for k, v in sorted(r.design.values.items()) if k != "design.name" and fixed.design.values.get(k) != v}
        out.append([LABELS.get(r.scheme, r.scheme), cell(", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                                                                  for k, v in ch.items()) or "none")])
    return out


def law_rows(res: Results) -> list[list[str]]:
    """One row per law candidate of every (scheme, preset): its figures and whether it was chosen."""
    rows = []
    for (scheme, preset), lc in res.laws.items():
        for c in lc.candidates:
            f = c.figures
            figs = ("failed: " + c.error) if c.error else (f"{g(f['nominal_e1'])} ({g(f['nominal_flip'], 2)}); "
                                                          f"{g(f['noise_e1'])}")
            rows.append([LABELS.get(scheme, scheme), preset, c.name, cell(figs), "yes" if c.admissible else
                         cell("no: " + (c.error or f.get("why", ""))), "**chosen**" if c is lc.chosen else ""])
    return rows


def rate_section(res: Results) -> dict | None:
    """The SPTESO-PTNSMC 20 Hz study's numbers and its scan table (None when not run)."""
    if res.rate_study is None:
        return None
    sm = rate_study.summary(res.rate_study)
    rows = [[g(r["zeta3"]), g(r["k4"]), g(r["mpte"]), g(r["max_abs_e1_judged"]), g(r["sliding_violated_fraction"], 2),
             "yes" if r["admissible"] else cell("no: " + ", ".join(r["failing_conditions"])),
             cell(", ".join(r["flags"]) or "no")] for r in res.rate_study.scan]
    return {**sm, "rows": rows, "figures": RATE_FIGURES, "band_fraction": rules.BAND_FRACTION,
            "sliding_fraction": rules.SLIDING_FRACTION}


def stage(p: StageParams) -> dict:
    """The simulated stage's parameters as the stage section quotes them."""
    lo, hi = p.u_limits
    return {"p": p, "u_min": lo, "u_max": hi, "bw": RAKOTONDRABE_BW, "static_gain": 1 - p.bw_alpha}


def markdown(res: Results, verdicts: list[Verdict]) -> str:
    """The report: ``templates/reports/reproduce/report.md.j2`` with the runs' rows."""
    env = jinja_env(templates_dir("reports"))
    env.filters["cell"] = cell
    text = env.get_template("reproduce/report.md.j2").render(
        HOLDS=HOLDS, FAILS=FAILS, NOT_EVALUATED=NOT_EVALUATED, flag_rules=rules.RULES, law_rule=laws.RULE,
        laws=law_rows(res), law_choices=[(LABELS.get(s, s), p, lc.why) for (s, p), lc in res.laws.items()],
        skipped=res.skipped, failures=res.failures, summary=summary.summary(verdicts),
        discretizations=summary.discretizations(res), evidence=evidence(verdicts),
        **stage(StageParams()), sim=simulation(res), steps=steps.table(res), exp=experiment(res), rate=rate_section(res))
    return text.rstrip() + "\n"
