"""Back-to-back verification of a generated design: C (cffi) against the Python reference,
and CasADi's evaluation of the same symbolic step as a second oracle.

Errors are reported per field as max |a - b| and as that maximum divided by the field's range
(max |reference| over the run; 1 where the field stays at 0), so that a field that crosses zero
does not blow the relative figure up.

Tolerances, and why:
* C vs Python: bit for bit (``BITWISE``).  Both are printed, by independent printers, from one
  lowered list of single operations (:mod:`pt_codegen.lowering`), with the same literals' exact
  bits, in IEEE double, calling the same libm for tanh, exp and cos: every output and state
  field must have the same bit pattern (any NaN matches any NaN: IEEE leaves a NaN's sign and
  payload to the hardware) and the same status at every step.
* CasADi vs Python, 1e-12 of the range beyond each sample's rounding bound: CasADi sums and
  multiplies in its own graph order, so roundings differ by a few ulp per operation; the step is
  evaluated from the reference's state at every sample (no accumulation), and the observer's
  large gains (up to ~1e8) amplify an ulp of the innovation.  Where a field is a sum of terms
  much larger than itself (the ramp estimate's s on exp: terms ~1e4 um/s, s ~4 um/s) those
  roundings reach 2.6e-12 of its range, so a sample whose difference exceeds 1e-12 of the
  largest value seen so far is compared with SAFETY * u * E, E the first-order rounding bound of
  the statements for any evaluation order (:mod:`pt_codegen.backends.casadi.rounding`, evaluated
  by CasADi from the same statements, only for those samples); a difference within it is not
  counted, any other counts against 1e-12 of the range.  Measured with the bound evaluated at
  every sample, over the committed double designs and the ramp exp design: every difference
  within the bound, at most 0.41 of it
  (fteso_csmc exp, random inputs, xh3), so SAFETY = 4 keeps a margin of 2.4 on the bound's own
  rules; a literal wrong in its 11th digit still fails (tests/test_rounding_bound.py), and any
  misprinted operation gives errors of order 1.  CasADi evaluates the statements before
  lowering, so this checks the lowering and both printers.

Single precision (manifest ``precision`` = ``float``):

* C vs Python, bit for bit when the reference calls the C library's own float functions
  (``LIBM_FLOAT``; ctypes, same libm as the compiled C): every other operation is emulated
  exactly (a double + - * / of float32 values, rounded to float32, is the float32 operation).  Without
  the C library's functions the reference uses the float32 rounding of the double functions,
  which differs from glibc's tanhf in ~11 % of arguments by an ulp; those ulps feed the observer
  state, and the tolerance is TOL_SINGLE (measured: 8.9e-6 of d_hat's range, sim-a, 10,000
  closed-loop steps).
* CasADi vs Python, TOL_SINGLE = 1e-3 of the range: CasADi evaluates the step in double (the
  "float64 twin", with the design's double parameters, so phase tests decide as in double)
  from the float32 reference's state and float32-rounded inputs, one step at a time (no
  accumulation); the difference is the float32 rounding of one step: float32's unit roundoff
  6e-8 times the step's amplification (sums of terms up to ~15x the result, e.g. Phi_21*xh1
  against xh2, the Ackermann gain's cancellation, and the implicit law's Newton steps on the
  predicted sliding variable, whose terms reach ~4e3 times it).  Measured over pteso_ptsmc
  sim-a, sim-b, exp x zoh, rk4, euler x implicit, explicit (3000 steps each, every run): at
  most 2.3e-4 (exp, zoh, implicit, st.s_pred), 5.7e-5 for every other; 1e-3 keeps a margin of 4
  while a wrong statement gives errors of order 1.  As in double, a sample's difference within
  SAFETY * 2**-24 * E (the rounding bound with every parameter, constant and literal rounded once
  to float32) is not counted: the ramp estimate on exp forms s_pred from terms ~1e4 times it,
  1.06e-3 of its range (at most 0.16 of the bound).  The statuses must be equal.  Samples whose
  values exceed 2**64 are not compared (``TWIN_RANGE``).
* Both precisions: CasADi compares values only while the estimate is in the operating range
  (``Lockstep._operating``); beyond, the status and the safe outputs of a rejected sample.  A
  status difference there whose accepting side holds a finite value within 2**-40 of the
  largest double (:func:`overflow_edge`) is counted apart, and said, not failed: CasADi's order
  of evaluation overflowed where the reference's did not (or the other way round); C and Python
  still agree bit for bit on it.
"""
from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np

