"""The simulated stage of :mod:`pt_codegen.model.stage` as the batch simulator's plant (``--plant stage``).

The stage's equations are not retyped: :data:`pt_codegen.model.stage.EQUATIONS` (the very expressions
the Python stage lambdifies: the Bouc-Wen slope dh/dV, the mechanics, the nominal model's x2')
are lowered by :mod:`pt_codegen.lowering` and printed by the project's C printer.  What is
written here is the procedure around them, step for step as :class:`pt_codegen.model.stage.PiezoStage`
and :func:`pt_codegen.sim.experiment.simulate_on_stage` do it, per sample k (t_k = k*Ts):

* measure: y = q*round((x1 + noise_rms*z_k)/q) (round half to even, as Python's ``round``);
  z_k is the k-th standard normal of ``numpy.random.default_rng(seed)`` (drawn by the worker:
  the same numbers as the stage's own Generator);
* the step with y, xd, xd', xd'' (no velocity: the stage measures position only);
* V = clip(gain*u, v_min, v_max); h follows the operator from the old V to the new one
  (:func:`pt_codegen.model.stage.bouc_wen_jump`: RK4 in V, steps of at most dv_max); the mechanics
  are integrated with ``substeps`` RK4 sub-steps with V and h held;
* recorded: x1, x2 before the sample's integration, u, dhat, and d = the stage's x2' minus the
  nominal model's at the state after it (``PiezoStage.lumped_disturbance``).

Its traces equal ``simulate_on_stage``'s bit for bit (``tests/test_sweep_stage.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import sympy as sp

from pt_codegen.core.templates import render_template, templates_dir
from pt_codegen.toolchain.harness import c_api
from pt_codegen.model import signals
from pt_codegen.backends.c.printer import CPrinter
from pt_codegen.design.design import Design
from pt_codegen.lowering.nodes import Let, Return, Var
from pt_codegen.lowering.ops import Lowerer
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pt_codegen.model.stage import StageParams

#: Stage parameters a sweep can set (``stage.<name>``); a0, a1, b0 are the ``plant.*`` keys and
#: Ts is the design's.
STAGE_KEYS = ("amp_gain", "v_min", "v_max", "bw_alpha", "bw_B", "bw_G", "noise_rms", "quantum", "dv_max")
#: Members of the C struct of one run's stage (bw_A = alpha*d_p, computed by StageParams).
STAGE_FIELDS = ("a0", "a1", "b0", "amp_gain", "v_min", "v_max", "bw_A", "bw_B", "bw_G", "noise_rms", "quantum",
                "dv_max", "Ts", "x1_0", "x2_0")


def __getattr__(name: str):
    """``DEFAULT_SUBSTEPS``: the stage's own RK4 sub-steps per sample, read from
    :mod:`pt_codegen.model.stage` when asked for.  That module derives its equations with SymPy
    as it is imported (0.4 to 0.8 s): only a ``--plant stage`` sweep imports it, not the driver
    or the workers of every other sweep (issue 23, item 3)."""
    if name == "DEFAULT_SUBSTEPS":
        from pt_codegen.model.stage import StageParams

        return StageParams().substeps
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
#: The C template of the stage's batch entry point.
TEMPLATES = templates_dir("sweep")


def stage_problem(p: StageParams) -> str:
    """Why the stage ``p`` cannot be simulated ('' when it can): the allowed ranges."""
    for name in STAGE_KEYS:
        if not math.isfinite(getattr(p, name)):
            return f"stage.{name} = {getattr(p, name)!r}: must be finite"
    checks = (("amp_gain", p.amp_gain > 0, "> 0"), ("v_max", p.v_min < p.v_max, f"> stage.v_min = {p.v_min!r}"),
              ("bw_alpha", 0 <= p.bw_alpha < 1, "in [0, 1)"), ("noise_rms", p.noise_rms >= 0, ">= 0 (um)"),
              ("quantum", p.quantum >= 0, ">= 0 (um; 0: no quantization)"), ("dv_max", p.dv_max > 0, "> 0 (V)"))
    for name, ok, allowed in checks:
        if not ok:
            return f"stage.{name} = {getattr(p, name)!r}: allowed {allowed}"
    return ""


def stage_for(design: Design, true_plant: dict[str, float], over: dict[str, float], substeps: int) -> StageParams:
    """The stage of one run: the true plant's a0, a1, b0, the design's Ts, the stage keys."""
    from pt_codegen.model.stage import params_for

    return params_for(design, substeps=substeps, **over).with_(**true_plant)


def struct_values(p: StageParams, x0: tuple[float, float]) -> dict[str, float]:
    """The C struct's members for stage ``p`` started at x0 (h = 0, V = 0)."""
    vals = {f.name: float(getattr(p, f.name)) for f in fields(p) if f.name in STAGE_FIELDS}
    return {**vals, "bw_A": p.bw_A, "x1_0": float(x0[0]), "x2_0": float(x0[1])}


