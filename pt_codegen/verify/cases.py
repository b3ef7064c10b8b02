"""What ``pt-codegen verify`` checks besides the two long runs: the rejection paths and the
manifest.

* :func:`rejection_run`: samples that must be rejected or that probe the status logic: every
  input NaN, +inf, -inf and just beyond its bound (either sign), from a settled state; states
  whose next value overflows (random magnitudes up to the type's largest number, random signs:
  CasADi checks the status of each and the safe outputs of the rejected ones; the values of an
  accepted one, sums of terms near the largest number, cancel differently in CasADi's order);
  every real parameter NaN, +inf, 0 and retuned by 2**-30 (not a float32 number) in turn, with
  ``init`` compared too (inputs exactly at their bound are accepted); a state init never wrote
  (every real field NaN, every counter at its largest: memory filled with 0xFF) and each real
  state field NaN alone (the invalid-state status).  C and Python are compared bit for bit (statuses,
  outputs, states), CasADi by its own account of the status logic
  (:mod:`pt_codegen.backends.casadi.oracle`).  A float32 design's overflow samples are not given
  to CasADi: its float64 twin cannot reproduce an intermediate float32 overflow (a product that
  overflows in float32 can come back into range in double, e.g. L1*xt1 + Phi_11*xh1 with
  xh1 ~ FLT_MAX); the status logic is the same lowering for both precisions, so the double
  designs' overflow samples check it.
* :func:`manifest_check`: the manifest against the design it names, regenerated in memory
  (names, Ts, constants, structs, design values), and the defaults compiled into the C and the
  Python reference against the design's values (bit for bit, in the design's precision).
"""
from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass, field

from pt_codegen.core.precision import Precision
from pt_codegen.design.design import Design
from pt_codegen.codegen.emit import manifest
from pt_codegen.ir.statements import StepProgram
from pt_codegen.lowering.nodes import to_float32



@dataclass
class Check:
    """A list of findings; passes when there is none."""

    label: str
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def table(self) -> str:
        head = f"{self.label}: {'PASS' if self.ok else 'FAIL'}"
        return "\n".join([head] + [f"  {p}" for p in self.problems[:20]])


def _bad_values(bound: float | None, single: bool) -> list[float]:
    vals = [math.nan, math.inf, -math.inf]
    if bound is not None and math.isfinite(bound):
        beyond = bound * (1 + 2.0**-20)
        vals += [beyond, -beyond, bound, -bound]  # beyond: rejected; at the bound: accepted
    return [to_float32(v) if single else v for v in vals]


def rejection_run(lock, prog: StepProgram, good: dict[str, float], seed: int = 0, overflow_samples: int = 400) -> None:
    """Feed ``lock`` (a :class:`~pt_codegen.verify.backtoback.Lockstep`, already settled) the samples of
    the module docstring; its comparisons record the results."""
    single = prog.precision == "single"
    bounds = {f.name: lock.params.get(prog.input_limits[f.name]) for f in prog.inputs if f.name in prog.input_limits}
    for f in prog.inputs:
        for bad in _bad_values(bounds.get(f.name), single):
            lock.step(dict(good, **{f.name: bad}))
            lock.step(good)
    rng = random.Random(seed)
    largest = Precision(prog.precision).max
    top = math.log10(largest)
    observer = [f.name for f in prog.state if f.name in prog.predict_state]
    settled = lock.py.state()
    lock.casadi_mode = "off" if single else "status"
    for _ in range(overflow_samples):
        state = dict(settled)
        for n in observer:
            mag = 10.0 ** rng.uniform(0.0, top)
            state[n] = math.copysign(min(mag, largest), rng.choice((-1.0, 1.0)))
        lock.set_state(state)
        lock.step(good)
    lock.casadi_mode = "full"
    lock.set_state(settled)
    for f in prog.params:
        keep = lock.params[f.name]
        for bad in (math.nan, math.inf, 0.0, keep * (1 + 2.0**-30)):
            lock.set_param(f.name, bad)
            lock.compare_init()
            lock.set_state(settled)
            lock.step(good)
        lock.set_param(f.name, keep)
    filled = {f.name: (math.nan if f.ctype == "double" else 2**32 - 1) for f in prog.state}
    for state in [filled] + [dict(settled, **{f.name: math.nan}) for f in prog.state if f.ctype == "double"]:
        lock.set_state(state)
        lock.step(good)
    lock.set_state(settled)


def manifest_check(m: dict, design: Design, prog: StepProgram, c_defaults: dict, py_defaults: dict) -> Check:
    """The manifest, the C's and the reference's defaults against the design (see above)."""
    from pt_codegen.backends.c import CConfig

    chk = Check("manifest and defaults vs the design they name")
    fresh = json.loads(json.dumps(manifest(prog, design, CConfig(precision=design.precision))))
    for key in sorted(set(fresh) | set(m)):
        if fresh.get(key) != m.get(key):
            chk.problems.append(f"manifest {key!r}: {json.dumps(m.get(key))[:120]} (the design gives {json.dumps(fresh.get(key))[:120]})")
    single = prog.precision == "single"
    for name, value in prog.param_defaults.items():
        want = to_float32(value) if single else float(value)
        for who, got in (("C", c_defaults.get(name)), ("Python", py_defaults.get(name))):
            if got is None or not _same(float(got), want):
                chk.problems.append(f"{who} default {name} = {got!r}, the design gives {want!r}")
    return chk


def _same(a: float, b: float) -> bool:
    return (a != a and b != b) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))
