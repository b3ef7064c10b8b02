"""Writing the reproduction: Markdown report, metrics JSON and figures.

The outputs carry no dates, paths, versions or run times, so the same code gives the same
files.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

from pt_codegen.codegen.outfolder import OutputFolder
from pt_codegen.model.signals import SIGNALS
from pt_codegen.model.stage import RAKOTONDRABE_BW, StageParams
from pt_codegen.reports.reproduce import figures
from pt_codegen.reports.reproduce import steps
from pt_codegen.reports.reproduce.claims import FAILS, HOLDS, Verdict, all_verdicts
from pt_codegen.reports.reproduce.paper import ESTIMATION_ERROR, ESTIMATION_ERROR_DERIVED, LABELS, SECTION_41_MAX_DTILDE, TABLE_2
from pt_codegen.reports.reproduce.run import (CONTINUOUS_CAPS, DIVERGED_DTILDE, DIVERGED_E1, LIMIT_FRACTION, SETTLE_FACTOR, STEADY_SPAN, VARIANTS, Results,
                  broken_reason)
from pt_codegen.reports.reproduce.summary import discretization_lines, summary_table

DIVERGENCE_RULE = (f"a series is not finite, or max abs(e1) > {DIVERGED_E1:g} um, or max abs(d - d_hat) after T1 > "
                   f"{DIVERGED_DTILDE:g} x max abs(d)")
BROKEN_RULE = (f"diverged ({DIVERGENCE_RULE}), or u at a command limit in more than {100 * LIMIT_FRACTION:g} % of the "
               "samples (the figures would measure the limiter), or lost the reference: max abs(e1) over the judged "
               "window (t >= T2; the experiment's steady window) above max abs(x_d) there, the error of a stage left at "
               "rest at x = 0 (no control at all). No verdict rests on a broken run")


def _g(x, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int,)) and not isinstance(x, bool):
        return str(x)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell (pipes escaped)."""
    return str(text).replace("|", "\\|")


