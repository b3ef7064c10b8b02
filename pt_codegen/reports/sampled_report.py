"""docs/sampled.md: the sampled-data law, its conditions, its figures and plots, from the code.

``python -m pt_codegen.reports.sampled_report docs/sampled.md`` (``make sampled``) derives the law's
forms (SymPy), evaluates its conditions, runs the closed loops (the generated C at Ts driving the
continuous plant under zero-order hold; the continuous design as reference) and writes the page
and its PNG plots (docs/sampled/*.png).  Every number on the page is computed here.
"""
from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402

from pt_codegen.sim import metrics  # noqa: E402
from pt_codegen.analysis.conditions.implicit import GAIN_BAND, implicit_loop  # noqa: E402
from pt_codegen.design.design import load_design  # noqa: E402
from pt_codegen.model.schemes import pteso_ptsmc as scheme  # noqa: E402
from pt_codegen.model.schemes import sampled_law  # noqa: E402
from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled  # noqa: E402

LAWS = ("explicit", "implicit")


def figures(run, design) -> dict[str, float]:
    """Issue 8's figures of one run: max|e1| after T2, flip fraction and TV of u after T2,
    max|d - d_hat| after T1, peak |e1|, |e1(T2)|."""
    T1, T2 = design.param("T1"), design.param("T2")
    after = run.t >= T2 - 1e-12
    u = run.u[after]
    if run.label.startswith("continuous"):  # resample the fine grid at Ts for the u figures
        u = u[:: max(1, int(round(design.Ts / (run.t[1] - run.t[0]))))]
    return {"e1": metrics.max_after(run.t, run.e1, T2), "flip": metrics.sign_flip_fraction(u),
            "tv": metrics.total_variation(u), "dtilde": metrics.max_after(run.t, run.d - run.dhat, T1),
            "peak": float(np.max(np.abs(run.e1))), "e1_T2": float(abs(run.e1[np.argmax(after)]))}


def _g(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "non-finite"


def cases():
    """(label, design, x0) of the comparison table."""
    a, e = load_design("pteso_ptsmc", "sim-a"), load_design("pteso_ptsmc", "exp")
    return [("sim-a", a, (5.0, 0.0)), ("sim-a", a, (20.0, 0.0)), ("exp", e, (0.0, 0.0)),
            ("sim-a, delay 1", a.with_values(design__delay="1"), (5.0, 0.0))]


def comparison(plot_dir: Path) -> list[str]:
    """The table of continuous / explicit / implicit runs and the plots of u and e1."""
    lines = ["| case | x(0) | law | max abs e1 after T2 [um] | flip fraction of u increments after T2 | "
             "TV of u after T2 [V] | max abs d - d_hat after T1 | peak abs e1 [um] |", "|---|---|---|---|---|---|---|---|"]
    for label, d, x0 in cases():
        runs = {"continuous": simulate_continuous(d, x0)} if "delay" not in label else {}
        for law in LAWS:
            runs[law] = simulate_sampled(d.with_values(design__controller=law), x0)
        for name, r in runs.items():
            f = figures(r, d)
            lines.append(f"| {label} | [{x0[0]:g}, {x0[1]:g}] | {name} | {_g(f['e1'])} | {f['flip']:.4f} | {_g(f['tv'])} | "
                         f"{_g(f['dtilde'])} | {_g(f['peak'])} |")
        if x0[0] != 20.0:
            stem = label.replace(", ", "_").replace(" ", "_")
            plot_u_e1(runs, d, plot_dir / f"{stem}.png", f"{label}, x(0) = [{x0[0]:g}, {x0[1]:g}]")
    return lines


def plot_u_e1(runs: dict, design, path: Path, title: str) -> None:
    """u and e1 over time (whole run, and after T2), one line per law."""
    fig, ax = plt.subplots(2, 2, figsize=(11, 6.5), constrained_layout=True)
    T2 = design.param("T2")
    for name, r in runs.items():
        after = r.t >= T2
        ax[0, 0].plot(r.t, r.u, lw=0.8, label=name)
        ax[1, 0].plot(r.t, r.e1, lw=0.8, label=name)
        ax[0, 1].plot(r.t[after], r.u[after], lw=0.8, label=name)
        ax[1, 1].plot(r.t[after], r.e1[after], lw=0.8, label=name)
    ax[0, 0].set(ylabel="u [V]", title="command")
    ax[0, 1].set(title="command, t >= T2")
    ax[1, 0].set(ylabel="e1 [um]", xlabel="t [s]", title="tracking error")
    ax[1, 0].set_yscale("symlog", linthresh=1e-3)
    ax[1, 1].set(xlabel="t [s]", title="tracking error, t >= T2")
    for a in ax.flat:
        a.grid(True, lw=0.3)
        a.legend(fontsize=7)
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)


