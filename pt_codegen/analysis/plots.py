"""Figures in the manner of the paper's Figure 5: tracking, error, command, disturbance."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pt_codegen.model.schemes import get_scheme  # noqa: E402


def plot_runs(runs, design, path, title: str | None = None, fmt: str | None = None):
    """Four panels: x1 and xd; e1; u; d and d_hat (with d - d_hat).  ``path`` is a file name
    or a binary file object (then ``fmt`` names the image format)."""
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for r in runs:
        ax[0, 0].plot(r.t, r.x1, label=r.label)
        ax[0, 1].plot(r.t, r.e1, label=r.label)
        ax[1, 0].plot(r.t, r.u, label=r.label)
        ax[1, 1].plot(r.t, r.d - r.dhat, label=f"d - d_hat, {r.label}")
    ax[0, 0].plot(runs[0].t, runs[0].xd, "k--", lw=1, label="x_d")
    ax[1, 1].plot(runs[0].t, runs[0].d, "k--", lw=1, label="d")
    for T in get_scheme(design.scheme).metric_times(design):
        for a in ax.flat:
            a.axvline(T, color="grey", lw=0.6, ls=":")
    ax[0, 0].set(ylabel="x1 [um]", title="tracking")
    ax[0, 1].set(ylabel="e1 [um]", title="tracking error", yscale="symlog", )
    ax[0, 1].set_yscale("symlog", linthresh=1e-3)
    ax[1, 0].set(ylabel="u [V]", xlabel="t [s]", title="command")
    ax[1, 1].set(ylabel="[um/s^2]", xlabel="t [s]", title="disturbance and estimation error")
    ax[1, 1].set_yscale("symlog", linthresh=1e4)
    for a in ax.flat:
        a.grid(True, lw=0.3)
        a.legend(fontsize=7)
    fig.suptitle(title or f"{design.name}")
    if isinstance(path, (str, Path)):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, format=fmt)
    plt.close(fig)
    return path


__all__ = ["plot_runs", "np"]
