"""The objective ``tune`` minimises, stated here once (the report prints :func:`describe`).

For a candidate's gains, each case c is one closed loop on the batch simulator (the generated
step at Ts, the plant integrated between samples, the command held)::

    J = max over c of (e1_c + SAT_WEIGHT * sat_c)  *  (1 + max over c of tv_c / TV_SCALE)
                                                   *  (1 + RULE_SCALE * sum over c of rules_c)   [um]

* e1: max |x1 - xd| at the samples for t >= T2, the TRUE position's error [um];
* tv: total variation of u over t >= T2 [V];
* sat: the fraction of all samples whose command sits at a limit (u <= u_min or u >= u_max;
  0 for a design without limits);
* T2 (and T1) are the START design's window starts (``metric_times``), so a candidate that moves
  its prescribed times (``--times``) is judged on the same window as the start;
* rules: how far the case's run breaks the verdict rules the reproduction judges by
  (:func:`pt_codegen.sim.rules.violations`, the one definition: command limit, band,
  stationarity, the sliding precondition |d - d_hat| < switching gain on <= 5 % of the judged
  samples), summed over the rules of :data:`PENALISED`; 0 for a run no rule flags, graded by
  how far it breaks them, so the sampler can move away from a flagged region.  The judged window
  is the rules' own: from the start design's T2 (FTESO-CSMC: t_ctrl) to the run's end;
* a case that diverged, or whose e1 or tv is not finite, makes J = LOST.

The TV(u) factor is taken over EVERY case, the nominal one included, and it multiplies the worst
error: a law that chatters in any case pays in proportion to its error, whatever plant sets the
error (an added TV term of the worst case alone let the stage-tuned laws chatter on the nominal
stage, TV(u) 25-630 V, because a grid corner set J and the nominal TV never counted).  Being a
factor, the penalty is scale-free: the same rule ranks sim-a's um-thousandths and the stage's
tenths of a um.  A smooth loop's command needs ~5 V of TV after T2 (factor ~1.05); the paper's
SPTESO-PTNSMC gains on the stage, 98 V (x1.98); a law chattering at 318 V, x4.2.

The rules factor is a product too, for the same reason: a flagged candidate cannot buy its way
in with a small error.  RULE_SCALE = 100: 1 % too many samples breaking the sliding
precondition in one case (or max |e1| 1 % outside the band, ...) doubles J; the tuned
SPTESO-PTNSMC gains of the objective before (k4 = 6.5e4, the precondition broken on 72-99.9 % of
the cases' judged samples) pay a factor of 2.1e5 on the stage, J 0.105 -> 2.25e4 um.

The cases reuse the robustness scoreboard's definitions (:mod:`pt_codegen.sweep.scoreboard`): the
nominal plant from the design's x0; the 8 corners of its 27-plant grid (a0, a1, b0 each at the
ends of ``GRID_FACTORS``); white noise on y at its first level ``NOISE[0]`` with its first seed
``SEEDS[0]``; on the simulated stage (``--plant stage``) the nominal and the 8 corners, with the
stage's own sensor noise (seed ``SEEDS[0]``).  The grid is taken around the true plant: the model,
or ``--true``.  The scoreboard's unplanned one-sample delay is left out: the default law is not
meant to tolerate it (``design.miss_gain`` is that option; ``--require-delay-margin`` asks every
candidate for the predicted delay margin instead), and as a worst case it would hide every other
case (sim-a's paper gains: flip 0.31 there).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from pt_codegen.design.design import Design
from pt_codegen.model.schemes import get_scheme
from pt_codegen.sim import rules
from pt_codegen.sweep import scoreboard
from pt_codegen.sweep.csim import TRACE
from pt_codegen.sweep.outcome import run_metrics
from pt_codegen.sweep.plan import Plan

#: The TV(u) after T2 [V] that doubles J (see the module docstring).
TV_SCALE = 100.0
#: um per unit fraction of samples at a command limit.
SAT_WEIGHT = 1.0
#: The score of a case that diverged or has a non-finite figure [um].
LOST = 1e6
#: The factor per unit of summed rule violation (see the module docstring).
RULE_SCALE = 100.0
#: The rules the factor counts (diverged is LOST already).
PENALISED = ("limit", "band", "stationary", "sliding")
_COL = {n: i for i, n in enumerate(TRACE)}
_U = _COL["u"]


@dataclass(frozen=True)
class TuneCase:
    """One closed loop every candidate runs: the sweep keys it sets and its noise seed."""

    id: str
    values: dict  # plant.a0, plant.a1, plant.b0 (true plant), sim.noise_std (model plant only)
    seed: int


def cases(design: Design, plant: str = "model", true: dict[str, float] | None = None) -> list[TuneCase]:
    """The objective's cases for ``design`` on ``plant`` (model or stage), around ``true``."""
    centre = {k: float((true or {}).get(k, design.get(f"plant.{k}"))) for k in ("a0", "a1", "b0")}
    seed = Plan((), None, scoreboard.SEEDS[0]).noise_seed(0)  # the scoreboard's first noise run's seed
    ends = (scoreboard.GRID_FACTORS[0], scoreboard.GRID_FACTORS[-1])
    noise0 = {"sim.noise_std": 0.0} if plant == "model" else {}
    out = [TuneCase("nominal", {**{f"plant.{k}": v for k, v in centre.items()}, **noise0}, seed)]
    for fa0, fa1, fb0 in itertools.product(ends, ends, ends):
        f = {"a0": fa0, "a1": fa1, "b0": fb0}
        out.append(TuneCase(f"corner.a0x{fa0:g}.a1x{fa1:g}.b0x{fb0:g}",
                            {**{f"plant.{k}": centre[k] * f[k] for k in centre}, **noise0}, seed))
    if plant == "model":
        sigma = scoreboard.NOISE[0]
        out.append(TuneCase(f"noise.{sigma:g}", {**{f"plant.{k}": v for k, v in centre.items()},
                                                 "sim.noise_std": sigma}, seed))
    return out


