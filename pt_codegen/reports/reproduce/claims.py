"""The paper's claims, each checked against the runs with a rule stated before the numbers.

A verdict is "holds here", "does not hold here" or "not evaluated".  Every verdict is given
twice (:mod:`.rules`): **without flagged runs** (``strict``: a verdict resting on a run that is
flagged -- diverged, at a command limit, outside the convergence band or not stationary, or
breaking the sliding precondition -- reads "not evaluated") and **with flagged runs** (every run
that ran counts).  The rules are fixed here and in :mod:`.rules`; nothing in them depends on the
outcome.  Sampled claims are checked for every law of ``config.variants`` (the law fixed by the
scoreboard, the paper's law as printed) and, for the experiment, the tuned gains when given;
continuous-time comparisons of the proposed scheme with SPTESO-PTNSMC say whether they change
with the integration step h (:mod:`.steps`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pt_codegen.reports.reproduce.paper import FTESO, LABELS, OURS, SECTION_41_IMPROVEMENT, SPTESO, TABLE_2_ORDER
from pt_codegen.reports.reproduce import steps
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.run import Results, exp_variants, flag_reason

HOLDS, FAILS, NOT_EVALUATED = "holds here", "does not hold here", "not evaluated"

#: Chattering-free: fewer than this fraction of the consecutive increments of u change sign
#: after T2 (a smooth sampled u changes direction about twice per reference period, i.e. a
#: fraction of about 0.002 at 10 kHz and 10 Hz; Nyquist chattering gives about 1).
CHATTER_FLIP_FRACTION = 0.1

#: The paper's 17.9 % counts as reproduced when the improvement is within this many
#: percentage points of it.
IMPROVEMENT_TOLERANCE_POINTS = 5.0


@dataclass
class Verdict:
    claim: str        # the paper's claim, in short
    setting: str      # where it was checked
    rule: str         # the rule applied
    status: str
    evidence: str     # the numbers
    paper: str = ""   # the paper's figure or statement, in short
    ours: str = ""    # this reproduction's figure, in short
    depends: str = "" # how the verdict changes with the integration step h ("" : not a continuous comparison)
    status_with_flagged: str = ""  # the same rule with every run, flagged ones included
    ours_with_flagged: str = ""


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a" if x is None else str(x)
    return f"{x:.3g}"


def _status(ok: bool | None) -> str:
    return NOT_EVALUATED if ok is None else (HOLDS if ok else FAILS)


def _m(r, key, strict: bool = True, ignore: tuple[str, ...] = ()):
    """A run's figure for a rule: None (the verdict is not evaluated) when the run is missing or
    failed, and, when ``strict``, when it is flagged (:func:`.run.flag_reason`, its kinds not in
    ``ignore``): without flagged runs, a verdict never rests on one."""
    if r is None or r.error or key not in r.metrics or (strict and flag_reason(r, ignore)):
        return None
    return r.metrics[key]


#: How the evidence marks a figure of a flagged run (the tests look for it).
FLAG_MARK = "(flagged: "


def _show(r, key, ignore: tuple[str, ...] = ()) -> str:
    """A run's figure for the evidence, marked with why when the run is flagged."""
    if r is None or r.error or key not in r.metrics:
        return "failed" if (r is not None and r.error) else "n/a"
    txt = _fmt(r.metrics[key])
    why = flag_reason(r, ignore)
    if why:
        txt += f" {FLAG_MARK}{why})"
    return txt


#: How a setting names each variant.
VARIANT_WHERE = {"fixed": "fixed law", "printed": "law as printed", "tuned": "fixed law, tuned gains"}


def _where(rate: str, variant: str) -> str:
    return rate if rate == "continuous" else f"{rate}, {VARIANT_WHERE.get(variant, variant)}"


def _settings(res: Results):
    """(rate, variant) pairs of the section 4.1 claims: continuous once, sampled per variant."""
    for rate in res.config.rates:
        for variant in (res.config.variants if rate == "sampled" else ("fixed",)):
            yield rate, variant


def _exp_where(variant: str) -> str:
    return f"experiment (simulated stage), {VARIANT_WHERE.get(variant, variant)}"


