"""PNG figures in the manner of the paper's Figures 2 and 5-9 (matplotlib, Agg).

PNGs are written without a "Software" tag, so they carry no version string.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pt_codegen.codegen.outfolder import OutputFolder  # noqa: E402
from pt_codegen.model.signals import SIGNALS  # noqa: E402
from pt_codegen.model.stage import StageParams, open_loop_response  # noqa: E402
from pt_codegen.reports.reproduce.paper import LABELS, OURS  # noqa: E402
from pt_codegen.reports.reproduce.run import Results, flag_reason  # noqa: E402

COLORS = {OURS: "tab:red", "spteso_ptnsmc": "tab:blue", "fteso_csmc": "tab:green"}
_META = {"Software": None}


def _save(fig, out: OutputFolder, fname: str) -> Path:
    """Write ``fig`` as the PNG ``fname`` of ``out`` (through a temporary file)."""
    try:
        with out.open(fname, "wb") as fh:
            fig.savefig(fh, format="png", dpi=100, metadata=_META)
    finally:
        plt.close(fig)
    return out.path(fname)


def _label(scheme: str) -> str:
    return LABELS.get(scheme, scheme)


def _diverged(r) -> bool:
    return bool(r.metrics.get("diverged"))


def _mark(r) -> str:
    """The legend's mark of a flagged run (:func:`.run.flag_reason`)."""
    return " (diverged)" if _diverged(r) else (" (flagged)" if flag_reason(r) else "")


def _clip_to(axis, series: list[np.ndarray], symlog: bool = False) -> None:
    """Limit ``axis`` to the range of ``series`` (the runs that did not diverge), 5 % margin."""
    vals = [np.asarray(v)[np.isfinite(v)] for v in series]
    vals = [v for v in vals if v.size]
    if not vals:
        return
    lo, hi = min(float(v.min()) for v in vals), max(float(v.max()) for v in vals)
    pad = 0.05 * (hi - lo) if hi > lo else max(abs(hi), 1e-12)
    if symlog:
        lo, hi = (lo * 1.5 if lo < 0 else lo - pad), (hi * 1.5 if hi > 0 else hi + pad)
    else:
        lo, hi = lo - pad, hi + pad
    axis.set_ylim(lo, hi)


def stage_loops(params: StageParams, out: OutputFolder, fname: str) -> Path:
    """Figure 2 style: open-loop V -> x loops of the simulated stage at several frequencies."""
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for a, vmax in zip(ax, (12.0, 120.0)):
        for f in (1.0, 5.0, 20.0, 50.0):
            n = int(round(2.0 / f / params.Ts))
            t = np.arange(n) * params.Ts
            v = vmax / 2 * (1 - np.cos(2 * np.pi * f * t))
            r = open_loop_response(params, v)
            m = t >= 1.0 / f
            a.plot(r["V"][m], r["x1"][m], lw=1, label=f"{f:g} Hz")
        a.plot([0, vmax], [0, params.d_p * vmax], "k:", lw=0.8, label="nominal model, static")
        a.set(xlabel="stage voltage V [V]", ylabel="x1 [um]", title=f"0..{vmax:g} V sine")
        a.grid(True, lw=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Simulated stage: hysteresis loops (Bouc-Wen inside the nominal dynamics)")
    return _save(fig, out, fname)


def _mark_times(axes, times: dict[str, float]) -> None:
    """Vertical lines at T1 (dotted) and T2 (dashed), labelled at the top of each axis."""
    for a in axes:
        for name, t in times.items():
            if t is None or not np.isfinite(t):
                continue
            a.axvline(t, color="k", lw=0.7, ls=":" if name == "T1" else "--")
            a.annotate(name, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -10), textcoords="offset points", fontsize=7)


def _zoom(axis, traces: list[tuple[np.ndarray, np.ndarray]], t_hi: float) -> None:
    """The transient panel: x from 0 to ``t_hi``, y over every trace's values shown there."""
    axis.set_xlim(0.0, t_hi)
    _clip_to(axis, [np.asarray(v)[np.asarray(t) <= t_hi] for t, v in traces])


