"""What a back-to-back comparison records: per-field error statistics against a reference, the
status differences, and the samples set apart (:class:`Comparison`), with the bit-for-bit test
(:func:`same_bits`) and the overflow edge (:func:`overflow_edge`).  :mod:`.backtoback` drives
the implementations and fills them."""
from __future__ import annotations

import math
import struct
import sys
from dataclasses import dataclass, field


#: The tolerance of a bit-for-bit comparison (every field's bit pattern equal).
BITWISE = 0.0


def same_bits(a: float, b: float) -> bool:
    """Bitwise equal as IEEE doubles (a float32 value is exact in a double), any NaN matching
    any NaN; integers equal."""
    if isinstance(a, int) and isinstance(b, int):
        return a == b
    a, b = float(a), float(b)
    if a == b and a != 0.0:  # equal nonzero doubles have one bit pattern (only 0.0 == -0.0 differ)
        return True
    if a != a or b != b:
        return a != a and b != b
    return struct.pack("<d", a) == struct.pack("<d", b)


@dataclass
class FieldStats:
    """Errors of one field.  Without ``floor`` the relative error is the largest error over the
    field's range (max |reference|); with ``floor`` (a run whose values span hundreds of
    decades, the rejection paths) it is the largest of |error| / max(|reference|, floor) per
    sample, ``floor`` being the field's range in an ordinary run."""

    max_abs: float = 0.0
    scale: float = 0.0
    differ: int = 0  # samples whose bit patterns differ
    floor: float | None = None
    max_rel: float = 0.0
    #: samples that differ by no more than their ``allowance`` (the rounding bound), and the
    #: largest error of those that differ by more: only these count against the tolerance.
    in_bound: int = 0
    beyond_abs: float = 0.0
    use: float = 0.0  # the largest error / allowance over the samples within it


    def add(self, a: float, ref: float, allowance: float = 0.0) -> None:
        if a == ref and a != 0:  # the common case: equal nonzero values have one bit pattern
            r = abs(ref)
            if r > self.scale and r != math.inf:
                self.scale = float(r)
            return
        if not same_bits(a, ref):
            self.differ += 1
            d = abs(float(a) - float(ref))
            self.max_abs = max(self.max_abs, d) if math.isfinite(d) else math.inf
            if d <= allowance:
                self.in_bound += 1
                self.use = max(self.use, d / allowance) if allowance > 0 else self.use
            else:
                self.beyond_abs = max(self.beyond_abs, d) if math.isfinite(d) else math.inf
                if self.floor is not None:
                    r = d / max(abs(ref), self.floor, 1e-300) if math.isfinite(d) else math.inf
                    self.max_rel = max(self.max_rel, r)
        if math.isfinite(ref):
            self.scale = max(self.scale, abs(ref))

    @property
    def rel(self) -> float:
        """The largest error beyond the rounding bound, relative (see the class docstring)."""
        if self.floor is not None:
            return self.max_rel
        return self.beyond_abs / self.scale if self.scale > 0 else self.beyond_abs


#: A sample whose accepting side (the evaluation that returned OK) holds a finite value within
#: 2**EDGE_EXP of the largest double sits at the edge of overflow: the step multiplies values by
#: gains up to about 2**40 (k2 = 1e6, the bounds up to 1e12), so the other evaluation order may
#: overflow where this one did not.  There a status difference between CasADi and the reference
#: says which order overflowed, not whether the status logic is right (that logic is compared bit
#: for bit between C and Python on every sample).
EDGE_EXP = -40


def overflow_edge(values) -> bool:
    """Every value finite and the largest within 2**EDGE_EXP of the largest double."""
    vals = [abs(float(v)) for v in values]
    return all(math.isfinite(v) for v in vals) and max(vals, default=0.0) > sys.float_info.max * 2.0**EDGE_EXP


@dataclass
class Comparison:
    """Per-field error statistics of one pair of implementations on one input sequence."""

    label: str
    tolerance: float
    steps: int = 0
    fields: dict[str, FieldStats] = field(default_factory=dict)
    status_mismatch: int = 0
    floors: dict[str, float] | None = None
    skipped: int = 0  # samples not compared (float32 twin out of its range, see TWIN_RANGE)
    status_only: int = 0  # samples compared by status and safe outputs only (see Lockstep._operating)
    overflow_edge: int = 0  # status differences at the edge of overflow (see overflow_edge)
    #: Samples are given a rounding bound (an allowance within which a difference is not an
    #: error; :mod:`pt_codegen.backends.casadi.rounding`).
    bounded: bool = False

    def add(self, name: str, a: float, ref: float, allowance: float = 0.0) -> None:
        if name not in self.fields:
            floor = None if self.floors is None else (self.floors.get(name) or 1.0)
            self.fields[name] = FieldStats(floor=floor)
        self.fields[name].add(a, ref, allowance)

    @property
    def ok(self) -> bool:
        if self.status_mismatch:
            return False
        if self.tolerance == BITWISE:
            return all(f.differ == 0 for f in self.fields.values())
        return all(f.rel <= self.tolerance for f in self.fields.values())

    def table(self) -> str:
        how = "bit for bit" if self.tolerance == BITWISE else f"tolerance {self.tolerance:g} of each field's range"
        if self.bounded:
            how += " beyond each sample's rounding bound"
        lines = [f"{self.label}: {self.steps} steps, {how} -> {'PASS' if self.ok else 'FAIL'}",
                 f"  {'field':<12} {'max abs err':>12} {'max rel err':>12} {'range':>12} {'differ':>7}"
                 + (f" {'in bound':>8} {'bound use':>9}" if self.bounded else "")]
        for n, f in self.fields.items():
            lines.append(f"  {n:<12} {f.max_abs:12.3e} {f.rel:12.3e} {f.scale:12.3e} {f.differ:7d}"
                         + (f" {f.in_bound:8d} {f.use:9.2e}" if self.bounded else ""))
        if self.bounded:
            lines.append("  (max rel err: the largest error not admitted by a rounding bound, over the range; in bound: "
                         "samples beyond the tolerance of the range seen so far that their bound admitted; bound use: "
                         "their largest error / bound)")
        if self.status_mismatch:
            lines.append(f"  status codes differed at {self.status_mismatch} steps")
        if self.status_only:
            lines.append(f"  {self.status_only} samples outside the operating range: status (and safe outputs) compared only")
        if self.overflow_edge:
            lines.append(f"  {self.overflow_edge} samples at the edge of overflow (the accepting side's largest value within "
                         f"2**{EDGE_EXP} of the largest double): which order of evaluation overflows decides the status there; "
                         "not counted as a status difference")
        if self.skipped:
            lines.append(f"  {self.skipped} samples beyond the float64 twin's range (|value| > 2**64) not compared")
        return "\n".join(lines)
