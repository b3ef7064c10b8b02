"""What ``tune`` writes: the tuned design file (TOML), its report and the convergence PNG.

Every name starts with the design file's stem ``<scheme>_<preset>``, so the three schemes' runs
of a comparison share one folder (``reproduce --tuned DIR`` reads them there) and a second run of
one scheme replaces only its own files.

The design file holds every key whose value differs from the preset (the tuned gains, and what
``--design-file`` and the options changed), so ``pt-codegen generate DESIGN --preset P
--design-file <scheme>_<preset>.toml`` loads the tuned design (the name ``reproduce --tuned DIR``
reads, :mod:`pt_codegen.reports.reproduce.tuned`).  It names no path, date or timing: a given
seed and budget give the same bytes.
"""
from __future__ import annotations

import io
import json
import math

from pt_codegen.design.design import Design, changed_values
from pt_codegen.tune.search import Result, Trial
from pt_codegen.tune.space import Dimension

SECTIONS = ("design", "plant", "observer", "controller", "limits", "evaluation", "scenario")
#: The tuned design file's name, for a design of ``scheme`` and ``preset``.
DESIGN_FILE = "{scheme}_{preset}.toml"
#: The other outputs, after the same stem: the report, the convergence plot, the scoreboard's folder.
REPORT = "{stem}.md"
HISTORY_PNG = "{stem}_convergence.png"
SCOREBOARD_DIR = "{stem}_scoreboard"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(str(v))


def design_file_name(design: Design) -> str:
    """The tuned design file's name: ``<scheme>_<preset>.toml``."""
    return DESIGN_FILE.format(scheme=design.scheme, preset=design.preset)


def output_name(template: str, design: Design) -> str:
    """REPORT, HISTORY_PNG or SCOREBOARD_DIR for ``design``: after the design file's stem."""
    return template.format(stem=design_file_name(design).removesuffix(".toml"))


def design_file(design: Design, header: list[str]) -> str:
    """The TOML text of ``design``'s keys that differ from its preset, ``header`` as comments."""
    changed = changed_values(design)
    lines = [f"# {h}" for h in header]
    sections = sorted({k.split(".", 1)[0] for k in changed}, key=lambda s: (SECTIONS.index(s) if s in SECTIONS else 99, s))
    for section in sections:
        lines += ["", f"[{section}]"]
        lines += [f"{k.split('.', 1)[1]} = {_toml_value(v)}" for k, v in changed.items() if k.startswith(section + ".")]
    return "\n".join(lines) + "\n"


def convergence_png(result: Result, start_score: float) -> bytes:
    """Every feasible candidate's J and the best so far, against the candidate number."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = result.history()
    fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
    xs = [h[0] for h in hist if math.isfinite(h[1])]
    ax.semilogy(xs, [h[1] for h in hist if math.isfinite(h[1])], ".", color="C0", ms=4, label="feasible candidate")
    bad = [h[0] for h in hist if not math.isfinite(h[1])]
    if bad:
        ax.plot(bad, [min((h[2] for h in hist if math.isfinite(h[2])), default=1.0)] * len(bad), "x", color="C3",
                ms=4, label="infeasible (not simulated)")
    ax.semilogy([h[0] for h in hist if math.isfinite(h[2])], [h[2] for h in hist if math.isfinite(h[2])], "-",
                color="k", lw=1.2, label="best so far")
    if math.isfinite(start_score):
        ax.axhline(start_score, color="C2", ls="--", lw=0.9, label="start (given gains)")
    ax.set(xlabel="candidate", ylabel="J [um]", title="tune: objective per candidate")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _g(v: float) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.4g}"


def gains_table(dims: list[Dimension], start: Trial, best: Trial | None) -> list[str]:
    lines = ["| key | start | tuned | searched range |", "|---|---|---|---|"]
    for d in dims:
        tuned = _g(best.values[d.key]) if best else "n/a"
        lines.append(f"| `{d.key}` | {_g(d.start)} | {tuned} | {_g(d.lo)} .. {_g(d.hi)} (log) |")
    return lines


def cases_table(start: Trial, best: Trial | None) -> list[str]:
    cols = ("e1", "tv", "sat", "sliding_violated_fraction", "rules")
    heads = ("e1 [um]", "TV(u) [V]", "sat", "sliding share", "rules")
    lines = ["| case | " + " | ".join(f"{w} {h}" for w in ("start", "tuned") for h in heads) + " |",
             "|---|" + "---|" * (2 * len(cols))]
    ids = list((best or start).figures or start.figures)
    for c in ids:
        a = start.figures.get(c, {})
        b = best.figures.get(c, {}) if best else {}
        lines.append(f"| {c} | " + " | ".join(_g(x.get(k, math.nan)) for x in (a, b) for k in cols) + " |")
    return lines


def conditions_table(start: Trial, best: Trial | None) -> list[str]:
    keys = list(dict.fromkeys([*start.verdict.statuses, *(best.verdict.statuses if best else {})]))
    lines = ["| condition row | start | tuned |", "|---|---|---|"]
    for k in keys:
        lines.append(f"| `{k}` | {start.verdict.statuses.get(k, 'not evaluated')} | "
                     f"{best.verdict.statuses.get(k, 'not evaluated') if best else 'n/a'} |")
    return lines
