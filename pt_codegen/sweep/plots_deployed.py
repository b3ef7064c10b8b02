"""``deployed_<a0|b0>.png``: where the runs chattered or diverged against the true plant's b0 (or
a0) and a gain, with the boundary predicted from the generated step drawn over it.

The prediction is :func:`pt_codegen.analysis.conditions.margins.factor_interval`: the factors of
the true b0 (a0) from 1 down and up where the spectral radius of the loop as deployed (the
linearised step the runs run, :class:`pt_codegen.sweep.gainrows.GainRows`, the exact ZOH of the
true plant, the planned delay) reaches 1, computed at each gain value of the plot (a1 the
model's).  The observation is the share of runs whose command alternated after T2 (a flip
fraction above :data:`ALTERNATING`: the loop past rho = 1 settles into a sample-rate limit cycle,
flip fraction 0.99 to 1, while sensor noise of up to 0.01 um alone gave at most 0.81 on sim-a),
that lost the reference (max |e1| after T2 above :data:`LOST_UM`) or diverged, per cell of the
gain and the factor (the other keys pooled), one panel per value of a second listed gain.
"""
from __future__ import annotations

import numpy as np

from pt_codegen.sweep.plan import design_overrides

#: At most this many panels (values of the second gain) and gain points of the prediction.
MAX_PANELS, MESH = 4, 12
#: A run past the boundary: its command alternates (flip fraction after T2 above this), or its
#: max |e1| after T2 exceeds LOST_UM [um], or it diverged.
ALTERNATING, LOST_UM = 0.9, 1.0


def _discrete(ctx, axis) -> bool:
    return ctx.plan.samples is None or not axis.is_range


def _gain_points(ctx, axis) -> np.ndarray:
    if _discrete(ctx, axis):
        return np.array(sorted(set(axis.values)), dtype=float)
    return np.geomspace(axis.lo, axis.hi, MESH) if axis.log else np.linspace(axis.lo, axis.hi, MESH)


def _cells(ctx, axis, x: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The plot's x cell of each run: its value, or the nearest prediction point of a range."""
    if _discrete(ctx, axis):
        return x
    where = np.log(x) if axis.log else x
    grid = np.log(points) if axis.log else points
    return points[np.abs(where[:, None] - grid[None, :]).argmin(axis=1)]


def _predicted(ctx, rows, xa, second, sv, name: str, points: np.ndarray) -> np.ndarray:
    """(lower, upper) predicted factor of the true ``name`` at each gain point."""
    from pt_codegen.analysis.conditions.margins import factor_interval, step_linearization

    out = []
    for x in points:
        point = {xa.key: float(x)} | ({second.key: sv} if second is not None else {})
        design = ctx.base.with_values(**design_overrides(point, ctx.base, ctx.retune))
        out.append(factor_interval(step_linearization(design, rows.step((), design)), name))
    return np.array(out, dtype=float)


def applicable(ctx):
    """(gain axis, second gain axis or None, plant key) when the plot applies, else None."""
    from pt_codegen.sweep import gainrows

    if ctx.retune or ctx.plant != "model" or len(ctx.builds) != 1 or gainrows.TRUE_PLANT not in gainrows.applies(ctx.base):
        return None
    ykey = next((k for k in ("plant.b0", "plant.a0") if k in ctx.plan.keys), None)
    gains = [a for a in ctx.plan.axes if ctx.classes[a.key] == "param" and all(isinstance(v, float) for v in a.values)]
    if ykey is None or not gains or not _discrete(ctx, next(a for a in ctx.plan.axes if a.key == ykey)):
        return None
    second = next((a for a in gains[1:] if _discrete(ctx, a) and len(set(a.values)) <= MAX_PANELS), None)
    return gains[0], second, ykey


def draw(ctx, df, out, save) -> str | None:
    """The PNG (``save(fig, out, name)`` writes it), or None when the sweep has no true-plant key
    with listed values and run-time gain of the implicit law of pteso_ptsmc."""
    import matplotlib.pyplot as plt

    from pt_codegen.sweep import gainrows

    got = applicable(ctx)
    if got is None:
        return None
    xa, second, ykey = got
    name = ykey.split(".")[1]
    rows = gainrows.GainRows({(): ctx.base})
    points = _gain_points(ctx, xa)
    values = sorted(set(second.values)) if second is not None else [None]
    fig, axs = plt.subplots(1, len(values), figsize=(4.2 * len(values) + 1.5, 4.6), sharey=True, squeeze=False)
    bad = ((df["flip_fraction_after_T2"] > ALTERNATING) | (df["max_e1_after_T2"] > LOST_UM)
           | df["diverged"].astype(bool)).astype(float)
    factor = df[ykey] / ctx.base.param(name)
    for ax, sv in zip(axs[0], values):
        sel = np.ones(len(df), dtype=bool) if sv is None else (df[second.key] == sv).to_numpy()
        cells = _cells(ctx, xa, df[xa.key].to_numpy()[sel], points)
        piv = np.stack([cells, factor.to_numpy()[sel], bad.to_numpy()[sel]], axis=1)
        xs, ys = np.unique(piv[:, 0]), np.unique(piv[:, 1])
        grid = np.full((ys.size, xs.size), np.nan)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                m = (piv[:, 0] == x) & (piv[:, 1] == y)
                grid[i, j] = piv[m, 2].mean() if m.any() else np.nan
        mesh = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="magma", vmin=0, vmax=1)
        pred = _predicted(ctx, rows, xa, second, sv, name, points)
        for k, style in ((0, "--"), (1, "-")):
            finite = np.isfinite(pred[:, k]) & (pred[:, k] > 0)
            if finite.any():
                ax.plot(points[finite], pred[finite, k], "c" + style, lw=2,
                        label=f"predicted rho = 1 ({'below' if k == 0 else 'above'} the model)")
        ax.set_ylim(min(ys.min(), 1.0) * 0.95, max(ys.max(), 1.0) * 1.05)
        if xa.log or (points.min() > 0 and points.max() / points.min() > 30):
            ax.set_xscale("log")
        ax.set_xlabel(xa.key)
        ax.set_title(f"{second.key} = {sv:g}" if sv is not None else ctx.base.name, fontsize=9)
    axs[0][0].set_ylabel(f"true {name} / model {name}")
    axs[0][0].legend(fontsize=7, loc="lower left")
    fig.colorbar(mesh, ax=list(axs[0]), label=f"share of runs alternating (flip > {ALTERNATING:g}), lost (e1 > {LOST_UM:g} um) or diverged")
    fig.suptitle(f"{ctx.base.name}: observed (colour) and predicted from the generated step (margins.py)", fontsize=9)
    fname = f"deployed_{name}.png"
    save(fig, out, fname)
    plt.close(fig)
    return fname
