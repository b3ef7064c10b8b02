"""The PIL test vectors: a closed-loop input trace recorded from the Python reference, and the
reference's status, outputs and state on it (the values the target must reproduce)."""
from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from pt_codegen.toolchain.build import load_manifest
from pt_codegen.design.design import Design, design_from_values
from pt_codegen.lowering.discretize import build_step
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.steppers import PyStepper

PHASES = ("early", "transient", "steady")


def design_of(gen_dir: Path) -> Design:
    m = load_manifest(gen_dir)
    return design_from_values(m["design"], m["preset"], m["design_values"], f"{gen_dir}/manifest.json")


def phase_bounds(design: Design) -> tuple[int, int]:
    """(first sample with t >= min(T1, T2), first with t >= max(T1, T2)); (0, 0) without a horizon."""
    horizon = build_step(design).time_horizon
    if horizon is None:
        return 0, 0
    parts = horizon.args if isinstance(horizon, sp.Max) else (horizon,)
    values = sorted(float(a.subs({s: design.param(str(s)) for s in a.free_symbols})) for a in parts)
    ts = design.Ts
    ks = []
    for v in (values[0], values[-1]):
        k = 0
        while ts * k < v:  # the generated counter's own test: Ts*tick < T
            k += 1
        ks.append(k)
    return ks[0], ks[1]


def phase_of(k: int, bounds: tuple[int, int]) -> str:
    return "early" if k < bounds[0] else "transient" if k < bounds[1] else "steady"


class _Recorder:
    def __init__(self, inner: PyStepper) -> None:
        self.inner, self.inputs, self.rows = inner, inner.inputs, []

    def reset(self) -> None:
        self.inner.reset()

    def step(self, inputs: dict[str, float]):
        self.rows.append([float(inputs[n]) for n in self.inputs])
        return self.inner.step(inputs)

    def __getattr__(self, name: str):  # state(), params ... of the wrapped stepper
        return getattr(self.inner, name)


@dataclass
class Trace:
    names: list[str]  # input fields, manifest order
    rows: list[list[float]]  # inputs per sample
    statuses: list[int]
    records: list[dict[str, float]]  # reference outputs and state per sample ("out.u", "st.xh1", ...)
    bounds: tuple[int, int]


def record(gen_dir: Path, steps: int) -> Trace:
    """Close the loop with the Python reference over ``steps`` samples; replay the recorded
    inputs through a fresh reference, keeping every status, output and state."""
    design = design_of(gen_dir)
    rec = _Recorder(PyStepper(gen_dir))
    simulate_sampled(design, t_end=steps * design.Ts, stepper=rec)
    rows = rec.rows[:steps]
    ref = PyStepper(gen_dir)
    statuses, records = [], []
    for row in rows:
        status, out = ref.step(dict(zip(rec.inputs, row)))
        statuses.append(status)
        records.append({**{f"out.{k}": v for k, v in out.items()}, **{f"st.{k}": v for k, v in ref.state().items()}})
    return Trace(rec.inputs, rows, statuses, records, phase_bounds(design))


_FMT = {"float": "<f", "double": "<d", "uint32_t": "<I", "int32_t": "<i"}


def pack_inputs(trace: Trace, real: str) -> bytes:
    fmt = "<" + ("f" if real == "float" else "d") * len(trace.names)
    return struct.pack("<I", len(trace.rows)) + b"".join(struct.pack(fmt, *r) for r in trace.rows)


def bits(value: float | int, ctype: str) -> int:
    """The bit pattern of ``value`` stored as ``ctype`` (uint32 for float, uint64 for double)."""
    raw = struct.pack(_FMT[ctype], value)
    return int.from_bytes(raw, "little")


def field_size(ctype: str) -> int:
    return struct.calcsize(_FMT[ctype])