def observer_claim(res: Results, strict: bool = True) -> list[Verdict]:
    """Section 4.1: PTESO's max |d - d_hat| after T1 is 17.9 % lower than SPTESO's."""
    out = []
    key = "max_abs_dtilde_after_T1"
    for rate, variant in _settings(res):
        for preset in res.config.sim_presets:
            for x0 in res.config.x0s:
                ra, rb = res.sim_run(OURS, preset, x0, rate, variant), res.sim_run(SPTESO, preset, x0, rate, variant)
                a, b = _m(ra, key, strict), _m(rb, key, strict)
                ok = figure_ok = None
                ev = f"PTESO {_show(ra, key)}, SPTESO {_show(rb, key)} um/s^2 (paper: 1.33e4, 1.62e4)"
                ours = f"{_show(ra, key)} vs {_show(rb, key)}"
                if a is not None and b is not None and math.isfinite(a) and math.isfinite(b) and b > 0:
                    imp = 1 - a / b
                    ok = imp > 0
                    figure_ok = abs(100 * (imp - SECTION_41_IMPROVEMENT)) <= IMPROVEMENT_TOLERANCE_POINTS
                    ev += f"; improvement {100 * imp:.1f} % (paper: {100 * SECTION_41_IMPROVEMENT:.1f} %)"
                    ours += f" ({100 * imp:.1f} %)"
                where = f"section 4.1, {_where(rate, variant)}, {preset}, x0 = {list(x0)}"
                dep = steps.dependence(res, key) if rate == "continuous" else ""
                out.append(Verdict("PTESO estimates d more accurately than SPTESO", where,
                                   "holds if max |d - d_hat| over t >= T1 is smaller for PTESO than for SPTESO",
                                   _status(ok), ev, "1.33e4 vs 1.62e4", ours, dep))
                out.append(Verdict("the PTESO's estimate is 17.9 % better than the SPTESO's (the figure)", where,
                                   f"holds if the improvement is within {IMPROVEMENT_TOLERANCE_POINTS:g} percentage points "
                                   "of 17.9 %",
                                   _status(figure_ok), ev, "17.9 %", ours))
    return out


def tracking_sim_claim(res: Results, strict: bool = True) -> list[Verdict]:
    """Section 4.1: higher tracking accuracy than SPTESO-PTNSMC."""
    out = []
    key = "max_abs_e1_after_T2"
    for rate, variant in _settings(res):
        pairs, worse, short = [], [], []
        missing = False
        for preset in res.config.sim_presets:
            for x0 in res.config.x0s:
                ra, rb = res.sim_run(OURS, preset, x0, rate, variant), res.sim_run(SPTESO, preset, x0, rate, variant)
                a, b = _m(ra, key, strict), _m(rb, key, strict)
                pairs.append(f"{preset} x0={list(x0)}: {_show(ra, key)} vs {_show(rb, key)}")
                short.append(f"{_show(ra, key)} vs {_show(rb, key)}")
                if a is None or b is None:
                    missing = True
                    continue
                if not (a < b):
                    worse.append(preset)
        ok = None if missing or not pairs else not worse
        out.append(Verdict("higher tracking accuracy than SPTESO-PTNSMC", f"section 4.1, {_where(rate, variant)}",
                           "holds if max |e1| over t >= T2 is smaller for PTESO-PTSMC in every run (both [T1,T2], both x0)",
                           _status(ok), "max |e1| after T2 [um], proposed vs SPTESO-PTNSMC: " + ("; ".join(pairs) or "no pair"),
                           "lower (Figure 5)", "; ".join(short) + " um",
                           steps.dependence(res, key) if rate == "continuous" else ""))
    return out


def _converged(r, strict: bool) -> bool | None:
    """The convergence rule of :mod:`.rules` on one run: in the band from the judged window's
    start and stationary.  None when the run is missing or failed, and, when ``strict``, when it
    is flagged for another reason (diverged, limit, sliding: :data:`.rules.NOT_CONVERGENCE`)."""
    if _m(r, "band", strict, ignore=("band", "stationary")) is None:
        return None
    return not any(k in (r.metrics.get("flags") or {}) for k in ("band", "stationary"))


def _judged(r) -> bool:
    """Whether ``r`` ran and has the rules' figures."""
    return r is not None and not r.error and "band" in r.metrics


def _convergence_text(r) -> str:
    m = r.metrics
    return (f"max |e1| from {_fmt(m['t_judged'])} s {_show(r, 'max_abs_e1_judged', ('band', 'stationary'))} um "
            f"(band {_fmt(m['band'])} um), halves {_fmt(m['max_abs_e1_first_half'])} / {_fmt(m['max_abs_e1_second_half'])} um")