def _clean(obj):
    """JSON-safe copy: non-finite floats become strings, tuples lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else str(obj)
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def sliding_factor(design) -> float | None:
    """Ts*Gamma2max*(k1 + k2/k0) of a PTSMC design (paper-notes sec. 5): above 2 the sampled
    sliding loop alternates every sample.  None for designs without these keys."""
    try:
        return design.Ts / design.param("mu2") * (design.param("k1") + design.param("k2") / design.param("k0"))
    except KeyError:
        return None


def metrics_json(res: Results, verdicts: list[Verdict]) -> dict:
    cfg = res.config
    return _clean({
        "config": {
            "sim_schemes": cfg.sim_schemes, "exp_schemes": cfg.exp_schemes, "sim_presets": cfg.sim_presets,
            "x0s": cfg.x0s, "rates": cfg.rates, "sim_t_end": cfg.sim_t_end, "continuous_dt": cfg.continuous_dt,
            "continuous_record_every": cfg.continuous_record_every, "continuous_caps": CONTINUOUS_CAPS,
            "variants": cfg.variants, "step_hs": cfg.step_hs,
            "signals": cfg.signals, "exp_preset": cfg.exp_preset, "windows": asdict(cfg.windows), "seed": cfg.seed,
            "backend": cfg.backend,
        },
        "skipped": res.skipped,
        "section_4_1": [{"scheme": r.scheme, "preset": r.preset, "x0": r.x0, "rate": r.rate, "variant": r.variant,
                         "discretization": r.design.discretization if r.design else None,
                         "controller": r.design.controller if r.design else None, "error": r.error,
                         "metrics": r.metrics} for r in res.sim],
        "experiment": [{"scheme": r.scheme, "signal": r.signal, "variant": r.variant,
                        "discretization": r.design.discretization if r.design else None,
                        "controller": r.design.controller if r.design else None, "error": r.error,
                        "metrics": r.metrics} for r in res.exp],
        "continuous_step_table": [{"scheme": r.scheme, "h": r.h, "error": r.error, "metrics": r.metrics} for r in res.steps],
        "paper": {"section_4_1_max_dtilde": SECTION_41_MAX_DTILDE, "table_2": TABLE_2, "estimation_error": ESTIMATION_ERROR},
        "stage": asdict(StageParams()),
        "signals": {k: s.describe() for k, s in SIGNALS.items()},
        "verdicts": [asdict(v) for v in verdicts],
    })


def _stage_section(p: StageParams) -> list[str]:
    lo, hi = p.u_limits
    return [
        "## The simulated stage",
        "",
        "The controllers keep the nominal model (2); only the stage knows the truth (`pt_codegen/model/stage.py`, details and "
        "sources in `docs/stage.md`):",
        "",
        "    x1' = x2,  x2' = -a0*x1 - a1*x2 + b0*V/10 - a0*h          (plant (2) with d = -a0*h)",
        "    h'  = A*V' - B*|V'|*h - G*V'*|h|                         (classical Bouc-Wen, A = alpha*d_p)",
        "    V   = clip(10*u, -20, 120) V,   y = q*round((x1 + n)/q),  n ~ N(0, sigma^2)",
        "",
        "| quantity | value | source |",
        "| --- | --- | --- |",
        f"| a0, a1, b0 | {p.a0:g} 1/s^2, {p.a1:g} 1/s, {p.b0:g} um/(V s^2) | nominal model of the paper (Wang et al. 2023a) |",
        f"| amplifier gain, stage voltage | {p.amp_gain:g}, {p.v_min:g}..{p.v_max:g} V (command {lo:g}..{hi:g} V) | paper, section 4.2 |",
        f"| d_p = b0/(10*a0) | {p.d_p:.4g} um/V | nominal static gain per stage volt |",
        f"| alpha = A/d_p, B, G | {p.bw_alpha:.4g}, {p.bw_B:g} 1/V, {p.bw_G:g} 1/V | Bouc-Wen identification of a piezoelectric actuator by Rakotondrabe (A = {RAKOTONDRABE_BW['A_um_per_V']}, B = G = {RAKOTONDRABE_BW['B_per_V']}, d_p = {RAKOTONDRABE_BW['d_p_um_per_V']} um/V), as published in the code of Flores & Rakotondrabe, IEEE L-CSS 2023, doi:10.1109/LCSYS.2022.3187127. Not an identification of the P-603 stage: none with numbers was found |",
        f"| sensor noise sigma | {p.noise_rms:g} um RMS | assumption (strain-gauge noise of a few nm) |",
        f"| quantization q | {p.quantum:.4g} um | assumption: 16-bit ADC over the 380 um travel |",
        f"| sampling, mechanics | Ts = {p.Ts:g} s, ZOH command, {p.substeps} RK4 sub-steps per sample | paper (10 kHz) |",
        "",
        "The Bouc-Wen operator is rate-independent; the stage's V -> x loop is rate-dependent because the hysteresis acts "
        "inside the second-order dynamics (Figure `fig2_stage_hysteresis.png`). With these numbers the stage's static "
        f"gain near the turning points is (1 - alpha) = {1 - p.bw_alpha:.3g} of the nominal model's: the hysteresis is a "
        "large part of the lumped disturbance the observers must estimate.",
        "",
        "![stage hysteresis](fig2_stage_hysteresis.png)",
        "",
    ]


def _sim_section(res: Results) -> list[str]:
    out = ["## Section 4.1: simulation", "",
           "Nominal plant (2) with d(t) = 5e5 sin(20 pi (t+2)), x_d = 10 sin(20 pi t - pi/2) + 10, d_hat(0) = 1e6, "
           "xhat1(0) = xhat2(0) = 0 (not given in the paper). *continuous*: fine-step RK4 (dt = "
           f"{res.config.continuous_dt:g} s) of the continuous design (`simulate_continuous`), maxima over every step, theta and "
           "Theta capped at " + ", ".join(f"{k.split('.')[1]} = {v:g}" for k, v in CONTINUOUS_CAPS.items()) +
           " whatever Ts (see the step table). *sampled*: the generated C step "
           "at 10 kHz, command held, plant integrated in between (`simulate_sampled`), with each law of the section above. "
           f"Settling time: the last time abs(e1) exceeds {SETTLE_FACTOR:g}x its steady level (max abs(e1) over the last "
           f"{STEADY_SPAN:g} s). Broken: {BROKEN_RULE}. Sign-flip fraction: share of consecutive increments of u that change sign after T2 "
           "(about 0 smooth, about 1 for Nyquist chattering).", "",
           "| scheme | preset | x0 | rate | law | max abs(d - d_hat), t >= T1 | paper | max abs(e1), t >= T2 [um] | settle time [s] (T2) | "
           "peak abs(d - d_hat), t < T1 | peak abs(u) [V] | RMS u [V] | TV(u), t >= T2 [V] | sign-flip fraction | broken |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in res.sim:
        law = "-" if r.rate == "continuous" else (("best" if r.variant == "best" else "as printed")
                                                 + (f" ({r.design.discretization}, {r.design.controller})" if r.design else ""))
        m = r.metrics
        paper = SECTION_41_MAX_DTILDE.get(r.scheme) if (r.preset == "sim-a" and tuple(r.x0) == (5.0, 0.0)) else None
        if r.error:
            out.append(f"| {LABELS.get(r.scheme, r.scheme)} | {r.preset} | {list(r.x0)} | {r.rate} | {law} | failed: {_cell(r.error)} |" + " |" * 9)
            continue
        out.append(f"| {LABELS.get(r.scheme, r.scheme)} | {r.preset} | {list(r.x0)} | {r.rate} | {law} | {_g(m['max_abs_dtilde_after_T1'])} | "
                   f"{_g(paper)} | {_g(m['max_abs_e1_after_T2'])} | {_g(m['settle_time'])} ({_g(m['T2'])}) | "
                   f"{_g(m['peak_abs_dtilde_before_T1'])} | {_g(m['u_peak'])} | {_g(m['u_rms'])} | "
                   f"{_g(m['u_total_variation_after_T2'])} | {_g(m['u_sign_flip_fraction_after_T2'], 2)} | "
                   f"{('**' + broken_reason(r) + '**') if broken_reason(r) else 'no'} |")
    out.append("")
    out.append("The paper's 1.33e4 / 1.62e4 are for [T1, T2] = [0.01, 0.1]; the paper does not say which initial state, "
               "so they are set beside sim-a, x0 = [5, 0].")
    out += _sliding_factor_lines(res.sim, "the sampled sliding loop alternates every sample when this exceeds 2; "
                                           "paper-notes section 5")
    out.append("")
    out += steps.section(res)
    out.append("Figures: linear axes, the whole run on the left of each initial state and the transient (t <= max(T1, T2)) "
               "on the right, T1 and T2 marked; the sampled figures show the best sampled law of every scheme.")
    out.append("")
    for rate in res.config.rates:
        for preset in res.config.sim_presets:
            name = f"fig5_{rate}_{preset}.png"
            if any(r.rate == rate and r.preset == preset and r.run is not None for r in res.sim):
                out += [f"![section 4.1 {rate} {preset}]({name})", ""]
    return out


def _exp_intro(res: Results) -> list[str]:
    """The experiment's setting, its signals and the definitions of the figures of merit."""
    w = res.config.windows
    out = ["## Section 4.2: the experiment, on the simulated stage", "",
           f"Each scheme's `{res.config.exp_preset}` preset (Table 1 gains), its generated C step at 10 kHz reading the "
           f"strain gauge only; the stage starts at rest at x = 0 = x_d(0); the run lasts {w.t_end:g} s; noise seed "
           f"{res.config.seed} (the same noise sequence for every scheme).", "",
           "Signals (the paper defines none of them beyond the name):", ""]
    for name in res.config.signals:
        s = SIGNALS[name]
        out.append(f"- `{name}` ({s.title}): x_d(t) = {s.describe()}")
    out += ["",
            "Figures, from the measured error e = y - x_d (what the real experiment can see): "
            f"**MPTE** = max abs(e) over the steady window [{w.t_steady:g}, {w.t_end:g}] s; **IAE** = integral of abs(e) dt and "
            f"**ITAE** = integral of t*abs(e) dt over [0, {w.t_end:g}] s (trapezoidal, t from the start; the paper gives no "
            "duration, so compare ratios between schemes rather than absolute IAE/ITAE); **peak** and **RMS** of u (amplifier "
            "input, V) and its **total variation** (sum of abs(u[k+1] - u[k])) over the whole run. "
            "Cells: this reproduction (paper).", ""]
    return out


