"""Render a :class:`~pt_codegen.analysis.conditions.model.Report` as a terminal table or as
Markdown with LaTeX (``sympy.latex``; the page's layout is ``templates/reports/conditions.md.j2``).
Output is deterministic: no dates, paths or versions."""
from __future__ import annotations

import textwrap

import sympy as sp

from pt_codegen.analysis.conditions.model import AGREES, DIFFERS, FAILS, HOLDS, UNCHECKED, Condition, Report
from pt_codegen.core.templates import render_template, templates_dir

_MARK = {HOLDS: "holds", FAILS: "FAILS", UNCHECKED: "cannot be checked", AGREES: "agrees", DIFFERS: "DIFFERS"}


def _groups(report: Report) -> list[tuple[str, list[Condition]]]:
    out: list[tuple[str, list[Condition]]] = []
    for r in report.rows:
        if not out or out[-1][0] != r.group:
            out.append((r.group, []))
        out[-1][1].append(r)
    return out


def _verdict(report: Report) -> str:
    if report.failing:
        return f"FAILS: {len(report.failing)} checkable condition(s) fail: " + ", ".join(r.key for r in report.failing)
    extra = f" ({len(report.unchecked)} cannot be checked without simulation)" if report.unchecked else ""
    return "every checkable condition holds" + extra


def _status(r: Condition) -> str:
    s = _MARK[r.status]
    return s if r.gating or r.kind == "derivation" else f"{s} (info)"


def text(report: Report, width: int = 110) -> str:
    """A terminal table: status, condition, symbolic form, numbers."""
    lines = [f"{report.design_name}: gain conditions ({report.scheme}, preset {report.preset})",
             "  " + ", ".join(f"{k} = {v}" for k, v in report.settings)]
    if report.observations:
        lines.append("  simulations: " + "; ".join(report.observations))
    wrap = lambda s, ind: textwrap.wrap(s, width=width, initial_indent=ind, subsequent_indent=ind) or [ind]  # noqa: E731
    for group, rows in _groups(report):
        lines += ["", group, "-" * len(group)]
        for r in rows:
            lines.append(f"  [{_status(r):<17}] {r.title}  ({r.source})")
            if r.symbolic is not None:
                lines += wrap(sp.sstr(r.symbolic), " " * 22)
            if r.values:
                lines += wrap("; ".join(f"{k} = {v}" for k, v in r.values), " " * 22)
            if r.note:
                lines += wrap(r.note, " " * 22)
    lines += ["", "Result: " + _verdict(report)]
    return "\n".join(lines) + "\n"


def _md_escape(s: str) -> str:
    return " ".join(s.split()).replace("|", r"\|").replace("*", r"\*").replace("_", r"\_")


def _md_row(r: Condition) -> list[str]:
    """One row of a group's table: status (bold when it fails or differs), the condition and
    its source, the LaTeX form, the values, the notes."""
    form = f"${sp.latex(r.symbolic)}$" if r.symbolic is not None else ""
    status = _status(r)
    return [f"**{status}**" if r.status in (FAILS, DIFFERS) else status,
            f"{_md_escape(r.title)} ({_md_escape(r.source)})", form.replace("|", r"\vert "),
            "<br>".join(f"{_md_escape(k)} = {_md_escape(v)}" for k, v in r.values), _md_escape(r.note)]


def markdown_context(report: Report) -> dict:
    """What ``templates/reports/conditions.md.j2`` shows: the settings, the verdict and one
    table of rows per group, every cell escaped for Markdown."""
    return {"name": report.design_name, "scheme": report.scheme, "preset": report.preset,
            "settings": [(k, _md_escape(v)) for k, v in report.settings],
            "sources": _md_escape(", ".join(report.sources)),
            "observations": [_md_escape(label) for label in report.observations], "verdict": _verdict(report),
            "groups": [(group, [_md_row(r) for r in rows]) for group, rows in _groups(report)]}


def markdown(report: Report) -> str:
    """Markdown with LaTeX math; one table per group (``templates/reports/conditions.md.j2``)."""
    page = render_template(templates_dir("reports"), "conditions.md.j2", **markdown_context(report))
    return page.rstrip() + "\n"