def _legend_below(fig, axes) -> None:
    """One legend for the figure, below the axes, so that no trace is hidden."""
    handles, labels, seen = [], [], set()
    for a in np.ravel(axes):
        for h, lab in zip(*a.get_legend_handles_labels()):
            if lab not in seen:
                seen.add(lab)
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=8)


_SIM_ROWS = ((lambda q: q.x1, "x1 [um]"), (lambda q: q.e1, "e1 [um]"), (lambda q: q.u, "u [V]"),
             (lambda q: q.dhat, "d, d_hat [um/s^2]"), (lambda q: q.d - q.dhat, "d - d_hat [um/s^2]"))
#: Rows of the whole-run panels whose y-range is set by the data after T1 or T2 (the transient,
#: orders of magnitude larger, is in the right-hand panel; the traces run on beyond the axes).
_SIM_STEADY = {1: "T2", 3: "T1", 4: "T1"}
_EXP_STEADY = {1: "T2", 3: "T1", 4: "T1", 5: "T1"}


def _steady_range(axis, traces: list[tuple[np.ndarray, np.ndarray]], t_from: float | None, label: str) -> None:
    """y-range of a whole-run panel from the values at t >= ``t_from``, said in the y label."""
    if t_from is None or not np.isfinite(t_from):
        return
    _clip_to(axis, [np.asarray(v)[np.asarray(t) >= t_from] for t, v in traces])
    axis.set_ylabel(axis.get_ylabel() + f"\n(y-range: t >= {label})")


def section41(res: Results, rate: str, preset: str, out: OutputFolder, fname: str) -> Path | None:
    """Figure 5 style: tracking, error, command, disturbance and its estimation error; per
    initial state the whole run and the transient (t <= max(T1, T2)), linear axes, one line per
    scheme (sampled: the fixed law), T1 and T2 marked."""
    x0s = res.config.x0s
    runs = [[r for r in res.sim if r.rate == rate and r.preset == preset and tuple(r.x0) == tuple(x0)
             and r.variant == "fixed" and r.run is not None] for x0 in x0s]
    if not any(runs):
        return None
    fig, ax = plt.subplots(5, 2 * len(x0s), figsize=(7 * len(x0s), 13), layout="constrained", squeeze=False)
    for j, (x0, col) in enumerate(zip(x0s, runs)):
        if not col:
            continue
        T1, T2 = col[0].metrics.get("T1", np.nan), col[0].metrics.get("T2", np.nan)
        t_hi = float(np.nanmax([T1, T2]))
        for r in col:
            lab = _label(r.scheme) + _mark(r)
            for i, (get, _) in enumerate(_SIM_ROWS):
                for k in (2 * j, 2 * j + 1):
                    ax[i, k].plot(r.run.t, get(r.run), color=COLORS.get(r.scheme), lw=0.9, label=lab if i != 3 else f"d_hat, {lab}")
        for k in (2 * j, 2 * j + 1):
            ax[0, k].plot(col[0].run.t, col[0].run.xd, "k--", lw=0.8, label="x_d")
            ax[3, k].plot(col[0].run.t, col[0].run.d, "k-.", lw=0.8, label="d")
            _mark_times(ax[:, k], {"T1": T1, "T2": T2})
            for i, (_, ylab) in enumerate(_SIM_ROWS):
                ax[i, k].set(ylabel=ylab)
                ax[i, k].grid(True, lw=0.3)
            ax[4, k].set(xlabel="t [s]")
        ax[0, 2 * j].set(title=f"{rate}, {preset}, x0 = {list(x0)}: whole run")
        ax[0, 2 * j + 1].set(title=f"x0 = {list(x0)}: transient, t <= {t_hi:g} s")
        ref = {0: col[0].run.xd, 3: col[0].run.d}
        for i, (get, _) in enumerate(_SIM_ROWS):
            traces = [(r.run.t, get(r.run)) for r in col] + ([(col[0].run.t, ref[i])] if i in ref else [])
            _zoom(ax[i, 2 * j + 1], traces, t_hi)
            if i in _SIM_STEADY:
                _steady_range(ax[i, 2 * j], traces, {"T1": T1, "T2": T2}[_SIM_STEADY[i]], _SIM_STEADY[i])
    fig.suptitle(f"Section 4.1 ({rate}): dotted T1, dashed T2")
    _legend_below(fig, ax)
    return _save(fig, out, fname)


