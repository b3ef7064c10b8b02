"""Writing the reproduction: Markdown report (rendered by :mod:`.page`), metrics JSON and figures.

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
from pt_codegen.model.stage import StageParams
from pt_codegen.reports.reproduce import figures, laws, rate_study
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.claims import Verdict, all_verdicts
from pt_codegen.reports.reproduce.page import RATE_FIGURES, markdown
from pt_codegen.reports.reproduce.paper import ESTIMATION_ERROR, SECTION_41_MAX_DTILDE, TABLE_2
from pt_codegen.reports.reproduce.run import CONTINUOUS_CAPS, Results

__all__ = ["markdown", "metrics_json", "write"]


def _clean(obj):
    """JSON-safe copy: non-finite floats become strings, tuples lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else str(obj)
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def metrics_json(res: Results, verdicts: list[Verdict]) -> dict:
    cfg = res.config
    return _clean({
        "config": {
            "sim_schemes": cfg.sim_schemes, "exp_schemes": cfg.exp_schemes, "sim_presets": cfg.sim_presets,
            "x0s": cfg.x0s, "rates": cfg.rates, "sim_t_end": cfg.sim_t_end, "continuous_dt": cfg.continuous_dt,
            "continuous_record_every": cfg.continuous_record_every, "continuous_caps": CONTINUOUS_CAPS,
            "variants": cfg.variants, "tuned": bool(cfg.tuned_dir), "step_hs": cfg.step_hs,
            "signals": cfg.signals, "exp_preset": cfg.exp_preset, "windows": asdict(cfg.windows), "seed": cfg.seed,
            "backend": cfg.backend,
        },
        "skipped": res.skipped,
        "rules": list(rules.RULES),
        "laws": [{"scheme": s, "preset": p, "chosen": lc.chosen.name if lc.chosen else None, "rule": laws.RULE,
                  "candidates": [{"name": c.name, "overrides": c.overrides, "figures": c.figures,
                                  "admissible": c.admissible, "error": c.error} for c in lc.candidates]}
                 for (s, p), lc in res.laws.items()],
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
        "spteso_sine20_study": ({**rate_study.summary(res.rate_study), "scan": res.rate_study.scan}
                                if res.rate_study is not None else None),
    })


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
    if res.rate_study is not None:
        from pt_codegen.reports.reproduce import rate_figures

        paths["fig10"] = rate_figures.series(res.rate_study, out, RATE_FIGURES[0])
        paths["fig11"] = rate_figures.scan(res.rate_study, out, RATE_FIGURES[1])
    paths["metrics"] = out.write_text("metrics.json", json.dumps(metrics_json(res, verdicts), indent=2, sort_keys=True) + "\n")
    paths["report"] = out.write_text("report.md", markdown(res, verdicts))
    return paths

