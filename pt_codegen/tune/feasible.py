"""Which candidates ``tune`` may simulate and choose: every checkable condition holds.

A candidate is feasible when

1. the design with its gains loads (every key's range and the scheme's cross checks, e.g. T1 < T2);
2. every gating row of ``pt-codegen conditions`` that can be checked holds: the rows ``generate``'s
   gate reads (:func:`pt_codegen.analysis.conditions.check_design` with ``full=False``, through the
   sweep's cached :func:`pt_codegen.sweep.outcome.gating_rows`): the Lyapunov gain conditions, the
   implicit law's rows, the zoh observer map, the sampled closed loop from the generated step's
   Jacobian;
3. every deployed-loop row holds (:func:`pt_codegen.analysis.conditions.deployed_rows`: the
   generated step's predicted b0 and a0 intervals over the gain band and its delay margin, the
   rows of :mod:`pt_codegen.analysis.conditions.margins`), the delay margin only on request
   (:data:`ON_REQUEST`, ``--require-delay-margin``): it is the tolerance of an UNPLANNED
   one-sample delay, which the objective leaves out and the law's ``design.miss_gain`` provides
   (the paper's gains fail it on sim-a: 0.54 samples); its status is reported either way.

Rows that need a simulation to be checked (status "cannot be checked") are not counted.  An
infeasible candidate is never simulated and never chosen: the sampler is told :data:`INFEASIBLE`
with a violated constraint (it is penalised), and the best point is taken among feasible ones.

The constraint is graded, the same rule for every scheme: the sum over the failing rows of how
far each fails, in decades (:func:`row_violation`): |log10(lhs / rhs)| of the row's relation, lhs
its first number, rhs the relation's right side when that is a number (a spectral radius < 1),
else the row's second number (k2 > the D~_eff bound; rho0 > rho0_min); a row whose figures are not
two positive numbers counts :data:`UNGRADED`, a refused design :data:`REFUSED`.  Optuna's TPE
sampler ranks infeasible trials by this sum, so from an infeasible start it moves toward the
feasible region instead of seeing one flat violation.

The deployed rows are computed from the start design's built step with the candidate's run-time
values in ``param_defaults``: every searched key is a run-time member of the step
(:mod:`.space`), so its statement list is the same (``tests/test_tune.py`` checks it against a
fresh build).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from pt_codegen.analysis.conditions import HOLDS, UNCHECKED, deployed_rows
from pt_codegen.core.spec import DesignError
from pt_codegen.design.design import Design
from pt_codegen.ir.statements import StepProgram
from pt_codegen.lowering.discretize import with_run_time_values
from pt_codegen.sweep.outcome import gating_rows

#: Deployed-loop rows that gate a candidate only when asked for (see the module docstring).
ON_REQUEST = ("sampled.generated.delay_margin",)
#: What the sampler is told for an infeasible candidate (never simulated).
INFEASIBLE = 1e9
#: Violation [decades] of a failing row whose figures do not give two positive numbers.
UNGRADED = 1.0
#: Violation of a candidate refused by the design's own checks or whose rows cannot be evaluated.
REFUSED = 100.0
#: The least violation of a failing row (a row failing at equality still counts).
FLOOR = 1e-3


@dataclass(frozen=True)
class Verdict:
    """A candidate's conditions: every checked row's status, the failing ones, why not loaded."""

    statuses: dict  # row key -> status
    failing: tuple[str, ...]
    error: str = ""
    violations: tuple[float, ...] = ()  # of each failing row, in decades (row_violation)

    @property
    def ok(self) -> bool:
        return not self.error and not self.failing

    @property
    def violation(self) -> float:
        """The graded constraint value: 0 when feasible, > 0 otherwise (module docstring)."""
        if self.error:
            return REFUSED
        return float(sum(self.violations)) if self.failing else 0.0


def _number(text) -> float | None:
    try:
        x = float(text)
    except (TypeError, ValueError):
        return None
    return x if np.isfinite(x) and x > 0 else None


def row_violation(row) -> float:
    """How far a failing row fails, in decades (module docstring): |log10(lhs / rhs)|."""
    nums = [_number(v) for _, v in row.values]
    rel = row.symbolic
    rhs = _number(rel.rhs) if isinstance(rel, sp.core.relational.Relational) and rel.rhs.is_number else None
    if rhs is None and len(nums) > 1:
        rhs = nums[1]
    lhs = nums[0] if nums else None
    if lhs is None or rhs is None:
        return UNGRADED
    return max(FLOOR, abs(float(np.log10(lhs / rhs))))


def candidate(base: Design, values: dict[str, float]) -> Design:
    """The base design with the candidate's values (``section.key`` -> value); DesignError if refused."""
    return base.with_values("tune candidate", **{k.replace(".", "__", 1): v for k, v in values.items()})


def check(base: Design, values: dict[str, float], prog: StepProgram, all_rows: bool = False,
          require: tuple[str, ...] = ()) -> Verdict:
    """The verdict of the candidate ``values`` on ``base`` (``prog``: base's built step); the
    deployed rows are computed only once the gating rows hold, unless ``all_rows`` (the report);
    ``require``: rows of :data:`ON_REQUEST` that gate too."""
    try:
        design = candidate(base, values)
    except DesignError as exc:
        return Verdict({}, (), str(exc).replace("tune candidate: ", ""))
    statuses: dict[str, str] = {}
    try:
        rows = list(gating_rows(design))
        if all_rows or all(r.status in (HOLDS, UNCHECKED) for r in rows):  # the deployed rows only when the gate passed
            rows += deployed_rows(design, with_run_time_values(prog, design))
    except (DesignError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        return Verdict({}, (), f"the conditions cannot be evaluated: {type(exc).__name__}: {exc}")
    failing = []
    skip = set(ON_REQUEST) - set(require)
    for r in rows:
        if r.status != UNCHECKED:
            statuses[r.key] = r.status
            if r.status != HOLDS and r.key not in skip:
                failing.append(r)
    return Verdict(statuses, tuple(r.key for r in failing), violations=tuple(row_violation(r) for r in failing))
