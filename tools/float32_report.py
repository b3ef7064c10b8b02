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

ROOT = Path(__file__).resolve().parent.parent

from pt_codegen.design.design import load_design
from pt_codegen.sim.phases import switch_samples
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import CStepper, generated_dir_for
from pt_codegen.analysis.zoh_accuracy import gain_errors, phi_basis_errors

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


def page(results: list[dict]) -> str:
    L = []
    add = L.append
    add("# Single precision (float32)")
    add("")
    add("`pt-codegen generate DESIGN --precision single` (design key `design.precision = \"single\"`) writes the")
    add("same step in float32: every variable and constant `float`, `f`-suffixed literals, float32 `tanh`,")
    add("`exp`, `expm1`, `sin` generated from + - * / and comparisons (`docs/elementary.md`; no C library call),")
    add("`fminf`/`fmaxf`, `fabsf`, `(float)tick`; the default name gets the suffix `_f32`, the")
    add("manifest says `\"precision\": \"float\"`.  It compiles with no diagnostic under the strict flags plus")
    add("`-Wdouble-promotion -Wfloat-conversion` with gcc and clang (`tests/test_codegen.py`,")
    add("`tests/test_precision.py`; the committed `generated/pteso_ptsmc_sim_a_f32`, `generated/pteso_ptsmc_exp_f32`).")
    add("")
    add("This page is written by `tools/float32_report.py` (`make float32-report`); the numbers below")
    add("come from that run.")
    add("")
    add("## Constants")
    add("")
    add("Every constant is computed at generation time in double (the ZOH matrices with mpmath at 40")
    add("digits, then rounded to double) and rounded once to float32.  The printed literal is the")
    add("shortest decimal that a compiler, rounding it directly to float, turns into exactly that")
    add("float32 (checked in exact rational arithmetic, `backends/c/literals.rounds_to_float32`).  The double")
    add("rounding mpmath -> double -> float32 equals one direct rounding unless the double lies within an")
    add("ulp of a float32 rounding midpoint; `tests/test_precision.py` checks that none does.  A design")
    add("whose numbers are not normal float32 values (e.g. `k2 = 1e39`) is refused for single precision.")
    add("")
    add("## The counter and the phases of Gamma stay exact")
    add("")
    add("The counter is a `uint32_t` in both precisions; it stops at max(T1, T2)/Ts.  The time is")
    add("`t = (float)tick / rate` with `rate = 10000.0f` (1/Ts, an integer, exact in float32): one")
    add("correctly rounded division, so t_k is the float32 nearest k*Ts, and a T on the sample grid")
    add("(T = 0.1 s = 1000 samples) compares equal to t_k at k = T/Ts, as in double.  A float32")
    add("`t = Ts*tick` would not: float32(1e-4) is below 1e-4, so k*Ts falls short of T = 0.1 at k = 1000")
    add("and the phase switches one sample late (the row \"naive float32 t = Ts*k\" below).  Where 1/Ts is")
    add("not an integer the float32 step falls back to `Ts*tick`; then a T within a float32 ulp of a grid")
    add("point may switch one sample off the double design.")
    add("")
    add("| preset | T1/Ts, T2/Ts | double: first constant sample of Gamma1, Gamma2 | float32 | naive float32 t = Ts*k | counter equal every sample (10 s) | final counter | distinct rho after T1 (double, float32) |")
    add("|---|---|---|---|---|---|---|---|")
    for r in results:
        sw = r["switch"]
        add(f"| {r['preset']} | {sw['expected'][0]}, {sw['expected'][1]} | {sw['double'][0]}, {sw['double'][1]} | "
            f"{sw['single'][0]}, {sw['single'][1]} | {sw['naive_single'][0]}, {sw['naive_single'][1]} | "
            f"{'yes' if r['ticks_equal'] else 'NO'} | {r['final_tick'][0]}, {r['final_tick'][1]} | "
            f"{r['rho_values_after_T1'][0]}, {r['rho_values_after_T1'][1]} |")
    add("")
    add("The phase samples are read from the step's outputs (rho = rho0/mu1 and s = c1/mu2 + c2/mu2^2")
    add("once Gamma is constant, `pt_codegen/sim/phases.py`).  `tests/test_precision.py` checks the same for")
    add("sim-a, sim-b and exp, and, with hypothesis, for T1 < T2 anywhere on the grid or off it by at least")
    add("1 % of a sample, set at run time.")
    add("")
    add(f"## Deviation from float64 in closed loop (10 kHz, {T_END:g} s)")
    add("")
    add("Each controller closes its own loop with the plant (the continuous plant with the preset's")
    add("disturbance, RK4 sub-steps; `pt_codegen.sim.simulate.simulate_sampled`), same scenario, x(0) of the")
    add("preset.  Transient: t < max(T1, T2); after: t >= max(T1, T2).  \"One step\": the float32 step")
    add("taken from the double run's state (rounded to float32) with the double run's inputs, every")
    add("sample: the rounding of one float32 step, without the loop.  \"max \\|u[k+1] - u[k]\\|\": the")
    add("double run's largest sample-to-sample change of u after the transient (the chatter).")
    add("")
    add("| case | max \\|du\\| [V] transient / after | max \\|u\\| | max \\|u[k+1] - u[k]\\| | max \\|de1\\| [um] transient / after | max \\|e1\\| after | max \\|d d_hat\\| [um/s^2] transient / after | one step: max \\|du\\| [V] transient / after |")
    add("|---|---|---|---|---|---|---|---|")
    for r in results:
        c = r["closed"]
        add(f"| {r['preset']} | {g(c['du'][0])} / {g(c['du'][1])} | {g(r['scale']['u'])} | {g(r['chatter'])} | {g(c['de1'][0])} / {g(c['de1'][1])} | "
            f"{g(r['scale']['e1_after'])} | {g(c['ddhat'][0])} / {g(c['ddhat'][1])} | {g(r['one_du'][0])} / {g(r['one_du'][1])} |")
    add("")
    add(notes(results))
    add("")
    add("Tracking and estimation, double vs float32 (metrics of the two runs):")
    add("")
    add("| preset | max \\|e1\\| after T2 [um], double / float32 | max \\|d - d_hat\\| after T1 [um/s^2], double / float32 |")
    add("|---|---|---|")
    for r in results:
        add(f"| {r['preset']} | {g(r['e1_after_T2'][0])} / {g(r['e1_after_T2'][1])} | {g(r['dtilde_after_T1'][0])} / {g(r['dtilde_after_T1'][1])} |")
    add("")
    L += gain_section()
    add("## How the float32 design is verified")
    add("")
    add("* **Python reference.**  The reference and the C are printed by independent printers from one")
    add("  lowered list of single operations (`pt_codegen/lowering/`), so both perform the same operations")
    add("  in the same order (the C built with `-ffp-contract=off`); in single precision")
    add("  every `+ - * /` is rounded to float32 (`_f`, via `struct`).  That emulation is exact: a double")
    add("  `+ - * /` or `sqrt` of float32 operands, rounded to float32, equals the float32 operation")
    add("  (53 >= 2*24 + 2 bits).  `tanh`, `exp`, `expm1`, `sin` are not the C library's: the lowering expands each")
    add("  call into + - * / and comparisons (`pt_codegen/lowering/elementary`, about an ulp from the exact value,")
    add("  `docs/elementary.md`), which both printers print, so the C and the reference agree bit for bit")
    add("  (`pt-codegen verify`: bit patterns compared, every field equal; hypothesis tests in")
    add("  `tests/test_properties.py`: bit-equal on random inputs, states and parameters, NaN and inf included)")
    add("  on any machine, whichever C library it has; on the emulated Cortex-M4F and M7 with newlib too")
    add("  (`make pil`, `docs/embedded.md`: 2000 closed-loop samples, bit for bit).")
    add("* **CasADi, the float64 twin.**  CasADi evaluates the same symbolic step in double, from the float32")
    add("  reference's state and float32-rounded inputs, with the design's double parameters (so phase tests")
    add("  decide as in the double design), one step at a time: the difference is the rounding of one float32")
    add("  step, tolerance 1e-4 of each field's range (measured at most 4.5e-6, exp, xh2).")
    add("* The C is assumed compiled without FP contraction (gcc's ISO mode default; x86-64 without FMA for")
    add("  clang): `-ffp-contract=fast` on an FMA target changes the roundings.")
    add("")
    return "\n".join(L) + "\n"