def _itae_ratio_lines(res: Results, schemes: list[str]) -> list[str]:
    """ITAE/IAE of every run beside the paper's (nothing if no run has an IAE)."""
    ratios = []
    for sig in res.config.signals:
        for s in schemes:
            r = res.exp_run(s, sig)
            p = TABLE_2.get(sig, {}).get(s)
            if r and not r.error and r.metrics.get("iae"):
                here = r.metrics["itae"] / r.metrics["iae"]
                there = p["itae"] / p["iae"] if p else None
                ratios.append(f"{SIGNALS[sig].title}, {LABELS.get(s, s)}: {here:.3g} s ({_g(there)} s)")
    if not ratios:
        return []
    return ["ITAE/IAE (best law), the error-weighted mean time (T/2 for an error spread evenly over [0, T]), here (paper): "
            + "; ".join(ratios) + ". Where the paper's ratio is well below half our run length, its runs were shorter "
            "or its error more concentrated early; its absolute IAE and ITAE are not comparable with ours.", ""]


def _observer_table(res: Results, schemes: list[str]) -> list[str]:
    """Max abs(y - xhat1) beside the paper's, and max abs(d - d_hat) over the steady window."""
    out = ["Observers (best law): max abs(y - xhat1) over the whole run, this reproduction (paper; * = derived from the paper's "
           "percentages); and max abs(d - d_hat) over the steady window with the true d only a simulation knows:", "",
           "| signal | figure | " + " | ".join(LABELS.get(s, s) for s in schemes) + " |", "|" + " --- |" * (2 + len(schemes))]
    for sig in res.config.signals:
        cells, cells_d = [], []
        for s in schemes:
            r = res.exp_run(s, sig)
            p = ESTIMATION_ERROR.get(sig, {}).get(s)
            star = "*" if (sig, s) in ESTIMATION_ERROR_DERIVED else ""
            ok = r is not None and not r.error
            cells.append(f"{_g(r.metrics['max_abs_y_minus_xhat1']) if ok else '-'} ({_g(p)}{star})")
            cells_d.append(_g(r.metrics["max_abs_dtilde_steady"]) if ok else "-")
        out.append(f"| {SIGNALS[sig].title} | max abs(y - xhat1) [um] | " + " | ".join(cells) + " |")
        out.append(f"| {SIGNALS[sig].title} | max abs(d - d_hat), steady [um/s^2] | " + " | ".join(cells_d) + " |")
    out.append("")
    return out