from pt_codegen.backends.casadi.oracle import checked_step_function
from pt_codegen.backends.casadi.rounding import UNIT_ROUNDOFF, UNIT_ROUNDOFF_SINGLE, rounding_bound_function
from pt_codegen.lowering.nodes import to_float32
from pt_codegen.codegen.manifest import load_checked
from pt_codegen.toolchain.steppers import CStepper, PyStepper
from pt_codegen.verify.cases import manifest_check, rejection_run
from pt_codegen.verify.comparison import BITWISE, Comparison, overflow_edge, same_bits  # noqa: F401 (re-exported)

#: The tolerances: C against Python bit for bit; CasADi and float32 as measured (module docstring).
TOL_C = BITWISE
TOL_CASADI = 1e-12
TOL_SINGLE = 1e-3
#: A double sample's CasADi value may differ from the reference's by up to SAFETY * u * E, E
#: the first-order rounding bound of :mod:`pt_codegen.backends.casadi.rounding` (module
#: docstring): 2 for the two evaluations, each within u * E, and 2 for the lowering's rewrites
#: the bound's rules do not count (a reciprocal folded into a product: one rounding more).
SAFETY = 4.0


class Lockstep:
    """Drives the Python reference and compares the C (and CasADi) against it at each step.

    CasADi (:func:`~pt_codegen.backends.casadi.oracle.checked_step_function`) evaluates the
    step from the reference's state before the sample, with the design's own parameter values
    (not the generated defaults, so a default that disagrees with the design shows), status
    and rejected samples included."""

    def __init__(self, py: PyStepper, c: CStepper | None, casadi_fn, prog, cmp_c: Comparison, cmp_ca: Comparison | None,
                 bound_fn=None) -> None:
        self.py, self.c, self.f, self.prog = py, c, casadi_fn, prog
        #: the rounding bound of each output and next state (double designs; None: no allowance)
        self.bound_fn = bound_fn
        if cmp_ca is not None:
            cmp_ca.bounded = bound_fn is not None
        self.cmp_c, self.cmp_ca = cmp_c, cmp_ca
        self.inputs = py.inputs
        self.single = prog.precision == "single"
        # The float64 twin of a float32 design uses the design's (double) values too, so a
        # phase test such as T2 > t decides as in the double design.
        self.params = {f.name: prog.param_defaults[f.name] for f in prog.params}
        #: "full": status, outputs and next state; "status": the status, and the (safe) outputs
        #: of a rejected sample; "off".
        self.casadi_mode = "full"
        self._real = {f.name for f in prog.state if f.ctype == "double"}
        self._pending: list[tuple] = []  # samples queued for CasADi (see flush)
        self._mapped: dict[tuple, object] = {}

    def reset(self) -> None:
        self.py.reset()
        if self.c:
            self.c.reset()

    def compare_init(self) -> None:
        """``init`` with the current parameters in both implementations: states bit for bit."""
        if not self.c:
            return
        self.py.reset()
        self.c.reset()
        for n, v in self.c.state().items():
            self.cmp_c.add("init st." + n, v, self.py.state()[n])

    def _operating(self, before: dict) -> bool:
        """The estimate before the sample is in the operating range: |xh1|, |xh2|, |xh3| within
        the bounds of a position, velocity and acceleration input (y_abs_max, v_abs_max,
        a_abs_max).  Beyond (a diverging run: an estimate of 1e16 um/s^2), values such as the
        implicit law's predicted s, formed by cancelling terms of that size, carry errors of
        the terms' rounding, not the result's; there CasADi checks the status (and the safe
        outputs) only."""
        names = list(self.prog.predict_state)
        keys = ("y_abs_max", "v_abs_max", "a_abs_max")
        for n, k in zip(names, keys):
            bound = self.params.get(k)
            v = float(before[n])
            if bound is not None and math.isfinite(v) and abs(v) > bound:
                return False
        return True

    def state(self) -> dict:
        """The reference's state (the simulation reads the initial command from it)."""
        return self.py.state()

    def set_state(self, values: dict) -> None:
        """The same state in both implementations (a float32 state rounds as C's struct does)."""
        if self.single:
            values = {n: (to_float32(v) if n in self._real else v) for n, v in values.items()}
        self.py.set_state(values)
        if self.c:
            self.c.set_state(values)

    def set_param(self, name: str, value: float) -> None:
        """A run-time parameter in both implementations and in CasADi's evaluation."""
        self.py.set_param(name, value)
        if self.c:
            self.c.set_param(name, value)
        self.params[name] = value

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
                self.cmp_c.add("st." + n, v, after[n])
        if self.cmp_ca is not None and self.casadi_mode != "off":
            self._queue(before, inputs, s_py, o_py, after)
        return s_py, o_py

    #: CasADi evaluates the queued samples in batches of at most this many, by one call of the
    #: step function mapped over them (the same evaluation per sample; one call instead of many).
    BATCH = 4096

    def _queue(self, before, inputs, s_py, o_py, after) -> None:
        """Queue CasADi's evaluation of this sample, with what it is compared against (the
        parameters and the mode as they are now); :meth:`flush` evaluates and compares."""
        x = [float(before[f.name]) for f in self.prog.state]
        u = [to_float32(inputs[f.name]) if self.single else inputs[f.name] for f in self.prog.inputs]
        p = [self.params[f.name] for f in self.prog.params]
        status_only = self.casadi_mode == "status" or not self._operating(before)
        self._pending.append((x, p, u, s_py, o_py, after, status_only))
        if len(self._pending) >= self.BATCH:
            self.flush()

    def flush(self) -> None:
        """Evaluate the queued samples with CasADi and compare each with the reference; call
        before reading the CasADi comparison."""
        if not self._pending:
            return
        batch, self._pending = self._pending, []
        n = len(batch)
        cols = [np.array([b[k] for b in batch], dtype=float).T for k in range(3)]
        status, outs, nxt = (np.array(r) for r in self._mapped_fn(self.f, n)(*cols, 0.0))
        allow = np.zeros((len(self.prog.outputs) + len(self.prog.state), n))
        need = ([i for i, b in enumerate(batch) if self._needs_bound(b, outs[:, i], nxt[:, i])]
                if self.bound_fn is not None else [])
        if need:
            unit = UNIT_ROUNDOFF_SINGLE if self.single else UNIT_ROUNDOFF
            sub = [c[:, need] for c in cols]
            allow[:, need] = SAFETY * unit * np.array(self._mapped_fn(self.bound_fn, len(need))(*sub, 0.0))
        for i, (x, _, _, s_py, o_py, after, status_only) in enumerate(batch):
            self._casadi(x, float(status[0, i]), outs[:, i], nxt[:, i], s_py, o_py, after, status_only, allow[:, i])

    def _mapped_fn(self, fn, n: int):
        """``fn`` mapped over n samples (one call instead of n), cached per (function, n)."""
        key = (id(fn), n)
        if key not in self._mapped:
            self._mapped[key] = fn if n == 1 else fn.map(n, "serial")
        return self._mapped[key]

    def _needs_bound(self, sample, outs, nxt) -> bool:
        """Whether a sample has a value whose difference the tolerance alone may not admit: beyond
        the tolerance times the largest reference value seen so far (the field's range can only
        grow, so a difference within it passes without the rounding bound, which is evaluated
        only for the samples that need it)."""
        _, _, _, s_py, o_py, after, _ = sample
        tol = self.cmp_ca.tolerance
        pairs = [(fo.name, outs[i], o_py[fo.name]) for i, fo in enumerate(self.prog.outputs)]
        pairs += [("st." + fs.name, nxt[i], after[fs.name]) for i, fs in enumerate(self.prog.state)]
        for name, a, ref in pairs:
            a, ref = float(a), float(ref)
            if a == ref or not (math.isfinite(a) and math.isfinite(ref)):
                continue  # equal (or -0.0 against 0.0: no error), or judged by the status and range rules
            if self.cmp_ca.floors is not None:  # judged per sample against max(|ref|, floor)
                scale = max(abs(ref), self.cmp_ca.floors.get(name) or 1.0)
            else:
                stats = self.cmp_ca.fields.get(name)
                scale = max(abs(ref), stats.scale if stats else 0.0)
            if abs(a - ref) > tol * scale:
                return True
        return False

    def _at_edge(self, status, outs, nxt, s_py, o_py, after) -> bool:
        """The side that accepted the sample (status OK) is at the edge of overflow
        (:func:`overflow_edge`): its outputs and real next state."""
        if s_py == 0:
            return overflow_edge([*o_py.values(), *(after[n] for n in self._real)])
        if int(status) == 0:
            return overflow_edge([*outs, *(v for f, v in zip(self.prog.state, nxt) if f.name in self._real)])
        return False

    def _casadi(self, x, status, outs, nxt, s_py, o_py, after, status_only, allow) -> None:
        if self.single and not _in_twin_range(x, outs, nxt):
            self.cmp_ca.skipped += 1
            return
        self.cmp_ca.steps += 1
        if status_only and int(status) != s_py and self._at_edge(status, outs, nxt, s_py, o_py, after):
            self.cmp_ca.overflow_edge += 1
            return
        self.cmp_ca.status_mismatch += int(int(status) != s_py)
        self.cmp_ca.status_only += int(status_only)
        if status_only and s_py == 0:
            return
        # The rounding bound holds for an accepted sample's computed values; a rejected one's
        # outputs are copies or NaN (no allowance).
        allow = allow if s_py == 0 and int(status) == 0 else np.zeros_like(allow)
        n_out = len(self.prog.outputs)
        for i, fo in enumerate(self.prog.outputs):
            self.cmp_ca.add(fo.name, float(outs[i]), o_py[fo.name], float(allow[i]))
        if status_only:
            return
        for i, fs in enumerate(self.prog.state):
            self.cmp_ca.add("st." + fs.name, float(nxt[i]), float(after[fs.name]), float(allow[n_out + i]))