_EXP_ROWS = ((lambda q: q.y, "y [um]"), (lambda q: q.e1, "y - x_d [um]"), (lambda q: q.u, "u [V] (x10 at the stage)"),
             (lambda q: q.y - q.xhat1, "y - xhat1 [um]"), (lambda q: q.dhat, "d_hat [um/s^2]"),
             (lambda q: q.d - q.dhat, "d - d_hat [um/s^2]\n(true d: simulation only)"))


def experiment(res: Results, signal: str, out: OutputFolder, fname: str) -> Path | None:
    """Figures 6-8 style: tracking, error, command, position estimation error, d_hat, and the
    disturbance estimation error that only a simulation can show; the whole run and the
    transient (t <= 1.5*T2), linear axes, every scheme's fixed law, T1 and T2 marked."""
    runs = [r for r in res.exp if r.signal == signal and r.variant == "fixed" and r.run is not None]
    if not runs:
        return None
    fig, ax = plt.subplots(len(_EXP_ROWS), 2, figsize=(14, 15), layout="constrained", squeeze=False)
    times = {}
    for name in ("T1", "T2"):
        try:
            times[name] = runs[0].design.param(name)
        except KeyError:
            times[name] = None
    t_hi = 1.5 * max(t for t in times.values() if t is not None) if any(times.values()) else 0.1
    for r in runs:
        lab = _label(r.scheme) + _mark(r)
        for i, (get, _) in enumerate(_EXP_ROWS):
            for k in (0, 1):
                ax[i, k].plot(r.run.t, get(r.run), color=COLORS.get(r.scheme), lw=0.6, label=lab)
    for k in (0, 1):
        ax[0, k].plot(runs[0].run.t, runs[0].run.xd, "k--", lw=0.8, label="x_d")
        _mark_times(ax[:, k], times)
        for i, (_, ylab) in enumerate(_EXP_ROWS):
            ax[i, k].set(ylabel=ylab)
            ax[i, k].grid(True, lw=0.3)
        ax[-1, k].set(xlabel="t [s]")
    for i, (get, _) in enumerate(_EXP_ROWS):
        traces = [(r.run.t, get(r.run)) for r in runs] + ([(runs[0].run.t, runs[0].run.xd)] if i == 0 else [])
        _zoom(ax[i, 1], traces, t_hi)
        if i in _EXP_STEADY:
            _steady_range(ax[i, 0], traces, times.get(_EXP_STEADY[i]), _EXP_STEADY[i])
    ax[0, 0].set(title=f"Experiment on the simulated stage: {SIGNALS[signal].title}, whole run")
    ax[0, 1].set(title=f"transient, t <= {t_hi:g} s (T1, T2 of the PTESO-PTSMC design)")
    _legend_below(fig, ax)
    return _save(fig, out, fname)


def u_peak_rms(res: Results, out: OutputFolder, fname: str) -> Path | None:
    """Figure 9 style: peak and RMS of u, per signal and scheme (fixed law); a scheme with a
    diverged run is left out (its figures would set the scale and mean nothing)."""
    sigs = list(res.config.signals)
    schemes = [s for s in res.config.exp_schemes
               if any(r.scheme == s and r.variant == "fixed" and r.run is not None for r in res.exp)
               and not any(r.scheme == s and r.variant == "fixed" and _diverged(r) for r in res.exp)]
    if not schemes:
        return None
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    width = 0.8 / len(schemes)
    x = np.arange(len(sigs))
    for i, s in enumerate(schemes):
        for a, key in zip(ax, ("u_peak", "u_rms")):
            vals = []
            for g in sigs:
                r = res.exp_run(s, g)
                vals.append(r.metrics.get(key, np.nan) if r is not None and not r.error else np.nan)
            a.bar(x + (i - (len(schemes) - 1) / 2) * width, vals, width, color=COLORS.get(s), label=_label(s))
    for a, title in zip(ax, ("peak |u| [V]", "RMS of u [V]")):
        a.set_xticks(x, [SIGNALS[g].title for g in sigs])
        a.set(title=title + " (fixed law)")
        a.grid(True, axis="y", lw=0.3)
    _legend_below(fig, ax)
    return _save(fig, out, fname)
