"""The simulation table of docs/results.md: each preset, initial state, rate and discretization.

Every number in the table is computed here, by the current code, when the page is rebuilt
(``make results``); the paper-notes reference figures are printed beside them for comparison.
"""
from __future__ import annotations

import math
from pathlib import Path

from tqdm import tqdm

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


def markdown(table) -> str:
    lines = [
        "# Closed-loop results: continuous design vs the generated code at 10 kHz",
        "",
        "Made by `make results` (`python -m pt_codegen.reports.results docs/results.md`) from the current code.",
        "Design `pteso_ptsmc`, section 4.1 of the paper: presets `sim-a` ([T1,T2] = [0.01,0.1]) and",
        "`sim-b` ([0.03,0.05]), velocity measured, 0.3 s simulated.  *continuous*: the continuous",
        "design, fine-step RK4 (dt = 1e-6 s, CasADi).  *zoh / rk4 / euler*: the generated C step at",
        "Ts = 1e-4 s with that observer discretization, driving the continuous plant under zero-order",
        "hold (plant RK4 with 10 sub-steps per sample).  Control law: *explicit*, the paper's (26) at t_k,",
        "held (as printed); *implicit*, the sampled-data law the toolchain recommends and generates by",
        "default (docs/sampled.md).  Disturbance d in um/s^2, u in V.",
        "",
        "| preset | x(0) | rate | law | " + " | ".join(HEADERS) + " | paper-notes §5 |",
        "|---" * (len(HEADERS) + 5) + "|",
    ]
    for preset, x0, m, law, met in table:
        ref = PAPER_NOTES.get((preset, x0, m), "") if law in ("", "explicit") else ""
        rate = f"{m} (**diverged**)" if diverged(met) else m
        lines.append(f"| {preset} | [{x0[0]:g}, {x0[1]:g}] | {rate} | {law or '-'} | " + " | ".join(_fmt(met[c]) for c in COLUMNS) + f" | {ref} |")
    lines += [
        "",
        "Reading the table:",
        "",
        "- The zoh observer keeps the continuous design's disturbance estimate at 10 kHz; RK4 over the",
        "  sample degrades it by an order of magnitude (x1 moves within the sample while the model term",
        "  sees the held sample); forward Euler diverges (once the plant leaves the input bounds the",
        "  C rejects the samples with status 1 and holds u, so its numbers stay finite but mean a lost loop).",
        "- The explicit law's sliding loop at Ts = 1e-4 s breaks the sampled bound Ts*Gamma2max*(k1 + k2/k0) = 3.53 > 2:",
        "  the sampled command chatters (total variation of u several times the continuous one), and the",
        "  tracking error after T2 is larger than in continuous time. See `pt-codegen conditions`.",
        "- The implicit law (backward Euler of (28), s-multiplier 1/(1 + Ts Gamma2 K) in (0, 1)) does not",
        "  chatter with the same gains and comes close to the continuous design's error after T2 (zoh rows).",
        "- With k0 = 1e4 (bound 1.20 < 2; the last two rows) the sampled command is nearly as smooth as the",
        "  continuous one (compare the TV column): the chattering is a sampling effect of the section 4.1 gains.",
    ]
    return "\n".join(lines) + "\n"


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
