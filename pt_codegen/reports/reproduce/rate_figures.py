"""The PNGs of the SPTESO-PTNSMC 20 Hz study (:mod:`.rate_study`): the stage's |d'| against the
observer's rate bound zeta3 and |d - d_hat| against k4 over time (Table 1 gains), and the
zeta3 x k4 scan (MPTE and the sliding precondition's violated share)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pt_codegen.codegen.outfolder import OutputFolder
from pt_codegen.sim import rules
from pt_codegen.reports.reproduce.figures import _save, plt
from pt_codegen.reports.reproduce.rate_study import Study


def series(st: Study, out: OutputFolder, fname: str) -> Path:
    """|d'| with zeta3, and |d - d_hat| with k4, over time (log scale); T1, T2 marked."""
    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, layout="constrained")
    t = st.t
    ax[0].semilogy(t, np.maximum(st.d_rate, 1.0), lw=0.4, color="tab:blue", label="abs(d') of the stage")
    ax[0].semilogy(t, np.maximum(st.dhat_rate, 1.0), lw=0.4, color="tab:orange", label="abs(d_hat') of the SPTESO")
    ax[0].axhline(st.zeta3, color="k", lw=1.0, ls="--", label=f"zeta3 = {st.zeta3:.3g} (rate bound after T1, alpha3 = 0)")
    ax[0].set(ylabel="um/s^3", title="SPTESO-PTNSMC, 20 Hz sine on the stage, Table 1 gains (dotted: T1, T2)")
    ax[1].semilogy(t, np.maximum(st.dtilde, 1.0), lw=0.4, color="tab:red", label="abs(d - d_hat)")
    ax[1].axhline(st.k4, color="k", lw=1.0, ls="--", label=f"k4 = {st.k4:.3g} (switching gain)")
    ax[1].set(ylabel="um/s^2", xlabel="t [s]")
    for a in ax:
        for tm in (st.base["t1"], st.base["t2"]):
            a.axvline(tm, color="0.5", lw=0.6, ls=":")
        a.grid(True, which="both", lw=0.3)
        a.legend(loc="lower right", fontsize=8)
    return _save(fig, out, fname)


def scan(st: Study, out: OutputFolder, fname: str) -> Path:
    """MPTE and the violated share against zeta3, one line per k4; flagged points hollow."""
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained")
    k4s = sorted({r["k4"] for r in st.scan})
    cmap = plt.get_cmap("viridis")
    for i, k4 in enumerate(k4s):
        rows = sorted((r for r in st.scan if r["k4"] == k4), key=lambda r: r["zeta3"])
        z = np.array([r["zeta3"] for r in rows])
        col = cmap(i / max(len(k4s) - 1, 1))
        for a, key in zip(ax, ("mpte", "sliding_violated_fraction")):
            v = np.array([r[key] for r in rows])
            a.plot(z, np.maximum(v, 1e-4), "-", color=col, lw=1.0, label=f"k4 = {k4:.3g}")
            ok = np.array([not r["flags"] and r["admissible"] for r in rows])
            a.plot(z[ok], np.maximum(v[ok], 1e-4), "o", color=col, ms=5)
            a.plot(z[~ok], np.maximum(v[~ok], 1e-4), "o", mfc="none", color=col, ms=5)
    ax[0].axhline(st.base["paper_mpte"], color="k", ls="--", lw=0.8, label="paper's MPTE (3.438 um)")
    ax[1].axhline(rules.SLIDING_FRACTION, color="k", ls="--", lw=0.8, label="rules.py limit (5 %)")
    for a, ylabel in zip(ax, ("MPTE, true error, t >= 0.2 s [um]", "share of judged samples with abs(d - d_hat) >= k4")):
        a.set_xscale("log")
        a.set_yscale("log")
        a.axvline(st.zeta3, color="0.5", ls=":", lw=0.8)
        a.set(xlabel="zeta3 [um/s^3] (dotted: Table 1)", ylabel=ylabel)
        a.grid(True, which="both", lw=0.3)
    ax[0].legend(fontsize=7)
    fig.suptitle("zeta3 x k4 scan on the stage (filled: admissible and not flagged by rules.py)", fontsize=10)
    return _save(fig, out, fname)