#: A float32 sample is compared with the float64 twin only while every value it reads and
#: writes stays below 2**64 in magnitude: beyond, a float32 product (gains up to ~1e8, squared
#: in places) may overflow where the double one does not, and the status would differ for
#: that reason alone (a diverging design, e.g. euler at the section 4.1 gains, gets there).
TWIN_RANGE = 2.0**64


def _in_twin_range(*vectors) -> bool:
    return all(not (abs(v) > TWIN_RANGE) or not math.isfinite(v) for vec in vectors for v in vec)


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
    from pt_codegen.sim.simulate import simulate_sampled

    gen_dir = Path(gen_dir)
    m, design, prog = load_checked(gen_dir)  # bad input (ManifestError, exit 2) before any check
    f = checked_step_function(prog) if with_casadi else None
    single = m["precision"] == "float"
    bound_fn = rounding_bound_function(prog, rounded_literals=single) if with_casadi else None
    py = PyStepper(gen_dir)
    c = CStepper(gen_dir, compiler, cflags)
    if single:
        py.mod.use_libm(reference_libm)
    tol_c, tol_ca = tolerances(single, getattr(py.mod, "LIBM_FLOAT", False))
    what = "float32 " if single else ""
    twin = "CasADi (float64 twin)" if single else "CasADi"
    results = []
    for label, mode in (("closed loop", "loop"), ("random inputs", "random")):
        cmp_c = Comparison(f"{what}C ({compiler}) vs Python reference, {label}", tol_c)
        cmp_ca = Comparison(f"{twin} vs {what}Python reference, {label}", tol_ca) if with_casadi else None
        lock = Lockstep(py, c, f, prog, cmp_c, cmp_ca, bound_fn)
        if mode == "loop":
            simulate_sampled(design, t_end=steps * design.Ts, stepper=lock)
        else:
            lock.reset()
            for inp in random_inputs(py.inputs, steps, seed):
                lock.step(inp)
        lock.flush()
        results += [cmp_c] + ([cmp_ca] if cmp_ca else [])
    cmp_c = Comparison(f"{what}C ({compiler}) vs Python reference, rejection paths", tol_c)
    floors = {n: fs.scale for n, fs in results[-1].fields.items()} if with_casadi else None
    cmp_ca = Comparison(f"{twin} vs {what}Python reference, rejection paths", tol_ca, floors=floors) if with_casadi else None
    lock = Lockstep(py, c, f, prog, cmp_c, cmp_ca, bound_fn)
    lock.reset()
    inputs = random_inputs(py.inputs, 200, seed + 1)
    for inp in inputs:
        lock.step(inp)
    rejection_run(lock, prog, inputs[-1], seed)
    lock.flush()
    results += [cmp_c] + ([cmp_ca] if cmp_ca else [])
    c_defaults = {n: getattr(c.params, n) for n in prog.param_defaults}
    py_defaults = {n: getattr(py.mod.DEFAULT_PARAMS, n) for n in prog.param_defaults}
    chk = manifest_check(m, design, prog, c_defaults, py_defaults)
    if single and reference_libm and not getattr(py.mod, "LIBM_FLOAT", False):
        chk.problems.append("the float32 reference could not bind the C library's float functions (LIBM_FLOAT is "
                            "False): C and Python cannot be compared bit for bit here")
    results.append(chk)
    return results
