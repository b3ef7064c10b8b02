"""The simulation table of docs/results.md: each preset, initial state, rate and discretization.

Every number in the table is computed here, by the current code, when the page is rebuilt
(``make results``); the paper-notes reference figures are printed beside them for comparison.
"""
from __future__ import annotations

import math
from pathlib import Path

from tqdm import tqdm

from pt_codegen.core.templates import render_template, templates_dir
from pt_codegen.design.design import load_design
from pt_codegen.sim.simulate import simulate_continuous, simulate_sampled

PAPER_NOTES = {
    ("sim-a", (5.0, 0.0), "continuous"): "1.52e4 (paper: 1.33e4); max abs e1 ~5e-4",
    ("sim-a", (5.0, 0.0), "zoh"): "~1.75e4",
    ("sim-a", (5.0, 0.0), "rk4"): "1.7e5-6.8e5",
    ("sim-a", (5.0, 0.0), "euler"): "diverges",
}
COLUMNS = ["max_abs_e1_after_T2", "max_abs_dtilde_after_T1", "iae", "itae", "u_peak", "u_rms", "u_total_variation"]
HEADERS = ["max abs e1 after T2 [um]", "max abs d-d_hat after T1", "IAE [um s]", "ITAE [um s^2]", "peak u [V]", "RMS u [V]", "TV of u [V]"]


def _fmt(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "non-finite"


def diverged(met: dict) -> bool:
    """The run left every meaningful range: non-finite, |e1| > 100 um after T2, or
    |d - d_hat| > 1e9 um/s^2 after T1 (2000 x the disturbance amplitude of section 4.1).  The
    generated C then rejects the out-of-range measurements and holds its command, so the numbers
    stay finite but describe a lost loop."""
    e1, dt = met["max_abs_e1_after_T2"], met["max_abs_dtilde_after_T1"]
    return not (math.isfinite(e1) and math.isfinite(dt)) or e1 > 100.0 or dt > 1e9


#: The samplings of the control law in the table: the paper's (26) at t_k, and the sampled-data law.
LAWS = ("explicit", "implicit")


def rows(presets=("sim-a", "sim-b"), x0s=((5.0, 0.0), (20.0, 0.0)), methods=("zoh", "rk4", "euler")):
    """(preset, x0, rate, law, metrics) for every combination (law "" for the continuous design)."""
    combos = [(p, x0, m, law) for p in presets for x0 in x0s
              for m, law in [("continuous", "")] + [(m, law) for m in methods for law in LAWS]]
    out = []
    for preset, x0, m, law in tqdm(combos, desc="simulations", unit="run"):
        d = load_design("pteso_ptsmc", preset)
        if m == "continuous":
            r = simulate_continuous(d, x0)
        else:
            r = simulate_sampled(d.with_values(design__discretization=m, design__controller=law), x0)
        out.append((preset, x0, m, law, r.metrics))
    return out


def k0_variant() -> list:
    """sim-a with k0 = 1e4 (Ts*Gamma2max*(k1 + k2/k0) = 1.20 < 2): continuous and zoh."""
    d = load_design("pteso_ptsmc", "sim-a").with_values(controller__k0=1e4, design__controller="explicit")
    return [("sim-a, k0 = 1e4", (5.0, 0.0), "continuous", "", simulate_continuous(d).metrics),
            ("sim-a, k0 = 1e4", (5.0, 0.0), "zoh", "explicit", simulate_sampled(d).metrics)]


def table_rows(table) -> list[list[str]]:
    """The cells of the page's table: one row per run, diverged runs marked, the paper-notes
    figure beside the paper's law (explicit) and the continuous design."""
    out = []
    for preset, x0, m, law, met in table:
        ref = PAPER_NOTES.get((preset, x0, m), "") if law in ("", "explicit") else ""
        rate = f"{m} (**diverged**)" if diverged(met) else m
        out.append([preset, f"[{x0[0]:g}, {x0[1]:g}]", rate, law or "-"] + [_fmt(met[c]) for c in COLUMNS] + [ref])
    return out


def markdown(table) -> str:
    """docs/results.md: ``templates/reports/results.md.j2`` with the runs of ``table``."""
    head = ["preset", "x(0)", "rate", "law"] + HEADERS + ["paper-notes §5"]
    return render_template(templates_dir("reports"), "results.md.j2", head=head, rows=table_rows(table))


def main(argv: list[str] | None = None) -> int:
    import sys

    args = argv if argv is not None else sys.argv[1:]
    path = Path(args[0] if args else "docs/results.md")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(markdown(rows() + k0_variant()), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