def _exp_figures(res: Results) -> list[str]:
    """The experiment's figure links (Figures 6-9), for the runs that exist."""
    out = []
    for i, sig in enumerate(res.config.signals):
        if any(r.signal == sig and r.run is not None for r in res.exp):
            out += [f"![{sig}](fig{6 + i}_{sig}.png)", ""]
    if any(r.run is not None for r in res.exp):
        out += ["![u peak and RMS](fig9_u_peak_rms.png)", ""]
    return out


def _exp_section(res: Results) -> list[str]:
    """Section 4.2 of the report: Table 2, Figure 9, the observers and the figures."""
    schemes = list(res.config.exp_schemes)
    out = _exp_intro(res)
    head = "| signal | figure | " + " | ".join(LABELS.get(s, s) for s in schemes) + " |"
    for variant in res.config.variants:
        out += [f"Table 2, {VARIANTS[variant]}:", "", head, "|" + " --- |" * (2 + len(schemes))]
        out += _table2_rows(res, schemes, variant)
        out.append("")
    out += _itae_ratio_lines(res, schemes)
    out += ["Figure 9 (the paper gives only that the proposed scheme has the lowest peak and RMS), and smoothness:", ""]
    for variant in res.config.variants:
        out += [f"{VARIANTS[variant][0].upper()}{VARIANTS[variant][1:]}:", "", head, "|" + " --- |" * (2 + len(schemes))]
        out += _fig9_rows(res, schemes, variant)
        out.append("")
    out += _observer_table(res, schemes)
    out += _sliding_factor_lines(res.exp, "above 2: the sampled sliding loop alternates every sample")
    out.append("")
    out += _exp_figures(res)
    return out


def _table2_rows(res: Results, schemes: list[str], variant: str) -> list[str]:
    out = []
    for sig in res.config.signals:
        for key in ("mpte", "iae", "itae"):
            cells = []
            for s in schemes:
                r = res.exp_run(s, sig, variant)
                paper = TABLE_2.get(sig, {}).get(s, {}).get(key)
                val = "failed" if (r and r.error) else (_g(r.metrics[key]) if r else "-")
                if r and not r.error and broken_reason(r):
                    val += " **broken**"
                cells.append(f"{val} ({_g(paper)})")
            out.append(f"| {SIGNALS[sig].title} | {key.upper()} | " + " | ".join(cells) + " |")
    return out


