"""Float32 against float64: closed-loop deviation at 10 kHz over 10 s, and the exactness of the
counter and the Gamma phase logic.  Writes docs/float32.md (``make float32-report``).

For each preset (sim-a, exp) the double and the single design are generated and compiled, and:

1. each closes its own loop with the plant (`simulate_sampled`: the generated C at Ts, the
   continuous plant with the preset's disturbance, RK4 sub-steps) for 10 s: max |du|,
   max |de1| (and d_hat), over the transient t < max(T1, T2) and after it;
2. the float32 C is also stepped from the double run's own state (rounded to float32) with
   the double run's inputs, one sample at a time: the rounding of one float32 step, without
   the loop's amplification;
3. the counter values of both runs are compared sample by sample, and the first sample of
   each Gamma's constant phase is read from the outputs (pt_codegen.sim.phases) in both
   precisions and compared with k = T/Ts; also what a naive float32 t = Ts*k would give.

Deterministic: no dates, no paths; numbers in 3 significant digits.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


from pt_codegen.design.design import load_design
from pt_codegen.sim.phases import switch_samples
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import CStepper, generated_dir_for
from pt_codegen.analysis.zoh_accuracy import gain_errors, phi_basis_errors
from pt_codegen.core.templates import jinja_env, templates_dir

ROOT = Path(__file__).resolve().parent.parent

T_END = 10.0
#: (label, preset, overrides): the paper's presets, and sim-a with k0 = 1e4, whose sampled
#: sliding loop does not chatter (paper-notes section 5: Ts*Gamma2max*(k1 + k2/k0) = 1.20 < 2).
CASES = (("sim-a", "sim-a", {}), ("sim-a, k0 = 1e4", "sim-a", {"controller__k0": 1e4}), ("exp", "exp", {}))


class Recorder:
    """Wraps a stepper: records inputs, outputs and the counter after each step."""

    def __init__(self, stepper) -> None:
        self.s, self.inputs = stepper, stepper.inputs
        self.seen: list[dict] = []
        self.before: list[dict] = []
        self.outs: list[dict] = []
        self.ticks: list[int] = []

    def reset(self) -> None:
        self.s.reset()

    def step(self, inp):
        self.seen.append(dict(inp))
        self.before.append(self.s.state())
        status, out = self.s.step(inp)
        self.outs.append(out)
        self.ticks.append(int(self.s.state()["tick"]))
        return status, out


def naive_float32_switch(T: float, ts: float) -> int:
    """First k with not(float32(T) > float32(float32(Ts)*k)): a float32 t = Ts*k."""
    f = np.float32
    k = 0
    while f(T) > f(f(ts) * f(k)):
        k += 1
    return k


def g(x: float) -> str:
    return f"{x:.3g}"


def run_case(label: str, preset: str, overrides: dict) -> dict:
    d64 = load_design("pteso_ptsmc", preset)
    if overrides:
        d64 = d64.with_values(**overrides)
    d32 = d64.with_values(design__precision="single")
    c64, c32 = CStepper(generated_dir_for(d64)), CStepper(generated_dir_for(d32))
    horizon = max(d64.param("T1"), d64.param("T2"))
    t0 = time.perf_counter()
    r64, r32 = Recorder(c64), Recorder(c32)
    run64 = simulate_sampled(d64, t_end=T_END, stepper=r64)
    run32 = simulate_sampled(d32, t_end=T_END, stepper=r32)
    # One float32 step from the double run's state, with the double run's inputs.
    c32b = CStepper(generated_dir_for(d32))
    one_u = []
    for state, inp in zip(r64.before, r64.seen):
        c32b.set_state(state)
        one_u.append(c32b.step(inp)[1]["u"])
    one_u = np.array(one_u)
    u64 = np.array([o["u"] for o in r64.outs])
    t = run64.t
    pre, post = t < horizon, t >= horizon

    def dev(a, b, mask):
        return float(np.max(np.abs(a[mask] - b[mask])))

    res = {
        "preset": label, "steps": len(t), "horizon": horizon,
        "closed": {
            "du": (dev(run32.u, run64.u, pre), dev(run32.u, run64.u, post)),
            "de1": (dev(run32.e1, run64.e1, pre), dev(run32.e1, run64.e1, post)),
            "ddhat": (dev(run32.dhat, run64.dhat, pre), dev(run32.dhat, run64.dhat, post)),
        },
        "scale": {"u": float(np.max(np.abs(run64.u))), "e1_after": float(np.max(np.abs(run64.e1[post]))),
                  "dhat": float(np.max(np.abs(run64.dhat)))},
        "e1_after_T2": (run64.metrics["max_abs_e1_after_T2"], run32.metrics["max_abs_e1_after_T2"]),
        "dtilde_after_T1": (run64.metrics["max_abs_dtilde_after_T1"], run32.metrics["max_abs_dtilde_after_T1"]),
        "one_du": (dev(one_u, u64, pre), dev(one_u, u64, post)),
        "chatter": float(np.max(np.abs(np.diff(u64[post])))),
        "sliding_number": d64.Ts / d64.param("mu2") * (d64.param("k1") + d64.param("k2") / d64.param("k0")),
        "ticks_equal": r64.ticks == r32.ticks,
        "final_tick": (r64.ticks[-1], r32.ticks[-1]),
        "seconds": time.perf_counter() - t0,
    }
    n1, n2 = round(d64.param("T1") / d64.Ts), round(d64.param("T2") / d64.Ts)
    res["switch"] = {"expected": (n1, n2), "double": switch_samples(c64, (n1, n2)), "single": switch_samples(c32, (n1, n2)),
                     "naive_single": (naive_float32_switch(d64.param("T1"), d64.Ts), naive_float32_switch(d64.param("T2"), d64.Ts))}
    # After the switch, Gamma is exactly 1/mu: rho takes one value only, in both precisions.
    res["rho_values_after_T1"] = tuple(len({o["rho"] for o, k in zip(r.outs, range(len(r.outs))) if k >= n1}) for r in (r64, r32))
    return res


def notes(results: list[dict]) -> str:
    """What the deviation table says, from its own numbers (so a rerun cannot contradict it)."""
    one = max(max(r["one_du"]) for r in results)
    umax = max(r["scale"]["u"] for r in results)
    out = [f"One float32 step rounds u by at most {g(one)} V ({g(one / umax)} of max |u|) in every case."]
    for r in results:
        ratio = r["closed"]["du"][1] / max(r["one_du"][1], 1e-300)
        bounded = r["closed"]["du"][1] <= r["chatter"]
        same = all(abs(a - b) <= 0.01 * abs(a) for a, b in (r["e1_after_T2"], r["dtilde_after_T1"]))
        out.append(f"{r['preset']}: in closed loop the difference after the transient is {g(ratio)} times one step's "
                   f"(Ts*Gamma2max*(k1 + k2/k0) = {g(r['sliding_number'])}: above 2 the paper's law (26) sampled chatters, "
                   f"paper-notes section 5; these designs use the default implicit law, whose s-multiplier "
                   f"1/(1 + h*K) is below 1 for any gains, docs/sampled.md); it is {'within' if bounded else 'BEYOND'} the double run's own "
                   f"sample-to-sample change of u, and the two runs' max |e1| after T2 and max |d - d_hat| after T1 "
                   f"{'agree within 1 %' if same else 'DIFFER by more than 1 %'}.")
    loud = [r["preset"] for r in results if r["closed"]["du"][1] > 100 * r["one_du"][1]]
    quiet = [r["preset"] for r in results if r["closed"]["du"][1] <= 100 * r["one_du"][1]]
    if loud:
        out.append(f"Where the loop amplifies the rounding more than 100-fold ({', '.join(loud)}), the float32 and "
                   "the float64 runs chatter out of step, within the same envelope of u; elsewhere "
                   f"({', '.join(quiet) or 'none'}) the deviation stays within 100 times one step's rounding.")
    return "\n\n".join(out)


def page(results: list[dict], gain_rows: list[dict]) -> str:
    """docs/float32.md: ``templates/reports/float32.md.j2`` with the runs' numbers."""
    env = jinja_env(templates_dir("reports"))
    env.filters["g"] = g
    return env.get_template("float32.md.j2").render(results=results, t_end=T_END, notes=notes(results),
                                                    gain_rhos=GAIN_RHOS, gain_rows=gain_rows)