CONVERGENCE_RULE = (f"holds if, in every run, max |e1| over the judged window (from T2 on) is within {100 * rules.BAND_FRACTION:g} % "
                    "of the reference amplitude and the maxima over the window's two halves agree within "
                    f"{100 * rules.STATIONARY_TOLERANCE:g} % (rules.py); without flagged runs, a run flagged for another reason "
                    "(diverged, command limit, sliding precondition) leaves it not evaluated")


def convergence_claim(res: Results, strict: bool = True) -> list[Verdict]:
    """Convergence by the prescribed time T2 whatever the initial state (proposed scheme), in
    section 4.1 and in the experiment, under the band and stationarity rules of :mod:`.rules`."""
    out = []
    for rate, variant in _settings(res):
        for preset in res.config.sim_presets:
            runs = [res.sim_run(OURS, preset, x0, rate, variant) for x0 in res.config.x0s]
            oks = [_converged(r, strict) for r in runs]
            parts = [f"x0={list(x0)}: {_convergence_text(r)}" for x0, r in zip(res.config.x0s, runs) if _judged(r)]
            ok = None if (not oks or None in oks) else all(oks)
            T2 = next((_fmt(r.metrics["T2"]) for r in runs if _judged(r) and "T2" in r.metrics), "-")
            out.append(Verdict("tracking error converges by the prescribed time T2, whatever the initial state",
                               f"section 4.1, {_where(rate, variant)}, {preset}", CONVERGENCE_RULE, _status(ok),
                               "; ".join(parts) or "no run", f"by T2 = {T2} s",
                               ", ".join(_fmt(r.metrics["max_abs_e1_judged"]) for r in runs if _judged(r)) + " um"))
    for variant in exp_variants(res.config):
        runs = [res.exp_run(OURS, sig, variant) for sig in res.config.signals]
        oks = [_converged(r, strict) for r in runs]
        parts = [f"{sig}: {_convergence_text(r)}" for sig, r in zip(res.config.signals, runs) if _judged(r)]
        ok = None if (not oks or None in oks) else all(oks)
        out.append(Verdict("prescribed-time convergence in the experiment", _exp_where(variant), CONVERGENCE_RULE,
                           _status(ok), "; ".join(parts) or "no run", "by T2 = 0.04 s",
                           ", ".join(_fmt(r.metrics["max_abs_e1_judged"]) for r in runs if _judged(r)) + " um"))
    return out


def smoothness_claims(res: Results, strict: bool = True) -> list[Verdict]:
    """Chattering-free u (section 4.1) and the smoothest, lowest-peak, lowest-RMS u (4.2)."""
    out = []
    for rate, variant in _settings(res):
        parts, oks, short = [], [], []
        for preset in res.config.sim_presets:
            for x0 in res.config.x0s:
                r = res.sim_run(OURS, preset, x0, rate, variant)
                f = _m(r, "u_sign_flip_fraction_after_T2", strict)
                if f is None:
                    oks.append(None)
                    continue
                oks.append(f < CHATTER_FLIP_FRACTION)
                tv = _m(r, "u_total_variation_after_T2", strict)
                rb = res.sim_run(SPTESO, preset, x0, rate, variant)
                short.append(_fmt(f))
                parts.append(f"{preset} x0={list(x0)}: sign-flip fraction {_fmt(f)}, TV(u) after T2 {_fmt(tv)} V"
                             + (f" (SPTESO-PTNSMC, for context: {_fmt(rb.metrics.get('u_total_variation_after_T2'))} V)"
                                if rb is not None and not rb.error else ""))
        ok = None if (not oks or None in oks) else all(oks)
        out.append(Verdict("the proposed control input is free of chattering", f"section 4.1, {_where(rate, variant)}",
                           f"holds if fewer than {CHATTER_FLIP_FRACTION:g} of the consecutive increments of u change sign after T2, in every run",
                           _status(ok), "; ".join(parts) or "no run", "chattering-free",
                           "sign-flip fraction " + ", ".join(short) if short else "-"))
    for variant in exp_variants(res.config):
        for key, what, paper in (("u_peak", "lowest peak |u|", "lowest (Figure 9)"), ("u_rms", "lowest RMS of u", "lowest (Figure 9)"),
                                 ("u_total_variation", "smoothest u (lowest total variation)", "smoothest (text)")):
            parts, oks, short = [], [], []
            for sig in res.config.signals:
                vals = {s: _m(res.exp_run(s, sig, variant), key, strict) for s in res.config.exp_schemes}
                if any(v is None for v in vals.values()) or len(vals) < 2:
                    oks.append(None)
                else:
                    oks.append(min(vals, key=lambda s: vals[s]) == OURS)
                parts.append(f"{sig}: " + ", ".join(f"{LABELS.get(s, s)} {_show(res.exp_run(s, sig, variant), key)}" for s in vals))
                short.append(f"{sig}: " + " / ".join(_show(res.exp_run(s, sig, variant), key) for s in vals))
            ok = None if (not oks or None in oks) else all(oks)
            out.append(Verdict(f"the proposed scheme gives the {what}", _exp_where(variant) + ", Figure 9",
                               "holds if the proposed scheme has the smallest value on every signal (needs all three schemes)",
                               _status(ok), "; ".join(parts) or "no run", paper,
                               "; ".join(short) + " (" + " / ".join(LABELS.get(s, s) for s in res.config.exp_schemes) + ")"))
    return out


