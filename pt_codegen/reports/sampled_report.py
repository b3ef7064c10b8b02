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

from pt_codegen.core.templates import jinja_env, templates_dir  # noqa: E402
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


def comparison(plot_dir: Path) -> list[list[str]]:
    """The rows of the table of continuous / explicit / implicit runs; plots u and e1."""
    rows = []
    for label, d, x0 in cases():
        runs = {"continuous": simulate_continuous(d, x0)} if "delay" not in label else {}
        for law in LAWS:
            runs[law] = simulate_sampled(d.with_values(design__controller=law), x0)
        for name, r in runs.items():
            f = figures(r, d)
            rows.append([label, f"[{x0[0]:g}, {x0[1]:g}]", name, _g(f["e1"]), f"{f['flip']:.4f}", _g(f["tv"]),
                         _g(f["dtilde"]), _g(f["peak"])])
        if x0[0] != 20.0:
            stem = label.replace(", ", "_").replace(" ", "_")
            plot_u_e1(runs, d, plot_dir / f"{stem}.png", f"{label}, x(0) = [{x0[0]:g}, {x0[1]:g}]")
    return rows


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


def plant_grid() -> dict:
    """The 27 plants, implicit and explicit: one row per plant and law, and the worst figures."""
    d = load_design("pteso_ptsmc", "sim-a")
    rows = []
    worst = {law: {"e1": 0.0, "flip": 0.0, "peak": 0.0} for law in LAWS}
    for fac in itertools.product((0.8, 1.0, 1.2), repeat=3):
        plant = {k: d.param(k) * f for k, f in zip(("a0", "a1", "b0"), fac)}
        for law in LAWS:
            dd = d.with_values(design__controller=law)
            f = figures(simulate_sampled(dd, (5.0, 0.0), plant=plant), dd)
            for k in worst[law]:
                worst[law][k] = max(worst[law][k], f[k]) if math.isfinite(f[k]) else math.inf
            rows.append([f"{fac[0]:g}, {fac[1]:g}, {fac[2]:g}", law, _g(f["e1"]), f"{f['flip']:.4f}", _g(f["peak"]),
                         _g(f["e1_T2"])])
    return {"rows": rows, "worst": worst}


def law_section() -> dict[str, object]:
    """The derived forms and conditions of the law, in LaTeX."""
    form = sampled_law.surface_form(scheme)
    res = sampled_law.backward_euler_residual(scheme)
    L = implicit_loop(scheme, *sampled_law.law_options({}, 0))  # the default law, delay 0
    P = scheme.symbols()
    Ts = sp.Symbol("T_s", positive=True)
    bias = sampled_law.velocity_bias(P, Ts, sp.Symbol("x_2"), sp.Symbol("\\ddot{x}_d"), sp.Symbol("\\dot{\\hat{d}}"))
    tex = sp.latex
    return {"sigma1": tex(form.sigma1), "sigma2": tex(form.sigma2), "R": tex(res.R), "dR": tex(res.dR),
            "K": tex(res.K), "z0": tex(sampled_law.newton_start(res, sp.Symbol("r"), res.h)),
            "hold": sampled_law.EMULATION_HOLD, "bias": tex(bias), "m": tex(L.m), "m_sat": tex(L.m_sat),
            "g_monotone": tex(L.g_monotone), "charpoly": tex(L.charpoly), "g_stable_low": tex(L.g_stable_low),
            "g_stable": tex(L.g_stable), "gain_band": GAIN_BAND, "dtilde_default": sampled_law.DTILDE_DEFAULT}


def conditions_table() -> list[list[str]]:
    """The sampled-law rows of the conditions of sim-a and exp: preset, key, status, values."""
    from pt_codegen.analysis.conditions import check_design

    rows = []
    for preset in ("sim-a", "exp"):
        rep = check_design(load_design("pteso_ptsmc", preset), full=True)
        for row in rep.rows:
            if row.key.startswith("sampled.implicit") or row.key.startswith("sampled.closed_loop"):
                vals = "; ".join(f"{k} = {v}" for k, v in row.values if k != "characteristic polynomial")
                rows.append([preset, f"`{row.key}`", f"{row.status}{'' if row.gating else ' (info)'}", vals.replace("|", "/")])
    return rows


def render(law: dict, comparison: list[list[str]], plots: list[tuple[str, str]], grid: dict,
           conditions: list[list[str]]) -> str:
    """docs/sampled.md: ``templates/reports/sampled.md.j2`` with the law's forms, the rows of the
    runs, the plots (stem, file name), the plant grid and the presets' conditions."""
    env = jinja_env(templates_dir("reports"))
    env.filters["g"] = _g
    return env.get_template("sampled.md.j2").render(law=law, comparison=comparison, plots=plots, grid=grid,
                                                    conditions=conditions)


def page(plot_dir: Path) -> str:
    """docs/sampled.md from the current code (the runs' plots are written into ``plot_dir``)."""
    law, rows = law_section(), comparison(plot_dir)
    plots = [(p.stem, p.name) for p in sorted(plot_dir.glob("*.png"))]
    return render(law, rows, plots, plant_grid(), conditions_table())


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