#: rho values of the gain table: the exp preset's range (rho0*Gamma1 from 500 to 1000), sim-a's
#: (1833 to 2750) and beyond on both sides.
GAIN_RHOS = (100.0, 200.0, 500.0, 1000.0, 2000.0, 2750.0, 5000.0)


def gain_rows() -> list[dict]:
    """The zoh observer's gain L(rho) against a 50-digit reference: the emitted step's worst error
    and the Phi basis's, per preset and precision."""
    rows = []
    for preset in ("sim-a", "exp"):
        for precision in ("single", "double"):
            d = load_design("pteso_ptsmc", preset)
            d = d.with_values(design__precision="single") if precision == "single" else d
            rows.append({"preset": preset, "name": "float32" if precision == "single" else "double",
                         "step": [e.worst for e in gain_errors(d, list(GAIN_RHOS))],
                         "phi_basis": [e.worst for e in phi_basis_errors(d, list(GAIN_RHOS))]})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "float32.md"))
    args = ap.parse_args(argv)
    results = []
    for case in CASES:
        r = run_case(*case)
        print(f"{r['preset']}: {r['steps']} steps x 2 closed loops in {r['seconds']:.1f} s; "
              f"du {r['closed']['du']}, de1 {r['closed']['de1']}, switch {r['switch']}", file=sys.stderr)
        results.append(r)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(page(results, gain_rows()), encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    ok = all(r["ticks_equal"] and r["switch"]["double"] == r["switch"]["single"] == r["switch"]["expected"] for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
