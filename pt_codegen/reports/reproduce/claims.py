"""The paper's claims, each checked against the runs with a rule stated before the numbers.

A verdict is "holds here", "does not hold here" or "not evaluated" (a run it needs is missing,
failed or broken -- diverged, at a command limit, or lost the reference, :data:`.run.LIMIT_FRACTION`
-- so no verdict rests on a broken run).  The rules are fixed here; nothing in
them depends on the outcome.  Sampled claims are checked for every law of ``config.variants``
(the toolchain's best sampled law and the paper's law as printed); continuous-time comparisons
of the proposed scheme with SPTESO-PTNSMC say whether they change with the integration step h
(:mod:`.steps`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pt_codegen.reports.reproduce.paper import FTESO, LABELS, OURS, SECTION_41_IMPROVEMENT, SPTESO, TABLE_2_ORDER
from pt_codegen.reports.reproduce import steps
from pt_codegen.reports.reproduce.run import SETTLE_FACTOR, STEADY_SPAN, Results, broken_reason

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


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a" if x is None else str(x)
    return f"{x:.3g}"


def _status(ok: bool | None) -> str:
    return NOT_EVALUATED if ok is None else (HOLDS if ok else FAILS)


def _m(r, key):
    """A run's figure for a rule: None (the verdict is not evaluated) when the run is missing,
    failed, or broken (:func:`.run.broken_reason`): a verdict never rests on a broken run."""
    if r is None or r.error or key not in r.metrics or broken_reason(r):
        return None
    return r.metrics[key]


#: How the evidence marks a figure of a broken run (the tests look for it).
BROKEN_MARK = "(broken: "


def _show(r, key) -> str:
    """A run's figure for the evidence, marked with why when the run is broken."""
    if r is None or r.error or key not in r.metrics:
        return "failed" if (r is not None and r.error) else "n/a"
    txt = _fmt(r.metrics[key])
    why = broken_reason(r)
    if why:
        txt += f" {BROKEN_MARK}{why})"
    return txt


def _where(rate: str, variant: str) -> str:
    return rate if rate == "continuous" else f"{rate}, {'best law' if variant == 'best' else 'law as printed'}"


def _settings(res: Results):
    """(rate, variant) pairs of the section 4.1 claims: continuous once, sampled per variant."""
    for rate in res.config.rates:
        for variant in (res.config.variants if rate == "sampled" else ("best",)):
            yield rate, variant


def observer_claim(res: Results) -> list[Verdict]:
    """Section 4.1: PTESO's max |d - d_hat| after T1 is 17.9 % lower than SPTESO's."""
    out = []
    key = "max_abs_dtilde_after_T1"
    for rate, variant in _settings(res):
        for preset in res.config.sim_presets:
            for x0 in res.config.x0s:
                ra, rb = res.sim_run(OURS, preset, x0, rate, variant), res.sim_run(SPTESO, preset, x0, rate, variant)
                a, b = _m(ra, key), _m(rb, key)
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


def tracking_sim_claim(res: Results) -> list[Verdict]:
    """Section 4.1: higher tracking accuracy than SPTESO-PTNSMC."""
    out = []
    key = "max_abs_e1_after_T2"
    for rate, variant in _settings(res):
        pairs, worse, short = [], [], []
        missing = False
        for preset in res.config.sim_presets:
            for x0 in res.config.x0s:
                ra, rb = res.sim_run(OURS, preset, x0, rate, variant), res.sim_run(SPTESO, preset, x0, rate, variant)
                a, b = _m(ra, key), _m(rb, key)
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


def convergence_claim(res: Results) -> list[Verdict]:
    """Convergence by the prescribed time T2 whatever the initial state (proposed scheme)."""
    out = []
    for rate, variant in _settings(res):
        for preset in res.config.sim_presets:
            parts, oks, levels, short = [], [], [], []
            for x0 in res.config.x0s:
                r = res.sim_run(OURS, preset, x0, rate, variant)
                ts, T2 = _m(r, "settle_time"), _m(r, "T2")
                after = _m(r, "max_abs_e1_after_T2")
                if ts is None:
                    oks.append(None)
                    continue
                dt = r.design.Ts if rate == "sampled" else 0.0
                oks.append(ts <= T2 + dt + 1e-12)
                levels.append(after)
                parts.append(f"x0={list(x0)}: settled at {_fmt(ts)} s (T2 = {_fmt(T2)} s), max |e1| after T2 {_fmt(after)} um, steady level {_fmt(_m(r, 'steady_level'))} um")
                short.append(f"{_fmt(ts)} s")
            ok = None if (not oks or None in oks) else all(oks)
            if ok is not None and len(levels) > 1 and min(levels) > 0:
                same = max(levels) / min(levels) <= SETTLE_FACTOR
                parts.append(f"ratio of the max |e1| after T2 between initial states {max(levels) / min(levels):.3g}")
                ok = ok and same
            T2txt = _fmt(res.sim_run(OURS, preset, res.config.x0s[0], rate, variant).metrics.get("T2")) if parts else "-"
            out.append(Verdict("tracking error converges by the prescribed time T2, whatever the initial state",
                               f"section 4.1, {_where(rate, variant)}, {preset}",
                               f"holds if, for every x0, |e1| stays within {SETTLE_FACTOR:g}x its steady level (max |e1| over the last {STEADY_SPAN:g} s) from T2 on, "
                               f"and the max |e1| after T2 differs by at most {SETTLE_FACTOR:g}x between the initial states",
                               _status(ok), "; ".join(parts) or "no run", f"by T2 = {T2txt} s",
                               "settled at " + ", ".join(short) if short else "-"))
    for variant in res.config.variants:
        parts, oks, short = [], [], []
        for sig in res.config.signals:
            r = res.exp_run(OURS, sig, variant)
            ts = _m(r, "settle_time")
            if ts is None:
                oks.append(None)
                continue
            T2 = r.design.param("T2")
            oks.append(ts <= T2 + r.design.Ts + 1e-12)
            parts.append(f"{sig}: settled at {_fmt(ts)} s (T2 = {_fmt(T2)} s), steady level {_fmt(_m(r, 'steady_level'))} um")
            short.append(f"{_fmt(ts)} s")
        ok = None if (not oks or None in oks) else all(oks)
        out.append(Verdict("prescribed-time convergence in the experiment", f"experiment (simulated stage), {_where('', variant)[2:]}",
                           f"holds if the measured |e1| stays within {SETTLE_FACTOR:g}x its steady level (max over the last 0.2 s) from T2 = 0.04 s on, for every signal",
                           _status(ok), "; ".join(parts) or "no run", "by T2 = 0.04 s", "settled at " + ", ".join(short) if short else "-"))
    return out


