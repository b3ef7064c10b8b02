"""The sweep's PNGs: what the runs showed, with each condition's predicted boundary drawn over it.

* ``heatmap_<metric>.png`` (a grid over two or more numeric keys): the metric's mean over the
  other keys on the first two keys' grid;
* ``profile.png`` (a grid over one numeric key): the metrics against the key;
* ``scatter.png``: every run (up to 20000 drawn) in the plane of the first two numeric keys
  (or the first key against max |e1|), coloured by the flip fraction;
* ``deployed_b0.png`` (or ``_a0``): with a listed true b0 (a0) and a run-time gain of the
  implicit law, the runs that chattered or diverged against the boundary predicted from the
  generated step (:mod:`.plots_deployed`).

A condition whose symbolic form is a relation between design numbers (such as
Ts*(k0*k1 + k2)/(k0*mu2) < 2) has its boundary drawn exactly (lhs = rhs on a fine mesh, the
keys not plotted at the base design's values); any other condition's boundary is where its
verdict over the runs changes (the 0.5 level of its mean verdict).
"""
from __future__ import annotations


import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from pt_codegen.sweep.outcome import bare_values, evaluate_relation  # noqa: E402
from pt_codegen.sweep.plan import TRUE_PLANT  # noqa: E402

_STYLES = ["-", "--", ":", "-."]
_COLORS = ["red", "white", "cyan", "orange", "magenta", "lime"]


def _bare(key: str, retune: bool) -> str | None:
    """The design number a key sets, as the conditions name it (None: the controller never sees it)."""
    if key in TRUE_PLANT and not retune:
        return None
    if key.startswith(("sim.", "scenario.x0.")):
        return None
    return key.split(".", 1)[1]


def _mesh(axis, n: int = 200) -> np.ndarray:
    lo, hi = min(axis.values), max(axis.values)
    if axis.lo is not None:
        lo, hi = axis.lo, axis.hi
    if lo == hi:
        return np.array([lo])
    return np.geomspace(lo, hi, n) if axis.log and lo > 0 else np.linspace(lo, hi, n)


def _closed_forms(ctx, conditions, keys: list[str]) -> dict:
    """key -> relation, for the closed-form conditions that depend on one of ``keys``."""
    if conditions is None:
        return {}
    base = bare_values(ctx.base)
    names = {_bare(k, ctx.retune) for k in keys} - {None}
    out = {}
    for key, rel in conditions.closed_forms().items():
        syms = {s.name for s in rel.free_symbols}
        if syms <= set(base) and syms & names:
            out[key] = rel
    return out


def _boundaries_2d(ax, ctx, conditions, xa, ya, df=None) -> list:
    """Draw every condition's boundary in the (xa, ya) plane; the legend handles."""
    handles = []
    forms = _closed_forms(ctx, conditions, [xa.key, ya.key])
    base = bare_values(ctx.base)
    X, Y = np.meshgrid(_mesh(xa), _mesh(ya))
    for i, (key, rel) in enumerate(forms.items()):
        vals = {k: np.full(X.shape, v) for k, v in base.items()}
        for a, grid in ((xa, X), (ya, Y)):
            b = _bare(a.key, ctx.retune)
            if b is not None:
                vals[b] = grid
        Z = evaluate_relation(rel, vals)
        if np.nanmin(Z) < 0 < np.nanmax(Z):
            ax.contour(X, Y, Z, levels=[0.0], colors=_COLORS[i % len(_COLORS)], linestyles=_STYLES[i % 4], linewidths=2)
            handles.append(plt.Line2D([], [], color=_COLORS[i % len(_COLORS)], ls=_STYLES[i % 4], lw=2,
                                      label=f"{key}: {rel.lhs} = {rel.rhs}"))
    if df is None or conditions is None:
        return handles
    for i, key in enumerate(conditions.keys):
        col = "holds:" + key
        if key in forms or col not in df:
            continue
        v = df[col].astype("float")
        if not (v.min() < 0.5 < v.max()):
            continue
        piv = df.assign(_v=v).pivot_table(index=ya.key, columns=xa.key, values="_v", aggfunc="mean")
        c = _COLORS[(i + 2) % len(_COLORS)]
        ax.contour(piv.columns.values, piv.index.values, piv.values, levels=[0.5], colors=c, linestyles="--", linewidths=2)
        handles.append(plt.Line2D([], [], color=c, ls="--", lw=2, label=f"{key}: verdict changes"))
    return handles


def _scale(ax, xa, ya=None) -> None:
    if xa.log:
        ax.set_xscale("log")
    if ya is not None and ya.log:
        ax.set_yscale("log")


def heatmap(ctx, conditions, df, xa, ya, metric: str, out) -> str:
    piv = df.pivot_table(index=ya.key, columns=xa.key, values=metric, aggfunc="median")
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    data = piv.values.astype(float)
    norm = matplotlib.colors.LogNorm() if metric.startswith("max_") and np.nanmin(data) > 0 else None
    m = ax.pcolormesh(piv.columns.values, piv.index.values, data, shading="nearest", cmap="viridis", norm=norm)
    fig.colorbar(m, ax=ax, label=metric + (" (median over the other keys)" if len(ctx.plan.axes) > 2 else ""))
    _scale(ax, xa, ya)
    handles = _boundaries_2d(ax, ctx, conditions, xa, ya, df)
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, framealpha=0.9)
    ax.set_xlabel(xa.key)
    ax.set_ylabel(ya.key)
    ax.set_title(f"{ctx.base.name}: {metric}")
    name = f"heatmap_{metric}.png"
    _save(fig, out, name)
    plt.close(fig)
    return name


