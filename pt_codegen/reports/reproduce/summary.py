"""The report's opening: a short table (claim, the paper's figure, ours, verdict) and the
discretization every scheme runs with."""
from __future__ import annotations

from pt_codegen.reports.reproduce.claims import FAILS, HOLDS, NOT_EVALUATED, Verdict
from pt_codegen.reports.reproduce.paper import LABELS
from pt_codegen.reports.reproduce.run import VARIANTS, Results


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def _mark(status: str) -> str:
    return {HOLDS: "**holds here**", FAILS: "**does not hold here**"}.get(status, status)


def summary_table(verdicts: list[Verdict]) -> list[str]:
    """One row per verdict: claim, where, the paper's figure, ours, verdict (and h-dependence)."""
    out = ["## Summary", "",
           f"Verdicts: *{HOLDS}*, *{FAILS}*, or *{NOT_EVALUATED}* (a run it needs is missing, failed or broken -- "
           "diverged, at a command limit, or lost the reference: no verdict rests on a broken run). Evidence and rules below.", "",
           "| claim | where | paper | ours | verdict |", "| --- | --- | --- | --- | --- |"]
    for v in verdicts:
        mark = _mark(v.status)
        if v.depends.startswith("DEPENDS"):
            mark += " (depends on h, see below)"
        out.append(f"| {_cell(v.claim)} | {_cell(v.setting)} | {_cell(v.paper)} | {_cell(v.ours)} | {mark} |")
    deps = sorted({(v.claim, v.depends) for v in verdicts if v.depends})
    if deps:
        out += ["", "Continuous-time comparisons with SPTESO-PTNSMC and the integration step h (the step table below):", ""]
        out += [f"- *{c}*: {d}." for c, d in deps]
    out.append("")
    return out


def discretization_lines(res: Results) -> list[str]:
    """Which discretization and control law each scheme's sampled runs use, per variant."""
    seen, out = set(), ["## How every scheme is discretized", "",
                        "Every sampled run is the generated C step at Ts, command held, plant integrated in between. Each "
                        "scheme runs with the toolchain's best discretization, and also with the paper's law as printed:", ""]
    for r in list(res.sim) + list(res.exp):
        if r.design is None or (r.scheme, getattr(r, "preset", "exp"), r.variant) in seen:
            continue
        if getattr(r, "rate", "sampled") != "sampled":
            continue
        seen.add((r.scheme, getattr(r, "preset", "exp"), r.variant))
        d = r.design
        same = " (the same design: the scheme has no other sampled law yet)" if r.same_as_best else ""
        out.append(f"- {LABELS.get(r.scheme, r.scheme)}, `{d.preset}`, {VARIANTS[r.variant]}: observer `{d.discretization}`, "
                   f"controller `{d.controller}`{same}.")
    out += ["", "`zoh` is the exact zero-order-hold observer of the nominal extended model (poles exp(lambda_i(t_k)*Ts)); "
            "for the SPTESO it holds until T1, and from T1 on the finite-time correction is taken at its implicit value with "
            "sign(xt1) as a projection (`pt_codegen/model/schemes/spteso_zoh.py`). `implicit` baseline controllers take the reaching "
            "law at the end of the sample with sign(s) as a projection (`pt_codegen/model/schemes/projection.py`, Acary & Brogliato "
            "2010), with the proposed law's d~ emulation (the last sample's prediction miss fed back, held to the switching "
            "gain's set) and e2 as the held sample's mean (docs/design.md, \"The baselines at 10 kHz\"). `rk4` is classical Runge-Kutta over the sample with y, v, u held.", ""]
    return out
