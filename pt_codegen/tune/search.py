"""The search: a seeded Optuna TPE sampler, candidates asked and told in batches.

Each batch asks :data:`BATCH` candidates (the first is the start design's gains, enqueued), checks
their conditions (:mod:`.feasible`; on the Dask workers when there are some), runs the feasible ones on the cases as one plan of the sweep
engine (:mod:`.evaluate`) and tells every result in the order asked, so a given seed and budget
give the same candidates and the same best point whatever the workers' timing.  The sampler's
``constant_liar`` spreads the candidates of one batch; an infeasible candidate is told
:data:`~.feasible.INFEASIBLE` with a violated constraint (``Trial.set_constraint``, which the TPE sampler models),
graded by how far its rows fail (:attr:`.feasible.Verdict.violation`), so the sampler moves toward
the feasible region from an infeasible start.

Ctrl-C (SIGINT) stops after the candidate being checked or the batch being run; the trials told so
far, and the best of them, are kept.
"""
from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import dataclass, field

from pt_codegen.design.design import Design
from pt_codegen.ir.statements import StepProgram
from pt_codegen.tune import feasible, objective
from pt_codegen.tune.evaluate import Evaluator
from pt_codegen.tune.space import Dimension

#: Candidates per batch (fixed: the result must not depend on the number of workers).
BATCH = 8
#: Test hook: send this process SIGINT after this many batches have been told.
INTERRUPT_HOOK = "PT_CODEGEN_TUNE_INTERRUPT"


@dataclass
class Trial:
    """One candidate: its values, its conditions, its figures per case and its score."""

    number: int
    values: dict[str, float]
    verdict: feasible.Verdict
    figures: dict[str, dict[str, float]] = field(default_factory=dict)
    score: float = math.nan  # J (nan: infeasible, not simulated)
    worst: str = ""


@dataclass
class Result:
    """What a search found."""

    trials: list[Trial]
    interrupted: bool = False
    wall_s: float = 0.0
    check_s: float = 0.0
    sim_s: float = 0.0
    runs: int = 0

    @property
    def best(self) -> Trial | None:
        """The feasible trial of lowest score (ties: the earliest); None when none is feasible."""
        ok = [t for t in self.trials if t.verdict.ok and math.isfinite(t.score)]
        return min(ok, key=lambda t: (t.score, t.number)) if ok else None

    def history(self) -> list[tuple[int, float, float]]:
        """(trial, its score or nan, best feasible score so far)."""
        out, best = [], math.inf
        for t in self.trials:
            if t.verdict.ok and math.isfinite(t.score):
                best = min(best, t.score)
            out.append((t.number, t.score if t.verdict.ok else math.nan, best))
        return out


class _Stop:
    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum, frame) -> None:  # noqa: ARG002 (signal handler signature)
        self.requested = True


def _sampler(seed: int):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)


def _check_batch(design: Design, asked: list, dims: list[Dimension], prog: StepProgram, stop: _Stop,
                 require: tuple[str, ...], client=None) -> list[Trial]:
    """The conditions of each asked candidate, in order: here one by one (Ctrl-C stops between
    two), or all at once on the Dask workers of ``client`` (gathered in the order asked)."""
    values = [{d.key: float(tr.params[d.key]) for d in dims} for tr in asked]
    if client is not None:
        futures = [client.submit(feasible.check, design, v, prog, False, require, pure=False) for v in values]
        return [Trial(tr.number, v, verdict) for tr, v, verdict in zip(asked, values, client.gather(futures))]
    out = []
    for tr, v in zip(asked, values):
        if stop.requested:
            break
        out.append(Trial(tr.number, v, feasible.check(design, v, prog, require=require)))
    return out


def _simulate(design: Design, ev: Evaluator, trials: list[Trial]) -> int:
    """Run the feasible candidates (and the start, whatever its verdict: its figures are reported,
    never chosen); returns the number of closed loops run."""
    ok = [t for t in trials if t.verdict.ok or (t.number == 0 and not t.verdict.error)]  # the start: for the report
    got = ev.run([feasible.candidate(design, t.values) for t in ok], [t.values for t in ok])
    for t, per in zip(ok, got):
        t.figures = per
        t.score, t.worst = objective.score(per)
    return len(ok) * len(ev.cases)


def search(design: Design, dims: list[Dimension], ev: Evaluator, prog: StepProgram, budget: int, seed: int,
           progress: bool = True, require: tuple[str, ...] = ()) -> Result:
    """``budget`` candidates (the start first) on ``ev``'s cases; ``require``: the on-request
    condition rows that gate too (:data:`.feasible.ON_REQUEST`); see the module docstring."""
    import optuna
    from tqdm import tqdm

    study = optuna.create_study(direction="minimize", sampler=_sampler(seed))
    dists = {d.key: optuna.distributions.FloatDistribution(d.lo, d.hi, log=True) for d in dims}
    study.enqueue_trial({d.key: d.start for d in dims})
    result, stop, t0 = Result([]), _Stop(), time.perf_counter()
    hook = int(os.environ.get(INTERRUPT_HOOK, "0") or 0)
    old = signal.signal(signal.SIGINT, stop)
    bar = tqdm(total=budget, unit="candidate", disable=not progress, dynamic_ncols=True)
    try:
        batches = 0
        while len(result.trials) < budget and not stop.requested:
            asked = [study.ask(dists) for _ in range(min(BATCH, budget - len(result.trials)))]
            c0 = time.perf_counter()
            trials = _check_batch(design, asked, dims, prog, stop, require, ev.client)
            s0 = time.perf_counter()
            result.check_s += s0 - c0
            if stop.requested:
                break
            result.runs += _simulate(design, ev, trials)
            result.sim_s += time.perf_counter() - s0
            for tr, t in zip(asked, trials):
                tr.set_constraint("conditions", t.verdict.violation)
                study.tell(tr, t.score if t.verdict.ok else feasible.INFEASIBLE)
            result.trials += trials
            bar.update(len(trials))
            best = result.best
            bar.set_postfix_str(f"best J {best.score:.3g} um" if best else "none feasible yet")
            batches += 1
            if hook and batches == hook:
                os.kill(os.getpid(), signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, old)
        bar.close()
    result.interrupted = stop.requested
    result.wall_s = time.perf_counter() - t0
    return result
