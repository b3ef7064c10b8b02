"""The report's opening, as data for ``templates/reports/reproduce/summary.md.j2`` and
``discretization.md.j2``: a short table (claim, the paper's figure, ours, verdict) and the
discretization every scheme runs with."""
from __future__ import annotations

from pt_codegen.reports.reproduce.claims import FAILS, HOLDS, Verdict
from pt_codegen.reports.reproduce.paper import LABELS
from pt_codegen.reports.reproduce.run import VARIANTS, Results


def cell(text: object) -> str:
    """Text safe inside a Markdown table cell (pipes escaped)."""
    return str(text).replace("|", "\\|")


def mark(status: str) -> str:
    """A verdict's status as a table shows it (holds and fails in bold)."""
    return {HOLDS: "**holds here**", FAILS: "**does not hold here**"}.get(status, status)


def _mark(status: str, depends: str) -> str:
    return mark(status) + (" (depends on h, see below)" if depends.startswith("DEPENDS") else "")


def summary(verdicts: list[Verdict]) -> dict:
    """One row per verdict (claim, where, the paper's figure, ours, the verdict without flagged
    runs, with them), and the claims whose continuous-time verdict depends on the integration step h."""
    rows = [[cell(v.claim), cell(v.setting), cell(v.paper), cell(v.ours if v.ours not in ("", "-") else v.ours_with_flagged),
             _mark(v.status, v.depends), mark(v.status_with_flagged)]
            for v in verdicts]
    return {"rows": rows, "depends": sorted({(v.claim, v.depends) for v in verdicts if v.depends})}


def discretizations(res: Results) -> list[dict]:
    """Which discretization and control law each scheme's sampled runs use, per variant (the
    fixed law's runs are shared with a variant whose design is the same: ``same_as_best``)."""
    seen, out = set(), []
    for r in list(res.sim) + list(res.exp):
        key = (r.scheme, getattr(r, "preset", "exp"), r.variant)
        if r.design is None or key in seen or getattr(r, "rate", "sampled") != "sampled":
            continue
        seen.add(key)
        d = r.design
        out.append({"label": LABELS.get(r.scheme, r.scheme), "preset": d.preset, "variant": VARIANTS[r.variant],
                    "discretization": d.discretization, "controller": d.controller,
                    "same_as_best": r.same_as_best})
    return out
