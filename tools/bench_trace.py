"""The benchmark's input: the committed designs, and the closed-loop input trace every
implementation of a step is timed on (recorded once from the Python reference)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from pt_codegen.design.design import Design, design_from_values
from pt_codegen.lowering.discretize import build_step
from pt_codegen.sim.simulate import simulate_sampled
from pt_codegen.toolchain.build import load_manifest
from pt_codegen.toolchain.steppers import PyStepper


def designs(root: Path) -> list[Path]:
    """Every generated design folder under ``root`` (one with a manifest.json), sorted."""
    return sorted(p for p in root.iterdir() if (p / "manifest.json").is_file())


def design_of(gen_dir: Path) -> Design:
    m = load_manifest(gen_dir)
    return design_from_values(m["design"], m["preset"], m["design_values"], f"{gen_dir}/manifest.json")


@dataclass
class Trace:
    """Recorded inputs of one closed-loop run: ``rows[k]`` in the manifest's input order."""

    names: list[str]
    rows: list[list[float]]
    transient: int  # samples with t_k < max(T1, T2)
    early: int  # samples with t_k < min(T1, T2)


class _Recorder:
    """A stepper that records every input it passes on to the Python reference."""

    def __init__(self, inner: PyStepper) -> None:
        self.inner, self.inputs, self.rows = inner, inner.inputs, []

    def reset(self) -> None:
        self.inner.reset()

    def step(self, inputs: dict[str, float]):
        self.rows.append([float(inputs[n]) for n in self.inputs])
        return self.inner.step(inputs)


def phase_times(design: Design) -> tuple[float, float]:
    """(min, max) of the times in the step's horizon max(T1, T2), or (0, 0) without one (the
    scheme's gains do not depend on time: every sample is steady)."""
    horizon = build_step(design).time_horizon
    if horizon is None:
        return 0.0, 0.0
    parts = horizon.args if isinstance(horizon, sp.Max) else (horizon,)
    values = [float(a.subs({s: design.param(str(s)) for s in a.free_symbols})) for a in parts]
    return min(values), max(values)


def record_trace(design: Design, gen_dir: Path, min_steady: int) -> Trace:
    """Inputs of the sampled closed loop over the scenario (longer if the steady part is short)."""
    first, horizon = phase_times(design)
    ts = design.Ts
    k_tr = k_early = 0
    while ts * k_tr < horizon:  # the same test as the generated counter: Ts*tick < max(T1, T2)
        k_tr += 1
    while ts * k_early < first:
        k_early += 1
    n = max(int(round(design.get("scenario.t_end") / ts)), k_tr + min_steady)
    rec = _Recorder(PyStepper(gen_dir))
    simulate_sampled(design, t_end=n * ts, stepper=rec)
    return Trace(rec.inputs, rec.rows[:n], k_tr, k_early)
