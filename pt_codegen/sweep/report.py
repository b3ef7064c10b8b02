"""DIR/summary.md and the PNGs of a sweep: what the runs showed beside what each gain condition
predicted, with each condition's boundary drawn over the runs.

The totals are accumulated chunk by chunk (:class:`Totals`), so the summary never needs every row
in memory; the plots read only the columns they draw from results.parquet.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pt_codegen.analysis.conditions.model import fmt
from pt_codegen.sweep.outcome import CHATTER_FLIP
from pt_codegen.sweep.rows import NO_ERROR, ran
from pt_codegen.sweep.worker import Context

_VERDICT = {True: "holds", False: "fails", None: "cannot be checked"}
#: The medians in summary.md are exact up to this many runs, else those of a uniform sample of it.
RESERVOIR = 100000


@dataclass
class _Tally:
    runs: int = 0
    chatter: int = 0
    diverged: int = 0
    bad: int = 0
    e1_max: float = 0.0
    e1: list = field(default_factory=list)  # a uniform sample (reservoir) of at most RESERVOIR values, for the median
    seen: int = 0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def add(self, chat: np.ndarray, div: np.ndarray, bad: np.ndarray, e1: np.ndarray) -> None:
        self.runs += len(chat)
        self.chatter += int(np.sum(chat))
        self.diverged += int(np.sum(div))
        self.bad += int(np.sum(bad))
        fin = e1[np.isfinite(e1)]
        if fin.size:
            self.e1_max = max(self.e1_max, float(np.max(fin)))
        for x in fin.tolist():  # reservoir sampling (Algorithm R), seeded: the same summary every time
            self.seen += 1
            if len(self.e1) < RESERVOIR:
                self.e1.append(x)
            else:
                j = int(self.rng.integers(self.seen))
                if j < RESERVOIR:
                    self.e1[j] = x


class Totals:
    """Running counts: all runs, and per condition and verdict."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx
        self.all = _Tally()
        self.errors = 0
        self.by: dict[str, dict[object, _Tally]] = {}

    def add(self, part: dict) -> None:
        c = part["columns"]
        ok = np.array([ran(e) for e in c["error"]], dtype=bool)
        self.errors += int(np.sum(~ok))
        flip = np.asarray(c["flip_fraction_after_T2"], dtype=float)
        chat, div = flip > CHATTER_FLIP, np.asarray(c["diverged"], dtype=bool)
        bad, e1 = np.asarray(c["bad_status_samples"]) > 0, np.asarray(c["max_e1_after_T2"], dtype=float)
        self.all.add(chat[ok], div[ok], bad[ok], e1[ok])
        for k in c:
            if k.startswith("holds:"):
                v = np.array(c[k], dtype=object)
                for verdict in (True, False, None):
                    sel = ok & np.array([x is None if verdict is None else (x is not None and bool(x) == verdict) for x in v],
                                        dtype=bool)
                    if sel.any():
                        self.by.setdefault(k[6:], {}).setdefault(verdict, _Tally()).add(chat[sel], div[sel], bad[sel], e1[sel])


def _axes_text(ctx: Context) -> list[str]:
    lines = ["| key | class | values |", "|---|---|---|"]
    for a in ctx.plan.axes:
        if ctx.plan.samples is not None and a.is_range:
            vals = f"{'log-' if a.log else ''}uniform in [{fmt(a.lo)}, {fmt(a.hi)}]"
        else:
            vals = ", ".join(fmt(v) if isinstance(v, float) else str(v) for v in a.values)
        lines.append(f"| `{a.key}` | {ctx.classes[a.key]} | {vals} |")
    return lines


def _tally_row(label: str, t: _Tally) -> str:
    med = fmt(float(np.median(t.e1))) if t.e1 else "-"
    return f"| {label} | {t.runs} | {t.chatter} | {t.diverged} | {t.bad} | {med} | {fmt(t.e1_max)} |"


