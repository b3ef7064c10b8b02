"""Back-to-back verification of a generated design: C (cffi) against the Python reference,
and CasADi's evaluation of the same symbolic step as a second oracle.

Errors are reported per field as max |a - b| and as that maximum divided by the field's range
(max |reference| over the run; 1 where the field stays at 0), so that a field that crosses zero
does not blow the relative figure up.

Tolerances, and why:
* C vs Python, 1e-12 of the range: both evaluate the same statements, printed in the same
  order with the same round-trip literals, in IEEE double, calling the same libm for tanh, exp
  and cos; the expected difference is zero and 1e-12 leaves room for a libm that differs by a
  few ulp.  The tick counter must agree exactly.
* CasADi vs Python, 1e-12 of the range: CasADi sums and multiplies in its own graph order, so
  roundings differ by a few ulp per operation; the step is evaluated from the reference's state
  at every sample (no accumulation), and the observer's large gains (up to ~1e8) amplify an ulp
  of the innovation.  Measured at most 5.9e-15 over the committed double designs (pteso_ptsmc
  exp): 1e-12 keeps a margin of 170 while any misprinted operation or literal beyond its 12th
  digit fails.  This is the check of the C printer that does not go through the C text (the
  Python reference is translated from it).

Single precision (manifest ``precision`` = ``float``):

* C vs Python, 1e-12 of the range (expected 0) when the reference calls the C library's own
  float functions (``LIBM_FLOAT``; ctypes, same libm as the compiled C): every other operation
  is emulated exactly (a double + - * / rounded to float32 is the float32 operation).  Without
  the C library's functions the reference uses the float32 rounding of the double functions,
  which differs from glibc's tanhf in ~11 % of arguments by an ulp; those ulps feed the observer
  state, and the tolerance is TOL_SINGLE (measured: 8.9e-6 of d_hat's range, sim-a, 10,000
  closed-loop steps).
* CasADi vs Python, TOL_SINGLE = 1e-4 of the range: CasADi evaluates the step in double (the
  "float64 twin", with the design's double parameters, so phase tests decide as in double)
  from the float32 reference's state and float32-rounded inputs, one step at a time; the
  difference is the float32 rounding of one step: float32's unit roundoff 6e-8 times the
  step's amplification (sums of terms up to ~15x the result, e.g. Phi_21*xh1 against xh2, and
  the Ackermann gain's cancellation).  Measured at most 4.5e-6 (exp, xh2); a wrong statement
  gives errors of order 1.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .casadi_backend import step_function
from .manifest import load_checked
from .printers import to_float32
from .steppers import CStepper, PyStepper

TOL_C = 1e-12
TOL_CASADI = 1e-12
TOL_SINGLE = 1e-4


@dataclass
class FieldStats:
    max_abs: float = 0.0
    scale: float = 0.0

    def add(self, a: float, ref: float) -> None:
        self.max_abs = max(self.max_abs, abs(a - ref)) if math.isfinite(a - ref) else math.inf
        self.scale = max(self.scale, abs(ref))

    @property
    def rel(self) -> float:
        return self.max_abs / self.scale if self.scale > 0 else self.max_abs


@dataclass
class Comparison:
    """Per-field error statistics of one pair of implementations on one input sequence."""

    label: str
    tolerance: float
    steps: int = 0
    fields: dict[str, FieldStats] = field(default_factory=dict)
    status_mismatch: int = 0

    def add(self, name: str, a: float, ref: float) -> None:
        self.fields.setdefault(name, FieldStats()).add(a, ref)

    @property
    def ok(self) -> bool:
        return self.status_mismatch == 0 and all(f.rel <= self.tolerance for f in self.fields.values())

    def table(self) -> str:
        lines = [f"{self.label}: {self.steps} steps, tolerance {self.tolerance:g} of each field's range -> {'PASS' if self.ok else 'FAIL'}",
                 f"  {'field':<12} {'max abs err':>12} {'max rel err':>12} {'range':>12}"]
        for n, f in self.fields.items():
            lines.append(f"  {n:<12} {f.max_abs:12.3e} {f.rel:12.3e} {f.scale:12.3e}")
        if self.status_mismatch:
            lines.append(f"  status codes differed at {self.status_mismatch} steps")
        return "\n".join(lines)


class Lockstep:
    """Drives the Python reference and compares the C (and CasADi) against it at each step."""

    def __init__(self, py: PyStepper, c: CStepper | None, casadi_fn, prog, cmp_c: Comparison, cmp_ca: Comparison | None) -> None:
        self.py, self.c, self.f, self.prog = py, c, casadi_fn, prog
        self.cmp_c, self.cmp_ca = cmp_c, cmp_ca
        self.inputs = py.inputs
        self.single = prog.precision == "single"
        if self.single:
            # The float64 twin: the design's own (double) parameter values, not their float32
            # roundings, so a phase test such as T2 > t decides as in the double design.
            self.params_vec = [prog.param_defaults[f.name] for f in prog.params]
        else:
            self.params_vec = [getattr(py.params, f.name) for f in prog.params]

    def reset(self) -> None:
        self.py.reset()
        if self.c:
            self.c.reset()

    def step(self, inputs: dict[str, float]):
        before = self.py.state()
        s_py, o_py = self.py.step(inputs)
        after = self.py.state()
        if self.c:
            s_c, o_c = self.c.step(inputs)
            self.cmp_c.steps += 1
            self.cmp_c.status_mismatch += int(s_c != s_py)
            for n in o_py:
                self.cmp_c.add(n, o_c[n], o_py[n])
            for n, v in self.c.state().items():
                self.cmp_c.add("st." + n, float(v), float(after[n]))
        if self.cmp_ca is not None and s_py == 0:
            x = [float(before[f.name]) for f in self.prog.state]
            u = [to_float32(inputs[f.name]) if self.single else inputs[f.name] for f in self.prog.inputs]
            outs, nxt = self.f(x, self.params_vec, u)
            outs, nxt = np.array(outs).ravel(), np.array(nxt).ravel()
            self.cmp_ca.steps += 1
            for i, fo in enumerate(self.prog.outputs):
                self.cmp_ca.add(fo.name, float(outs[i]), o_py[fo.name])
            for i, fs in enumerate(self.prog.state):
                self.cmp_ca.add("st." + fs.name, float(nxt[i]), float(after[fs.name]))
        return s_py, o_py


def random_inputs(names: list[str], steps: int, seed: int) -> list[dict[str, float]]:
    """Random but plausible samples: positions in -10..30 um, velocities to +-3e3 um/s..."""
    rng = random.Random(seed)
    scale = {"y": (-10, 30), "v": (-3e3, 3e3), "xd": (0, 20), "xd_dot": (-7e2, 7e2), "xd_ddot": (-4e4, 4e4)}
    return [{n: rng.uniform(*scale.get(n, (-1, 1))) for n in names} for _ in range(steps)]


def tolerances(single: bool, libm_float: bool) -> tuple[float, float]:
    """(C vs Python, CasADi vs Python) tolerances, relative to each field's range (see above)."""
    if not single:
        return TOL_C, TOL_CASADI
    return (TOL_C if libm_float else TOL_SINGLE), TOL_SINGLE