def plant_grid() -> list[str]:
    """The 27 plants, implicit and explicit."""
    d = load_design("pteso_ptsmc", "sim-a")
    lines = ["| a0, a1, b0 (x model) | law | max abs e1 after T2 [um] | flip fraction | peak abs e1 [um] | abs e1(T2) [um] |",
             "|---|---|---|---|---|---|"]
    worst = {law: {"e1": 0.0, "flip": 0.0, "peak": 0.0} for law in LAWS}
    for fac in itertools.product((0.8, 1.0, 1.2), repeat=3):
        plant = {k: d.param(k) * f for k, f in zip(("a0", "a1", "b0"), fac)}
        for law in LAWS:
            dd = d.with_values(design__controller=law)
            f = figures(simulate_sampled(dd, (5.0, 0.0), plant=plant), dd)
            for k in worst[law]:
                worst[law][k] = max(worst[law][k], f[k]) if math.isfinite(f[k]) else math.inf
            lines.append(f"| {fac[0]:g}, {fac[1]:g}, {fac[2]:g} | {law} | {_g(f['e1'])} | {f['flip']:.4f} | {_g(f['peak'])} | {_g(f['e1_T2'])} |")
    summary = [f"Worst over the grid: implicit max abs e1 after T2 {_g(worst['implicit']['e1'])} um, flip "
               f"{worst['implicit']['flip']:.4f}, peak {_g(worst['implicit']['peak'])} um; explicit "
               f"{_g(worst['explicit']['e1'])} um, flip {worst['explicit']['flip']:.4f}, peak {_g(worst['explicit']['peak'])} um.", ""]
    return summary + lines


def law_section() -> list[str]:
    """The derived forms."""
    form = sampled_law.surface_form(scheme)
    res = sampled_law.backward_euler_residual(scheme)
    L = implicit_loop(scheme)
    P = scheme.symbols()
    Ts = sp.Symbol("T_s", positive=True)
    bias = sampled_law.velocity_bias(P, Ts, sp.Symbol("x_2"), sp.Symbol("\\ddot{x}_d"))
    r = sp.Symbol("r")
    tex = sp.latex
    return [
        f"- Surface (25) as $s = \\sigma_1 e_1 + \\sigma_2 e_2$ (differentiated): $\\sigma_1 = {tex(form.sigma1)}$, "
        f"$\\sigma_2 = {tex(form.sigma2)}$ with $G_2 = \\Gamma_2(t)$, $dG_2 = \\Gamma_2'(t)$.",
        f"- Backward Euler of (28) over one sample, $h = T_s \\Gamma_2(t_0 + T_s)$: $R(z) = {tex(res.R)} = 0$, "
        f"$R'(z) = {tex(res.dR)}$; $K = {tex(res.K)}$.",
        f"- Newton start (on the side of the root nearer 0; R is increasing and concave for z > 0, convex for z < 0, "
        f"so the iterates approach the root monotonically): $z_0 = {tex(sampled_law.newton_start(res, r, res.h))}$.",
        "- d~ emulation: $\\delta = s_k - p_k$ ($p_k$ the s the last sample predicted for $t_k$), held to "
        f"$|\\delta| \\le {sampled_law.EMULATION_HOLD:g}\\, h k_2$ (the set where (29) holds) in the equation; the whole "
        "$\\delta$ is subtracted from the root (it arrives unpredicted): target $= z - \\delta$.",
        f"- Held-sample velocity bias (trapezoid error of e2 over the sample, e2'' along (2) with u held): $c = {tex(bias)}$, "
        "added to e2 in every s.",
        "- Command: the ZOH model gives $e(t_0 + T_s) = q + B_d u$; $u = (\\text{target} - \\sigma(t_0 + T_s) \\cdot q) / "
        "(\\sigma(t_0 + T_s) \\cdot B_d)$, then the limits.  Delay 1: $x(t_{k+1})$ is predicted with $u_{k-1}$ first, "
        "$t_0 = t_{k+1}$, and the observer advances with $u_{k-1}$.",
        "",
        "Conditions (derived in `pt_codegen/analysis/conditions/implicit.py`, rows `sampled.implicit.*` of `pt-codegen conditions`):",
        "",
        f"- s-multiplier $m = {tex(L.m)}$ (tanh' = 1) and ${tex(L.m_sat)}$ (past the knee): in (0, 1) for every $h > 0$.",
        f"- Plant-gain ratio g below which s does not alternate without the emulation: $g < {tex(L.g_monotone)}$.",
        f"- With the emulation, the (s, p) loop (characteristic polynomial ${tex(L.charpoly)}$) is stable for "
        f"${tex(L.g_stable_low)} < g < {tex(L.g_stable)}$ (Jury); g_max > 4/3 for every gain, so the robustness band {GAIN_BAND} always lies inside. The gate of `generate` reads the Newton accuracy and the closed loop at b0 x0.8 and x1.2 (`sampled.implicit.newton`, `sampled.implicit.closed_loop.*`).",
    ]


