"""What a sweep runs: the ``--grid`` axes, what each swept key changes, and run i's values.

A key is written as in a design file (``controller.k0``, ``plant.a0``, ``scenario.d_amplitude``),
plus three that only a sweep has: ``scenario.x0.1`` and ``scenario.x0.2`` (the components of the
initial state ``scenario.x0``) and ``sim.noise_std`` (Gaussian noise on the measured position, um).

Each key falls in one of these classes:

* ``param``: a member of the generated step's params struct (a gain, a time, a limit): set at
  run time, one build serves every value;
* ``plant``: ``plant.a0``, ``a1``, ``b0`` change the TRUE plant only (the controller keeps its
  model, folded in the generated code), unless ``retune``: then they are ``build`` keys too;
* ``signal``: the scenario's reference, disturbance and ``t_end`` (tabulated once per value);
* ``state``: the initial plant state; ``noise``: the sensor noise;
* ``stage``: a parameter of the simulated stage (``stage.bw_alpha``, ``stage.noise_rms``, ...;
  ``--plant stage`` only);
* ``build``: folded into the generated code (``design.Ts``, the discretization, the zoh pole
  pattern, ...): one generated design and one build per distinct value.

Runs are numbered 0..N-1 and run i's values are a function of i alone (mixed radix over the grid,
the last axis fastest; a Monte Carlo sample drawn from ``numpy.random.default_rng([seed, i])``),
so no list of runs is ever held and the results do not depend on how the runs are split.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from pt_codegen.design.design import Design, specs_for
from pt_codegen.core.spec import DesignError

EXTRA_KEYS = {"scenario.x0.1": "state", "scenario.x0.2": "state", "sim.noise_std": "noise"}
STAGE_PREFIX = "stage."
PLANTS = ("model", "stage")
TRUE_PLANT = ("plant.a0", "plant.a1", "plant.b0")
SIGNAL_PREFIX = "scenario."
#: The most runs a sweep may have (grid points or Monte Carlo samples), checked before anything
#: is allocated: a 1e7-run sweep takes hours on one machine.
MAX_RUNS = 10_000_000
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE = re.compile(rf"^({_NUM}):({_NUM})(?::(\d+))?(?::(log))?$")


@dataclass(frozen=True)
class Axis:
    """One ``--grid`` entry: a list of values, or a range lo..hi (n points; log-spaced)."""

    key: str
    values: tuple  # the grid points (the list, or the range's n points)
    lo: float | None = None
    hi: float | None = None
    log: bool = False

    @property
    def is_range(self) -> bool:
        return self.lo is not None

    def sample(self, rng: np.random.Generator):
        """One Monte Carlo draw: uniform (log-uniform) over the range, or one of the values."""
        if self.is_range:
            if self.log:
                return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))
            return float(rng.uniform(self.lo, self.hi))
        return self.values[int(rng.integers(len(self.values)))]


def _bad(text: str, why: str) -> DesignError:
    return DesignError(f"--grid {text!r}: {why}; expected KEY=V1,V2,... or KEY=lo:hi:n[:log]")


def parse_axis(text: str, kinds: dict[str, str], monte_carlo: bool = False) -> Axis:
    """Parse ``KEY=V1,V2,...`` or ``KEY=lo:hi:n[:log]`` (``n`` optional with ``monte_carlo``);
    ``kinds``: the accepted keys and their value kind ('str' or a number kind)."""
    if "=" not in text:
        raise _bad(text, "no '='")
    key, spec = (p.strip() for p in text.split("=", 1))
    if key not in kinds:
        near = sorted(k for k in kinds if k.split(".")[-1] == key.split(".")[-1]) or sorted(kinds)
        raise DesignError(f"--grid {text!r}: unknown key {key!r}; allowed: {', '.join(near)}")
    if not spec:
        raise _bad(text, "no values")
    m = _RANGE.match(spec)
    if ":" in spec:
        if kinds[key] == "str" or not m:
            raise _bad(text, "not a range lo:hi:n[:log] of numbers" + (f" ({key} takes words)" if kinds[key] == "str" else ""))
        lo, hi, n, log = float(m[1]), float(m[2]), m[3], bool(m[4])
        if n is None and not monte_carlo:
            raise _bad(text, "a grid range needs its number of points n")
        n = int(n) if n is not None else 2
        if n > MAX_RUNS:
            raise _bad(text, f"n = {n} points; allowed: 1 to {MAX_RUNS} (the most runs a sweep may have)")
        if n < 1 or (n > 1 and not lo < hi) or (n == 1 and lo != hi):
            raise _bad(text, f"need lo < hi and n >= 2 (or n = 1 and lo = hi); got lo = {lo!r}, hi = {hi!r}, n = {n}")
        if log and lo <= 0:
            raise _bad(text, "a log range needs lo > 0")
        pts = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
        return Axis(key, tuple(float(x) for x in pts), lo, hi, log)
    parts = [p.strip() for p in spec.split(",")]
    if len(parts) > MAX_RUNS:
        raise _bad(text, f"{len(parts)} values; allowed: at most {MAX_RUNS}")
    if any(not p for p in parts):
        raise _bad(text, "an empty value")
    if kinds[key] == "str":
        return Axis(key, tuple(parts))
    try:
        return Axis(key, tuple(float(p) for p in parts))
    except ValueError:
        raise _bad(text, f"{key} takes numbers") from None


def key_kinds(design: Design, plant: str = "model") -> dict[str, str]:
    """Every key a sweep of ``design`` accepts -> its value kind (``plant``: model or stage)."""
    from pt_codegen.sweep.cstage import STAGE_KEYS

    kinds = {p: s.kind for p, s in specs_for(design.scheme).items()
             if s.kind != "vector2" and p not in ("design.name", "design.description", "design.precision")}
    kinds.update({k: "real" for k in EXTRA_KEYS})
    if plant == "stage":
        kinds.update({STAGE_PREFIX + k: "real" for k in STAGE_KEYS})
    return kinds


def check_plant_keys(texts: list[str], plant: str) -> None:
    """Refuse a ``--grid`` key the plant does not have: ``stage.*`` without ``--plant stage``; the
    scenario's disturbance and ``sim.noise_std`` with it (the stage's only disturbance is its
    hysteresis and clipping; its sensor noise is ``stage.noise_rms``)."""
    for text in texts:
        key = text.split("=", 1)[0].strip()
        if key.startswith(STAGE_PREFIX) and plant != "stage":
            raise DesignError(f"--grid {text!r}: {key} is a key of the simulated stage; give --plant stage")
        if plant == "stage" and (key == "sim.noise_std" or key.startswith("scenario.d_")):
            alt = "stage.noise_rms (the stage's sensor noise, um)" if key == "sim.noise_std" else \
                "stage.* keys (its only disturbance is the hysteresis and the voltage clipping)"
            raise DesignError(f"--grid {text!r}: the simulated stage (--plant stage) does not use {key}; "
                              f"allowed instead: {alt}")


def classify(key: str, runtime: set[str], retune: bool) -> str:
    """The class of ``key`` (see the module docstring); ``runtime``: the params struct's members."""
    if key in EXTRA_KEYS:
        return EXTRA_KEYS[key]
    if key.startswith(STAGE_PREFIX):
        return "stage"
    if key in TRUE_PLANT:
        return "build" if retune else "plant"
    if key.startswith(SIGNAL_PREFIX):
        return "signal"
    if key.split(".", 1)[1] in runtime and not key.startswith("design."):
        return "param"
    return "build"