def driver_peak_mb() -> float:
    """The driver process's peak resident memory so far [MB] (getrusage's ru_maxrss, KiB on Linux)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _workers(res) -> str:
    """The live worker count: at the start, and at the end when it changed (a worker died)."""
    end = getattr(res, "workers_end", -1)
    return str(res.workers) if end < 0 or end == res.workers else f"{res.workers} (at the end: {end})"


def summary_text(ctx: Context, res, totals: Totals, conditions, plots: list[str], argv: list[str],
                 units: dict[str, str] | None = None) -> str:
    """The Markdown of summary.md (``conditions``: the :class:`Verdicts` of the base design, or None;
    ``units``: column -> unit)."""
    units = units or {}
    b = ctx.base
    kind = f"Monte Carlo, {ctx.plan.samples} samples, seed {ctx.plan.seed}" if ctx.plan.samples else "full grid"
    head = ["| runs | chattering | diverged | bad status | median max e1 after T2 [um] | max [um] |",
            "|---|---|---|---|---|---|"]
    ran = getattr(res, "ran", res.finished)
    rate = ran / res.wall_s if res.wall_s > 0 else 0.0
    lines = [f"# Sweep of {b.name} ({b.scheme}, preset {b.preset})", ""]
    if argv:
        lines += [f"Command: `pt-codegen {' '.join(argv)}`", ""]
    lines += [f"{kind}: {res.finished} of {res.total} runs present; " + (f"{ran} of them " if ran != res.finished else "")
              + f"run by this invocation in {res.wall_s:.1f} s wall time on "
              f"{_workers(res)} Dask worker(s) ({rate:.0f} runs/s; CPU: workers {res.worker_cpu_s:.1f} s, driver {res.driver_cpu_s:.1f} s; driver peak memory "
              f"{driver_peak_mb():.0f} MB)"
              + (" -- **interrupted** (Ctrl-C); the finished runs are kept." if res.interrupted else "."), "",
              f"Design: Ts = {b.Ts:g} s, discretization {b.discretization}, controller {b.controller}, velocity "
              f"{b.velocity}; {len(ctx.builds)} build(s) of the batch simulator, {ctx.substeps} RK4 sub-steps per "
              "sample. " + ("True plant: the simulated stage of pt_codegen/model/stage.py (--plant stage: hysteresis, "
                            "clipped amplifier, noisy quantized sensor). " if ctx.plant == "stage" else "") + ("Plant keys change the controller's model too (--retune)." if ctx.retune else
                            "Plant keys change the true plant only: the controller keeps its model."), "",
              *_axes_text(ctx), "", "## What the runs showed", "",
              f"A run chatters when more than {CHATTER_FLIP:g} of its command increments after T2 alternate in sign.", "",
              *head, _tally_row("", totals.all).replace("|  | ", "| ", 1)]
    failed = getattr(res, "failed_runs", 0)
    if failed:
        lines += ["", f"**{failed} run(s) failed** on the Dask workers after retries (their `error` column says why; "
                  "`--resume` runs them again)."]
    if totals.errors > failed:
        lines += ["", f"{totals.errors - failed} run(s) had values the design refuses (see the `error` column)."]
    if conditions is not None and totals.by:
        lines += ["", "## Gain conditions against the runs", "",
                  "Each condition (pt_codegen.analysis.conditions, the rows that can gate) is evaluated on each run's "
                  "controller design" + (": every checkable row." if ctx.conditions == "all" else
                                         ": the rows in closed form (a relation between design numbers), from that "
                                         "relation" + (", and the gain-dependent rows of pt_codegen/sweep/gainrows.py, "
                                                       "each computed for the run on the step it runs."
                                                       if conditions.gain is not None else ".")), ""]
        if conditions.left_out:
            lines += ["Rows of the report not evaluated per run, and why:", "",
                      *[f"- `{k}`: {why}" for k, why in conditions.left_out.items()], ""]
        titles = {r.key: r for r in conditions.rows}
        for key, per in totals.by.items():
            r = titles.get(key)
            lines += [f"### `{key}`", ""]
            if r is not None:
                lines += [r.title + (f": `{r.symbolic}`" if r.symbolic is not None else ""), ""]
            lines += ["| verdict " + head[0], "|---" + head[1]]
            lines += [_tally_row(_VERDICT[v], per[v]) for v in (True, False, None) if v in per]
            lines.append("")
    if plots:
        lines += ["## Plots", ""] + [f"![{p}]({p})" for p in plots]
    lines += ["", "Files: `results.csv`, `results.parquet`: one row per run with the swept keys, the metrics, "
              "`holds:<condition>` (True: holds, False: fails, empty: cannot be checked) and `error` (a string: "
              f"`{NO_ERROR}` when the run ran, else why not). Units (also in results.parquet's field metadata, key `unit`):", "",
              "| column | unit |", "|---|---|", *[f"| `{k}` | {v or '-'} |" for k, v in units.items()]]
    return "\n".join(lines) + "\n"


def write_report(ctx: Context, out, res, totals: Totals, plots: bool = True,
                 argv: list[str] | None = None, units: dict[str, str] | None = None) -> list[str]:
    """summary.md and (unless ``plots`` is False) the PNGs into the output folder ``out``
    (:class:`pt_codegen.codegen.outfolder.OutputFolder`), from the totals and results.parquet;
    the names of the files written."""
    from pt_codegen.sweep.plots import draw
    from pt_codegen.sweep.store import write

    conditions = ctx.verdicts
    names = draw(ctx, out, conditions) if plots and res.finished else []
    write(out, "summary.md", summary_text(ctx, res, totals, conditions, names, argv or [], units).encode("utf-8"))
    return names