def conditions_table() -> list[str]:
    from pt_codegen.analysis.conditions import check_design

    lines = ["| preset | row | status | values |", "|---|---|---|---|"]
    for preset in ("sim-a", "exp"):
        rep = check_design(load_design("pteso_ptsmc", preset), full=True)
        for row in rep.rows:
            if row.key.startswith("sampled.implicit") or row.key.startswith("sampled.closed_loop"):
                vals = "; ".join(f"{k} = {v}" for k, v in row.values if k != "characteristic polynomial")
                lines.append(f"| {preset} | `{row.key}` | {row.status}{'' if row.gating else ' (info)'} | {vals.replace('|', '/')} |")
    return lines


def page(plot_dir: Path) -> str:
    out = ["# The sampled-data PTSMC (design.controller = \"implicit\")", "",
           "Made by `make sampled` (`python -m pt_codegen.reports.sampled_report docs/sampled.md`) from the current code. Do not edit.",
           "All runs: the generated C step at Ts = 1e-4 s driving the continuous plant (RK4, 10 sub-steps per sample) under "
           "zero-order hold; *continuous*: the continuous design (fine-step RK4) as reference. `explicit` is the paper's (26) "
           "evaluated at t_k and held; `implicit` is the default of every pteso_ptsmc preset.", "", "## The law", ""]
    out += law_section()
    out += ["", "## Figures", ""] + comparison(plot_dir)
    out += ["", "Plots (u and e1, whole run and t >= T2): " + ", ".join(
        f"![{p.stem}](sampled/{p.name})" for p in sorted(plot_dir.glob("*.png"))), ""]
    out += ["## Robustness: 27 plants (sim-a, x(0) = [5, 0], true a0, a1, b0 at 0.8 / 1 / 1.2 of the model)", "",
            "Why the prototype ran away: in the reaching phase the lumped d~ (the observer's error, large while the "
            "observer converges and with the model 20 % off) exceeds k2, and a law that emulates all of it follows (28) "
            "with |d~| > k2, where s grows; s grows with e1, and with the plant off the model d~ grows with s. The deadbeat "
            "target and the d~-cancelling law keep s bounded whatever d~ is. The implicit law emulates d~ only up to k2 "
            "(where (29) makes V_s decrease) and cancels the rest: in steady state nothing changes (|d~| << k2), in the "
            "reaching phase it is the cancelling law.", ""]
    out += plant_grid()
    out += ["", "## Conditions of the presets", ""] + conditions_table()
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    path = Path(args[0] if args else "docs/sampled.md")
    plot_dir = path.parent / "sampled"
    text = page(plot_dir)
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path} and {plot_dir}/*.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