def ordering_claims(res: Results, strict: bool = True) -> list[Verdict]:
    """Table 2: the proposed scheme best in MPTE, IAE, ITAE; FTESO-CSMC second."""
    out = []
    for variant in exp_variants(res.config):
        best_parts, best_oks, mid_oks = [], [], []
        for sig in res.config.signals:
            for key in ("mpte", "iae", "itae"):
                vals = {s: _m(res.exp_run(s, sig, variant), key, strict) for s in TABLE_2_ORDER}
                have_all = all(v is not None and math.isfinite(v) for v in vals.values())
                best_parts.append(f"{sig} {key.upper()}: " + ", ".join(f"{LABELS[s]} {_show(res.exp_run(s, sig, variant), key)}" for s in vals))
                if not have_all:
                    best_oks.append(None)
                    mid_oks.append(None)
                    continue
                best_oks.append(vals[OURS] < min(vals[FTESO], vals[SPTESO]))
                mid_oks.append(vals[FTESO] < vals[SPTESO])
        n = len(best_oks)
        where = _exp_where(variant)
        ok = None if (not best_oks or None in best_oks) else all(best_oks)
        ours = f"lowest in {sum(bool(o) for o in best_oks)} of {n}" if ok is not None else "-"
        out.append(Verdict("the proposed scheme has the lowest MPTE, IAE and ITAE on every signal (Table 2)", where,
                           f"holds if it is strictly lowest in all {n} (signal, figure) pairs",
                           _status(ok), "; ".join(best_parts), "lowest in all 9", ours))
        ok = None if (not mid_oks or None in mid_oks) else all(mid_oks)
        ours = f"FTESO-CSMC lower in {sum(bool(o) for o in mid_oks)} of {n}" if ok is not None else "-"
        out.append(Verdict("FTESO-CSMC is second, ahead of SPTESO-PTNSMC (Table 2)", where,
                           f"holds if FTESO-CSMC is lower than SPTESO-PTNSMC in all {n} (signal, figure) pairs",
                           _status(ok), "see the line above", "FTESO-CSMC lower in all 9", ours))
    return out


FLAG_NOTE = (" -- a run marked (flagged: ...) broke a rule of rules.py (diverged, command limit, convergence band, "
             "stationarity, sliding precondition): without flagged runs, a verdict resting on it is not evaluated")

#: The claims, in the order of the report.
CLAIMS = (ordering_claims, tracking_sim_claim, observer_claim, convergence_claim, smoothness_claims)


def all_verdicts(res: Results) -> list[Verdict]:
    """Every claim without flagged runs (``status``) and with them (``status_with_flagged``,
    ``ours_with_flagged``), in the order of the report."""
    out = [v for claim in CLAIMS for v in claim(res, True)]
    lax = [v for claim in CLAIMS for v in claim(res, False)]
    for v, w in zip(out, lax, strict=True):
        v.status_with_flagged, v.ours_with_flagged = w.status, w.ours
        if FLAG_MARK in v.evidence:
            v.evidence += FLAG_NOTE
    return out