def verify(gen_dir: str | Path, steps: int = 10_000, seed: int = 0, compiler: str = "gcc",
           cflags: list[str] | None = None, with_casadi: bool = True,
           reference_libm: bool = True) -> list[Comparison]:
    """Closed loop (plant simulation) and random inputs; C and CasADi against the reference.

    ``reference_libm=False`` makes a single-precision reference use the float32 rounding of
    the double math functions instead of the C library's float functions (and so the looser
    C-vs-Python tolerance).
    """
    from .simulate import simulate_sampled

    gen_dir = Path(gen_dir)
    m, design, prog = load_checked(gen_dir)  # bad input (ManifestError, exit 2) before any check
    f = step_function(prog) if with_casadi else None
    py = PyStepper(gen_dir)
    c = CStepper(gen_dir, compiler, cflags)
    single = m["precision"] == "float"
    if single:
        py.mod.use_libm(reference_libm)
    tol_c, tol_ca = tolerances(single, getattr(py.mod, "LIBM_FLOAT", False))
    what = "float32 " if single else ""
    twin = "CasADi (float64 twin)" if single else "CasADi"
    results = []
    for label, mode in (("closed loop", "loop"), ("random inputs", "random")):
        cmp_c = Comparison(f"{what}C ({compiler}) vs Python reference, {label}", tol_c)
        cmp_ca = Comparison(f"{twin} vs {what}Python reference, {label}", tol_ca) if with_casadi else None
        lock = Lockstep(py, c, f, prog, cmp_c, cmp_ca)
        if mode == "loop":
            simulate_sampled(design, t_end=steps * design.Ts, stepper=lock)
        else:
            lock.reset()
            for inp in random_inputs(py.inputs, steps, seed):
                lock.step(inp)
        results += [cmp_c] + ([cmp_ca] if cmp_ca else [])
    return results