def smoothness_claims(res: Results) -> list[Verdict]:
    """Chattering-free u (section 4.1) and the smoothest, lowest-peak, lowest-RMS u (4.2)."""
    out = []
    for rate, variant in _settings(res):
        parts, oks, short = [], [], []
        for preset in res.config.sim_presets:
            for x0 in res.config.x0s:
                r = res.sim_run(OURS, preset, x0, rate, variant)
                f = _m(r, "u_sign_flip_fraction_after_T2")
                if f is None:
                    oks.append(None)
                    continue
                oks.append(f < CHATTER_FLIP_FRACTION)
                tv = _m(r, "u_total_variation_after_T2")
                rb = res.sim_run(SPTESO, preset, x0, rate, variant)
                short.append(_fmt(f))
                parts.append(f"{preset} x0={list(x0)}: sign-flip fraction {_fmt(f)}, TV(u) after T2 {_fmt(tv)} V"
                             + (f" (SPTESO-PTNSMC {_show(rb, 'u_total_variation_after_T2')} V)" if rb is not None and not rb.error else ""))
        ok = None if (not oks or None in oks) else all(oks)
        out.append(Verdict("the proposed control input is free of chattering", f"section 4.1, {_where(rate, variant)}",
                           f"holds if fewer than {CHATTER_FLIP_FRACTION:g} of the consecutive increments of u change sign after T2, in every run",
                           _status(ok), "; ".join(parts) or "no run", "chattering-free",
                           "sign-flip fraction " + ", ".join(short) if short else "-"))
    for variant in res.config.variants:
        for key, what, paper in (("u_peak", "lowest peak |u|", "lowest (Figure 9)"), ("u_rms", "lowest RMS of u", "lowest (Figure 9)"),
                                 ("u_total_variation", "smoothest u (lowest total variation)", "smoothest (text)")):
            parts, oks, short = [], [], []
            for sig in res.config.signals:
                vals = {s: _m(res.exp_run(s, sig, variant), key) for s in res.config.exp_schemes}
                if any(v is None for v in vals.values()) or len(vals) < 2:
                    oks.append(None)
                else:
                    oks.append(min(vals, key=lambda s: vals[s]) == OURS)
                parts.append(f"{sig}: " + ", ".join(f"{LABELS.get(s, s)} {_show(res.exp_run(s, sig, variant), key)}" for s in vals))
                short.append(f"{sig}: " + " / ".join(_show(res.exp_run(s, sig, variant), key) for s in vals))
            ok = None if (not oks or None in oks) else all(oks)
            out.append(Verdict(f"the proposed scheme gives the {what}", f"experiment (simulated stage), Figure 9, {_where('', variant)[2:]}",
                               "holds if the proposed scheme has the smallest value on every signal (needs all three schemes)",
                               _status(ok), "; ".join(parts) or "no run", paper,
                               "; ".join(short) + " (" + " / ".join(LABELS.get(s, s) for s in res.config.exp_schemes) + ")"))
    return out


def ordering_claims(res: Results) -> list[Verdict]:
    """Table 2: the proposed scheme best in MPTE, IAE, ITAE; FTESO-CSMC second."""
    out = []
    for variant in res.config.variants:
        best_parts, best_oks, mid_oks = [], [], []
        for sig in res.config.signals:
            for key in ("mpte", "iae", "itae"):
                vals = {s: _m(res.exp_run(s, sig, variant), key) for s in TABLE_2_ORDER}
                have_all = all(v is not None and math.isfinite(v) for v in vals.values())
                best_parts.append(f"{sig} {key.upper()}: " + ", ".join(f"{LABELS[s]} {_show(res.exp_run(s, sig, variant), key)}" for s in vals))
                if not have_all:
                    best_oks.append(None)
                    mid_oks.append(None)
                    continue
                best_oks.append(vals[OURS] < min(vals[FTESO], vals[SPTESO]))
                mid_oks.append(vals[FTESO] < vals[SPTESO])
        n = len(best_oks)
        where = f"experiment (simulated stage), {_where('', variant)[2:]}"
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


BROKEN_NOTE = (" -- a run marked (broken: ...) diverged, sat at a command limit or lost the reference: its figures measure "
               "the failure, not the law, so a verdict resting on it is not evaluated")


def all_verdicts(res: Results) -> list[Verdict]:
    """Every claim, in the order of the report."""
    out = ordering_claims(res) + tracking_sim_claim(res) + observer_claim(res) + convergence_claim(res) + smoothness_claims(res)
    for v in out:
        if BROKEN_MARK in v.evidence:
            v.evidence += BROKEN_NOTE
    return out
