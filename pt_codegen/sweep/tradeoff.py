"""The implicit law's trade-off over its options (issue 18): d~ emulated or cancelled, the share
of the prediction miss cancelled (design.dtilde x design.miss_gain), each point judged on the
scoreboard's own cases (:mod:`.scoreboard`): nominal max|e1| after T2, the command applied one
sample later than planned, noise on y (sigma 1e-2 um, worst of the scoreboard's seeds).  It
shows where a target cannot be reached by these options and why: the plot ``tradeoff.png``.
"""
from __future__ import annotations

import io

from pt_codegen.design.design import Design
from pt_codegen.sweep.plan import Axis
from pt_codegen.sweep.scoreboard import SEEDS, Case, _x0_axes, run_points, worst

DTILDES = ("emulate", "cancel")
MISS_GAINS = (1.0, 0.75, 0.5, 0.35, 0.25)
SIGMA = 1e-2


def tradeoff_cases(design: Design) -> list[Case]:
    """One case per option pair: figures ``nominal``, ``late`` (max|e1| after T2 with the command
    one sample late), ``late_flip``, ``noise`` (max|e1| after T2 under noise) and ``noise_tv``."""
    out = []
    for dt in DTILDES:
        for g in MISS_GAINS:
            d = design.with_values(design__dtilde=dt, design__miss_gain=g)
            x0 = _x0_axes(d.get("scenario.x0"))
            nom = run_points(d, x0)[0]["figures"]
            late = run_points(d, x0, applied=d.delay + 1)[0]["figures"]
            noisy = worst([r for s in SEEDS for r in run_points(d, [Axis("sim.noise_std", (SIGMA,))], seed=s)])
            out.append(Case(f"tradeoff.{dt}.{g:g}", f"design.dtilde = {dt}, design.miss_gain = {g:g}",
                            {"nominal": nom["e1"], "late": late["e1"], "late_flip": late["flip"],
                             "noise": noisy["e1"], "noise_tv": noisy["tv"]}))
    return out


def plot(cases: list[Case]) -> bytes:
    """tradeoff.png: nominal error against the late-command error and against the noise error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for k, dt in enumerate(DTILDES):
        pts = [c for c in cases if c.id.startswith(f"tradeoff.{dt}.")]
        nom = [c.figures["nominal"] for c in pts]
        for a, key in zip(ax, ("late", "noise")):
            a.loglog(nom, [c.figures[key] for c in pts], "o-", color=f"C{k}", label=f"dtilde = {dt}")
            for c, x in zip(pts, nom):
                a.annotate(c.id.split(".", 2)[2], (x, c.figures[key]), fontsize=7, xytext=(3, 3),
                           textcoords="offset points")
    ax[0].set(xlabel="nominal max abs e1 after T2 [um]", ylabel="command one sample late: max abs e1 after T2 [um]",
              title="labels: design.miss_gain; chatter where the late flip fraction > 0.01")
    ax[1].set(xlabel="nominal max abs e1 after T2 [um]", ylabel=f"noise sigma = {SIGMA:g} um: max abs e1 after T2 [um]",
              title="noise passes into the position whatever the d~ handling")
    for a in ax:
        a.grid(True, lw=0.3, which="both")
        a.legend(fontsize=7)
        a.title.set_fontsize(8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