#: rho values of the gain table: the exp preset's range (rho0*Gamma1 from 500 to 1000), sim-a's
#: (1833 to 2750) and beyond on both sides.
GAIN_RHOS = (100.0, 200.0, 500.0, 1000.0, 2000.0, 2750.0, 5000.0)


def gain_section() -> list[str]:
    """The zoh observer's gain L(rho) against a 50-digit reference, emitted step and Phi basis."""
    out = ["## The zoh observer's gain L(rho)", "",
           "The gain the emitted step computes (its printed reference run for one sample with rho0 set for",
           "each rho; bit for bit the C's) against Ackermann's formula on the exact ZOH model in mpmath at 50",
           "digits (`pt_codegen/analysis/zoh_accuracy.py`).  The step forms the desired polynomial in q = z - 1 from",
           "expm1 and sin(theta/2) and applies it in N = Phi - I (`docs/design.md`); \"Phi basis\" is the",
           "formula it replaced (L = Ack0 + c1 Ack1 + c2 Ack2 + c3 Ack3, c1..c3 from exp and cos, L3 =",
           "w3 (1 + c1 + c2 + c3)), evaluated with numpy in the same precision.  Error: the largest over",
           "L1..L3 of |L_i - exact| / max(|exact|, |Phi_i1 - exact|), i.e. relative to the gain or to the",
           "error-map entry it sets, whichever is larger (L2 passes through 0 near rho = 500 for sim-a).",
           "`tests/test_zoh_gain.py` holds the step to 1e-6 (float32) and 4e-15 (double) from rho = 100",
           "to 5000 and checks that the Phi basis breaks that.", "",
           "| preset | precision | " + " | ".join(f"rho = {r:g}" for r in GAIN_RHOS) + " |",
           "|---|---|" + "---:|" * len(GAIN_RHOS)]
    for preset in ("sim-a", "exp"):
        for precision in ("single", "double"):
            d = load_design("pteso_ptsmc", preset)
            d = d.with_values(design__precision="single") if precision == "single" else d
            step = gain_errors(d, list(GAIN_RHOS))
            old = phi_basis_errors(d, list(GAIN_RHOS))
            name = "float32" if precision == "single" else "double"
            out.append(f"| {preset} | {name}: step | " + " | ".join(f"{e.worst:.1e}" for e in step) + " |")
            out.append(f"| {preset} | {name}: Phi basis | " + " | ".join(f"{e.worst:.1e}" for e in old) + " |")
    return out + [""]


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
    Path(args.out).write_text(page(results), encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    ok = all(r["ticks_equal"] and r["switch"]["double"] == r["switch"]["single"] == r["switch"]["expected"] for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
