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


#: The estimate and noise options of the noise panel: (design.estimate, design.noise_std stated?).
NOISE_OPTIONS = (("prior", False), ("prior", True), ("ramp", False), ("ramp", True))


def noise_tradeoff_cases(design: Design) -> list[Case]:
    """One case per (design.estimate, design.noise_std = SIGMA stated or not): figures
    ``nominal`` (no noise), ``noise`` (sigma = SIGMA, worst seed), ``noise_gain`` (noise /
    SIGMA) and ``noise_tv``; the stated filter only where it applies (velocity measured, delay 0)."""
    out = []
    for est, stated in NOISE_OPTIONS:
        if stated and (design.velocity != "measured" or design.delay):
            continue
        kw = {"design__estimate": est} | ({"design__noise_std": SIGMA} if stated else {})
        d = design.with_values(**kw)
        nom = run_points(d, _x0_axes(d.get("scenario.x0")))[0]["figures"]
        noisy = worst([r for s in SEEDS for r in run_points(d, [Axis("sim.noise_std", (SIGMA,))], seed=s)])
        tag = f"{est}.{'stated' if stated else 'unstated'}"
        out.append(Case(f"tradeoff.noise.{tag}", f"design.estimate = {est}, design.noise_std "
                        + (f"= {SIGMA:g} stated" if stated else "not stated"),
                        {"nominal": nom["e1"], "noise": noisy["e1"], "noise_gain": noisy["e1"] / SIGMA,
                         "noise_tv": noisy["tv"]}))
    return out


def plot(cases: list[Case]) -> bytes:
    """tradeoff.png: nominal error against the late-command error and against the noise error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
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
              title="design.noise_std not stated: noise passes into the position whatever the d~ handling")
    noise = [c for c in cases if c.id.startswith("tradeoff.noise.")]
    for k, c in enumerate(noise):
        ax[2].loglog([c.figures["nominal"]], [c.figures["noise_gain"]], "s", color=f"C{k + 2}",
                     label=c.id.split(".", 2)[2])
    ax[2].set(xlabel="nominal max abs e1 after T2 [um]",
              ylabel=f"noise gain: max abs e1 under sigma = {SIGMA:g} um, over sigma",
              title="design.estimate x design.noise_std (stated: the filtered position)")
    for a in ax:
        a.grid(True, lw=0.3, which="both")
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
        a.title.set_fontsize(8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()