def _boundaries_1d(ax, ctx, conditions, xa, df) -> None:
    forms = _closed_forms(ctx, conditions, [xa.key])
    base = bare_values(ctx.base)
    x = _mesh(xa, 2000)
    for i, (key, rel) in enumerate(forms.items()):
        vals = {k: np.full(x.shape, v) for k, v in base.items()}
        vals[_bare(xa.key, ctx.retune)] = x
        z = evaluate_relation(rel, vals)
        for j in np.nonzero(np.diff(np.sign(z)) != 0)[0]:
            ax.axvline(x[j], color="red", ls=_STYLES[i % 4], label=f"{key}: {rel.lhs} = {rel.rhs}")
    for key in (conditions.keys if conditions is not None else ()):
        col = "holds:" + key
        if key in forms or col not in df:
            continue
        g = df.groupby(xa.key)[col].mean().astype(float)
        for j in np.nonzero(np.diff((g.values > 0.5).astype(int)) != 0)[0]:
            xs = g.index.values[j:j + 2]
            mid = float(np.sqrt(xs[0] * xs[1]) if xa.log else xs.mean())
            ax.axvline(mid, color="orange", ls="--", label=f"{key}: verdict changes")


def profile(ctx, conditions, df, xa, out) -> str:
    fig, axs = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for ax, metric in zip(axs, ("flip_fraction_after_T2", "max_e1_after_T2")):
        ax.plot(df[xa.key], df[metric], "o", ms=4)
        _boundaries_1d(ax, ctx, conditions, xa, df)
        ax.set_ylabel(metric)
        if metric.startswith("max_") and (df[metric] > 0).all():
            ax.set_yscale("log")
        _scale(ax, xa)
    h, lab = axs[0].get_legend_handles_labels()
    if h:
        uniq = dict(zip(lab, h))
        axs[0].legend(uniq.values(), uniq.keys(), fontsize=7)
    axs[-1].set_xlabel(xa.key)
    axs[0].set_title(f"{ctx.base.name}: what the runs showed, and the predicted boundaries")
    _save(fig, out, "profile.png")
    plt.close(fig)
    return "profile.png"


def scatter(ctx, conditions, df, xa, ya, out) -> str:
    d = df.iloc[:: max(1, len(df) // 20000)]
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    y = d[ya.key] if ya is not None else d["max_e1_after_T2"]
    m = ax.scatter(d[xa.key], y, c=d["flip_fraction_after_T2"], s=8, cmap="viridis", vmin=0, vmax=1)
    div = d["diverged"].astype(bool)
    if div.any():
        ax.scatter(d[xa.key][div], y[div], marker="x", c="red", s=14, label="diverged")
    fig.colorbar(m, ax=ax, label="flip_fraction_after_T2")
    _scale(ax, xa, ya)
    handles = _boundaries_2d(ax, ctx, conditions, xa, ya) if ya is not None else []
    if ya is None:
        _boundaries_1d(ax, ctx, conditions, xa, df)
        ax.set_yscale("log") if (y > 0).all() else None
    h, lab = ax.get_legend_handles_labels()
    if handles or h:
        ax.legend(handles=handles + h, loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7)
    ax.set_xlabel(xa.key)
    ax.set_ylabel(ya.key if ya is not None else "max_e1_after_T2")
    ax.set_title(f"{ctx.base.name}: {len(df)} runs")
    _save(fig, out, "scatter.png")
    plt.close(fig)
    return "scatter.png"


def _save(fig, out, name: str) -> None:
    """``fig`` as PNG ``name`` of the output folder ``out`` (through a temporary file)."""
    with out.temp_path(name) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})


def draw(ctx, out, conditions) -> list[str]:
    """Every PNG this sweep supports, into the output folder ``out``
    (:class:`pt_codegen.codegen.outfolder.OutputFolder`); their file names."""
    numeric = [a for a in ctx.plan.axes if all(isinstance(v, float) for v in a.values)]
    if not numeric:
        return []
    xa, ya = numeric[0], (numeric[1] if len(numeric) > 1 else None)
    from pt_codegen.sweep import plots_deployed

    cols = [a.key for a in numeric[:2]] + ["flip_fraction_after_T2", "max_e1_after_T2", "diverged"]
    deployed = plots_deployed.applicable(ctx)
    if deployed is not None:
        cols += [a.key for a in deployed[:2] if a is not None and a.key not in cols] + [deployed[2]]
    if conditions is not None:
        cols += ["holds:" + k for k in conditions.keys]
    df = pq.read_table(out.root / "results.parquet", columns=list(dict.fromkeys(cols))).to_pandas()
    names = []
    if deployed is not None:
        names.append(plots_deployed.draw(ctx, df, out, _save))
    if ctx.plan.samples is None and ya is not None:
        names += [heatmap(ctx, conditions, df, xa, ya, m, out) for m in ("flip_fraction_after_T2", "max_e1_after_T2")]
    elif ctx.plan.samples is None:
        names.append(profile(ctx, conditions, df, xa, out))
    names.append(scatter(ctx, conditions, df, xa, ya, out))
    return names