def _function(name: str, expr, args: tuple[sp.Symbol, ...]) -> str:
    env = {a.name: Var(a.name, "double") for a in args}
    # SymPy's own term order: the Python stage lambdifies the same expressions, and the two must
    # round alike (bit for bit)
    ops = Lowerer(env, "double", natural_order=False).lower([Let("r", expr, "double"), Return("r")])
    params = ", ".join(f"double {a.name}" for a in args)
    unused = " ".join(f"(void){a.name};" for a in args if a not in sp.sympify(expr).free_symbols)
    body = "\n".join(CPrinter(False, "PTC_SWEEP").lines(ops))
    return f"static double {name}({params})\n{{\n" + (f"    {unused}\n" if unused else "") + body + "\n}\n"


def stage_functions() -> str:
    """C of the stage's equations (:data:`pt_codegen.model.stage.EQUATIONS`), printed from SymPy."""
    from pt_codegen.model.stage import EQUATIONS

    out = []
    for key, (args, expr) in EQUATIONS.items():
        if isinstance(expr, list):
            out += [_function(f"ptc_stage_{key}{i + 1}", e, args) for i, e in enumerate(expr)]
        else:
            out.append(_function(f"ptc_stage_{key}", expr, args))
    return "\n".join(out)


def stage_cdef(m: dict) -> str:
    """cffi declarations of the stage's batch entry point."""
    pa = m["structs"]["params"]["type"]
    members = " ".join(f"double {n};" for n in STAGE_FIELDS)
    return (f"typedef struct {{ {members} }} ptc_sweep_stage;\n"
            f"void ptc_sweep_stage_batch(int32_t m, const {pa} *p, const ptc_sweep_stage *s, int32_t n, "
            "int32_t substeps, const double *ref, const double *noise, double *trace, int32_t *done);")


def stage_source(m: dict, functions: str, ntrace: int, diverged: str) -> str:
    """C of ``ptc_sweep_stage_batch`` (templates/stage.c.j2, appended to the batch simulator's
    translation unit): ``functions``: :func:`stage_functions`; ``ntrace``: doubles per trace
    row; ``diverged``: the divergence bound's literal."""
    return render_template(TEMPLATES, "stage.c.j2", **c_api(m), fields=STAGE_FIELDS, functions=functions,
                           ntrace=ntrace, diverged=diverged)


def noise_table(stages: list[StageParams], seeds: list[int], n: int) -> np.ndarray | None:
    """The standard normals each run's sensor reads (``default_rng(seed)``, one per sample, as
    the stage's own Generator draws them), runs x n; None when no run is noisy."""
    if not any(p.noise_rms > 0 for p in stages):
        return None
    out = np.zeros((len(stages), n))
    for i, (p, seed) in enumerate(zip(stages, seeds)):
        if p.noise_rms > 0:
            out[i] = np.random.default_rng(seed).standard_normal(n)
    return out


@dataclass(frozen=True)
class ScenarioReference:
    """The design's scenario reference as a :class:`pt_codegen.model.signals.Signal` for
    :func:`pt_codegen.sim.experiment.simulate_on_stage` (the sweep tabulates the same function)."""

    design: Design
    name: str = "scenario"
    title: str = "scenario reference"

    def numeric(self):
        return signals.numeric(signals.reference_derivatives(self.design))


def python_run(design: Design, stage: StageParams, seed: int, n: int, stepper=None) -> np.ndarray:
    """The same run by :func:`pt_codegen.sim.experiment.simulate_on_stage` (Python stage, generated C
    step through cffi), as an n x :data:`~.csim.TRACE` array."""
    from pt_codegen.sim.experiment import Windows, simulate_on_stage

    x0 = tuple(float(x) for x in design.get("scenario.x0"))
    t_end = (n - 1) * design.Ts
    run = simulate_on_stage(design, ScenarioReference(design), Windows(t_end, min(0.2, t_end / 2)), seed, stage,
                            stepper=stepper, x0=x0)
    cols = (run.t, run.x1, run.x2, run.xd, run.u, run.dhat, run.d, run.status.astype(float))
    return np.stack(cols, axis=1)[:n]
