"""The robustness scoreboard's targets, verdicts, table, plots and output folder.

:data:`TARGETS` are issue 18's "must show" bounds, by preset of ``pteso_ptsmc`` (another design or
preset has rows without targets).  A row passes when every target of it holds; a non-finite
figure never holds.  ``pt-codegen robustness`` writes ``robustness.md``, ``scoreboard.json`` and
the PNGs through :func:`pt_codegen.codegen.outfolder.output_folder` (a folder that is new, empty
or pt-codegen's own; anything else is refused, nothing is overwritten).

:mod:`pt_codegen.reports.robustness` (``make robustness``) writes docs/robustness.md from the
``scoreboard.json`` of each preset's folder.
"""
from __future__ import annotations

import io
import json
import math
from pathlib import Path


MARK = "pt-codegen robustness"
JSON_NAME = "scoreboard.json"
MD_NAME = "robustness.md"
#: (figure, "<=" or ">=", bound) per case id, per preset of pteso_ptsmc (issue 18's table).
_SIM_A_NOMINAL = (("e1", "<=", 5.0e-5), ("e1_inner", "<=", 5.0e-5), ("flip", "<=", 0.01), ("tv", "<=", 5.0))
TARGETS: dict[str, dict[str, tuple]] = {
    "sim-a": {
        "nominal.x0": _SIM_A_NOMINAL, "nominal.x20": _SIM_A_NOMINAL,
        "grid27": (("e1", "<=", 1.0e-3), ("flip", "<=", 0.01), ("peak", "<=", 10.0)),
        "scan.b0.low": (("boundary", "<=", 0.5),), "scan.b0.high": (("boundary", ">=", 1.45),),
        "scan.a0.low": (("boundary", "<=", 0.5),), "scan.a0.high": (("boundary", ">=", 2.0),),
        "noise.0.001": (("e1", "<=", 1.0e-3), ("tv", "<=", 6.0)),
        "noise.0.01": (("e1", "<=", 6.0e-3), ("tv", "<=", 12.0)),
        "delay.planned1": (("e1", "<=", 1.5e-3), ("flip", "<=", 0.01)),
        # the default law with its command one sample off the planned delay, either way: never
        # runs away (issue 18's row "actual delay one sample off the planned one")
        "delay.d0_applied1": (("e1", "<=", 10.0),),
        "delay.d1_applied0": (("e1", "<=", 10.0),), "delay.d1_applied2": (("e1", "<=", 10.0),),
        "prediction.b0.high": (("rel_error", "<=", 0.02),),
        # the unplanned one-sample delay: an offered law that tolerates it (issue 18's row)
        "offered.delay_tolerant": (("e1", "<=", 5.0e-3), ("flip", "<=", 0.01)),
    },
    "exp": {"nominal.x0": (("e1", "<=", 5.0e-3), ("flip", "<=", 0.01)),
            "prediction.b0.high": (("rel_error", "<=", 0.02),)},
}
LABELS = {"e1": "max abs e1 after T2 [um]", "e1_inner": "same, inside the samples [um]", "flip": "flip fraction",
          "tv": "TV(u) after T2 [V]", "peak": "peak abs e1 [um]", "bad": "bad-status samples", "boundary": "last factor that holds",
          "fails_at": "first factor that fails", "predicted": "predicted", "observed": "observed",
          "rel_error": "relative error", "late": "late", "early": "early", "nominal": "nominal max abs e1",
          "late_flip": "its flip fraction", "noise": "max abs e1 under noise", "noise_tv": "its TV(u)",
          "noise_gain": "noise gain (max abs e1 under noise / sigma)"}


def _holds(value: float, op: str, bound: float) -> bool:
    return math.isfinite(value) and (value <= bound if op == "<=" else value >= bound)


def rows(cases: list, scheme: str, preset: str) -> list[dict]:
    """One row per case: its figures, its targets and their verdicts, pass (None: no target)."""
    targets = TARGETS.get(preset, {}) if scheme == "pteso_ptsmc" else {}
    out = []
    for c in cases:
        tg = [{"figure": f, "op": op, "bound": b, "holds": _holds(c.figures.get(f, math.nan), op, b)}
              for f, op, b in targets.get(c.id, ())]
        out.append({"id": c.id, "case": c.label, "figures": {k: _num(v) for k, v in c.figures.items()},
                    "targets": tg, "pass": all(t["holds"] for t in tg) if tg else None, "note": c.note})
    return out


def _num(v: float):
    """A figure for JSON (no NaN there): finite as is, else the string 'nan' or 'inf'."""
    return float(v) if math.isfinite(v) else ("nan" if math.isnan(v) else "inf")


def _g(v, digits: int = 3) -> str:
    return v if isinstance(v, str) else f"{v:.{digits}g}"