def windows(design: Design) -> tuple[float, float]:
    """(T1, T2) of the start design: the windows every candidate is judged on."""
    return get_scheme(design.scheme).metric_times(design)


def rule_figures(trace: np.ndarray, diverged: bool, design: Design, t1t2: tuple[float, float]) -> dict[str, float]:
    """The verdict rules' violations of one run (:func:`pt_codegen.sim.rules.violations`), judged
    as the reproduction judges a run (:func:`pt_codegen.sim.rules.judge`, d_hat from T1, the
    window from T2), each as ``rule.<kind>``, and ``rules``: their sum over :data:`PENALISED`."""
    c = {n: trace[:, i] for n, i in _COL.items()}
    m = rules.judge(design.scheme, design, c["t"], c["x1"] - c["xd"], c["xd"], c["u"], c["d"], c["dhat"], c["x1"],
                    t1t2[0], t1t2[1])
    m["diverged"] = m["diverged"] or bool(diverged)
    v = rules.violations(m, design.scheme in rules.ANTI_WINDUP)
    out = {f"rule.{k}": float(v[k]) for k in rules.KINDS}
    out["rules"] = float(sum(v[k] for k in PENALISED))
    out["sliding_violated_fraction"] = float(m["sliding_violated_fraction"])
    return out


def figures(trace: np.ndarray, diverged: bool, design: Design, t1t2: tuple[float, float]) -> dict[str, float]:
    """e1, tv, sat and the rules' violations of one run (its trace up to where it stopped)."""
    m = run_metrics(trace, t1t2[0], t1t2[1], diverged)
    lim = design.limits
    u = trace[:, _U]
    sat = float(np.mean((u <= lim[0]) | (u >= lim[1]))) if lim is not None and u.size else 0.0
    return {"e1": float(m["max_e1_after_T2"]), "tv": float(m["tv_u_after_T2"]), "sat": sat,
            "flip": float(m["flip_fraction_after_T2"]), "diverged": float(bool(diverged)),
            **rule_figures(trace, diverged, design, t1t2)}


def lost(fig: dict[str, float]) -> bool:
    """The case diverged or has a non-finite figure."""
    return bool(fig["diverged"]) or not (math.isfinite(fig["e1"]) and math.isfinite(fig["tv"]))


def case_error(fig: dict[str, float]) -> float:
    """One case's error term: e1 + SAT_WEIGHT * sat [um] (LOST when the case is lost)."""
    return LOST if lost(fig) else fig["e1"] + SAT_WEIGHT * fig["sat"]


def tv_factor(per_case: dict[str, dict[str, float]]) -> float:
    """1 + the largest TV(u) after T2 over every case / TV_SCALE."""
    return 1.0 + max(per_case[c]["tv"] for c in per_case) / TV_SCALE


def rule_factor(per_case: dict[str, dict[str, float]]) -> float:
    """1 + RULE_SCALE * the rules' violations summed over every case."""
    return 1.0 + RULE_SCALE * sum(per_case[c].get("rules", 0.0) for c in per_case)


def score(per_case: dict[str, dict[str, float]]) -> tuple[float, str]:
    """(J, the case of the worst error) (J = LOST when a case is lost)."""
    worst = max(per_case, key=lambda c: (case_error(per_case[c]), c))
    if lost(per_case[worst]):
        return LOST, worst
    return case_error(per_case[worst]) * tv_factor(per_case) * rule_factor(per_case), worst


def describe(design: Design, plant: str, true: dict[str, float] | None) -> list[str]:
    """The objective and its cases as Markdown lines for the report."""
    t1, t2 = windows(design)
    lines = [f"J = max over the cases of (e1 + {SAT_WEIGHT:g} um * (fraction of samples at a command limit)) * "
             f"(1 + max over the cases of TV(u) / {TV_SCALE:g} V)  [um]; e1 = max |x1 - xd| for t >= {t2:g} s (the start "
             f"design's T2), TV(u) over the same window; the TV factor counts every case, the nominal one too, so a law "
             f"that chatters in any case ranks below a smooth one of the same error; times (1 + {RULE_SCALE:g} x the "
             f"violations of the verdict rules ({', '.join(PENALISED)}; pt_codegen/sim/rules.py, the reproduction's), "
             f"summed over the cases: 0 for a run no rule flags, e.g. the share of judged samples with "
             f"abs(d - d_hat) >= the switching gain above {100 * rules.SLIDING_FRACTION:g} %); a diverged case makes "
             f"J = {LOST:g}.",
             "",
             f"Cases ({'simulated stage' if plant == 'stage' else 'model plant (2)'}, true plant "
             f"{'--true ' + ', '.join(f'{k}={v:g}' for k, v in sorted(true.items())) if true else 'the model'}):", ""]
    lines += [f"- `{c.id}`: " + ", ".join(f"{k} = {v:.6g}" for k, v in c.values.items()) for c in cases(design, plant, true)]
    return lines