def design_overrides(point: dict, base: Design, retune: bool) -> dict[str, object]:
    """``section__key`` overrides of the controller's design for a run (everything swept but
    the true plant without ``retune``, the sensor noise and the x0 components, which become
    ``scenario.x0``)."""
    out: dict[str, object] = {}
    x0 = list(base.get("scenario.x0"))
    for key, v in point.items():
        if key in ("scenario.x0.1", "scenario.x0.2"):
            x0[int(key[-1]) - 1] = v
        elif key == "sim.noise_std" or key.startswith(STAGE_PREFIX) or (key in TRUE_PLANT and not retune):
            continue
        else:
            out[key.replace(".", "__", 1)] = v
    if "scenario.x0.1" in point or "scenario.x0.2" in point:
        out["scenario__x0"] = x0
    return out


@dataclass(frozen=True)
class Plan:
    """The runs of a sweep: a full grid over ``axes``, or ``samples`` Monte Carlo draws."""

    axes: tuple[Axis, ...]
    samples: int | None = None
    seed: int = 0

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def __len__(self) -> int:
        if self.samples is not None:
            return self.samples
        return math.prod(len(a.values) for a in self.axes)

    def point(self, i: int) -> dict:
        """Run i's value of every swept key."""
        if self.samples is not None:
            rng = np.random.default_rng([self.seed, i])
            return {a.key: a.sample(rng) for a in self.axes}
        out = {}
        for a in reversed(self.axes):
            i, j = divmod(i, len(a.values))
            out[a.key] = a.values[j]
        return {a.key: out[a.key] for a in self.axes}

    def noise_seed(self, i: int) -> int:
        """The sensor-noise seed of run i (a function of the sweep's seed and i)."""
        return int(np.random.SeedSequence([self.seed, i, 1]).generate_state(1, np.uint64)[0])


def check_values(plan: Plan, base: Design, retune: bool) -> None:
    """Refuse (DesignError naming the key and its range) a value the design would refuse: every
    list value and both ends of every range, each on the base design."""
    for a in plan.axes:
        vals = (a.lo, a.hi) if a.is_range else a.values
        for v in vals:
            if a.key == "sim.noise_std":
                if not (isinstance(v, float) and math.isfinite(v) and v >= 0):
                    raise DesignError(f"--grid {a.key}: value {v!r} out of range; allowed: >= 0 (um)")
                continue
            if a.key.startswith(STAGE_PREFIX):
                from pt_codegen.sweep.cstage import stage_for, stage_problem

                why = stage_problem(stage_for(base, {}, {a.key[len(STAGE_PREFIX):]: v}, 1))
                if why:
                    raise DesignError(f"--grid {a.key}={v!r}: out of range: {why}")
                continue
            try:
                base.with_values(**design_overrides({a.key: v}, base, True))
            except DesignError as exc:
                raise DesignError(f"--grid {a.key}={v!r}: {str(exc).replace('<override>: ', '')}") from None