def table(rows_: list[dict]) -> list[str]:
    """The markdown table: one line per row, figures shown, targets with their verdicts."""
    lines = ["| id | case | figures | target | verdict |", "|---|---|---|---|---|"]
    for r in rows_:
        f = r["figures"]
        figs = "; ".join(f"{LABELS[k]} {_g(f[k], 4 if k in ('boundary', 'fails_at', 'predicted', 'observed') else 3)}" for k in LABELS
                         if k in f and not (f[k] == "nan" or (k == "bad" and f[k] == 0.0)))
        if r["figures"].get("diverged") == 1.0:
            figs += "; diverged"
        tg = "; ".join(f"{t['figure']} {t['op']} {t['bound']:g}" for t in r["targets"]) or "-"
        verdict = "-" if r["pass"] is None else ("pass" if r["pass"] else "FAIL: " + ", ".join(
            t["figure"] for t in r["targets"] if not t["holds"]))
        note = f" ({r['note']})" if r["note"] else ""
        lines.append(f"| `{r['id']}` | {r['case']}{note} | {figs or '-'} | {tg} | {verdict} |")
    return lines


def document(meta: dict, rows_: list[dict]) -> str:
    """scoreboard.json's text (sorted keys: byte-identical from run to run)."""
    return json.dumps({"generated_by": MARK, **meta, "rows": rows_}, indent=1, sort_keys=True) + "\n"


def page(meta: dict, rows_: list[dict], images: list[str], prefix: str = "", level: int = 1) -> str:
    """The markdown page of one scoreboard; ``prefix``: the PNGs' folder relative to the page."""
    passed = sum(r["pass"] is True for r in rows_)
    judged = sum(r["pass"] is not None for r in rows_)
    h = "#" * level
    lines = [f"{h} Robustness scoreboard: {meta['design']} ({meta['preset']})", "",
             f"Law: `design.controller = {meta['controller']}`, `design.delay = {meta['delay']}`, Ts = "
             f"{meta['Ts']:g} s; {passed} of {judged} rows with a target pass.", "", *table(rows_), ""]
    lines += [f"![{Path(p).stem}]({prefix}{p})" for p in images]
    return "\n".join(lines) + "\n"


def plots(cases: list) -> dict[str, bytes]:
    """scans.png (figures over the b0 and a0 scans, observed boundaries) and noise.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {c.id: c for c in cases}
    out = {}
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), constrained_layout=True)
    for col, key in enumerate(("b0", "a0")):
        runs = by[f"scan.{key}.low"].runs
        x = [r["factor"] for r in runs]
        ax[0, col].loglog(x, [r["figures"]["e1"] for r in runs], ".-", lw=0.8)
        ax[1, col].semilogx(x, [r["figures"]["flip"] for r in runs], ".-", lw=0.8)
        for side in ("low", "high"):
            b = by[f"scan.{key}.{side}"].figures["boundary"]
            pred = by.get(f"prediction.{key}.{side}")
            for a in ax[:, col]:
                a.axvline(b, color="k", ls="--", lw=0.8)
                if pred is not None and math.isfinite(pred.figures["predicted"]):
                    a.axvline(pred.figures["predicted"], color="C3", ls=":", lw=1.2)
        ax[0, col].set(title=f"true {key} / model {key} (black dashed: observed boundaries or the scan's ends; red "
                             "dotted: predicted, rho = 1)", ylabel="max abs e1 after T2 [um]")
        ax[0, col].title.set_fontsize(8)
        ax[1, col].set(xlabel="factor", ylabel="flip fraction after T2")
    for a in ax.flat:
        a.grid(True, lw=0.3)
    out["scans.png"] = _png(fig, plt)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for c in cases:
        if c.id.startswith("noise."):
            sig = [r["point"]["sim.noise_std"] for r in c.runs]
            unstated = c.id.endswith(".unstated")
            style = dict(marker="x" if unstated else "o", ls="none", color="C1" if unstated else "C0",
                         label="design.noise_std not stated" if unstated else "the law built for the stated sigma")
            ax[0].loglog(sig, [r["figures"]["e1"] for r in c.runs], **style)
            ax[1].loglog(sig, [r["figures"]["tv"] for r in c.runs], **style)
    ax[0].set(xlabel="sigma on y [um]", ylabel="max abs e1 after T2 (true position) [um]", title="noise: every seed")
    ax[1].set(xlabel="sigma on y [um]", ylabel="TV(u) after T2 [V]")
    for a in ax:
        a.grid(True, lw=0.3)
        handles, labels = a.get_legend_handles_labels()
        keep = dict(zip(labels, handles))
        if keep:
            a.legend(keep.values(), keep.keys(), fontsize=7)
    out["noise.png"] = _png(fig, plt)
    return out


def _png(fig, plt) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()