def _fig9_rows(res: Results, schemes: list[str], variant: str) -> list[str]:
    out = []
    for sig in res.config.signals:
        for key, name in (("u_peak", "peak abs(u) [V]"), ("u_rms", "RMS u [V]"), ("u_total_variation", "TV(u) [V]"),
                          ("u_total_variation_steady", "TV(u), steady window [V]"),
                          ("u_sign_flip_fraction_steady", "sign-flip fraction, steady"),
                          ("volts_saturated_fraction", "share of samples at a voltage limit"),
                          ("limit_fraction", "share of samples at a command limit"),
                          ("broken", "broken")):
            cells = []
            for s in schemes:
                r = res.exp_run(s, sig, variant)
                if key == "broken":
                    cells.append("failed" if (r and r.error) else ((broken_reason(r) or "no") if r else "-"))
                    continue
                cells.append("failed" if (r and r.error) else (_g(r.metrics[key]) if r else "-"))
            out.append(f"| {SIGNALS[sig].title} | {name} | " + " | ".join(cells) + " |")
    return out


def _verdict_section(verdicts: list[Verdict]) -> list[str]:
    out = ["## Evidence for each verdict", "",
           "Each rule is fixed in `pt_codegen/reports/reproduce/claims.py` before any number is seen; nothing was tuned. A verdict "
           f"that rests on a broken run is not evaluated (broken: {BROKEN_RULE}).", "",
           "| claim | where | verdict | numbers |", "| --- | --- | --- | --- |"]
    for v in verdicts:
        mark = {HOLDS: "**holds here**", FAILS: "**does not hold here**"}.get(v.status, v.status)
        dep = f" -- with the integration step h: {v.depends}" if v.depends else ""
        out.append(f"| {_cell(v.claim)} | {_cell(v.setting)} | {mark} | {_cell(v.evidence + dep)} |")
    out += ["", "Rules:", ""]
    seen = set()
    for v in verdicts:
        if (v.claim, v.rule) not in seen:
            seen.add((v.claim, v.rule))
            out.append(f"- *{v.claim}*: {v.rule}.")
    out.append("")
    return out


def markdown(res: Results, verdicts: list[Verdict]) -> str:
    lines = ["# Reproduction of the paper's comparisons (section 4, Tables 1-2, Figures 5-9)", "",
             "Made by `pt-codegen reproduce` from the current code: every controller is the generated C, compiled and "
             "called through cffi (sampled runs) or the same symbolic design integrated in continuous time. "
             "Numbers in parentheses are the paper's.", ""]
    if res.skipped:
        lines += ["Not run in this build:", ""] + [f"- {s}" for s in res.skipped] + [""]
    if res.failures:
        lines += ["Runs that failed (an exception; the others ran):", ""] + [f"- {s}" for s in res.failures] + [""]
    lines += summary_table(verdicts)
    lines += discretization_lines(res)
    lines += _verdict_section(verdicts)
    lines += _stage_section(StageParams())
    lines += _sim_section(res)
    lines += _exp_section(res)
    return "\n".join(lines).rstrip() + "\n"


def write(res: Results, out: OutputFolder) -> dict[str, Path]:
    """Write report.md, metrics.json and the figures into ``out``; returns the paths."""
    verdicts = all_verdicts(res)
    paths: dict[str, Path] = {}
    paths["fig2"] = figures.stage_loops(StageParams(), out, "fig2_stage_hysteresis.png")
    for rate in res.config.rates:
        for preset in res.config.sim_presets:
            p = figures.section41(res, rate, preset, out, f"fig5_{rate}_{preset}.png")
            if p:
                paths[f"fig5_{rate}_{preset}"] = p
    for i, sig in enumerate(res.config.signals):
        p = figures.experiment(res, sig, out, f"fig{6 + i}_{sig}.png")
        if p:
            paths[f"fig{6 + i}"] = p
    p = figures.u_peak_rms(res, out, "fig9_u_peak_rms.png")
    if p:
        paths["fig9"] = p
    paths["metrics"] = out.write_text("metrics.json", json.dumps(metrics_json(res, verdicts), indent=2, sort_keys=True) + "\n")
    paths["report"] = out.write_text("report.md", markdown(res, verdicts))
    return paths


def _sliding_factor_lines(runs, remark: str) -> list[str]:
    """One line per distinct design among ``runs``: its sampled sliding-loop factor."""
    lines, seen = [], set()
    for r in runs:
        if r.design is not None and r.design.name not in seen:
            seen.add(r.design.name)
            f = sliding_factor(r.design)
            if f is not None:
                lines.append(f"- `{r.design.name}`: Ts*Gamma2max*(k1 + k2/k0) = {f:.3g} ({remark}).")
    return lines
